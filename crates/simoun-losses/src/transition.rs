//! `L_tran` (the motion objective): an action-conditioned transition model predicts the
//! next motion feature (Eq. 2); the target comes from the momentum or the online encoder
//! ([`TransitionTarget`]).

use crate::latent_model::{LatentModel, LatentModelConfig};
use crate::mse;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// Which encoder gives `L_tran`'s target `f^m_{t+1}` (Eq. 2 names the feature, not the
/// encoder).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TransitionTarget {
    /// The momentum encoder's motion feature of the next observation (as SPR and PlayVirtual).
    Momentum,
    /// The online encoder's, detached.
    Online,
}

/// `(z_t, a_t) -> z_{t+1}`.
#[derive(Module, Debug)]
pub struct TransitionModel {
    net: LatentModel,
}

impl TransitionModel {
    /// A model for latents of size `d_latent` and actions of size `action_dim`.
    pub fn new(d_latent: usize, action_dim: usize, d_hidden: usize, device: &Device) -> Self {
        Self {
            net: LatentModelConfig::new(d_latent + action_dim, d_latent)
                .with_d_hidden(d_hidden)
                .init(device),
        }
    }

    /// The predicted next latent.
    pub fn predict(&self, latent: Tensor<2>, action: Tensor<2>) -> Tensor<2> {
        self.net.forward(Tensor::cat(vec![latent, action], 1))
    }

    /// `|| T(z_t, a_t) - sg(z'_{t+1}) ||^2`: the target is detached here, so no gradient
    /// reaches the momentum encoder whatever the caller passes.
    pub fn loss(&self, latent: Tensor<2>, action: Tensor<2>, target_next: Tensor<2>) -> Tensor<1> {
        mse(self.predict(latent, action), target_next.detach())
    }
}
