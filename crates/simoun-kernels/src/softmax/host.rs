//! Softmax over the last dimension on raw `f32` buffers, rows in parallel.

use crate::cpu::{Simd, per_level};
use crate::host_tensor::written_in_chunks;
use std::mem::MaybeUninit;

/// Rows per parallel task (the interaction's rows are 49 scores long).
const ROWS_PER_TASK: usize = 256;

/// `exp(x - max) / sum(exp(x - max))` along each row of length `row`.
pub fn forward(x: &[f32], row: usize) -> Vec<f32> {
    assert!(
        row > 0 && x.len().is_multiple_of(row),
        "softmax: ragged rows"
    );
    forward_at(Simd::detected(), x, row)
}

/// [`forward`] at the vector level `simd`.
fn forward_at(simd: Simd, x: &[f32], row: usize) -> Vec<f32> {
    let task = row * ROWS_PER_TASK;
    let fill = |(): &mut (), index: usize, y: &mut [MaybeUninit<f32>]| {
        let x = &x[index * task..][..y.len()];
        forward_rows_at(simd, y, x, row);
    };
    // SAFETY: `forward_rows` writes every element of its chunk (whole rows).
    unsafe { written_in_chunks(x.len(), task, || (), fill) }
}

/// The gradient through the softmax from its output `y`: `y (dy - sum(dy y))` per row.
pub fn backward(y: &[f32], dy: &[f32], row: usize) -> Vec<f32> {
    assert_eq!(
        y.len(),
        dy.len(),
        "softmax backward: output and gradient lengths"
    );
    backward_at(Simd::detected(), y, dy, row)
}

/// [`backward`] at the vector level `simd`.
fn backward_at(simd: Simd, y: &[f32], dy: &[f32], row: usize) -> Vec<f32> {
    let task = row * ROWS_PER_TASK;
    let fill = |(): &mut (), index: usize, dx: &mut [MaybeUninit<f32>]| {
        let (y, dy) = (
            &y[index * task..][..dx.len()],
            &dy[index * task..][..dx.len()],
        );
        backward_rows_at(simd, dx, y, dy, row);
    };
    // SAFETY: `backward_rows` writes every element of its chunk (whole rows).
    unsafe { written_in_chunks(y.len(), task, || (), fill) }
}

/// Softmax of `scale x` along each row of `rows`, in place, on this thread (for host ops
/// that hold the scores in their own buffer and run batch items in parallel).
pub(crate) fn scaled_in_place(rows: &mut [f32], row: usize, scale: f32) {
    assert!(
        row > 0 && rows.len().is_multiple_of(row) && scale > 0.0,
        "softmax: ragged rows or a scale that is not positive"
    );
    scaled_rows_in_place_at(Simd::detected(), rows, row, scale);
}

/// The gradient with respect to the scores `x` of [`scaled_in_place`] from its output
/// `y`, written over the output gradient `grad`: `scale y (grad - sum(grad y))` per row.
pub(crate) fn scaled_grad_in_place(grad: &mut [f32], y: &[f32], row: usize, scale: f32) {
    assert_eq!(
        grad.len(),
        y.len(),
        "softmax backward: output and gradient lengths"
    );
    scaled_grad_rows_in_place_at(Simd::detected(), grad, y, row, scale);
}

/// `scale y (grad - sum(grad y))` of each row, over `y` (the reference of
/// [`scaled_grad_rows_over_exp`]'s test).
#[cfg(test)]
#[inline(always)]
fn scaled_grad_rows_over_output(y: &mut [f32], grad: &[f32], row: usize, scale: f32) {
    for (y, g) in y.chunks_mut(row).zip(grad.chunks(row)) {
        let dot = lane_dot(y, g);
        for (y, g) in y.iter_mut().zip(g) {
            *y *= scale * (*g - dot);
        }
    }
}

/// The exponentials `e` of [`scaled_in_place`]'s softmax, in place, and each row's
/// `1 / sum(e)` in `inv` (one per row): the softmax is `e inv`, bit for bit, for callers
/// that fold the normalisation into their next pass.
pub(crate) fn scaled_exp_in_place(rows: &mut [f32], row: usize, scale: f32, inv: &mut [f32]) {
    assert!(
        row > 0 && rows.len() == row * inv.len() && scale > 0.0,
        "softmax: ragged rows, one inverse sum per row, or a scale that is not positive"
    );
    scaled_exp_rows_in_place_at(Simd::detected(), rows, row, scale, inv);
}

