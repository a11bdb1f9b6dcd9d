//! The direct weight gradient: `dW[o][t] = sum_q dY[o][q] x[q + offset_t]` over the wide
//! positions of every image, vectorised over output channels.
//!
//! The output gradient is laid out wide and channels-last (`[q][o]`, zeros in the extra
//! columns), so one position's 32 channel gradients are two vector loads; each tap's input
//! value there is a broadcast. A register tile of 2 channel vectors x 9 (or 12) taps sums
//! over all positions: no horizontal sums, no unaligned vector loads. A thread's sums are
//! kept transposed (`[taps][c_out]`) over its images and transposed back once.

use super::{ConvGeometry, LANES, Plan, cpu_has_avx512};

/// Channel vectors per register tile (32 output channels).
const CHANNEL_VECTORS: usize = 2;
/// Taps per register tile when the tap count divides by 9 (every 3x3 convolution):
/// 2 x 9 = 18 accumulators.
const TAPS_3X3: usize = 9;
/// Taps per register tile otherwise (2 x 12 = 24 accumulators), the rest one by one.
const TAPS_OTHER: usize = 12;

/// Whether the weight gradient of `g` (which [`super::applies`] accepted) runs here:
/// whole vectors of output channels, on a CPU with AVX-512 (its only kernel).
pub(in crate::conv) fn applies(g: &ConvGeometry) -> bool {
    cpu_has_avx512() && super::applies(g) && g.c_out.is_multiple_of(LANES)
}

/// A weight gradient prepared once per call and accumulated image by image.
pub(in crate::conv) struct WeightGrad {
    plan: Plan,
}

impl WeightGrad {
    /// Prepares `g` (which [`applies`] accepted).
    pub(in crate::conv) fn new(g: &ConvGeometry) -> Self {
        Self { plan: Plan::new(g) }
    }

    /// Scratch one image needs: phase planes and the channels-last output gradient.
    pub(in crate::conv) fn scratch_len(&self, g: &ConvGeometry) -> usize {
        self.plan.scratch_len(g)
    }

    /// Floats of the transposed sums [`Self::image`] adds to (`[taps][c_out]`).
    pub(in crate::conv) fn sums_len(&self, g: &ConvGeometry) -> usize {
        g.c_out * self.plan.offsets.len()
    }

    /// The weight gradient `[c_out, c_in k k]` of the transposed sums.
    pub(in crate::conv) fn finish(&self, sums: &[f32]) -> Vec<f32> {
        let taps = self.plan.offsets.len();
        let c_out = sums.len() / taps;
        let mut dw = vec![0.0f32; sums.len()];
        for (t, row) in sums.chunks(c_out).enumerate() {
            for (o, v) in row.iter().enumerate() {
                dw[o * taps + t] = *v;
            }
        }
        dw
    }

    /// Adds one image's weight gradient to the transposed sums `sums` (see
    /// [`Self::finish`]) and its bias gradient to `db`, from the input `image`, the output
    /// gradient `dy` and, when the ReLU was fused, the rectified output `y` whose sign
    /// masks `dy`.
    #[allow(clippy::too_many_arguments)]
    pub(in crate::conv) fn image(
        &self,
        g: &ConvGeometry,
        image: &[f32],
        dy: &[f32],
        y: Option<&[f32]>,
        sums: &mut [f32],
        db: &mut [f32],
        scratch: &mut [f32],
    ) {
        let (planes, wide) = self.plan.prepare(g, image, scratch);
        // Checked by `applies`; the kernels run only here.
        assert!(cpu_has_avx512(), "direct conv kernel without AVX-512");
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU has AVX-512F (asserted just above).
        unsafe {
            avx512::widen(g, &self.plan, dy, y, wide);
            avx512::image(&self.plan, planes, wide, sums);
        }
        add_channel_sums(wide, db);
    }
}

