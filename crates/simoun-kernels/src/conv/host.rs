//! The convolution on raw `f32` buffers, images in parallel: im2col + a GEMM, except the
//! forward pass of stride-1 unpadded ones, shifted GEMMs on the image (`conv::shifted`).
//!
//! Layout is NCHW for activations and `[out, in, k, k]` for weights. One image's columns
//! are `[in * k * k, h_out * w_out]`, row-major, so the forward pass is `W [out, in k k] x
//! cols`, the weight gradient is `dY x cols^T` summed over images, and the input gradient
//! scatters `W^T x dY` back. A fused ReLU's backward masks the output gradient per image.

use super::{direct, shifted};
use crate::host_gemm::{Parallelism, matmul, matmul_strided};
use crate::host_tensor::{written_in_chunks, zeros};
use rayon::prelude::*;
use std::ops::Range;

/// Bytes of one block of the column matrix (see [`ConvGeometry::block_rows`]); tiny in
/// the unit tests, so that their small images span several blocks too.
const COLUMN_BLOCK_BYTES: usize = if cfg!(test) { 4096 } else { 512 * 1024 };

/// Shapes of one valid (unpadded) square-kernel convolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvGeometry {
    /// Images in the batch.
    pub batch: usize,
    /// Input channels.
    pub c_in: usize,
    /// Input height.
    pub h_in: usize,
    /// Input width.
    pub w_in: usize,
    /// Output channels.
    pub c_out: usize,
    /// Kernel height and width.
    pub kernel: usize,
    /// Stride in both directions.
    pub stride: usize,
    /// Zeros added on every side of the input.
    pub padding: usize,
    /// Whether the direct kernels may run (they also need AVX-512, or AVX2 for a strided
    /// forward, and a fitting shape);
    /// off, the GEMM paths run: the choice a [`super::ConvChoice`] carries.
    pub direct: bool,
}

impl ConvGeometry {
    /// Output height.
    pub fn h_out(&self) -> usize {
        (self.h_in + 2 * self.padding - self.kernel) / self.stride + 1
    }

    /// Output width.
    pub fn w_out(&self) -> usize {
        (self.w_in + 2 * self.padding - self.kernel) / self.stride + 1
    }

    /// Rows of the column matrix: `c_in * k * k`.
    fn patch(&self) -> usize {
        self.c_in * self.kernel * self.kernel
    }

    /// Output positions per image.
    fn positions(&self) -> usize {
        self.h_out() * self.w_out()
    }

    fn image_in(&self) -> usize {
        self.c_in * self.h_in * self.w_in
    }

    fn image_out(&self) -> usize {
        self.c_out * self.positions()
    }

    /// Whether the column matrix is the image itself (1x1 kernel, stride 1, no padding).
    fn is_pointwise(&self) -> bool {
        self.kernel == 1 && self.stride == 1 && self.padding == 0
    }

    /// Output rows per block of columns: the column matrix of a whole image (1.9 MB for
    /// the encoder's 32-channel layers) does not stay in L2 next to the GEMM's packed copy
    /// of it, so im2col, GEMM and col2im run block by block: 512 KB blocks measured best
    /// of 64 KB to whole images with the `conv_layers` example (weight gradient -13%).
    /// A pointwise conv has one block of all rows: the image is its own column matrix.
    fn block_rows(&self) -> usize {
        if self.is_pointwise() {
            return self.h_out().max(1);
        }
        let row_bytes = self.patch() * self.w_out() * std::mem::size_of::<f32>();
        (COLUMN_BLOCK_BYTES / row_bytes.max(1)).clamp(1, self.h_out().max(1))
    }

    /// The blocks of output rows, in order.
    fn row_blocks(&self) -> impl Iterator<Item = Range<usize>> + use<> {
        let (h_out, step) = (self.h_out(), self.block_rows());
        (0..h_out)
            .step_by(step)
            .map(move |y| y..(y + step).min(h_out))
    }

    /// A per-thread buffer for one block of columns (empty when the image is its own).
    fn column_buffer(&self) -> Vec<f32> {
        let len = if self.is_pointwise() {
            0
        } else {
            self.patch() * self.block_rows() * self.w_out()
        };
        vec![0.0f32; len]
    }

    /// Image `index`'s part of a batch-sized output-shaped buffer.
    fn output_of<'a>(&self, all: &'a [f32], index: usize) -> &'a [f32] {
        &all[index * self.image_out()..][..self.image_out()]
    }
}

