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
    use burn::optim::{AdamState, AdaptiveMomentumState, LearningRate};
    use burn::tensor::Tensor;
    use simoun_kernels::adam::{AdamScalars, adam_step};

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
        let (tensor, moment_1, moment_2) =
            adam_step(tensor, grad, moment_1, moment_2, scalars(moments, time, lr));
        let momentum = AdaptiveMomentumState::new(time, moment_1, moment_2);
        (tensor, Some(AdamState::new(momentum)))
    }

    /// The scalars of step `time`, computed as burn's Adam computes them.
    fn scalars(m: Moments, time: usize, lr: LearningRate) -> AdamScalars {
        let t = i32::try_from(time).unwrap_or(i32::MAX);
        let correction_2 = (1.0 - m.beta_2.powi(t)).sqrt();
        AdamScalars {
            beta_1: m.beta_1,
            beta_2: m.beta_2,
            scale: correction_2 / (1.0 - m.beta_1.powi(t)),
            epsilon: m.epsilon * correction_2,
            lr: lr as f32,
        }
    }
}
