//! Discrete SAC's twin Q networks: one Q value per action from the state.

use crate::mlp::{Mlp, MlpConfig};
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

/// Builds a [`DiscreteTwinCritic`].
#[derive(Config, Debug)]
pub struct DiscreteTwinCriticConfig {
    /// State feature size.
    pub d_feature: usize,
    /// Number of actions.
    pub n_actions: usize,
    /// Hidden size of each MLP.
    #[config(default = 1024)]
    pub d_hidden: usize,
}

impl DiscreteTwinCriticConfig {
    /// Two independently initialised Q networks.
    pub fn init(&self, device: &Device) -> DiscreteTwinCritic {
        let mlp = || {
            MlpConfig::new(self.d_feature, self.n_actions)
                .with_d_hidden(self.d_hidden)
                .init(device)
        };
        DiscreteTwinCritic {
            q1: mlp(),
            q2: mlp(),
        }
    }
}

/// `features -> (Q1(s, .), Q2(s, .))`, each `[B, A]`.
#[derive(Module, Debug)]
pub struct DiscreteTwinCritic {
    q1: Mlp,
    q2: Mlp,
}

impl DiscreteTwinCritic {
    /// Both networks' Q values of every action.
    pub fn forward(&self, features: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        (self.q1.forward(features.clone()), self.q2.forward(features))
    }

    /// Both Q values of the one-hot `action` taken, each `[B, 1]`.
    pub fn taken(&self, features: Tensor<2>, action: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let (q1, q2) = self.forward(features);
        ((q1 * action.clone()).sum_dim(1), (q2 * action).sum_dim(1))
    }
}
