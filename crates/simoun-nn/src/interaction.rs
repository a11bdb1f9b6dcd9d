//! The interaction between the two paths' feature maps, between the conv trunks and the FC
//! heads.
//!
//! - [`InteractionKind::Structural`] (the paper's structural interactive module, Eq. 4-6):
//!   every appearance map goes through a 1x1 conv; frame `t-1`'s is the query and the
//!   other frames' (`t-2` and `t` for `k = 3`) are keys;
//!   `X = softmax(sum_j softmax(Q^T K_j))` is an `N x N` map over positions;
//!   `X^m = X . F^m_t^` and `X^a = X . F^a_t^` (values from two more 1x1 convs) are the
//!   motion-appearance structure masks, and `F <- F + beta X` on both paths.
//! - [`InteractionKind::GatedR1`] (the earlier reconstruction from the supplementary
//!   alone): inter-frame attention from frame `t` to `t-1` gives a variation map added to
//!   the motion map, and a sigmoid gate from the motion map re-weights the appearance map.
//! - [`InteractionKind::CrossAttention`]: `X = softmax(Q^a K^m)`, `F^m += V^m X`,
//!   `F^a += V^a X` (the ablation of Fig. A10).
//! - [`InteractionKind::None`]: the paths stay independent.
//!
//! At `beta = 0` the structural modules are the identity.

use crate::init;
use crate::valid_conv::ValidConv2d;
use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::pool::AvgPool2dConfig;
use burn::tensor::activation::sigmoid;
use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};
use simoun_kernels::attention::attention;
use simoun_kernels::conv::ConvChoice;
use simoun_kernels::structure_attention::{
    AttentionPath, OuterNorm, SoftmaxAxis, structure_attention_by, structure_map,
};

/// Which interaction runs between the paths.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InteractionKind {
    /// No exchange.
    None,
    /// The paper's structural interactive module (Eq. 4-6).
    Structural,
    /// The earlier reconstruction: inter-frame attention and spatial gating.
    #[serde(rename = "gated-r1")]
    GatedR1,
    /// Vanilla cross-attention, the ablation of Fig. A10.
    CrossAttention,
}

impl InteractionKind {
    /// The positions the attention runs over unless configured: the full map for the
    /// paper's module, about 7x7 for the earlier modules (as they were run).
    pub fn default_positions(self) -> InteractionPositions {
        match self {
            Self::Structural | Self::None => InteractionPositions::Full,
            Self::GatedR1 | Self::CrossAttention => InteractionPositions::Pooled(7),
        }
    }

    /// The query/key channels unless configured: the map's own `c` for the paper's
    /// module (its convs keep the `c x h x w` shape), 16 for the earlier modules.
    pub fn default_key_dim(self, channels: usize) -> usize {
        match self {
            Self::Structural | Self::None => channels,
            Self::GatedR1 | Self::CrossAttention => 16,
        }
    }

    /// The score scaling unless configured: none for the paper's module (Eq. 4 has
    /// none), `1/sqrt(d)` for the earlier modules.
    pub fn default_scale(self) -> AttentionScale {
        match self {
            Self::Structural | Self::None => AttentionScale::None,
            Self::GatedR1 | Self::CrossAttention => AttentionScale::SqrtD,
        }
    }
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

/// Which positions the attention runs over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InteractionPositions {
    /// Every position of the map (`35 x 35 = 1225` on DMControl): the paper's reading.
    Full,
    /// Maps average-pooled to about `N x N` positions; the masks are brought back to the
    /// map's size bilinearly (structural) or the keys alone are pooled (the others).
    Pooled(usize),
}

/// The scaling of attention scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AttentionScale {
    /// Scores as they are.
    None,
    /// Scores divided by `sqrt(d)` (transformers' scaling).
    SqrtD,
}

