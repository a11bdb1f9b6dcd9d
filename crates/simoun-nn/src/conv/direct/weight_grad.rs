//! The direct weight gradient: `dW[o][t] = sum_q dY[o][q] x[q + offset_t]` over the wide
//! positions of every image, 4 output channels x 6 taps per register tile.
//!
//! The sums stay vectors (16 partial sums per weight, in memory between tiles) over all
//! of a thread's images and are reduced once at the end; positions run in chunks of 512
//! so that a tile's rows of the gradient and of its taps stay in L1.

use super::super::host;
use super::{ConvGeometry, LANES, Plan, cpu_has_avx512};

/// Output channels per register tile.
const CHANNELS: usize = 4;
/// Taps per register tile (4 x 6 = 24 accumulators; the 4 gradient vectors and one input
/// vector take 5 of the remaining registers).
const TAPS: usize = 6;
/// Positions per chunk: a tile's 4 gradient rows and 6 tap windows of 512 floats (about
/// 12 KB) stay in L1 while it runs.
const CHUNK: usize = 512;

/// A weight gradient prepared once per call and accumulated image by image.
pub(in crate::conv) struct WeightGrad {
    plan: Plan,
}

impl WeightGrad {
    /// Prepares `g` (which [`super::applies`] accepted).
    pub(in crate::conv) fn new(g: &ConvGeometry) -> Self {
        Self { plan: Plan::new(g) }
    }

    /// Scratch one image needs: phase planes and the wide output gradient.
    pub(in crate::conv) fn scratch_len(&self, g: &ConvGeometry) -> usize {
        self.plan.phase_len(g) + g.c_out * self.plan.wide_len
    }

    /// Floats of the vector sums [`Self::image`] adds to: 16 per weight.
    pub(in crate::conv) fn sums_len(&self, g: &ConvGeometry) -> usize {
        g.c_out * self.plan.offsets.len() * LANES
    }

    /// The weight gradient `[c_out, c_in k k]` of the vector sums.
    pub(in crate::conv) fn finish(&self, sums: &[f32]) -> Vec<f32> {
        sums.chunks(LANES).map(|v| v.iter().sum()).collect()
    }

