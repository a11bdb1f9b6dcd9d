//! The direct forward pass: 48 positions x 8 output channels per register tile with
//! AVX-512, 24 positions x 4 output channels with AVX2 and FMA.

use super::{ConvGeometry, LANES, OC_TILE, Plan};
use crate::cpu::Simd;
use std::mem::MaybeUninit;

/// Vectors of positions per full register tile (3 x 8 = 24 accumulators of the 32
/// vector registers, the rest for the input vectors).
const POSITION_VECTORS: usize = 3;

/// The weight `[c_out, taps]` regrouped as `[c_out / 8, taps, 8]`: a tile's eight
/// per-channel values of one tap are adjacent.
fn pack(weight: &[f32], c_out: usize) -> Vec<f32> {
    let taps = weight.len() / c_out;
    let mut packed = vec![0.0f32; weight.len()];
    for (o, row) in weight.chunks(taps).enumerate() {
        let (tile, lane) = (o / OC_TILE, o % OC_TILE);
        for (t, w) in row.iter().enumerate() {
            packed[(tile * taps + t) * OC_TILE + lane] = *w;
        }
    }
    packed
}

/// A forward convolution prepared once per call and run image by image.
pub(in crate::conv) struct Forward {
    plan: Plan,
    packed: Vec<f32>,
}

impl Forward {
    /// Prepares `g` (which [`super::applies`] accepted).
    pub(in crate::conv) fn new(g: &ConvGeometry, weight: &[f32]) -> Self {
        Self {
            plan: Plan::new(g),
            packed: pack(weight, g.c_out),
        }
    }

    /// Scratch one image needs: phase planes and the wide output.
    pub(in crate::conv) fn scratch_len(&self, g: &ConvGeometry) -> usize {
        self.plan.scratch_len(g)
    }

    /// One image's output `[c_out, h_out, w_out]`, bias added, rectified when `relu`;
    /// every element of `out` is written.
    pub(in crate::conv) fn image(
        &self,
        g: &ConvGeometry,
        image: &[f32],
        bias: &[f32],
        relu: bool,
        out: &mut [MaybeUninit<f32>],
        scratch: &mut [f32],
    ) {
        self.image_at(Simd::detected(), g, image, bias, relu, out, scratch);
    }

