//! Orthogonal weights and zero biases (Fig. A1), as DrQ-v2 and CURL initialise them; and
//! PyTorch's default initialisation, which SPR keeps ([`default_conv`], [`default_linear`]).
//!
//! The orthogonalisation runs on the host (modified Gram-Schmidt in f64): burn's
//! `Initializer::Orthogonal` performs its QR with tensor ops, which takes minutes for the
//! 39,200 x 50 head of an 84x84 encoder.

use crate::valid_conv::ValidConv2d;
use burn::module::Param;
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::{Device, Distribution, Tensor, TensorData};

/// The ReLU gain `sqrt(2)` used for conv layers followed by ReLU.
pub const RELU_GAIN: f64 = std::f64::consts::SQRT_2;

/// A `[rows, cols]` matrix (row-major) with orthonormal rows or columns (whichever are
/// fewer), times `gain`: PyTorch's `orthogonal_` on a tensor flattened to `rows x rows'`.
/// The Gaussian draw comes from `device`'s generator, so `Device::seed` reproduces it.
pub fn orthogonal_matrix(rows: usize, cols: usize, gain: f64, device: &Device) -> Vec<f32> {
    let draw: Vec<f32> = Tensor::<2>::random([rows, cols], Distribution::Normal(0.0, 1.0), device)
        .into_data()
        .try_to_vec::<f32>()
        .expect("f32 draw");
    // Orthonormalise the vectors of length `len` along the longer side.
    let (count, len) = if rows >= cols {
        (cols, rows)
    } else {
        (rows, cols)
    };
    let at = |v: usize, i: usize| {
        if rows >= cols {
            i * cols + v
        } else {
            v * cols + i
        }
    };
    let mut vectors: Vec<Vec<f64>> = (0..count)
        .map(|v| (0..len).map(|i| f64::from(draw[at(v, i)])).collect())
        .collect();
    for v in 0..count {
        for u in 0..v {
            let dot = dot(&vectors[v], &vectors[u]);
            let (head, tail) = vectors.split_at_mut(v);
            for (x, y) in tail[0].iter_mut().zip(&head[u]) {
                *x -= dot * y;
            }
        }
        let norm = dot(&vectors[v], &vectors[v]).sqrt();
        for x in &mut vectors[v] {
            *x /= norm;
        }
    }
    let mut out = vec![0.0f32; rows * cols];
    for (v, vector) in vectors.iter().enumerate() {
        for (i, x) in vector.iter().enumerate() {
            out[at(v, i)] = (x * gain) as f32;
        }
    }
    out
}

/// `a . b` in 8 interleaved partial sums: summed in order, each add waits for the last,
/// and the Gram-Schmidt of a 1024-wide layer took most of a second.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut lanes = [0.0f64; 8];
    let (a_chunks, a_rest) = a.as_chunks::<8>();
    let (b_chunks, b_rest) = b.as_chunks::<8>();
    for (x, y) in a_chunks.iter().zip(b_chunks) {
        for ((l, x), y) in lanes.iter_mut().zip(x).zip(y) {
            *l += x * y;
        }
    }
    let rest: f64 = a_rest.iter().zip(b_rest).map(|(x, y)| x * y).sum();
    lanes.iter().sum::<f64>() + rest
}

fn orthogonal<const D: usize>(shape: [usize; D], gain: f64, device: &Device) -> Param<Tensor<D>> {
    let rows = shape[0];
    let cols = shape.iter().product::<usize>() / rows;
    let values = orthogonal_matrix(rows, cols, gain, device);
    Param::from_tensor(Tensor::from_data(TensorData::new(values, shape), device))
}

/// A linear layer with an orthogonal weight (gain 1) and a zero bias.
pub fn linear(d_input: usize, d_output: usize, device: &Device) -> Linear {
    let mut layer = LinearConfig::new(d_input, d_output).init(device);
    layer.weight = orthogonal([d_input, d_output], 1.0, device);
    layer.bias = Some(Param::from_tensor(Tensor::zeros([d_output], device)));
    layer
}

/// A `k x k` convolution with an orthogonal weight (ReLU gain), zero bias, no padding.
pub fn conv(
    c_in: usize,
    c_out: usize,
    kernel: usize,
    stride: usize,
    device: &Device,
) -> ValidConv2d {
    let weight = orthogonal([c_out, c_in, kernel, kernel], RELU_GAIN, device).val();
    ValidConv2d::new(weight, Tensor::zeros([c_out], device), stride)
}

/// A conv layer as `torch.nn.Conv2d` initialises it: weights and biases uniform in
/// `±1/sqrt(c_in k k)` (its Kaiming-uniform with `a = sqrt(5)`), no padding.
pub fn default_conv(
    c_in: usize,
    c_out: usize,
    kernel: usize,
    stride: usize,
    device: &Device,
) -> ValidConv2d {
    let bound = 1.0 / ((c_in * kernel * kernel) as f64).sqrt();
    let uniform = Distribution::Uniform(-bound, bound);
    ValidConv2d::new(
        Tensor::random([c_out, c_in, kernel, kernel], uniform, device),
        Tensor::random([c_out], uniform, device),
        stride,
    )
}

/// A linear layer as `torch.nn.Linear` initialises it (weights and biases uniform in
/// `±1/sqrt(d_input)`), its parameters made at once: burn's lazily initialised ones would
/// not keep their identity through a checkpoint, and with it their Adam state.
pub fn default_linear(d_input: usize, d_output: usize, device: &Device) -> Linear {
    let bound = 1.0 / (d_input as f64).sqrt();
    let uniform = Distribution::Uniform(-bound, bound);
    let mut layer = LinearConfig::new(d_input, d_output).init(device);
    layer.weight = Param::from_tensor(Tensor::random([d_input, d_output], uniform, device));
    layer.bias = Some(Param::from_tensor(Tensor::random(
        [d_output],
        uniform,
        device,
    )));
    layer
}

/// A layer norm over `d` features (gain 1, bias 0), its parameters made at once. burn
/// makes them lazily, and every clone of a lazy parameter shares its pending state: the
/// momentum copy that `clone().no_grad()` makes of an encoder then marked the online
/// copy's gain and bias as untrainable too, and they stayed at 1 and 0 (issue 41).
pub fn layer_norm(d: usize, device: &Device) -> LayerNorm {
    let mut norm = LayerNormConfig::new(d).init(device);
    norm.gamma = Param::from_tensor(Tensor::ones([d], device));
    norm.beta = Some(Param::from_tensor(Tensor::zeros([d], device)));
    norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orthogonal_matrices_have_orthonormal_short_side() {
        let device = Device::flex();
        for (rows, cols) in [(50, 7), (7, 50), (12, 12)] {
            let m = orthogonal_matrix(rows, cols, 1.0, &device);
            let short = rows.min(cols);
            let get = |v: usize, i: usize| {
                if rows >= cols {
                    m[i * cols + v]
                } else {
                    m[v * cols + i]
                }
            };
            for a in 0..short {
                for b in 0..short {
                    let dot: f32 = (0..rows.max(cols)).map(|i| get(a, i) * get(b, i)).sum();
                    let want = if a == b { 1.0 } else { 0.0 };
                    assert!(
                        (dot - want).abs() < 1e-5,
                        "{rows}x{cols}: <{a},{b}> = {dot}"
                    );
                }
            }
        }
    }
}