    /// Adds one image's weight gradient to the vector sums `sums` (see [`Self::finish`])
    /// and its bias gradient to `db`, from the input `image`, the output gradient `dy`
    /// and, when the ReLU was fused, the rectified output `y` whose sign masks `dy`.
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
        let (phases, wide) = scratch.split_at_mut(self.plan.phase_len(g));
        let planes = self.plan.planes(g, image, phases);
        let wide = &mut wide[..g.c_out * self.plan.wide_len];
        self.widen(g, dy, y, wide, db);
        // Checked by `super::applies`; the kernel runs only here.
        assert!(cpu_has_avx512(), "direct conv kernel without AVX-512");
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU has AVX-512F (asserted just above).
        unsafe {
            avx512::image(&self.plan, planes, wide, sums);
        }
    }

    /// Lays the (masked) output gradient out wide, zeros in the extra columns, and adds
    /// each channel's sum to `db`.
    fn widen(
        &self,
        g: &ConvGeometry,
        dy: &[f32],
        y: Option<&[f32]>,
        wide: &mut [f32],
        db: &mut [f32],
    ) {
        let (h_out, w_out, cols) = (g.h_out(), g.w_out(), self.plan.plane_cols);
        wide.fill(0.0);
        for (o, (channel, sum)) in wide.chunks_mut(self.plan.wide_len).zip(db).enumerate() {
            let mut total = 0.0f32;
            for r in 0..h_out {
                let at = (o * h_out + r) * w_out;
                let dst = &mut channel[r * cols..][..w_out];
                let src = &dy[at..at + w_out];
                match y {
                    Some(y) => {
                        for ((d, g), y) in dst.iter_mut().zip(src).zip(&y[at..at + w_out]) {
                            *d = host::relu_backward(*y, *g);
                        }
                    }
                    None => dst.copy_from_slice(src),
                }
                total += host::sum(dst);
            }
            *sum += total;
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{CHANNELS, CHUNK, LANES, Plan, TAPS};
    use std::arch::x86_64::{
        __m512, __mmask16, _mm512_add_ps, _mm512_fmadd_ps, _mm512_loadu_ps, _mm512_maskz_loadu_ps,
        _mm512_setzero_ps, _mm512_storeu_ps,
    };

    /// All tiles of one image: `planes` as `plan` lays them out, the wide output gradient
    /// `dy` (`[c_out, wide_len]`), added to the vector sums `sums` (`[c_out, taps, 16]`).
    #[target_feature(enable = "avx512f")]
    pub(super) fn image(plan: &Plan, planes: &[f32], dy: &[f32], sums: &mut [f32]) {
        let (len, taps) = (plan.wide_len, plan.offsets.len());
        let c_out = dy.len() / len;
        // Every read below `len` stays inside `planes` and `dy`, every sum inside `sums`:
        // the unchecked vector loads and stores rely on these.
        assert!(plan.reads_fit(planes));
        assert!(dy.len() == c_out * len && sums.len() == c_out * taps * LANES);
        assert!(c_out.is_multiple_of(CHANNELS));
        for start in (0..len).step_by(CHUNK) {
            let positions = start..(start + CHUNK).min(len);
            for o in (0..c_out).step_by(CHANNELS) {
                let mut t = 0;
                while t + TAPS <= taps {
                    tile::<TAPS>(plan, planes, dy, sums, o, t, positions.clone());
                    t += TAPS;
                }
                while t < taps {
                    tile::<1>(plan, planes, dy, sums, o, t, positions.clone());
                    t += 1;
                }
            }
        }
    }

    /// Output channels `o..o + 4`, taps `t..t + T`, over `positions`.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn tile<const T: usize>(
        plan: &Plan,
        planes: &[f32],
        dy: &[f32],
        sums: &mut [f32],
        o: usize,
        t: usize,
        positions: std::ops::Range<usize>,
    ) {
        let (len, taps) = (plan.wide_len, plan.offsets.len());
        let offsets: [usize; T] = std::array::from_fn(|i| plan.offsets[t + i]);
        let (grad, input) = (dy.as_ptr(), planes.as_ptr());
        let sum_at = |c: usize, i: usize| ((o + c) * taps + t + i) * LANES;
        let mut acc = [[_mm512_setzero_ps(); T]; CHANNELS];
        let mut q = positions.start;
        while q + LANES <= positions.end {
            // SAFETY: q + 16 <= len; channel rows of `dy` are `len` long and every tap's
            // reads below `len` stay inside `planes` (asserted in `image`).
            let d: [_; CHANNELS] =
                std::array::from_fn(|c| unsafe { _mm512_loadu_ps(grad.add((o + c) * len + q)) });
            for (i, offset) in offsets.iter().enumerate() {
                let x = unsafe { _mm512_loadu_ps(input.add(offset + q)) };
                for (row, d) in acc.iter_mut().zip(&d) {
                    row[i] = _mm512_fmadd_ps(*d, x, row[i]);
                }
            }
            q += LANES;
        }
        if q < positions.end {
            // The last, partial vector: masked loads read (and fault) nothing past `len`.
            let mask: __mmask16 = (1u16 << (positions.end - q)) - 1;
            // SAFETY: as above, for the lanes the mask keeps.
            let d: [_; CHANNELS] = std::array::from_fn(|c| unsafe {
                _mm512_maskz_loadu_ps(mask, grad.add((o + c) * len + q))
            });
            for (i, offset) in offsets.iter().enumerate() {
                let x = unsafe { _mm512_maskz_loadu_ps(mask, input.add(offset + q)) };
                for (row, d) in acc.iter_mut().zip(&d) {
                    row[i] = _mm512_fmadd_ps(*d, x, row[i]);
                }
            }
        }
        for (c, row) in acc.iter().enumerate() {
            for (i, a) in row.iter().enumerate() {
                let at = sum_at(c, i);
                let slot = &mut sums[at..at + LANES];
                // SAFETY: `slot` holds 16 floats.
                unsafe {
                    let total: __m512 = _mm512_add_ps(_mm512_loadu_ps(slot.as_ptr()), *a);
                    _mm512_storeu_ps(slot.as_mut_ptr(), total);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{cases, close, values};
    use super::*;

    /// The weight and bias gradients from their definition, summed in f64.
    fn naive(g: &ConvGeometry, x: &[f32], dy: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let (h_out, w_out, k, s) = (g.h_out(), g.w_out(), g.kernel, g.stride);
        let mut dw = vec![0.0f64; g.c_out * g.c_in * k * k];
        let mut db = vec![0.0f64; g.c_out];
        for n in 0..g.batch {
            for o in 0..g.c_out {
                for oy in 0..h_out {
                    for ox in 0..w_out {
                        let d = f64::from(dy[((n * g.c_out + o) * h_out + oy) * w_out + ox]);
                        db[o] += d;
                        for c in 0..g.c_in {
                            for i in 0..k {
                                for j in 0..k {
                                    let xi = ((n * g.c_in + c) * g.h_in + oy * s + i) * g.w_in
                                        + ox * s
                                        + j;
                                    dw[((o * g.c_in + c) * k + i) * k + j] += d * f64::from(x[xi]);
                                }
                            }
                        }
                    }
                }
            }
        }
        let f = |v: Vec<f64>| v.into_iter().map(|v| v as f32).collect();
        (f(dw), f(db))
    }

    #[test]
    fn weight_grad_matches_the_definition() {
        if !cpu_has_avx512() {
            eprintln!("no AVX-512 on this CPU: the direct kernels do not run here");
            return;
        }
        for g in cases() {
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
