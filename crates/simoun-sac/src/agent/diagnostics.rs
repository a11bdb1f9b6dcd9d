//! Whether an update's mechanisms are working (issue 41): the curiosity bonus's spread
//! across the batch and its correlation with the TD error, Eq. 4's map on a few states
//! against the uniform one, and the gradient each loss puts on the shared encoder. Each
//! is computed on the device and summed into the logged means; none changes what the
//! update computes or draws.

use super::Agent;
use super::batch::BatchTensors;
use super::latents::{Encoder, Latents};
use super::logged::Stat;
use super::losses::CriticSideLosses;
use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;
use simoun_nn::SoftmaxAxis;

/// How many of the batch's states the structure map is measured on.
pub const STRUCTURE_DIAGNOSTIC_STATES: usize = 4;

/// The population standard deviation of `bonus` `[B]`, and Pearson's correlation of
/// `bonus` with `td_abs` `[B]` (0 where either is constant).
pub fn bonus_spread(bonus: Tensor<1>, td_abs: Tensor<1>) -> (Tensor<1>, Tensor<1>) {
    let centred = |x: Tensor<1>| x.clone() - x.mean();
    let (b, d) = (centred(bonus), centred(td_abs));
    let var_b = b.clone().square().mean();
    let var_d = d.clone().square().mean();
    let covariance = (b * d).mean();
    let scale = (var_b.clone() * var_d).sqrt().add_scalar(1e-12);
    (var_b.sqrt(), covariance / scale)
}

/// The rows of maps `[S, N, M]` (each row a distribution over `M`): their mean entropy
/// over `ln M`, and their mean largest weight times `M` (both 1 for uniform rows).
pub fn structure_row_statistics(map: Tensor<3>) -> (Tensor<1>, Tensor<1>) {
    let [_, _, m] = map.dims();
    let entropy = (map.clone() * map.clone().clamp_min(1e-30).log())
        .sum_dim(2)
        .neg()
        .mean()
        .div_scalar((m as f64).ln());
    let peak = map.max_dim(2).mean().mul_scalar(m as f64);
    (entropy, peak)
}

/// Sums the squares of the gradients of a module's parameters.
struct SquaredNorm<'a> {
    grads: &'a GradientsParams,
    sum: Option<Tensor<1>>,
}

impl ModuleVisitor for SquaredNorm<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            let s = g.square().sum();
            self.sum = Some(match self.sum.take() {
                Some(total) => total + s,
                None => s,
            });
        }
    }
}

impl Agent {
    /// Whether a diagnostic taken every `every` updates is due at this update: on the
    /// `every`-th update and each `every` after (never when 0).
    fn diagnostic_due(&self, every: u64) -> bool {
        every > 0 && (self.updates + 1).is_multiple_of(every)
    }

    /// Records this update's diagnostics, before its optimizers step.
    pub(super) fn record_diagnostics(
        &mut self,
        batch: &BatchTensors,
        latents: &Latents,
        losses: &CriticSideLosses,
        bonus: Option<Tensor<1>>,
    ) {
        if let Some(bonus) = bonus {
            let (std, correlation) = bonus_spread(bonus, losses.td_abs.clone());
            self.logged.add(Stat::IntrinsicStd, Some(std));
            self.logged
                .add(Stat::IntrinsicTdCorrelation, Some(correlation));
        }
        if self.diagnostic_due(self.config.structure_diagnostics_every)
            && let Some((entropy, peak)) = self.structure_diagnostics(&batch.obs)
        {
            self.logged.add(Stat::StructureEntropy, Some(entropy));
            self.logged.add(Stat::StructurePeak, Some(peak));
        }
        if self.diagnostic_due(self.config.gradient_diagnostics_every) {
            for (stat, norm) in self.encoder_gradient_norms(batch, latents, &losses.target) {
                self.logged.add(stat, norm);
            }
        }
    }

