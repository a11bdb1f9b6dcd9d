//! The dual-path encoder: motion on frame residuals (or optical flow), appearance on
//! frames, the interaction between their maps, the two heads and the fusion.

use crate::fusion::{Fusion, FusionKind};
use crate::head::{FeatureHead, FeatureHeadConfig};
use crate::interaction::{
    AttentionScale, BetaMode, Interaction, InteractionConfig, InteractionKind, InteractionPositions,
};
use crate::motion_input::{MotionInput, rgb_planes};
use crate::trunk::{ConvTrunk, ConvTrunkConfig};
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use simoun_kernels::conv::ConvChoice;
use simoun_kernels::structure_attention::{AttentionPath, OuterNorm, SoftmaxAxis};

/// Builds a [`DualPathEncoder`].
#[derive(Config, Debug)]
pub struct DualPathConfig {
    /// Frames per observation `k` (2, 3 or 4).
    pub frames: usize,
    /// Frame height.
    pub height: usize,
    /// Frame width.
    pub width: usize,
    /// Stride of conv layers 2-4: 1 for DMControl, 2 for driving.
    #[config(default = 1)]
    pub later_stride: usize,
    /// Feature size of each path (50).
    #[config(default = 50)]
    pub feature_dim: usize,
    /// tanh after the LayerNorm (DMControl yes, driving no).
    #[config(default = true)]
    pub tanh: bool,
    /// Interaction between the paths.
    #[config(default = "InteractionKind::Structural")]
    pub interaction: InteractionKind,
    /// Beta of the structural interaction.
    #[config(default = "BetaMode::Learned")]
    pub beta: BetaMode,
    /// Query/key channels of the interaction (`None`: the kind's default).
    #[config(default = "None")]
    pub interaction_key_dim: Option<usize>,
    /// Positions of the interaction's attention (`None`: the kind's default).
    #[config(default = "None")]
    pub interaction_positions: Option<InteractionPositions>,
    /// Score scaling of the interaction's attention (`None`: the kind's default).
    #[config(default = "None")]
    pub interaction_scale: Option<AttentionScale>,
    /// Eq. 4's outer softmax as printed, or the inner maps' mean.
    #[config(default = "OuterNorm::Softmax")]
    pub interaction_outer: OuterNorm,
    /// The axis of Eq. 4's softmaxes.
    #[config(default = "SoftmaxAxis::Keys")]
    pub interaction_axis: SoftmaxAxis,
    /// How the two features are fused.
    #[config(default = "FusionKind::Concat")]
    pub fusion: FusionKind,
    /// The convolution implementation of every conv.
    #[config(default = "ConvChoice::default()")]
    pub conv: ConvChoice,
    /// What the motion path reads: residuals (Simoun) or the frames' optical flow (the
    /// two-stream late fusion of Sec. 3.8).
    #[config(default = "MotionInput::Residuals")]
    pub motion_input: MotionInput,
    /// The structural module's attention implementation.
    #[config(default = "AttentionPath::Auto")]
    pub interaction_attention: AttentionPath,
}

impl DualPathConfig {
    /// The encoder, orthogonally initialised.
    pub fn init(&self, device: &Device) -> DualPathEncoder {
        assert!(
            self.frames >= 2,
            "the motion path needs k >= 2 frames, got {}",
            self.frames
        );
        let trunk = |in_channels| {
            ConvTrunkConfig::new(in_channels)
                .with_later_stride(self.later_stride)
                .with_conv(self.conv)
                .init(device)
        };
        let (h, w) = ConvTrunkConfig::new(3)
            .with_later_stride(self.later_stride)
            .output_size(self.height, self.width);
        let head = || {
            FeatureHeadConfig::new(32 * h * w)
                .with_d_feature(self.feature_dim)
                .with_tanh(self.tanh)
                .init(device)
        };
        DualPathEncoder {
            motion_trunk: trunk(self.motion_input.trunk_channels(self.frames)),
            appearance_trunk: trunk(3),
            interaction: InteractionConfig::new(self.interaction, self.beta)
                .with_key_dim(self.interaction_key_dim)
                .with_positions(self.interaction_positions)
                .with_scale(self.interaction_scale)
                .with_conv(self.conv)
                .with_outer(self.interaction_outer)
                .with_axis(self.interaction_axis)
                .with_attention(self.interaction_attention)
                .init(device),
            motion_head: head(),
            appearance_head: head(),
            fusion: Fusion::new(self.fusion, self.feature_dim, device),
            frames: self.frames,
            motion_input: self.motion_input,
        }
    }

