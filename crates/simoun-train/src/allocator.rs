//! The process's memory allocator settings for training.
//!
//! glibc's malloc hands every buffer above its mmap threshold (at most 32 MB) straight
//! back to the kernel on free, so each update maps, faults in and zeroes its large
//! activations again: at batch 128 about 400,000 page faults (1.6 GB) per update, a fifth
//! of its time. Keeping freed memory in the heap removes them; the resident size stays
//! at its peak instead of shrinking between updates.

/// The same settings as environment tunables, for a child process we compare against
/// (`bench update` runs the PyTorch reference with and without them).
pub const GLIBC_TUNABLES: &str = "glibc.malloc.mmap_max=0:glibc.malloc.trim_threshold=2147483647";

/// Serves every allocation from the heap and never trims it (glibc only; elsewhere the
/// system allocator is left as it is). Returns whether the settings took effect.
pub fn keep_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        use std::ffi::c_int;
        unsafe extern "C" {
            fn mallopt(param: c_int, value: c_int) -> c_int;
        }
        const M_TRIM_THRESHOLD: c_int = -1;
        const M_MMAP_MAX: c_int = -4;
        // SAFETY: mallopt only changes allocator parameters; glibc documents both.
        unsafe { mallopt(M_MMAP_MAX, 0) == 1 && mallopt(M_TRIM_THRESHOLD, c_int::MAX) == 1 }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}
