//! Direct convolution kernels for x86-64 CPUs: the forward pass, the input gradient and
//! the weight gradient of unpadded convolutions, with no im2col and no GEMM packing. The
//! forward kernel (and the input gradient through it) has AVX-512 and AVX2+FMA variants,
//! the weight gradient an AVX-512 one; what a CPU lacks runs the GEMM paths of
//! [`super::host`].
//!
//! All work on the "wide" layout of [`super::shifted`]: output position
//! `q = row * width + col` runs over rows as long as the input planes, so every kernel
//! tap `(c, i, j)` reads its input at `q + offset`, one contiguous vector load per 16
//! positions. A stride `s > 1` first splits each input plane into `s x s` phase planes
//! (space-to-depth): tap `(i, j)` then reads phase `(i % s, j % s)` at row `i / s`,
//! column `j / s`, again a plain offset ([`Plan`]). This removes the first layer's
//! stride-2 im2col, the slowest part of the GEMM path (50-60 GFLOP/s).
//!
//! - [`forward`]: a register tile of 48 positions x 8 output channels sums all `c_in k k`
//!   taps and is stored once, bias added and rectified.
//! - [`input_grad`] (stride 1): the forward kernel on the output gradient padded by
//!   `k - 1`, with the flipped, transposed kernel; 16% more products than the GEMM
//!   path's `W^T dY` (the padding), but no col2im and no column matrix.
//! - [`weight_grad`]: the output gradient laid out wide and channels-last; a register
//!   tile of 32 output channels x 9 taps sums `dY x` over the positions, each input value
//!   a broadcast.
//!
//! Outputs are written once, never zeroed first (`host_tensor::written_in_chunks`).

mod forward;
mod input_grad;
mod weight_grad;

pub(super) use forward::Forward;
pub(super) use input_grad::InputGrad;
pub(super) use weight_grad::{WeightGrad, applies as weight_grad_applies};

use super::host::ConvGeometry;
use std::mem::MaybeUninit;

/// Lanes of one AVX-512 vector of `f32`.
const LANES: usize = 16;
/// Output channels per register tile of the forward pass (and so of the input gradient,
/// whose output channels are the forward's input channels).
const OC_TILE: usize = 8;

/// Whether this CPU can run the direct kernels: the forward pass (and so the stride-1
/// input gradient) with AVX-512 or AVX2 and FMA, the weight gradient with AVX-512.
pub fn direct_kernels_available() -> bool {
    matches!(Simd::detected(), Simd::Avx512 | Simd::Avx2)
}

use crate::cpu::{Simd, has_avx512 as cpu_has_avx512};

/// Whether the direct forward kernel beats the GEMM paths for a convolution of `stride`
/// on this CPU: with AVX-512 always; with AVX2 only for strides above 1, where the GEMM
/// path pays for an im2col (`examples/conv_layers.rs` on a 2-core AVX2 machine at batch
/// 32: the encoder's stride-2 layers 14-20% faster direct, its stride-1 layers 10%
/// slower, forward and input gradient, than the shifted GEMMs).
fn direct_wins(stride: usize) -> bool {
    match Simd::detected() {
        Simd::Avx512 => true,
        Simd::Avx2 => stride > 1,
        Simd::Baseline => false,
    }
}

/// Whether the forward pass of `g` runs here (the weight gradient asks this too, and
/// whole vectors of output channels, [`weight_grad_applies`]).
pub(super) fn applies(g: &ConvGeometry) -> bool {
    g.direct && direct_wins(g.stride) && shape_fits(g)
}

/// Whether the input gradient of `g` runs here (stride 1: as the forward pass of its
/// transpose, a stride-1 convolution).
pub(super) fn input_grad_applies(g: &ConvGeometry) -> bool {
    g.stride == 1
        && g.padding == 0
        && g.direct
        && direct_wins(1)
        && shape_fits(&input_grad::transposed(g))
}

