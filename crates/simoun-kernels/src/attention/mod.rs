//! Dot-product attention over feature-map positions, the interaction's
//! `attend(F^a_t -> F^a_{t-1})` and its cross-attention: `V softmax(s Q^T K)^T`.
//!
//! On the CPU backends scores, softmax and the weighted sum run as one host op per batch
//! item ([`host`]): burn's composition takes a transposed batched matmul, a scaling pass,
//! the softmax and a second matmul, each a pass over the `[B, N, M]` scores (at DMControl
//! size the scores matmul ran at about 25 GFLOP/s on flex). Elsewhere burn's ops run.
//! Same numbers within float rounding (tests/attention.rs).

pub mod extension;
pub mod host;

pub use extension::HostAttentionOps;

use crate::host_tensor::host_ops_serve;
use burn::backend::Dispatch;
use burn::tensor::Tensor;
use burn::tensor::activation::softmax;

/// `V softmax(scale Q^T K)^T`: queries `q` `[B, D, N]`, keys `k` `[B, D, M]`, values `v`
/// `[B, C, M]` (feature maps flattened, channels first) to `[B, C, N]`; the softmax runs
/// over the `M` keys of each query. `scale` must be positive.
pub fn attention(q: Tensor<3>, k: Tensor<3>, v: Tensor<3>, scale: f64) -> Tensor<3> {
    if host_ops_serve(&q.device()) {
        Tensor::from_dispatch(<Dispatch as HostAttentionOps>::host_attention(
            q.into_dispatch(),
            k.into_dispatch(),
            v.into_dispatch(),
            scale as f32,
        ))
    } else {
        let scores = softmax(q.swap_dims(1, 2).matmul(k).mul_scalar(scale), 2);
        v.matmul(scores.swap_dims(1, 2))
    }
}
