//! The logged statistics that live on the device (alpha, beta, the intrinsic bonus and
//! the diagnostics of issue 41: the bonus's spread and its correlation with the TD error,
//! the policy's entropy, the structure map's peakedness, each loss's gradient on the
//! encoder): summed over the updates that produce them and read once, when a log row is
//! written, instead of once per update.

use super::device_reads::read_floats;
use burn::tensor::Tensor;

/// How many statistics are kept.
const STATS: usize = 12;

/// One logged statistic (its slot in the sums).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Stat {
    Alpha,
    Beta,
    IntrinsicReward,
    IntrinsicStd,
    IntrinsicTdCorrelation,
    PolicyEntropy,
    StructureEntropy,
    StructurePeak,
    GradientQ,
    GradientTransition,
    GradientContrastive,
    GradientReward,
}

/// The means of the device-side statistics over the updates since the last read (each
/// over the updates that produced it: every update, those that step the actor, or the
/// diagnostic ones every `*_diagnostics_every` updates).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoggedMeans {
    /// alpha after each update.
    pub alpha: Option<f32>,
    /// beta of the structural interaction.
    pub beta: Option<f32>,
    /// The mean intrinsic bonus added to the rewards.
    pub intrinsic_reward: Option<f32>,
    /// The bonus's standard deviation across the batch (0: a uniform reward offset).
    pub intrinsic_std: Option<f32>,
    /// Pearson's correlation across the batch of the bonus with the absolute TD error
    /// `|y - (Q1 + Q2) / 2|` of the Q loss's first view.
    pub intrinsic_td_correlation: Option<f32>,
    /// The policy's entropy `-E[log pi]` at the actor's step (one sample per state when
    /// continuous, exact when discrete).
    pub policy_entropy: Option<f32>,
    /// Eq. 4's map `X` on a few states of the batch: its rows' mean entropy over `ln M`
    /// (1: uniform).
    pub structure_entropy: Option<f32>,
    /// The same rows' mean largest weight times `M` (1: uniform).
    pub structure_peak: Option<f32>,
    /// The L2 norm of `L_Q`'s gradient on the online encoder's parameters.
    pub gradient_q: Option<f32>,
    /// The same for `L_tran`.
    pub gradient_transition: Option<f32>,
    /// The same for `L_con`.
    pub gradient_contrastive: Option<f32>,
    /// The same for `L_re`.
    pub gradient_reward: Option<f32>,
}

/// Running sums (detached, so no autodiff graph grows across updates) and counts.
#[derive(Debug, Clone, Default)]
pub(super) struct DeviceSums {
    sums: [Option<Tensor<1>>; STATS],
    counts: [u64; STATS],
}

impl DeviceSums {
    /// Adds one update's value of `stat` (a `[1]` tensor), when present.
    pub(super) fn add(&mut self, stat: Stat, value: Option<Tensor<1>>) {
        let Some(v) = value else { return };
        let i = stat as usize;
        let v = v.detach();
        self.sums[i] = Some(match self.sums[i].take() {
            Some(sum) => sum + v,
            None => v,
        });
        self.counts[i] += 1;
    }

    /// The means since the last call, in one read (none when nothing was added), and a
    /// fresh start.
    pub(super) fn take(&mut self) -> LoggedMeans {
        let present: Vec<Tensor<1>> = self.sums.iter().flatten().cloned().collect();
        let mut read = if present.is_empty() {
            Vec::new()
        } else {
            read_floats(Tensor::cat(present, 0))
        }
        .into_iter();
        let m: [Option<f32>; STATS] = std::array::from_fn(|i| {
            self.sums[i]
                .as_ref()
                .and_then(|_| read.next())
                .map(|sum| (f64::from(sum) / self.counts[i] as f64) as f32)
        });
        *self = Self::default();
        let at = |s: Stat| m[s as usize];
        LoggedMeans {
            alpha: at(Stat::Alpha),
            beta: at(Stat::Beta),
            intrinsic_reward: at(Stat::IntrinsicReward),
            intrinsic_std: at(Stat::IntrinsicStd),
            intrinsic_td_correlation: at(Stat::IntrinsicTdCorrelation),
            policy_entropy: at(Stat::PolicyEntropy),
            structure_entropy: at(Stat::StructureEntropy),
            structure_peak: at(Stat::StructurePeak),
            gradient_q: at(Stat::GradientQ),
            gradient_transition: at(Stat::GradientTransition),
            gradient_contrastive: at(Stat::GradientContrastive),
            gradient_reward: at(Stat::GradientReward),
        }
    }
}
