//! What this crate's host ops (the fused Adam step and the fused soft update) share:
//! which devices they serve (flex and ndarray, each only where this crate's own feature
//! of that name is on: the implementations are compiled per feature) and their task size.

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

/// Elements per parallel task of the elementwise passes: large enough that a task
/// outweighs its scheduling, small enough that the 1024 x 1024 layers split over every
/// core.
pub(crate) const ELEMENTS_PER_TASK: usize = 1 << 15;
