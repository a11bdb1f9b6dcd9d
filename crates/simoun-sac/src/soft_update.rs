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
    use crate::host_ops::{ELEMENTS_PER_TASK, served};
    use burn::backend::tensor::FloatTensor;
    use burn::backend::{Backend, Dispatch, TensorMetadata, backend_extension};
    use burn::tensor::{Tensor, TensorData};
    use simoun_nn::host_tensor::{HostRead, written_together};
    use std::mem::MaybeUninit;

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
        let autodiff = target.is_autodiff();
        let out = Tensor::from_dispatch(<Dispatch as HostBlendOps>::host_blend(
            online.inner().into_dispatch(),
            target.inner().into_dispatch(),
            tau as f32,
            (1.0 - tau) as f32,
        ));
        if autodiff { out.autodiff() } else { out }
    }

    /// The blend of two same-shaped tensors on host buffers.
    #[backend_extension(
        Flex: cfg(feature = "flex"),
        NdArray: cfg(feature = "ndarray"),
    )]
    pub trait HostBlendOps: Backend {
        /// `tau * online + keep * target`, elementwise (`keep = 1 - tau`, rounded once from
        /// f64 as burn's scalar ops round it).
        fn host_blend(
            online: FloatTensor<Self>,
            target: FloatTensor<Self>,
            tau: f32,
            keep: f32,
        ) -> FloatTensor<Self>;
    }

    macro_rules! host_blend_for {
        ($backend:ty) => {
            impl HostBlendOps for $backend {
                fn host_blend(
                    online: FloatTensor<Self>,
                    target: FloatTensor<Self>,
                    tau: f32,
                    keep: f32,
                ) -> FloatTensor<Self> {
                    blend_on_host::<Self>(&online, &target, tau, keep)
                }
            }
        };
    }

    #[cfg(feature = "flex")]
    host_blend_for!(burn::backend::Flex);
    #[cfg(feature = "ndarray")]
    host_blend_for!(burn::backend::NdArray);

    #[cfg(any(feature = "flex", feature = "ndarray"))]
    fn blend_on_host<B: HostRead>(
        online: &FloatTensor<B>,
        target: &FloatTensor<B>,
        tau: f32,
        keep: f32,
    ) -> FloatTensor<B> {
        let shape = target.shape();
        assert_eq!(
            online.shape(),
            shape,
            "soft update: online and target parameters differ in shape"
        );
        let [out] = B::with_host(online, |o| {
            B::with_host(target, |t| {
                let chunk = ELEMENTS_PER_TASK;
                let fill = |(): &mut (), index: usize, [out]: [&mut [MaybeUninit<f32>]; 1]| {
                    let at = index * chunk;
                    let (o, t) = (&o[at..at + out.len()], &t[at..at + out.len()]);
                    for (i, slot) in out.iter_mut().enumerate() {
                        // burn's order: both products, then their sum.
                        slot.write(o[i] * tau + t[i] * keep);
                    }
                };
                // SAFETY: `fill` writes every element of the chunk it is given.
                unsafe { written_together([shape.num_elements()], [chunk], || (), fill) }
            })
        });
        B::float_from_data(TensorData::new(out, shape), &target.device())
    }
}