    /// Size of the fused state.
    pub fn state_dim(&self) -> usize {
        Fusion::output_dim(self.fusion, self.feature_dim)
    }
}

/// What the encoder computes for a batch.
#[derive(Debug, Clone)]
pub struct EncoderOutput {
    /// The fused state, `[B, state_dim]`: the input of actor and critic.
    pub state: Tensor<2>,
    /// The motion feature `f^m_t`, `[B, 50]`.
    pub motion: Tensor<2>,
    /// The appearance feature `f^a_t` of the newest frame, `[B, 50]`.
    pub appearance: Tensor<2>,
}

/// Motion path on residuals (or flow), appearance path on frames, interaction, heads,
/// fusion.
#[derive(Module, Debug)]
pub struct DualPathEncoder {
    motion_trunk: ConvTrunk,
    appearance_trunk: ConvTrunk,
    interaction: Interaction,
    motion_head: FeatureHead,
    appearance_head: FeatureHead,
    fusion: Fusion,
    #[module(skip)]
    frames: usize,
    #[module(skip)]
    motion_input: MotionInput,
}

impl DualPathEncoder {
    /// Encodes a batch of frame stacks `[B, k, c, H, W]` with values in `[0, 1]` (`c` = 3,
    /// or 5 with flow planes for a motion path on flow): both paths read the same frames (the RL losses and the actor use clean frames; see
    /// [`Self::appearance`] for an augmented view).
    pub fn forward(&self, obs: Tensor<5>) -> EncoderOutput {
        self.encode(obs, false).0
    }

    /// [`Self::forward`] and the per-frame appearance features `f^a_i` of every frame of
    /// the stack, oldest first, each the appearance head on the frame's own trunk map
    /// (before the interaction, which changes frame `t`'s map only): what the curiosity of
    /// Eq. 13 and the embedding analysis of Table A7 compare with `|f^m_t|`.
    pub fn forward_with_frame_features(&self, obs: Tensor<5>) -> (EncoderOutput, Vec<Tensor<2>>) {
        let (out, frames) = self.encode(obs, true);
        (out, frames.expect("frame features requested"))
    }

    /// The structure masks `(X^m, X^a)` (Eq. 5) the interaction computes for a batch
    /// `[B, k, 3, H, W]`, each `[B, c, h, w]` on the trunk's map grid: Fig. 7 of the
    /// paper. `None` when the encoder has no structural interactive module.
    pub fn structure_masks(&self, obs: Tensor<5>) -> Option<(Tensor<4>, Tensor<4>)> {
        let k = self.frames;
        let motion_map = self.motion_trunk.forward(self.motion_of(obs.clone()));
        let read = self.interaction.frames_read(k);
        let maps = self.appearance_maps(obs.narrow(1, k - read, read));
        self.interaction.structure_masks_of(motion_map, &maps)
    }

    /// Eq. 4's map `X` `[B, N, M]` for a batch `[B, k, 3, H, W]` with the outer
    /// normalisation `outer` (the configured one or the other reading, from the same
    /// weights): what the analysis of its weights reads. `None` when the encoder has no
    /// structural interactive module.
    pub fn structure_map(&self, obs: Tensor<5>, outer: OuterNorm) -> Option<Tensor<3>> {
        let k = self.frames;
        let read = self.interaction.frames_read(k);
        let maps = self.appearance_maps(obs.narrow(1, k - read, read));
        self.interaction.structure_map_of(&maps, outer)
    }

