//! Convolutions: valid (the encoder's) and zero-padded (the random-conv augmentation's).
//!
//! On the CPU backends (flex, ndarray) the convolution and both of its gradients run on
//! host buffers ([`host`]), hooked into burn through a backend extension ([`extension`]):
//! direct AVX-512 kernels (`direct`) where the CPU has them and the shape suits them,
//! shifted GEMMs on the image for stride-1 forwards (`shifted`), im2col + GEMM otherwise.
//! Elsewhere (GPU backends, libtorch) burn's own `conv2d` runs. All give the same numbers
//! within float rounding (tests/conv.rs).

mod direct;
pub mod extension;
pub mod host;
mod shifted;

pub use direct::{direct_kernels_available, set_direct_kernels};
pub use extension::HostConvOps;

use crate::host_tensor::host_ops_serve;
use burn::backend::Dispatch;
use burn::tensor::activation;
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor};
use std::sync::atomic::{AtomicBool, Ordering};

/// Which implementation [`conv2d_valid`] uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvImplementation {
    /// The host im2col + GEMM op on flex and ndarray, burn's `conv2d` elsewhere.
    Auto,
    /// burn's `conv2d` everywhere (the reference, and the baseline of `bench update`).
    Burn,
}

static FORCE_BURN: AtomicBool = AtomicBool::new(false);

/// Chooses the convolution for the whole process (benchmarks compare the two).
pub fn set_conv_implementation(implementation: ConvImplementation) {
    FORCE_BURN.store(
        implementation == ConvImplementation::Burn,
        Ordering::Relaxed,
    );
}

/// The implementation [`conv2d_valid`] uses now.
pub fn conv_implementation() -> ConvImplementation {
    if FORCE_BURN.load(Ordering::Relaxed) {
        ConvImplementation::Burn
    } else {
        ConvImplementation::Auto
    }
}

/// Whether the host op serves `device` (flex or ndarray, with or without autodiff).
pub fn host_conv_serves(device: &Device) -> bool {
    host_ops_serve(device)
}

/// `conv(x, weight) + bias` without padding: x `[B, C, H, W]`, weight `[O, C, k, k]`,
/// bias `[O]`, output `[B, O, (H - k) / stride + 1, (W - k) / stride + 1]`.
pub fn conv2d_valid(x: Tensor<4>, weight: Tensor<4>, bias: Tensor<1>, stride: usize) -> Tensor<4> {
    convolve(x, weight, bias, stride, 0, false)
}

/// `conv(x, weight) + bias` at stride 1 with `padding` zeros on every side (the
/// random-conv augmentation's 3x3 filter keeps the frame size with `padding = 1`).
pub fn conv2d_padded(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Tensor<1>,
    padding: usize,
) -> Tensor<4> {
    convolve(x, weight, bias, 1, padding, false)
}

/// `relu(conv2d_valid(x, weight, bias, stride))`, fused into the convolution on the CPU
/// backends (no separate activation pass over the output, forward or backward).
pub fn conv2d_valid_relu(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Tensor<1>,
    stride: usize,
) -> Tensor<4> {
    convolve(x, weight, bias, stride, 0, true)
}

fn convolve(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Tensor<1>,
    stride: usize,
    padding: usize,
    relu: bool,
) -> Tensor<4> {
    if conv_implementation() == ConvImplementation::Auto && host_conv_serves(&x.device()) {
        let y = <Dispatch as HostConvOps>::host_conv2d(
            x.into_dispatch(),
            weight.into_dispatch(),
            bias.into_dispatch(),
            stride,
            padding,
            relu,
        );
        Tensor::from_dispatch(y)
    } else {
        let options = ConvOptions::new([stride, stride], [padding, padding], [1, 1], 1);
        let y = conv2d(x, weight, Some(bias), options);
        if relu { activation::relu(y) } else { y }
    }
}
