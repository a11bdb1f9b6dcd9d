//! The SPR agent: acting with the noisy Q head, and one update, read top to bottom as
//! SPR's `loss()` (`mila-iqia/spr` `src/algos.py`, lines 127-160 and 211-316):
//!
//! 1. draw the batch (prioritised, importance exponent beta) and new noise for the online
//!    head; the previous draw stays with the target network;
//! 2. the RL loss: the online distribution of the taken action on the augmented stack,
//!    against the C51 projection of the n-step target, whose next action the online
//!    network chooses (double DQN) and whose distribution the target network gives;
//! 3. the self-predictive loss over the K rolled-out latents against the momentum
//!    encoder's projections of the stacks reached, masked after an end;
//! 4. the momentum encoder takes the online weights (tau = 1: one step behind), the
//!    gradients are clipped per group, Adam steps, and the priorities become each
//!    sample's KL divergence.
//!
//! SPR copies the online network into its RL target after every step (interval 1, tau 1),
//! so at loss time the target's weights are the online weights; what differs is its noise
//! (the previous draw) and its augmentation draw. The target here is therefore the online
//! network, detached, with the previous noise.

use crate::SprError;
use crate::config::SprConfig;
use crate::networks::{SprNetworks, SprNetworksConfig};
use crate::sequence_replay::{SequenceReplay, SprBatch};
use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::activation::{log_softmax, softmax};
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;
use rand_distr::StandardNormal;
use simoun_losses::distributional::{Support, cross_entropy, kl_priority};
use simoun_losses::self_predictive::{latent_rollout, self_predictive_loss, step_mask};
use simoun_nn::{FactorisedNoise, HeadNoise};

/// One update's losses, as read from the device.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SprLosses {
    /// The distributional RL loss (importance-weighted cross-entropy).
    pub rl: f32,
    /// The self-predictive loss, times its weight.
    pub spr: f32,
    /// The batch's mean new priority (KL divergence).
    pub mean_priority: f64,
}

/// The agent: online networks, the momentum target, the optimizer, the noise and the
/// generator of everything it draws (noise, augmentation, random actions, samples).
pub struct SprAgent {
    pub(crate) config: SprConfig,
    pub(crate) nets: SprNetworks,
    pub(crate) momentum: SprNetworks,
    pub(crate) optim: ModuleOptimizer,
    pub(crate) noise: HeadNoise,
    pub(crate) support: Support,
    pub(crate) rng: ChaCha12Rng,
    pub(crate) device: Device,
    pub(crate) actions: usize,
    pub(crate) frame_size: usize,
    pub(crate) updates: u64,
}

impl SprAgent {
    /// A fresh agent for `actions` actions and square grey frames of side `frame_size`,
    /// on `device` (an autodiff device for updates), every draw from `seed`.
    pub fn new(
        config: SprConfig,
        actions: usize,
        frame_size: usize,
        device: &Device,
        seed: u64,
    ) -> Result<Self, SprError> {
        let config = config.validated()?;
        if actions < 2 || frame_size < 36 {
            return Err(SprError::Config {
                field: "actions, frame_size",
                reason: format!(
                    "at least 2 actions and frames of at least 36 pixels (the encoder's three \
                     convolutions), found {actions} and {frame_size}"
                ),
            });
        }
        let nets = SprNetworksConfig::new(config.frames, actions)
            .with_frame_size(frame_size)
            .with_atoms(config.atoms)
            .with_hidden(config.hidden)
            .with_sigma0(config.noisy_sigma0)
            .init(device);
        let optim = AdamConfig::new()
            .with_epsilon(config.adam_epsilon)
            .build()
            .into();
        let mut rng = ChaCha12Rng::seed_from_u64(seed);
        let noise = draw_noise(&nets, &mut rng, device);
        Ok(Self {
            support: Support {
                v_min: config.v_min,
                v_max: config.v_max,
                atoms: config.atoms,
            },
            momentum: nets.clone(),
            nets,
            optim,
            noise,
            rng,
            device: device.clone(),
            actions,
            frame_size,
            updates: 0,
            config,
        })
    }

    /// The config.
    pub fn config(&self) -> &SprConfig {
        &self.config
    }

