//! The terms of Eq. 14 that train the encoder, and the reward they bootstrap on.

use super::Agent;
use super::batch::BatchTensors;
use super::device_reads::read_floats;
use super::latents::{Latents, NextStates};
use burn::tensor::Tensor;
use burn::tensor::module::adaptive_avg_pool2d;
use simoun_losses::curiosity::CuriosityInputs;
use simoun_losses::{ContrastivePairing, CuriosityKind, FICM_SIDE, TransitionTarget, mse};
use simoun_nn::{EncoderOutput, rgb_planes};

/// `L_Q` and the auxiliary losses of one update: the part of Eq. 14 that one backward pass
/// trains (critic, encoder, auxiliary models); `L_pi` is stepped apart on the detached
/// state.
pub(super) struct CriticSideLosses {
    /// `L_Q`, Eq. 9-10.
    pub(super) q: Tensor<1>,
    /// `L_tran`, Eq. 2.
    pub(super) tran: Option<Tensor<1>>,
    /// `L_con`, Eq. 3.
    pub(super) con: Option<Tensor<1>>,
    /// `L_re`, Eq. 7.
    pub(super) re: Option<Tensor<1>>,
    /// The curiosity models' own loss (ICM, FICM, the predictor; none for Eq. 13).
    pub(super) curiosity: Option<Tensor<1>>,
    /// The Bellman target `L_Q` regresses on, `[B, 1]`, detached (the gradient
    /// diagnostics recompute `L_Q` against it).
    pub(super) target: Tensor<2>,
    /// `|y - (Q1 + Q2) / 2|` of the first view, `[B]`, detached.
    pub(super) td_abs: Tensor<1>,
}

/// `L_Q` and the absolute TD error of its first view.
pub(super) struct QLoss {
    /// `L_Q`.
    pub(super) loss: Tensor<1>,
    /// `|y - (Q1 + Q2) / 2|` on the first view, `[B]`, detached.
    pub(super) td_abs: Tensor<1>,
}

impl CriticSideLosses {
    /// Each term's value, all in one read from the device: `L_Q`, `L_tran`, `L_con`,
    /// `L_re`, `curiosity`.
    pub(super) fn read(&self) -> [(&'static str, Option<f32>); 5] {
        let terms = [
            &Some(self.q.clone()),
            &self.tran,
            &self.con,
            &self.re,
            &self.curiosity,
        ];
        let present: Vec<Tensor<1>> = terms.iter().filter_map(|t| (*t).clone()).collect();
        let mut values = read_floats(Tensor::cat(present, 0)).into_iter();
        let names = ["L_Q", "L_tran", "L_con", "L_re", "curiosity"];
        std::array::from_fn(|i| (names[i], terms[i].as_ref().and_then(|_| values.next())))
    }

    /// Eq. 14 without `L_pi`: `L_Q + L_tran + L_con + L_re` (+ the curiosity models' loss).
    pub(super) fn total(&self) -> Tensor<1> {
        let term = |l: &Option<Tensor<1>>| l.clone().unwrap_or_else(|| self.q.zeros_like());
        self.q.clone() + term(&self.tran) + term(&self.con) + term(&self.re) + term(&self.curiosity)
    }
}

/// The rewards the critic bootstraps on, `r = r^e + r^i` (Eq. 12).
pub(super) struct Rewards {
    /// `[B, 1]`.
    pub(super) total: Tensor<2>,
    /// The mean bonus `r^i` (`[1]`, on the device), when there is a curiosity.
    pub(super) intrinsic_mean: Option<Tensor<1>>,
    /// Each sample's bonus `r^i`, `[B]`, detached, when there is a curiosity.
    pub(super) bonus: Option<Tensor<1>>,
    /// The curiosity models' own loss.
    pub(super) curiosity_loss: Option<Tensor<1>>,
}

impl Agent {
    /// `r^e + r^i`: the intrinsic reward of Eq. 13 (or the configured alternative) on the
    /// clean next stack, scaled with the running maxima, added to the environment reward;
    /// all on the device (the batch's largest `|r^e|` is known on the host).
    pub(super) fn rewards(&mut self, batch: &BatchTensors, l: &Latents, env_step: u64) -> Rewards {
        let pixels = self.encoders.is_some();
        let errors = self.auxiliary.curiosity.errors(&CuriosityInputs {
            state: l.online.state.clone(),
            next_state: l.next_online.state.clone(),
            next_motion: l.next_online.motion.clone(),
            next_frames: l.next_frames.clone(),
            action: batch.action.clone(),
            frame_change: (self.config.curiosity == CuriosityKind::Ficm && pixels)
                .then(|| frame_change(&batch.obs, &batch.next_obs)),
        });
        let Some(errors) = errors else {
            return Rewards {
                total: batch.reward.clone(),
                intrinsic_mean: None,
                bonus: None,
                curiosity_loss: None,
            };
        };
        let [b] = errors.raw.dims();
        let bonus = self
            .intrinsic
            .bonus(errors.raw.detach(), batch.reward_abs_max, env_step);
        Rewards {
            total: batch.reward.clone() + bonus.clone().reshape([b, 1]),
            intrinsic_mean: Some(bonus.clone().mean()),
            bonus: Some(bonus.detach()),
            curiosity_loss: errors.loss,
        }
    }

