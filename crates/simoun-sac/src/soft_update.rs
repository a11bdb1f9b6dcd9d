//! Momentum (Polyak) updates of target networks.
//!
//! On flex and ndarray each parameter is blended in one pass on host buffers (burn's
//! tensor ops take three passes and two temporaries); elsewhere burn's ops run. Same
//! arithmetic either way.

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::Tensor;

struct Collect(Vec<Tensor<1>>);

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val().detach();
        let n = t.shape().num_elements();
        self.0.push(t.reshape([n]));
    }
}

struct Blend {
    online: std::vec::IntoIter<Tensor<1>>,
    tau: f64,
}

impl ModuleMapper for Blend {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let online = self
            .online
            .next()
            .expect("target and online share one structure");
        let tau = self.tau;
        param.map(|target| {
            let shape = target.shape();
            blend(online.reshape(shape), target.detach(), tau).detach()
        })
    }
}

/// `tau * online + (1 - tau) * target`.
fn blend<const D: usize>(online: Tensor<D>, target: Tensor<D>, tau: f64) -> Tensor<D> {
    #[cfg(any(feature = "flex", feature = "ndarray"))]
    if fused::serves(&target) {
        return fused::blend(online, target, tau);
    }
    online.mul_scalar(tau) + target.mul_scalar(1.0 - tau)
}

/// `target <- tau * online + (1 - tau) * target`, parameter by parameter; the two modules
/// must have the same structure (a target made by cloning the online module).
pub fn soft_update<M: Module>(online: &M, target: M, tau: f64) -> M {
    let mut collect = Collect(Vec::new());
    online.visit(&mut collect);
    let mut blend = Blend {
        online: collect.0.into_iter(),
        tau,
    };
    target.map(&mut blend).no_grad()
}

/// The fused pass, compiled where this crate's flex or ndarray feature is on.
#[cfg(any(feature = "flex", feature = "ndarray"))]
mod fused {
    use crate::host_ops::served;
    use burn::tensor::Tensor;

    /// Whether the fused pass serves `tensor`'s device.
    pub(super) fn serves<const D: usize>(tensor: &Tensor<D>) -> bool {
        served(&tensor.device())
    }

    /// `tau * online + (1 - tau) * target` on host buffers, keeping `target`'s autodiff
    /// association.
    pub(super) fn blend<const D: usize>(
        online: Tensor<D>,
        target: Tensor<D>,
        tau: f64,
    ) -> Tensor<D> {
        simoun_kernels::blend::blend(online, target, tau as f32, (1.0 - tau) as f32)
    }
}
