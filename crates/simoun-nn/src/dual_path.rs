//! The dual-path encoder: motion on frame residuals, appearance on frames, the interaction
//! between their maps, the two heads and the fusion.

use crate::fusion::{Fusion, FusionKind};
use crate::head::{FeatureHead, FeatureHeadConfig};
use crate::interaction::{BetaMode, Interaction, InteractionConfig, InteractionKind};
use crate::trunk::{ConvTrunk, ConvTrunkConfig};
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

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
    /// How the two features are fused.
    #[config(default = "FusionKind::Concat")]
    pub fusion: FusionKind,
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
            motion_trunk: trunk(3 * (self.frames - 1)),
            appearance_trunk: trunk(3),
            interaction: InteractionConfig::new(self.interaction, self.beta).init(device),
            motion_head: head(),
            appearance_head: head(),
            fusion: Fusion::new(self.fusion, self.feature_dim, device),
            frames: self.frames,
            interaction_kind: self.interaction,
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

/// Motion path on residuals, appearance path on frames, interaction, heads, fusion.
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
    interaction_kind: InteractionKind,
}

impl DualPathEncoder {
    /// Encodes a batch of frame stacks `[B, k, 3, H, W]` with values in `[0, 1]`: the
    /// motion path reads `raw` (never augmented), the appearance path `augmented` (pass
    /// `raw` again for no augmentation).
    pub fn forward(&self, raw: Tensor<5>, augmented: Tensor<5>) -> EncoderOutput {
        let k = self.frames;
        let motion_map = self.motion_trunk.forward(self.residuals(raw));
        // The structural module reads frames t-1 and t; the others need only frame t.
        let used = if self.interaction_kind == InteractionKind::Structural {
            2
        } else {
            1
        };
        let maps = self.appearance_maps(augmented.narrow(1, k - used, used));
        let (motion_map, appearance_map) = self.interaction.forward(motion_map, &maps);
        let motion = self.motion_head.forward(motion_map);
        let appearance = self.appearance_head.forward(appearance_map);
        EncoderOutput {
            state: self.fusion.forward(motion.clone(), appearance.clone()),
            motion,
            appearance,
        }
    }

    /// The appearance feature `f^a_t` alone, equal to [`Self::forward`]'s `appearance`:
    /// the appearance trunk runs on frame `t` only (frame `t-1` and the attention feed the
    /// motion path, see [`Interaction::appearance`]): one trunk of three fewer for
    /// L_con's keys.
    pub fn appearance(&self, raw: Tensor<5>, augmented: Tensor<5>) -> Tensor<2> {
        let motion_map = self.motion_trunk.forward(self.residuals(raw));
        let [_, k, _, _, _] = augmented.dims();
        let current = self
            .appearance_maps(augmented.narrow(1, k - 1, 1))
            .pop()
            .expect("one frame");
        let appearance_map = self.interaction.appearance(motion_map, current);
        self.appearance_head.forward(appearance_map)
    }

    /// The frame residuals `o_i - o_{i-1}` of `[B, k, 3, H, W]` as `[B, 3 (k - 1), H, W]`:
    /// the motion path's input.
    fn residuals(&self, raw: Tensor<5>) -> Tensor<4> {
        let [b, k, c, h, w] = raw.dims();
        assert_eq!(
            k, self.frames,
            "expected stacks of {} frames, got {k}",
            self.frames
        );
        (raw.clone().narrow(1, 1, k - 1) - raw.narrow(1, 0, k - 1)).reshape([b, (k - 1) * c, h, w])
    }

    /// Appearance feature maps of each frame of `[B, n, 3, H, W]`, oldest first, through
    /// the shared trunk in one batch.
    fn appearance_maps(&self, frames: Tensor<5>) -> Vec<Tensor<4>> {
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

    /// Per-frame appearance features `f^a_i` (before any interaction), oldest first: what
    /// the embedding analysis of Table A7 compares with `|f^m_t|`.
    pub fn appearance_frame_features(&self, frames: Tensor<5>) -> Vec<Tensor<2>> {
        self.appearance_maps(frames)
            .into_iter()
            .map(|m| self.appearance_head.forward(m))
            .collect()
    }

    /// The interaction's beta, if it has one (for logging).
    pub fn beta(&self) -> Option<f32> {
        self.interaction.beta().map(|b| b.into_scalar::<f32>())
    }
}