    /// `L_Q` against the momentum critic on `rewards`, and the auxiliary losses.
    pub(super) fn critic_side_losses(
        &self,
        batch: &BatchTensors,
        l: &Latents,
        rewards: Rewards,
    ) -> CriticSideLosses {
        // L_Q: clipped double Q against the momentum critic, averaged over DrQ's views.
        let mut next = vec![NextStates {
            target: l.next_target.state.clone(),
            online: l.next_actor.clone(),
        }];
        next.extend(l.extra_next.iter().map(|v| NextStates {
            target: v.target.clone(),
            online: v.online.clone(),
        }));
        let target = self.critic_target(&next, &rewards.total, &batch.not_done);
        let states = [vec![l.online.state.clone()], l.q_states.clone()].concat();
        let q = self.q_loss(&states, &batch.action, target.clone());
        CriticSideLosses {
            q: q.loss,
            tran: self.transition_term(batch, &l.online, l),
            con: self.contrastive_term(batch, &l.online),
            re: self.reward_term(batch, &l.online),
            curiosity: rewards.curiosity_loss,
            target,
            td_abs: q.td_abs,
        }
    }

    /// `L_tran` (Eq. 2) of the online motion feature in `online`, when on.
    pub(super) fn transition_term(
        &self,
        batch: &BatchTensors,
        online: &EncoderOutput,
        l: &Latents,
    ) -> Option<Tensor<1>> {
        self.auxiliary.transition.as_ref().map(|t| {
            let target = match self.config.transition_target {
                TransitionTarget::Momentum => l.next_target.motion.clone(),
                TransitionTarget::Online => l.next_online.motion.clone(),
            };
            t.loss(online.motion.clone(), batch.action.clone(), target)
        })
    }

    /// `L_con` (Eq. 3) of the online appearance feature in `online`, when on.
    pub(super) fn contrastive_term(
        &self,
        batch: &BatchTensors,
        online: &EncoderOutput,
    ) -> Option<Tensor<1>> {
        self.auxiliary
            .contrastive
            .as_ref()
            .map(|c| match self.config.contrastive_pairing {
                ContrastivePairing::CleanAnchor => c.anchored_loss(
                    online.appearance.clone(),
                    self.key_features(batch),
                    self.clean_key_features(batch),
                ),
                ContrastivePairing::AugmentedViews => {
                    c.loss(self.query_features(batch), self.key_features(batch))
                }
            })
    }