    /// The online networks.
    pub fn networks(&self) -> &SprNetworks {
        &self.nets
    }

    /// The momentum target's networks (the online ones as they were one step ago).
    pub fn momentum(&self) -> &SprNetworks {
        &self.momentum
    }

    /// Updates done.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The action for `stack` (`[frames, h, w]` grey bytes) at env step `env_step`. In
    /// training: uniformly random before learning starts (epsilon 1), then greedy on the
    /// noisy head with the last update's noise (epsilon 0: the noise explores). In
    /// evaluation: epsilon-greedy with `eval_epsilon` on the mean weights.
    pub fn act(&mut self, stack: &[u8], env_step: u64, evaluation: bool) -> usize {
        let random = if evaluation {
            self.rng.random::<f64>() < self.config.eval_epsilon
        } else {
            env_step < self.config.min_steps_learn
        };
        if random {
            return self.rng.random_range(0..self.actions);
        }
        self.greedy(stack, !evaluation)
    }

    /// The evaluation's action for `stack`: epsilon-greedy with `eval_epsilon` on the
    /// mean weights (noise off), every draw from `explore` (an evaluation episode's own
    /// generator, so that evaluating leaves the agent's draws as they were).
    pub fn act_evaluation(&self, stack: &[u8], explore: &mut impl Rng) -> usize {
        if explore.random::<f64>() < self.config.eval_epsilon {
            return explore.random_range(0..self.actions);
        }
        self.greedy(stack, false)
    }

    /// The action of the highest expected value for `stack`, with the current noise draw
    /// or the mean weights.
    fn greedy(&self, stack: &[u8], noisy: bool) -> usize {
        let nets = self.nets.clone().no_grad();
        let latent = nets.latent(self.frames_tensor(stack, 1));
        let q = self.q_values(&nets, latent, noisy.then_some(&self.noise));
        argmax(&q[..self.actions])
    }

    /// One update from `replay` at env step `env_step` (which sets beta). No parameter
    /// changes when a loss is not finite.
    pub fn update(
        &mut self,
        replay: &mut SequenceReplay,
        env_step: u64,
    ) -> Result<SprLosses, SprError> {
        let c = self.config.clone();
        let (b, k, f) = (c.batch_size, c.jumps, c.frames);
        let stack_len = f * self.frame_size * self.frame_size;
        // 1. The batch, and new noise for the online head (the old draw is the target's).
        let batch = replay.sample(b, c.priority_beta.at(env_step), &mut self.rng)?;
        let target_noise = std::mem::replace(
            &mut self.noise,
            draw_noise(&self.nets, &mut self.rng, &self.device),
        );
        let first = batch.stacks_at(0, stack_len);
        let weights = Tensor::<1>::from_floats(batch.weights.as_slice(), &self.device);
        // 2. The RL loss on the taken action's distribution.
        let online_in = self.augmented(&first, b);
        let z0 = self.nets.latent(online_in);
        let log_p_all = log_softmax(self.nets.logits(z0.clone(), Some(&self.noise)), 2);
        let taken: Vec<usize> = (0..b).map(|i| batch.actions[i * k]).collect();
        let log_p = pick(log_p_all, &taken, &self.device);
        let target = self.projected_target(&batch, &target_noise).detach();
        let rl = (cross_entropy(target.clone(), log_p.clone()) * weights.clone()).mean();
        let priorities = kl_priority(target, log_p.detach());
        // 3. The self-predictive loss.
        let one_hots: Vec<Tensor<2>> = (0..k)
            .map(|j| {
                let at: Vec<usize> = (0..b).map(|i| batch.actions[i * k + j]).collect();
                one_hot(&at, self.actions, &self.device)
            })
            .collect();
        let transition = &self.nets.transition;
        let rolled = latent_rollout(z0, &one_hots, |z, a| transition.forward(z, a));
        let predictions: Vec<Tensor<2>> = rolled
            .into_iter()
            .map(|z| self.nets.predictor.forward(self.nets.projection(z)))
            .collect();
        let momentum = self.momentum.clone().no_grad();
        let targets: Vec<Tensor<2>> = (1..=k)
            .map(|j| {
                let reached = batch.stacks_at(j, stack_len);
                momentum.projection(momentum.latent(self.augmented(&reached, b)))
            })
            .collect();
        let mask: Vec<f32> = batch.ends.chunks(k + 1).flat_map(step_mask).collect();
        let mask = Tensor::<1>::from_floats(mask.as_slice(), &self.device).reshape([b, k]);
        let spr =
            self_predictive_loss(&predictions, &targets, mask, weights).mul_scalar(c.spr_weight);
        // 4. tau = 1: the momentum networks take the online weights before this step.
        self.momentum = self.nets.clone();
        let read = read_floats(Tensor::cat(
            vec![rl.clone(), spr.clone(), priorities.clone()],
            0,
        ));
        let (rl_value, spr_value) = (read[0], read[1]);
        if !rl_value.is_finite() || !spr_value.is_finite() {
            return Err(SprError::Input {
                what: "update",
                reason: format!(
                    "update {}: the RL loss is {rl_value} and the SPR loss {spr_value}; no \
                     parameter was changed",
                    self.updates
                ),
            });
        }
        let mut grads = GradientsParams::from_grads((rl + spr).backward(), &self.nets);
        // Two groups, as SPR clips them: encoder and Q head, and the transition model;
        // the prediction head is in neither.
        let nets = &self.nets;
        clip_group(&mut grads, c.max_grad_norm, |v| {
            nets.encoder.visit(v);
            nets.head.visit(v);
        });
        clip_group(&mut grads, c.max_grad_norm, |v| nets.transition.visit(v));
        self.nets = self.optim.step(c.lr, self.nets.clone(), grads);
        let new: Vec<f64> = read[2..].iter().map(|&p| f64::from(p)).collect();
        replay.update_priorities(&batch.indices, &new)?;
        self.updates += 1;
        Ok(SprLosses {
            rl: rl_value,
            spr: spr_value,
            mean_priority: new.iter().sum::<f64>() / new.len() as f64,
        })
    }

