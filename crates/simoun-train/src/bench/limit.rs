//! How far from the machine the update's heavy parts run: a large GEMM through the same
//! `gemm` library the host ops call, on all cores, gives the limit; the structure
//! attention (Eq. 4-5) and the encoder's convolutions are timed alone at the update's
//! shapes, and their counted FLOPs per second are printed as a fraction of it. A ratio to
//! PyTorch says nothing about the hardware; this one does.

use super::median;
use burn::tensor::{Device, Distribution, Tensor};
use simoun_kernels::conv::ConvChoice;
use simoun_kernels::host_gemm::{Parallelism, matmul};
use simoun_kernels::structure_attention::host::{StructureGeometry, backward, forward};
use simoun_nn::ConvTrunkConfig;
use std::time::Instant;

/// Side of the square GEMM that measures the limit (17 GFLOP: long enough to reach the
/// library's steady rate, short enough to repeat).
const GEMM_SIDE: usize = 2048;

/// Query and key channels, and value channels, of the paper's module on the encoder's
/// 32-channel maps (the value is the motion and appearance maps together).
const KEY_DIM: usize = 32;
const VALUE_CHANNELS: usize = 64;

/// One measured part: its median time and its rate.
#[derive(Debug, Clone, Copy)]
pub(super) struct Rate {
    /// Median milliseconds per call.
    pub ms: f64,
    /// Counted GFLOP per second.
    pub gflops: f64,
}

impl Rate {
    fn of(flops: f64, times_ms: Vec<f64>) -> Self {
        let ms = median(times_ms);
        Self {
            ms,
            gflops: flops / (ms * 1e6),
        }
    }
}

