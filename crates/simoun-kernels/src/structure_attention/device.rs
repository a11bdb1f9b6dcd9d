//! The structure attention of Eq. 4-5 in the backend's own ops, for the backends without
//! the host op (the GPU ones): the same composition as burn's, with our backward on
//! `Autodiff`, so that a tracked pass keeps one `[B, N, M]` map (`X`) for backward where
//! burn's autodiff keeps every intermediate map of the composition (about seven at
//! DMControl's shape). The inner softmaxes are recomputed in backward, one key frame at a
//! time, as the host op does. The maps are still written to device memory in the forward;
//! a fused kernel that never writes them is not built yet (docs/gpu.md).

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, Scalar, Shape, Slice, TensorMetadata, backend_extension};

/// `V X^T` with `X = softmax(sum_j softmax(scale Q^T K_j))` (or the mean over `j` for
/// `mean`), every softmax over the `M` key positions, in the backend's ops.
#[backend_extension(
    Flex: cfg(feature = "flex"),
    NdArray: cfg(feature = "ndarray"),
    Cube: cfg(any(feature = "wgpu", feature = "cuda")),
    Autodiff,
)]
pub trait DeviceStructureOps: Backend {
    /// Queries `q` `[B, D, N]`, key frames `keys` `[B, K, D, M]`, values `v` `[B, C, M]`
    /// to `[B, C, N]`.
    fn device_structure_attention(
        q: FloatTensor<Self>,
        keys: FloatTensor<Self>,
        v: FloatTensor<Self>,
        scale: f32,
        mean: bool,
    ) -> FloatTensor<Self>;
}

/// The same forward, in each backend's own ops.
macro_rules! device_structure_for {
    ($backend:ty) => {
        impl DeviceStructureOps for $backend {
            fn device_structure_attention(
                q: FloatTensor<Self>,
                keys: FloatTensor<Self>,
                v: FloatTensor<Self>,
                scale: f32,
                mean: bool,
            ) -> FloatTensor<Self> {
                forward::<Self>(q, keys, v, scale, mean).0
            }
        }
    };
}

#[cfg(feature = "flex")]
device_structure_for!(burn::backend::Flex);
#[cfg(feature = "ndarray")]
device_structure_for!(burn::backend::NdArray);
#[cfg(any(feature = "wgpu", feature = "cuda"))]
device_structure_for!(burn::backend::Cube);

/// Key frame `j` of `keys` `[B, K, D, M]` as `[B, D, M]`.
fn key_frame<B: Backend>(keys: &FloatTensor<B>, j: usize) -> FloatTensor<B> {
    let [b, _, d, m] = keys.shape().dims::<4>();
    let frame = B::float_slice(
        keys.clone(),
        &[
            Slice::full(),
            Slice::new(j as isize, Some(j as isize + 1), 1),
            Slice::full(),
            Slice::full(),
        ],
    );
    B::float_reshape(frame, Shape::new([b, d, m]))
}

/// The softmax of `x` over its last axis (of three).
fn softmax_last<B: Backend>(x: FloatTensor<B>) -> FloatTensor<B> {
    let max = B::float_max_dim(x.clone(), 2);
    let e = B::float_exp(B::float_sub(x, max));
    let sum = B::float_sum_dim(e.clone(), 2);
    B::float_div(e, sum)
}

/// `P_j = softmax(scale Q^T K_j)` `[B, N, M]` of the transposed queries `q_t` `[B, N, D]`
/// and the key frame `key` `[B, D, M]`.
fn inner_map<B: Backend>(q_t: &FloatTensor<B>, key: FloatTensor<B>, scale: f32) -> FloatTensor<B> {
    let scores = B::float_matmul(q_t.clone(), key);
    softmax_last::<B>(B::float_mul_scalar(scores, Scalar::Float(f64::from(scale))))
}

/// The output `[B, C, N]` and the map `X` `[B, N, M]`.
fn forward<B: Backend>(
    q: FloatTensor<B>,
    keys: FloatTensor<B>,
    v: FloatTensor<B>,
    scale: f32,
    mean: bool,
) -> (FloatTensor<B>, FloatTensor<B>) {
    let frames = keys.shape().dims::<4>()[1];
    let q_t = B::float_swap_dims(q, 1, 2);
    let map = |j| inner_map::<B>(&q_t, key_frame::<B>(&keys, j), scale);
    let mut sum = map(0);
    for j in 1..frames {
        sum = B::float_add(sum, map(j));
    }
    let x = if mean {
        B::float_div_scalar(sum, Scalar::Float(frames as f64))
    } else {
        softmax_last::<B>(sum)
    };
    let out = B::float_matmul(v, B::float_swap_dims(x.clone(), 1, 2));
    (out, x)
}