/// Unpadded, whole tiles of output channels, and at least one vector of positions.
fn shape_fits(g: &ConvGeometry) -> bool {
    g.padding == 0
        && g.stride >= 1
        && g.c_out > 0
        && g.c_out.is_multiple_of(OC_TILE)
        && g.h_out() >= 1
        && Plan::new(g).wide_len >= LANES
}

/// Where one image's taps read: the phase planes and the wide output's shape.
#[derive(Debug)]
struct Plan {
    /// Stride (phases per side).
    stride: usize,
    /// Rows and columns of one phase plane (the input plane itself at stride 1).
    plane_rows: usize,
    plane_cols: usize,
    /// Positions per output channel in the wide layout: `h_out` rows of `plane_cols`,
    /// the last cut at `w_out`, so the furthest tap stays inside its plane.
    wide_len: usize,
    /// Per tap `(c, i, j)`, in weight order: where its reads start in one image's planes.
    offsets: Vec<usize>,
}

impl Plan {
    fn new(g: &ConvGeometry) -> Self {
        let (s, k) = (g.stride, g.kernel);
        let (plane_rows, plane_cols) = (g.h_in.div_ceil(s), g.w_in.div_ceil(s));
        let plane_len = plane_rows * plane_cols;
        let mut offsets = Vec::with_capacity(g.c_in * k * k);
        for c in 0..g.c_in {
            for i in 0..k {
                for j in 0..k {
                    let phase = (c * s + i % s) * s + j % s;
                    offsets.push(phase * plane_len + (i / s) * plane_cols + j / s);
                }
            }
        }
        Self {
            stride: s,
            plane_rows,
            plane_cols,
            wide_len: (g.h_out().max(1) - 1) * plane_cols + g.w_out(),
            offsets,
        }
    }

    /// Floats of one image's phase planes (0 at stride 1: the image is read in place).
    fn phase_len(&self, g: &ConvGeometry) -> usize {
        if self.stride == 1 {
            0
        } else {
            g.c_in * self.stride * self.stride * self.plane_rows * self.plane_cols
        }
    }

    /// Splits one image `[c_in, h_in, w_in]` into its phase planes, zeros past the edges.
    fn split_phases(&self, g: &ConvGeometry, image: &[f32], phases: &mut [f32]) {
        let (s, rows, cols) = (self.stride, self.plane_rows, self.plane_cols);
        for (index, plane) in phases.chunks_mut(rows * cols).enumerate() {
            let (c, a, b) = (index / (s * s), index / s % s, index % s);
            let channel = &image[c * g.h_in * g.w_in..][..g.h_in * g.w_in];
            for (r, dst) in plane.chunks_mut(cols).enumerate() {
                let y = r * s + a;
                if y >= g.h_in {
                    dst.fill(0.0);
                    continue;
                }
                let src = &channel[y * g.w_in + b..(y + 1) * g.w_in];
                let inside = src.len().div_ceil(s);
                if s == 2 {
                    // Pairs, so the deinterleave vectorises (the encoder's first layer).
                    let (pairs, last) = src.as_chunks::<2>();
                    for (d, pair) in dst.iter_mut().zip(pairs) {
                        *d = pair[0];
                    }
                    if let Some(v) = last.first() {
                        dst[pairs.len()] = *v;
                    }
                } else {
                    for (d, v) in dst[..inside].iter_mut().zip(src.iter().step_by(s)) {
                        *d = *v;
                    }
                }
                dst[inside..].fill(0.0);
            }
        }
    }

    /// Scratch one image needs: its phase planes, then a wide buffer of `c_out` channels
    /// (the wide output, or the weight gradient's channels-last output gradient).
    fn scratch_len(&self, g: &ConvGeometry) -> usize {
        self.phase_len(g) + g.c_out * self.wide_len
    }

