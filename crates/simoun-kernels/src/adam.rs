//! One Adam step of a parameter tensor as one host pass (flex and ndarray): the
//! parameter, its gradient and both moments read once, the three results written once,
//! with burn's Adam arithmetic operation for operation. The optimizer that keeps the state
//! is `simoun_sac::FusedAdam`.

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

use crate::cpu::{Simd, per_level};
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
                    let simd = Simd::detected();
                    let fill = |(): &mut (), index: usize, outs: [&mut [MaybeUninit<f32>]; 3]| {
                        let range = index * chunk..index * chunk + outs[0].len();
                        let inputs = [p, g, m1, m2].map(|v| &v[range.clone()]);
                        adam_chunk_at(simd, outs, inputs, s);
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

per_level! {
    /// [`adam_chunk`] at a vector level.
    fn adam_chunk_at(outs: [&mut [MaybeUninit<f32>]; 3], inputs: [&[f32]; 4], s: AdamScalars) = adam_chunk
}

/// One chunk of the step: `outs` = (parameter, moment 1, moment 2) from `inputs` =
/// (parameter, gradient, moment 1, moment 2), every element written, with burn's Adam
/// arithmetic operation for operation.
#[inline(always)]
fn adam_chunk(
    [p_out, m1_out, m2_out]: [&mut [MaybeUninit<f32>]; 3],
    [p, g, m1, m2]: [&[f32]; 4],
    s: AdamScalars,
) {
    let n = p_out.len();
    let (p, g, m1, m2) = (&p[..n], &g[..n], &m1[..n], &m2[..n]);
    let (m1_out, m2_out) = (&mut m1_out[..n], &mut m2_out[..n]);
    for i in 0..n {
        let g = g[i];
        // burn's order: decay, then add the scaled new term.
        let m1 = m1[i] * s.beta_1 + g * (1.0 - s.beta_1);
        let m2 = m2[i] * s.beta_2 + g * g * (1.0 - s.beta_2);
        let update = m1 * s.scale / (m2.sqrt() + s.epsilon);
        p_out[i].write(p[i] - update * s.lr);
        m1_out[i].write(m1);
        m2_out[i].write(m2);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every vector level this CPU runs gives the baseline's bits.
    #[test]
    fn every_vector_level_equals_the_baseline() {
        let n = 1000;
        let values = |seed: f32| -> Vec<f32> { (0..n).map(|i| (i as f32 * seed).sin()).collect() };
        let (p, g, m1) = (values(0.3), values(0.7), values(1.1));
        let m2: Vec<f32> = values(1.9).iter().map(|v| v * v).collect();
        let s = AdamScalars {
            beta_1: 0.9,
            beta_2: 0.999,
            scale: 0.7,
            epsilon: 1e-8,
            lr: 1e-3,
        };
        let run = |simd: Simd| {
            let mut outs = [(); 3].map(|()| vec![MaybeUninit::new(f32::NAN); n]);
            let [a, b, c] = &mut outs;
            adam_chunk_at(simd, [a, b, c], [&p, &g, &m1, &m2], s);
            // SAFETY: every element is initialised (NaN first, then written).
            outs.map(|o| {
                o.iter()
                    .map(|v| unsafe { v.assume_init() }.to_bits())
                    .collect::<Vec<_>>()
            })
        };
        let baseline = run(Simd::Baseline);
        assert!(baseline[0].iter().all(|b| !f32::from_bits(*b).is_nan()));
        for simd in Simd::supported() {
            assert_eq!(run(simd), baseline, "{simd:?}");
        }
    }
}
