//! What this CPU can run: the vector instruction set the host kernels' loops are compiled
//! for, chosen at run time. The loops are written once, branch-free, and compiled per
//! level through [`per_level`]; since Rust never contracts `a * b + c` into an FMA on its
//! own, every level gives the same bits as the baseline (the tests check it).

/// A vector instruction set the host kernels are compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Simd {
    /// AVX-512F: 16 lanes, 32 vector registers.
    Avx512,
    /// AVX2 with FMA: 8 lanes, 16 vector registers.
    Avx2,
    /// What the target guarantees (SSE2 on x86-64): 4 lanes.
    Baseline,
}

impl Simd {
    /// The best level this CPU runs.
    pub(crate) fn detected() -> Self {
        [Self::Avx512, Self::Avx2]
            .into_iter()
            .find(|level| level.is_supported())
            .unwrap_or(Self::Baseline)
    }

    /// Every level this CPU runs, best first (the tests run each against the baseline).
    #[cfg(test)]
    pub(crate) fn supported() -> Vec<Self> {
        [Self::Avx512, Self::Avx2, Self::Baseline]
            .into_iter()
            .filter(|level| level.is_supported())
            .collect()
    }

    /// Whether this CPU has the level's instructions.
    pub(crate) fn is_supported(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            Self::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Self::Avx512 | Self::Avx2 => false,
            Self::Baseline => true,
        }
    }
}

/// Defines `fn $name(simd: Simd, args..)`: the `#[inline(always)]` function `$inner`
/// compiled once per level (inside a function with the level's target features, where
/// its loops vectorise at that width) and chosen by `simd`; a level this CPU lacks runs
/// the baseline.
macro_rules! per_level {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? = $inner:path) => {
        $(#[$meta])*
        $vis fn $name(simd: $crate::cpu::Simd, $($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f")]
            fn avx512($($arg: $ty),*) $(-> $ret)? {
                $inner($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma")]
            fn avx2($($arg: $ty),*) $(-> $ret)? {
                $inner($($arg),*)
            }
            match simd {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: the CPU has AVX-512F (checked in the guard).
                $crate::cpu::Simd::Avx512 if simd.is_supported() => unsafe { avx512($($arg),*) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: the CPU has AVX2 and FMA (checked in the guard).
                $crate::cpu::Simd::Avx2 if simd.is_supported() => unsafe { avx2($($arg),*) },
                _ => $inner($($arg),*),
            }
        }
    };
}
pub(crate) use per_level;

/// Whether the CPU has AVX-512F (the direct weight gradient needs it).
pub(crate) fn has_avx512() -> bool {
    Simd::Avx512.is_supported()
}
