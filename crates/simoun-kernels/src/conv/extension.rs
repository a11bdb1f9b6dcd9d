//! The host convolution as a burn backend extension: a forward op for the CPU backends
//! and an `Autodiff` route whose backward pass is ours (the default backward of burn's
//! `conv2d` goes through a transposed convolution, the slow part on flex and ndarray).

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

use super::host::{self, ConvGeometry};
use crate::host_tensor::{HostRead, from_host};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, TensorMetadata, backend_extension};

/// A valid (unpadded) square-kernel convolution computed on host buffers.
#[backend_extension(
    Flex: cfg(feature = "flex"),
    NdArray: cfg(feature = "ndarray"),
    Autodiff,
)]
pub trait HostConvOps: Backend {
    /// `conv(x, weight) + bias` with the given stride and zero padding, then `max(., 0)`
    /// when `relu`: x `[B, C, H, W]`, weight `[O, C, k, k]`, bias `[O]`; the direct
    /// kernels run only when `direct` (and the CPU and shape suit them).
    fn host_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        stride: usize,
        padding: usize,
        relu: bool,
        direct: bool,
    ) -> FloatTensor<Self>;
}

/// The same host forward for each CPU backend.
#[cfg(any(feature = "flex", feature = "ndarray"))]
macro_rules! host_conv_for {
    ($backend:ty) => {
        impl HostConvOps for $backend {
            fn host_conv2d(
                x: FloatTensor<Self>,
                weight: FloatTensor<Self>,
                bias: FloatTensor<Self>,
                stride: usize,
                padding: usize,
                relu: bool,
                direct: bool,
            ) -> FloatTensor<Self> {
                forward_on_host::<Self>(&x, &weight, &bias, stride, padding, relu, direct)
            }
        }
    };
}

#[cfg(feature = "flex")]
host_conv_for!(burn::backend::Flex);
#[cfg(feature = "ndarray")]
host_conv_for!(burn::backend::NdArray);

/// The forward pass on any backend that can lend its buffers.
fn forward_on_host<B: HostRead>(
    x: &FloatTensor<B>,
    weight: &FloatTensor<B>,
    bias: &FloatTensor<B>,
    stride: usize,
    padding: usize,
    relu: bool,
    direct: bool,
) -> FloatTensor<B> {
    let g = geometry(x, weight, stride, padding, direct);
    let y = B::with_host(x, |x| {
        B::with_host(weight, |w| {
            B::with_host(bias, |b| host::forward(&g, x, w, b, relu))
        })
    });
    from_host::<B, 4>(y, [g.batch, g.c_out, g.h_out(), g.w_out()], &x.device())
}

/// Our backward for [`HostConvOps::host_conv2d`]: parents `[x, weight, bias]`.
#[derive(Debug)]
struct HostConv2dBackward;

/// What the backward pass keeps from the forward one.
#[derive(Debug, Clone)]
struct HostConv2dState<B: Backend> {
    x: FloatTensor<B>,
    weight: FloatTensor<B>,
    stride: usize,
    padding: usize,
    /// Whether the direct kernels may run.
    direct: bool,
    /// The rectified output when the ReLU was fused (its sign masks the gradient).
    relu_output: Option<FloatTensor<B>>,
}

impl<B: HostRead> Backward<B, 3> for HostConv2dBackward {
    type State = HostConv2dState<B>;

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_x, node_weight, node_bias] = ops.parents;
        let dy = grads.consume::<B>(&ops.node);
        let HostConv2dState {
            x,
            weight,
            stride,
            padding,
            direct,
            relu_output,
        } = ops.state;
        let device = dy.device();
        let g = geometry(&x, &weight, stride, padding, direct);
        let weight_shape = weight.shape().dims::<4>();
        if let Some(node) = node_x {
            let dx = B::with_host(&weight, |w| {
                B::with_host(&dy, |dy| {
                    with_optional_host::<B, _>(&relu_output, |y| host::input_grad(&g, w, dy, y))
                })
            });
            let shape = [g.batch, g.c_in, g.h_in, g.w_in];
            grads.register::<B>(node.id, from_host::<B, 4>(dx, shape, &device));
        }
        if node_weight.is_some() || node_bias.is_some() {
            let (dw, db) = B::with_host(&x, |x| {
                B::with_host(&dy, |dy| {
                    with_optional_host::<B, _>(&relu_output, |y| {
                        host::weight_and_bias_grad(&g, x, dy, y)
                    })
                })
            });
            if let Some(node) = node_weight {
                grads.register::<B>(node.id, from_host::<B, 4>(dw, weight_shape, &device));
            }
            if let Some(node) = node_bias {
                grads.register::<B>(node.id, from_host::<B, 1>(db, [g.c_out], &device));
            }
        }
    }
}

impl<B: HostConvOps + HostRead, C: CheckpointStrategy> HostConvOps for Autodiff<B, C> {
    fn host_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        stride: usize,
        padding: usize,
        relu: bool,
        direct: bool,
    ) -> FloatTensor<Self> {
        let nodes = [x.node(), weight.node(), bias.node()];
        let (x, weight, bias) = (
            x.into_primitive(),
            weight.into_primitive(),
            bias.into_primitive(),
        );
        let y = B::host_conv2d(
            x.clone(),
            weight.clone(),
            bias,
            stride,
            padding,
            relu,
            direct,
        );
        match HostConv2dBackward
            .prepare::<C>(nodes)
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let state = HostConv2dState {
                    x,
                    weight,
                    stride,
                    padding,
                    direct,
                    relu_output: relu.then(|| y.clone()),
                };
                prep.finish(state, y)
            }
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }
}

/// Runs `f` on the host buffer of `tensor`, or on `None` when there is none.
fn with_optional_host<B: HostRead, R>(
    tensor: &Option<FloatTensor<B>>,
    f: impl FnOnce(Option<&[f32]>) -> R,
) -> R {
    match tensor {
        Some(t) => B::with_host(t, |buffer| f(Some(buffer))),
        None => f(None),
    }
}

/// The geometry of a convolution of `x` by `weight`.
fn geometry<T: TensorMetadata>(
    x: &T,
    weight: &T,
    stride: usize,
    padding: usize,
    direct: bool,
) -> ConvGeometry {
    let [batch, c_in, h_in, w_in] = x.shape().dims::<4>();
    let [c_out, w_c_in, kh, kw] = weight.shape().dims::<4>();
    assert_eq!(
        c_in, w_c_in,
        "conv: input has {c_in} channels, weight expects {w_c_in}"
    );
    assert_eq!(
        kh, kw,
        "conv: only square kernels are supported, got {kh}x{kw}"
    );
    assert!(
        h_in + 2 * padding >= kh && w_in + 2 * padding >= kw && stride >= 1,
        "conv: a {kh}x{kw} kernel does not fit a {h_in}x{w_in} input (stride {stride}, padding {padding})"
    );
    ConvGeometry {
        batch,
        c_in,
        h_in,
        w_in,
        c_out,
        kernel: kh,
        stride,
        padding,
        direct,
    }
}
