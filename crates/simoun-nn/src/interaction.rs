//! The interaction between the two paths' feature maps (Sec. 3.6), between the conv trunks
//! and the FC heads.
//!
//! - [`InteractionKind::Structural`] (Simoun's, **[R]** reconstructed): *motion structure*
//!   from the appearance path by inter-frame attention (queries from frame `t`'s appearance
//!   map, keys and values from frame `t-1`'s): the attended map is where each location's
//!   content was one frame earlier, so `F^a_t - attend(F^a_t -> F^a_{t-1})` is a
//!   feature-level variation map, projected by a 1x1 conv and added to the motion map;
//!   *appearance structure* from the motion path by spatial gating: `sigmoid(conv1x1(F^m))`
//!   re-weights the appearance map where things move. Both additions are scaled by
//!   `beta` (learned from 0, or fixed), so at `beta = 0` the module is the identity.
//! - [`InteractionKind::CrossAttention`] (Eq. 4-5): `X = softmax(Q^a K^m)`,
//!   `F^m += V^m X`, `F^a += V^a X`, with Q, K, V from 1x1 convolutions.
//! - [`InteractionKind::None`]: the paths stay independent.
//!
//! Keys and values are average-pooled to about `pool_to x pool_to` positions (**[R]**):
//! full `N x N` attention over DMControl's 35x35 maps would take 1.5 M scores per sample.

use crate::attention::attention;
use crate::conv::ValidConv2d;
use crate::init;
use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::pool::AvgPool2dConfig;
use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// Which interaction runs between the paths.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InteractionKind {
    /// No exchange.
    None,
    /// Inter-frame attention and spatial gating, scaled by beta (Simoun).
    Structural,
    /// Vanilla cross-attention (Eq. 4-5), the ablation of Fig. A10.
    CrossAttention,
}

/// How beta is set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BetaMode {
    /// A learnable scalar starting at 0 (Table A4: 0.00, 0.15, 0.23, 0.21).
    Learned,
    /// A constant (0.25, 0.5, 0.75 in Table A4).
    Fixed(f32),
}

/// Builds an [`Interaction`].
#[derive(Config, Debug)]
pub struct InteractionConfig {
    /// Which interaction.
    pub kind: InteractionKind,
    /// Beta of the structural module.
    pub beta: BetaMode,
    /// Channels of both feature maps.
    #[config(default = 32)]
    pub channels: usize,
    /// Query/key size of the attention.
    #[config(default = 16)]
    pub key_dim: usize,
    /// Keys and values are pooled to about this many positions per side.
    #[config(default = 7)]
    pub pool_to: usize,
}

impl InteractionConfig {
    /// The module.
    pub fn init(&self, device: &Device) -> Interaction {
        let (c, d) = (self.channels, self.key_dim);
        let one = |i, o| init::conv(i, o, 1, 1, device);
        let structural = (self.kind == InteractionKind::Structural).then(|| Structural {
            query: one(c, d),
            key: one(c, d),
            motion_out: one(c, c),
            gate: one(c, 1),
            beta: match self.beta {
                BetaMode::Learned => Some(Param::from_tensor(Tensor::zeros([1], device))),
                BetaMode::Fixed(_) => None,
            },
            fixed_beta: match self.beta {
                BetaMode::Fixed(b) => b,
                BetaMode::Learned => 0.0,
            },
        });
        let cross = (self.kind == InteractionKind::CrossAttention).then(|| CrossAttention {
            query_a: one(c, d),
            key_m: one(c, d),
            value_m: one(c, c),
            value_a: one(c, c),
        });
        Interaction {
            structural,
            cross,
            key_dim: d,
            pool_to: self.pool_to,
        }
    }
}

/// The interaction module; see the module docs.
#[derive(Module, Debug)]
pub struct Interaction {
    structural: Option<Structural>,
    cross: Option<CrossAttention>,
    #[module(skip)]
    key_dim: usize,
    #[module(skip)]
    pool_to: usize,
}

#[derive(Module, Debug)]
struct Structural {
    query: ValidConv2d,
    key: ValidConv2d,
    motion_out: ValidConv2d,
    gate: ValidConv2d,
    beta: Option<Param<Tensor<1>>>,
    #[module(skip)]
    fixed_beta: f32,
}

#[derive(Module, Debug)]
struct CrossAttention {
    query_a: ValidConv2d,
    key_m: ValidConv2d,
    value_m: ValidConv2d,
    value_a: ValidConv2d,
}

