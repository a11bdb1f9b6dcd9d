//! SAC's actor and critic for either kind of action. Continuous: a tanh-Gaussian actor
//! and `Q(s, a)`. Discrete (Christodoulou 2019, **[R]** for Atari: the paper does not say
//! which discrete agent it used): a categorical actor and `Q(s, .)` for every action, so
//! that expectations over the policy are sums rather than samples.

use super::Agent;
use burn::module::Module;
use burn::tensor::Tensor;
use simoun_nn::{Actor, CategoricalActor, DiscreteTwinCritic, TwinCritic};

/// The actor.
#[derive(Module, Debug)]
pub(super) enum PolicyHead {
    /// A diagonal Gaussian squashed by tanh.
    Gaussian(Actor),
    /// A categorical distribution over the actions.
    Categorical(CategoricalActor),
}

/// The twin critics (online or momentum).
#[derive(Module, Debug)]
pub(super) enum CriticHead {
    /// `(s, a) -> Q`.
    Continuous(TwinCritic),
    /// `s -> Q(s, .)`.
    Discrete(DiscreteTwinCritic),
}

impl CriticHead {
    /// Both Q values of the taken actions (one-hot when discrete), each `[B, 1]`.
    pub(super) fn taken(&self, state: Tensor<2>, action: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        match self {
            Self::Continuous(c) => c.forward(state, action),
            Self::Discrete(c) => c.taken(state, action),
        }
    }
}

/// The states the actor's step reads for one batch of observations, both detached from
/// the encoder: the actor's input, and the critic's state at which `Q(s, a)` scores the
/// actor's actions. The same tensor unless the actor has a head of its own
/// (`actor_head = "own"`, DrQ: `self.critic(obs, action, detach_encoder=True)` reads the
/// critic's encoder while the actor reads its own).
pub(super) struct PolicyStates {
    /// What the actor reads (recorded through its own head, when it has one).
    pub(super) actor: Tensor<2>,
    /// The critic's state.
    pub(super) critic: Tensor<2>,
}

impl PolicyStates {
    /// One state for both (the actor reads the critic's state).
    pub(super) fn shared(state: Tensor<2>) -> Self {
        Self {
            actor: state.clone(),
            critic: state,
        }
    }
}

/// What the actor's and the temperature's losses read at a batch of states.
pub(super) struct PolicyObjective {
    /// `L_pi` (Eq. 11): `E[alpha log pi(a|s) - min Q(s, a)]`.
    pub(super) loss: Tensor<1>,
    /// `log pi` of sampled actions (continuous) or its expectation `sum_a pi log pi`
    /// (discrete), `[B, 1]`: the negated entropy estimate the temperature follows.
    pub(super) log_prob: Tensor<2>,
}

impl Agent {
    /// Whether the agent chooses among discrete actions.
    pub fn is_discrete(&self) -> bool {
        matches!(self.actor, PolicyHead::Categorical(_))
    }

    /// The entropy the temperature aims at: `-|A|` (continuous, CURL/DrQ), or a fraction
    /// of the uniform policy's `ln |A|` (discrete, Christodoulou 2019).
    pub(super) fn target_entropy(&self) -> f64 {
        match self.actor {
            PolicyHead::Gaussian(_) => -(self.action_dim as f64),
            PolicyHead::Categorical(_) => {
                self.config.discrete_target_entropy_ratio * (self.action_dim as f64).ln()
            }
        }
    }

    /// `V(s') = E_{a'~pi}[min Q-bar(s', a') - alpha log pi(a'|s')]`, `[B, 1]`, untracked:
    /// one sampled action when continuous, the exact sum over actions when discrete.
    pub(super) fn soft_value(
        &self,
        target_state: Tensor<2>,
        online_state: Tensor<2>,
        alpha: Tensor<2>,
    ) -> Tensor<2> {
        match (&self.actor, &self.target_critic) {
            (PolicyHead::Gaussian(actor), CriticHead::Continuous(critic)) => {
                let pi = actor.clone().no_grad().sample(online_state);
                let (q1, q2) = critic.forward(target_state, pi.action);
                q1.min_pair(q2) - pi.log_prob * alpha
            }
            (PolicyHead::Categorical(actor), CriticHead::Discrete(critic)) => {
                let pi = actor.clone().no_grad().sample(online_state);
                let (q1, q2) = critic.forward(target_state);
                let inside = q1.min_pair(q2) - pi.log_probs * alpha;
                (pi.probs * inside).sum_dim(1)
            }
            _ => unreachable!("the actor and the critics are built for one kind of action"),
        }
    }

    /// `L_pi` and the temperature's log-probability at the detached `states` (the actor
    /// samples at its input, the critic scores at its state); the critic passes gradients
    /// to the actor only.
    pub(super) fn policy_objective(
        &self,
        states: PolicyStates,
        alpha: Tensor<2>,
    ) -> PolicyObjective {
        let PolicyStates {
            actor: actor_state,
            critic: state,
        } = states;
        match (&self.actor, &self.critic) {
            (PolicyHead::Gaussian(actor), CriticHead::Continuous(critic)) => {
                let pi = actor.sample(actor_state);
                let (q1, q2) = critic.clone().no_grad().forward(state, pi.action);
                PolicyObjective {
                    loss: (pi.log_prob.clone() * alpha - q1.min_pair(q2)).mean(),
                    log_prob: pi.log_prob,
                }
            }
            (PolicyHead::Categorical(actor), CriticHead::Discrete(critic)) => {
                let pi = actor.sample(actor_state);
                let (q1, q2) = critic.clone().no_grad().forward(state);
                let inside = pi.log_probs.clone() * alpha - q1.min_pair(q2).detach();
                PolicyObjective {
                    loss: (pi.probs.clone() * inside).sum_dim(1).mean(),
                    log_prob: (pi.probs * pi.log_probs).sum_dim(1),
                }
            }
            _ => unreachable!("the actor and the critics are built for one kind of action"),
        }
    }

    /// An untracked action at `state`: sampled, or the deterministic one (the Gaussian's
    /// mean, the most probable choice) when `deterministic`. One-hot when discrete.
    pub(super) fn untracked_action(&self, state: Tensor<2>, deterministic: bool) -> Tensor<2> {
        match &self.actor {
            PolicyHead::Gaussian(actor) => {
                let pi = actor.clone().no_grad().sample(state);
                if deterministic {
                    pi.mean_action
                } else {
                    pi.action
                }
            }
            PolicyHead::Categorical(actor) => {
                let pi = actor.clone().no_grad().sample(state);
                if deterministic {
                    pi.greedy_action
                } else {
                    pi.action
                }
            }
        }
    }
}
