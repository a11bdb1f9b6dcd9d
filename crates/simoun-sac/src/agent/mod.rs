//! The agent: encoder, auxiliary losses and SAC, updated as in Eq. 2.

mod snapshot;

pub use snapshot::{AgentSnapshot, SnapshotError};

use crate::adam::{FusedAdam, Moments};
use crate::config::{AgentConfig, ConfigError};
use crate::soft_update::soft_update;
use crate::temperature::Temperature;
use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::Gradients;
use burn::tensor::module::adaptive_avg_pool2d;
use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rayon::prelude::*;
use simoun_losses::curiosity::CuriosityInputs;
use simoun_losses::{
    Augmentation, Contrastive, ContrastiveConfig, Curiosity, CuriosityConfig, CuriosityKind,
    FICM_SIDE, IntrinsicScale, RewardModel, TransitionModel, TransitionTarget, mse, random_conv,
    random_shift,
};
use simoun_nn::{
    Actor, ActorConfig, DualPathConfig, DualPathEncoder, EncoderOutput, TwinCritic,
    TwinCriticConfig,
};

/// A batch on the device: observations as `[B, k, 3, H, W]` in `[0, 1]` for pixels or
/// `[B, S]` for states (then stored as `[B, 1, 1, 1, S]`).
#[derive(Debug, Clone)]
pub struct BatchTensors {
    /// Observations, never augmented: what `L_Q`, `L_pi`, `L_tran`, `L_re` and the
    /// curiosity read (Sec. 3.2: augmented frames serve representation learning only).
    pub obs: Tensor<5>,
    /// Next observations, never augmented.
    pub next_obs: Tensor<5>,
    /// L_con's query view of the observations (augmented), for the online encoder.
    pub obs_query: Tensor<5>,
    /// L_con's key view (augmented), for the momentum encoder.
    pub obs_key: Tensor<5>,
    /// Actions `[B, A]`.
    pub action: Tensor<2>,
    /// Environment rewards `[B, 1]`.
    pub reward: Tensor<2>,
    /// 0 after terminal steps `[B, 1]`.
    pub not_done: Tensor<2>,
}

/// What one update measured (for the training log).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UpdateStats {
    /// `L_Q`.
    pub critic_loss: f32,
    /// `L_pi` (when the actor was updated).
    pub actor_loss: Option<f32>,
    /// `L_tran`.
    pub transition_loss: Option<f32>,
    /// `L_con`.
    pub contrastive_loss: Option<f32>,
    /// `L_re`.
    pub reward_loss: Option<f32>,
    /// Mean intrinsic bonus added to the rewards.
    pub intrinsic_reward: Option<f32>,
    /// alpha after the update.
    pub alpha: f32,
    /// beta of the structural interaction.
    pub beta: Option<f32>,
}

struct Encoders {
    online: DualPathEncoder,
    target: DualPathEncoder,
}

/// Which encoder a pass runs, and whether gradients flow back through it.
#[derive(Debug, Clone, Copy)]
enum Encoder {
    /// The online encoder, recorded for backward.
    Online,
    /// The online encoder's values without a graph (the policy's next action).
    OnlineUntracked,
    /// The momentum encoder (never trained by gradients).
    Target,
}

/// Encoder, critic, actor, temperature, auxiliary models and their optimizers.
pub struct Agent {
    config: AgentConfig,
    device: Device,
    action_dim: usize,
    encoders: Option<Encoders>,
    critic: TwinCritic,
    target_critic: TwinCritic,
    actor: Actor,
    temperature: Temperature,
    transition: Option<TransitionModel>,
    reward_model: Option<RewardModel>,
    contrastive: Option<Contrastive>,
    curiosity: Curiosity,
    intrinsic: IntrinsicScale,
    critic_optim: ModuleOptimizer,
    actor_optim: ModuleOptimizer,
    alpha_optim: ModuleOptimizer,
    aux_optim: ModuleOptimizer,
    updates: u64,
    rng: StdRng,
}

fn scalar(t: Tensor<1>) -> f32 {
    t.into_scalar::<f32>()
}