/// The fused ReLU: a select, not a branch, so loops over it vectorise, and NaN stays NaN
/// as in burn's relu.
pub(super) fn relu(v: f32) -> f32 {
    if v < 0.0 { 0.0 } else { v }
}

/// The fused ReLU's backward for one element: the gradient `g` where the rectified output
/// `y` is positive (or NaN), else 0. A bit mask, not a select: the select compiled to a
/// branch per element, a fifth of a weight gradient's time.
pub(super) fn relu_backward(y: f32, g: f32) -> f32 {
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN keeps the gradient, as in burn
    let keep = u32::from(!(y <= 0.0)).wrapping_neg();
    f32::from_bits(g.to_bits() & keep)
}

/// The output gradient through a fused ReLU: `dy` itself without one, else `dy` masked
/// by the sign of the rectified output `y`, written to `buffer`.
fn rectified_grad<'a>(dy: &'a [f32], y: Option<&[f32]>, buffer: &'a mut Vec<f32>) -> &'a [f32] {
    match y {
        None => dy,
        Some(y) => {
            buffer.clear();
            buffer.extend(y.iter().zip(dy).map(|(y, g)| relu_backward(*y, *g)));
            buffer
        }
    }
}

/// The column matrix `[patch, rows * w_out]` of one image's output rows `rows`: the image
/// itself for a pointwise conv (whose only block is the whole image), else `buffer`
/// filled by [`im2col`].
fn columns<'a>(
    g: &ConvGeometry,
    image: &'a [f32],
    rows: Range<usize>,
    buffer: &'a mut [f32],
) -> &'a [f32] {
    if g.is_pointwise() {
        image
    } else {
        let len = g.patch() * rows.len() * g.w_out();
        im2col(g, image, rows, &mut buffer[..len]);
        &buffer[..len]
    }
}

/// The output positions `o` (of `out`) whose input `o * stride + offset - padding` lies
/// inside `0..len`, as `lo..hi`; the others read the zero padding.
fn inside(out: usize, stride: usize, offset: usize, padding: usize, len: usize) -> (usize, usize) {
    let lo = padding.saturating_sub(offset).div_ceil(stride);
    let hi = (len + padding)
        .saturating_sub(offset)
        .div_ceil(stride)
        .min(out);
    (lo.min(hi), hi)
}

/// Fills `cols` (`[patch, rows * w_out]`) with the patches of one image's output rows
/// `rows`, zeros where a patch reaches into the padding.
fn im2col(g: &ConvGeometry, image: &[f32], rows: Range<usize>, cols: &mut [f32]) {
    let (k, s, p, h_out, w_out) = (g.kernel, g.stride, g.padding, g.h_out(), g.w_out());
    let n = rows.len() * w_out;
    for c in 0..g.c_in {
        let plane = &image[c * g.h_in * g.w_in..(c + 1) * g.h_in * g.w_in];
        for i in 0..k {
            let (y_lo, y_hi) = inside(h_out, s, i, p, g.h_in);
            for j in 0..k {
                let (x_lo, x_hi) = inside(w_out, s, j, p, g.w_in);
                let row = &mut cols[((c * k + i) * k + j) * n..][..n];
                for oy in rows.clone() {
                    let dst = &mut row[(oy - rows.start) * w_out..][..w_out];
                    if !(y_lo..y_hi).contains(&oy) {
                        dst.fill(0.0);
                        continue;
                    }
                    let src = &plane[(oy * s + i - p) * g.w_in..][..g.w_in];
                    let x0 = x_lo * s + j - p;
                    dst[..x_lo].fill(0.0);
                    dst[x_hi..].fill(0.0);
                    let dst = &mut dst[x_lo..x_hi];
                    if s == 1 {
                        dst.copy_from_slice(&src[x0..x0 + dst.len()]);
                    } else {
                        for (t, d) in dst.iter_mut().enumerate() {
                            *d = src[x0 + t * s];
                        }
                    }
                }
            }
        }
    }
}