/// Adds each channel's sum over the positions of the channels-last gradient `wide`
/// (`[positions][c_out]`) to `db`: the bias gradient.
fn add_channel_sums(wide: &[f32], db: &mut [f32]) {
    let mut sums = vec![0.0f32; db.len()];
    for row in wide.chunks(db.len()) {
        sums.iter_mut().zip(row).for_each(|(s, v)| *s += v);
    }
    db.iter_mut().zip(&sums).for_each(|(d, s)| *d += s);
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{CHANNEL_VECTORS, ConvGeometry, LANES, Plan, TAPS_3X3, TAPS_OTHER};
    use std::arch::x86_64::{
        _CMP_NLE_UQ, _mm512_add_ps, _mm512_cmp_ps_mask, _mm512_fmadd_ps, _mm512_i32gather_ps,
        _mm512_loadu_ps, _mm512_maskz_mov_ps, _mm512_mullo_epi32, _mm512_set1_epi32,
        _mm512_set1_ps, _mm512_setr_epi32, _mm512_setzero_ps, _mm512_storeu_ps,
    };

    /// The (masked) output gradient `[c_out, h_out, w_out]` into the channels-last wide
    /// layout `[wide_len][c_out]`, zeros in the extra columns: 16 channels of one position
    /// per gather (a transpose in plain loops took two thirds of the kernel's time).
    #[target_feature(enable = "avx512f")]
    pub(super) fn widen(
        g: &ConvGeometry,
        plan: &Plan,
        dy: &[f32],
        y: Option<&[f32]>,
        wide: &mut [f32],
    ) {
        let (h_out, w_out, cols, c_out) = (g.h_out(), g.w_out(), plan.plane_cols, g.c_out);
        let plane = h_out * w_out;
        // The gathers below read dy (and y) at `at + (16 group + lane) plane` only.
        assert!(dy.len() == c_out * plane && y.is_none_or(|y| y.len() == dy.len()));
        assert!(wide.len() == c_out * plan.wide_len && c_out.is_multiple_of(LANES));
        let stride = i32::try_from(plane).expect("gather offsets fit in i32");
        assert!(i32::try_from(LANES * plane).is_ok());
        let lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
        let offsets = _mm512_mullo_epi32(lanes, _mm512_set1_epi32(stride));
        let zero = _mm512_setzero_ps();
        for (q, dst) in wide.chunks_exact_mut(c_out).enumerate() {
            let (r, col) = (q / cols, q % cols);
            if col >= w_out {
                dst.fill(0.0);
                continue;
            }
            let at = r * w_out + col;
            for (group, dst) in dst.chunks_exact_mut(LANES).enumerate() {
                let base = group * LANES * plane + at;
                // SAFETY: base + 15 plane < c_out plane, the length of dy and y (asserted).
                let mut v = unsafe { _mm512_i32gather_ps::<4>(offsets, dy.as_ptr().add(base)) };
                if let Some(y) = y {
                    // SAFETY: as above.
                    let y = unsafe { _mm512_i32gather_ps::<4>(offsets, y.as_ptr().add(base)) };
                    // Keep where y > 0 or NaN, as `host::relu_backward`.
                    v = _mm512_maskz_mov_ps(_mm512_cmp_ps_mask::<_CMP_NLE_UQ>(y, zero), v);
                }
                // SAFETY: `dst` holds 16 floats.
                unsafe { _mm512_storeu_ps(dst.as_mut_ptr(), v) };
            }
        }
    }

    /// All tiles of one image: `planes` as `plan` lays them out, the channels-last output
    /// gradient `dy` (`[wide_len][c_out]`), added to the transposed sums (`[taps][c_out]`).
    #[target_feature(enable = "avx512f")]
    pub(super) fn image(plan: &Plan, planes: &[f32], dy: &[f32], sums: &mut [f32]) {
        let (len, taps) = (plan.wide_len, plan.offsets.len());
        let c_out = dy.len() / len;
        // Every read below `len` stays inside `planes` and `dy`, every sum inside `sums`:
        // the unchecked loads rely on these.
        assert!(plan.reads_fit(planes));
        assert!(dy.len() == c_out * len && sums.len() == c_out * taps);
        assert!(c_out.is_multiple_of(LANES));
        let block = CHANNEL_VECTORS * LANES;
        let mut o = 0;
        while o < c_out {
            let one = c_out - o < block;
            let mut t = 0;
            if taps.is_multiple_of(TAPS_3X3) {
                while t < taps {
                    if one {
                        tile::<1, TAPS_3X3>(plan, planes, dy, sums, o, t);
                    } else {
                        tile::<CHANNEL_VECTORS, TAPS_3X3>(plan, planes, dy, sums, o, t);
                    }
                    t += TAPS_3X3;
                }
            } else {
                while t + TAPS_OTHER <= taps {
                    if one {
                        tile::<1, TAPS_OTHER>(plan, planes, dy, sums, o, t);
                    } else {
                        tile::<CHANNEL_VECTORS, TAPS_OTHER>(plan, planes, dy, sums, o, t);
                    }
                    t += TAPS_OTHER;
                }
                while t < taps {
                    if one {
                        tile::<1, 1>(plan, planes, dy, sums, o, t);
                    } else {
                        tile::<CHANNEL_VECTORS, 1>(plan, planes, dy, sums, o, t);
                    }
                    t += 1;
                }
            }
            o += if one { LANES } else { block };
        }
    }

    /// Output channels `o..o + 16 V`, taps `t..t + T`, over all positions.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn tile<const V: usize, const T: usize>(
        plan: &Plan,
        planes: &[f32],
        dy: &[f32],
        sums: &mut [f32],
        o: usize,
        t: usize,
    ) {
        let len = plan.wide_len;
        let c_out = dy.len() / len;
        let offsets: [usize; T] = std::array::from_fn(|i| plan.offsets[t + i]);
        let (grad, input) = (dy.as_ptr(), planes.as_ptr());
        let mut acc = [[_mm512_setzero_ps(); V]; T];
        for q in 0..len {
            // SAFETY: q < len: row q of `dy` holds `c_out` floats, o + 16 V <= c_out, and
            // every tap's reads below `len` stay inside `planes` (asserted in `image`).
            let d: [_; V] = std::array::from_fn(|v| unsafe {
                _mm512_loadu_ps(grad.add(q * c_out + o + v * LANES))
            });
            for (row, offset) in acc.iter_mut().zip(&offsets) {
                let x = _mm512_set1_ps(unsafe { *input.add(offset + q) });
                for (a, d) in row.iter_mut().zip(&d) {
                    *a = _mm512_fmadd_ps(*d, x, *a);
                }
            }
        }
        for (i, row) in acc.iter().enumerate() {
            let at = (t + i) * c_out + o;
            let slot = &mut sums[at..at + V * LANES];
            for (v, a) in row.iter().enumerate() {
                // SAFETY: `slot` holds 16 V floats.
                unsafe {
                    let p = slot.as_mut_ptr().add(v * LANES);
                    _mm512_storeu_ps(p, _mm512_add_ps(_mm512_loadu_ps(p), *a));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{cases, close, for_each_product, values};
    use super::*;

    /// The weight and bias gradients from their definition, summed in f64.
    fn naive(g: &ConvGeometry, x: &[f32], dy: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let plane = g.h_out() * g.w_out();
        let mut dw = vec![0.0f64; g.c_out * g.c_in * g.kernel * g.kernel];
        for_each_product(g, |yi, xi, wi| {
            dw[wi] += f64::from(dy[yi]) * f64::from(x[xi])
        });
        let mut db = vec![0.0f64; g.c_out];
        for (i, d) in dy.iter().enumerate() {
            db[i / plane % g.c_out] += f64::from(*d);
        }
        let f = |v: Vec<f64>| v.into_iter().map(|v| v as f32).collect();
        (f(dw), f(db))
    }

    #[test]
    fn weight_grad_matches_the_definition() {
        if !cpu_has_avx512() {
            // Its only kernel is AVX-512's: here the dispatch must leave it to the GEMMs.
            for g in cases() {
                let g = ConvGeometry { c_out: 32, ..g };
                assert!(
                    !applies(&g),
                    "{g:?} dispatched to the AVX-512 weight gradient"
                );
            }
            eprintln!("no AVX-512 on this CPU: the direct weight gradient does not run here");
            return;
        }
        for g in cases() {
            // Whole vectors of output channels: 16 and 32 (one and two per tile).
            let g = ConvGeometry {
                c_out: if g.c_out > 8 { 32 } else { 16 },
                ..g
            };
            assert!(applies(&g), "{g:?}");
            let image_in = g.c_in * g.h_in * g.w_in;
            let image_out = g.c_out * g.h_out() * g.w_out();
            let x = values(g.batch * image_in, 4);
            // Small gradients keep the sums (up to 5x5x6 taps x 400 positions) within the
            // test's absolute tolerance.
            let dy: Vec<f32> = values(g.batch * image_out, 5)
                .iter()
                .map(|v| v / 64.0)
                .collect();
            let y = values(g.batch * image_out, 6);
            let masked: Vec<f32> = y
                .iter()
                .zip(&dy)
                .map(|(y, d)| if *y <= 0.0 { 0.0 } else { *d })
                .collect();
            let grad = WeightGrad::new(&g);
            let mut scratch = vec![f32::NAN; grad.scratch_len(&g)];
            for (relu, want) in [(None, &dy), (Some(&y), &masked)] {
                let (mut sums, mut db) = (vec![0.0; grad.sums_len(&g)], vec![0.0; g.c_out]);
                for n in 0..g.batch {
                    let (i, o) = (
                        n * image_in..(n + 1) * image_in,
                        n * image_out..(n + 1) * image_out,
                    );
                    let mask = relu.map(|y| &y[o.clone()]);
                    grad.image(&g, &x[i], &dy[o], mask, &mut sums, &mut db, &mut scratch);
                }
                let dw = grad.finish(&sums);
                let (want_w, want_b) = naive(&g, &x, want);
                let what = format!("{g:?} masked {}", relu.is_some());
                close(&dw, &want_w, &format!("{what} weight"));
                close(&db, &want_b, &format!("{what} bias"));
            }
        }
    }
}
