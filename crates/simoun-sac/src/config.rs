//! Every hyperparameter of the agent, with Table A2's DMControl defaults.

use serde::{Deserialize, Serialize};
use simoun_kernels::conv::ConvChoice;
use simoun_losses::{
    Augmentation, ContrastivePairing, CuriosityKind, CuriosityScale, Similarity,
    TransitionReduction, TransitionTarget,
};
use simoun_nn::{
    AttentionPath, AttentionScale, BetaMode, EncoderArchitecture, FusionKind, InteractionKind,
    InteractionPositions, MotionInput, OuterNorm, SoftmaxAxis,
};

/// Augmentation of the frames the RL losses (`L_Q`, `L_pi`) and every auxiliary loss
/// read, as the baselines use it; Simoun trains its RL losses on clean frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RlAugmentation {
    /// Clean frames (Simoun, pixel SAC).
    #[default]
    None,
    /// DrQ's random shift: pad 4 with replicated borders, crop back at a random offset.
    Shift,
    /// CURL's random crop from frames stored larger than the encoder's input (render 100,
    /// crop 84); acting and evaluation see the center crop.
    Crop,
}

/// Which state the actor and the temperature step on (the paper is silent).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActorState {
    /// The observation encoded again after the critic's step, by the updated encoder,
    /// detached: CURL's, DrQ's and SAC-AE's `actor(obs, detach_encoder=True)`.
    #[default]
    ReEncoded,
    /// The state the critic's step read (encoded before that step), detached: one
    /// encoder pass fewer.
    BeforeCriticStep,
}

/// Which features the actor reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActorHead {
    /// The critic's state (its encoder's head), detached: CURL's and SAC-AE's code, and
    /// Simoun's (the paper feeds one state to the actor and the critic).
    #[default]
    Critic,
    /// A FC + LayerNorm (+ tanh) head of the actor's own on the critic encoder's detached
    /// conv map, trained by the actor's loss alone: DrQ's code (`drq.py`: the actor's
    /// encoder ties its convs to the critic's, `detach_encoder=True`). Single-path
    /// encoders only.
    Own,
}

/// SVEA's weights (Hansen et al. 2021): `alpha` on the Q loss of the (shifted) frames,
/// `beta` on that of their strongly augmented copy, one pass over the mixed batch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SveaWeights {
    /// Weight of the Q loss on the first view.
    pub alpha: f64,
    /// Weight of the Q loss on its strongly augmented copy.
    pub beta: f64,
}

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
    /// Which encoder: `dual-path` (Simoun, the default when absent), a single-path
    /// encoding (`stacked`, `individual-frames`, `latent-flow`, `motion-path`,
    /// `appearance-path`, `temporal-shift`) for the baselines, Fig. 6 and Fig. A11b, or
    /// `early-fusion` (Fig. A11b).
    #[serde(default, skip_serializing_if = "is_default")]
    pub architecture: EncoderArchitecture,
    /// Channels of every conv layer of a single-path encoder (absent: 32; Fig. 6 right's
    /// capacity variant doubles them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channels: Option<usize>,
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
    /// **[R]** Eq. 4's outer softmax: `"softmax"` as printed (absent), or `"mean"`, the
    /// sum of the inner maps over the key frames (a renormalisation that keeps their
    /// sharpness). The structural module only.
    #[serde(default, skip_serializing_if = "is_default")]
    pub interaction_outer: OuterNorm,
    /// **[R]** The axis Eq. 4's softmaxes normalise: `"keys"` (absent; each query
    /// position's distribution over the key frame's positions) or `"queries"` (SAGAN's
    /// other reading; burn's composed ops, slower on the CPU). The structural module only.
    #[serde(default, skip_serializing_if = "is_default")]
    pub interaction_axis: SoftmaxAxis,
    /// Fusion of the two features.
    pub fusion: FusionKind,
    /// The convolution implementation of every conv and of the random-conv augmentation
    /// (`{ implementation = "auto" | "burn", direct_kernels = true | false }`).
    #[serde(default)]
    pub conv: ConvChoice,
    /// **[R]** What the motion path reads: `"residuals"` (absent; Simoun) or
    /// `"optical-flow"`, the Farnebäck flow stored beside each frame (Sec. 3.8's late and
    /// early fusion). `dual-path` and `early-fusion` only.
    #[serde(default, skip_serializing_if = "is_default")]
    pub motion_input: MotionInput,
    /// The structural module's attention implementation: `"auto"` (absent; the host op on
    /// the CPU backends, the fused kernels on the GPU ones), `"one-map"` (burn's ops with
    /// our backward, which keeps one map) or `"composed"` (burn's composition, which keeps
    /// every intermediate map for backward); the last two for comparisons.
    #[serde(default, skip_serializing_if = "is_default")]
    pub interaction_attention: AttentionPath,
}

