//! Softmax over the last dimension on raw `f32` buffers, rows in parallel.

use crate::host_tensor::zeros;
use rayon::prelude::*;

/// Rows per parallel task (the interaction's rows are 49 scores long).
const ROWS_PER_TASK: usize = 256;

/// `exp(x - max) / sum(exp(x - max))` along each row of length `row`.
pub fn forward(x: &[f32], row: usize) -> Vec<f32> {
    assert!(
        row > 0 && x.len().is_multiple_of(row),
        "softmax: ragged rows"
    );
    let mut y = zeros(x.len());
    y.par_chunks_mut(row * ROWS_PER_TASK)
        .zip(x.par_chunks(row * ROWS_PER_TASK))
        .for_each(|(y, x)| {
            for (y, x) in y.chunks_mut(row).zip(x.chunks(row)) {
                let max = x.iter().fold(f32::NEG_INFINITY, |m, v| m.max(*v));
                let mut sum = 0.0;
                for (y, x) in y.iter_mut().zip(x) {
                    *y = (x - max).exp();
                    sum += *y;
                }
                let inv = 1.0 / sum;
                y.iter_mut().for_each(|v| *v *= inv);
            }
        });
    y
}

/// The gradient through the softmax from its output `y`: `y (dy - sum(dy y))` per row.
pub fn backward(y: &[f32], dy: &[f32], row: usize) -> Vec<f32> {
    assert_eq!(
        y.len(),
        dy.len(),
        "softmax backward: output and gradient lengths"
    );
    let mut dx = zeros(y.len());
    dx.par_chunks_mut(row * ROWS_PER_TASK)
        .zip(
            y.par_chunks(row * ROWS_PER_TASK)
                .zip(dy.par_chunks(row * ROWS_PER_TASK)),
        )
        .for_each(|(dx, (y, dy))| {
            for ((dx, y), dy) in dx.chunks_mut(row).zip(y.chunks(row)).zip(dy.chunks(row)) {
                let dot: f32 = y.iter().zip(dy).map(|(y, g)| y * g).sum();
                for ((d, y), g) in dx.iter_mut().zip(y).zip(dy) {
                    *d = y * (g - dot);
                }
            }
        });
    dx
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
}
