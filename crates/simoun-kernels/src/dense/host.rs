//! `y = x W + b` and its gradients on raw `f32` buffers, shaped for the FC heads: a batch
//! of rows, a very long input (`32 x 35 x 35 = 39,200`) and few outputs (50).
//!
//! A GEMM library parallelises over the output, which here is one small block, so the
//! forward pass splits the long input dimension across threads and sums the partial
//! products; both gradients have a long side of their own and let the GEMM split it.

use crate::host_gemm::{Parallelism, matmul, matmul_strided};
use crate::host_tensor::zeros;
use rayon::prelude::*;

/// Shapes of one dense layer: x `[rows, inputs]`, W `[inputs, outputs]`, b `[outputs]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DenseGeometry {
    /// Rows of x (the batch).
    pub rows: usize,
    /// Input features.
    pub inputs: usize,
    /// Output features.
    pub outputs: usize,
}

/// Outputs from which a layer counts as wide (the MLP heads' 1024): the GEMM's own split
/// over the outputs then keeps every thread busy, and each product runs transposed
/// (`y^T = W^T x^T`, `dX^T = W dY^T`, `dW^T = dY^T x`), which lets the GEMM read the
/// weight in place as the column-major operand instead of packing it: 10-30% faster at
/// `[128, 1024] x [1024, 1024]` on this project's CPU (docs/performance.md).
pub const WIDE_OUTPUT: usize = 256;

/// Input features per parallel partial product: enough work per task to amortise its
/// own `rows x outputs` buffer, enough tasks to keep every thread busy.
fn block(g: &DenseGeometry) -> usize {
    let tasks = 4 * rayon::current_num_threads();
    g.inputs.div_ceil(tasks).max(512)
}

/// `x W + b`, `[rows, outputs]`.
pub fn forward(g: &DenseGeometry, x: &[f32], weight: &[f32], bias: &[f32]) -> Vec<f32> {
    let (rows, n, k) = (g.rows, g.outputs, g.inputs);
    if n >= WIDE_OUTPUT {
        let mut y = Vec::with_capacity(rows * n);
        for _ in 0..rows {
            y.extend_from_slice(bias);
        }
        matmul_strided(
            (n, rows, k),
            &mut y,
            (1, n),
            true,
            weight,
            (1, n),
            x,
            (1, k),
            Parallelism::Rayon(0),
        );
        return y;
    }
    let block = block(g);
    let mut y = (0..k.div_ceil(block))
        .into_par_iter()
        .map(|i| {
            let (start, end) = (i * block, ((i + 1) * block).min(k));
            let mut partial = vec![0.0f32; rows * n];
            matmul(
                (rows, n, end - start),
                &mut partial,
                false,
                &x[start..],
                (k, 1),
                &weight[start * n..],
                (n, 1),
                Parallelism::None,
            );
            partial
        })
        .reduce(
            || vec![0.0f32; rows * n],
            |mut a, b| {
                a.iter_mut().zip(&b).for_each(|(a, b)| *a += b);
                a
            },
        );
    for row in y.chunks_mut(n) {
        row.iter_mut().zip(bias).for_each(|(v, b)| *v += b);
    }
    y
}

/// The gradient with respect to x: `dY W^T`, `[rows, inputs]`.
pub fn input_grad(g: &DenseGeometry, weight: &[f32], dy: &[f32]) -> Vec<f32> {
    let (rows, n, k) = (g.rows, g.outputs, g.inputs);
    let mut dx = zeros(rows * k);
    if n >= WIDE_OUTPUT {
        matmul_strided(
            (k, rows, n),
            &mut dx,
            (1, k),
            false,
            weight,
            (n, 1),
            dy,
            (1, n),
            Parallelism::Rayon(0),
        );
        return dx;
    }
    matmul(
        (rows, k, n),
        &mut dx,
        false,
        dy,
        (n, 1),
        weight,
        (1, n),
        Parallelism::Rayon(0),
    );
    dx
}