/// Adds the columns `cols` (`[patch, rows * w_out]`) of output rows `rows` back onto the
/// image they came from (what fell on the padding is dropped).
fn col2im_add(g: &ConvGeometry, cols: &[f32], rows: Range<usize>, image: &mut [f32]) {
    let (k, s, p, h_out, w_out) = (g.kernel, g.stride, g.padding, g.h_out(), g.w_out());
    let n = rows.len() * w_out;
    for c in 0..g.c_in {
        let plane = &mut image[c * g.h_in * g.w_in..(c + 1) * g.h_in * g.w_in];
        for i in 0..k {
            let (y_lo, y_hi) = inside(h_out, s, i, p, g.h_in);
            for j in 0..k {
                let (x_lo, x_hi) = inside(w_out, s, j, p, g.w_in);
                let row = &cols[((c * k + i) * k + j) * n..][..n];
                for oy in y_lo.max(rows.start)..y_hi.min(rows.end) {
                    let dst = &mut plane[(oy * s + i - p) * g.w_in..][..g.w_in];
                    let at = (oy - rows.start) * w_out;
                    let src = &row[at + x_lo..at + x_hi];
                    let x0 = x_lo * s + j - p;
                    if s == 1 {
                        for (d, v) in dst[x0..x0 + src.len()].iter_mut().zip(src) {
                            *d += v;
                        }
                    } else {
                        for (t, v) in src.iter().enumerate() {
                            dst[x0 + t * s] += v;
                        }
                    }
                }
            }
        }
    }
}

/// The convolution `y = conv(x, weight) + bias`, `[batch, c_out, h_out, w_out]`, then
/// `max(y, 0)` when `relu` (fused: the activation is applied while the image is in cache).
pub fn forward(g: &ConvGeometry, x: &[f32], weight: &[f32], bias: &[f32], relu: bool) -> Vec<f32> {
    if direct::applies(g) {
        let direct = direct::Forward::new(g, weight);
        let images: Vec<&[f32]> = x.chunks(g.image_in()).collect();
        // SAFETY: `Forward::image` writes every element of its image's output.
        return unsafe {
            written_in_chunks(
                g.batch * g.image_out(),
                g.image_out(),
                || vec![0.0f32; direct.scratch_len(g)],
                |scratch, index, out| direct.image(g, images[index], bias, relu, out, scratch),
            )
        };
    }
    let mut y = zeros(g.batch * g.image_out());
    let shifted_gemms = shifted::applies(g);
    y.par_chunks_mut(g.image_out())
        .zip(x.par_chunks(g.image_in()))
        .for_each_init(
            || {
                if shifted_gemms {
                    vec![0.0f32; shifted::scratch_len(g)]
                } else {
                    g.column_buffer()
                }
            },
            |scratch, (out, image)| {
                if shifted_gemms {
                    shifted::forward_image(g, image, weight, bias, relu, out, scratch);
                } else {
                    im2col_forward_image(g, image, weight, bias, relu, out, scratch);
                }
            },
        );
    y
}

/// One image's output by im2col + GEMM (see [`forward`]).
fn im2col_forward_image(
    g: &ConvGeometry,
    image: &[f32],
    weight: &[f32],
    bias: &[f32],
    relu: bool,
    out: &mut [f32],
    buffer: &mut [f32],
) {
    let (patch, n) = (g.patch(), g.positions());
    for (o, row) in out.chunks_mut(n).enumerate() {
        row.fill(bias[o]);
    }
    for rows in g.row_blocks() {
        let start = rows.start * g.w_out();
        let cols = columns(g, image, rows.clone(), buffer);
        matmul_strided(
            (g.c_out, rows.len() * g.w_out(), patch),
            &mut out[start..],
            (n, 1),
            true,
            weight,
            (patch, 1),
            cols,
            (rows.len() * g.w_out(), 1),
            Parallelism::None,
        );
    }
    if relu {
        for v in out.iter_mut() {
            *v = self::relu(*v);
        }
    }
}

