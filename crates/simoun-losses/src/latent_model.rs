//! The [FC, LN, ReLU, FC] network shared by the transition and reward models (Fig. A1).

use burn::config::Config;
use burn::module::Module;
use burn::nn::{LayerNorm, Linear};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};
use simoun_nn::init::{default_linear, layer_norm};

/// Builds a [`LatentModel`].
#[derive(Config, Debug)]
pub struct LatentModelConfig {
    /// Input size.
    pub d_input: usize,
    /// Output size.
    pub d_output: usize,
    /// Hidden size.
    #[config(default = 512)]
    pub d_hidden: usize,
}

impl LatentModelConfig {
    /// The model (burn's default initialisation, its parameters made at once, so that
    /// they keep their identity, and their Adam state, through a snapshot restored into a
    /// fresh agent).
    pub fn init(&self, device: &Device) -> LatentModel {
        LatentModel {
            fc1: default_linear(self.d_input, self.d_hidden, device),
            norm: layer_norm(self.d_hidden, device),
            fc2: default_linear(self.d_hidden, self.d_output, device),
        }
    }
}

/// FC, LayerNorm, ReLU, FC.
#[derive(Module, Debug)]
pub struct LatentModel {
    fc1: Linear,
    norm: LayerNorm,
    fc2: Linear,
}

impl LatentModel {
    /// The model's output.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        self.fc2
            .forward(relu(self.norm.forward(self.fc1.forward(x))))
    }
}