    fn encode(&self, obs: Tensor<5>, with_frames: bool) -> (EncoderOutput, Option<Vec<Tensor<2>>>) {
        let k = self.frames;
        let motion_map = self.motion_trunk.forward(self.motion_of(obs.clone()));
        let read = self.interaction.frames_read(k);
        let used = if with_frames { k } else { read };
        let maps = self.appearance_maps(obs.narrow(1, k - used, used));
        let frames = with_frames.then(|| self.frame_features(&maps));
        let (motion_map, appearance_map) =
            self.interaction.forward(motion_map, &maps[used - read..]);
        let motion = self.motion_head.forward(motion_map);
        let appearance = self.appearance_head.forward(appearance_map);
        let out = EncoderOutput {
            state: self.fusion.forward(motion.clone(), appearance.clone()),
            motion,
            appearance,
        };
        (out, frames)
    }

    /// The appearance feature `f^a_t` of a view `[B, k, 3, H, W]` of the observations
    /// (L_con's augmented query and key views), equal to [`Self::forward`]'s `appearance`
    /// on that view where the interaction does not read the motion map. Where it does
    /// (the gated and cross-attention modules), the motion map comes from the clean
    /// `obs`: an augmented view never reaches the motion path. Only what the feature
    /// depends on runs (no motion trunk for the paper's module).
    pub fn appearance(&self, obs: Tensor<5>, view: Tensor<5>) -> Tensor<2> {
        let k = self.frames;
        let motion_map = self
            .interaction
            .appearance_reads_motion()
            .then(|| self.motion_trunk.forward(self.motion_of(obs)));
        let read = self.interaction.frames_read(k);
        let maps = self.appearance_maps(view.narrow(1, k - read, read));
        let appearance_map = self.interaction.appearance(motion_map, &maps);
        self.appearance_head.forward(appearance_map)
    }

    /// The motion path's input of stacks `[B, k, c, H, W]`: the frame residuals
    /// `o_i - o_{i-1}` as `[B, 3 (k - 1), H, W]`, or the flow between the same frames.
    fn motion_of(&self, raw: Tensor<5>) -> Tensor<4> {
        let k = raw.dims()[1];
        assert_eq!(
            k, self.frames,
            "expected stacks of {} frames, got {k}",
            self.frames
        );
        self.motion_input.of(raw)
    }

    /// Appearance feature maps of each frame of `[B, n, c, H, W]` (its RGB planes), oldest
    /// first, through the shared trunk in one batch.
    fn appearance_maps(&self, frames: Tensor<5>) -> Vec<Tensor<4>> {
        let frames = rgb_planes(frames);
        let [b, n, c, h, w] = frames.dims();
        let maps = self
            .appearance_trunk
            .forward(frames.reshape([b * n, c, h, w]));
        let [_, mc, mh, mw] = maps.dims();
        let maps = maps.reshape([b, n, mc, mh, mw]);
        (0..n)
            .map(|i| maps.clone().narrow(1, i, 1).reshape([b, mc, mh, mw]))
            .collect()
    }

    /// Per-frame appearance features `f^a_i` of frames `[B, n, 3, H, W]` (before any
    /// interaction), oldest first.
    pub fn appearance_frame_features(&self, frames: Tensor<5>) -> Vec<Tensor<2>> {
        self.frame_features(&self.appearance_maps(frames))
    }

    /// The appearance head on each map, in one batched pass.
    fn frame_features(&self, maps: &[Tensor<4>]) -> Vec<Tensor<2>> {
        let b = maps[0].dims()[0];
        let features = self.appearance_head.forward(Tensor::cat(maps.to_vec(), 0));
        (0..maps.len())
            .map(|i| features.clone().narrow(0, i * b, b))
            .collect()
    }

    /// The interaction's beta, if it has one (for logging).
    pub fn beta(&self) -> Option<f32> {
        self.beta_tensor().map(|b| b.into_scalar::<f32>())
    }

    /// The interaction's beta as a `[1]` tensor on the device, if it has one.
    pub fn beta_tensor(&self) -> Option<Tensor<1>> {
        self.interaction.beta()
    }
}
