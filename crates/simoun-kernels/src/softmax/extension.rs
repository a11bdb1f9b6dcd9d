//! The host softmax as a burn backend extension, with our backward on `Autodiff`.

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

use super::host;
use crate::host_tensor::{HostRead, from_host};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, TensorMetadata, backend_extension};
use burn::tensor::Shape;

/// Softmax over the last dimension computed on host buffers.
#[backend_extension(
    Flex: cfg(feature = "flex"),
    NdArray: cfg(feature = "ndarray"),
    Autodiff,
)]
pub trait HostSoftmaxOps: Backend {
    /// Softmax of `x` along its last dimension.
    fn host_softmax_last(x: FloatTensor<Self>) -> FloatTensor<Self>;
}

/// The same host forward for each CPU backend.
#[cfg(any(feature = "flex", feature = "ndarray"))]
macro_rules! host_softmax_for {
    ($backend:ty) => {
        impl HostSoftmaxOps for $backend {
            fn host_softmax_last(x: FloatTensor<Self>) -> FloatTensor<Self> {
                forward_on_host::<Self>(&x)
            }
        }
    };
}

#[cfg(feature = "flex")]
host_softmax_for!(burn::backend::Flex);
#[cfg(feature = "ndarray")]
host_softmax_for!(burn::backend::NdArray);

/// The length of the last dimension.
fn row(shape: &Shape) -> usize {
    shape.as_slice().last().copied().unwrap_or(1)
}

fn forward_on_host<B: HostRead>(x: &FloatTensor<B>) -> FloatTensor<B> {
    let shape = x.shape();
    let y = B::with_host(x, |x| host::forward(x, row(&shape)));
    from_host_shaped::<B>(y, shape, &x.device())
}

fn from_host_shaped<B: Backend>(
    values: Vec<f32>,
    shape: Shape,
    device: &B::Device,
) -> FloatTensor<B> {
    let n = values.len();
    B::float_reshape(from_host::<B, 1>(values, [n], device), shape)
}

/// Our backward for [`HostSoftmaxOps::host_softmax_last`]: the state is the output.
#[derive(Debug)]
struct HostSoftmaxBackward;

impl<B: HostRead> Backward<B, 1> for HostSoftmaxBackward {
    type State = FloatTensor<B>;

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_x] = ops.parents;
        let dy = grads.consume::<B>(&ops.node);
        let y = ops.state;
        if let Some(node) = node_x {
            let shape = y.shape();
            let dx = B::with_host(&y, |y| {
                B::with_host(&dy, |dy| host::backward(y, dy, row(&shape)))
            });
            grads.register::<B>(node.id, from_host_shaped::<B>(dx, shape, &dy.device()));
        }
    }
}

impl<B: HostSoftmaxOps + HostRead, C: CheckpointStrategy> HostSoftmaxOps for Autodiff<B, C> {
    fn host_softmax_last(x: FloatTensor<Self>) -> FloatTensor<Self> {
        let nodes = [x.node()];
        let y = B::host_softmax_last(x.into_primitive());
        match HostSoftmaxBackward
            .prepare::<C>(nodes)
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish(y.clone(), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }
}
