//! A convolution layer with learnable weight and bias and no padding.

use burn::module::{Module, Param};
use burn::tensor::Tensor;
use simoun_kernels::conv::{ConvChoice, conv2d_valid, conv2d_valid_relu};

/// `[B, C_in, H, W] -> [B, C_out, (H - k) / s + 1, (W - k) / s + 1]`, through
/// [`conv2d_valid`] so the CPU backends get the host op.
#[derive(Module, Debug)]
pub struct ValidConv2d {
    /// `[C_out, C_in, k, k]`.
    pub weight: Param<Tensor<4>>,
    /// `[C_out]`.
    pub bias: Param<Tensor<1>>,
    #[module(skip)]
    stride: usize,
    /// The convolution implementation (a value from the config, not a process setting).
    #[module(skip)]
    choice: ConvChoice,
}

impl ValidConv2d {
    /// A layer from its parameters, running the default convolution.
    pub fn new(weight: Tensor<4>, bias: Tensor<1>, stride: usize) -> Self {
        Self {
            weight: Param::from_tensor(weight),
            bias: Param::from_tensor(bias),
            stride,
            choice: ConvChoice::default(),
        }
    }

    /// The layer running the convolution `choice`.
    pub fn with_choice(self, choice: ConvChoice) -> Self {
        Self { choice, ..self }
    }

    /// The convolution of an image batch.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        conv2d_valid(
            x,
            self.weight.val(),
            self.bias.val(),
            self.stride,
            self.choice,
        )
    }

    /// The convolution followed by a ReLU, fused where the backend allows.
    pub fn forward_relu(&self, x: Tensor<4>) -> Tensor<4> {
        conv2d_valid_relu(
            x,
            self.weight.val(),
            self.bias.val(),
            self.stride,
            self.choice,
        )
    }

    /// The stride in both directions.
    pub fn stride(&self) -> usize {
        self.stride
    }
}
