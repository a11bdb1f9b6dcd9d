//! Intrinsic rewards (Sec. 3.7), added as `r = r_env + C exp(-lambda step) r_int`.
//!
//! - [`CuriosityKind::Simoun`] (**[R]**): the consistency between the two paths' views of
//!   the temporal dynamics. A small model `P` maps the appearance path's feature change
//!   `f^a_{t+1} - f^a_t` to the motion path's feature `f^m_{t+1}` (which encodes the pixel
//!   change `o_{t+1} - o_t`); `r_int = |f^m_{t+1} - P(f^a_{t+1} - f^a_t)|^2` is large where
//!   the paths disagree about what moved. `P` is trained on the same error.
//! - [`CuriosityKind::Icm`]: forward-model error in an inverse-dynamics feature space.
//! - [`CuriosityKind::Ficm`]: prediction error of the frame change (a 16x16 grey
//!   downsample of `o_{t+1} - o_t`), from the state and action.
//!
//! `r_int` is divided by the running root mean square of its past values, so that `C`
//! means the same on every task.

use crate::latent_model::{LatentModel, LatentModelConfig};
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// Which intrinsic reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CuriosityKind {
    /// No intrinsic reward.
    None,
    /// Motion-appearance consistency (Simoun).
    Simoun,
    /// Intrinsic curiosity module (Pathak et al.).
    Icm,
    /// Frame-change prediction error (flow-based curiosity, with frame differences).
    Ficm,
}

/// Side of the frame-change target FICM predicts.
pub const FICM_SIDE: usize = 16;

/// Builds a [`Curiosity`] module.
#[derive(Config, Debug)]
pub struct CuriosityConfig {
    /// Which intrinsic reward.
    pub kind: CuriosityKind,
    /// Size of each path's feature.
    pub d_feature: usize,
    /// Size of the fused state.
    pub d_state: usize,
    /// Action size.
    pub action_dim: usize,
    /// Hidden size of its models.
    #[config(default = 256)]
    pub d_hidden: usize,
}

impl CuriosityConfig {
    /// The module.
    pub fn init(&self, device: &Device) -> Curiosity {
        let model = |i, o| {
            LatentModelConfig::new(i, o)
                .with_d_hidden(self.d_hidden)
                .init(device)
        };
        let d = self.d_feature;
        Curiosity {
            consistency: (self.kind == CuriosityKind::Simoun).then(|| model(d, d)),
            icm: (self.kind == CuriosityKind::Icm).then(|| Icm {
                embed: model(self.d_state, d),
                inverse: model(2 * d, self.action_dim),
                forward: model(d + self.action_dim, d),
            }),
            ficm: (self.kind == CuriosityKind::Ficm)
                .then(|| model(self.d_state + self.action_dim, FICM_SIDE * FICM_SIDE)),
        }
    }
}

/// What the intrinsic rewards read for a batch of transitions (all detached by the module).
#[derive(Debug, Clone)]
pub struct CuriosityInputs {
    /// Fused state `s_t`.
    pub state: Tensor<2>,
    /// Fused state `s_{t+1}` (momentum encoder).
    pub next_state: Tensor<2>,
    /// `f^a_t`.
    pub appearance: Tensor<2>,
    /// `f^a_{t+1}` (momentum encoder).
    pub next_appearance: Tensor<2>,
    /// `f^m_{t+1}` (momentum encoder).
    pub next_motion: Tensor<2>,
    /// The action.
    pub action: Tensor<2>,
    /// `o_{t+1} - o_t` downsampled to `FICM_SIDE^2` grey values (FICM only).
    pub frame_change: Option<Tensor<2>>,
}

/// The intrinsic-reward models.
#[derive(Module, Debug)]
pub struct Curiosity {
    consistency: Option<LatentModel>,
    icm: Option<Icm>,
    ficm: Option<LatentModel>,
}

#[derive(Module, Debug)]
struct Icm {
    embed: LatentModel,
    inverse: LatentModel,
    forward: LatentModel,
}

impl Curiosity {
    /// Per-transition prediction errors `[B]` (with gradient, for training) and the
    /// auxiliary loss that trains the module's own models; `None` without curiosity.
    pub fn errors(&self, x: &CuriosityInputs) -> Option<(Tensor<1>, Tensor<1>)> {
        let per_row = |e: Tensor<2>| {
            let [b, _] = e.dims();
            e.square().mean_dim(1).reshape([b])
        };
        if let Some(p) = &self.consistency {
            let change = x.next_appearance.clone().detach() - x.appearance.clone().detach();
            let err = per_row(p.forward(change) - x.next_motion.clone().detach());
            return Some((err.clone(), err.mean()));
        }
        if let Some(icm) = &self.icm {
            let phi = icm.embed.forward(x.state.clone().detach());
            let phi_next = icm.embed.forward(x.next_state.clone().detach());
            let inverse = icm
                .inverse
                .forward(Tensor::cat(vec![phi.clone(), phi_next.clone()], 1));
            let inverse_loss = (inverse - x.action.clone()).square().mean();
            let predicted = icm
                .forward
                .forward(Tensor::cat(vec![phi, x.action.clone()], 1));
            let err = per_row(predicted - phi_next.detach());
            return Some((err.clone(), err.mean() + inverse_loss));
        }
        if let (Some(model), Some(change)) = (&self.ficm, &x.frame_change) {
            let input = Tensor::cat(vec![x.state.clone().detach(), x.action.clone()], 1);
            let err = per_row(model.forward(input) - change.clone());
            return Some((err.clone(), err.mean()));
        }
        None
    }
}

/// `C exp(-lambda step) r_int / rms(r_int)`: the schedule and the normalisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntrinsicScale {
    /// Temperature `C` (0.2).
    pub c: f64,
    /// Decay `lambda` per env step (2e-5).
    pub lambda: f64,
    /// Running mean of `r_int^2`.
    pub mean_square: f64,
    /// Values seen.
    pub count: u64,
}

impl IntrinsicScale {
    /// A fresh schedule.
    pub fn new(c: f64, lambda: f64) -> Self {
        Self {
            c,
            lambda,
            mean_square: 0.0,
            count: 0,
        }
    }

    /// Updates the running RMS with a batch of raw errors and returns the bonuses to add
    /// to the rewards at `env_step`.
    pub fn bonus(&mut self, raw: &[f32], env_step: u64) -> Vec<f32> {
        for &r in raw {
            self.count += 1;
            let r = f64::from(r);
            self.mean_square += (r * r - self.mean_square) / self.count as f64;
        }
        let rms = self.mean_square.sqrt().max(1e-8);
        let weight = self.c * (-self.lambda * env_step as f64).exp();
        raw.iter()
            .map(|&r| (weight * f64::from(r) / rms) as f32)
            .collect()
    }
}
