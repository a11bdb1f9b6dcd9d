//! The blend `tau * online + (1 - tau) * target` of two same-shaped tensors as one host
//! pass (flex and ndarray): the momentum update of target networks, with burn's
//! arithmetic (`simoun_sac::soft_update` walks the modules).

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

use crate::cpu::{Simd, per_level};
use crate::host_tensor::{ELEMENTS_PER_TASK, HostRead, written_together};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, Dispatch, TensorMetadata, backend_extension};
use burn::tensor::{Tensor, TensorData};
use std::mem::MaybeUninit;

/// `tau * online + keep * target` on host buffers, keeping `target`'s autodiff
/// association; the tensors must be on a device [`crate::host_tensor::host_ops_serve`]
/// accepts.
pub fn blend<const D: usize>(
    online: Tensor<D>,
    target: Tensor<D>,
    tau: f32,
    keep: f32,
) -> Tensor<D> {
    let autodiff = target.is_autodiff();
    let out = Tensor::from_dispatch(<Dispatch as HostBlendOps>::host_blend(
        online.inner().into_dispatch(),
        target.inner().into_dispatch(),
        tau,
        keep,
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
            let simd = Simd::detected();
            let fill = |(): &mut (), index: usize, [out]: [&mut [MaybeUninit<f32>]; 1]| {
                let at = index * chunk;
                let (o, t) = (&o[at..at + out.len()], &t[at..at + out.len()]);
                blend_chunk_at(simd, out, o, t, tau, keep);
            };
            // SAFETY: `fill` writes every element of the chunk it is given.
            unsafe { written_together([shape.num_elements()], [chunk], || (), fill) }
        })
    });
    B::float_from_data(TensorData::new(out, shape), &target.device())
}

per_level! {
    /// [`blend_chunk`] at a vector level.
    fn blend_chunk_at(out: &mut [MaybeUninit<f32>], online: &[f32], target: &[f32], tau: f32, keep: f32) = blend_chunk
}

/// `out = online * tau + target * keep`, every element written, in burn's order: both
/// products, then their sum.
#[inline(always)]
fn blend_chunk(out: &mut [MaybeUninit<f32>], online: &[f32], target: &[f32], tau: f32, keep: f32) {
    let (online, target) = (&online[..out.len()], &target[..out.len()]);
    for (i, slot) in out.iter_mut().enumerate() {
        slot.write(online[i] * tau + target[i] * keep);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every vector level this CPU runs gives the baseline's bits.
    #[test]
    fn every_vector_level_equals_the_baseline() {
        let n = 1001;
        let online: Vec<f32> = (0..n).map(|i| (i as f32 * 0.3).sin()).collect();
        let target: Vec<f32> = (0..n).map(|i| (i as f32 * 0.7).cos()).collect();
        let run = |simd: Simd| {
            let mut out = vec![MaybeUninit::new(f32::NAN); n];
            blend_chunk_at(simd, &mut out, &online, &target, 0.01, 0.99);
            // SAFETY: every element is initialised (NaN first, then written).
            out.iter()
                .map(|v| unsafe { v.assume_init() }.to_bits())
                .collect::<Vec<_>>()
        };
        let baseline = run(Simd::Baseline);
        for simd in Simd::supported() {
            assert_eq!(run(simd), baseline, "{simd:?}");
        }
    }
}
