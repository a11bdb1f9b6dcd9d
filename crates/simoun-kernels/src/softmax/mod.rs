//! Softmax over the last dimension. Its row kernels also serve [`crate::attention`], which
//! runs them in place on the scores it holds.
//!
//! On the CPU backends forward and backward run on host buffers with rows in parallel
//! ([`host`]; burn's softmax is a chain of five whole-tensor ops, each on one thread on
//! flex); elsewhere burn's `softmax` runs. Same numbers within float rounding
//! (tests/softmax.rs).

pub mod extension;
pub mod host;

pub use extension::HostSoftmaxOps;

use crate::host_tensor::host_ops_serve;
use burn::backend::Dispatch;
use burn::tensor::Tensor;
use burn::tensor::activation::softmax;

/// Softmax of `x` along its last dimension.
pub fn softmax_last_dim<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    if host_ops_serve(&x.device()) {
        Tensor::from_dispatch(<Dispatch as HostSoftmaxOps>::host_softmax_last(
            x.into_dispatch(),
        ))
    } else {
        softmax(x, D - 1)
    }
}
