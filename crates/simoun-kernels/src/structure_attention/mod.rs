//! The structural interactive module's attention (Eq. 4-5):
//! `X = softmax(sum_j softmax(scale Q^T K_j))`, an `N x M` map over positions for each
//! query position, and the weighted sum `V X^T` of its values.
//!
//! On the CPU backends it runs as one host op per batch item ([`host`]): the key frames'
//! score GEMMs and inner softmaxes, their sum and the outer softmax stay in per-thread
//! scratch, and only `X` is kept for backward (the inner softmaxes are recomputed there),
//! so a tracked pass holds one `N x M` map per item (0.77 GB at batch 128 on DMControl's
//! 35x35 maps). Elsewhere burn's ops compute the same composition.

pub mod extension;
pub mod host;

pub use extension::HostStructureOps;

use crate::host_tensor::host_ops_serve;
use burn::backend::Dispatch;
use burn::tensor::Tensor;
use burn::tensor::activation::softmax;

/// `V softmax(sum_j softmax(scale Q^T K_j))^T`: queries `q` `[B, D, N]`, key frames
/// `keys` `[B, K, D, M]`, values `v` `[B, C, M]` to `[B, C, N]`. Every softmax runs over
/// the `M` key positions of a query. `scale` must be positive.
pub fn structure_attention(q: Tensor<3>, keys: Tensor<4>, v: Tensor<3>, scale: f64) -> Tensor<3> {
    if host_ops_serve(&q.device()) {
        Tensor::from_dispatch(<Dispatch as HostStructureOps>::host_structure_attention(
            q.into_dispatch(),
            keys.into_dispatch(),
            v.into_dispatch(),
            scale as f32,
        ))
    } else {
        structure_attention_composed(q, keys, v, scale)
    }
}

/// [`structure_attention`] as burn's ops compose it, on any backend: the reference of the
/// host op's tests and the path of the GPU backends.
pub fn structure_attention_composed(
    q: Tensor<3>,
    keys: Tensor<4>,
    v: Tensor<3>,
    scale: f64,
) -> Tensor<3> {
    let [b, k, d, m] = keys.dims();
    let q_t = q.swap_dims(1, 2);
    let mut sum: Option<Tensor<3>> = None;
    for j in 0..k {
        let key = keys.clone().narrow(1, j, 1).reshape([b, d, m]);
        let p = softmax(q_t.clone().matmul(key).mul_scalar(scale), 2);
        sum = Some(match sum {
            None => p,
            Some(s) => s + p,
        });
    }
    let x = softmax(sum.expect("at least one key frame"), 2);
    v.matmul(x.swap_dims(1, 2))
}