/// The gradient `scale y (grad - sum(grad y))` written over one row of the softmax
/// `y = e inv` held as [`scaled_exp_in_place`] left it:
/// `e <- scale (e inv) (grad - sum(grad e inv))`.
pub(crate) fn scaled_grad_over_exp(e: &mut [f32], inv: f32, grad: &[f32], scale: f32) {
    assert_eq!(
        e.len(),
        grad.len(),
        "softmax backward: row and gradient lengths"
    );
    scaled_grad_rows_over_exp_at(Simd::detected(), e, inv, grad, scale);
}

per_level! {
    /// [`forward_rows`] at a vector level.
    fn forward_rows_at(y: &mut [MaybeUninit<f32>], x: &[f32], row: usize) = forward_rows
}
per_level! {
    /// [`backward_rows`] at a vector level.
    fn backward_rows_at(dx: &mut [MaybeUninit<f32>], y: &[f32], dy: &[f32], row: usize) = backward_rows
}
per_level! {
    /// [`scaled_rows_in_place`] at a vector level.
    fn scaled_rows_in_place_at(rows: &mut [f32], row: usize, scale: f32) = scaled_rows_in_place
}
per_level! {
    /// [`scaled_grad_rows_in_place`] at a vector level.
    fn scaled_grad_rows_in_place_at(grad: &mut [f32], y: &[f32], row: usize, scale: f32) = scaled_grad_rows_in_place
}
per_level! {
    /// [`scaled_grad_rows_over_output`] at a vector level.
    #[cfg(test)]
    fn scaled_grad_rows_over_output_at(y: &mut [f32], grad: &[f32], row: usize, scale: f32) = scaled_grad_rows_over_output
}

per_level! {
    /// [`scaled_exp_rows_in_place`] at a vector level.
    fn scaled_exp_rows_in_place_at(rows: &mut [f32], row: usize, scale: f32, inv: &mut [f32]) = scaled_exp_rows_in_place
}
per_level! {
    /// [`scaled_grad_rows_over_exp`] at a vector level.
    fn scaled_grad_rows_over_exp_at(e: &mut [f32], inv: f32, grad: &[f32], scale: f32) = scaled_grad_rows_over_exp
}

/// Lanes of the partial sums and maxima: written so the compiler keeps them in vector
/// registers (a single running sum is a serial chain).
const PARTS: usize = 16;

/// Writes every element of `out` with `value(i)`, then views it as initialised.
#[inline(always)]
fn filled(out: &mut [MaybeUninit<f32>], value: impl Fn(usize) -> f32) -> &mut [f32] {
    for (i, slot) in out.iter_mut().enumerate() {
        slot.write(value(i));
    }
    // SAFETY: every element was written just above; `MaybeUninit<f32>` has `f32`'s layout.
    unsafe { &mut *(std::ptr::from_mut(out) as *mut [f32]) }
}

/// Softmax of each row of `x` into `y`, every element written; the loops are
/// branch-free and vectorise.
#[inline(always)]
fn forward_rows(y: &mut [MaybeUninit<f32>], x: &[f32], row: usize) {
    for (y, x) in y.chunks_mut(row).zip(x.chunks(row)) {
        let max = lane_fold(x, f32::NEG_INFINITY, |m, v| if v > m { v } else { m });
        let y = filled(y, |i| exp_nonpositive(x[i] - max));
        let inv = 1.0 / lane_fold(y, 0.0, |s, v| s + v);
        y.iter_mut().for_each(|v| *v *= inv);
    }
}

/// `y (dy - sum(dy y))` of each row, every element of `dx` written.
#[inline(always)]
fn backward_rows(dx: &mut [MaybeUninit<f32>], y: &[f32], dy: &[f32], row: usize) {
    for ((dx, y), dy) in dx.chunks_mut(row).zip(y.chunks(row)).zip(dy.chunks(row)) {
        let dot = lane_dot(y, dy);
        filled(dx, |i| y[i] * (dy[i] - dot));
    }
}

/// Softmax of `scale x` of each row, in place (`scale > 0`, so the maximum of `x` is
/// the maximum of `scale x`).
#[inline(always)]
fn scaled_rows_in_place(rows: &mut [f32], row: usize, scale: f32) {
    for y in rows.chunks_mut(row) {
        let inv = 1.0 / exp_row_in_place(y, scale);
        y.iter_mut().for_each(|v| *v *= inv);
    }
}

