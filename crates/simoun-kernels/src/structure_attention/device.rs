//! The structure attention of Eq. 4-5 in the backend's own ops, for the backends without
//! the host op (the GPU ones): the same composition as burn's, with our backward on
//! `Autodiff`, so that a tracked pass keeps one `[B, N, M]` map (`X`) for backward where
//! burn's autodiff keeps every intermediate map of the composition (about seven at
//! DMControl's shape). The inner softmaxes are recomputed in backward, one key frame at a
//! time, as the host op does. On the CubeCL backends the op runs as fused kernels instead
//! ([`super::fused`]), which never write a map and keep per-row statistics for backward;
//! the one-map composition remains their fallback and the other side of their tests.

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{
    Autodiff, AutodiffBackend, Backend, Scalar, Shape, Slice, TensorMetadata, backend_extension,
};

/// `V X^T` with `X = softmax(sum_j softmax(scale Q^T K_j))` (or the mean over `j` for
/// `mean`), every softmax over the `M` key positions, on the backend's device. `fused` asks
/// for the fused kernels where the backend has them (the CubeCL ones, for inputs that fit
/// their shared memory); otherwise the one-map composition of the backend's ops runs.
#[backend_extension(
    Flex: cfg(feature = "flex"),
    NdArray: cfg(feature = "ndarray"),
    Cube: cfg(any(feature = "wgpu", feature = "cuda")),
    Fusion: cfg(all(feature = "fusion", any(feature = "wgpu", feature = "cuda"))),
    Autodiff,
)]
pub trait DeviceStructureOps: Backend {
    /// Queries `q` `[B, D, N]`, key frames `keys` `[B, K, D, M]`, values `v` `[B, C, M]`
    /// to `[B, C, N]`.
    #[fusion(default)]
    fn device_structure_attention(
        q: FloatTensor<Self>,
        keys: FloatTensor<Self>,
        v: FloatTensor<Self>,
        scale: f32,
        mean: bool,
        fused: bool,
    ) -> FloatTensor<Self> {
        Self::device_structure_forward(q, keys, v, scale, mean, fused).0
    }

    /// The output and what the backward rebuilds the maps from: the map `X` `[B, N, M]`
    /// (the one-map path), or each row's softmax statistics `[B, N, 2K + 1]` (fused).
    #[fusion(meta = fusion_meta::forward)]
    fn device_structure_forward(
        q: FloatTensor<Self>,
        keys: FloatTensor<Self>,
        v: FloatTensor<Self>,
        scale: f32,
        mean: bool,
        fused: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>);

    /// The gradients of `q`, `keys` and `v`, from the forward's inputs, what it saved
    /// ([`DeviceStructureOps::device_structure_forward`] with the same `fused`) and the
    /// output's gradient `d_out` `[B, C, N]`.
    #[allow(clippy::too_many_arguments)]
    #[fusion(meta = fusion_meta::backward)]
    fn device_structure_backward(
        q: FloatTensor<Self>,
        keys: FloatTensor<Self>,
        v: FloatTensor<Self>,
        saved: FloatTensor<Self>,
        d_out: FloatTensor<Self>,
        scale: f32,
        mean: bool,
        fused: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
}

/// The one-map composition on a backend without fused kernels.
macro_rules! device_structure_for {
    ($backend:ty) => {
        impl DeviceStructureOps for $backend {
            fn device_structure_forward(
                q: FloatTensor<Self>,
                keys: FloatTensor<Self>,
                v: FloatTensor<Self>,
                scale: f32,
                mean: bool,
                _fused: bool,
            ) -> (FloatTensor<Self>, FloatTensor<Self>) {
                forward::<Self>(q, keys, v, scale, mean)
            }

            fn device_structure_backward(
                q: FloatTensor<Self>,
                keys: FloatTensor<Self>,
                v: FloatTensor<Self>,
                x: FloatTensor<Self>,
                d_out: FloatTensor<Self>,
                scale: f32,
                mean: bool,
                _fused: bool,
            ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
                backward::<Self>(q, keys, v, x, d_out, scale, mean)
            }
        }
    };
}

#[cfg(feature = "flex")]
device_structure_for!(burn::backend::Flex);
#[cfg(feature = "ndarray")]
device_structure_for!(burn::backend::NdArray);

/// The fused kernels where they serve the inputs, the one-map composition otherwise. On
/// the unfused CubeCL backend: with burn's `fusion`, `Fusion<CubeBackend>` queues this as
/// one opaque operation (`fusion_meta`).
#[cfg(any(feature = "wgpu", feature = "cuda"))]
impl DeviceStructureOps for burn_cubecl::CubeBackend {
    fn device_structure_forward(
        q: FloatTensor<Self>,
        keys: FloatTensor<Self>,
        v: FloatTensor<Self>,
        scale: f32,
        mean: bool,
        fused: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>) {
        if fused && super::fused::fused_serves(&q, &keys, &v) {
            super::fused::fused_forward(q, keys, v, scale, mean)
        } else {
            forward::<Self>(q, keys, v, scale, mean)
        }
    }

