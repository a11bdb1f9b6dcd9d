//! **[R]** Convolutional early fusion (Feichtenhofer et al. 2016, "Convolutional two-stream
//! network fusion for video action recognition"), one of the video-recognition dual-path
//! designs of the supplementary's Sec. 3.8: a motion stream on the stack's optical flow
//! and an appearance stream on the newest frame each run the first half of the conv trunk;
//! their maps are stacked along the channels and joined by a learnt 1x1 convolution (the
//! paper's "conv fusion"), and one tower runs the second half and the head.

use crate::head::{FeatureHead, FeatureHeadConfig};
use crate::init;
use crate::motion_input::{MotionInput, rgb_planes};
use crate::trunk::{ConvTrunk, ConvTrunkConfig};
use crate::valid_conv::ValidConv2d;
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use simoun_kernels::conv::ConvChoice;

/// Conv layers of each stream before the fusion (of the trunk's four).
pub const LAYERS_BEFORE_FUSION: usize = 2;

/// Builds an [`EarlyFusionEncoder`].
#[derive(Config, Debug)]
pub struct EarlyFusionConfig {
    /// Frames per observation `k` (at least 2).
    pub frames: usize,
    /// Frame height.
    pub height: usize,
    /// Frame width.
    pub width: usize,
    /// Stride of conv layers 2-4: 1 for DMControl, 2 for driving.
    #[config(default = 1)]
    pub later_stride: usize,
    /// Feature size (50).
    #[config(default = 50)]
    pub feature_dim: usize,
    /// tanh after the LayerNorm (DMControl yes, driving no).
    #[config(default = true)]
    pub tanh: bool,
    /// What the motion stream reads (the flow; residuals for a comparison).
    #[config(default = "MotionInput::OpticalFlow")]
    pub motion_input: MotionInput,
    /// The convolution implementation of every conv.
    #[config(default = "ConvChoice::default()")]
    pub conv: ConvChoice,
}

impl EarlyFusionConfig {
    /// The encoder, orthogonally initialised.
    pub fn init(&self, device: &Device) -> EarlyFusionEncoder {
        assert!(
            self.frames >= 2,
            "the motion stream needs k >= 2 frames, got {}",
            self.frames
        );
        let half = |in_channels, first_stride| {
            ConvTrunkConfig::new(in_channels)
                .with_later_stride(self.later_stride)
                .with_first_stride(first_stride)
                .with_layers(LAYERS_BEFORE_FUSION)
                .with_conv(self.conv)
        };
        let tower = half(32, self.later_stride);
        let (h, w) = ConvTrunkConfig::new(3)
            .with_later_stride(self.later_stride)
            .output_size(self.height, self.width);
        EarlyFusionEncoder {
            motion_trunk: half(self.motion_input.trunk_channels(self.frames), 2).init(device),
            appearance_trunk: half(3, 2).init(device),
            fuse: init::conv(64, 32, 1, 1, device).with_choice(self.conv),
            tower: tower.init(device),
            head: FeatureHeadConfig::new(32 * h * w)
                .with_d_feature(self.feature_dim)
                .with_tanh(self.tanh)
                .init(device),
            frames: self.frames,
            motion_input: self.motion_input,
        }
    }
}

/// Two half trunks, a 1x1 conv fusion, one tower and one head: `[B, k, c, H, W] ->
/// [B, 50]`.
#[derive(Module, Debug)]
pub struct EarlyFusionEncoder {
    motion_trunk: ConvTrunk,
    appearance_trunk: ConvTrunk,
    fuse: ValidConv2d,
    tower: ConvTrunk,
    head: FeatureHead,
    #[module(skip)]
    frames: usize,
    #[module(skip)]
    motion_input: MotionInput,
}

impl EarlyFusionEncoder {
    /// The feature of a batch of frame stacks with values in `[0, 1]` (5 planes per
    /// frame for a motion stream on flow).
    pub fn forward(&self, obs: Tensor<5>) -> Tensor<2> {
        self.head.forward(self.fused_map(obs))
    }

    /// The tower's output map `[B, 32, h, w]`, the head's input.
    pub fn fused_map(&self, obs: Tensor<5>) -> Tensor<4> {
        let [b, k, _, h, w] = obs.dims();
        assert_eq!(
            k, self.frames,
            "expected stacks of {} frames, got {k}",
            self.frames
        );
        let motion = self.motion_trunk.forward(self.motion_input.of(obs.clone()));
        let newest = rgb_planes(obs.narrow(1, k - 1, 1)).reshape([b, 3, h, w]);
        let appearance = self.appearance_trunk.forward(newest);
        let joined = self
            .fuse
            .forward_relu(Tensor::cat(vec![motion, appearance], 1));
        self.tower.forward(joined)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Distribution, TensorData};

    /// The encoder gives one feature per sample from 5-plane stacks; the feature depends
    /// on the flow planes (the motion stream) and on the newest frame's colours, and not
    /// on an older frame's colours, which neither stream reads.
    #[test]
    fn fused_feature_reads_the_flow_and_the_newest_frame_only() {
        let device = Device::default();
        let enc = EarlyFusionConfig::new(3, 24, 24).init(&device);
        let obs = Tensor::<5>::random([2, 3, 5, 24, 24], Distribution::Uniform(0.0, 1.0), &device);
        let base = enc.forward(obs.clone());
        assert_eq!(base.dims(), [2, 50]);
        let changed = |frame: usize, plane: usize| {
            let mut v = obs.clone().into_data().try_to_vec::<f32>().unwrap();
            let per_frame = 5 * 24 * 24;
            for s in 0..2 {
                let at = s * 3 * per_frame + frame * per_frame + plane * 24 * 24;
                for x in &mut v[at..at + 24 * 24] {
                    *x = 1.0 - *x;
                }
            }
            let t = Tensor::<5>::from_data(TensorData::new(v, [2, 3, 5, 24, 24]), &device);
            (enc.forward(t) - base.clone())
                .abs()
                .max()
                .into_scalar::<f32>()
        };
        assert!(changed(2, 0) > 1e-4, "the newest frame's red plane");
        assert!(changed(1, 3) > 1e-4, "frame 2's flow dx");
        assert!(changed(2, 4) > 1e-4, "the newest frame's flow dy");
        assert_eq!(
            changed(0, 3),
            0.0,
            "the oldest frame's flow is from before the stack"
        );
        assert_eq!(changed(0, 1), 0.0, "an older frame's colours");
    }
}
