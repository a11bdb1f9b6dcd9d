//! The host attention as a burn backend extension, with our backward on `Autodiff`.

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

use super::host::{self, AttentionGeometry};
use crate::host_tensor::{HostRead, from_host};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, TensorMetadata, backend_extension};

/// `V softmax(scale Q^T K)^T` computed on host buffers.
#[backend_extension(
    Flex: cfg(feature = "flex"),
    NdArray: cfg(feature = "ndarray"),
    Autodiff,
)]
pub trait HostAttentionOps: Backend {
    /// Queries `q` `[B, D, N]`, keys `k` `[B, D, M]`, values `v` `[B, C, M]` to
    /// `[B, C, N]`, the softmax over the keys of each query.
    fn host_attention(
        q: FloatTensor<Self>,
        k: FloatTensor<Self>,
        v: FloatTensor<Self>,
        scale: f32,
    ) -> FloatTensor<Self>;
}

/// The same host forward for each CPU backend.
#[cfg(any(feature = "flex", feature = "ndarray"))]
macro_rules! host_attention_for {
    ($backend:ty) => {
        impl HostAttentionOps for $backend {
            fn host_attention(
                q: FloatTensor<Self>,
                k: FloatTensor<Self>,
                v: FloatTensor<Self>,
                scale: f32,
            ) -> FloatTensor<Self> {
                forward_on_host::<Self>(&q, &k, &v, scale).0
            }
        }
    };
}

#[cfg(feature = "flex")]
host_attention_for!(burn::backend::Flex);
#[cfg(feature = "ndarray")]
host_attention_for!(burn::backend::NdArray);

/// The output and the attention weights `[B, N, M]`.
fn forward_on_host<B: HostRead>(
    q: &FloatTensor<B>,
    k: &FloatTensor<B>,
    v: &FloatTensor<B>,
    scale: f32,
) -> (FloatTensor<B>, FloatTensor<B>) {
    let g = geometry(q, k, v);
    let (out, p) = B::with_host(q, |q| {
        B::with_host(k, |k| {
            B::with_host(v, |v| host::forward(&g, q, k, v, scale))
        })
    });
    let device = q.device();
    (
        from_host::<B, 3>(out, [g.batch, g.channels, g.queries], &device),
        from_host::<B, 3>(p, [g.batch, g.queries, g.keys], &device),
    )
}

/// Our backward for [`HostAttentionOps::host_attention`]: parents `[q, k, v]`, state
/// `(q, k, v, weights, scale)`.
#[derive(Debug)]
struct HostAttentionBackward;

impl<B: HostRead> Backward<B, 3> for HostAttentionBackward {
    type State = (
        FloatTensor<B>,
        FloatTensor<B>,
        FloatTensor<B>,
        FloatTensor<B>,
        f32,
    );

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_q, node_k, node_v] = ops.parents;
        let d_out = grads.consume::<B>(&ops.node);
        let (q, k, v, p, scale) = ops.state;
        let g = geometry(&q, &k, &v);
        let (dq, dk, dv) = B::with_host(&q, |q| {
            B::with_host(&k, |k| {
                B::with_host(&v, |v| {
                    B::with_host(&p, |p| {
                        B::with_host(&d_out, |d| host::backward(&g, q, k, v, p, d, scale))
                    })
                })
            })
        });
        let device = d_out.device();
        let (d, n, m, c) = (g.key_dim, g.queries, g.keys, g.channels);
        for (node, values, shape) in [
            (node_q, dq, [g.batch, d, n]),
            (node_k, dk, [g.batch, d, m]),
            (node_v, dv, [g.batch, c, m]),
        ] {
            if let Some(node) = node {
                grads.register::<B>(node.id, from_host::<B, 3>(values, shape, &device));
            }
        }
    }
}

impl<B: HostAttentionOps + HostRead, C: CheckpointStrategy> HostAttentionOps for Autodiff<B, C> {
    fn host_attention(
        q: FloatTensor<Self>,
        k: FloatTensor<Self>,
        v: FloatTensor<Self>,
        scale: f32,
    ) -> FloatTensor<Self> {
        let nodes = [q.node(), k.node(), v.node()];
        let (q, k, v) = (q.into_primitive(), k.into_primitive(), v.into_primitive());
        let (out, p) = forward_on_host::<B>(&q, &k, &v, scale);
        match HostAttentionBackward
            .prepare::<C>(nodes)
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish((q, k, v, p, scale), out),
            OpsKind::UnTracked(prep) => prep.finish(out),
        }
    }
}

fn geometry<T: TensorMetadata>(q: &T, k: &T, v: &T) -> AttentionGeometry {
    let [batch, key_dim, queries] = q.shape().dims::<3>();
    let [kb, kd, keys] = k.shape().dims::<3>();
    let [vb, channels, vm] = v.shape().dims::<3>();
    assert!(
        kb == batch && vb == batch && kd == key_dim && vm == keys,
        "attention: queries [{batch}, {key_dim}, {queries}], keys [{kb}, {kd}, {keys}] and \
         values [{vb}, {channels}, {vm}] do not fit (keys [B, D, M], values [B, C, M])"
    );
    assert!(
        key_dim > 0 && queries > 0 && keys > 0 && channels > 0,
        "attention: queries [{batch}, {key_dim}, {queries}], keys [{kb}, {kd}, {keys}] and \
         values [{vb}, {channels}, {vm}]: channels and positions must not be empty"
    );
    AttentionGeometry {
        batch,
        key_dim,
        queries,
        keys,
        channels,
    }
}