    /// The C51 projection of the n-step targets `[B, atoms]`: the next action chosen by
    /// the online network (this update's noise, its own augmentation draw), its
    /// distribution from the target network (the previous noise, another draw).
    fn projected_target(&mut self, batch: &SprBatch, target_noise: &HeadNoise) -> Tensor<2> {
        let b = batch.size;
        let nets = self.nets.clone().no_grad();
        let selector_in = self.augmented(&batch.bootstrap_stacks, b);
        let select_latent = nets.latent(selector_in);
        let q = self.q_values(&nets, select_latent, Some(&self.noise));
        let next: Vec<usize> = q.chunks(self.actions).map(argmax).collect();
        let target_in = self.augmented(&batch.bootstrap_stacks, b);
        let probs = softmax(nets.logits(nets.latent(target_in), Some(target_noise)), 2);
        let next_probs = pick(probs, &next, &self.device);
        let returns = Tensor::<1>::from_floats(batch.returns.as_slice(), &self.device);
        let bootstrap = Tensor::<1>::from_floats(batch.bootstrap.as_slice(), &self.device);
        let gamma_n = self.config.gamma.powi(self.config.n_step as i32);
        self.support
            .project(next_probs, returns, bootstrap, gamma_n)
    }

    /// The expected values `[B x A]` (host) of the Q head on `latent`.
    fn q_values(
        &self,
        nets: &SprNetworks,
        latent: Tensor<4>,
        noise: Option<&HeadNoise>,
    ) -> Vec<f32> {
        let probs = softmax(nets.logits(latent, noise), 2);
        read_floats(self.support.expectation(probs).flatten::<1>(0, 2))
    }

    /// Stacks of grey bytes `[n, frames, h, w]` as a `[0, 1]` tensor.
    fn frames_tensor(&self, bytes: &[u8], n: usize) -> Tensor<4> {
        let s = self.frame_size;
        let values: Vec<f32> = bytes.iter().map(|&v| f32::from(v) / 255.0).collect();
        Tensor::from_data(
            TensorData::new(values, [n, self.config.frames, s, s]),
            &self.device,
        )
    }