/// The gradients with respect to W (`x^T dY`, `[inputs, outputs]`) and b (column sums).
pub fn weight_and_bias_grad(g: &DenseGeometry, x: &[f32], dy: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let (rows, n, k) = (g.rows, g.outputs, g.inputs);
    let mut dw = zeros(k * n);
    if n >= WIDE_OUTPUT {
        matmul_strided(
            (n, k, rows),
            &mut dw,
            (1, n),
            false,
            dy,
            (1, n),
            x,
            (k, 1),
            Parallelism::Rayon(0),
        );
    } else {
        matmul(
            (k, n, rows),
            &mut dw,
            false,
            x,
            (1, k),
            dy,
            (n, 1),
            Parallelism::Rayon(0),
        );
    }
    let mut db = vec![0.0f32; n];
    for row in dy.chunks(n) {
        db.iter_mut().zip(row).for_each(|(d, v)| *d += v);
    }
    (dw, db)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(len: usize, seed: u32) -> Vec<f32> {
        (0..len)
            .map(|i| (((i as u32).wrapping_mul(2654435761) ^ seed) % 1000) as f32 / 500.0 - 1.0)
            .collect()
    }

    /// `x W + b` from the definition, in f64.
    fn naive(g: &DenseGeometry, x: &[f32], w: &[f32], b: &[f32]) -> Vec<f64> {
        let mut y = vec![0.0; g.rows * g.outputs];
        for r in 0..g.rows {
            for o in 0..g.outputs {
                let mut acc = f64::from(b[o]);
                for i in 0..g.inputs {
                    acc += f64::from(x[r * g.inputs + i]) * f64::from(w[i * g.outputs + o]);
                }
                y[r * g.outputs + o] = acc;
            }
        }
        y
    }

    fn geometries() -> [DenseGeometry; 4] {
        let g = |rows, inputs, outputs| DenseGeometry {
            rows,
            inputs,
            outputs,
        };
        // One block, several blocks with a ragged last one, a single output, and a wide
        // layer (the transposed products).
        [g(3, 7, 5), g(4, 3_001, 6), g(2, 1_100, 1), g(5, 33, 300)]
    }

    #[test]
    fn forward_matches_the_definition_across_blocks() {
        for g in geometries() {
            let x = values(g.rows * g.inputs, 1);
            let w = values(g.inputs * g.outputs, 2);
            let b = values(g.outputs, 3);
            for (a, e) in forward(&g, &x, &w, &b).iter().zip(naive(&g, &x, &w, &b)) {
                assert!((f64::from(*a) - e).abs() < 1e-3, "{g:?}: {a} vs {e}");
            }
        }
    }

    /// `sum(y * r)` is linear in each of x, W and b, so its gradients are exact: compare
    /// them with the sums written out.
    #[test]
    fn gradients_match_the_definition() {
        for g in geometries() {
            let x = values(g.rows * g.inputs, 4);
            let w = values(g.inputs * g.outputs, 5);
            let r = values(g.rows * g.outputs, 7);
            let dx = input_grad(&g, &w, &r);
            let (dw, db) = weight_and_bias_grad(&g, &x, &r);
            for row in 0..g.rows {
                for i in (0..g.inputs).step_by(13) {
                    let want: f64 = (0..g.outputs)
                        .map(|o| {
                            f64::from(r[row * g.outputs + o]) * f64::from(w[i * g.outputs + o])
                        })
                        .sum();
                    let got = f64::from(dx[row * g.inputs + i]);
                    assert!((got - want).abs() < 1e-3, "{g:?} dx: {got} vs {want}");
                }
            }
            for i in (0..g.inputs).step_by(11) {
                for o in 0..g.outputs {
                    let want: f64 = (0..g.rows)
                        .map(|row| {
                            f64::from(x[row * g.inputs + i]) * f64::from(r[row * g.outputs + o])
                        })
                        .sum();
                    let got = f64::from(dw[i * g.outputs + o]);
                    assert!((got - want).abs() < 1e-3, "{g:?} dW: {got} vs {want}");
                }
            }
            for o in 0..g.outputs {
                let want: f64 = (0..g.rows)
                    .map(|row| f64::from(r[row * g.outputs + o]))
                    .sum();
                assert!((f64::from(db[o]) - want).abs() < 1e-4, "{g:?} db");
            }
        }
    }
}
