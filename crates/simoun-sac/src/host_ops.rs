//! Which devices this crate's fused passes (the Adam step and the soft update, from
//! `simoun-kernels`) serve: flex and ndarray, each only where this crate's own feature of
//! that name is on.

use burn::tensor::Device;
use simoun_kernels::host_tensor::{HostBackend, host_backend};

/// Whether this crate's host ops run on `device` (with or without autodiff).
pub(crate) fn served(device: &Device) -> bool {
    match host_backend(device) {
        Some(HostBackend::Flex) => cfg!(feature = "flex"),
        Some(HostBackend::NdArray) => cfg!(feature = "ndarray"),
        None => false,
    }
}
