//! Dense layers with a long input, the FC heads' `[B, 39,200] x [39,200, 50]`.
//!
//! On the CPU backends the product and its gradients run on host buffers ([`host`]) with
//! the long input split across threads (burn's matmul runs this shape on one thread on
//! flex, and ndarray's matmul always does); elsewhere burn's `linear` runs. Both give the
//! same numbers within float rounding (tests/dense.rs).

pub mod extension;
pub mod host;

pub use extension::HostDenseOps;

use crate::host_tensor::host_ops_serve;
use burn::backend::Dispatch;
use burn::tensor::Tensor;
use burn::tensor::module::linear;

/// `x W + b`: x `[B, K]`, weight `[K, N]`, bias `[N]` (burn's `Linear` layout).
pub fn dense(x: Tensor<2>, weight: Tensor<2>, bias: Tensor<1>) -> Tensor<2> {
    if host_ops_serve(&x.device()) {
        let y = <Dispatch as HostDenseOps>::host_dense(
            x.into_dispatch(),
            weight.into_dispatch(),
            bias.into_dispatch(),
        );
        Tensor::from_dispatch(y)
    } else {
        linear(x, weight, Some(bias))
    }
}