impl EncoderSettings {
    /// Planes per stored frame: 3 (RGB), or 5 when the motion path reads the flow.
    pub fn frame_channels(&self) -> usize {
        self.motion_input.frame_channels()
    }

    /// The paper's DMControl encoder for `k` frames of `size x size`.
    pub fn dmc(frames: usize, size: usize) -> Self {
        Self {
            architecture: EncoderArchitecture::DualPath,
            channels: None,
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
            interaction_outer: OuterNorm::Softmax,
            interaction_axis: SoftmaxAxis::Keys,
            fusion: FusionKind::Concat,
            conv: ConvChoice::default(),
            motion_input: MotionInput::Residuals,
            interaction_attention: AttentionPath::Auto,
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
    /// Discrete actions only (Atari): the temperature's target entropy as a fraction of
    /// the uniform policy's `ln |A|` (Christodoulou 2019: 0.98).
    #[serde(default = "default_discrete_target_entropy_ratio")]
    pub discrete_target_entropy_ratio: f64,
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
    /// L_tran's reduction: `squared-norm` (Eq. 2 as printed) or `mean` (over elements).
    #[serde(default)]
    pub transition_reduction: TransitionReduction,
    /// L_con's similarity: `bilinear` (CURL) or `dot` (Eq. 3 as printed).
    #[serde(default = "default_similarity")]
    pub contrastive_similarity: Similarity,
    /// L_con's pairs: `clean-anchor` (Eq. 3 as printed) or `augmented-views` (CURL).
    #[serde(default)]
    pub contrastive_pairing: ContrastivePairing,
    /// The state `L_pi` and alpha's loss read: `re-encoded` by the encoder the critic's
    /// step updated (CURL, DrQ) or `before-critic-step`.
    #[serde(default)]
    pub actor_state: ActorState,
    /// The features the actor reads: `critic` (the critic's state, detached) or `own`
    /// (DrQ: a head of its own on the critic's detached conv map).
    #[serde(default, skip_serializing_if = "is_default")]
    pub actor_head: ActorHead,
    /// Every this many updates, Eq. 4's map on a few of the batch's states against the
    /// uniform map (`train.csv`'s `structure_entropy`, `structure_peak`); 0: never.
    #[serde(
        default = "default_structure_diagnostics_every",
        skip_serializing_if = "is_default_structure_diagnostics_every"
    )]
    pub structure_diagnostics_every: u64,
    /// Every this many updates, the gradient norm each loss puts on the encoder
    /// (`train.csv`'s `grad_norm_*`: one backward pass per loss); 0: never.
    #[serde(
        default = "default_gradient_diagnostics_every",
        skip_serializing_if = "is_default_gradient_diagnostics_every"
    )]
    pub gradient_diagnostics_every: u64,
    /// Augmentation of L_con's views.
    pub augmentation: Augmentation,
    /// Augmentation of the frames the RL losses see: `none` (Simoun: clean frames),
    /// `shift` (DrQ, SVEA) or `crop` (CURL: random crops of larger stored frames, the
    /// center crop for acting).
    #[serde(default, skip_serializing_if = "is_default")]
    pub rl_augmentation: RlAugmentation,
    /// DrQ's K: augmented views of the next observations the critic's target is
    /// averaged over (1 when absent).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub target_augmentations: usize,
    /// DrQ's M: augmented views of the observations the Q loss is averaged over (1 when
    /// absent).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub q_augmentations: usize,
    /// SVEA: the Q loss also on a strongly augmented copy (random conv) of the first
    /// view, weighted as SVEA's alpha and beta (absent: off).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub svea: Option<SveaWeights>,
    /// Intrinsic reward.
    pub curiosity: CuriosityKind,
    /// Normalisation of the intrinsic reward: `max-ratio` (Eq. 13) or `rms`.
    #[serde(default = "default_curiosity_scale")]
    pub curiosity_scale: CuriosityScale,
    /// Curiosity temperature `C`.
    pub curiosity_c: f64,
    /// Curiosity decay `lambda` per env step.
    pub curiosity_lambda: f64,
    /// The value `r^e_max` of Eq. 13 starts from (1: DMControl's largest reward per env
    /// step), so that the bonus is on before the first extrinsic reward.
    #[serde(default = "default_curiosity_extrinsic_max_init")]
    pub curiosity_extrinsic_max_init: f64,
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
            discrete_target_entropy_ratio: default_discrete_target_entropy_ratio(),
            actor_update_every: 2,
            target_update_every: 2,
            critic_tau: 0.01,
            encoder_tau: 0.05,
            hidden_dim: 1024,
            aux_hidden_dim: 512,
            losses: LossSwitches::default(),
            transition_target: default_transition_target(),
            transition_reduction: TransitionReduction::SquaredNorm,
            contrastive_similarity: default_similarity(),
            contrastive_pairing: ContrastivePairing::CleanAnchor,
            actor_state: ActorState::ReEncoded,
            actor_head: ActorHead::Critic,
            structure_diagnostics_every: default_structure_diagnostics_every(),
            gradient_diagnostics_every: default_gradient_diagnostics_every(),
            augmentation: Augmentation::Conv,
            rl_augmentation: RlAugmentation::None,
            target_augmentations: 1,
            q_augmentations: 1,
            svea: None,
            curiosity: CuriosityKind::Simoun,
            curiosity_scale: default_curiosity_scale(),
            curiosity_c: 0.2,
            curiosity_lambda: 2e-5,
            curiosity_extrinsic_max_init: default_curiosity_extrinsic_max_init(),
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

