//! The encoder passes of one update, all on clean frames except L_con's augmented views.

use super::heads::PolicyStates;
use super::{Agent, BatchTensors};
use burn::module::Module;
use burn::tensor::Tensor;
use simoun_losses::CuriosityKind;
use simoun_nn::{EncoderOutput, FeatureHead, PixelEncoder};

/// The online encoder and its momentum copy.
pub(super) struct Encoders {
    pub(super) online: PixelEncoder,
    pub(super) target: PixelEncoder,
}

/// Which encoder a pass runs, and whether gradients flow back through it.
#[derive(Debug, Clone, Copy)]
pub(super) enum Encoder {
    /// The online encoder, recorded for backward.
    Online,
    /// The online encoder's values without a graph (the policy's next action).
    OnlineUntracked,
    /// The momentum encoder (never trained by gradients).
    Target,
}

/// The two states a critic target reads for one view of the next observations.
pub(super) struct NextStates {
    /// The momentum encoder's (the target critic's input).
    pub(super) target: Tensor<2>,
    /// The online encoder's, untracked (the policy's next action).
    pub(super) online: Tensor<2>,
}

/// What the losses of one update read.
pub(super) struct Latents {
    /// The online encoder on `obs`, recorded for backward.
    pub(super) online: EncoderOutput,
    /// The online states of the Q loss's further views, recorded (DrQ's other `M - 1`
    /// views, then SVEA's strong copy): one encoder pass with `obs` over the mixed batch.
    pub(super) q_states: Vec<Tensor<2>>,
    /// DrQ's other `K - 1` views of the next observations.
    pub(super) extra_next: Vec<NextStates>,
    /// The momentum encoder on `next_obs`, detached: the critic target's state and
    /// L_tran's momentum target.
    pub(super) next_target: EncoderOutput,
    /// The online encoder's values on `next_obs`: every feature of the curiosity.
    pub(super) next_online: EncoderOutput,
    /// The actor's input at `next_obs`, untracked: the policy's next action.
    pub(super) next_actor: Tensor<2>,
    /// The per-frame appearance features of `next_obs` (when the curiosity reads them).
    pub(super) next_frames: Vec<Tensor<2>>,
}

impl Agent {
    /// Latents of the clean frames: online (tracked) for the losses, the momentum encoder
    /// on the next observation, and the online encoder's values on the next observation
    /// (one pass gives the next action and the curiosity's features).
    pub(super) fn latents(&self, batch: &BatchTensors) -> Latents {
        let (online, q_states) = self.online_views(batch);
        let next_target = detach_output(self.encode(batch.next_obs.clone(), Encoder::Target));
        let wants_frames = matches!(
            self.auxiliary.curiosity.kind(),
            CuriosityKind::Simoun | CuriosityKind::SimounPredictorR1
        );
        let (next_online, next_frames, next_actor) = match self.own_head_pass(&batch.next_obs) {
            Some((head, out, map)) => (out, None, head.clone().no_grad().forward(map)),
            None => {
                let (out, frames) = self.encode_with_frames(
                    batch.next_obs.clone(),
                    Encoder::OnlineUntracked,
                    wants_frames,
                );
                let actor = out.state.clone().detach();
                (out, frames, actor)
            }
        };
        let extra_next = batch
            .extra_next_obs
            .iter()
            .map(|view| NextStates {
                target: self.encode(view.clone(), Encoder::Target).state.detach(),
                online: self.actor_input(view.clone()),
            })
            .collect();
        Latents {
            online,
            q_states,
            extra_next,
            next_target,
            next_online: detach_output(next_online),
            next_actor,
            next_frames: next_frames.unwrap_or_default(),
        }
    }

    /// What the actor reads at `obs` when acting or choosing the next action, untracked:
    /// the critic's state, or (`actor_head = "own"`) the actor's own head on the conv map.
    pub(super) fn actor_input(&self, obs: Tensor<5>) -> Tensor<2> {
        match (&self.actor_features, &self.encoders) {
            (Some(head), Some(e)) => {
                let map = e
                    .online
                    .clone()
                    .no_grad()
                    .head_input(obs)
                    .expect("actor_head = own is validated to have a single-path encoder");
                head.clone().no_grad().forward(map)
            }
            _ => self.encode(obs, Encoder::OnlineUntracked).state.detach(),
        }
    }