/// The gradient of the loss with respect to `x`, given the output gradient `dy` (and,
/// when the ReLU was fused, the rectified output `relu_output`, whose sign masks `dy`).
pub fn input_grad(
    g: &ConvGeometry,
    weight: &[f32],
    dy: &[f32],
    relu_output: Option<&[f32]>,
) -> Vec<f32> {
    if direct::input_grad_applies(g) {
        let direct = direct::InputGrad::new(g, weight);
        let grads: Vec<&[f32]> = dy.chunks(g.image_out()).collect();
        // SAFETY: `InputGrad::image` writes every element of its image's gradient.
        return unsafe {
            written_in_chunks(
                g.batch * g.image_in(),
                g.image_in(),
                || vec![0.0f32; direct.scratch_len()],
                |scratch, index, dx| {
                    let y = relu_output.map(|y| g.output_of(y, index));
                    direct.image(g, grads[index], y, dx, scratch);
                },
            )
        };
    }
    let (patch, n) = (g.patch(), g.positions());
    let mut dx = zeros(g.batch * g.image_in());
    dx.par_chunks_mut(g.image_in())
        .zip(dy.par_chunks(g.image_out()))
        .enumerate()
        .for_each_init(
            || (g.column_buffer(), Vec::new()),
            |(scratch, masked), (index, (image, grad))| {
                let y = relu_output.map(|y| g.output_of(y, index));
                let grad = rectified_grad(grad, y, masked);
                for rows in g.row_blocks() {
                    let len = rows.len() * g.w_out();
                    // W^T [patch, c_out] x dY [c_out, len]
                    let dst = if g.is_pointwise() {
                        &mut image[..]
                    } else {
                        &mut scratch[..patch * len]
                    };
                    matmul(
                        (patch, len, g.c_out),
                        dst,
                        false,
                        weight,
                        (1, patch),
                        &grad[rows.start * g.w_out()..],
                        (n, 1),
                        Parallelism::None,
                    );
                    if !g.is_pointwise() {
                        col2im_add(g, &scratch[..patch * len], rows, image);
                    }
                }
            },
        );
    dx
}

/// Adds the sum of each `len`-long row of `rows` to the matching entry of `sums`.
fn add_row_sums(sums: &mut [f32], rows: &[f32], len: usize) {
    for (s, row) in sums.iter_mut().zip(rows.chunks(len)) {
        *s += sum(row);
    }
}

/// The sum of `values` in 16 interleaved partial sums: a plain `iter().sum()` must add in
/// order, one add latency per element (it was a fifth of a bias gradient's time).
fn sum(values: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 16];
    let mut chunks = values.chunks_exact(16);
    for chunk in &mut chunks {
        for (l, v) in lanes.iter_mut().zip(chunk) {
            *l += v;
        }
    }
    lanes.iter().sum::<f32>() + chunks.remainder().iter().sum::<f32>()
}

/// The gradients with respect to the weight (`[c_out, c_in, k, k]`) and the bias, given
/// the input `x`, the output gradient `dy` and, when the ReLU was fused, the rectified
/// output `relu_output`.
pub fn weight_and_bias_grad(
    g: &ConvGeometry,
    x: &[f32],
    dy: &[f32],
    relu_output: Option<&[f32]>,
) -> (Vec<f32>, Vec<f32>) {
    if direct::weight_grad_applies(g) {
        return direct_weight_and_bias_grad(g, x, dy, relu_output);
    }
    let (patch, n) = (g.patch(), g.positions());
    let zero = || {
        (
            vec![0.0f32; g.c_out * patch],
            vec![0.0f32; g.c_out],
            (g.column_buffer(), Vec::new()),
        )
    };
    let (dw, db, _) = x
        .par_chunks(g.image_in())
        .zip(dy.par_chunks(g.image_out()))
        .enumerate()
        .fold(
            zero,
            |(mut dw, mut db, (mut scratch, mut masked)), (index, (image, grad))| {
                let y = relu_output.map(|y| g.output_of(y, index));
                let grad = rectified_grad(grad, y, &mut masked);
                for rows in g.row_blocks() {
                    let len = rows.len() * g.w_out();
                    let at = rows.start * g.w_out();
                    let cols = columns(g, image, rows, &mut scratch);
                    // dY [c_out, len] x cols^T [len, patch]
                    matmul(
                        (g.c_out, patch, len),
                        &mut dw,
                        true,
                        &grad[at..],
                        (n, 1),
                        cols,
                        (1, len),
                        Parallelism::None,
                    );
                }
                add_row_sums(&mut db, grad, n);
                (dw, db, (scratch, masked))
            },
        )
        .reduce(zero, add_sums);
    (dw, db)
}