    fn device_structure_backward(
        q: FloatTensor<Self>,
        keys: FloatTensor<Self>,
        v: FloatTensor<Self>,
        saved: FloatTensor<Self>,
        d_out: FloatTensor<Self>,
        scale: f32,
        mean: bool,
        fused: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        if fused && super::fused::fused_serves(&q, &keys, &v) {
            super::fused::fused_backward(q, keys, v, saved, d_out, scale, mean)
        } else {
            backward::<Self>(q, keys, v, saved, d_out, scale, mean)
        }
    }
}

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

/// What burn's `Fusion` needs to queue [`DeviceStructureOps`] before it runs: the shapes
/// and element types of its outputs, from those of its inputs. The forward's saved tensor
/// is the row statistics where the fused kernels serve the shapes (a choice the shapes
/// alone decide, [`super::fused::fused_serves_shapes`]) and the map `X` otherwise.
#[cfg(all(feature = "fusion", any(feature = "wgpu", feature = "cuda")))]
mod fusion_meta {
    use burn::backend::Shape;
    use burn::backend::fusion::custom::TensorSpec;

    /// The output `[B, C, N]` and the saved tensor: `[B, N, 2K + 1]` fused, `[B, N, M]`
    /// one-map.
    pub(super) fn forward(
        q: &TensorSpec,
        keys: &TensorSpec,
        v: &TensorSpec,
        _scale: &f32,
        _mean: &bool,
        fused: &bool,
    ) -> (TensorSpec, TensorSpec) {
        use super::super::fused::{fused_serves_shapes, stats_shape};
        let dtypes = [q.dtype, keys.dtype, v.dtype];
        let [b, _, n] = q.shape.dims::<3>();
        let [_, _, _, m] = keys.shape.dims::<4>();
        let c = v.shape.dims::<3>()[1];
        let saved = if *fused && fused_serves_shapes(&q.shape, &keys.shape, &v.shape, dtypes) {
            stats_shape(&q.shape, &keys.shape, &v.shape)
        } else {
            Shape::new([b, n, m])
        };
        (
            TensorSpec::new(Shape::new([b, c, n]), q.dtype),
            TensorSpec::new(saved, q.dtype),
        )
    }

