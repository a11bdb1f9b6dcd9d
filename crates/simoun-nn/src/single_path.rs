//! Single-path encoders: one conv trunk and one head over the frame stack, read in one of
//! the ways the paper compares Simoun's dual path with (Fig. 6 left and middle), and the
//! encoders of the baselines (SAC, CURL, DrQ, SVEA, DeepMDP on stacked frames, Flare on
//! latent flow).

use crate::head::{FeatureHead, FeatureHeadConfig};
use crate::motion_input::MotionInput;
use crate::trunk::{ConvTrunk, ConvTrunkConfig};
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};
use simoun_kernels::conv::ConvChoice;

/// How a single-path encoder reads the `k` frames of an observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SinglePathInput {
    /// The frames stacked along the channels (`3k` input channels): the encoder of
    /// SAC-AE, CURL, DrQ and SVEA.
    Stacked,
    /// Each frame through the shared trunk, the `k` maps concatenated before the head
    /// (Fig. 6 left's "individual frame"; the paper gives no detail, so this is ours).
    IndividualFrames,
    /// Flare's latent flow (Shang et al. 2021): each frame through the shared trunk; the
    /// maps of frames `2..k` and their differences to the previous frame's map (that map
    /// detached, as Flare's code does), concatenated before the head.
    LatentFlow,
    /// The motion path alone: the `k - 1` frame residuals.
    Residuals,
    /// The appearance path alone: the newest frame.
    NewestFrame,
    /// **[R]** The temporal shift module (Lin et al. 2019, TSM), the single-stream design
    /// of Sec. 3.8: each frame through the shared trunk, and before each conv after the
    /// first an eighth of the channels shifted one frame back in time and an eighth one
    /// frame forward (zeros at the stack's ends); the `k` maps concatenated before the head.
    TemporalShift,
}

impl SinglePathInput {
    /// Input channels of the trunk for `k` frames.
    fn trunk_channels(self, frames: usize) -> usize {
        match self {
            Self::Stacked => 3 * frames,
            Self::Residuals => 3 * (frames - 1),
            Self::IndividualFrames | Self::LatentFlow | Self::NewestFrame | Self::TemporalShift => {
                3
            }
        }
    }

    /// How many trunk maps the head reads for `k` frames.
    fn head_maps(self, frames: usize) -> usize {
        match self {
            Self::Stacked | Self::Residuals | Self::NewestFrame => 1,
            Self::IndividualFrames | Self::TemporalShift => frames,
            Self::LatentFlow => 2 * (frames - 1),
        }
    }
}

/// Builds a [`SinglePathEncoder`].
#[derive(Config, Debug)]
pub struct SinglePathConfig {
    /// How the frames are read.
    pub input: SinglePathInput,
    /// Frames per observation `k`.
    pub frames: usize,
    /// Frame height.
    pub height: usize,
    /// Frame width.
    pub width: usize,
    /// Stride of conv layers 2-4: 1 for DMControl, 2 for driving.
    #[config(default = 1)]
    pub later_stride: usize,
    /// Channels of every conv layer (32; Fig. 6 right doubles them).
    #[config(default = 32)]
    pub channels: usize,
    /// Feature size (50).
    #[config(default = 50)]
    pub feature_dim: usize,
    /// tanh after the LayerNorm (DMControl yes, driving no).
    #[config(default = true)]
    pub tanh: bool,
    /// The convolution implementation of every conv.
    #[config(default = "ConvChoice::default()")]
    pub conv: ConvChoice,
}

impl SinglePathConfig {
    /// The encoder, orthogonally initialised.
    pub fn init(&self, device: &Device) -> SinglePathEncoder {
        let needs_two = matches!(
            self.input,
            SinglePathInput::LatentFlow | SinglePathInput::Residuals
        );
        let min_frames = 1 + usize::from(needs_two);
        assert!(
            self.frames >= min_frames,
            "{:?} needs at least {min_frames} frames, got {}",
            self.input,
            self.frames
        );
        let trunk = ConvTrunkConfig::new(self.input.trunk_channels(self.frames))
            .with_channels(self.channels)
            .with_later_stride(self.later_stride)
            .with_conv(self.conv);
        let (h, w) = trunk.output_size(self.height, self.width);
        let maps = self.input.head_maps(self.frames);
        SinglePathEncoder {
            trunk: trunk.init(device),
            head: FeatureHeadConfig::new(maps * self.channels * h * w)
                .with_d_feature(self.feature_dim)
                .with_tanh(self.tanh)
                .init(device),
            input: self.input,
            frames: self.frames,
        }
    }
}

/// One trunk and one head: `[B, k, 3, H, W] -> [B, 50]`.
#[derive(Module, Debug)]
pub struct SinglePathEncoder {
    trunk: ConvTrunk,
    head: FeatureHead,
    #[module(skip)]
    input: SinglePathInput,
    #[module(skip)]
    frames: usize,
}

impl SinglePathEncoder {
    /// The feature of a batch of frame stacks with values in `[0, 1]`.
    pub fn forward(&self, obs: Tensor<5>) -> Tensor<2> {
        self.head.forward(self.head_input(obs))
    }