    /// SPR's augmentation of `n` stacks, each its own draw: a random shift of up to
    /// `shift_pad` pixels with replicated borders (every frame of a stack alike), then the
    /// intensity `x (1 + s clamp(N(0, 1), -2, 2))`, one factor per stack.
    fn augmented(&mut self, bytes: &[u8], n: usize) -> Tensor<4> {
        let s = self.frame_size;
        let shifted =
            simoun_losses::random_shift(bytes, n, s, s, self.config.shift_pad, &mut self.rng);
        let factors: Vec<f32> = (0..n)
            .map(|_| {
                let z: f32 = self.rng.sample(StandardNormal);
                1.0 + self.config.intensity_scale * z.clamp(-2.0, 2.0)
            })
            .collect();
        let factors =
            Tensor::<1>::from_floats(factors.as_slice(), &self.device).reshape([n, 1, 1, 1]);
        self.frames_tensor(&shifted, n) * factors
    }
}

/// A new noise draw for each of the head's four layers.
fn draw_noise(nets: &SprNetworks, rng: &mut ChaCha12Rng, device: &Device) -> HeadNoise {
    let mut layer = |[i, o]: [usize; 2]| {
        let mut normals =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.sample(StandardNormal)).collect() };
        let (input, output) = (normals(i), normals(o));
        FactorisedNoise::from_normals(&input, &output, device)
    };
    let d = nets.head.layer_dims();
    HeadNoise {
        value: [layer(d[0]), layer(d[1])],
        advantage: [layer(d[2]), layer(d[3])],
    }
}

/// The rows `[B, atoms]` of `per_action` `[B, A, atoms]` at each sample's action.
fn pick(per_action: Tensor<3>, actions: &[usize], device: &Device) -> Tensor<2> {
    let [b, a, atoms] = per_action.dims();
    let mask = one_hot(actions, a, device).reshape([b, a, 1]);
    (per_action * mask).sum_dim(1).reshape([b, atoms])
}

/// One-hot rows `[B, A]`.
fn one_hot(actions: &[usize], n: usize, device: &Device) -> Tensor<2> {
    let mut v = vec![0.0f32; actions.len() * n];
    for (i, &a) in actions.iter().enumerate() {
        v[i * n + a] = 1.0;
    }
    Tensor::<1>::from_floats(v.as_slice(), device).reshape([actions.len(), n])
}

/// The first index of the largest value.
fn argmax(values: &[f32]) -> usize {
    values
        .iter()
        .enumerate()
        .fold((0, f32::NEG_INFINITY), |(bi, bv), (i, &v)| {
            if v > bv { (i, v) } else { (bi, bv) }
        })
        .0
}

/// A tensor's values on the host.
fn read_floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("f32 values")
}

/// Scales the gradients of one group's parameters in `grads` so that their joint L2 norm
/// is at most `max_norm`, as PyTorch's `clip_grad_norm_` does (a factor `max_norm /
/// (norm + 1e-6)` when below 1), which SPR applies per group. `walk` visits the group's
/// modules with the visitor it is given.
fn clip_group(grads: &mut GradientsParams, max_norm: f32, walk: impl Fn(&mut GradWalk)) {
    let mut measure = GradWalk {
        grads,
        squared: 0.0,
        factor: None,
    };
    walk(&mut measure);
    let factor = max_norm / (measure.squared.sqrt() + 1e-6);
    if factor < 1.0 {
        let mut scale = GradWalk {
            factor: Some(factor),
            ..measure
        };
        walk(&mut scale);
    }
}

/// Sums the squares of a group's gradients, or (with a factor) scales them.
struct GradWalk<'a> {
    grads: &'a mut GradientsParams,
    squared: f32,
    factor: Option<f32>,
}

impl ModuleVisitor for GradWalk<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        match self.factor {
            None => {
                if let Some(g) = self.grads.get::<D>(param.id) {
                    self.squared += read_floats(g.square().sum())[0];
                }
            }
            Some(f) => {
                if let Some(g) = self.grads.remove::<D>(param.id) {
                    self.grads.register::<D>(param.id, g.mul_scalar(f));
                }
            }
        }
    }
}