    /// `L_re` (Eq. 7) of the online state in `online`, when on.
    pub(super) fn reward_term(
        &self,
        batch: &BatchTensors,
        online: &EncoderOutput,
    ) -> Option<Tensor<1>> {
        self.auxiliary.reward.as_ref().map(|r| {
            r.loss(
                online.state.clone(),
                batch.action.clone(),
                batch.reward.clone(),
            )
        })
    }
}

impl Agent {
    /// The soft Bellman target `r + gamma (1 - d) V(s')` (`V` as [`Agent::soft_value`]:
    /// `min Q-bar(s', a') - alpha log pi(a'|s')` in expectation over the policy) of each view of the next observations, averaged over the views (DrQ's `K`; one
    /// view otherwise), detached.
    pub(super) fn critic_target(
        &self,
        views: &[NextStates],
        reward: &Tensor<2>,
        not_done: &Tensor<2>,
    ) -> Tensor<2> {
        let alpha = self.temperature.alpha().detach().reshape([1, 1]);
        let one_view = |v: &NextStates| {
            let soft_value = self.soft_value(v.target.clone(), v.online.clone(), alpha.clone());
            reward.clone() + not_done.clone() * soft_value.mul_scalar(self.config.discount)
        };
        let target = match views {
            [only] => one_view(only),
            _ => {
                let sum = views.iter().map(one_view).reduce(|a, b| a + b);
                sum.expect("at least one view")
                    .div_scalar(views.len() as f64)
            }
        };
        target.detach()
    }

    /// `L_Q` of the online `states` (the first view, then the further ones) against
    /// `target`: one critic pass over the mixed batch, each view's squared errors
    /// weighted as configured (DrQ: `1/M` each; SVEA: alpha on the first view, beta on
    /// its strong copy).
    pub(super) fn q_loss(
        &self,
        states: &[Tensor<2>],
        action: &Tensor<2>,
        target: Tensor<2>,
    ) -> QLoss {
        let td_abs = |q1: Tensor<2>, q2: Tensor<2>| {
            let [b, _] = q1.dims();
            (target.clone() - (q1 + q2).mul_scalar(0.5))
                .detach()
                .abs()
                .reshape([b])
        };
        if let [state] = states {
            let (q1, q2) = self.critic.taken(state.clone(), action.clone());
            return QLoss {
                td_abs: td_abs(q1.clone(), q2.clone()),
                loss: mse(q1, target.clone()) + mse(q2, target),
            };
        }
        let b = action.dims()[0];
        let views = states.len();
        let weights: Vec<f64> = match self.config.svea {
            Some(w) => vec![w.alpha, w.beta],
            None => vec![1.0 / views as f64; views],
        };
        let (q1, q2) = self.critic.taken(
            Tensor::cat(states.to_vec(), 0),
            Tensor::cat(vec![action.clone(); views], 0),
        );
        let view_loss = |i: usize| {
            let errors = mse(q1.clone().narrow(0, i * b, b), target.clone())
                + mse(q2.clone().narrow(0, i * b, b), target.clone());
            errors.mul_scalar(weights[i])
        };
        QLoss {
            loss: (1..views).fold(view_loss(0), |sum, i| sum + view_loss(i)),
            td_abs: td_abs(q1.clone().narrow(0, 0, b), q2.clone().narrow(0, 0, b)),
        }
    }
}

/// FICM's target: the newest frame's change `o_{t+1} - o_t` (its RGB planes), grey, average-pooled to
/// `FICM_SIDE x FICM_SIDE`, flattened to `[B, FICM_SIDE^2]`.
fn frame_change(obs: &Tensor<5>, next_obs: &Tensor<5>) -> Tensor<2> {
    let [b, k, _, h, w] = obs.dims();
    let last = |x: &Tensor<5>| rgb_planes(x.clone().narrow(1, k - 1, 1)).reshape([b, 3, h, w]);
    let change = (last(next_obs) - last(obs)).mean_dim(1);
    let pooled = adaptive_avg_pool2d(change, [FICM_SIDE, FICM_SIDE]);
    pooled.reshape([b, FICM_SIDE * FICM_SIDE]).detach()
}
