//! One Adam step of a parameter tensor as one host pass (flex and ndarray): the
//! parameter, its gradient and both moments read once, the three results written once,
//! with burn's Adam arithmetic operation for operation. The optimizer that keeps the state
//! is `simoun_sac::FusedAdam`.

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

use crate::host_tensor::{ELEMENTS_PER_TASK, HostRead, written_together};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, Dispatch, TensorMetadata, backend_extension};
use burn::tensor::{Tensor, TensorData};
use std::mem::MaybeUninit;

/// The scalars of one step, as burn's Adam computes them for step `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamScalars {
    /// First-moment decay.
    pub beta_1: f32,
    /// Second-moment decay.
    pub beta_2: f32,
    /// The bias corrections' ratio `sqrt(1 - beta_2^t) / (1 - beta_1^t)`.
    pub scale: f32,
    /// epsilon times `sqrt(1 - beta_2^t)`.
    pub epsilon: f32,
    /// The learning rate.
    pub lr: f32,
}

/// `(parameter, moment_1, moment_2)` after one step on host buffers; the tensors must be
/// on a device [`crate::host_tensor::host_ops_serve`] accepts.
pub fn adam_step<const D: usize>(
    param: Tensor<D>,
    grad: Tensor<D>,
    moment_1: Tensor<D>,
    moment_2: Tensor<D>,
    s: AdamScalars,
) -> (Tensor<D>, Tensor<D>, Tensor<D>) {
    let (p, m1, m2) = <Dispatch as HostAdamOps>::host_adam_step(
        param.into_dispatch(),
        grad.into_dispatch(),
        moment_1.into_dispatch(),
        moment_2.into_dispatch(),
        s.beta_1,
        s.beta_2,
        s.scale,
        s.epsilon,
        s.lr,
    );
    (
        Tensor::from_dispatch(p),
        Tensor::from_dispatch(m1),
        Tensor::from_dispatch(m2),
    )
}

/// One Adam step of a parameter tensor on host buffers.
#[backend_extension(
    Flex: cfg(feature = "flex"),
    NdArray: cfg(feature = "ndarray"),
)]
pub trait HostAdamOps: Backend {
    /// `(parameter, moment_1, moment_2)` after one step: the moments decay by `beta_1`
    /// and `beta_2` towards the gradient and its square; the parameter moves by
    /// `lr * scale * m1 / (sqrt(m2) + epsilon)`.
    #[allow(clippy::too_many_arguments)]
    fn host_adam_step(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        moment_1: FloatTensor<Self>,
        moment_2: FloatTensor<Self>,
        beta_1: f32,
        beta_2: f32,
        scale: f32,
        epsilon: f32,
        lr: f32,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
}

macro_rules! host_adam_for {
    ($backend:ty) => {
        impl HostAdamOps for $backend {
            fn host_adam_step(
                param: FloatTensor<Self>,
                grad: FloatTensor<Self>,
                moment_1: FloatTensor<Self>,
                moment_2: FloatTensor<Self>,
                beta_1: f32,
                beta_2: f32,
                scale: f32,
                epsilon: f32,
                lr: f32,
            ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
                let step = AdamScalars {
                    beta_1,
                    beta_2,
                    scale,
                    epsilon,
                    lr,
                };
                adam_on_host::<Self>(&param, &grad, &moment_1, &moment_2, step)
            }
        }
    };
}

#[cfg(feature = "flex")]
host_adam_for!(burn::backend::Flex);
#[cfg(feature = "ndarray")]
host_adam_for!(burn::backend::NdArray);

#[cfg(any(feature = "flex", feature = "ndarray"))]
fn adam_on_host<B: HostRead>(
    param: &FloatTensor<B>,
    grad: &FloatTensor<B>,
    moment_1: &FloatTensor<B>,
    moment_2: &FloatTensor<B>,
    s: AdamScalars,
) -> (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>) {
    let shape = param.shape();
    let len = shape.num_elements();
    for (name, t) in [
        ("gradient", grad),
        ("moment 1", moment_1),
        ("moment 2", moment_2),
    ] {
        assert_eq!(
            t.shape(),
            shape,
            "Adam: the {name} has another shape than its parameter"
        );
    }
    let [p, m1, m2] = B::with_host(param, |p| {
        B::with_host(grad, |g| {
            B::with_host(moment_1, |m1| {
                B::with_host(moment_2, |m2| {
                    let chunk = ELEMENTS_PER_TASK;
                    let fill = |(): &mut (), index: usize, [p_out, m1_out, m2_out]: [&mut [MaybeUninit<f32>]; 3]| {
                            let (at, n) = (index * chunk, p_out.len());
                            let range = at..at + n;
                            let inputs = (&p[range.clone()], &g[range.clone()]);
                            let moments = (&m1[range.clone()], &m2[range]);
                            for i in 0..n {
                                let g = inputs.1[i];
                                // burn's order: decay, then add the scaled new term.
                                let m1 = moments.0[i] * s.beta_1 + g * (1.0 - s.beta_1);
                                let m2 = moments.1[i] * s.beta_2 + g * g * (1.0 - s.beta_2);
                                let update = m1 * s.scale / (m2.sqrt() + s.epsilon);
                                p_out[i].write(inputs.0[i] - update * s.lr);
                                m1_out[i].write(m1);
                                m2_out[i].write(m2);
                            }
                    };
                    // SAFETY: `fill` writes all three chunks it is given, element by
                    // element.
                    unsafe { written_together([len; 3], [chunk; 3], || (), fill) }
                })
            })
        })
    });
    let device = param.device();
    let tensor =
        |values: Vec<f32>| B::float_from_data(TensorData::new(values, shape.clone()), &device);
    (tensor(p), tensor(m1), tensor(m2))
}