    /// [`structure_row_statistics`] of Eq. 4's map (the configured reading) on the first
    /// [`STRUCTURE_DIAGNOSTIC_STATES`] states of `obs`; `None` without a structural module.
    fn structure_diagnostics(&self, obs: &Tensor<5>) -> Option<(Tensor<1>, Tensor<1>)> {
        let e = self.encoders.as_ref()?;
        let settings = self.config.encoder.as_ref()?;
        let dual = e.online.dual_path()?;
        let states = STRUCTURE_DIAGNOSTIC_STATES.min(obs.dims()[0]);
        let map = dual
            .clone()
            .no_grad()
            .structure_map(obs.clone().narrow(0, 0, states), settings.interaction_outer)?
            .detach();
        // Normalised over the queries, the columns are the distributions.
        let map = match settings.interaction_axis {
            SoftmaxAxis::Queries => map.swap_dims(1, 2),
            SoftmaxAxis::Keys => map,
        };
        Some(structure_row_statistics(map))
    }

    /// The L2 norm of each of `L_Q`, `L_tran`, `L_con` and `L_re`'s gradients on the
    /// online encoder's parameters, each from a backward pass of its own over a fresh
    /// forward pass (against the update's own target; nothing random is drawn).
    fn encoder_gradient_norms(
        &self,
        batch: &BatchTensors,
        l: &Latents,
        target: &Tensor<2>,
    ) -> Vec<(Stat, Option<Tensor<1>>)> {
        let Some(e) = &self.encoders else {
            return Vec::new();
        };
        let norm = |loss: Option<Tensor<1>>| {
            let mut grads = loss?.backward();
            let g = GradientsParams::from_module(&mut grads, &e.online);
            let mut visitor = SquaredNorm {
                grads: &g,
                sum: None,
            };
            e.online.visit(&mut visitor);
            visitor.sum.map(|s| Tensor::from_inner(s).sqrt())
        };
        let q = {
            let (online, q_states) = self.online_views(batch);
            let states = [vec![online.state], q_states].concat();
            self.q_loss(&states, &batch.action, target.clone()).loss
        };
        // A fresh recorded pass for each auxiliary loss that is on.
        let online = || self.encode(batch.obs.clone(), Encoder::Online);
        let aux = &self.auxiliary;
        let tran = aux
            .transition
            .is_some()
            .then(|| self.transition_term(batch, &online(), l));
        let con = aux
            .contrastive
            .is_some()
            .then(|| self.contrastive_term(batch, &online()));
        let re = aux
            .reward
            .is_some()
            .then(|| self.reward_term(batch, &online()));
        vec![
            (Stat::GradientQ, norm(Some(q))),
            (Stat::GradientTransition, norm(tran.flatten())),
            (Stat::GradientContrastive, norm(con.flatten())),
            (Stat::GradientReward, norm(re.flatten())),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::super::device_reads::read_floats;
    use super::*;
    use crate::config::AgentConfig;
    use burn::tensor::Device;
    use simoun_nn::PixelEncoder;

    fn close(got: Option<f32>, want: f64, what: &str) {
        let got = f64::from(got.unwrap_or_else(|| panic!("{what}: not logged")));
        assert!(
            (got - want).abs() <= 1e-4 * (1.0 + want.abs()),
            "{what}: logged {got}, by hand {want}"
        );
    }

    /// Population std and Pearson's r, written out in f64.
    fn spread_by_hand(b: &[f32], d: &[f32]) -> (f64, f64) {
        let n = b.len() as f64;
        let mean = |x: &[f32]| x.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let (mb, md) = (mean(b), mean(d));
        let (mut vb, mut vd, mut c) = (0.0, 0.0, 0.0);
        for (&x, &y) in b.iter().zip(d) {
            let (x, y) = (f64::from(x) - mb, f64::from(y) - md);
            vb += x * x / n;
            vd += y * y / n;
            c += x * y / n;
        }
        (
            vb.sqrt(),
            if vb * vd > 0.0 {
                c / (vb * vd).sqrt()
            } else {
                0.0
            },
        )
    }

    #[test]
    fn the_bonus_spread_is_its_std_and_its_correlation_with_the_td_error() {
        let device = Device::flex();
        let t = |v: &[f32]| Tensor::<1>::from_floats(v, &device);
        let (std, r) = bonus_spread(t(&[1.0, 2.0, 4.0, 5.0]), t(&[0.5, 0.1, 0.9, 2.0]));
        // mean 3, deviations -2 -1 1 2: variance 2.5; r = 0.95 / sqrt(2.5 * 0.501875).
        close(read_floats(std).first().copied(), 2.5f64.sqrt(), "std");
        close(read_floats(r).first().copied(), 0.848_120, "r");
        // A uniform offset: no spread, no correlation.
        let (std, r) = bonus_spread(t(&[0.3; 4]), t(&[0.5, 0.1, 0.9, 2.0]));
        assert_eq!(read_floats(std)[0], 0.0);
        assert!(read_floats(r)[0].abs() < 1e-6);
    }

    #[test]
    fn uniform_rows_score_one_and_peaked_rows_less_entropy_and_more_peak() {
        let device = Device::flex();
        let stats = |rows: Vec<f32>| {
            let n = rows.len() / 4;
            let (h, p) = structure_row_statistics(
                Tensor::<1>::from_floats(rows.as_slice(), &device).reshape([1, n, 4]),
            );
            (read_floats(h)[0], read_floats(p)[0])
        };
        let (h, p) = stats(vec![0.25; 8]);
        assert!((h - 1.0).abs() < 1e-6 && (p - 1.0).abs() < 1e-6, "{h} {p}");
        // One-hot: entropy 0, peak 4. [0.5, 0.25, 0.25, 0]: (0.5 ln 2 + 0.5 ln 4) / ln 4.
        let (h, p) = stats(vec![0.0, 1.0, 0.0, 0.0, 0.5, 0.25, 0.25, 0.0]);
        assert!((h - 0.375).abs() < 1e-6, "{h}");
        assert!((p - 3.0).abs() < 1e-6, "{p}");
    }

    /// `||grad||` of `loss` on the encoder's parameters, summed on the host in f64.
    fn norm_by_hand(loss: Tensor<1>, encoder: &PixelEncoder) -> f64 {
        struct Sum<'a>(&'a GradientsParams, f64);
        impl ModuleVisitor for Sum<'_> {
            fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
                if let Some(g) = self.0.get::<D>(p.id) {
                    self.1 += read_floats(g)
                        .iter()
                        .map(|&x| f64::from(x).powi(2))
                        .sum::<f64>();
                }
            }
        }
        let mut grads = loss.backward();
        let g = GradientsParams::from_module(&mut grads, encoder);
        let mut sum = Sum(&g, 0.0);
        encoder.visit(&mut sum);
        sum.1.sqrt()
    }

    /// One update of a tiny Simoun agent with every diagnostic due logs what the same
    /// steps give written out by hand on a twin agent: the bonus's std and correlation
    /// with `|y - (Q1 + Q2) / 2|` (itself checked against the critic), the map's row
    /// statistics on the first states, each loss's gradient norm on the encoder, and the
    /// policy's entropy.
    #[test]
    fn an_update_logs_each_diagnostic_as_a_hand_computation_gives() {
        // The device's generator is process-wide: the draws below are replayed.
        let _turn = super::super::baseline_checks::rng_turn();
        let device = Device::flex().autodiff();
        let mut config = AgentConfig::simoun_dmc(3, 24);
        config.hidden_dim = 16;
        config.aux_hidden_dim = 16;
        config.structure_diagnostics_every = 1;
        config.gradient_diagnostics_every = 1;
        let (b, side) = (6, 24);
        let host = super::super::baseline_checks::random_batch(b, side, 2);
        let mut agent = Agent::new(config.clone(), 0, 2, &device, 4).unwrap();
        let mut twin = Agent::new(config, 0, 2, &device, 4).unwrap();
        let batch = agent.pixel_batch(&host, [side, side]);
        // By hand, on the twin: the update's steps up to its optimizers.
        device.seed(9);
        let l = twin.latents(&batch);
        let rewards = twin.rewards(&batch, &l, 0);
        let bonus = read_floats(rewards.bonus.clone().expect("Simoun's curiosity"));
        let losses = twin.critic_side_losses(&batch, &l, rewards);
        let td = read_floats(losses.td_abs.clone());
        let (q1, q2) = twin
            .critic
            .taken(l.online.state.clone(), batch.action.clone());
        let target = read_floats(losses.target.clone());
        let (q1, q2) = (read_floats(q1), read_floats(q2));
        for i in 0..b {
            let want = (target[i] - (q1[i] + q2[i]) / 2.0).abs();
            assert!((td[i] - want).abs() < 1e-5, "|TD| of sample {i}");
        }
        let (std, r) = spread_by_hand(&bonus, &td);
        assert!(std > 0.0, "the bonus varies across this batch");
        let encoder = twin.encoder().unwrap().clone();
        let settings = twin.config.encoder.clone().unwrap();
        let map = encoder
            .dual_path()
            .unwrap()
            .structure_map(
                batch.obs.clone().narrow(0, 0, 4),
                settings.interaction_outer,
            )
            .unwrap();
        let [_, rows, m] = map.dims();
        let values = read_floats(map);
        let (mut h, mut peak) = (0.0f64, 0.0f64);
        for row in values.chunks(m) {
            h -= row
                .iter()
                .filter(|&&x| x > 0.0)
                .map(|&x| f64::from(x) * f64::from(x).ln())
                .sum::<f64>();
            peak += row.iter().fold(0.0f64, |a, &x| a.max(f64::from(x)));
        }
        let count = (4 * rows) as f64;
        let (h, peak) = (h / count / (m as f64).ln(), peak / count * m as f64);
        let (online, q_states) = twin.online_views(&batch);
        let states = [vec![online.state], q_states].concat();
        let q_loss = twin
            .q_loss(&states, &batch.action, losses.target.clone())
            .loss;
        let fresh = || twin.encode(batch.obs.clone(), Encoder::Online);
        let grads = [
            norm_by_hand(q_loss, &encoder),
            norm_by_hand(
                twin.transition_term(&batch, &fresh(), &l).unwrap(),
                &encoder,
            ),
            norm_by_hand(twin.contrastive_term(&batch, &fresh()).unwrap(), &encoder),
            norm_by_hand(twin.reward_term(&batch, &fresh()).unwrap(), &encoder),
        ];
        // The critic side's step, then the policy's entropy at its step, as the update
        // takes them (nothing above drew from the device's generator since the target).
        twin.step_critic_side(&losses);
        let states = twin.policy_states(batch.obs.clone());
        let alpha = twin.temperature.alpha().detach().reshape([1, 1]);
        let log_prob = read_floats(twin.policy_objective(states, alpha).log_prob);
        let entropy = -log_prob.iter().map(|&x| f64::from(x)).sum::<f64>() / b as f64;
        // The agent's own update, from the same draws.
        device.seed(9);
        agent.update(&batch, 0).expect("finite losses");
        let logged = agent.take_logged_means();
        close(logged.intrinsic_std, std, "intrinsic_std");
        close(logged.intrinsic_td_correlation, r, "intrinsic_td_corr");
        close(logged.structure_entropy, h, "structure_entropy");
        close(logged.structure_peak, peak, "structure_peak");
        close(logged.gradient_q, grads[0], "grad_norm_q");
        close(logged.gradient_transition, grads[1], "grad_norm_tran");
        close(logged.gradient_contrastive, grads[2], "grad_norm_con");
        close(logged.gradient_reward, grads[3], "grad_norm_re");
        assert!(grads.iter().all(|&g| g > 0.0), "{grads:?}");
        close(logged.policy_entropy, entropy, "policy_entropy");
        // The diagnostics change nothing the update computes or draws.
        let mut quiet = twin.config.clone();
        quiet.structure_diagnostics_every = 0;
        quiet.gradient_diagnostics_every = 0;
        let mut quiet = Agent::new(quiet, 0, 2, &device, 4).unwrap();
        device.seed(9);
        quiet.update(&batch, 0).unwrap();
        assert_eq!(quiet.weights_fingerprint(), agent.weights_fingerprint());
        // Nothing due at the next update but the per-update statistics.
        let mut config = twin.config.clone();
        config.structure_diagnostics_every = 2;
        config.gradient_diagnostics_every = 0;
        let mut later = Agent::new(config, 0, 2, &device, 4).unwrap();
        later.update(&batch, 0).unwrap();
        let logged = later.take_logged_means();
        assert!(logged.structure_entropy.is_none() && logged.gradient_q.is_none());
        assert!(logged.intrinsic_std.is_some() && logged.policy_entropy.is_some());
    }
}