    /// Splits `scratch` (of [`Self::scratch_len`] floats) for one image: the planes the
    /// taps read (the image itself at stride 1, else its phase planes, written here) and
    /// the wide buffer.
    fn prepare<'a>(
        &self,
        g: &ConvGeometry,
        image: &'a [f32],
        scratch: &'a mut [f32],
    ) -> (&'a [f32], &'a mut [f32]) {
        let (phases, wide) = scratch.split_at_mut(self.phase_len(g));
        let wide = &mut wide[..g.c_out * self.wide_len];
        if self.stride == 1 {
            (image, wide)
        } else {
            self.split_phases(g, image, phases);
            (phases, wide)
        }
    }

    /// Whether every tap's reads at positions below `wide_len` stay inside `planes`:
    /// what the kernels' unchecked vector loads rely on.
    fn reads_fit(&self, planes: &[f32]) -> bool {
        let furthest = self.offsets.iter().copied().max().unwrap_or(0);
        self.wide_len >= LANES && furthest + self.wide_len <= planes.len()
    }

    /// Copies the wide output `[c_out, wide_len]` into `[c_out, h_out, w_out]`, writing
    /// every element of `out`.
    fn compact(&self, g: &ConvGeometry, wide: &[f32], out: &mut [MaybeUninit<f32>]) {
        let (h_out, w_out) = (g.h_out(), g.w_out());
        assert_eq!(out.len(), g.c_out * h_out * w_out, "one image's output");
        for (dst, src) in out
            .chunks_mut(h_out * w_out)
            .zip(wide.chunks(self.wide_len))
        {
            for (dst, src) in dst.chunks_mut(w_out).zip(src.chunks(self.plane_cols)) {
                for (d, s) in dst.iter_mut().zip(&src[..w_out]) {
                    d.write(*s);
                }
            }
        }
    }
}

/// Shapes and values shared by the kernels' tests.
#[cfg(test)]
mod fixtures {
    use super::ConvGeometry;

    /// Deterministic values in `[-1, 1)`.
    pub fn values(len: usize, seed: u32) -> Vec<f32> {
        (0..len)
            .map(|i| (((i as u32).wrapping_mul(2654435761) ^ seed) % 1000) as f32 / 500.0 - 1.0)
            .collect()
    }

    /// Two images of `c_in x size`, unpadded.
    pub fn geometry(
        c_in: usize,
        size: (usize, usize),
        c_out: usize,
        kernel: usize,
        stride: usize,
    ) -> ConvGeometry {
        ConvGeometry {
            batch: 2,
            c_in,
            h_in: size.0,
            w_in: size.1,
            c_out,
            kernel,
            stride,
            padding: 0,
            direct: true,
        }
    }

    /// Strides 1 to 3, 1x1 to 5x5 kernels, odd sizes, several tiles of channels and of
    /// taps (with a tail), wide outputs of a few full tiles plus a tail, and one of just
    /// over one vector.
    pub fn cases() -> Vec<ConvGeometry> {
        vec![
            geometry(3, (21, 21), 8, 3, 2),
            geometry(6, (20, 23), 16, 3, 2),
            geometry(5, (19, 17), 8, 5, 3),
            geometry(4, (12, 11), 24, 3, 1),
            geometry(2, (9, 13), 8, 1, 1),
            geometry(3, (14, 14), 8, 5, 1),
            geometry(2, (4, 18), 8, 3, 1),
        ]
    }