/// Builds an [`Interaction`].
#[derive(Config, Debug)]
pub struct InteractionConfig {
    /// Which interaction.
    pub kind: InteractionKind,
    /// Beta of the structural modules.
    pub beta: BetaMode,
    /// Channels of both feature maps.
    #[config(default = 32)]
    pub channels: usize,
    /// Query/key channels; `None` takes [`InteractionKind::default_key_dim`].
    #[config(default = "None")]
    pub key_dim: Option<usize>,
    /// Positions of the attention; `None` takes [`InteractionKind::default_positions`].
    #[config(default = "None")]
    pub positions: Option<InteractionPositions>,
    /// Score scaling; `None` takes [`InteractionKind::default_scale`].
    #[config(default = "None")]
    pub scale: Option<AttentionScale>,
    /// The convolution implementation of its 1x1 convs.
    #[config(default = "ConvChoice::default()")]
    pub conv: ConvChoice,
    /// Eq. 4's outer softmax as printed, or the inner maps' mean (structural only).
    #[config(default = "OuterNorm::Softmax")]
    pub outer: OuterNorm,
    /// The axis Eq. 4's softmaxes normalise (structural only).
    #[config(default = "SoftmaxAxis::Keys")]
    pub axis: SoftmaxAxis,
    /// The structural module's attention implementation (the backend's own, the one-map
    /// composition, or burn's).
    #[config(default = "AttentionPath::Auto")]
    pub attention: AttentionPath,
}

impl InteractionConfig {
    /// The query/key channels in force.
    pub fn resolved_key_dim(&self) -> usize {
        self.key_dim
            .unwrap_or_else(|| self.kind.default_key_dim(self.channels))
    }

    /// The module.
    pub fn init(&self, device: &Device) -> Interaction {
        let (c, d) = (self.channels, self.resolved_key_dim());
        let one = |i, o| init::conv(i, o, 1, 1, device).with_choice(self.conv);
        let beta = || match self.beta {
            BetaMode::Learned => Some(Param::from_tensor(Tensor::zeros([1], device))),
            BetaMode::Fixed(_) => None,
        };
        let fixed_beta = match self.beta {
            BetaMode::Fixed(b) => b,
            BetaMode::Learned => 0.0,
        };
        let structural = (self.kind == InteractionKind::Structural).then(|| Structural {
            query: one(c, d),
            key: one(c, d),
            motion_value: one(c, c),
            appearance_value: one(c, c),
            beta: beta(),
            fixed_beta,
        });
        let gated = (self.kind == InteractionKind::GatedR1).then(|| Gated {
            query: one(c, d),
            key: one(c, d),
            motion_out: one(c, c),
            gate: one(c, 1),
            beta: beta(),
            fixed_beta,
        });
        let cross = (self.kind == InteractionKind::CrossAttention).then(|| CrossAttention {
            query_a: one(c, d),
            key_m: one(c, d),
            value_m: one(c, c),
            value_a: one(c, c),
        });
        let scale = match self.scale.unwrap_or(self.kind.default_scale()) {
            AttentionScale::None => 1.0,
            AttentionScale::SqrtD => 1.0 / (d as f64).sqrt(),
        };
        Interaction {
            structural,
            gated,
            cross,
            scale,
            pool_to: match self.positions.unwrap_or(self.kind.default_positions()) {
                InteractionPositions::Full => None,
                InteractionPositions::Pooled(n) => Some(n.max(1)),
            },
            kind: self.kind,
            outer: self.outer,
            axis: self.axis,
            attention: self.attention,
        }
    }
}

/// The interaction module; see the module docs.
#[derive(Module, Debug)]
pub struct Interaction {
    structural: Option<Structural>,
    gated: Option<Gated>,
    cross: Option<CrossAttention>,
    #[module(skip)]
    scale: f64,
    #[module(skip)]
    pool_to: Option<usize>,
    #[module(skip)]
    kind: InteractionKind,
    #[module(skip)]
    outer: OuterNorm,
    #[module(skip)]
    axis: SoftmaxAxis,
    #[module(skip)]
    attention: AttentionPath,
}

/// Eq. 4-6's convolutions and beta.
#[derive(Module, Debug)]
struct Structural {
    query: ValidConv2d,
    key: ValidConv2d,
    motion_value: ValidConv2d,
    appearance_value: ValidConv2d,
    beta: Option<Param<Tensor<1>>>,
    #[module(skip)]
    fixed_beta: f32,
}

#[derive(Module, Debug)]
struct Gated {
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

fn beta_of(beta: &Option<Param<Tensor<1>>>, fixed: f32, like: &ValidConv2d) -> Tensor<1> {
    match beta {
        Some(b) => b.val(),
        None => Tensor::from_floats([fixed], &like.weight.val().device()),
    }
}

impl Interaction {
    /// The current beta (`None` for the modules without one).
    pub fn beta(&self) -> Option<Tensor<1>> {
        if let Some(s) = &self.structural {
            return Some(beta_of(&s.beta, s.fixed_beta, &s.query));
        }
        self.gated
            .as_ref()
            .map(|s| beta_of(&s.beta, s.fixed_beta, &s.gate))
    }

