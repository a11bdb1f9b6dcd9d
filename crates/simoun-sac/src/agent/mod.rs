//! The agent: encoder, auxiliary losses and SAC, updated as in Eq. 14.

mod auxiliary;
#[cfg(test)]
mod baseline_checks;
mod batch;
mod device_reads;
pub mod diagnostics;
mod fingerprint;
mod finite;
mod heads;
mod latents;
mod logged;
mod losses;
mod snapshot;
mod steps;

pub use auxiliary::Auxiliary;
pub use batch::BatchTensors;
pub use device_reads::device_reads;
pub use finite::NonFiniteLoss;
pub use logged::LoggedMeans;
pub use snapshot::{AgentSnapshot, SnapshotError};

use crate::adam::{FusedAdam, Moments};
use crate::config::EncoderSettings;
use crate::config::{ActorHead, ActorState, AgentConfig, ConfigError};
use crate::temperature::Temperature;
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::tensor::{Device, Tensor};
use heads::{CriticHead, PolicyHead};
use latents::Encoders;
use logged::Stat;
use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use simoun_losses::{
    ContrastiveConfig, CuriosityConfig, CuriosityKind, DeviceIntrinsicScale, IntrinsicScale,
    RewardModel, TransitionModel,
};
use simoun_nn::{
    ActorConfig, CategoricalActorConfig, DiscreteTwinCriticConfig, DualPathConfig,
    EarlyFusionConfig, EncoderArchitecture, FeatureHead, PixelEncoder, SinglePathConfig,
    TwinCriticConfig,
};

/// The losses of one update, as read for the non-finite guard (for the training log;
/// alpha, beta and the intrinsic bonus stay on the device until
/// [`Agent::take_logged_means`]).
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
}

/// Encoder, critic, actor, temperature, auxiliary models and their optimizers.
pub struct Agent {
    config: AgentConfig,
    device: Device,
    action_dim: usize,
    encoders: Option<Encoders>,
    critic: CriticHead,
    target_critic: CriticHead,
    actor: PolicyHead,
    /// The actor's own feature head on the critic encoder's conv map (`actor_head =
    /// "own"`, DrQ), trained by the actor's loss alone; `None` when the actor reads the
    /// critic's state.
    actor_features: Option<FeatureHead>,
    temperature: Temperature,
    auxiliary: Auxiliary,
    intrinsic: DeviceIntrinsicScale,
    /// alpha, beta and the bonus, summed on the device until a log row reads them.
    logged: logged::DeviceSums,
    critic_optim: ModuleOptimizer,
    encoder_optim: ModuleOptimizer,
    actor_optim: ModuleOptimizer,
    actor_features_optim: ModuleOptimizer,
    alpha_optim: ModuleOptimizer,
    aux_optim: ModuleOptimizer,
    updates: u64,
    /// The augmentation generator (random shift, random conv, the flip of their order):
    /// saved in snapshots, so a resumed run draws what the uninterrupted one would.
    rng: ChaCha12Rng,
}

/// Whether the agent's actions are continuous or a choice among `action_dim`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ActionKind {
    Continuous,
    Discrete,
}

impl Agent {
    /// A fresh agent on `device` (an autodiff device) for `action_dim` continuous actions
    /// in `[-1, 1]`; `state_dim` is the state size in state mode (ignored with a pixel
    /// encoder).
    pub fn new(
        config: AgentConfig,
        state_dim: usize,
        action_dim: usize,
        device: &Device,
        seed: u64,
    ) -> Result<Self, ConfigError> {
        Self::build(
            config,
            state_dim,
            action_dim,
            ActionKind::Continuous,
            device,
            seed,
        )
    }

    /// A fresh discrete-action agent (discrete SAC, Christodoulou 2019) choosing among
    /// `n_actions`: actions, in the replay and to the auxiliary models, are one-hot.
    pub fn new_discrete(
        config: AgentConfig,
        state_dim: usize,
        n_actions: usize,
        device: &Device,
        seed: u64,
    ) -> Result<Self, ConfigError> {
        if n_actions < 2 {
            return Err(ConfigError {
                field: "action space",
                reason: format!("a discrete agent needs at least 2 actions, got {n_actions}"),
            });
        }
        Self::build(
            config,
            state_dim,
            n_actions,
            ActionKind::Discrete,
            device,
            seed,
        )
    }