    /// Calls `f(y_index, x_index, w_index)` for every product `x * w` that the
    /// definition of the (unpadded) convolution adds into output element `y_index`.
    pub fn for_each_product(g: &ConvGeometry, mut f: impl FnMut(usize, usize, usize)) {
        let (h_out, w_out, k, s) = (g.h_out(), g.w_out(), g.kernel, g.stride);
        for n in 0..g.batch {
            for o in 0..g.c_out {
                for oy in 0..h_out {
                    for ox in 0..w_out {
                        let yi = ((n * g.c_out + o) * h_out + oy) * w_out + ox;
                        for c in 0..g.c_in {
                            for i in 0..k {
                                for j in 0..k {
                                    let xi = ((n * g.c_in + c) * g.h_in + oy * s + i) * g.w_in
                                        + ox * s
                                        + j;
                                    f(yi, xi, ((o * g.c_in + c) * k + i) * k + j);
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    /// The convolution from its definition (unpadded), summed in f64.
    pub fn naive(g: &ConvGeometry, x: &[f32], w: &[f32], b: &[f32]) -> Vec<f32> {
        let plane = g.h_out() * g.w_out();
        let mut y: Vec<f64> = (0..g.batch * g.c_out * plane)
            .map(|i| f64::from(b[i / plane % g.c_out]))
            .collect();
        for_each_product(g, |yi, xi, wi| y[yi] += f64::from(x[xi]) * f64::from(w[wi]));
        y.into_iter().map(|v| v as f32).collect()
    }

    /// Element-wise closeness, with the first mismatch named.
    pub fn close(got: &[f32], want: &[f32], what: &str) {
        assert_eq!(got.len(), want.len(), "{what}: length");
        for (i, (a, e)) in got.iter().zip(want).enumerate() {
            assert!((a - e).abs() < 1e-4, "{what} [{i}]: {a} vs {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::geometry;
    use super::*;

    #[test]
    fn shapes_outside_the_kernels_are_refused() {
        let padded = ConvGeometry {
            padding: 1,
            ..geometry(3, (9, 9), 8, 3, 1)
        };
        assert!(!shape_fits(&padded));
        assert!(
            !shape_fits(&geometry(3, (9, 9), 12, 3, 1)),
            "12 channels: no whole tiles"
        );
        assert!(
            !shape_fits(&geometry(3, (4, 4), 8, 3, 1)),
            "6 wide positions"
        );
        assert!(shape_fits(&geometry(3, (9, 9), 32, 3, 1)));
        assert!(shape_fits(&geometry(9, (84, 84), 32, 3, 2)));
    }

    /// The dispatch follows the measurement: every direct pass with AVX-512, only the
    /// strided forward with AVX2 alone, none without either.
    #[test]
    fn the_direct_kernels_run_where_they_win() {
        let (strided, unit) = (
            geometry(9, (84, 84), 32, 3, 2),
            geometry(32, (41, 41), 32, 3, 1),
        );
        let level = Simd::detected();
        eprintln!("vector level here: {level:?}");
        assert_eq!(applies(&strided), level != Simd::Baseline);
        assert_eq!(applies(&unit), level == Simd::Avx512);
        assert_eq!(input_grad_applies(&unit), level == Simd::Avx512);
        let gemms_only = ConvGeometry {
            direct: false,
            ..strided
        };
        assert!(!applies(&gemms_only), "`direct_kernels = false` is obeyed");
    }

    /// Phase planes hold every `s`-th pixel from their offset, zeros past the edge.
    #[test]
    fn phase_planes_split_the_image() {
        let g = geometry(2, (5, 4), 8, 3, 2);
        let plan = Plan::new(&g);
        let image: Vec<f32> = (0..2 * 5 * 4).map(|v| v as f32 + 1.0).collect();
        let mut phases = vec![f32::NAN; plan.phase_len(&g)];
        plan.split_phases(&g, &image, &mut phases);
        let (rows, cols) = (plan.plane_rows, plan.plane_cols);
        assert_eq!((rows, cols), (3, 2));
        for c in 0..2 {
            for a in 0..2 {
                for b in 0..2 {
                    let plane = &phases[((c * 2 + a) * 2 + b) * rows * cols..][..rows * cols];
                    for r in 0..rows {
                        for col in 0..cols {
                            let (y, x) = (2 * r + a, 2 * col + b);
                            let want = if y < 5 {
                                image[(c * 5 + y) * 4 + x]
                            } else {
                                0.0
                            };
                            assert_eq!(plane[r * cols + col], want, "c{c} phase ({a},{b})");
                        }
                    }
                }
            }
        }
    }
}
