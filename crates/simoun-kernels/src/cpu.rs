//! What this CPU can run: the instruction set the host kernels choose at run time.

/// Whether the CPU has AVX-512F (the direct conv kernels and the softmax rows use it).
#[cfg(target_arch = "x86_64")]
pub(crate) fn has_avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
}

/// Whether the CPU has AVX-512F: never outside x86-64.
#[cfg(not(target_arch = "x86_64"))]
pub(crate) fn has_avx512() -> bool {
    false
}