    fn build(
        config: AgentConfig,
        state_dim: usize,
        action_dim: usize,
        kind: ActionKind,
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
                let (online, d_state) = pixel_encoder(e, device);
                let target = online.clone().no_grad();
                (Some(Encoders { online, target }), d_state, e.feature_dim)
            }
            None => (None, state_dim, state_dim),
        };
        let pixels = encoders.is_some();
        let (critic, actor) = match kind {
            ActionKind::Continuous => (
                CriticHead::Continuous(
                    TwinCriticConfig::new(d_state, action_dim)
                        .with_d_hidden(config.hidden_dim)
                        .init(device),
                ),
                PolicyHead::Gaussian(
                    ActorConfig::new(d_state, action_dim)
                        .with_d_hidden(config.hidden_dim)
                        .init(device),
                ),
            ),
            ActionKind::Discrete => (
                CriticHead::Discrete(
                    DiscreteTwinCriticConfig::new(d_state, action_dim)
                        .with_d_hidden(config.hidden_dim)
                        .init(device),
                ),
                PolicyHead::Categorical(
                    CategoricalActorConfig::new(d_state, action_dim)
                        .with_d_hidden(config.hidden_dim)
                        .init(device),
                ),
            ),
        };
        let h = config.aux_hidden_dim;
        let mut agent = Self {
            target_critic: critic.clone().no_grad(),
            critic,
            actor,
            actor_features: None,
            temperature: Temperature::new(config.init_temperature, device),
            auxiliary: Auxiliary {
                transition: (pixels && config.losses.transition).then(|| {
                    TransitionModel::new(d_feature, action_dim, h, device)
                        .with_reduction(config.transition_reduction)
                }),
                reward: (pixels && config.losses.reward)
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
            },
            intrinsic: DeviceIntrinsicScale::new(
                &IntrinsicScale::new(
                    config.curiosity_c,
                    config.curiosity_lambda,
                    config.curiosity_scale,
                )
                .with_initial_extrinsic_max(config.curiosity_extrinsic_max_init),
                device,
            ),
            logged: logged::DeviceSums::default(),
            critic_optim: adam(config.adam_beta1),
            encoder_optim: adam(config.adam_beta1),
            actor_optim: adam(config.adam_beta1),
            actor_features_optim: adam(config.adam_beta1),
            alpha_optim: adam(config.alpha_beta1),
            aux_optim: adam(config.adam_beta1),
            encoders,
            action_dim,
            device: device.clone(),
            updates: 0,
            rng: ChaCha12Rng::seed_from_u64(seed ^ 0x5eed),
            config,
        };
        // Drawn after every other module, so that the others start as they do without it.
        if agent.config.actor_head == ActorHead::Own {
            let head = agent.encoder().and_then(PixelEncoder::feature_head);
            agent.actor_features = head.map(|h| h.fresh_like(device));
        }
        Ok(agent)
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
    pub fn encoder(&self) -> Option<&PixelEncoder> {
        self.encoders.as_ref().map(|e| &e.online)
    }

    /// The device the agent lives on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// One update, Eq. 14: `L = L_tran + L_con + L_re + L_Q + L_pi`. The first four train
    /// the critic, the encoder and the auxiliary models in one backward pass on the clean
    /// frames' latents (only L_con sees augmented views); `L_pi` and alpha's loss train
    /// the actor and the temperature every `actor_update_every` updates on the detached
    /// state; the momentum targets follow every `target_update_every`.
    ///
    /// A loss that is NaN or infinite stops the update before an optimizer steps on it.
    /// The update reads from the device once for that guard on the critic side's losses,
    /// and once more when it steps the actor (its losses); nothing else.
    pub fn update(
        &mut self,
        batch: &BatchTensors,
        env_step: u64,
    ) -> Result<UpdateStats, NonFiniteLoss> {
        let latents = self.latents(batch);
        let rewards = self.rewards(batch, &latents, env_step);
        let intrinsic_reward = rewards.intrinsic_mean.clone();
        let bonus = rewards.bonus.clone();
        let losses = self.critic_side_losses(batch, &latents, rewards);
        let values = losses.read();
        self.refuse_nonfinite(&values, false)?;
        self.record_diagnostics(batch, &latents, &losses, bonus);
        self.step_critic_side(&losses);
        let actor_loss = if self.updates.is_multiple_of(self.config.actor_update_every) {
            let states = match self.config.actor_state {
                ActorState::ReEncoded => self.policy_states(batch.obs.clone()),
                ActorState::BeforeCriticStep => {
                    heads::PolicyStates::shared(latents.online.state.detach())
                }
            };
            Some(self.step_actor_and_alpha(states)?)
        } else {
            None
        };
        if self.updates.is_multiple_of(self.config.target_update_every) {
            self.update_targets();
        }
        self.updates += 1;
        let beta = self.encoders.as_ref().and_then(|e| e.online.beta_tensor());
        self.logged.add(Stat::Alpha, Some(self.temperature.alpha()));
        self.logged.add(Stat::Beta, beta);
        self.logged.add(Stat::IntrinsicReward, intrinsic_reward);
        Ok(Self::stats(&values, actor_loss))
    }

    /// The means of alpha, beta, the intrinsic bonus and the diagnostics over the updates
    /// since the last call, in one read from the device: call it when a log row is written.
    pub fn take_logged_means(&mut self) -> LoggedMeans {
        self.logged.take()
    }

    /// `Err` naming the first non-finite value.
    fn refuse_nonfinite(
        &self,
        values: &[(&'static str, Option<f32>)],
        critic_side_applied: bool,
    ) -> Result<(), NonFiniteLoss> {
        match finite::first_nonfinite(values) {
            Some((loss, value)) => Err(NonFiniteLoss {
                loss,
                value,
                update: self.updates,
                critic_side_applied,
            }),
            None => Ok(()),
        }
    }

    /// The logged losses of one update (`values`: the critic-side losses as read once).
    fn stats(values: &[(&'static str, Option<f32>); 5], actor_loss: Option<f32>) -> UpdateStats {
        UpdateStats {
            critic_loss: values[0].1.unwrap_or(f32::NAN),
            actor_loss,
            transition_loss: values[1].1,
            contrastive_loss: values[2].1,
            reward_loss: values[3].1,
        }
    }

    /// An action for one observation (`[1, k, c, H, W]` or `[1, 1, 1, 1, S]`): a sample
    /// from the policy, or its mean (its most probable choice, one-hot, when discrete)
    /// when `deterministic` (evaluation). Acting and the critic's target run untracked:
    /// burn's autodiff keeps graphs that never see a backward until a sweep at a later
    /// backward, and every sweep walks all it keeps, so recorded actions slowed each
    /// update more the longer a run went (issue 17).
    pub fn act(&self, obs: Tensor<5>, deterministic: bool) -> Vec<f32> {
        let state = self.actor_input(obs);
        device_reads::read_floats(self.untracked_action(state, deterministic))
    }
}

/// The configured pixel encoder and the size of the state it gives.
fn pixel_encoder(e: &EncoderSettings, device: &Device) -> (PixelEncoder, usize) {
    if e.architecture == EncoderArchitecture::EarlyFusion {
        let enc = EarlyFusionConfig::new(e.frames, e.height, e.width)
            .with_later_stride(e.later_stride)
            .with_feature_dim(e.feature_dim)
            .with_tanh(e.tanh)
            .with_motion_input(e.motion_input)
            .with_conv(e.conv);
        return (PixelEncoder::EarlyFusion(enc.init(device)), e.feature_dim);
    }
    match e.architecture.single_path_input() {
        None => {
            let enc = DualPathConfig::new(e.frames, e.height, e.width)
                .with_later_stride(e.later_stride)
                .with_feature_dim(e.feature_dim)
                .with_tanh(e.tanh)
                .with_interaction(e.interaction)
                .with_beta(e.beta)
                .with_interaction_key_dim(e.interaction_key_dim)
                .with_interaction_positions(e.interaction_positions)
                .with_interaction_scale(e.interaction_scale)
                .with_interaction_outer(e.interaction_outer)
                .with_interaction_axis(e.interaction_axis)
                .with_fusion(e.fusion)
                .with_conv(e.conv)
                .with_motion_input(e.motion_input)
                .with_interaction_attention(e.interaction_attention);
            (PixelEncoder::DualPath(enc.init(device)), enc.state_dim())
        }
        Some(input) => {
            let enc = SinglePathConfig::new(input, e.frames, e.height, e.width)
                .with_later_stride(e.later_stride)
                .with_channels(e.channels.unwrap_or(32))
                .with_feature_dim(e.feature_dim)
                .with_tanh(e.tanh)
                .with_conv(e.conv);
            (PixelEncoder::SinglePath(enc.init(device)), e.feature_dim)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Acting and the critic's target leave nothing in burn's autodiff graph, where the
    /// actor itself does record: the test would see a return of the slow-down.
    #[test]
    fn acting_records_no_autodiff_graph() {
        // Agents reseed the process-wide device generator, which other tests replay.
        let _turn = baseline_checks::rng_turn();
        let device = Device::flex().autodiff();
        for agent in [
            Agent::new(AgentConfig::state_sac(), 5, 2, &device, 0).unwrap(),
            Agent::new_discrete(AgentConfig::state_sac(), 5, 3, &device, 0).unwrap(),
        ] {
            let state = Tensor::<2>::ones([3, 5], &device);
            let alpha = Tensor::<2>::ones([1, 1], &device);
            assert!(
                agent
                    .policy_objective(heads::PolicyStates::shared(state.clone()), alpha.clone())
                    .loss
                    .is_tracked(),
                "the actor's parameters are tracked, so its loss records"
            );
            assert!(!agent.untracked_action(state.clone(), false).is_tracked());
            assert!(!agent.soft_value(state.clone(), state, alpha).is_tracked());
            let obs = agent.obs_tensor_state(&[0.1, 0.2, 0.3, 0.4, 0.5]);
            let encoded = agent.encode(obs, latents::Encoder::OnlineUntracked).state;
            assert!(!agent.untracked_action(encoded, true).is_tracked());
        }
    }
}