/// `exp(scale (x - max))` of each row of `rows` in place and `1 / sum` of each row into
/// `inv`: [`scaled_rows_in_place`] without its last pass, so a caller that needs `e inv`
/// only once (the structure attention's inner softmaxes, summed) multiplies as it reads.
/// `e * inv` is that function's output bit for bit.
#[inline(always)]
fn scaled_exp_rows_in_place(rows: &mut [f32], row: usize, scale: f32, inv: &mut [f32]) {
    for (y, inv) in rows.chunks_mut(row).zip(inv) {
        *inv = 1.0 / exp_row_in_place(y, scale);
    }
}

/// `exp(scale (y - max(y)))` over one row in place, returning the sum, which is added as
/// [`lane_fold`] adds (so the result is that of the exponentials' pass, then the sum's).
#[inline(always)]
fn exp_row_in_place(y: &mut [f32], scale: f32) -> f32 {
    let max = lane_fold(y, f32::NEG_INFINITY, |m, v| if v > m { v } else { m });
    let mut lanes = [0.0f32; PARTS];
    let (chunks, rest) = y.as_chunks_mut::<PARTS>();
    for chunk in chunks {
        for (l, v) in lanes.iter_mut().zip(chunk) {
            *v = exp_nonpositive((*v - max) * scale);
            *l += *v;
        }
    }
    let mut acc = 0.0f32;
    for v in rest {
        *v = exp_nonpositive((*v - max) * scale);
        acc += *v;
    }
    for l in lanes {
        acc += l;
    }
    acc
}

/// `scale y (grad - sum(grad y))` of each row, over `grad`.
#[inline(always)]
fn scaled_grad_rows_in_place(grad: &mut [f32], y: &[f32], row: usize, scale: f32) {
    for (g, y) in grad.chunks_mut(row).zip(y.chunks(row)) {
        let dot = lane_dot(y, g);
        for (g, y) in g.iter_mut().zip(y) {
            *g = scale * y * (*g - dot);
        }
    }
}

/// [`scaled_grad_rows_over_output`] of the softmax `e inv` given as the exponentials `e`
/// of [`scaled_exp_rows_in_place`] and one row's `inv`: `e <- scale (e inv) (grad -
/// sum(grad e inv))`, the same bits as normalising first.
#[inline(always)]
fn scaled_grad_rows_over_exp(e: &mut [f32], inv: f32, grad: &[f32], scale: f32) {
    let dot = lane_dot_scaled(e, inv, grad);
    for (e, g) in e.iter_mut().zip(grad) {
        *e = (*e * inv) * (scale * (*g - dot));
    }
}

/// `sum(a b)` in [`PARTS`] independent lanes.
#[inline(always)]
fn lane_dot(a: &[f32], b: &[f32]) -> f32 {
    // `x * 1.0` is `x` exactly, so this is the plain dot product bit for bit.
    lane_dot_scaled(a, 1.0, b)
}

/// `sum((a scale_a) b)` in [`PARTS`] independent lanes, each `a` scaled before its
/// product (the dot product of a softmax held as exponentials and `1 / sum`).
#[inline(always)]
fn lane_dot_scaled(a: &[f32], scale_a: f32, b: &[f32]) -> f32 {
    let mut lanes = [0.0f32; PARTS];
    let (chunks_a, rest_a) = a.as_chunks::<PARTS>();
    let (chunks_b, rest_b) = b.as_chunks::<PARTS>();
    for (ca, cb) in chunks_a.iter().zip(chunks_b) {
        for ((l, x), y) in lanes.iter_mut().zip(ca).zip(cb) {
            *l += (x * scale_a) * y;
        }
    }
    let rest: f32 = rest_a
        .iter()
        .zip(rest_b)
        .map(|(x, y)| (x * scale_a) * y)
        .sum();
    lanes.iter().sum::<f32>() + rest
}

/// `f` folded over `values` in [`PARTS`] independent lanes, then across the lanes.
#[inline(always)]
fn lane_fold(values: &[f32], init: f32, f: impl Fn(f32, f32) -> f32 + Copy) -> f32 {
    let mut lanes = [init; PARTS];
    let (chunks, rest) = values.as_chunks::<PARTS>();
    for chunk in chunks {
        for (l, v) in lanes.iter_mut().zip(chunk) {
            *l = f(*l, *v);
        }
    }
    let mut acc = rest.iter().fold(init, |a, v| f(a, *v));
    for l in lanes {
        acc = f(acc, l);
    }
    acc
}

