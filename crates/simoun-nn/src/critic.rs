//! SAC's twin Q networks (clipped double Q-learning).

use crate::mlp::{Mlp, MlpConfig};
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

/// Builds a [`TwinCritic`].
#[derive(Config, Debug)]
pub struct TwinCriticConfig {
    /// State feature size.
    pub d_feature: usize,
    /// Action size.
    pub action_dim: usize,
    /// Hidden size of each MLP.
    #[config(default = 1024)]
    pub d_hidden: usize,
}

impl TwinCriticConfig {
    /// Two independently initialised Q networks.
    pub fn init(&self, device: &Device) -> TwinCritic {
        let mlp = || {
            MlpConfig::new(self.d_feature + self.action_dim, 1)
                .with_d_hidden(self.d_hidden)
                .init(device)
        };
        TwinCritic {
            q1: mlp(),
            q2: mlp(),
        }
    }
}

/// `(features, action) -> (Q1, Q2)`, each `[B, 1]`.
#[derive(Module, Debug)]
pub struct TwinCritic {
    q1: Mlp,
    q2: Mlp,
}

impl TwinCritic {
    /// Both Q values.
    pub fn forward(&self, features: Tensor<2>, action: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let x = Tensor::cat(vec![features, action], 1);
        (self.q1.forward(x.clone()), self.q2.forward(x))
    }
}