    /// [`Self::image`] with the kernel of the vector level `simd` (AVX-512 or AVX2; the
    /// CPU must have it, as [`super::applies`] checked).
    #[allow(clippy::too_many_arguments)]
    fn image_at(
        &self,
        simd: Simd,
        g: &ConvGeometry,
        image: &[f32],
        bias: &[f32],
        relu: bool,
        out: &mut [MaybeUninit<f32>],
        scratch: &mut [f32],
    ) {
        let (planes, wide) = self.plan.prepare(g, image, scratch);
        assert!(
            simd != Simd::Baseline && simd.is_supported(),
            "direct conv kernel at {simd:?} on this CPU"
        );
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU has the level's instructions (asserted just above).
        unsafe {
            match simd {
                Simd::Avx512 => avx512::image(&self.plan, planes, &self.packed, bias, relu, wide),
                _ => avx2::image(&self.plan, planes, &self.packed, bias, relu, wide),
            }
        }
        self.plan.compact(g, wide, out);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{LANES, OC_TILE, POSITION_VECTORS, Plan};
    use std::arch::x86_64::{
        __m512, _mm512_fmadd_ps, _mm512_loadu_ps, _mm512_max_ps, _mm512_set1_ps, _mm512_setzero_ps,
        _mm512_storeu_ps,
    };

    /// All tiles of one image: `planes` as `plan` lays them out, `packed` from
    /// [`super::pack`], the wide output `[c_out, wide_len]` into `wide`.
    #[target_feature(enable = "avx512f")]
    pub(super) fn image(
        plan: &Plan,
        planes: &[f32],
        packed: &[f32],
        bias: &[f32],
        relu: bool,
        wide: &mut [f32],
    ) {
        let (len, taps) = (plan.wide_len, plan.offsets.len());
        let c_out = bias.len();
        // Every read of a tile (positions below `len`) stays inside `planes`, every
        // store inside `wide`: the unchecked loads below rely on these.
        assert!(plan.reads_fit(planes));
        assert!(wide.len() >= c_out * len && packed.len() == c_out * taps);
        assert!(c_out.is_multiple_of(OC_TILE));
        let full = POSITION_VECTORS * LANES;
        let mut q = 0;
        while q + full <= len {
            for tile in 0..c_out / OC_TILE {
                self::tile::<POSITION_VECTORS>(plan, planes, packed, bias, relu, wide, q, tile);
            }
            q += full;
        }
        // The rest in single vectors, the last moved back to end at `len` (it recomputes
        // a few positions, identically).
        while q < len {
            let at = q.min(len - LANES);
            for tile in 0..c_out / OC_TILE {
                self::tile::<1>(plan, planes, packed, bias, relu, wide, at, tile);
            }
            q += LANES;
        }
    }

    /// Output channels `8 tile..8 tile + 8` at positions `q..q + 16 V`.
    #[target_feature(enable = "avx512f")]
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn tile<const V: usize>(
        plan: &Plan,
        planes: &[f32],
        packed: &[f32],
        bias: &[f32],
        relu: bool,
        wide: &mut [f32],
        q: usize,
        tile: usize,
    ) {
        let (len, taps) = (plan.wide_len, plan.offsets.len());
        let weights = &packed[tile * taps * OC_TILE..][..taps * OC_TILE];
        let mut acc = [[_mm512_setzero_ps(); V]; OC_TILE];
        for (o, row) in acc.iter_mut().enumerate() {
            *row = [_mm512_set1_ps(bias[tile * OC_TILE + o]); V];
        }
        let base = planes.as_ptr();
        for (offset, w) in plan.offsets.iter().zip(weights.chunks_exact(OC_TILE)) {
            let mut x = [_mm512_setzero_ps(); V];
            for (v, x) in x.iter_mut().enumerate() {
                // SAFETY: q + 16 V <= len and offset + len <= planes.len() (see `image`).
                *x = unsafe { _mm512_loadu_ps(base.add(q + offset + v * LANES)) };
            }
            for (row, w) in acc.iter_mut().zip(w) {
                let w = _mm512_set1_ps(*w);
                for (a, x) in row.iter_mut().zip(&x) {
                    *a = _mm512_fmadd_ps(*x, w, *a);
                }
            }
        }
        let zero = _mm512_setzero_ps();
        for (o, row) in acc.iter().enumerate() {
            let channel = &mut wide[(tile * OC_TILE + o) * len..][..len];
            let dst = &mut channel[q..q + V * LANES];
            for (v, a) in row.iter().enumerate() {
                // max(0, a): negatives to 0, NaN kept, as `host::relu`.
                let value: __m512 = if relu { _mm512_max_ps(zero, *a) } else { *a };
                // SAFETY: `dst` holds 16 V floats.
                unsafe { _mm512_storeu_ps(dst.as_mut_ptr().add(v * LANES), value) };
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{OC_TILE, POSITION_VECTORS, Plan};
    use std::arch::x86_64::{
        __m256, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_max_ps, _mm256_set1_ps, _mm256_setzero_ps,
        _mm256_storeu_ps,
    };

    /// Lanes of one AVX2 vector of `f32`.
    const LANES: usize = 8;
    /// Output channels per register tile: half a packed tile, so 4 x 3 = 12 accumulators,
    /// 3 input vectors and a broadcast fill the 16 vector registers.
    const CHANNELS: usize = OC_TILE / 2;

    /// All tiles of one image, as [`super::avx512::image`] with 8-lane vectors.
    #[target_feature(enable = "avx2,fma")]
    pub(super) fn image(
        plan: &Plan,
        planes: &[f32],
        packed: &[f32],
        bias: &[f32],
        relu: bool,
        wide: &mut [f32],
    ) {
        let (len, taps) = (plan.wide_len, plan.offsets.len());
        let c_out = bias.len();
        // Every read of a tile (positions below `len`) stays inside `planes`, every
        // store inside `wide`: the unchecked loads below rely on these.
        assert!(plan.reads_fit(planes));
        assert!(wide.len() >= c_out * len && packed.len() == c_out * taps);
        assert!(c_out.is_multiple_of(OC_TILE));
        let full = POSITION_VECTORS * LANES;
        let mut q = 0;
        while q + full <= len {
            for half in 0..c_out / CHANNELS {
                self::tile::<POSITION_VECTORS>(plan, planes, packed, bias, relu, wide, q, half);
            }
            q += full;
        }
        while q < len {
            let at = q.min(len - LANES);
            for half in 0..c_out / CHANNELS {
                self::tile::<1>(plan, planes, packed, bias, relu, wide, at, half);
            }
            q += LANES;
        }
    }

    /// Output channels `4 half..4 half + 4` at positions `q..q + 8 V`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn tile<const V: usize>(
        plan: &Plan,
        planes: &[f32],
        packed: &[f32],
        bias: &[f32],
        relu: bool,
        wide: &mut [f32],
        q: usize,
        half: usize,
    ) {
        let (len, taps) = (plan.wide_len, plan.offsets.len());
        let (tile, first) = (half / 2, half % 2 * CHANNELS);
        let weights = &packed[tile * taps * OC_TILE..][..taps * OC_TILE];
        let channel = |o: usize| tile * OC_TILE + first + o;
        let mut acc = [[_mm256_setzero_ps(); V]; CHANNELS];
        for (o, row) in acc.iter_mut().enumerate() {
            *row = [_mm256_set1_ps(bias[channel(o)]); V];
        }
        let base = planes.as_ptr();
        for (offset, w) in plan.offsets.iter().zip(weights.chunks_exact(OC_TILE)) {
            let mut x = [_mm256_setzero_ps(); V];
            for (v, x) in x.iter_mut().enumerate() {
                // SAFETY: q + 8 V <= len and offset + len <= planes.len() (see `image`).
                *x = unsafe { _mm256_loadu_ps(base.add(q + offset + v * LANES)) };
            }
            for (row, w) in acc.iter_mut().zip(&w[first..first + CHANNELS]) {
                let w = _mm256_set1_ps(*w);
                for (a, x) in row.iter_mut().zip(&x) {
                    *a = _mm256_fmadd_ps(*x, w, *a);
                }
            }
        }
        let zero = _mm256_setzero_ps();
        for (o, row) in acc.iter().enumerate() {
            let out = &mut wide[channel(o) * len..][..len];
            let dst = &mut out[q..q + V * LANES];
            for (v, a) in row.iter().enumerate() {
                // max(0, a): negatives to 0, NaN kept, as `host::relu`.
                let value: __m256 = if relu { _mm256_max_ps(zero, *a) } else { *a };
                // SAFETY: `dst` holds 8 V floats.
                unsafe { _mm256_storeu_ps(dst.as_mut_ptr().add(v * LANES), value) };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{cases, close, naive, values};
    use super::*;

    #[test]
    fn forward_matches_the_definition() {
        let levels: Vec<Simd> = Simd::supported()
            .into_iter()
            .filter(|s| *s != Simd::Baseline)
            .collect();
        assert!(
            !levels.is_empty() || !super::super::direct_kernels_available(),
            "a direct kernel level is claimed but none runs"
        );
        for (simd, g) in levels
            .iter()
            .flat_map(|simd| cases().into_iter().map(move |g| (*simd, g)))
        {
            assert!(
                super::super::shape_fits(&g),
                "{g:?} should take the direct kernel"
            );
            let x = values(g.batch * g.c_in * g.h_in * g.w_in, 1);
            let w = values(g.c_out * g.c_in * g.kernel * g.kernel, 2);
            let b = values(g.c_out, 3);
            let want = naive(&g, &x, &w, &b);
            assert!(want.iter().any(|v| *v < 0.0) && want.iter().any(|v| *v > 0.0));
            let forward = Forward::new(&g, &w);
            let mut scratch = vec![f32::NAN; forward.scratch_len(&g)];
            let image_out = g.c_out * g.h_out() * g.w_out();
            for relu in [false, true] {
                let mut got = vec![MaybeUninit::new(f32::NAN); g.batch * image_out];
                for (out, image) in got
                    .chunks_mut(image_out)
                    .zip(x.chunks(g.c_in * g.h_in * g.w_in))
                {
                    forward.image_at(simd, &g, image, &b, relu, out, &mut scratch);
                }
                // SAFETY: initialised above (and every element written again).
                let got: Vec<f32> = got.iter().map(|v| unsafe { v.assume_init() }).collect();
                let want: Vec<f32> = if relu {
                    want.iter().map(|v| v.max(0.0)).collect()
                } else {
                    want.clone()
                };
                close(&got, &want, &format!("{simd:?} {g:?} relu {relu}"));
            }
        }
    }
}
