//! The forward pass of stride-1 unpadded convolutions as `k * k` shifted GEMMs on the image
//! itself, no im2col.
//!
//! With the output laid out "wide" (each output row as long as an input row, `w_in`), tap
//! `(i, j)` of the kernel reads the input planes shifted by `i * w_in + j`: a plain strided
//! matrix `[c_in, len]` the GEMM takes in place. Summing the `k * k` products gives the wide
//! output, whose last `k - 1` columns per row are discarded. This removes the column matrix
//! (`k * k` copies of the image): 13-16% faster than im2col on the encoder's layers
//! (`cargo run --release -p simoun-nn --example conv_layers`). The gradients keep im2col:
//! done the same way (nine accumulating GEMMs onto shifted, unaligned planes, and nine
//! 32x32 weight products) they measured 20-30% slower.

use super::host::{self, ConvGeometry};
use crate::host_gemm::{Parallelism, matmul_strided};

/// Whether `g` runs as shifted GEMMs (stride 1, no padding; a 1x1 kernel needs no shift
/// either, but its column matrix is already the image).
pub(super) fn applies(g: &ConvGeometry) -> bool {
    g.stride == 1 && g.padding == 0 && g.kernel > 1
}

/// Length of one channel of the wide output: `h_out` rows of `w_in`, the last one cut at
/// `w_out` (so the furthest tap stays inside the image).
pub(super) fn wide_len(g: &ConvGeometry) -> usize {
    (g.h_out() - 1) * g.w_in + g.w_out()
}

/// Scratch one image needs: its wide output.
pub(super) fn scratch_len(g: &ConvGeometry) -> usize {
    g.c_out * wide_len(g)
}

/// Offset of tap `(i, j)` in an input plane.
fn tap_offset(g: &ConvGeometry, i: usize, j: usize) -> usize {
    i * g.w_in + j
}

/// One image's output `[c_out, h_out, w_out]` (bias added, rectified when `relu`).
pub(super) fn forward_image(
    g: &ConvGeometry,
    image: &[f32],
    weight: &[f32],
    bias: &[f32],
    relu: bool,
    out: &mut [f32],
    wide: &mut [f32],
) {
    let (k, len, plane) = (g.kernel, wide_len(g), g.h_in * g.w_in);
    let wide = &mut wide[..g.c_out * len];
    for (row, b) in wide.chunks_mut(len).zip(bias) {
        row.fill(*b);
    }
    for i in 0..k {
        for j in 0..k {
            // W_ij [c_out, c_in] (a strided view of the weight) x shifted planes [c_in, len].
            matmul_strided(
                (g.c_out, len, g.c_in),
                wide,
                (len, 1),
                true,
                &weight[i * k + j..],
                (g.c_in * k * k, k * k),
                &image[tap_offset(g, i, j)..],
                (plane, 1),
                Parallelism::None,
            );
        }
    }
    let (h_out, w_out) = (g.h_out(), g.w_out());
    for (dst, src) in out.chunks_mut(h_out * w_out).zip(wide.chunks(len)) {
        for (dst, src) in dst.chunks_mut(w_out).zip(src.chunks(g.w_in)) {
            if relu {
                for (d, s) in dst.iter_mut().zip(src) {
                    *d = host::relu(*s);
                }
            } else {
                dst.copy_from_slice(&src[..w_out]);
            }
        }
    }
}
