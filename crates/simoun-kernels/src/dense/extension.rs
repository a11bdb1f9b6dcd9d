//! The host dense layer as a burn backend extension, with our backward on `Autodiff`.

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

use super::host::{self, DenseGeometry};
use crate::host_tensor::{HostRead, from_host};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, TensorMetadata, backend_extension};

/// `x W + b` computed on host buffers.
#[backend_extension(
    Flex: cfg(feature = "flex"),
    NdArray: cfg(feature = "ndarray"),
    Autodiff,
)]
pub trait HostDenseOps: Backend {
    /// `x W + b`: x `[B, K]`, weight `[K, N]` (burn's `Linear` layout), bias `[N]`.
    fn host_dense(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
    ) -> FloatTensor<Self>;
}

/// The same host forward for each CPU backend.
#[cfg(any(feature = "flex", feature = "ndarray"))]
macro_rules! host_dense_for {
    ($backend:ty) => {
        impl HostDenseOps for $backend {
            fn host_dense(
                x: FloatTensor<Self>,
                weight: FloatTensor<Self>,
                bias: FloatTensor<Self>,
            ) -> FloatTensor<Self> {
                forward_on_host::<Self>(&x, &weight, &bias)
            }
        }
    };
}

#[cfg(feature = "flex")]
host_dense_for!(burn::backend::Flex);
#[cfg(feature = "ndarray")]
host_dense_for!(burn::backend::NdArray);

fn forward_on_host<B: HostRead>(
    x: &FloatTensor<B>,
    weight: &FloatTensor<B>,
    bias: &FloatTensor<B>,
) -> FloatTensor<B> {
    let g = geometry(x, weight);
    let y = B::with_host(x, |x| {
        B::with_host(weight, |w| {
            B::with_host(bias, |b| host::forward(&g, x, w, b))
        })
    });
    from_host::<B, 2>(y, [g.rows, g.outputs], &x.device())
}

/// Our backward for [`HostDenseOps::host_dense`]: parents `[x, weight, bias]`, state
/// `(x, weight)`.
#[derive(Debug)]
struct HostDenseBackward;

impl<B: HostRead> Backward<B, 3> for HostDenseBackward {
    type State = (FloatTensor<B>, FloatTensor<B>);

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_x, node_weight, node_bias] = ops.parents;
        let dy = grads.consume::<B>(&ops.node);
        let (x, weight) = ops.state;
        let device = dy.device();
        let g = geometry(&x, &weight);
        if let Some(node) = node_x {
            let dx = B::with_host(&weight, |w| {
                B::with_host(&dy, |dy| host::input_grad(&g, w, dy))
            });
            grads.register::<B>(node.id, from_host::<B, 2>(dx, [g.rows, g.inputs], &device));
        }
        if node_weight.is_some() || node_bias.is_some() {
            let (dw, db) = B::with_host(&x, |x| {
                B::with_host(&dy, |dy| host::weight_and_bias_grad(&g, x, dy))
            });
            if let Some(node) = node_weight {
                let shape = [g.inputs, g.outputs];
                grads.register::<B>(node.id, from_host::<B, 2>(dw, shape, &device));
            }
            if let Some(node) = node_bias {
                grads.register::<B>(node.id, from_host::<B, 1>(db, [g.outputs], &device));
            }
        }
    }
}

impl<B: HostDenseOps + HostRead, C: CheckpointStrategy> HostDenseOps for Autodiff<B, C> {
    fn host_dense(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        let nodes = [x.node(), weight.node(), bias.node()];
        let (x, weight, bias) = (
            x.into_primitive(),
            weight.into_primitive(),
            bias.into_primitive(),
        );
        let y = B::host_dense(x.clone(), weight.clone(), bias);
        match HostDenseBackward
            .prepare::<C>(nodes)
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish((x, weight), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }
}

fn geometry<T: TensorMetadata>(x: &T, weight: &T) -> DenseGeometry {
    let [rows, inputs] = x.shape().dims::<2>();
    let [w_inputs, outputs] = weight.shape().dims::<2>();
    assert_eq!(
        inputs, w_inputs,
        "dense: input has {inputs} features, weight expects {w_inputs}"
    );
    DenseGeometry {
        rows,
        inputs,
        outputs,
    }
}
