//! The auxiliary models of Eq. 14 in one module: one optimizer step and one snapshot
//! entry cover them, and a new auxiliary loss is one field here.

use burn::module::Module;
use simoun_losses::{Contrastive, Curiosity, RewardModel, TransitionModel};

/// `G` of L_tran, `R` of L_re, L_con's head and the curiosity's models (each absent when
/// its loss is off).
#[derive(Module, Debug)]
pub struct Auxiliary {
    /// L_tran's transition model `G`.
    pub transition: Option<TransitionModel>,
    /// L_re's reward model `R`.
    pub reward: Option<RewardModel>,
    /// L_con's similarity head.
    pub contrastive: Option<Contrastive>,
    /// The intrinsic-reward models (none for Eq. 13).
    pub curiosity: Curiosity,
}