    /// The gradients, each shaped as its input.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn backward(
        q: &TensorSpec,
        keys: &TensorSpec,
        v: &TensorSpec,
        _saved: &TensorSpec,
        _d_out: &TensorSpec,
        _scale: &f32,
        _mean: &bool,
        _fused: &bool,
    ) -> (TensorSpec, TensorSpec, TensorSpec) {
        (q.clone(), keys.clone(), v.clone())
    }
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

/// The one-map backward from the map `X`: the gradients of `q`, `keys` and `v`, each key
/// frame's inner softmax recomputed in turn.
fn backward<B: Backend>(
    q: FloatTensor<B>,
    keys: FloatTensor<B>,
    v: FloatTensor<B>,
    x: FloatTensor<B>,
    d_out: FloatTensor<B>,
    scale: f32,
    mean: bool,
) -> (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>) {
    let frames = keys.shape().dims::<4>()[1];
    // out = V X^T: dV = dOut X, dX = dOut^T V.
    let dv = B::float_matmul(d_out.clone(), x.clone());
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
        // L_j = Q^T K_j: dQ += K_j dL_j^T.
        let term = B::float_matmul(key, B::float_swap_dims(dl.clone(), 1, 2));
        dq = Some(match dq {
            None => term,
            Some(acc) => B::float_add(acc, term),
        });
        // dK_j = Q dL_j, `[B, D, M]`.
        let dk = B::float_matmul(q.clone(), dl);
        let [b, d, m] = dk.shape().dims::<3>();
        dkeys.push(B::float_reshape(dk, Shape::new([b, 1, d, m])));
    }
    let dq = dq.expect("at least one key frame");
    (dq, B::float_cat(dkeys, 1), dv)
}

/// Our backward for [`DeviceStructureOps::device_structure_attention`]: parents
/// `[q, keys, v]`, state `(q, keys, v, saved, scale, mean, fused)`.
#[derive(Debug)]
struct DeviceStructureBackward;

impl<B: DeviceStructureOps> Backward<B, 3> for DeviceStructureBackward {
    type State = (
        FloatTensor<B>,
        FloatTensor<B>,
        FloatTensor<B>,
        FloatTensor<B>,
        f32,
        bool,
        bool,
    );

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_q, node_k, node_v] = ops.parents;
        let d_out = grads.consume::<B>(&ops.node);
        let (q, keys, v, saved, scale, mean, fused) = ops.state;
        let (dq, dkeys, dv) =
            B::device_structure_backward(q, keys, v, saved, d_out, scale, mean, fused);
        for (node, grad) in [(node_q, dq), (node_k, dkeys), (node_v, dv)] {
            if let Some(node) = node {
                grads.register::<B>(node.id, grad);
            }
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
        fused: bool,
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
                let (out, saved) = B::device_structure_forward(
                    q.clone(),
                    keys.clone(),
                    v.clone(),
                    scale,
                    mean,
                    fused,
                );
                prep.finish((q, keys, v, saved, scale, mean, fused), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::device_structure_attention(
                q, keys, v, scale, mean, fused,
            )),
        }
    }

    // The building blocks run on the inner backend and carry no graph: the tracked op is
    // `device_structure_attention`, whose backward calls them.
    fn device_structure_forward(
        q: FloatTensor<Self>,
        keys: FloatTensor<Self>,
        v: FloatTensor<Self>,
        scale: f32,
        mean: bool,
        fused: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>) {
        let (out, saved) = B::device_structure_forward(
            q.into_primitive(),
            keys.into_primitive(),
            v.into_primitive(),
            scale,
            mean,
            fused,
        );
        (Self::from_inner(out), Self::from_inner(saved))
    }

    fn device_structure_backward(
        q: FloatTensor<Self>,
        keys: FloatTensor<Self>,
        v: FloatTensor<Self>,
        saved: FloatTensor<Self>,
        d_out: FloatTensor<Self>,
        scale: f32,
        mean: bool,
        fused: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let (dq, dkeys, dv) = B::device_structure_backward(
            q.into_primitive(),
            keys.into_primitive(),
            v.into_primitive(),
            saved.into_primitive(),
            d_out.into_primitive(),
            scale,
            mean,
            fused,
        );
        (
            Self::from_inner(dq),
            Self::from_inner(dkeys),
            Self::from_inner(dv),
        )
    }
}
