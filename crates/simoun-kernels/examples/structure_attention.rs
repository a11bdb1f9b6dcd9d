//! Times the host structure attention (Eq. 4-5) at the paper's module shape (two key
//! frames over DMControl's 35 x 35 = 1225 positions, 32 query/key channels, 64 value
//! channels), forward (keeping the maps) and backward, printing milliseconds and GFLOP/s,
//! so a change to `simoun_kernels::structure_attention::host` can be judged on its own
//! before `cargo xtask bench update` prints its ratio to the GEMM limit.
//!
//! `cargo run --release --example structure_attention -- [batch] [repeats]`

use simoun_kernels::structure_attention::host::{StructureGeometry, backward, forward};
use std::time::Instant;

fn values(len: usize, seed: u32) -> Vec<f32> {
    (0..len)
        .map(|i| {
            let h = (i as u32).wrapping_mul(2_654_435_761) ^ seed.wrapping_mul(0x9e37_79b9);
            (h % 2000) as f32 / 1000.0 - 1.0
        })
        .collect()
}

/// Best milliseconds of `repeats` runs of `f` after one warm-up.
fn time(repeats: usize, mut f: impl FnMut()) -> f64 {
    f();
    (0..repeats.max(1))
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .fold(f64::MAX, f64::min)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let batch: usize = args.next().map_or(16, |a| a.parse().expect("batch"));
    let repeats: usize = args.next().map_or(3, |a| a.parse().expect("repeats"));
    let g = StructureGeometry {
        batch,
        key_frames: 2,
        key_dim: 32,
        queries: 1225,
        keys: 1225,
        channels: 64,
    };
    let q = values(batch * 32 * 1225, 1);
    let keys = values(batch * 2 * 32 * 1225, 2);
    let v = values(batch * 64 * 1225, 3);
    let d_out = values(batch * 64 * 1225, 4);
    let mut maps = Vec::new();
    let fwd = time(repeats, || {
        maps = forward(&g, &q, &keys, &v, 1.0, false, true)
            .1
            .expect("maps");
    });
    let bwd = time(repeats, || {
        std::hint::black_box(backward(&g, &q, &keys, &v, &maps, &d_out, 1.0, false));
    });
    let untracked = time(repeats, || {
        std::hint::black_box(forward(&g, &q, &keys, &v, 1.0, false, false));
    });
    let rate = |flops: f64, ms: f64| flops / (ms * 1e6);
    println!(
        "structure attention b{batch}, 1225 x 1225, K = 2, D = 32, C = 64 (best of {repeats})"
    );
    println!(
        "  forward, maps kept  {fwd:>9.1} ms {:>7.1} GFLOP/s",
        rate(g.forward_flops(), fwd)
    );
    println!(
        "  backward            {bwd:>9.1} ms {:>7.1} GFLOP/s",
        rate(g.backward_flops(), bwd)
    );
    println!(
        "  untracked forward   {untracked:>9.1} ms {:>7.1} GFLOP/s",
        rate(g.forward_flops(), untracked)
    );
}