    /// What the head reads, `[B, maps * C, h, w]`: for latent flow, the maps of frames
    /// `2..k` then their differences to the previous frame's detached map.
    pub fn head_input(&self, obs: Tensor<5>) -> Tensor<4> {
        let [b, k, c, h, w] = obs.dims();
        assert_eq!(
            k, self.frames,
            "expected stacks of {} frames, got {k}",
            self.frames
        );
        match self.input {
            SinglePathInput::Stacked => self.trunk.forward(obs.reshape([b, k * c, h, w])),
            SinglePathInput::Residuals => self.trunk.forward(MotionInput::Residuals.of(obs)),
            SinglePathInput::NewestFrame => self
                .trunk
                .forward(obs.narrow(1, k - 1, 1).reshape([b, c, h, w])),
            SinglePathInput::IndividualFrames => {
                let maps = self.trunk.forward(obs.reshape([b * k, c, h, w]));
                let [_, mc, mh, mw] = maps.dims();
                maps.reshape([b, k * mc, mh, mw])
            }
            SinglePathInput::TemporalShift => {
                let maps = self
                    .trunk
                    .forward_shifting(obs.reshape([b * k, c, h, w]), |x| {
                        temporal_shift(x, k, TSM_FOLD_DIV)
                    });
                let [_, mc, mh, mw] = maps.dims();
                maps.reshape([b, k * mc, mh, mw])
            }
            SinglePathInput::LatentFlow => {
                let maps = self.trunk.forward(obs.reshape([b * k, c, h, w]));
                let [_, mc, mh, mw] = maps.dims();
                let maps = maps.reshape([b, k, mc, mh, mw]);
                let current = maps.clone().narrow(1, 1, k - 1);
                let flow = current.clone() - maps.narrow(1, 0, k - 1).detach();
                Tensor::cat(vec![current, flow], 1).reshape([b, 2 * (k - 1) * mc, mh, mw])
            }
        }
    }

    /// The head on [`Self::head_input`]'s map.
    pub fn head(&self) -> &FeatureHead {
        &self.head
    }

    /// How the frames are read.
    pub fn input(&self) -> SinglePathInput {
        self.input
    }
}

/// TSM's share of shifted channels: `1 / 8` each way (its `fold_div`).
pub const TSM_FOLD_DIV: usize = 8;

