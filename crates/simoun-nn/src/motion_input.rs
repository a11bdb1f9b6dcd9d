//! What the motion path reads from a stack of frames: Simoun's frame residuals, or the
//! optical flow stored beside each frame (the two-stream encoders of the supplementary's
//! Sec. 3.8).
//!
//! A frame with flow has five planes: RGB, then the flow's `dx` and `dy` from the frame
//! before it, each displacement `d` (pixels) stored as the byte `128 + 8 d` (the layout of
//! `simoun_envs::optical_flow::planes`). Frames reach the networks as bytes divided by 255.

use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// The byte of zero displacement in a flow plane.
const FLOW_ZERO_BYTE: f64 = 128.0;

/// Displacement (pixels) that the motion path sees as 1: the flow planes' range is about
/// `±16` px, so the input stays in `[-1, 1]` as residuals do.
const FLOW_UNIT_PIXELS: f64 = 16.0;

/// Quantisation steps per pixel in a flow plane.
const FLOW_STEPS_PER_PIXEL: f64 = 8.0;

/// The motion path's input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotionInput {
    /// The `k - 1` residuals `o_i - o_{i-1}` (Simoun).
    #[default]
    Residuals,
    /// **[R]** The `k - 1` flow fields between the stack's consecutive frames, each frame's
    /// two flow planes (Sec. 3.8's late and early fusion; the flow is Farnebäck's).
    OpticalFlow,
}

impl MotionInput {
    /// Planes per stored frame this input needs: 3 (RGB), or 5 (RGB and the flow).
    pub fn frame_channels(self) -> usize {
        match self {
            Self::Residuals => 3,
            Self::OpticalFlow => 5,
        }
    }

    /// Input channels of the motion trunk for stacks of `k` frames.
    pub fn trunk_channels(self, frames: usize) -> usize {
        match self {
            Self::Residuals => 3 * (frames - 1),
            Self::OpticalFlow => 2 * (frames - 1),
        }
    }

    /// The motion trunk's input `[B, trunk_channels, H, W]` of stacks `[B, k, c, H, W]`
    /// (`c` = [`Self::frame_channels`]): the same `k - 1` pairs of consecutive frames
    /// either way, as differences or as displacements in units of 16 px.
    pub fn of(self, stacks: Tensor<5>) -> Tensor<4> {
        let [b, k, c, h, w] = stacks.dims();
        assert_eq!(
            c,
            self.frame_channels(),
            "the motion path's {self:?} reads frames of {} planes, got {c}",
            self.frame_channels()
        );
        match self {
            Self::Residuals => (stacks.clone().narrow(1, 1, k - 1) - stacks.narrow(1, 0, k - 1))
                .reshape([b, (k - 1) * c, h, w]),
            Self::OpticalFlow => {
                // x = byte / 255, d = (byte - 128) / 8 px, input = d / 16.
                let scale = 255.0 / (FLOW_STEPS_PER_PIXEL * FLOW_UNIT_PIXELS);
                let offset = FLOW_ZERO_BYTE / (FLOW_STEPS_PER_PIXEL * FLOW_UNIT_PIXELS);
                stacks
                    .narrow(1, 1, k - 1)
                    .narrow(2, 3, 2)
                    .reshape([b, 2 * (k - 1), h, w])
                    .mul_scalar(scale)
                    .sub_scalar(offset)
            }
        }
    }
}

/// The RGB planes `[B, n, 3, H, W]` of frames that may carry flow planes after them: what
/// the appearance path and the augmentations that change colours read.
pub fn rgb_planes(frames: Tensor<5>) -> Tensor<5> {
    if frames.dims()[2] == 3 {
        frames
    } else {
        frames.narrow(2, 0, 3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    /// A flow plane's bytes become displacements over 16 px, taken from frames 2..k only
    /// (the pairs the residuals also use); residuals are the differences, RGB untouched.
    #[test]
    fn flow_input_is_the_stack_pairs_displacement_in_sixteenths() {
        let device = Device::default();
        // One sample, k = 2, 5 planes of 1x1: RGB (10, 20, 30) then flow bytes.
        let bytes = [
            10.0, 20.0, 30.0, 128.0, 128.0, 12.0, 24.0, 36.0, 136.0, 112.0,
        ];
        let stacks =
            Tensor::<5>::from_data(TensorData::new(bytes.to_vec(), [1, 2, 5, 1, 1]), &device)
                .div_scalar(255.0);
        let flow = MotionInput::OpticalFlow.of(stacks.clone());
        assert_eq!(flow.dims(), [1, 2, 1, 1]);
        let v = flow.into_data().try_to_vec::<f32>().unwrap();
        // dx = (136 - 128) / 8 = 1 px -> 1/16; dy = (112 - 128) / 8 = -2 px -> -1/8.
        assert!(
            (v[0] - 1.0 / 16.0).abs() < 1e-6 && (v[1] + 0.125).abs() < 1e-6,
            "{v:?}"
        );
        let rgb = rgb_planes(stacks).into_data().try_to_vec::<f32>().unwrap();
        let expected: Vec<f32> = [10.0, 20.0, 30.0, 12.0, 24.0, 36.0]
            .iter()
            .map(|b| b / 255.0)
            .collect();
        assert_eq!(rgb, expected);
        let residuals = MotionInput::Residuals.of(Tensor::<5>::from_data(
            TensorData::new(vec![1.0, 2.0, 3.0, 4.0, 6.0, 8.0], [1, 2, 3, 1, 1]),
            &device,
        ));
        assert_eq!(
            residuals.into_data().try_to_vec::<f32>().unwrap(),
            vec![3.0, 4.0, 5.0]
        );
    }
}