/// [`weight_and_bias_grad`] by the direct kernel: per-thread sums over its images, then
/// added up.
fn direct_weight_and_bias_grad(
    g: &ConvGeometry,
    x: &[f32],
    dy: &[f32],
    relu_output: Option<&[f32]>,
) -> (Vec<f32>, Vec<f32>) {
    let direct = direct::WeightGrad::new(g);
    let zero = || {
        (
            vec![0.0f32; direct.sums_len(g)],
            vec![0.0f32; g.c_out],
            vec![0.0f32; direct.scratch_len(g)],
        )
    };
    let (dw, db, ()) = x
        .par_chunks(g.image_in())
        .zip(dy.par_chunks(g.image_out()))
        .enumerate()
        .with_min_len(g.batch.div_ceil(rayon::current_num_threads()))
        .fold(
            zero,
            |(mut sums, mut db, mut scratch), (index, (image, grad))| {
                let y = relu_output.map(|y| g.output_of(y, index));
                direct.image(g, image, grad, y, &mut sums, &mut db, &mut scratch);
                (sums, db, scratch)
            },
        )
        .map(|(sums, db, _)| (direct.finish(&sums), db, ()))
        .reduce(
            || (vec![0.0; g.c_out * g.patch()], vec![0.0; g.c_out], ()),
            add_sums,
        );
    (dw, db)
}

