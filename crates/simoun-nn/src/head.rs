//! The FC head of each path: flatten, FC to 50, LayerNorm, and tanh (DMControl only).

use crate::init;
use burn::config::Config;
use burn::module::Module;
use burn::nn::{LayerNorm, Linear};
use burn::tensor::{Device, Tensor};
use simoun_kernels::dense::dense;

/// Builds a [`FeatureHead`].
#[derive(Config, Debug)]
pub struct FeatureHeadConfig {
    /// Flattened size of the feature map (`32 h w`).
    pub d_input: usize,
    /// Feature size (50 in the paper).
    #[config(default = 50)]
    pub d_feature: usize,
    /// Apply tanh after the LayerNorm (DMControl yes, driving no).
    #[config(default = true)]
    pub tanh: bool,
}

impl FeatureHeadConfig {
    /// The head, orthogonally initialised.
    pub fn init(&self, device: &Device) -> FeatureHead {
        FeatureHead {
            fc: init::linear(self.d_input, self.d_feature, device),
            norm: init::layer_norm(self.d_feature, device),
            tanh: self.tanh,
        }
    }
}

/// `[B, C, h, w] -> [B, 50]`.
#[derive(Module, Debug)]
pub struct FeatureHead {
    fc: Linear,
    norm: LayerNorm,
    #[module(skip)]
    tanh: bool,
}

impl FeatureHead {
    /// A fresh head of the same shape (input size, feature size, tanh), initialised anew:
    /// DrQ's actor has such a head of its own on the critic's conv maps.
    pub fn fresh_like(&self, device: &Device) -> FeatureHead {
        let [d_input, d_feature] = self.fc.weight.val().dims();
        FeatureHeadConfig::new(d_input)
            .with_d_feature(d_feature)
            .with_tanh(self.tanh)
            .init(device)
    }

    /// The feature vector of a feature map.
    pub fn forward(&self, map: Tensor<4>) -> Tensor<2> {
        let flat = map.flatten::<2>(1, 3);
        let projected = match &self.fc.bias {
            Some(bias) => dense(flat, self.fc.weight.val(), bias.val()),
            None => flat.matmul(self.fc.weight.val()),
        };
        let x = self.norm.forward(projected);
        if self.tanh { x.tanh() } else { x }
    }
}