/// `exp(x)` for `x <= 0` (softmax's shifted scores), within 2 ulp of the exact value
/// above `-87` (below it the result is about 1e-38 rather than smaller: nothing next to
/// the row maximum's 1). Cephes' range reduction and polynomial, written without
/// branches or library calls so the loops around it vectorise.
#[inline(always)]
fn exp_nonpositive(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    /// ln 2 split in two, so `x - n ln 2` loses no bits.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    /// Adding and subtracting 1.5 * 2^23 rounds to the nearest integer.
    const ROUND: f32 = 12_582_912.0;
    // A NaN fails both comparisons below and stays NaN.
    let x = if x < -87.3 { -87.3 } else { x };
    let x = if x > 0.0 { 0.0 } else { x };
    let shifted = x * LOG2E + ROUND;
    let n = shifted - ROUND;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.987_569_2e-4;
    let p = p * r + 1.398_2e-3;
    let p = p * r + 8.333_452e-3;
    let p = p * r + 4.166_579_6e-2;
    let p = p * r + 1.666_666_5e-1;
    let p = p * r + 0.5;
    let e = p * r * r + r + 1.0;
    // 2^n from its exponent bits (n in [-126, 0]). The integer n is read from the low
    // mantissa bits of `shifted` rather than cast (`n as i32` saturates, a scalar compare
    // and select per element that kept this loop from vectorising: a quarter of the
    // structure attention's time); the same value, so the same bits.
    let n_bits = shifted.to_bits().wrapping_sub(ROUND.to_bits());
    let scale = f32::from_bits(n_bits.wrapping_add(127) << 23);
    e * scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_sum_to_one_and_keep_their_order() {
        let x: Vec<f32> = (0..3 * 700)
            .map(|i| ((i * 37) % 101) as f32 / 10.0 - 5.0)
            .collect();
        let y = forward(&x, 3);
        for (row, input) in y.chunks(3).zip(x.chunks(3)) {
            assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-5);
            for i in 0..3 {
                for j in 0..3 {
                    assert_eq!(input[i] < input[j], row[i] < row[j]);
                }
            }
        }
        // Large values do not overflow: the row maximum is subtracted.
        let big = forward(&[1000.0, 1000.0], 2);
        assert_eq!(big, vec![0.5, 0.5]);
    }

    /// Against softmax computed in f64 with the library's `exp`, for row lengths around
    /// the vector width and scores spread over the whole float range used.
    #[test]
    fn forward_matches_f64_softmax() {
        for row in [1, 3, 15, 16, 17, 49, 100] {
            let x: Vec<f32> = (0..row * 300)
                .map(|i| ((i as u32).wrapping_mul(2654435761) % 20_000) as f32 / 100.0 - 100.0)
                .collect();
            let y = forward(&x, row);
            for (got, x) in y.chunks(row).zip(x.chunks(row)) {
                let max = x
                    .iter()
                    .fold(f64::NEG_INFINITY, |m, v| m.max(f64::from(*v)));
                let e: Vec<f64> = x.iter().map(|v| (f64::from(*v) - max).exp()).collect();
                let sum: f64 = e.iter().sum();
                for (g, e) in got.iter().zip(&e) {
                    let want = e / sum;
                    assert!(
                        (f64::from(*g) - want).abs() <= 1e-6 * want + 1e-30,
                        "row {row}: {g} vs {want}"
                    );
                }
            }
        }
        let nan = forward(&[0.0, f32::NAN, 1.0], 3);
        assert!(nan.iter().any(|v| v.is_nan()), "NaN scores are not hidden");
    }

    /// The exponential itself, near 0, at the clamp, and at integers (where the range
    /// reduction switches).
    #[test]
    fn exp_is_within_two_ulp() {
        for i in 0..=87_000 {
            let x = -(i as f32) / 1000.0;
            let (got, want) = (exp_nonpositive(x), f64::from(x).exp());
            let ulp = f64::from(f32::EPSILON) * want;
            assert!(
                (f64::from(got) - want).abs() <= 2.0 * ulp,
                "exp({x}) = {got}, want {want}"
            );
        }
        assert!(exp_nonpositive(-1000.0) < 2e-38);
        assert_eq!(exp_nonpositive(0.0), 1.0);
    }

    /// The Jacobian-vector product against central differences of the forward pass.
    #[test]
    fn backward_matches_finite_differences() {
        let row = 5;
        let x: Vec<f32> = (0..2 * row).map(|i| (i as f32 * 0.7).sin()).collect();
        let r: Vec<f32> = (0..2 * row).map(|i| (i as f32 * 1.3).cos()).collect();
        let loss = |x: &[f32]| -> f64 {
            forward(x, row)
                .iter()
                .zip(&r)
                .map(|(y, r)| f64::from(*y) * f64::from(*r))
                .sum()
        };
        let dx = backward(&forward(&x, row), &r, row);
        let eps = 1e-2f32;
        for i in 0..x.len() {
            let (mut plus, mut minus) = (x.clone(), x.clone());
            plus[i] += eps;
            minus[i] -= eps;
            let numeric = (loss(&plus) - loss(&minus)) / (2.0 * f64::from(eps));
            assert!(
                (f64::from(dx[i]) - numeric).abs() < 1e-3,
                "[{i}]: {} vs {numeric}",
                dx[i]
            );
        }
    }
    /// Every vector level this CPU runs gives the baseline's bits: the forward and
    /// backward rows and the in-place softmaxes and gradients, on rows around each width.
    #[test]
    fn every_vector_level_equals_the_baseline() {
        let levels = Simd::supported();
        eprintln!("vector levels here: {levels:?}");
        for row in [1, 7, 8, 9, 16, 49, 1225] {
            let x: Vec<f32> = (0..row * 40)
                .map(|i| ((i as u32).wrapping_mul(2654435761) % 20_000) as f32 / 400.0 - 25.0)
                .collect();
            let g: Vec<f32> = x.iter().map(|v| (v * 0.37).sin()).collect();
            let run = |simd: Simd| {
                let y = forward_at(simd, &x, row);
                let dx = backward_at(simd, &y, &g, row);
                let mut scaled = x.clone();
                scaled_rows_in_place_at(simd, &mut scaled, row, 0.7);
                let mut grad = g.clone();
                scaled_grad_rows_in_place_at(simd, &mut grad, &scaled, row, 0.7);
                let mut over = scaled.clone();
                scaled_grad_rows_over_output_at(simd, &mut over, &g, row, 0.7);
                [y, dx, scaled, grad, over]
                    .map(|v| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>())
            };
            let baseline = run(Simd::Baseline);
            for &simd in &levels {
                assert_eq!(run(simd), baseline, "{simd:?}, rows of {row}");
            }
        }
    }
    /// The exponentials and inverse sums give the normalised softmax and its gradient
    /// bit for bit, at every vector level.
    #[test]
    fn exponentials_and_inverse_sums_equal_the_normalised_softmax() {
        for row in [1, 9, 16, 49, 1225] {
            let x: Vec<f32> = (0..row * 12)
                .map(|i| ((i as u32).wrapping_mul(2654435761) % 20_000) as f32 / 400.0 - 25.0)
                .collect();
            let g: Vec<f32> = x.iter().map(|v| (v * 0.37).sin()).collect();
            let mut want = x.clone();
            scaled_rows_in_place_at(Simd::Baseline, &mut want, row, 0.7);
            let mut want_grad = want.clone();
            scaled_grad_rows_over_output_at(Simd::Baseline, &mut want_grad, &g, row, 0.7);
            for simd in Simd::supported() {
                let mut e = x.clone();
                let mut inv = vec![0.0; 12];
                scaled_exp_rows_in_place_at(simd, &mut e, row, 0.7, &mut inv);
                let got: Vec<f32> = e
                    .chunks(row)
                    .zip(&inv)
                    .flat_map(|(e, inv)| e.iter().map(move |v| v * inv))
                    .collect();
                assert_eq!(got, want, "{simd:?} softmax, rows of {row}");
                for ((e, g), inv) in e.chunks_mut(row).zip(g.chunks(row)).zip(&inv) {
                    scaled_grad_rows_over_exp_at(simd, e, *inv, g, 0.7);
                }
                assert_eq!(e, want_grad, "{simd:?} gradient, rows of {row}");
            }
        }
    }
}