/// Adds two per-thread partial gradients (the first's scratch is kept).
fn add_sums<S>(
    (mut dw, mut db, scratch): (Vec<f32>, Vec<f32>, S),
    (dw2, db2, _): (Vec<f32>, Vec<f32>, S),
) -> (Vec<f32>, Vec<f32>, S) {
    dw.iter_mut().zip(&dw2).for_each(|(a, b)| *a += b);
    db.iter_mut().zip(&db2).for_each(|(a, b)| *a += b);
    (dw, db, scratch)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ReLU's backward on its own: `dy` where the output is positive.
    fn relu_grad(y: &[f32], dy: &[f32]) -> Vec<f32> {
        let mut out = Vec::new();
        rectified_grad(dy, Some(y), &mut out).to_vec()
    }

    /// The convolution straight from its definition.
    fn naive(g: &ConvGeometry, x: &[f32], w: &[f32], b: &[f32]) -> Vec<f32> {
        let (h_out, w_out, k, s, p) = (g.h_out(), g.w_out(), g.kernel, g.stride, g.padding);
        let mut y = vec![0.0; g.batch * g.c_out * h_out * w_out];
        for n in 0..g.batch {
            for o in 0..g.c_out {
                for oy in 0..h_out {
                    for ox in 0..w_out {
                        let mut acc = b[o];
                        for c in 0..g.c_in {
                            for i in 0..k {
                                for j in 0..k {
                                    let (iy, ix) = (oy * s + i, ox * s + j);
                                    if iy < p || ix < p || iy - p >= g.h_in || ix - p >= g.w_in {
                                        continue;
                                    }
                                    let xi = ((n * g.c_in + c) * g.h_in + iy - p) * g.w_in + ix - p;
                                    acc += x[xi] * w[((o * g.c_in + c) * k + i) * k + j];
                                }
                            }
                        }
                        y[((n * g.c_out + o) * h_out + oy) * w_out + ox] = acc;
                    }
                }
            }
        }
        y
    }

    fn values(len: usize, seed: u32) -> Vec<f32> {
        (0..len)
            .map(|i| (((i as u32).wrapping_mul(2654435761) ^ seed) % 1000) as f32 / 500.0 - 1.0)
            .collect()
    }

    fn geometries() -> Vec<ConvGeometry> {
        let g = |batch, c_in, h_in, w_in, c_out, kernel, stride, padding| ConvGeometry {
            direct: true,
            batch,
            c_in,
            h_in,
            w_in,
            c_out,
            kernel,
            stride,
            padding,
        };
        vec![
            g(3, 5, 11, 9, 4, 3, 2, 0),
            g(2, 4, 8, 10, 3, 3, 1, 0),
            g(2, 6, 5, 7, 2, 1, 1, 0),
            g(1, 2, 9, 9, 3, 1, 2, 0),
            // Padded: the random-conv augmentation (3x3, pad 1) and odd combinations.
            g(2, 3, 8, 7, 3, 3, 1, 1),
            g(2, 2, 9, 8, 3, 3, 2, 1),
            g(1, 2, 5, 6, 2, 3, 1, 2),
            g(1, 3, 4, 4, 2, 1, 1, 1),
            // Shifted GEMMs (stride 1, unpadded): 5x5, one output row, one output column.
            g(2, 3, 9, 8, 4, 5, 1, 0),
            g(2, 2, 3, 6, 3, 3, 1, 0),
            g(1, 2, 7, 3, 2, 3, 1, 0),
        ]
    }

    #[test]
    fn forward_matches_the_definition() {
        for g in geometries() {
            let x = values(g.batch * g.image_in(), 1);
            let w = values(g.c_out * g.patch(), 2);
            let b = values(g.c_out, 3);
            let got = forward(&g, &x, &w, &b, false);
            let rectified = forward(&g, &x, &w, &b, true);
            let want = naive(&g, &x, &w, &b);
            assert!(
                want.iter().any(|v| *v < 0.0),
                "{g:?}: the ReLU case needs negatives"
            );
            for ((a, r), e) in got.iter().zip(&rectified).zip(want) {
                assert!((a - e).abs() < 1e-4, "{g:?}: {a} vs {e}");
                assert!((r - e.max(0.0)).abs() < 1e-4, "{g:?} relu: {r} vs {e}");
            }
        }
    }

    #[test]
    fn relu_grad_passes_the_gradient_where_the_output_is_positive() {
        let y = [1.0, 0.0, -0.0, 2.5, 0.1];
        let dy = [3.0, 4.0, 5.0, -6.0, 7.0];
        assert_eq!(relu_grad(&y, &dy), vec![3.0, 0.0, 0.0, -6.0, 7.0]);
    }

    /// Gradients of `sum(y * r)` for a fixed `r` are linear functionals: check them against
    /// central differences of the definition, which is exact up to rounding for a linear map.
    #[test]
    fn gradients_match_finite_differences() {
        for g in geometries() {
            let x = values(g.batch * g.image_in(), 4);
            let w = values(g.c_out * g.patch(), 5);
            let b = values(g.c_out, 6);
            let r = values(g.batch * g.image_out(), 7);
            let loss = |x: &[f32], w: &[f32], b: &[f32]| -> f64 {
                naive(&g, x, w, b)
                    .iter()
                    .zip(&r)
                    .map(|(y, r)| f64::from(*y) * f64::from(*r))
                    .sum()
            };
            let dx = input_grad(&g, &w, &r, None);
            let (dw, db) = weight_and_bias_grad(&g, &x, &r, None);
            let eps = 0.5f32;
            let check = |analytic: &[f32], which: usize| {
                for idx in (0..analytic.len()).step_by(7) {
                    let (mut xp, mut wp, mut bp) = (x.clone(), w.clone(), b.clone());
                    let (mut xm, mut wm, mut bm) = (x.clone(), w.clone(), b.clone());
                    match which {
                        0 => (xp[idx] += eps, xm[idx] -= eps),
                        1 => (wp[idx] += eps, wm[idx] -= eps),
                        _ => (bp[idx] += eps, bm[idx] -= eps),
                    };
                    let numeric =
                        (loss(&xp, &wp, &bp) - loss(&xm, &wm, &bm)) / (2.0 * f64::from(eps));
                    let a = f64::from(analytic[idx]);
                    assert!(
                        (a - numeric).abs() < 1e-3,
                        "{g:?} part {which} [{idx}]: {a} vs {numeric}"
                    );
                }
            };
            check(&dx, 0);
            check(&dw, 1);
            check(&db, 2);
        }
    }

    /// With the ReLU fused, both gradients are those of the masked output gradient.
    #[test]
    fn fused_relu_gradients_equal_the_masked_gradients() {
        for g in geometries() {
            let x = values(g.batch * g.image_in(), 8);
            let w = values(g.c_out * g.patch(), 9);
            let b = values(g.c_out, 10);
            let dy = values(g.batch * g.image_out(), 11);
            let y = forward(&g, &x, &w, &b, true);
            assert!(y.contains(&0.0), "{g:?}: needs rectified outputs");
            let masked = relu_grad(&y, &dy);
            let close = |a: &[f32], e: &[f32], what: &str| {
                for (a, e) in a.iter().zip(e) {
                    assert!((a - e).abs() < 1e-4, "{g:?} {what}: {a} vs {e}");
                }
            };
            close(
                &input_grad(&g, &w, &dy, Some(&y)),
                &input_grad(&g, &w, &masked, None),
                "input",
            );
            let (dw, db) = weight_and_bias_grad(&g, &x, &dy, Some(&y));
            let (dw_m, db_m) = weight_and_bias_grad(&g, &x, &masked, None);
            close(&dw, &dw_m, "weight");
            close(&db, &db_m, "bias");
        }
    }
}
