//! SAC's actor: a diagonal Gaussian squashed by tanh.

use crate::mlp::{Mlp, MlpConfig};
use burn::config::Config;
use burn::module::Module;
use burn::tensor::activation::softplus;
use burn::tensor::{Device, Distribution, Tensor};

/// Builds an [`Actor`].
#[derive(Config, Debug)]
pub struct ActorConfig {
    /// State feature size.
    pub d_feature: usize,
    /// Action size.
    pub action_dim: usize,
    /// Hidden size of the MLP.
    #[config(default = 1024)]
    pub d_hidden: usize,
    /// Lower bound of log std (CURL: -10).
    #[config(default = -10.0)]
    pub log_std_min: f64,
    /// Upper bound of log std (CURL: 2).
    #[config(default = 2.0)]
    pub log_std_max: f64,
}

impl ActorConfig {
    /// The actor.
    pub fn init(&self, device: &Device) -> Actor {
        Actor {
            mlp: MlpConfig::new(self.d_feature, 2 * self.action_dim)
                .with_d_hidden(self.d_hidden)
                .init(device),
            action_dim: self.action_dim,
            log_std_min: self.log_std_min,
            log_std_max: self.log_std_max,
        }
    }
}

/// `features -> (mean, log_std)` of a Gaussian whose samples are squashed by tanh.
#[derive(Module, Debug)]
pub struct Actor {
    mlp: Mlp,
    #[module(skip)]
    action_dim: usize,
    #[module(skip)]
    log_std_min: f64,
    #[module(skip)]
    log_std_max: f64,
}

/// A sampled action with its log-probability under the squashed Gaussian.
#[derive(Debug, Clone)]
pub struct PolicySample {
    /// `tanh(mean + std * eps)`, `[B, A]`.
    pub action: Tensor<2>,
    /// `log pi(action | state)`, `[B, 1]`.
    pub log_prob: Tensor<2>,
    /// `tanh(mean)`, the deterministic action used for evaluation, `[B, A]`.
    pub mean_action: Tensor<2>,
}

impl Actor {
    /// Mean and log std (bounded smoothly into `[log_std_min, log_std_max]`).
    pub fn distribution(&self, features: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let out = self.mlp.forward(features);
        let mean = out.clone().narrow(1, 0, self.action_dim);
        let raw = out.narrow(1, self.action_dim, self.action_dim).tanh();
        let span = self.log_std_max - self.log_std_min;
        let log_std = raw
            .add_scalar(1.0)
            .mul_scalar(0.5 * span)
            .add_scalar(self.log_std_min);
        (mean, log_std)
    }

    /// Samples with noise `eps ~ N(0, I)` drawn on the features' device.
    pub fn sample(&self, features: Tensor<2>) -> PolicySample {
        let device = features.device();
        let (mean, log_std) = self.distribution(features);
        let eps = Tensor::random(mean.shape(), Distribution::Normal(0.0, 1.0), &device);
        Self::squash(mean, log_std, eps)
    }

    /// The squashed sample for given noise: `a = tanh(u)`, `u = mean + std eps`, and
    /// `log pi(a) = sum_i [log N(u_i; mean_i, std_i) - log(1 - tanh(u_i)^2)]`, the last
    /// term computed stably as `2 (log 2 - u - softplus(-2u))`.
    pub fn squash(mean: Tensor<2>, log_std: Tensor<2>, eps: Tensor<2>) -> PolicySample {
        let u = mean.clone() + log_std.clone().exp() * eps.clone();
        let gaussian = (eps.square().mul_scalar(-0.5) - log_std)
            .sub_scalar(0.5 * (2.0 * std::f64::consts::PI).ln());
        let log_det = (u.clone().neg().add_scalar(std::f64::consts::LN_2)
            - softplus(u.clone().mul_scalar(-2.0), 1.0))
        .mul_scalar(2.0);
        let log_prob = (gaussian - log_det).sum_dim(1);
        PolicySample {
            action: u.tanh(),
            log_prob,
            mean_action: mean.tanh(),
        }
    }
}