    /// What the actor's step reads at `obs`, by the encoder as the critic's step left it:
    /// the critic's state, detached, for both; or (`actor_head = "own"`) the actor's own
    /// head, recorded, on the detached conv map of the same encoder pass, and the
    /// critic's state at which `Q` scores its actions.
    pub(super) fn policy_states(&self, obs: Tensor<5>) -> PolicyStates {
        match self.own_head_pass(&obs) {
            Some((head, out, map)) => PolicyStates {
                actor: head.forward(map.detach()),
                critic: out.state.detach(),
            },
            None => PolicyStates::shared(self.actor_input(obs)),
        }
    }

    /// With an own actor head (`actor_head = "own"`): that head, and the untracked online
    /// encoder's output on `obs` with the conv map both heads read, from one trunk pass;
    /// `None` when the actor reads the critic's state.
    fn own_head_pass(&self, obs: &Tensor<5>) -> Option<(&FeatureHead, EncoderOutput, Tensor<4>)> {
        let head = self.actor_features.as_ref()?;
        let e = self.encoders.as_ref()?;
        let (out, map) = e
            .online
            .clone()
            .no_grad()
            .forward_with_head_input(obs.clone())
            .expect("actor_head = own is validated to have a single-path encoder");
        Some((head, out, map))
    }

    /// The online encoder on `obs` and on the Q loss's further views, in one recorded
    /// pass over their concatenation when there are any.
    pub(super) fn online_views(&self, batch: &BatchTensors) -> (EncoderOutput, Vec<Tensor<2>>) {
        let further: Vec<Tensor<5>> = batch
            .extra_obs
            .iter()
            .chain(batch.strong_obs.as_ref())
            .cloned()
            .collect();
        if further.is_empty() {
            return (self.encode(batch.obs.clone(), Encoder::Online), vec![]);
        }
        let b = batch.obs.dims()[0];
        let views = further.len() + 1;
        let mixed = Tensor::cat([vec![batch.obs.clone()], further].concat(), 0);
        let out = self.encode(mixed, Encoder::Online);
        let chunk = |t: &Tensor<2>, i: usize| t.clone().narrow(0, i * b, b);
        let first = EncoderOutput {
            state: chunk(&out.state, 0),
            motion: chunk(&out.motion, 0),
            appearance: chunk(&out.appearance, 0),
        };
        (first, (1..views).map(|i| chunk(&out.state, i)).collect())
    }

    /// The state and features of clean observations, from the encoder `which`.
    pub(super) fn encode(&self, obs: Tensor<5>, which: Encoder) -> EncoderOutput {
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
        // A single path has no per-frame features (the config refuses the curiosities
        // that read them), so it gives none.
        if with_frames && let Some((out, frames)) = encoder.forward_with_frame_features(obs.clone())
        {
            return (out, Some(frames));
        }
        (encoder.forward(obs), None)
    }

    /// L_con's queries: the online encoder's appearance feature of the query view.
    pub(super) fn query_features(&self, batch: &BatchTensors) -> Tensor<2> {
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

    /// Eq. 3's negatives under the clean-anchor pairing: the momentum encoder's
    /// appearance feature of the clean observations (keys all come from one encoder).
    pub(super) fn clean_key_features(&self, batch: &BatchTensors) -> Tensor<2> {
        match &self.encoders {
            Some(e) => e.target.appearance(batch.obs.clone(), batch.obs.clone()),
            None => self.encode(batch.obs.clone(), Encoder::Target).appearance,
        }
    }

    /// L_con's keys: the momentum encoder's appearance feature of the key view (only the
    /// part of the encoder it depends on; the state itself for state observations).
    pub(super) fn key_features(&self, batch: &BatchTensors) -> Tensor<2> {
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
}

fn detach_output(o: EncoderOutput) -> EncoderOutput {
    EncoderOutput {
        state: o.state.detach(),
        motion: o.motion.detach(),
        appearance: o.appearance.detach(),
    }
}
