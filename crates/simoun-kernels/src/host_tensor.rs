//! Host views of CPU tensors: the values of a flex or ndarray float tensor as one `f32`
//! slice (without a copy where the backend allows), and tensors made from host values.
//! The host ops ([`crate::conv`], [`crate::dense`]) read and write through these.

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, DispatchDevice, try_read_sync};
use burn::tensor::Device;
use burn::tensor::{DType, TensorData};
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// The CPU backends the host ops run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HostBackend {
    /// burn's flex backend.
    Flex,
    /// burn's ndarray backend.
    NdArray,
}

/// Which host-op backend `device` is (with or without autodiff), where this crate was
/// built with that backend's feature; `None` for every other device.
pub fn host_backend(device: &Device) -> Option<HostBackend> {
    fn of(device: &DispatchDevice) -> Option<HostBackend> {
        match device {
            #[cfg(feature = "flex")]
            DispatchDevice::Flex(_) => Some(HostBackend::Flex),
            #[cfg(feature = "ndarray")]
            DispatchDevice::NdArray(_) => Some(HostBackend::NdArray),
            DispatchDevice::Autodiff(inner) => of(&inner.clone().inner()),
            #[allow(unreachable_patterns)]
            _ => None,
        }
    }
    of(device.as_dispatch())
}

/// Elements per parallel task of the elementwise passes (Adam, blend): large enough that
/// a task outweighs its scheduling, small enough that the 1024 x 1024 layers split over
/// every core.
pub const ELEMENTS_PER_TASK: usize = 1 << 15;

/// Whether the host ops serve `device`: flex or ndarray, with or without autodiff.
pub fn host_ops_serve(device: &Device) -> bool {
    host_backend(device).is_some()
}

/// Read access to a float tensor's values as one contiguous `f32` slice.
pub trait HostRead: Backend {
    /// Calls `f` on the tensor's values (a copy only where the backend needs one).
    fn with_host<R>(t: &FloatTensor<Self>, f: impl FnOnce(&[f32]) -> R) -> R {
        f(&to_host::<Self>(t.clone()))
    }
}

#[cfg(feature = "flex")]
impl HostRead for burn::backend::Flex {
    fn with_host<R>(t: &FloatTensor<Self>, f: impl FnOnce(&[f32]) -> R) -> R {
        match t.as_slice::<f32>() {
            Some(values) => f(values),
            None => f(&to_host::<Self>(t.clone())),
        }
    }
}

#[cfg(feature = "ndarray")]
impl HostRead for burn::backend::NdArray {
    fn with_host<R>(t: &FloatTensor<Self>, f: impl FnOnce(&[f32]) -> R) -> R {
        // ndarray's own read copies element by element when the array is shared (the
        // autodiff graph always holds another reference): most of its time in a profile.
        if let burn::backend::ndarray::NdArrayTensor::F32(storage) = t {
            let view = storage.view();
            if let Some(values) = view.as_slice() {
                return f(values);
            }
        }
        f(&to_host::<Self>(t.clone()))
    }
}

/// The contiguous `f32` values of a tensor (CPU backends: at most one copy).
pub(crate) fn to_host<B: Backend>(t: FloatTensor<B>) -> Vec<f32> {
    let data = try_read_sync(B::float_into_data(t))
        .expect("a CPU backend reads synchronously")
        .expect("reading a CPU tensor cannot fail");
    let data = if data.dtype() == DType::F32 {
        data
    } else {
        data.convert::<f32>()
    };
    data.try_into_vec::<f32>().expect("converted to f32")
}

/// A tensor of `B` holding `values` in `shape`.
pub(crate) fn from_host<B: Backend, const D: usize>(
    values: Vec<f32>,
    shape: [usize; D],
    device: &B::Device,
) -> FloatTensor<B> {
    B::float_from_data(TensorData::new(values, shape), device)
}

/// `len` zeros written by all threads (a large `vec![0.0; len]` is one serial memset
/// when the allocator reuses memory, the main thread's biggest cost in a profile).
pub(crate) fn zeros(len: usize) -> Vec<f32> {
    let mut v = Vec::with_capacity(len);
    v.spare_capacity_mut()
        .par_chunks_mut(1 << 16)
        .for_each(|chunk| chunk.fill(MaybeUninit::new(0.0)));
    // SAFETY: the loop above initialised each of the first `len` elements.
    unsafe { v.set_len(len) };
    v
}

/// `len` floats produced on all threads, chunk by chunk: `fill(scratch, index, chunk)`
/// writes chunk `index` (`chunk_len` floats, the last one shorter), with a per-thread
/// `scratch` from `init`. Nothing is zeroed first: for outputs that are overwritten
/// anyway the zeroing was a memset of every conv output (5% of an update).
///
/// # Safety
/// `fill` must write every element of the chunk it is given.
pub(crate) unsafe fn written_in_chunks<S>(
    len: usize,
    chunk_len: usize,
    init: impl Fn() -> S + Sync + Send,
    fill: impl Fn(&mut S, usize, &mut [MaybeUninit<f32>]) + Sync + Send,
) -> Vec<f32> {
    // SAFETY: `fill` writes every element of its chunk (the caller's promise).
    let [v] = unsafe {
        written_together([len], [chunk_len], init, |scratch, index, [chunk]| {
            fill(scratch, index, chunk)
        })
    };
    v
}

/// `written_in_chunks` for `N` outputs at once: buffer `i` holds `lens[i]` floats in
/// chunks of `chunk_lens[i]` (the last one shorter), and `fill(scratch, index, chunks)`
/// writes chunk `index` of every buffer, so an op that produces several tensors (a
/// parameter and its moments, an output and its attention weights) writes each element
/// once, on all threads.
///
/// # Safety
/// `fill` must write every element of every chunk it is given.
///
/// # Panics
/// When the buffers split into different numbers of chunks.
pub unsafe fn written_together<S, const N: usize>(
    lens: [usize; N],
    chunk_lens: [usize; N],
    init: impl Fn() -> S + Sync + Send,
    fill: impl Fn(&mut S, usize, [&mut [MaybeUninit<f32>]; N]) + Sync + Send,
) -> [Vec<f32>; N] {
    let chunk_lens = chunk_lens.map(|c| c.max(1));
    let counts: Vec<usize> = (0..N).map(|i| lens[i].div_ceil(chunk_lens[i])).collect();
    assert!(
        counts.windows(2).all(|w| w[0] == w[1]),
        "buffers of {lens:?} floats in chunks of {chunk_lens:?} split into {counts:?} chunks"
    );
    let mut out: [Vec<f32>; N] = lens.map(Vec::with_capacity);
    {
        let mut index = 0;
        let mut parts = out.each_mut().map(|v| {
            let chunks = v.spare_capacity_mut()[..lens[index]].chunks_mut(chunk_lens[index]);
            index += 1;
            chunks
        });
        let tasks: Vec<[&mut [MaybeUninit<f32>]; N]> = (0..counts.first().copied().unwrap_or(0))
            .map(|_| {
                parts
                    .each_mut()
                    .map(|p| p.next().expect("every buffer has the same chunks"))
            })
            .collect();
        tasks
            .into_par_iter()
            .enumerate()
            .for_each_init(init, |scratch, (index, chunks)| {
                fill(scratch, index, chunks)
            });
    }
    for (v, len) in out.iter_mut().zip(lens) {
        // SAFETY: `fill` wrote every element of every chunk (the caller's promise), and
        // the chunks cover the first `len` elements.
        unsafe { v.set_len(len) };
    }
    out
}
