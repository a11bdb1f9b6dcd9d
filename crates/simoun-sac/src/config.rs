//! Every hyperparameter of the agent, with Table A2's DMControl defaults.

use serde::{Deserialize, Serialize};
use simoun_kernels::conv::ConvChoice;
use simoun_losses::{Augmentation, CuriosityKind, CuriosityScale, Similarity, TransitionTarget};
use simoun_nn::{AttentionScale, BetaMode, FusionKind, InteractionKind, InteractionPositions};

/// Which auxiliary terms of Eq. 2 are on (Fig. A5 removes one at a time).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossSwitches {
    /// `L_tran` on the motion feature.
    pub transition: bool,
    /// `L_con` on the appearance feature.
    pub contrastive: bool,
    /// `L_re` on the state.
    pub reward: bool,
}

impl Default for LossSwitches {
    fn default() -> Self {
        Self {
            transition: true,
            contrastive: true,
            reward: true,
        }
    }
}

/// The pixel encoder's shape and variants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderSettings {
    /// Frames per observation `k`.
    pub frames: usize,
    /// Frame height.
    pub height: usize,
    /// Frame width.
    pub width: usize,
    /// Stride of conv layers 2-4 (1 DMControl, 2 driving).
    pub later_stride: usize,
    /// Feature size of each path.
    pub feature_dim: usize,
    /// tanh after the heads' LayerNorm (DMControl only).
    pub tanh: bool,
    /// Interaction between the paths.
    pub interaction: InteractionKind,
    /// Beta of the structural interaction.
    pub beta: BetaMode,
    /// Query/key channels of the interaction (absent: the kind's default, the map's 32
    /// channels for `structural`, 16 for the others).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interaction_key_dim: Option<usize>,
    /// Positions of the interaction's attention, `"full"` or `{ pooled = N }` (absent:
    /// the kind's default, full for `structural`, `{ pooled = 7 }` for the others).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interaction_positions: Option<InteractionPositions>,
    /// Score scaling, `"none"` or `"sqrt-d"` (absent: the kind's default, none for
    /// `structural`, `sqrt-d` for the others).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interaction_scale: Option<AttentionScale>,
    /// Fusion of the two features.
    pub fusion: FusionKind,
    /// The convolution implementation of every conv and of the random-conv augmentation
    /// (`{ implementation = "auto" | "burn", direct_kernels = true | false }`).
    #[serde(default)]
    pub conv: ConvChoice,
}

impl EncoderSettings {
    /// The paper's DMControl encoder for `k` frames of `size x size`.
    pub fn dmc(frames: usize, size: usize) -> Self {
        Self {
            frames,
            height: size,
            width: size,
            later_stride: 1,
            feature_dim: 50,
            tanh: true,
            interaction: InteractionKind::Structural,
            beta: BetaMode::Learned,
            interaction_key_dim: None,
            interaction_positions: None,
            interaction_scale: None,
            fusion: FusionKind::Concat,
            conv: ConvChoice::default(),
        }
    }
}

/// The agent's hyperparameters (Table A2, DMControl column, and CURL's where the paper is
/// silent: the target momenta and Adam's betas).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentConfig {
    /// Discount.
    pub discount: f64,
    /// Critic (and encoder) learning rate.
    pub critic_lr: f64,
    /// Actor learning rate.
    pub actor_lr: f64,
    /// log alpha learning rate (1e-4 DMControl, 1e-3 driving).
    pub alpha_lr: f64,
    /// Learning rate of the auxiliary models (transition, reward, contrastive W, curiosity).
    pub aux_lr: f64,
    /// Adam's beta1 for actor, critic and auxiliaries.
    pub adam_beta1: f32,
    /// Adam's beta1 for log alpha (CURL: 0.5).
    pub alpha_beta1: f32,
    /// Initial alpha.
    pub init_temperature: f64,
    /// Actor and alpha update every this many updates.
    pub actor_update_every: u64,
    /// Target networks update every this many updates.
    pub target_update_every: u64,
    /// Momentum of the target critic.
    pub critic_tau: f64,
    /// Momentum of the target encoder.
    pub encoder_tau: f64,
    /// Hidden size of actor and critic MLPs.
    pub hidden_dim: usize,
    /// Hidden size of the transition and reward models.
    pub aux_hidden_dim: usize,
    /// The auxiliary losses.
    pub losses: LossSwitches,
    /// Which encoder gives L_tran's target `f^m_{t+1}`.
    #[serde(default = "default_transition_target")]
    pub transition_target: TransitionTarget,
    /// L_con's similarity: `bilinear` (CURL) or `dot` (Eq. 3 as printed).
    #[serde(default = "default_similarity")]
    pub contrastive_similarity: Similarity,
    /// Augmentation of L_con's views (never of the RL losses' frames).
    pub augmentation: Augmentation,
    /// Intrinsic reward.
    pub curiosity: CuriosityKind,
    /// Normalisation of the intrinsic reward: `max-ratio` (Eq. 13) or `rms`.
    #[serde(default = "default_curiosity_scale")]
    pub curiosity_scale: CuriosityScale,
    /// Curiosity temperature `C`.
    pub curiosity_c: f64,
    /// Curiosity decay `lambda` per env step.
    pub curiosity_lambda: f64,
    /// The pixel encoder; `None` runs plain SAC on state vectors.
    pub encoder: Option<EncoderSettings>,
}

