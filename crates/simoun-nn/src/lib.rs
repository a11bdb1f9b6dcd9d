//! Simoun's networks, backend-agnostic on burn 0.22 (the `Device` picks the backend).
//!
//! The encoder of Fig. A1 in two paths: the **motion path** encodes the `k - 1` frame
//! residuals, the **appearance path** encodes each frame with one shared trunk. Between the
//! conv trunks and the FC heads a [`interaction`] module lets the paths exchange structure;
//! a [`fusion`] joins the two 50-d features into the state. [`Actor`] and [`TwinCritic`] are
//! SAC's heads on that state; [`CategoricalActor`] and [`DiscreteTwinCritic`] discrete SAC's.
//!
//! [`single_path`] holds the encodings the paper compares the dual path with (stacked
//! frames, individual frames, Flare's latent flow, either path alone), which the baseline
//! agents use; [`early_fusion`] the conv-fusion two-stream encoder of Sec. 3.8, whose
//! motion stream reads optical flow ([`motion_input`]); [`PixelEncoder`] is any of them.
//!
//! For the SPR baseline (a Rainbow agent, not SAC): the Nature DQN [`nature_cnn`], a
//! [`latent_transition`] model, and a dueling C51 head of [`noisy_linear`] layers
//! ([`distributional_head`]).
//!
//! The layers run through `simoun-kernels`' dispatch functions: host ops with our own
//! backward on flex and ndarray, burn's ops elsewhere. This crate holds networks only.

pub mod actor;
pub mod categorical_actor;
pub mod critic;
pub mod discrete_critic;
pub mod distributional_head;
pub mod dual_path;
pub mod early_fusion;
pub mod fusion;
pub mod head;
pub mod init;
pub mod interaction;
pub mod latent_transition;
pub mod mlp;
pub mod motion_input;
pub mod nature_cnn;
pub mod noisy_linear;
pub mod pixel_encoder;
pub mod single_path;
pub mod trunk;
pub mod valid_conv;

pub use actor::{Actor, ActorConfig, PolicySample};
pub use categorical_actor::{CategoricalActor, CategoricalActorConfig, CategoricalSample};
pub use critic::{TwinCritic, TwinCriticConfig};
pub use discrete_critic::{DiscreteTwinCritic, DiscreteTwinCriticConfig};
pub use distributional_head::{
    DuelingDistributionalHead, DuelingDistributionalHeadConfig, HEAD_GRAD_SCALE, HeadNoise,
};
pub use dual_path::{DualPathConfig, DualPathEncoder, EncoderOutput};
pub use early_fusion::{EarlyFusionConfig, EarlyFusionEncoder};
pub use fusion::{Fusion, FusionKind};
pub use head::{FeatureHead, FeatureHeadConfig};
pub use interaction::{
    AttentionScale, BetaMode, Interaction, InteractionConfig, InteractionKind, InteractionPositions,
};
pub use latent_transition::{LatentTransition, LatentTransitionConfig};
pub use mlp::{Mlp, MlpConfig};
pub use motion_input::{MotionInput, rgb_planes};
pub use nature_cnn::{NatureCnn, NatureCnnConfig, renormalize};
pub use noisy_linear::{FactorisedNoise, NoisyLinear, NoisyLinearConfig};
pub use pixel_encoder::{EncoderArchitecture, PixelEncoder};
pub use simoun_kernels::structure_attention::{AttentionPath, OuterNorm, SoftmaxAxis};
pub use single_path::{SinglePathConfig, SinglePathEncoder, SinglePathInput};
pub use trunk::{ConvTrunk, ConvTrunkConfig};
pub use valid_conv::ValidConv2d;