    /// How many of the newest appearance maps the module reads out of a stack of
    /// `frames`: all of them for the paper's module, two for the gated one, one otherwise.
    pub fn frames_read(&self, frames: usize) -> usize {
        match self.kind {
            InteractionKind::Structural => frames,
            InteractionKind::GatedR1 => 2.min(frames),
            InteractionKind::None | InteractionKind::CrossAttention => 1,
        }
    }

    /// Whether the updated appearance map depends on the motion map (the gate and
    /// cross-attention read it; the paper's `X^a` is made of appearance maps alone).
    pub fn appearance_reads_motion(&self) -> bool {
        matches!(
            self.kind,
            InteractionKind::GatedR1 | InteractionKind::CrossAttention
        )
    }

    /// Exchanges structure between the motion map and the newest appearance map;
    /// `appearance` holds the newest [`Self::frames_read`] maps, oldest first. Returns the
    /// updated `(motion, newest appearance)` maps.
    pub fn forward(&self, motion: Tensor<4>, appearance: &[Tensor<4>]) -> (Tensor<4>, Tensor<4>) {
        let current = appearance.last().expect("at least one frame").clone();
        if let Some(s) = &self.structural {
            let beta4 = self
                .beta()
                .expect("structural has a beta")
                .reshape([1, 1, 1, 1]);
            let c = current.dims()[1];
            let values = Tensor::cat(
                vec![
                    s.motion_value.forward(motion.clone()),
                    s.appearance_value.forward(current.clone()),
                ],
                1,
            );
            let masks = self.structure_masks(s, appearance, values);
            let x_m = masks.clone().narrow(1, 0, c);
            let x_a = masks.narrow(1, c, c);
            return (motion + x_m * beta4.clone(), current + x_a * beta4);
        }
        if let Some(s) = &self.gated {
            let previous = appearance[appearance.len().saturating_sub(2)].clone();
            let beta4 = self.beta().expect("gated has a beta").reshape([1, 1, 1, 1]);
            let [b, c, h, w] = current.dims();
            let pooled = self.pool(previous);
            let attended = self.attend(
                s.query.forward(current.clone()),
                s.key.forward(pooled.clone()),
                pooled,
            );
            let variation = current.clone() - attended.reshape([b, c, h, w]);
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

    /// The paper's two structure masks `(X^m, X^a)` of Eq. 5, each `[B, c, h, w]` (before
    /// the `beta` of Eq. 6), for Fig. 7's pictures; `None` for the other modules, which
    /// have no such masks.
    pub fn structure_masks_of(
        &self,
        motion: Tensor<4>,
        appearance: &[Tensor<4>],
    ) -> Option<(Tensor<4>, Tensor<4>)> {
        let s = self.structural.as_ref()?;
        let current = appearance.last().expect("at least one frame").clone();
        let c = current.dims()[1];
        let values = Tensor::cat(
            vec![
                s.motion_value.forward(motion),
                s.appearance_value.forward(current),
            ],
            1,
        );
        let masks = self.structure_masks(s, appearance, values);
        Some((masks.clone().narrow(1, 0, c), masks.narrow(1, c, c)))
    }

    /// The updated newest appearance map alone, as [`Self::forward`] returns it, from the
    /// same appearance maps; `motion` is read only where
    /// [`Self::appearance_reads_motion`] (callers that need only the appearance feature,
    /// L_con's views, skip the motion trunk otherwise).
    pub fn appearance(&self, motion: Option<Tensor<4>>, appearance: &[Tensor<4>]) -> Tensor<4> {
        let current = appearance.last().expect("at least one frame").clone();
        let motion = || {
            motion
                .clone()
                .expect("this interaction reads the motion map")
        };
        if let Some(s) = &self.structural {
            let beta4 = self
                .beta()
                .expect("structural has a beta")
                .reshape([1, 1, 1, 1]);
            let values = s.appearance_value.forward(current.clone());
            return current + self.structure_masks(s, appearance, values) * beta4;
        }
        if let Some(s) = &self.gated {
            let beta = self.beta().expect("gated has a beta");
            return Self::gated(s, motion(), current, beta.reshape([1, 1, 1, 1]));
        }
        if let Some(x) = &self.cross {
            let attended = self.attend(
                x.query_a.forward(current.clone()),
                x.key_m.forward(self.pool(motion())),
                x.value_a.forward(self.pool(current.clone())),
            );
            return Self::attended_appearance(current, attended);
        }
        current
    }

    /// Eq. 4's map `X` `[B, N, M]` over the (pooled) positions of the appearance maps
    /// (oldest first) with the outer normalisation `outer`, for the analysis of its
    /// weights; `None` for the modules without one.
    pub fn structure_map_of(
        &self,
        appearance: &[Tensor<4>],
        outer: OuterNorm,
    ) -> Option<Tensor<3>> {
        let s = self.structural.as_ref()?;
        let (query, keys) = self.queries_and_keys(s, appearance);
        Some(structure_map(query, keys, self.scale, outer, self.axis))
    }

    /// The query `[B, d, N]` (frame `t-1`) and the key frames `[B, K, d, M]` (every other
    /// frame of the stack) of Eq. 4, at the attention's positions.
    fn queries_and_keys(&self, s: &Structural, appearance: &[Tensor<4>]) -> (Tensor<3>, Tensor<4>) {
        let n = appearance.len();
        // Frame t-1 is the query; with a single frame (k = 1) it queries itself.
        let query_index = n.saturating_sub(2);
        let query = self.pool(s.query.forward(appearance[query_index].clone()));
        let [b, d, hp, wp] = query.dims();
        let keys: Vec<Tensor<4>> = (0..n)
            .filter(|&i| i != query_index || n == 1)
            .map(|i| {
                self.pool(s.key.forward(appearance[i].clone()))
                    .reshape([b, 1, d, hp * wp])
            })
            .collect();
        (query.reshape([b, d, hp * wp]), Tensor::cat(keys, 1))
    }

    /// Eq. 4-5: `X . V` for value maps `values` `[B, C, h, w]` (the motion and/or the
    /// appearance value), with the query from frame `t-1` and every other frame of the
    /// stack as a key; `[B, C, h, w]`.
    fn structure_masks(
        &self,
        s: &Structural,
        appearance: &[Tensor<4>],
        values: Tensor<4>,
    ) -> Tensor<4> {
        let [b, c, h, w] = values.dims();
        let (query, keys) = self.queries_and_keys(s, appearance);
        let values = self.pool(values);
        let [_, _, hp, wp] = values.dims();
        let masks = structure_attention_by(
            self.attention,
            query,
            keys,
            values.reshape([b, c, hp * wp]),
            self.scale,
            self.outer,
            self.axis,
        )
        .reshape([b, c, hp, wp]);
        if (hp, wp) == (h, w) {
            return masks;
        }
        interpolate(
            masks,
            InterpolateOptions::new(InterpolateMode::Bilinear)
                .with_align_corners(false)
                .with_output_size([h, w]),
        )
    }

    /// The gated module's appearance map: `F^a + F^a sigmoid(conv1x1(F^m)) beta`.
    fn gated(s: &Gated, motion: Tensor<4>, current: Tensor<4>, beta4: Tensor<4>) -> Tensor<4> {
        let gate = sigmoid(s.gate.forward(motion));
        current.clone() + current * gate * beta4
    }

    /// Cross-attention's appearance map `F^a + V^a X`: the appearance map plus its
    /// attended values `[B, C, N]`.
    fn attended_appearance(current: Tensor<4>, attended: Tensor<3>) -> Tensor<4> {
        let dims = current.dims();
        current + attended.reshape(dims)
    }

    /// The map average-pooled to about `pool_to x pool_to` positions (unchanged at full
    /// resolution).
    fn pool(&self, map: Tensor<4>) -> Tensor<4> {
        let Some(pool_to) = self.pool_to else {
            return map;
        };
        let [_, _, h, w] = map.dims();
        let kh = (h / pool_to).max(1);
        let kw = (w / pool_to).max(1);
        if kh == 1 && kw == 1 {
            return map;
        }
        AvgPool2dConfig::new([kh, kw]).init().forward(map)
    }

    /// `V softmax(scale Q^T K)^T` of queries `[B, d, h, w]` over keys and values
    /// `[B, d | C, hp, wp]`: `[B, C, h w]`.
    fn attend(&self, q: Tensor<4>, k: Tensor<4>, v: Tensor<4>) -> Tensor<3> {
        attention(
            q.flatten::<3>(2, 3),
            k.flatten::<3>(2, 3),
            v.flatten::<3>(2, 3),
            self.scale,
        )
    }
}