fn default_discrete_target_entropy_ratio() -> f64 {
    0.98
}

fn is_default<T: Default + PartialEq>(value: &T) -> bool {
    *value == T::default()
}

fn one() -> usize {
    1
}

fn is_one(n: &usize) -> bool {
    *n == 1
}

fn default_transition_target() -> TransitionTarget {
    TransitionTarget::Momentum
}

fn default_structure_diagnostics_every() -> u64 {
    100
}

fn is_default_structure_diagnostics_every(v: &u64) -> bool {
    *v == default_structure_diagnostics_every()
}

fn default_gradient_diagnostics_every() -> u64 {
    1000
}

fn is_default_gradient_diagnostics_every(v: &u64) -> bool {
    *v == default_gradient_diagnostics_every()
}

fn default_similarity() -> Similarity {
    Similarity::Bilinear
}

fn default_curiosity_extrinsic_max_init() -> f64 {
    1.0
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
        let ratio = self.discrete_target_entropy_ratio;
        if !(ratio > 0.0 && ratio <= 1.0) {
            return err(
                "discrete_target_entropy_ratio",
                "must be in (0, 1]: a fraction of the uniform policy's entropy",
            );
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
        let start = self.curiosity_extrinsic_max_init;
        if !(start >= 0.0 && start.is_finite()) {
            return err(
                "curiosity_extrinsic_max_init",
                "must be a non-negative number (0: no bonus before the first reward)",
            );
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
        self.validate_augmentations()?;
        if self.actor_head == ActorHead::Own {
            let single_path = self
                .encoder
                .as_ref()
                .is_some_and(|e| e.architecture.single_path_input().is_some());
            if !single_path {
                return err(
                    "actor_head",
                    "`own` puts a head on a single-path encoder's conv map (DrQ's actor); \
                     this agent has no single-path encoder, so use `critic`",
                );
            }
            if self.actor_state != ActorState::ReEncoded {
                return err(
                    "actor_head",
                    "`own` reads the conv map encoded after the critic's step; set \
                     actor_state = \"re-encoded\" or actor_head = \"critic\"",
                );
            }
        }
        if let Some(e) = &self.encoder {
            self.validate_architecture(e)?;
            if e.frames > 8 || (e.architecture == EncoderArchitecture::DualPath && e.frames < 2) {
                return err("encoder.frames", "the motion path needs 2 to 8 frames");
            }
            if e.frames == 0 {
                return err("encoder.frames", "must be 1 to 8");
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

impl AgentConfig {
    /// DrQ's and SVEA's keys need an augmentation of the RL frames to mean anything.
    fn validate_augmentations(&self) -> Result<(), ConfigError> {
        let err = |field, reason: String| Err(ConfigError { field, reason });
        for (field, n) in [
            ("target_augmentations", self.target_augmentations),
            ("q_augmentations", self.q_augmentations),
        ] {
            if n == 0 || n > 8 {
                return err(field, format!("must be 1 to 8, got {n}"));
            }
            if n > 1 && self.rl_augmentation == RlAugmentation::None {
                return err(
                    field,
                    format!(
                        "{n} views of clean frames would be {n} copies of one; set \
                         rl_augmentation = \"shift\" or \"crop\" (DrQ) or use 1"
                    ),
                );
            }
        }
        if let Some(w) = &self.svea {
            for (field, v) in [("svea.alpha", w.alpha), ("svea.beta", w.beta)] {
                if !(v >= 0.0 && v.is_finite()) {
                    return err(field, format!("must be a non-negative number, got {v}"));
                }
            }
            if self.q_augmentations != 1 {
                return err(
                    "svea",
                    "SVEA mixes one view with its strongly augmented copy; set \
                     q_augmentations = 1"
                        .into(),
                );
            }
        }
        if self.encoder.is_none()
            && (self.rl_augmentation != RlAugmentation::None || self.svea.is_some())
        {
            return err(
                "rl_augmentation/svea",
                "augment frames, so a state run (no `encoder`) cannot use them".into(),
            );
        }
        Ok(())
    }

    /// A single-path encoder (and the early fusion, whose streams meet inside the trunk)
    /// has no paths to interact or fuse and no per-frame appearance features, and only a
    /// two-stream encoder has a motion path to feed flow: refuse the keys that would
    /// silently do nothing.
    fn validate_architecture(&self, e: &EncoderSettings) -> Result<(), ConfigError> {
        let err = |field, reason: String| Err(ConfigError { field, reason });
        if e.channels == Some(0) {
            return err("encoder.channels", "must be at least 1".into());
        }
        let eq4_reading = [
            (
                "encoder.interaction_outer",
                e.interaction_outer != OuterNorm::default(),
            ),
            (
                "encoder.interaction_axis",
                e.interaction_axis != SoftmaxAxis::default(),
            ),
            (
                "encoder.interaction_attention",
                e.interaction_attention != AttentionPath::default(),
            ),
        ];
        if let Some((field, _)) = eq4_reading.iter().find(|(_, set)| *set)
            && (e.architecture != EncoderArchitecture::DualPath
                || e.interaction != InteractionKind::Structural)
        {
            return err(
                field,
                "reads Eq. 4 of the structural module; set encoder.interaction = \
                 \"structural\" on the dual path, or leave it out"
                    .into(),
            );
        }
        let two_stream = matches!(
            e.architecture,
            EncoderArchitecture::DualPath | EncoderArchitecture::EarlyFusion
        );
        if e.motion_input != MotionInput::Residuals && !two_stream {
            return err(
                "encoder.motion_input",
                format!(
                    "feeds a motion path: it needs architecture \"dual-path\" or \
                     \"early-fusion\", not {:?}",
                    e.architecture
                ),
            );
        }
        if two_stream && e.channels.is_some_and(|c| c != 32) {
            return err(
                "encoder.channels",
                "the two-stream trunks have 32 channels (the dual path's interaction and \
                 the early fusion's 1x1 conv are built for them); channels applies to \
                 single-path architectures"
                    .into(),
            );
        }
        if e.architecture == EncoderArchitecture::DualPath {
            return Ok(());
        }
        let name = format!("{:?}", e.architecture);
        if e.interaction != InteractionKind::None {
            return err(
                "encoder.interaction",
                format!(
                    "the {name} architecture has one path, so nothing interacts; set \
                     encoder.interaction = \"none\""
                ),
            );
        }
        if e.fusion != FusionKind::Concat {
            return err(
                "encoder.fusion",
                format!("the {name} architecture has one feature to fuse; use \"concat\""),
            );
        }
        if matches!(
            self.curiosity,
            CuriosityKind::Simoun | CuriosityKind::SimounPredictorR1
        ) {
            return err(
                "curiosity",
                format!(
                    "Simoun's curiosity compares the motion path with the appearance \
                     path's per-frame features, which the {name} architecture does not \
                     have; use none, icm or ficm"
                ),
            );
        }
        let min_frames = match e.architecture {
            EncoderArchitecture::LatentFlow
            | EncoderArchitecture::MotionPath
            | EncoderArchitecture::EarlyFusion => 2,
            _ => 1,
        };
        if e.frames < min_frames {
            return err(
                "encoder.frames",
                format!("the {name} architecture needs at least {min_frames} frames"),
            );
        }
        Ok(())
    }
}
