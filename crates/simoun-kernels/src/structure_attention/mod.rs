//! The structural interactive module's attention (Eq. 4-5):
//! `X = softmax(sum_j softmax(scale Q^T K_j))`, an `N x M` map over positions for each
//! query position, and the weighted sum `V X^T` of its values. [`OuterNorm::Mean`] reads
//! the outer softmax as a renormalisation instead: `X = (1/K) sum_j softmax(scale Q^T K_j)`.
//!
//! On the CPU backends it runs as one host op per batch item ([`host`]): the key frames'
//! score GEMMs and inner softmaxes, their sum and the outer softmax stay in per-thread
//! scratch, and only `X` is kept for backward (the inner softmaxes are recomputed there),
//! so a tracked pass holds one `N x M` map per item (0.77 GB at batch 128 on DMControl's
//! 35x35 maps). On the GPU backends it runs as fused CubeCL kernels (`fused`, with the
//! `wgpu` or `cuda` feature) that never write a map and keep per-row softmax statistics
//! for backward. [`device`] also holds the one-map composition of the backend's ops with our
//! backward, which keeps only `X` and recomputes the inner softmaxes as the host op does
//! (the fused kernels' fallback and reference); burn's composition
//! ([`structure_attention_composed`]) serves the query axis.

pub mod device;
pub mod extension;
#[cfg(any(feature = "wgpu", feature = "cuda"))]
pub mod fused;
pub mod host;

pub use device::DeviceStructureOps;
pub use extension::HostStructureOps;

use crate::host_tensor::host_ops_serve;
use burn::backend::Dispatch;
use burn::tensor::Tensor;
use burn::tensor::activation::softmax;
use serde::{Deserialize, Serialize};

/// How the key frames' inner softmaxes become one map `X` (Eq. 4's outer softmax, read
/// literally or as a renormalisation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OuterNorm {
    /// Eq. 4 as printed: a softmax over the sum (whose terms lie in `[0, K]`, so every
    /// weight stays within `e^K` of uniform).
    #[default]
    Softmax,
    /// The sum over `K`: a renormalisation that keeps the inner maps' sharpness.
    Mean,
}

/// The axis Eq. 4's softmaxes normalise (the paper does not say).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SoftmaxAxis {
    /// Over the key frame's positions, for each query position of `t-1`: the output at a
    /// query position is a weighted average of the values (the host op's reading).
    #[default]
    Keys,
    /// Over the query frame's positions, for each key position (SAGAN's `beta_{j,i}`
    /// normalised over `i`): the output at a key position is a weighted average of the
    /// values at the query positions. Runs as burn's composition on every backend.
    Queries,
}

/// Which implementation [`structure_attention`]'s caller asks for: the backend's own
/// (`Auto`: the host op on the CPU backends, the fused kernels on the GPU ones), the
/// one-map composition with our backward, or burn's composition everywhere, which keeps
/// every intermediate map for backward (the reference, and the other side of `bench
/// attention`'s comparison).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AttentionPath {
    /// The backend's own op.
    #[default]
    Auto,
    /// burn's ops with our backward, which keeps one map ([`structure_attention_one_map`]);
    /// the query axis runs as burn's composition.
    OneMap,
    /// burn's composition of its ops.
    Composed,
}

/// [`structure_attention`] by the implementation `path` names.
pub fn structure_attention_by(
    path: AttentionPath,
    q: Tensor<3>,
    keys: Tensor<4>,
    v: Tensor<3>,
    scale: f64,
    outer: OuterNorm,
    axis: SoftmaxAxis,
) -> Tensor<3> {
    match (path, axis) {
        (AttentionPath::Auto, _) => structure_attention(q, keys, v, scale, outer, axis),
        (AttentionPath::OneMap, SoftmaxAxis::Keys) => {
            structure_attention_one_map(q, keys, v, scale, outer)
        }
        (AttentionPath::OneMap | AttentionPath::Composed, _) => {
            structure_attention_composed(q, keys, v, scale, outer, axis)
        }
    }
}