/// Median times of `repeats` calls of `f` after one untimed call.
fn timed(repeats: usize, mut f: impl FnMut()) -> Vec<f64> {
    f();
    (0..repeats.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect()
}

/// Deterministic values in `[-1, 1)`.
fn values(len: usize, seed: u32) -> Vec<f32> {
    (0..len)
        .map(|i| {
            let h = (i as u32).wrapping_mul(2_654_435_761) ^ seed.wrapping_mul(0x9e37_79b9);
            (h % 2000) as f32 / 1000.0 - 1.0
        })
        .collect()
}

/// The limit: a `2048^3` single-precision GEMM on `cores` threads through `gemm`.
pub(super) fn gemm_rate(cores: usize, repeats: usize) -> Rate {
    let n = GEMM_SIDE;
    let (a, b) = (values(n * n, 1), values(n * n, 2));
    let mut c = vec![0.0f32; n * n];
    let times = timed(repeats, || {
        matmul(
            (n, n, n),
            &mut c,
            false,
            &a,
            (n, 1),
            &b,
            (n, 1),
            Parallelism::Rayon(cores),
        );
    });
    Rate::of(2.0 * (n * n * n) as f64, times)
}

/// The structure attention at batch `batch` over `positions` query and key positions:
/// a tracked evaluation (forward keeping the maps, then backward) and an untracked
/// forward.
pub(super) fn structure_attention_rates(
    batch: usize,
    positions: usize,
    repeats: usize,
) -> (Rate, Rate) {
    let g = StructureGeometry {
        batch,
        key_frames: 2,
        key_dim: KEY_DIM,
        queries: positions,
        keys: positions,
        channels: VALUE_CHANNELS,
    };
    let q = values(batch * KEY_DIM * positions, 3);
    let keys = values(batch * 2 * KEY_DIM * positions, 4);
    let v = values(batch * VALUE_CHANNELS * positions, 5);
    let d_out = values(batch * VALUE_CHANNELS * positions, 6);
    let tracked = timed(repeats, || {
        let (_, maps) = forward(&g, &q, &keys, &v, 1.0, false, true);
        let maps = maps.expect("a tracked pass keeps its maps");
        std::hint::black_box(backward(&g, &q, &keys, &v, &maps, &d_out, 1.0, false));
    });
    let untracked = timed(repeats, || {
        std::hint::black_box(forward(&g, &q, &keys, &v, 1.0, false, false));
    });
    (
        Rate::of(g.forward_flops() + g.backward_flops(), tracked),
        Rate::of(g.forward_flops(), untracked),
    )
}

/// FLOPs of the trunk's convolutions forward and backward on `[batch, 9, size, size]`
/// frames: every layer's weight gradient, every input gradient but the frames'.
fn trunk_flops(config: &ConvTrunkConfig, batch: usize, size: usize) -> f64 {
    let c = config.channels;
    let (mut side, mut total) = (size, 0.0);
    for (layer, stride) in [
        2,
        config.later_stride,
        config.later_stride,
        config.later_stride,
    ]
    .into_iter()
    .enumerate()
    {
        let c_in = if layer == 0 { config.in_channels } else { c };
        side = (side - 3) / stride + 1;
        let products = (batch * c * side * side * c_in * 9) as f64;
        let passes = if layer == 0 { 2.0 } else { 3.0 };
        total += 2.0 * products * passes;
    }
    total
}

/// The conv trunk of one path (four 3x3 convs, ReLU) forward and backward at `batch`.
pub(super) fn trunk_rate(
    device: &Device,
    batch: usize,
    size: usize,
    repeats: usize,
    conv: ConvChoice,
) -> Rate {
    device.seed(0);
    let config = ConvTrunkConfig::new(9).with_conv(conv);
    let trunk = config.init(device);
    let x = Tensor::<4>::random(
        [batch, 9, size, size],
        Distribution::Uniform(0.0, 1.0),
        device,
    );
    let times = timed(repeats, || {
        let grads = trunk.forward(x.clone()).sum().backward();
        std::hint::black_box(grads);
    });
    Rate::of(trunk_flops(&config, batch, size), times)
}

/// Prints the limit and each part's rate as a fraction of it, at the update's largest
/// batch and its frame size, on the default training backend `device` with `conv`.
pub(super) fn print_limits(
    device: &Device,
    conv: ConvChoice,
    batch: usize,
    size: usize,
    repeats: usize,
    cores: usize,
) {
    let limit = gemm_rate(cores, repeats);
    let (h, w) = ConvTrunkConfig::new(9).output_size(size, size);
    let positions = h * w;
    let (tracked, untracked) = structure_attention_rates(batch, positions, repeats);
    let trunk = trunk_rate(device, batch, size, repeats, conv);
    println!("  ratio to the limit (counted FLOPs / time, against the GEMM on all cores):");
    println!(
        "  {:<58} {:>9} {:>10} {:>8}",
        "part", "ms", "GFLOP/s", "/ GEMM"
    );
    let line = |name: String, r: Rate| {
        println!(
            "  {name:<58} {:>9.1} {:>10.1} {:>8.2}",
            r.ms,
            r.gflops,
            r.gflops / limit.gflops
        );
    };
    line(
        format!("GEMM {GEMM_SIDE}^3 f32, {cores} threads (the limit)"),
        limit,
    );
    line(
        format!("structure attention b{batch}, {positions}x{positions}, forward + backward"),
        tracked,
    );
    line(
        format!("structure attention b{batch}, {positions}x{positions}, untracked forward"),
        untracked,
    );
    line(
        format!("one trunk's convs b{batch}, {size}x{size}, forward + backward"),
        trunk,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The trunk's counted FLOPs at DMControl's 84 x 84: layers of 41, 39, 37 and 35.
    #[test]
    fn trunk_flops_count_every_layer() {
        let config = ConvTrunkConfig::new(9);
        let products = |side: usize, c_in: usize| (32 * side * side * c_in * 9) as f64;
        let want = 2.0
            * (2.0 * products(41, 9)
                + 3.0 * (products(39, 32) + products(37, 32) + products(35, 32)));
        assert_eq!(trunk_flops(&config, 1, 84), want);
        assert_eq!(trunk_flops(&config, 4, 84), 4.0 * want);
    }
}
