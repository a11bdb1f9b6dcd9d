//! An episode's update statistics averaged for `train.csv`, as DrQ-v2's logger averages
//! over its window (the last update alone is one noisy sample).

use simoun_sac::{LoggedMeans, UpdateStats};

/// The logged statistics, in `train.csv`'s column order.
const FIELDS: usize = 8;

/// The losses each update reports on the host (the first five fields).
const LOSSES: usize = 5;

/// Running sums and counts of one episode's losses, and the means of alpha, beta and the
/// intrinsic bonus that the agent kept on the device.
#[derive(Debug, Clone, Default)]
pub struct EpisodeMeans {
    sums: [f64; LOSSES],
    counts: [u64; LOSSES],
    logged: LoggedMeans,
}

fn losses(s: &UpdateStats) -> [Option<f32>; LOSSES] {
    [
        Some(s.critic_loss),
        s.actor_loss,
        s.transition_loss,
        s.contrastive_loss,
        s.reward_loss,
    ]
}

impl EpisodeMeans {
    /// Adds one update's losses (values an update did not produce are not counted).
    pub fn add(&mut self, stats: &UpdateStats) {
        for (i, v) in losses(stats).into_iter().enumerate() {
            if let Some(v) = v {
                self.sums[i] += f64::from(v);
                self.counts[i] += 1;
            }
        }
    }

    /// The episode's means of the device-side statistics
    /// ([`simoun_sac::Agent::take_logged_means`], read once at the episode's end).
    pub fn set_logged(&mut self, logged: LoggedMeans) {
        self.logged = logged;
    }

    /// The diagnostics' means, in `train.csv`'s order: the bonus's spread and its
    /// correlation with the TD error, the policy's entropy, the structure map's entropy
    /// and peak, and each loss's gradient norm on the encoder (`None` where no update of
    /// the episode produced one).
    pub fn diagnostics(&self) -> [Option<f32>; 9] {
        let l = self.logged;
        [
            l.intrinsic_std,
            l.intrinsic_td_correlation,
            l.policy_entropy,
            l.structure_entropy,
            l.structure_peak,
            l.gradient_q,
            l.gradient_transition,
            l.gradient_contrastive,
            l.gradient_reward,
        ]
    }

    /// The means: `critic, actor, transition, contrastive, reward, alpha, beta,
    /// intrinsic` (`None` for a value no update of the episode produced).
    pub fn means(&self) -> [Option<f32>; FIELDS] {
        let l = self.logged;
        let device = [l.alpha, l.beta, l.intrinsic_reward];
        std::array::from_fn(|i| match i {
            i if i < LOSSES => {
                (self.counts[i] > 0).then(|| (self.sums[i] / self.counts[i] as f64) as f32)
            }
            i => device[i - LOSSES],
        })
    }
}