impl Agent {
    /// A fresh agent on `device` (an autodiff device) for `action_dim` actions; `state_dim`
    /// is the state size in state mode (ignored with a pixel encoder).
    pub fn new(
        config: AgentConfig,
        state_dim: usize,
        action_dim: usize,
        device: &Device,
        seed: u64,
    ) -> Result<Self, ConfigError> {
        config.validate()?;
        device.seed(seed);
        let adam = |beta_1: f32| {
            FusedAdam::new(Moments {
                beta_1,
                beta_2: 0.999,
                epsilon: 1e-8,
            })
            .init()
        };
        let (encoders, d_state, d_feature) = match &config.encoder {
            Some(e) => {
                let enc = DualPathConfig::new(e.frames, e.height, e.width)
                    .with_later_stride(e.later_stride)
                    .with_feature_dim(e.feature_dim)
                    .with_tanh(e.tanh)
                    .with_interaction(e.interaction)
                    .with_beta(e.beta)
                    .with_interaction_key_dim(e.interaction_key_dim)
                    .with_interaction_positions(e.interaction_positions)
                    .with_interaction_scale(e.interaction_scale)
                    .with_fusion(e.fusion);
                let online = enc.init(device);
                let target = online.clone().no_grad();
                (
                    Some(Encoders { online, target }),
                    enc.state_dim(),
                    e.feature_dim,
                )
            }
            None => (None, state_dim, state_dim),
        };
        let pixels = encoders.is_some();
        let critic = TwinCriticConfig::new(d_state, action_dim)
            .with_d_hidden(config.hidden_dim)
            .init(device);
        let h = config.aux_hidden_dim;
        Ok(Self {
            target_critic: critic.clone().no_grad(),
            critic,
            actor: ActorConfig::new(d_state, action_dim)
                .with_d_hidden(config.hidden_dim)
                .init(device),
            temperature: Temperature::new(config.init_temperature, device),
            transition: (pixels && config.losses.transition)
                .then(|| TransitionModel::new(d_feature, action_dim, h, device)),
            reward_model: (pixels && config.losses.reward)
                .then(|| RewardModel::new(d_state, action_dim, h, device)),
            contrastive: (pixels && config.losses.contrastive).then(|| {
                ContrastiveConfig::new(d_feature)
                    .with_similarity(config.contrastive_similarity)
                    .init(device)
            }),
            curiosity: CuriosityConfig::new(
                if pixels {
                    config.curiosity
                } else {
                    CuriosityKind::None
                },
                d_feature,
                d_state,
                action_dim,
            )
            .init(device),
            intrinsic: IntrinsicScale::new(
                config.curiosity_c,
                config.curiosity_lambda,
                config.curiosity_scale,
            ),
            critic_optim: adam(config.adam_beta1),
            actor_optim: adam(config.adam_beta1),
            alpha_optim: adam(config.alpha_beta1),
            aux_optim: adam(config.adam_beta1),
            encoders,
            action_dim,
            device: device.clone(),
            updates: 0,
            rng: StdRng::seed_from_u64(seed ^ 0x5eed),
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// Updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The online pixel encoder (`None` in state mode).
    pub fn encoder(&self) -> Option<&DualPathEncoder> {
        self.encoders.as_ref().map(|e| &e.online)
    }

    /// The device the agent lives on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The state and features of clean observations, from the encoder `which`.
    fn encode(&self, obs: Tensor<5>, which: Encoder) -> EncoderOutput {
        self.encode_with_frames(obs, which, false).0
    }

    /// [`Self::encode`], with the per-frame appearance features of the stack when
    /// `with_frames` (Eq. 13 reads them).
    fn encode_with_frames(
        &self,
        obs: Tensor<5>,
        which: Encoder,
        with_frames: bool,
    ) -> (EncoderOutput, Option<Vec<Tensor<2>>>) {
        let Some(e) = &self.encoders else {
            let [b, _, _, _, s] = obs.dims();
            let state = obs.reshape([b, s]);
            let out = EncoderOutput {
                state: state.clone(),
                motion: state.clone(),
                appearance: state,
            };
            return (out, None);
        };
        let untracked;
        let encoder = match which {
            Encoder::Online => &e.online,
            // Not recorded for backward: the graph would hold every activation.
            Encoder::OnlineUntracked => {
                untracked = e.online.clone().no_grad();
                &untracked
            }
            Encoder::Target => &e.target,
        };
        if with_frames {
            let (out, frames) = encoder.forward_with_frame_features(obs);
            (out, Some(frames))
        } else {
            (encoder.forward(obs), None)
        }
    }

    /// L_con's keys: the momentum encoder's appearance feature of the key view (only the
    /// part of the encoder it depends on; the state itself for state observations).
    fn key_features(&self, batch: &BatchTensors) -> Tensor<2> {
        match &self.encoders {
            Some(e) => e
                .target
                .appearance(batch.obs.clone(), batch.obs_key.clone()),
            None => {
                self.encode(batch.obs_key.clone(), Encoder::Target)
                    .appearance
            }
        }
    }

    /// L_con's queries: the online encoder's appearance feature of the query view.
    fn query_features(&self, batch: &BatchTensors) -> Tensor<2> {
        match &self.encoders {
            Some(e) => e
                .online
                .appearance(batch.obs.clone(), batch.obs_query.clone()),
            None => {
                self.encode(batch.obs_query.clone(), Encoder::Online)
                    .appearance
            }
        }
    }

    /// Builds device tensors from host batch data. Pixel observations are u8
    /// `[B, k, 3, H, W]`; the appearance path's views get the configured augmentation
    /// (the motion path never does).
    #[allow(clippy::too_many_arguments)]
    pub fn pixel_batch(
        &mut self,
        obs: &[u8],
        next_obs: &[u8],
        action: &[f32],
        reward: &[f32],
        not_done: &[f32],
        shape: [usize; 5],
    ) -> BatchTensors {
        let [b, _, _, h, w] = shape;
        let to_tensor = |bytes: &[u8]| {
            Tensor::<5>::from_data(TensorData::new(unit_floats(bytes), shape), &self.device)
        };
        let mode = match self.config.augmentation {
            Augmentation::Mixed => {
                if rand::Rng::random::<bool>(&mut self.rng) {
                    Augmentation::Shift
                } else {
                    Augmentation::Conv
                }
            }
            other => other,
        };
        let raw = to_tensor(obs);
        let (query, key) = match mode {
            Augmentation::None => (raw.clone(), raw.clone()),
            Augmentation::Shift => (
                to_tensor(&random_shift(obs, b, h, w, 4, &mut self.rng)),
                to_tensor(&random_shift(obs, b, h, w, 4, &mut self.rng)),
            ),
            Augmentation::Conv | Augmentation::Mixed => (
                random_conv(raw.clone(), &mut self.rng),
                random_conv(raw.clone(), &mut self.rng),
            ),
        };
        self.host_batch(
            raw,
            to_tensor(next_obs),
            query,
            key,
            action,
            reward,
            not_done,
        )
    }

    /// Builds device tensors for state observations `[B, S]`.
    pub fn state_batch(
        &self,
        obs: &[f32],
        next_obs: &[f32],
        action: &[f32],
        reward: &[f32],
        not_done: &[f32],
    ) -> BatchTensors {
        let b = reward.len();
        let s = obs.len() / b;
        let t = |v: &[f32]| {
            Tensor::<5>::from_data(TensorData::new(v.to_vec(), [b, 1, 1, 1, s]), &self.device)
        };
        let raw = t(obs);
        self.host_batch(
            raw.clone(),
            t(next_obs),
            raw.clone(),
            raw,
            action,
            reward,
            not_done,
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn host_batch(
        &self,
        obs: Tensor<5>,
        next_obs: Tensor<5>,
        obs_query: Tensor<5>,
        obs_key: Tensor<5>,
        action: &[f32],
        reward: &[f32],
        not_done: &[f32],
    ) -> BatchTensors {
        let b = reward.len();
        let col =
            |v: &[f32]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [b, 1]), &self.device);
        BatchTensors {
            obs,
            next_obs,
            obs_query,
            obs_key,
            action: Tensor::from_data(
                TensorData::new(action.to_vec(), [b, self.action_dim]),
                &self.device,
            ),
            reward: col(reward),
            not_done: col(not_done),
        }
    }

    /// One update, Eq. 14: latents of the clean frames once; `L_Q + L_tran + L_con +
    /// L_re` (+ the curiosity models' own loss) in one backward pass; then actor and alpha
    /// every `actor_update_every` updates; then the momentum targets every
    /// `target_update_every`. Only L_con sees augmented views.
    pub fn update(&mut self, batch: &BatchTensors, env_step: u64) -> UpdateStats {
        let mut stats = UpdateStats::default();
        // Latents of the clean frames: online (tracked) for the losses, the momentum
        // encoder on the next observation (the critic target and L_tran's target), and
        // the online encoder's values on the next observation (the policy's next action
        // and the curiosity, whose features all come from this one pass).
        let online = self.encode(batch.obs.clone(), Encoder::Online);
        let next_target = detach_output(self.encode(batch.next_obs.clone(), Encoder::Target));
        let wants_frames = matches!(
            self.curiosity.kind(),
            CuriosityKind::Simoun | CuriosityKind::SimounPredictorR1
        );
        let (next_online, next_frames) = self.encode_with_frames(
            batch.next_obs.clone(),
            Encoder::OnlineUntracked,
            wants_frames,
        );
        let next_online = detach_output(next_online);

        // Intrinsic reward, added to the environment reward for the critic target.
        let mut reward = batch.reward.clone();
        let curiosity = self.curiosity.errors(&CuriosityInputs {
            state: online.state.clone(),
            next_state: next_online.state.clone(),
            next_motion: next_online.motion.clone(),
            next_frames: next_frames.unwrap_or_default(),
            action: batch.action.clone(),
            frame_change: (self.config.curiosity == CuriosityKind::Ficm && self.encoders.is_some())
                .then(|| frame_change(&batch.obs, &batch.next_obs)),
        });
        let curiosity_loss = curiosity.and_then(|errors| {
            let raw: Vec<f32> = errors
                .raw
                .detach()
                .into_data()
                .try_to_vec::<f32>()
                .expect("f32 errors");
            let extrinsic: Vec<f32> = batch
                .reward
                .clone()
                .into_data()
                .try_to_vec::<f32>()
                .expect("f32 rewards");
            let bonus = self.intrinsic.bonus(&raw, &extrinsic, env_step);
            stats.intrinsic_reward = Some(bonus.iter().sum::<f32>() / bonus.len() as f32);
            let b = bonus.len();
            reward =
                reward.clone() + Tensor::from_data(TensorData::new(bonus, [b, 1]), &self.device);
            errors.loss
        });

        // L_Q: clipped double Q against the momentum critic.
        let alpha = self.temperature.alpha().detach();
        let next_pi = self.actor.sample(next_online.state.clone());
        let (tq1, tq2) = self
            .target_critic
            .forward(next_target.state.clone(), next_pi.action);
        let soft_value = tq1.min_pair(tq2) - next_pi.log_prob * alpha.clone().reshape([1, 1]);
        let target_q = (reward
            + batch.not_done.clone() * soft_value.mul_scalar(self.config.discount))
        .detach();
        let (q1, q2) = self
            .critic
            .forward(online.state.clone(), batch.action.clone());
        let critic_loss = mse(q1, target_q.clone()) + mse(q2, target_q);
        stats.critic_loss = scalar(critic_loss.clone());
        let mut total = critic_loss;

        // L_tran (motion), L_con (appearance), L_re (state).
        if let Some(t) = &self.transition {
            let target = match self.config.transition_target {
                TransitionTarget::Momentum => next_target.motion.clone(),
                TransitionTarget::Online => next_online.motion.clone(),
            };
            let l = t.loss(online.motion.clone(), batch.action.clone(), target);
            stats.transition_loss = Some(scalar(l.clone()));
            total = total + l;
        }
        if let Some(c) = &self.contrastive {
            let l = c.loss(self.query_features(batch), self.key_features(batch));
            stats.contrastive_loss = Some(scalar(l.clone()));
            total = total + l;
        }
        if let Some(r) = &self.reward_model {
            let l = r.loss(
                online.state.clone(),
                batch.action.clone(),
                batch.reward.clone(),
            );
            stats.reward_loss = Some(scalar(l.clone()));
            total = total + l;
        }
        if let Some(l) = curiosity_loss {
            total = total + l;
        }
        let grads = total.backward();
        self.step_critic_side(grads);

        // L_pi and alpha, on the state detached from the encoder.
        if self.updates.is_multiple_of(self.config.actor_update_every) {
            let state = online.state.detach();
            let pi = self.actor.sample(state.clone());
            let (q1, q2) = self.critic.forward(state, pi.action);
            let actor_loss = (pi.log_prob.clone() * alpha.reshape([1, 1]) - q1.min_pair(q2)).mean();
            let alpha_loss = self
                .temperature
                .loss(pi.log_prob, -(self.action_dim as f64));
            stats.actor_loss = Some(scalar(actor_loss.clone()));
            let mut grads = (actor_loss + alpha_loss).backward();
            let actor_grads = GradientsParams::from_module(&mut grads, &self.actor);
            self.actor =
                self.actor_optim
                    .step(self.config.actor_lr, self.actor.clone(), actor_grads);
            let alpha_grads = GradientsParams::from_module(&mut grads, &self.temperature);
            self.temperature =
                self.alpha_optim
                    .step(self.config.alpha_lr, self.temperature.clone(), alpha_grads);
        }

        // Momentum targets.
        if self.updates.is_multiple_of(self.config.target_update_every) {
            self.target_critic = soft_update(
                &self.critic,
                self.target_critic.clone(),
                self.config.critic_tau,
            );
            if let Some(e) = &mut self.encoders {
                e.target = soft_update(&e.online, e.target.clone(), self.config.encoder_tau);
            }
        }
        self.updates += 1;
        stats.alpha = self.temperature.value();
        stats.beta = self.encoders.as_ref().and_then(|e| e.online.beta());
        stats
    }

    fn step_critic_side(&mut self, mut grads: Gradients) {
        let lr = self.config.critic_lr;
        let aux_lr = self.config.aux_lr;
        let g = GradientsParams::from_module(&mut grads, &self.critic);
        self.critic = self.critic_optim.step(lr, self.critic.clone(), g);
        if let Some(e) = &mut self.encoders {
            let g = GradientsParams::from_module(&mut grads, &e.online);
            e.online = self.critic_optim.step(lr, e.online.clone(), g);
        }
        if let Some(m) = &self.transition {
            let g = GradientsParams::from_module(&mut grads, m);
            self.transition = Some(self.aux_optim.step(aux_lr, m.clone(), g));
        }
        if let Some(m) = &self.reward_model {
            let g = GradientsParams::from_module(&mut grads, m);
            self.reward_model = Some(self.aux_optim.step(aux_lr, m.clone(), g));
        }
        if let Some(m) = &self.contrastive {
            let g = GradientsParams::from_module(&mut grads, m);
            self.contrastive = Some(self.aux_optim.step(aux_lr, m.clone(), g));
        }
        let g = GradientsParams::from_module(&mut grads, &self.curiosity);
        self.curiosity = self.aux_optim.step(aux_lr, self.curiosity.clone(), g);
    }

    /// An action for one observation (`[1, k, 3, H, W]` or `[1, 1, 1, 1, S]`): a sample
    /// from the policy, or its mean when `deterministic` (evaluation).
    pub fn act(&self, obs: Tensor<5>, deterministic: bool) -> Vec<f32> {
        let state = self.encode(obs, Encoder::OnlineUntracked).state;
        let pi = self.actor.sample(state);
        let a = if deterministic {
            pi.mean_action
        } else {
            pi.action
        };
        a.into_data().try_to_vec::<f32>().expect("f32 action")
    }

    /// Observation tensor for acting from host values.
    pub fn obs_tensor_pixels(&self, obs: &[u8], shape: [usize; 5]) -> Tensor<5> {
        Tensor::from_data(TensorData::new(unit_floats(obs), shape), &self.device)
    }

    /// Observation tensor for acting from a state vector.
    pub fn obs_tensor_state(&self, state: &[f32]) -> Tensor<5> {
        Tensor::from_data(
            TensorData::new(state.to_vec(), [1, 1, 1, 1, state.len()]),
            &self.device,
        )
    }
}

/// Pixel bytes as floats in `[0, 1]`, converted on all threads (a batch of 128 stacks
/// is 8 M bytes, done twice per update).
fn unit_floats(bytes: &[u8]) -> Vec<f32> {
    bytes.par_iter().map(|&x| f32::from(x) / 255.0).collect()
}

/// FICM's target: the newest frame's change `o_{t+1} - o_t`, grey, average-pooled to
/// `FICM_SIDE x FICM_SIDE`, flattened to `[B, FICM_SIDE^2]`.
fn frame_change(obs: &Tensor<5>, next_obs: &Tensor<5>) -> Tensor<2> {
    let [b, k, c, h, w] = obs.dims();
    let last = |x: &Tensor<5>| x.clone().narrow(1, k - 1, 1).reshape([b, c, h, w]);
    let change = (last(next_obs) - last(obs)).mean_dim(1);
    let pooled = adaptive_avg_pool2d(change, [FICM_SIDE, FICM_SIDE]);
    pooled.reshape([b, FICM_SIDE * FICM_SIDE]).detach()
}

fn detach_output(o: EncoderOutput) -> EncoderOutput {
    EncoderOutput {
        state: o.state.detach(),
        motion: o.motion.detach(),
        appearance: o.appearance.detach(),
    }
}
