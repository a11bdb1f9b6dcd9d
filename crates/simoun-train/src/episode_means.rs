//! An episode's update statistics averaged for `train.csv`, as DrQ-v2's logger averages
//! over its window (the last update alone is one noisy sample).

use simoun_sac::UpdateStats;

/// The logged statistics, in `train.csv`'s column order.
const FIELDS: usize = 8;

/// Running sums and counts of one episode's update statistics.
#[derive(Debug, Clone, Default)]
pub struct EpisodeMeans {
    sums: [f64; FIELDS],
    counts: [u64; FIELDS],
}

fn values(s: &UpdateStats) -> [Option<f32>; FIELDS] {
    [
        Some(s.critic_loss),
        s.actor_loss,
        s.transition_loss,
        s.contrastive_loss,
        s.reward_loss,
        Some(s.alpha),
        s.beta,
        s.intrinsic_reward,
    ]
}

impl EpisodeMeans {
    /// Adds one update's statistics (values an update did not produce are not counted).
    pub fn add(&mut self, stats: &UpdateStats) {
        for (i, v) in values(stats).into_iter().enumerate() {
            if let Some(v) = v {
                self.sums[i] += f64::from(v);
                self.counts[i] += 1;
            }
        }
    }

    /// The means: `critic, actor, transition, contrastive, reward, alpha, beta,
    /// intrinsic` (`None` for a value no update of the episode produced).
    pub fn means(&self) -> [Option<f32>; FIELDS] {
        std::array::from_fn(|i| {
            (self.counts[i] > 0).then(|| (self.sums[i] / self.counts[i] as f64) as f32)
        })
    }
}
