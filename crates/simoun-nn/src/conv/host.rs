//! The convolution on raw `f32` buffers: im2col plus a GEMM per image, images in parallel.
//!
//! Layout is NCHW for activations and `[out, in, k, k]` for weights, no padding (the
//! encoder of Fig. A1 uses none). One image's columns are `[in * k * k, h_out * w_out]`,
//! row-major, so the forward pass is `W [out, in k k] x cols`, the weight gradient is
//! `dY x cols^T` summed over images, and the input gradient scatters `W^T x dY` back.

use crate::host_gemm::{Parallelism, matmul};
use crate::host_tensor::zeros;
use rayon::prelude::*;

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

    /// A per-thread buffer for one image's columns (empty when the image is its own).
    fn column_buffer(&self) -> Vec<f32> {
        vec![
            0.0f32;
            if self.is_pointwise() {
                0
            } else {
                self.patch() * self.positions()
            }
        ]
    }
}

/// One image's column matrix: the image itself for a pointwise conv, else `buffer`
/// filled by [`im2col`].
fn columns<'a>(g: &ConvGeometry, image: &'a [f32], buffer: &'a mut [f32]) -> &'a [f32] {
    if g.is_pointwise() {
        image
    } else {
        im2col(g, image, buffer);
        buffer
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

/// Fills `cols` (`[patch, positions]`) with the patches of one image, zeros where a
/// patch reaches into the padding.
fn im2col(g: &ConvGeometry, image: &[f32], cols: &mut [f32]) {
    let (k, s, p, h_out, w_out) = (g.kernel, g.stride, g.padding, g.h_out(), g.w_out());
    let n = h_out * w_out;
    for c in 0..g.c_in {
        let plane = &image[c * g.h_in * g.w_in..(c + 1) * g.h_in * g.w_in];
        for i in 0..k {
            let (y_lo, y_hi) = inside(h_out, s, i, p, g.h_in);
            for j in 0..k {
                let (x_lo, x_hi) = inside(w_out, s, j, p, g.w_in);
                let row = &mut cols[((c * k + i) * k + j) * n..][..n];
                for oy in 0..h_out {
                    let dst = &mut row[oy * w_out..(oy + 1) * w_out];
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

/// Adds the columns `cols` (`[patch, positions]`) back onto the image they came from
/// (what fell on the padding is dropped).
fn col2im_add(g: &ConvGeometry, cols: &[f32], image: &mut [f32]) {
    let (k, s, p, h_out, w_out) = (g.kernel, g.stride, g.padding, g.h_out(), g.w_out());
    let n = h_out * w_out;
    for c in 0..g.c_in {
        let plane = &mut image[c * g.h_in * g.w_in..(c + 1) * g.h_in * g.w_in];
        for i in 0..k {
            let (y_lo, y_hi) = inside(h_out, s, i, p, g.h_in);
            for j in 0..k {
                let (x_lo, x_hi) = inside(w_out, s, j, p, g.w_in);
                let row = &cols[((c * k + i) * k + j) * n..][..n];
                for oy in y_lo..y_hi {
                    let dst = &mut plane[(oy * s + i - p) * g.w_in..][..g.w_in];
                    let src = &row[oy * w_out + x_lo..oy * w_out + x_hi];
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
    let (patch, n) = (g.patch(), g.positions());
    let mut y = zeros(g.batch * g.image_out());
    y.par_chunks_mut(g.image_out())
        .zip(x.par_chunks(g.image_in()))
        .for_each_init(
            || g.column_buffer(),
            |buffer, (out, image)| {
                for (o, row) in out.chunks_mut(n).enumerate() {
                    row.fill(bias[o]);
                }
                let cols = columns(g, image, buffer);
                matmul(
                    (g.c_out, n, patch),
                    out,
                    true,
                    weight,
                    (patch, 1),
                    cols,
                    (n, 1),
                    Parallelism::None,
                );
                if relu {
                    // A select, not a branch: vectorised, and NaN stays NaN as in burn's relu.
                    for v in out.iter_mut() {
                        *v = if *v < 0.0 { 0.0 } else { *v };
                    }
                }
            },
        );
    y
}

/// The gradient through a ReLU from its output `y`: `dy` where `y > 0`, else 0.
pub fn relu_grad(y: &[f32], dy: &[f32]) -> Vec<f32> {
    assert_eq!(y.len(), dy.len(), "relu_grad: output and gradient lengths");
    y.par_iter()
        .zip(dy.par_iter())
        .map(|(y, g)| if *y <= 0.0 { 0.0 } else { *g })
        .collect()
}

/// The gradient of the loss with respect to `x`, given the output gradient `dy`.
pub fn input_grad(g: &ConvGeometry, weight: &[f32], dy: &[f32]) -> Vec<f32> {
    let (patch, n) = (g.patch(), g.positions());
    let mut dx = zeros(g.batch * g.image_in());
    dx.par_chunks_mut(g.image_in())
        .zip(dy.par_chunks(g.image_out()))
        .for_each_init(
            || g.column_buffer(),
            |cols, (image, grad)| {
                // W^T [patch, c_out] x dY [c_out, n]
                if g.is_pointwise() {
                    matmul(
                        (patch, n, g.c_out),
                        image,
                        false,
                        weight,
                        (1, patch),
                        grad,
                        (n, 1),
                        Parallelism::None,
                    );
                } else {
                    matmul(
                        (patch, n, g.c_out),
                        cols,
                        false,
                        weight,
                        (1, patch),
                        grad,
                        (n, 1),
                        Parallelism::None,
                    );
                    col2im_add(g, cols, image);
                }
            },
        );
    dx
}

/// The gradients with respect to the weight (`[c_out, c_in, k, k]`) and the bias.
pub fn weight_and_bias_grad(g: &ConvGeometry, x: &[f32], dy: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let (patch, n) = (g.patch(), g.positions());
    let zero = || {
        (
            vec![0.0f32; g.c_out * patch],
            vec![0.0f32; g.c_out],
            g.column_buffer(),
        )
    };
    let (dw, db, _) = x
        .par_chunks(g.image_in())
        .zip(dy.par_chunks(g.image_out()))
        .fold(zero, |(mut dw, mut db, mut cols), (image, grad)| {
            let cols_ref = columns(g, image, &mut cols);
            // dY [c_out, n] x cols^T [n, patch]
            matmul(
                (g.c_out, patch, n),
                &mut dw,
                true,
                grad,
                (n, 1),
                cols_ref,
                (1, n),
                Parallelism::None,
            );
            for (b, row) in db.iter_mut().zip(grad.chunks(n)) {
                *b += row.iter().sum::<f32>();
            }
            (dw, db, cols)
        })
        .reduce(zero, |(mut dw, mut db, cols), (dw2, db2, _)| {
            dw.iter_mut().zip(&dw2).for_each(|(a, b)| *a += b);
            db.iter_mut().zip(&db2).for_each(|(a, b)| *a += b);
            (dw, db, cols)
        });
    (dw, db)
}

#[cfg(test)]
mod tests {
    use super::*;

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
            let dx = input_grad(&g, &w, &r);
            let (dw, db) = weight_and_bias_grad(&g, &x, &r);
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
}