impl AgentConfig {
    /// Simoun on DMControl pixels: `k` frames of `size x size`.
    pub fn simoun_dmc(frames: usize, size: usize) -> Self {
        Self {
            discount: 0.99,
            critic_lr: 1e-3,
            actor_lr: 1e-3,
            alpha_lr: 1e-4,
            aux_lr: 1e-3,
            adam_beta1: 0.9,
            alpha_beta1: 0.5,
            init_temperature: 0.1,
            actor_update_every: 2,
            target_update_every: 2,
            critic_tau: 0.01,
            encoder_tau: 0.05,
            hidden_dim: 1024,
            aux_hidden_dim: 512,
            losses: LossSwitches::default(),
            transition_target: default_transition_target(),
            contrastive_similarity: default_similarity(),
            augmentation: Augmentation::Conv,
            curiosity: CuriosityKind::Simoun,
            curiosity_scale: default_curiosity_scale(),
            curiosity_c: 0.2,
            curiosity_lambda: 2e-5,
            encoder: Some(EncoderSettings::dmc(frames, size)),
        }
    }

    /// Plain SAC on state vectors (the RL core alone), with the same SAC settings.
    pub fn state_sac() -> Self {
        Self {
            losses: LossSwitches {
                transition: false,
                contrastive: false,
                reward: false,
            },
            augmentation: Augmentation::None,
            curiosity: CuriosityKind::None,
            encoder: None,
            ..Self::simoun_dmc(3, 84)
        }
    }
}

fn default_transition_target() -> TransitionTarget {
    TransitionTarget::Momentum
}

fn default_similarity() -> Similarity {
    Similarity::Bilinear
}

fn default_curiosity_scale() -> CuriosityScale {
    CuriosityScale::MaxRatio
}

/// A configuration value the agent cannot run with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid agent config `{field}`: {reason}")]
pub struct ConfigError {
    /// The field, as written in a config file.
    pub field: &'static str,
    /// What was expected.
    pub reason: String,
}

impl AgentConfig {
    /// Checks ranges that would otherwise fail deep inside an update.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let err = |field, reason: &str| {
            Err(ConfigError {
                field,
                reason: reason.into(),
            })
        };
        if !(0.0..=1.0).contains(&self.discount) {
            return err("discount", "must be in [0, 1]");
        }
        for (field, v) in [
            ("critic_tau", self.critic_tau),
            ("encoder_tau", self.encoder_tau),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return err(field, "must be in [0, 1]");
            }
        }
        for (field, v) in [
            ("critic_lr", self.critic_lr),
            ("actor_lr", self.actor_lr),
            ("alpha_lr", self.alpha_lr),
            ("aux_lr", self.aux_lr),
            ("init_temperature", self.init_temperature),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return err(field, "must be a positive number");
            }
        }
        for (field, v) in [
            ("hidden_dim", self.hidden_dim),
            ("aux_hidden_dim", self.aux_hidden_dim),
        ] {
            if v == 0 {
                return err(field, "must be at least 1");
            }
        }
        if !(self.curiosity_c > 0.0 && self.curiosity_c.is_finite()) {
            return err("curiosity_c", "must be a positive number");
        }
        if !(self.curiosity_lambda >= 0.0 && self.curiosity_lambda.is_finite()) {
            return err("curiosity_lambda", "must be a non-negative number");
        }
        for (field, v) in [
            ("adam_beta1", self.adam_beta1),
            ("alpha_beta1", self.alpha_beta1),
        ] {
            if !(0.0..1.0).contains(&v) {
                return err(field, "must be in [0, 1)");
            }
        }
        if self.encoder.is_none() {
            // State SAC has no features for these: refuse them instead of dropping them.
            let on = [
                ("losses.transition", self.losses.transition),
                ("losses.contrastive", self.losses.contrastive),
                ("losses.reward", self.losses.reward),
                ("augmentation", self.augmentation != Augmentation::None),
                ("curiosity", self.curiosity != CuriosityKind::None),
            ];
            if let Some((field, _)) = on.iter().find(|(_, on)| *on) {
                return err(
                    field,
                    "needs the pixel encoder; a state run (no `encoder`) is plain SAC, so \
                     turn it off",
                );
            }
        }
        if self.actor_update_every == 0 || self.target_update_every == 0 {
            return err(
                "actor_update_every/target_update_every",
                "must be at least 1",
            );
        }
        if let Some(e) = &self.encoder {
            if !(2..=8).contains(&e.frames) {
                return err("encoder.frames", "the motion path needs 2 to 8 frames");
            }
            if e.height < 16 || e.width < 16 {
                return err("encoder.height/width", "frames must be at least 16x16");
            }
            if e.later_stride == 0 {
                return err("encoder.later_stride", "must be at least 1");
            }
            let trunk = simoun_nn::ConvTrunkConfig::new(3).with_later_stride(e.later_stride);
            if trunk.checked_output_size(e.height, e.width).is_none() {
                return err(
                    "encoder.later_stride",
                    &format!(
                        "{}x{} frames leave no positions after the trunk at stride {} (a 3x3 \
                         stride-2 layer, then three 3x3 layers at this stride); use 1 or \
                         larger frames",
                        e.height, e.width, e.later_stride
                    ),
                );
            }
            if e.feature_dim == 0 {
                return err("encoder.feature_dim", "must be at least 1");
            }
            if e.interaction_key_dim == Some(0) {
                return err("encoder.interaction_key_dim", "must be at least 1");
            }
            if e.interaction_positions == Some(InteractionPositions::Pooled(0)) {
                return err(
                    "encoder.interaction_positions",
                    "pooled size must be at least 1",
                );
            }
        }
        Ok(())
    }
}
