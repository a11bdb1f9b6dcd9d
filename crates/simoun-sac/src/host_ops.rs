//! Which devices this crate's host ops (the fused Adam step and the fused soft update)
//! serve: flex and ndarray, each only where this crate's own feature of that name is on
//! (the host-op implementations are compiled per feature).

use burn::tensor::Device;
use simoun_nn::host_tensor::{HostBackend, host_backend};

/// Whether this crate's host ops run on `device` (with or without autodiff).
pub(crate) fn served(device: &Device) -> bool {
    match host_backend(device) {
        Some(HostBackend::Flex) => cfg!(feature = "flex"),
        Some(HostBackend::NdArray) => cfg!(feature = "ndarray"),
        None => false,
    }
}

/// `len` floats in each of `N` fresh buffers, written chunk by chunk on all threads:
/// `fill(offset, chunks)` writes the `N` chunks that start at element `offset`.
///
/// # Safety
/// `fill` must write every element of every chunk it is given.
pub(crate) unsafe fn written_together<const N: usize>(
    len: usize,
    fill: impl Fn(usize, [&mut [std::mem::MaybeUninit<f32>]; N]) + Sync + Send,
) -> [Vec<f32>; N] {
    use rayon::prelude::*;
    /// Elements per task: large enough that a task outweighs its scheduling, small enough
    /// that the 1024 x 1024 layers split over every core.
    const CHUNK: usize = 1 << 15;
    let mut out: [Vec<f32>; N] = std::array::from_fn(|_| Vec::with_capacity(len));
    {
        let mut parts: [_; N] = out
            .each_mut()
            .map(|v| v.spare_capacity_mut()[..len].chunks_mut(CHUNK));
        let tasks: Vec<[&mut [std::mem::MaybeUninit<f32>]; N]> = (0..len.div_ceil(CHUNK))
            .map(|_| {
                parts
                    .each_mut()
                    .map(|p| p.next().expect("every buffer has the same chunks"))
            })
            .collect();
        tasks
            .into_par_iter()
            .enumerate()
            .for_each(|(index, chunks)| fill(index * CHUNK, chunks));
    }
    for v in &mut out {
        // SAFETY: `fill` wrote every element of every chunk (the caller's promise), and the
        // chunks cover the first `len` elements.
        unsafe { v.set_len(len) };
    }
    out
}