/// `p (g - rowsum(p g))`: the gradient of a softmax `p` over the last axis given `g`.
fn softmax_backward<B: Backend>(p: FloatTensor<B>, g: FloatTensor<B>) -> FloatTensor<B> {
    let dot = B::float_sum_dim(B::float_mul(p.clone(), g.clone()), 2);
    B::float_mul(p, B::float_sub(g, dot))
}

/// Our backward for [`DeviceStructureOps::device_structure_attention`]: parents
/// `[q, keys, v]`, state `(q, keys, v, X, scale, mean)`.
#[derive(Debug)]
struct DeviceStructureBackward;

impl<B: Backend> Backward<B, 3> for DeviceStructureBackward {
    type State = (
        FloatTensor<B>,
        FloatTensor<B>,
        FloatTensor<B>,
        FloatTensor<B>,
        f32,
        bool,
    );

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_q, node_k, node_v] = ops.parents;
        let d_out = grads.consume::<B>(&ops.node);
        let (q, keys, v, x, scale, mean) = ops.state;
        let frames = keys.shape().dims::<4>()[1];
        // out = V X^T: dV = dOut X, dX = dOut^T V.
        if let Some(node) = node_v {
            grads.register::<B>(node.id, B::float_matmul(d_out.clone(), x.clone()));
        }
        if node_q.is_none() && node_k.is_none() {
            return;
        }
        let dx = B::float_matmul(B::float_swap_dims(d_out, 1, 2), v);
        // The sum's gradient: through the outer softmax, or the mean's 1/K.
        let d_sum = if mean {
            B::float_div_scalar(dx, Scalar::Float(frames as f64))
        } else {
            softmax_backward::<B>(x, dx)
        };
        let q_t = B::float_swap_dims(q.clone(), 1, 2);
        let s = Scalar::Float(f64::from(scale));
        let mut dq: Option<FloatTensor<B>> = None;
        let mut dkeys = Vec::with_capacity(frames);
        for j in 0..frames {
            // dL_j = scale P_j (dS - rowsum(P_j dS)), P_j recomputed.
            let key = key_frame::<B>(&keys, j);
            let p = inner_map::<B>(&q_t, key.clone(), scale);
            let dl = B::float_mul_scalar(softmax_backward::<B>(p, d_sum.clone()), s);
            if node_q.is_some() {
                // L_j = Q^T K_j: dQ += K_j dL_j^T.
                let term = B::float_matmul(key, B::float_swap_dims(dl.clone(), 1, 2));
                dq = Some(match dq {
                    None => term,
                    Some(acc) => B::float_add(acc, term),
                });
            }
            if node_k.is_some() {
                // dK_j = Q dL_j, `[B, D, M]`.
                let dk = B::float_matmul(q.clone(), dl);
                let [b, d, m] = dk.shape().dims::<3>();
                dkeys.push(B::float_reshape(dk, Shape::new([b, 1, d, m])));
            }
        }
        if let (Some(node), Some(dq)) = (node_q, dq) {
            grads.register::<B>(node.id, dq);
        }
        if let Some(node) = node_k {
            grads.register::<B>(node.id, B::float_cat(dkeys, 1));
        }
    }
}

impl<B: DeviceStructureOps, C: CheckpointStrategy> DeviceStructureOps for Autodiff<B, C> {
    fn device_structure_attention(
        q: FloatTensor<Self>,
        keys: FloatTensor<Self>,
        v: FloatTensor<Self>,
        scale: f32,
        mean: bool,
    ) -> FloatTensor<Self> {
        let nodes = [q.node(), keys.node(), v.node()];
        let (q, keys, v) = (
            q.into_primitive(),
            keys.into_primitive(),
            v.into_primitive(),
        );
        match DeviceStructureBackward
            .prepare::<C>(nodes)
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let (out, x) = forward::<B>(q.clone(), keys.clone(), v.clone(), scale, mean);
                prep.finish((q, keys, v, x, scale, mean), out)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(B::device_structure_attention(q, keys, v, scale, mean))
            }
        }
    }
}
