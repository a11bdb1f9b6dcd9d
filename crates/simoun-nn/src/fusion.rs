//! Fusion of the motion and appearance features into the state (Sec. 3.4).

use burn::module::{Module, Param};
use burn::nn::Initializer;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// Which fusion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FusionKind {
    /// `[f^m, f^a]` (the paper's default): 100-d state.
    Concat,
    /// `f_k = f^m W_k f^a + b_k` (Eq. 3) with a learnable 3-way tensor: 50-d state.
    Bilinear,
}

/// The fusion module.
#[derive(Module, Debug)]
pub struct Fusion {
    /// `[d_out, d, d]` for bilinear fusion.
    weight: Option<Param<Tensor<3>>>,
    bias: Option<Param<Tensor<1>>>,
}

impl Fusion {
    /// A fusion of two `d`-dimensional features.
    pub fn new(kind: FusionKind, d: usize, device: &Device) -> Self {
        match kind {
            FusionKind::Concat => Self {
                weight: None,
                bias: None,
            },
            FusionKind::Bilinear => {
                let bound = 1.0 / (d as f64);
                Self {
                    weight: Some(
                        Initializer::Uniform {
                            min: -bound,
                            max: bound,
                        }
                        .init([d, d, d], device),
                    ),
                    bias: Some(Param::from_tensor(Tensor::zeros([d], device))),
                }
            }
        }
    }

    /// Size of the fused state for `d`-dimensional inputs.
    pub fn output_dim(kind: FusionKind, d: usize) -> usize {
        match kind {
            FusionKind::Concat => 2 * d,
            FusionKind::Bilinear => d,
        }
    }

    /// The fused state `[B, output_dim]`.
    pub fn forward(&self, motion: Tensor<2>, appearance: Tensor<2>) -> Tensor<2> {
        match (&self.weight, &self.bias) {
            (Some(w), Some(b)) => {
                let [batch, d] = motion.dims();
                let w = w.val();
                let [k, _, _] = w.dims();
                // (f^m W_k) for every k: [B, d] x [d, k*d] -> [B, k, d], then dot with f^a.
                let left = motion
                    .matmul(w.swap_dims(0, 1).reshape([d, k * d]))
                    .reshape([batch, k, d]);
                let out = (left * appearance.unsqueeze_dim::<3>(1))
                    .sum_dim(2)
                    .reshape([batch, k]);
                out + b.val().unsqueeze_dim(0)
            }
            _ => Tensor::cat(vec![motion, appearance], 1),
        }
    }
}