/// Eq. 4-5's structure masks: `V X^T` with `X = outer(sum_j softmax(scale Q^T K_j))`
/// normalised over the key positions ([`SoftmaxAxis::Keys`]), or `V X'` with every
/// softmax over the query positions ([`SoftmaxAxis::Queries`]). Queries `q` `[B, D, N]`,
/// key frames `keys` `[B, K, D, M]`, values `v` `[B, C, M]` to `[B, C, N]` (the query
/// axis needs `N = M`: one map's positions). `scale` must be positive. The key axis runs
/// as the host op on the CPU backends.
pub fn structure_attention(
    q: Tensor<3>,
    keys: Tensor<4>,
    v: Tensor<3>,
    scale: f64,
    outer: OuterNorm,
    axis: SoftmaxAxis,
) -> Tensor<3> {
    if axis == SoftmaxAxis::Keys && host_ops_serve(&q.device()) {
        Tensor::from_dispatch(<Dispatch as HostStructureOps>::host_structure_attention(
            q.into_dispatch(),
            keys.into_dispatch(),
            v.into_dispatch(),
            scale as f32,
            outer == OuterNorm::Mean,
        ))
    } else if axis == SoftmaxAxis::Keys && device_ops_serve(&q.device()) {
        device_structure_attention(q, keys, v, scale, outer, true)
    } else {
        structure_attention_composed(q, keys, v, scale, outer, axis)
    }
}

/// Whether [`structure_attention`] runs [`DeviceStructureOps`] on `device`: a CubeCL
/// device (wgpu, CUDA), where this crate was built with its feature.
fn device_ops_serve(device: &burn::tensor::Device) -> bool {
    fn of(device: &burn::backend::DispatchDevice) -> bool {
        match device {
            #[cfg(any(feature = "wgpu", feature = "cuda"))]
            burn::backend::DispatchDevice::Cube(_) => true,
            burn::backend::DispatchDevice::Autodiff(inner) => of(&inner.clone().inner()),
            #[allow(unreachable_patterns)]
            _ => false,
        }
    }
    of(device.as_dispatch())
}

/// [`structure_attention`] over the key axis in the backend's own ops with our backward
/// ([`DeviceStructureOps`]): a tracked pass keeps one `[B, N, M]` map for backward. The
/// GPU backends' fallback where the fused kernels do not serve; on the CPU backends, for
/// its tests against the composition.
pub fn structure_attention_one_map(
    q: Tensor<3>,
    keys: Tensor<4>,
    v: Tensor<3>,
    scale: f64,
    outer: OuterNorm,
) -> Tensor<3> {
    device_structure_attention(q, keys, v, scale, outer, false)
}

/// [`DeviceStructureOps`] on `q`'s device, fused where asked and served.
fn device_structure_attention(
    q: Tensor<3>,
    keys: Tensor<4>,
    v: Tensor<3>,
    scale: f64,
    outer: OuterNorm,
    fused: bool,
) -> Tensor<3> {
    Tensor::from_dispatch(
        <Dispatch as DeviceStructureOps>::device_structure_attention(
            q.into_dispatch(),
            keys.into_dispatch(),
            v.into_dispatch(),
            scale as f32,
            outer == OuterNorm::Mean,
            fused,
        ),
    )
}

/// The map `X` `[B, N, M]` of [`structure_attention`] as burn's ops compose it: each row
/// sums to 1 over the key positions ([`SoftmaxAxis::Keys`]), or each column over the
/// query positions ([`SoftmaxAxis::Queries`]). For the analyses of its weights and the
/// composed path.
pub fn structure_map(
    q: Tensor<3>,
    keys: Tensor<4>,
    scale: f64,
    outer: OuterNorm,
    axis: SoftmaxAxis,
) -> Tensor<3> {
    let dim = match axis {
        SoftmaxAxis::Keys => 2,
        SoftmaxAxis::Queries => 1,
    };
    let [b, k, d, m] = keys.dims();
    let q_t = q.swap_dims(1, 2);
    let mut sum: Option<Tensor<3>> = None;
    for j in 0..k {
        let key = keys.clone().narrow(1, j, 1).reshape([b, d, m]);
        let p = softmax(q_t.clone().matmul(key).mul_scalar(scale), dim);
        sum = Some(match sum {
            None => p,
            Some(s) => s + p,
        });
    }
    let sum = sum.expect("at least one key frame");
    match outer {
        OuterNorm::Softmax => softmax(sum, dim),
        OuterNorm::Mean => sum.div_scalar(k as f64),
    }
}

/// [`structure_attention`] as burn's ops compose it, on any backend: the reference of the
/// host op's tests, the path of the GPU backends and of the query axis.
pub fn structure_attention_composed(
    q: Tensor<3>,
    keys: Tensor<4>,
    v: Tensor<3>,
    scale: f64,
    outer: OuterNorm,
    axis: SoftmaxAxis,
) -> Tensor<3> {
    let x = structure_map(q, keys, scale, outer, axis);
    match axis {
        SoftmaxAxis::Keys => v.matmul(x.swap_dims(1, 2)),
        SoftmaxAxis::Queries => v.matmul(x),
    }
}
