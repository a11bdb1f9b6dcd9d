//! The optimizer steps of one update and the momentum targets.

use super::Agent;
use super::device_reads::read_floats;
use super::finite::NonFiniteLoss;
use super::heads::PolicyStates;
use super::losses::CriticSideLosses;
use crate::soft_update::soft_update;
use burn::optim::GradientsParams;
use burn::tensor::{Gradients, Tensor};

impl Agent {
    /// One backward pass of `L_Q + L_tran + L_con + L_re`, then a step of the critic, the
    /// encoder and the auxiliary models, each with its own optimizer.
    pub(super) fn step_critic_side(&mut self, losses: &CriticSideLosses) {
        let mut grads: Gradients = losses.total().backward();
        let (lr, aux_lr) = (self.config.critic_lr, self.config.aux_lr);
        let g = GradientsParams::from_module(&mut grads, &self.critic);
        self.critic = self.critic_optim.step(lr, self.critic.clone(), g);
        if let Some(e) = &mut self.encoders {
            let g = GradientsParams::from_module(&mut grads, &e.online);
            e.online = self.encoder_optim.step(lr, e.online.clone(), g);
        }
        let g = GradientsParams::from_module(&mut grads, &self.auxiliary);
        self.auxiliary = self.aux_optim.step(aux_lr, self.auxiliary.clone(), g);
    }

    /// `L_pi` (Eq. 11) and the temperature loss on the state detached from the encoder:
    /// a step of the actor and of alpha, unless either is not finite. Returns `L_pi`.
    pub(super) fn step_actor_and_alpha(
        &mut self,
        states: PolicyStates,
    ) -> Result<f32, NonFiniteLoss> {
        let alpha = self.temperature.alpha().detach().reshape([1, 1]);
        // The critic only passes the gradient on to the action: its own weight gradients
        // would be dropped, so they are not computed.
        let objective = self.policy_objective(states, alpha);
        let entropy = objective.log_prob.clone().mean().neg();
        self.logged
            .add(super::logged::Stat::PolicyEntropy, Some(entropy));
        let actor_loss = objective.loss;
        let alpha_loss = self
            .temperature
            .loss(objective.log_prob, self.target_entropy());
        // Both in one read from the device.
        let read = read_floats(Tensor::cat(vec![actor_loss.clone(), alpha_loss.clone()], 0));
        let values = [("L_pi", Some(read[0])), ("alpha loss", Some(read[1]))];
        self.refuse_nonfinite(&values, true)?;
        let mut grads = (actor_loss + alpha_loss).backward();
        let g = GradientsParams::from_module(&mut grads, &self.actor);
        self.actor = self
            .actor_optim
            .step(self.config.actor_lr, self.actor.clone(), g);
        if let Some(head) = self.actor_features.take() {
            let g = GradientsParams::from_module(&mut grads, &head);
            let lr = self.config.actor_lr;
            self.actor_features = Some(self.actor_features_optim.step(lr, head, g));
        }
        let g = GradientsParams::from_module(&mut grads, &self.temperature);
        self.temperature = self
            .alpha_optim
            .step(self.config.alpha_lr, self.temperature.clone(), g);
        Ok(values[0].1.unwrap_or(f32::NAN))
    }

    /// The momentum critic and encoder move towards the online ones (Eq. 10's `Q-bar`).
    pub(super) fn update_targets(&mut self) {
        self.target_critic = soft_update(
            &self.critic,
            self.target_critic.clone(),
            self.config.critic_tau,
        );
        if let Some(e) = &mut self.encoders {
            e.target = soft_update(&e.online, e.target.clone(), self.config.encoder_tau);
        }
    }
}
