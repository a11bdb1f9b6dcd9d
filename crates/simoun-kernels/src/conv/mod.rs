//! Convolutions: valid (the encoder's) and zero-padded (the random-conv augmentation's).
//!
//! On the CPU backends (flex, ndarray) the convolution and both of its gradients run on
//! host buffers ([`host`]), hooked into burn through a backend extension ([`extension`]):
//! direct kernels (`direct`: AVX-512, or AVX2 for strided layers) where they win and the
//! shape suits them, shifted GEMMs on the image for stride-1 forwards (`shifted`),
//! im2col + GEMM otherwise.
//! Elsewhere (GPU backends, libtorch) burn's own `conv2d` runs. All give the same numbers
//! within float rounding (tests/conv.rs).

mod direct;
pub mod extension;
pub mod host;
mod shifted;

pub use direct::direct_kernels_available;
pub use extension::HostConvOps;

use crate::host_tensor::host_ops_serve;
use burn::backend::Dispatch;
use burn::tensor::activation;
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// Which implementation a convolution uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ConvImplementation {
    /// The host op on flex and ndarray, burn's `conv2d` elsewhere.
    #[default]
    Auto,
    /// burn's `conv2d` everywhere (the reference, and a baseline of `bench update`).
    Burn,
}

/// The convolution a layer runs: a value the layers carry from their config (not a process
/// setting), so that benchmarks compare implementations the way a user picks one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConvChoice {
    /// Host op or burn's.
    pub implementation: ConvImplementation,
    /// The host op's direct kernels where they win on this CPU (off: its GEMM paths, what
    /// CPUs without AVX-512 or AVX2 run).
    pub direct_kernels: bool,
}

impl Default for ConvChoice {
    fn default() -> Self {
        Self {
            implementation: ConvImplementation::Auto,
            direct_kernels: true,
        }
    }
}

/// Whether the host op serves `device` (flex or ndarray, with or without autodiff).
pub fn host_conv_serves(device: &Device) -> bool {
    host_ops_serve(device)
}

/// `conv(x, weight) + bias` without padding: x `[B, C, H, W]`, weight `[O, C, k, k]`,
/// bias `[O]`, output `[B, O, (H - k) / stride + 1, (W - k) / stride + 1]`.
pub fn conv2d_valid(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Tensor<1>,
    stride: usize,
    choice: ConvChoice,
) -> Tensor<4> {
    convolve(x, weight, bias, stride, 0, false, choice)
}

/// `conv(x, weight) + bias` at stride 1 with `padding` zeros on every side (the
/// random-conv augmentation's 3x3 filter keeps the frame size with `padding = 1`).
pub fn conv2d_padded(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Tensor<1>,
    padding: usize,
    choice: ConvChoice,
) -> Tensor<4> {
    convolve(x, weight, bias, 1, padding, false, choice)
}

/// `relu(conv2d_valid(x, weight, bias, stride))`, fused into the convolution on the CPU
/// backends (no separate activation pass over the output, forward or backward).
pub fn conv2d_valid_relu(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Tensor<1>,
    stride: usize,
    choice: ConvChoice,
) -> Tensor<4> {
    convolve(x, weight, bias, stride, 0, true, choice)
}

fn convolve(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Tensor<1>,
    stride: usize,
    padding: usize,
    relu: bool,
    choice: ConvChoice,
) -> Tensor<4> {
    if choice.implementation == ConvImplementation::Auto && host_conv_serves(&x.device()) {
        let y = <Dispatch as HostConvOps>::host_conv2d(
            x.into_dispatch(),
            weight.into_dispatch(),
            bias.into_dispatch(),
            stride,
            padding,
            relu,
            choice.direct_kernels,
        );
        Tensor::from_dispatch(y)
    } else {
        let options = ConvOptions::new([stride, stride], [padding, padding], [1, 1], 1);
        let y = conv2d(x, weight, Some(bias), options);
        if relu { activation::relu(y) } else { y }
    }
}