impl Interaction {
    /// The current beta (`None` for the modules without one).
    pub fn beta(&self) -> Option<Tensor<1>> {
        self.structural.as_ref().map(|s| match &s.beta {
            Some(b) => b.val(),
            None => {
                let device = s.gate.weight.val().device();
                Tensor::from_floats([s.fixed_beta], &device)
            }
        })
    }

    /// Exchanges structure between the motion map and the newest appearance map;
    /// `appearance` holds one map per frame, oldest first. Returns the updated
    /// `(motion, newest appearance)` maps.
    pub fn forward(&self, motion: Tensor<4>, appearance: &[Tensor<4>]) -> (Tensor<4>, Tensor<4>) {
        let current = appearance.last().expect("at least one frame").clone();
        if let Some(s) = &self.structural {
            let previous = appearance[appearance.len().saturating_sub(2)].clone();
            let beta = self.beta().expect("structural has a beta");
            let [b, c, h, w] = current.dims();
            let pooled = self.pool(previous);
            let attended = self.attend(
                s.query.forward(current.clone()),
                s.key.forward(pooled.clone()),
                pooled,
            );
            let variation = current.clone() - attended.reshape([b, c, h, w]);
            let beta4 = beta.reshape([1, 1, 1, 1]);
            let motion_structure = s.motion_out.forward(variation) * beta4.clone();
            let appearance = Self::gated(s, motion.clone(), current, beta4);
            return (motion + motion_structure, appearance);
        }
        if let Some(x) = &self.cross {
            let [b, c, h, w] = current.dims();
            let pooled_m = self.pool(motion.clone());
            let pooled_a = self.pool(current.clone());
            // One attention for both value maps: the weights are shared.
            let values = Tensor::cat(
                vec![
                    x.value_m.forward(pooled_m.clone()),
                    x.value_a.forward(pooled_a),
                ],
                1,
            );
            let attended = self.attend(
                x.query_a.forward(current.clone()),
                x.key_m.forward(pooled_m),
                values,
            );
            let from_m = attended.clone().narrow(1, 0, c).reshape([b, c, h, w]);
            let appearance = Self::attended_appearance(current, attended.narrow(1, c, c));
            return (motion + from_m, appearance);
        }
        (motion, current)
    }

    /// The updated newest appearance map alone, as [`Self::forward`] returns it: it
    /// depends on the motion map and the newest appearance map only (frame `t-1` and the
    /// attention feed the motion path), so callers that need only the appearance feature
    /// (L_con's keys) skip the rest.
    pub fn appearance(&self, motion: Tensor<4>, current: Tensor<4>) -> Tensor<4> {
        if let Some(s) = &self.structural {
            let beta = self.beta().expect("structural has a beta");
            return Self::gated(s, motion, current, beta.reshape([1, 1, 1, 1]));
        }
        if let Some(x) = &self.cross {
            let attended = self.attend(
                x.query_a.forward(current.clone()),
                x.key_m.forward(self.pool(motion)),
                x.value_a.forward(self.pool(current.clone())),
            );
            return Self::attended_appearance(current, attended);
        }
        current
    }

    /// The structural module's appearance map: `F^a + F^a sigmoid(conv1x1(F^m)) beta`.
    fn gated(s: &Structural, motion: Tensor<4>, current: Tensor<4>, beta4: Tensor<4>) -> Tensor<4> {
        let gate = sigmoid(s.gate.forward(motion));
        current.clone() + current * gate * beta4
    }

    /// Cross-attention's appearance map `F^a + V^a X`: the appearance map plus its
    /// attended values `[B, C, N]`.
    fn attended_appearance(current: Tensor<4>, attended: Tensor<3>) -> Tensor<4> {
        let dims = current.dims();
        current + attended.reshape(dims)
    }

    fn pool(&self, map: Tensor<4>) -> Tensor<4> {
        let [_, _, h, w] = map.dims();
        let kh = (h / self.pool_to).max(1);
        let kw = (w / self.pool_to).max(1);
        if kh == 1 && kw == 1 {
            return map;
        }
        AvgPool2dConfig::new([kh, kw]).init().forward(map)
    }

    /// `V softmax(Q^T K / sqrt(d))^T` of queries `[B, d, h, w]` over keys and values
    /// `[B, d | C, hp, wp]`: `[B, C, h w]`.
    fn attend(&self, q: Tensor<4>, k: Tensor<4>, v: Tensor<4>) -> Tensor<3> {
        let scale = 1.0 / (self.key_dim as f64).sqrt();
        attention(
            q.flatten::<3>(2, 3),
            k.flatten::<3>(2, 3),
            v.flatten::<3>(2, 3),
            scale,
        )
    }
}
