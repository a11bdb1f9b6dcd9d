//! The 3-layer MLP of the actor and critic (hidden 1024, ReLU).

use crate::init;
use burn::config::Config;
use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};
use simoun_kernels::dense::dense;

/// Builds an [`Mlp`].
#[derive(Config, Debug)]
pub struct MlpConfig {
    /// Input size.
    pub d_input: usize,
    /// Output size.
    pub d_output: usize,
    /// Hidden size (1024 in the paper).
    #[config(default = 1024)]
    pub d_hidden: usize,
}

impl MlpConfig {
    /// The MLP, orthogonally initialised.
    pub fn init(&self, device: &Device) -> Mlp {
        Mlp {
            layers: vec![
                init::linear(self.d_input, self.d_hidden, device),
                init::linear(self.d_hidden, self.d_hidden, device),
                init::linear(self.d_hidden, self.d_output, device),
            ],
        }
    }
}

/// Linear, ReLU, Linear, ReLU, Linear.
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
}

impl Mlp {
    /// The MLP's output.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(x, |x, (i, layer)| {
            let y = match &layer.bias {
                Some(b) => dense(x, layer.weight.val(), b.val()),
                None => layer.forward(x),
            };
            if i < last { relu(y) } else { y }
        })
    }
}
