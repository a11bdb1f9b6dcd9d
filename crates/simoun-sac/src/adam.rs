//! Adam with one fused pass per parameter tensor on the CPU backends.
//!
//! burn's Adam runs about 13 tensor ops per parameter tensor, each a pass over memory,
//! which made the optimizer a third of an update's fixed cost. On flex and ndarray this
//! optimizer reads the parameter, its gradient and both moments once and writes the three
//! updated tensors once; on other backends (GPU, libtorch) it runs burn's Adam. Both keep
//! burn's [`AdamState`], so optimizer records, and the checkpoints that hold them, are the
//! same whichever path ran, and the arithmetic is burn's, operation for operation.

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

use burn::optim::{AdamConfig, AdamState, LearningRate, ModuleOptimizer, Optimizer};
use burn::tensor::{Device, Tensor};

/// Adam without weight decay or AMSGrad (what SAC and its auxiliaries use).
#[derive(Clone)]
pub struct FusedAdam {
    moments: Moments,
    /// burn's Adam with the same settings, for the devices the fused pass does not serve.
    reference: burn::optim::Adam,
}

/// The moment decay rates and the denominator's epsilon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Moments {
    /// First-moment decay.
    pub beta_1: f32,
    /// Second-moment decay.
    pub beta_2: f32,
    /// Added to the root of the second moment.
    pub epsilon: f32,
}

impl FusedAdam {
    /// Adam with these moment settings.
    pub fn new(moments: Moments) -> Self {
        let reference = AdamConfig::new()
            .with_beta_1(moments.beta_1)
            .with_beta_2(moments.beta_2)
            .with_epsilon(moments.epsilon)
            .build();
        Self { moments, reference }
    }

    /// The moment settings.
    pub fn moments(&self) -> Moments {
        self.moments
    }

    /// Whether steps on `device` take the fused pass (flex and ndarray, where this crate
    /// was built with that feature) rather than burn's Adam.
    pub fn runs_fused(device: &Device) -> bool {
        #[cfg(any(feature = "flex", feature = "ndarray"))]
        return crate::host_ops::served(device);
        #[cfg(not(any(feature = "flex", feature = "ndarray")))]
        {
            let _ = device;
            false
        }
    }

    /// A whole-module optimizer (burn's [`ModuleOptimizer`]) running this Adam.
    pub fn init(self) -> ModuleOptimizer {
        self.into()
    }
}

impl Optimizer for FusedAdam {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        #[cfg(any(feature = "flex", feature = "ndarray"))]
        if Self::runs_fused(&tensor.device()) {
            return fused::step(self.moments, lr, tensor, grad, state);
        }
        self.reference.step(lr, tensor, grad, state)
    }

    fn to_device<const D: usize>(state: Self::State<D>, device: &Device) -> Self::State<D> {
        <burn::optim::Adam as Optimizer>::to_device(state, device)
    }
}

/// The fused pass, compiled where this crate's flex or ndarray feature is on.
#[cfg(any(feature = "flex", feature = "ndarray"))]
mod fused {
    use super::Moments;
    use crate::host_ops::ELEMENTS_PER_TASK;
    use burn::backend::tensor::FloatTensor;
    use burn::backend::{Backend, Dispatch, TensorMetadata, backend_extension};
    use burn::optim::{AdamState, AdaptiveMomentumState, LearningRate};
    use burn::tensor::{Tensor, TensorData};
    use simoun_nn::host_tensor::{HostRead, written_together};
    use std::mem::MaybeUninit;

    /// One step of `tensor` on host buffers.
    pub(super) fn step<const D: usize>(
        moments: Moments,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<AdamState<D>>,
    ) -> (Tensor<D>, Option<AdamState<D>>) {
        // A missing state is zero moments: `beta * 0 + (1 - beta) * g` is burn's first step
        // bit for bit.
        let (time, moment_1, moment_2) = match state {
            Some(s) => (
                s.momentum.time + 1,
                s.momentum.moment_1,
                s.momentum.moment_2,
            ),
            None => (1, grad.zeros_like(), grad.zeros_like()),
        };
        let step = StepScalars::at(moments, time, lr);
        let (tensor, moment_1, moment_2) = <Dispatch as HostAdamOps>::host_adam_step(
            tensor.into_dispatch(),
            grad.into_dispatch(),
            moment_1.into_dispatch(),
            moment_2.into_dispatch(),
            step.beta_1,
            step.beta_2,
            step.scale,
            step.epsilon,
            step.lr,
        );
        let momentum = AdaptiveMomentumState::new(
            time,
            Tensor::from_dispatch(moment_1),
            Tensor::from_dispatch(moment_2),
        );
        (
            Tensor::from_dispatch(tensor),
            Some(AdamState::new(momentum)),
        )
    }

    /// The scalars of step `time`, computed as burn's Adam computes them.
    #[derive(Debug, Clone, Copy)]
    struct StepScalars {
        beta_1: f32,
        beta_2: f32,
        /// The bias corrections' ratio `sqrt(1 - beta_2^t) / (1 - beta_1^t)`.
        scale: f32,
        /// epsilon times `sqrt(1 - beta_2^t)`.
        epsilon: f32,
        lr: f32,
    }

    impl StepScalars {
        fn at(m: Moments, time: usize, lr: LearningRate) -> Self {
            let t = i32::try_from(time).unwrap_or(i32::MAX);
            let correction_2 = (1.0 - m.beta_2.powi(t)).sqrt();
            Self {
                beta_1: m.beta_1,
                beta_2: m.beta_2,
                scale: correction_2 / (1.0 - m.beta_1.powi(t)),
                epsilon: m.epsilon * correction_2,
                lr: lr as f32,
            }
        }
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
                    let step = StepScalars {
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
        s: StepScalars,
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
}