/// TSM's shift of the maps `[B k, C, h, w]` of `B` stacks of `k` frames: for each frame,
/// channels `0..C/fold_div` come from the next frame and `C/fold_div..2C/fold_div` from
/// the previous one (zeros past the stack's ends); the others stay.
pub fn temporal_shift(x: Tensor<4>, k: usize, fold_div: usize) -> Tensor<4> {
    let [bk, c, h, w] = x.dims();
    let fold = c / fold_div;
    if fold == 0 || k < 2 {
        return x;
    }
    let b = bk / k;
    let x = x.reshape([b, k, c, h, w]);
    let device = x.device();
    let zeros = |channels: usize| Tensor::<5>::zeros([b, 1, channels, h, w], &device);
    let from_next = Tensor::cat(
        vec![
            x.clone().narrow(1, 1, k - 1).narrow(2, 0, fold),
            zeros(fold),
        ],
        1,
    );
    let from_previous = Tensor::cat(
        vec![
            zeros(fold),
            x.clone().narrow(1, 0, k - 1).narrow(2, fold, fold),
        ],
        1,
    );
    let kept = x.narrow(2, 2 * fold, c - 2 * fold);
    Tensor::cat(vec![from_next, from_previous, kept], 2).reshape([bk, c, h, w])
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    fn encoder(input: SinglePathInput, device: &Device) -> SinglePathEncoder {
        SinglePathConfig::new(input, 3, 20, 20)
            .with_channels(4)
            .with_feature_dim(6)
            .init(device)
    }

    /// Each frame's first eighth of the channels is the next frame's, the second eighth
    /// the previous frame's, with zeros past the ends.
    #[test]
    fn the_temporal_shift_moves_two_eighths_of_the_channels_across_frames() {
        let device = Device::flex();
        let (k, c) = (3, 16);
        // Value = 100 * frame + channel, one sample, 1x1 maps.
        let values: Vec<f32> = (0..k * c).map(|i| (100 * (i / c) + i % c) as f32).collect();
        let x = Tensor::<1>::from_floats(values.as_slice(), &device).reshape([k, c, 1, 1]);
        let y: Vec<f32> = temporal_shift(x, k, 8)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let at = |t: usize, ch: usize| y[t * c + ch];
        assert_eq!(at(0, 0), 100.0, "frame 0 channel 0 from frame 1");
        assert_eq!(at(1, 1), 201.0, "frame 1 channel 1 from frame 2");
        assert_eq!(at(2, 0), 0.0, "the last frame has no next");
        assert_eq!(at(0, 2), 0.0, "the first frame has no previous");
        assert_eq!(at(2, 3), 103.0, "frame 2 channel 3 from frame 1");
        assert_eq!(at(1, 4), 104.0, "channels 4.. stay");
        assert_eq!(at(2, 15), 215.0);
    }

    /// Under TSM a change of the newest frame reaches the oldest frame's map (through
    /// the shifts); with individual frames it does not.
    #[test]
    fn temporal_shift_carries_information_between_frames() {
        let device = Device::flex();
        let make = |input| {
            SinglePathConfig::new(input, 3, 24, 24)
                .with_channels(16)
                .with_feature_dim(6)
                .init(&device)
        };
        let obs = Tensor::<5>::random([1, 3, 3, 24, 24], Distribution::Uniform(0.0, 1.0), &device);
        let changed = Tensor::cat(
            vec![
                obs.clone().narrow(1, 0, 2),
                obs.clone().narrow(1, 2, 1).mul_scalar(0.5),
            ],
            1,
        );
        for (input, reaches) in [
            (SinglePathInput::TemporalShift, true),
            (SinglePathInput::IndividualFrames, false),
        ] {
            let e = make(input);
            let oldest = |o: Tensor<5>| {
                let maps = e.head_input(o);
                let [_, kc, h, w] = maps.dims();
                maps.narrow(1, 0, kc / 3).reshape([1, kc / 3, h, w])
            };
            let moved = max_abs_diff(oldest(obs.clone()), oldest(changed.clone())) > 1e-6;
            assert_eq!(moved, reaches, "{input:?}");
        }
    }

    fn max_abs_diff(a: Tensor<4>, b: Tensor<4>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    /// Flare's head input is `[z_2, z_3, z_2 - z_1, z_3 - z_2]` of the per-frame trunk
    /// maps `z_i`, computed here frame by frame.
    #[test]
    fn latent_flow_reads_latents_and_their_differences() {
        let device = Device::flex();
        let e = encoder(SinglePathInput::LatentFlow, &device);
        let obs = Tensor::<5>::random([2, 3, 3, 20, 20], Distribution::Uniform(0.0, 1.0), &device);
        let z: Vec<Tensor<4>> = (0..3)
            .map(|i| {
                e.trunk
                    .forward(obs.clone().narrow(1, i, 1).reshape([2, 3, 20, 20]))
            })
            .collect();
        let direct = Tensor::cat(
            vec![
                z[1].clone(),
                z[2].clone(),
                z[1].clone() - z[0].clone(),
                z[2].clone() - z[1].clone(),
            ],
            1,
        );
        assert_eq!(e.head_input(obs.clone()).dims(), direct.dims());
        assert!(max_abs_diff(e.head_input(obs), direct) < 1e-5);
    }

    /// Stacked frames are one trunk pass over the 9 channels; the newest frame and the
    /// residuals read what their names say.
    #[test]
    fn stacked_newest_and_residual_inputs() {
        let device = Device::flex();
        let obs = Tensor::<5>::random([2, 3, 3, 20, 20], Distribution::Uniform(0.0, 1.0), &device);
        let e = encoder(SinglePathInput::Stacked, &device);
        let direct = e.trunk.forward(obs.clone().reshape([2, 9, 20, 20]));
        assert!(max_abs_diff(e.head_input(obs.clone()), direct) < 1e-6);
        let e = encoder(SinglePathInput::NewestFrame, &device);
        let newest = obs.clone().narrow(1, 2, 1).reshape([2, 3, 20, 20]);
        assert!(max_abs_diff(e.head_input(obs.clone()), e.trunk.forward(newest)) < 1e-6);
        let e = encoder(SinglePathInput::Residuals, &device);
        let residuals = Tensor::cat(
            vec![
                obs.clone().narrow(1, 1, 1) - obs.clone().narrow(1, 0, 1),
                obs.clone().narrow(1, 2, 1) - obs.clone().narrow(1, 1, 1),
            ],
            1,
        )
        .reshape([2, 6, 20, 20]);
        assert!(max_abs_diff(e.head_input(obs.clone()), e.trunk.forward(residuals)) < 1e-6);
        assert_eq!(e.forward(obs).dims(), [2, 6]);
    }

    /// Individual frames keep each frame's map apart: changing only the oldest frame
    /// changes only the first map of the head input.
    #[test]
    fn individual_frames_keep_each_frame_apart() {
        let device = Device::flex();
        let e = encoder(SinglePathInput::IndividualFrames, &device);
        let obs = Tensor::<5>::random([1, 3, 3, 20, 20], Distribution::Uniform(0.0, 1.0), &device);
        let changed = Tensor::cat(
            vec![
                obs.clone().narrow(1, 0, 1).mul_scalar(0.5),
                obs.clone().narrow(1, 1, 2),
            ],
            1,
        );
        let (a, b) = (e.head_input(obs), e.head_input(changed));
        assert_eq!(a.dims(), [1, 12, 3, 3]);
        assert!(max_abs_diff(a.clone().narrow(1, 4, 8), b.clone().narrow(1, 4, 8)) < 1e-7);
        assert!(max_abs_diff(a.narrow(1, 0, 4), b.narrow(1, 0, 4)) > 1e-4);
    }
}
