//! Discrete SAC's actor (Christodoulou 2019): a categorical policy over the actions.

use crate::mlp::{Mlp, MlpConfig};
use burn::config::Config;
use burn::module::Module;
use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Distribution, Tensor};

/// Builds a [`CategoricalActor`].
#[derive(Config, Debug)]
pub struct CategoricalActorConfig {
    /// State feature size.
    pub d_feature: usize,
    /// Number of actions.
    pub n_actions: usize,
    /// Hidden size of the MLP.
    #[config(default = 1024)]
    pub d_hidden: usize,
}

impl CategoricalActorConfig {
    /// The actor.
    pub fn init(&self, device: &Device) -> CategoricalActor {
        CategoricalActor {
            mlp: MlpConfig::new(self.d_feature, self.n_actions)
                .with_d_hidden(self.d_hidden)
                .init(device),
            n_actions: self.n_actions,
        }
    }
}

/// `features -> logits` of a categorical distribution over the actions.
#[derive(Module, Debug)]
pub struct CategoricalActor {
    mlp: Mlp,
    #[module(skip)]
    n_actions: usize,
}

/// The policy at a batch of states, with a sampled and the greedy action, both one-hot.
#[derive(Debug, Clone)]
pub struct CategoricalSample {
    /// `pi(a | s)` of every action, `[B, A]`.
    pub probs: Tensor<2>,
    /// `log pi(a | s)` of every action, `[B, A]`.
    pub log_probs: Tensor<2>,
    /// An action drawn from `pi`, one-hot, `[B, A]`.
    pub action: Tensor<2>,
    /// The most probable action, one-hot, `[B, A]` (evaluation).
    pub greedy_action: Tensor<2>,
}

impl CategoricalActor {
    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// The policy's probabilities and a sample drawn with Gumbel noise from the features'
    /// device generator (`argmax(logits + g)`, `g = -ln(-ln u)`, is a draw from `pi`).
    pub fn sample(&self, features: Tensor<2>) -> CategoricalSample {
        let device = features.device();
        let logits = self.mlp.forward(features);
        let log_probs = log_softmax(logits, 1);
        let u = Tensor::random(
            log_probs.shape(),
            Distribution::Uniform(1e-12, 1.0),
            &device,
        );
        let gumbel = u.log().neg().log().neg();
        let detached = log_probs.clone().detach();
        CategoricalSample {
            probs: log_probs.clone().exp(),
            action: one_hot(detached.clone() + gumbel, self.n_actions),
            greedy_action: one_hot(detached, self.n_actions),
            log_probs,
        }
    }
}

/// The one-hot vector of each row's largest entry.
fn one_hot(scores: Tensor<2>, n: usize) -> Tensor<2> {
    let [b, _] = scores.dims();
    scores.argmax(1).reshape([b]).float().one_hot(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_follow_the_policy_and_greedy_is_its_mode() {
        let device = Device::flex();
        device.seed(3);
        let actor = CategoricalActorConfig::new(4, 3)
            .with_d_hidden(8)
            .init(&device);
        let features = Tensor::<2>::ones([1, 4], &device).repeat_dim(0, 4000);
        let s = actor.sample(features);
        let probs = s
            .probs
            .clone()
            .narrow(0, 0, 1)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert!((probs.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        let counts = s
            .action
            .clone()
            .sum_dim(0)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert_eq!(counts.iter().sum::<f32>(), 4000.0, "one-hot rows");
        for (c, p) in counts.iter().zip(&probs) {
            // Four standard errors of a binomial proportion.
            let se = (p * (1.0 - p) / 4000.0).sqrt();
            assert!(
                (c / 4000.0 - p).abs() < 4.0 * se + 1e-3,
                "{counts:?} vs {probs:?}"
            );
        }
        let greedy = s
            .greedy_action
            .narrow(0, 0, 1)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let mode = probs
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap()
            .0;
        assert_eq!(greedy[mode], 1.0);
        assert_eq!(greedy.iter().sum::<f32>(), 1.0);
    }
}
