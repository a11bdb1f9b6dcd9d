//! Times the host convolution's three passes on the encoder's layer shapes (Fig. A1:
//! 9x84x84 input, a stride-2 conv then three stride-1 convs, 32 channels, 3x3), printing
//! milliseconds and GFLOP/s per pass, so a change to `simoun_kernels::conv::host` can be
//! judged on its own before `cargo xtask bench update` judges the whole update.
//!
//! `cargo run --release -p simoun-kernels --example conv_layers -- [batch] [repeats] [gemm]`
//! (`gemm`: the GEMM paths only, the direct AVX-512 kernels switched off).

use simoun_kernels::conv::direct_kernels_available;
use simoun_kernels::conv::host::{self, ConvGeometry};
use std::time::Instant;

fn values(len: usize) -> Vec<f32> {
    (0..len)
        .map(|i| ((i as u32).wrapping_mul(2_654_435_761) % 1000) as f32 / 500.0 - 1.0)
        .collect()
}

/// Best milliseconds of `repeats` runs of `f` after one warm-up (the least disturbed run:
/// this machine's neighbours add +-20% to single runs).
fn time(repeats: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut ms: Vec<f64> = (0..repeats)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    ms[0]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let batch: usize = args
        .next()
        .map_or(64, |a| a.parse().expect("batch: an integer"));
    let repeats: usize = args
        .next()
        .map_or(5, |a| a.parse().expect("repeats: an integer"));
    let direct = args.next().as_deref() != Some("gemm");
    let layers = [
        (3, 84, 2),
        (6, 84, 2),
        (9, 84, 2),
        (32, 41, 1),
        (32, 39, 1),
        (32, 37, 1),
    ];
    println!(
        "host conv, batch {batch}, best of {repeats}, direct kernels {}",
        if direct && direct_kernels_available() {
            "on"
        } else {
            "off"
        }
    );
    println!("  layer                 pass          ms   GFLOP/s");
    let mut total = 0.0;
    for (c_in, size, stride) in layers {
        let g = ConvGeometry {
            batch,
            c_in,
            h_in: size,
            w_in: size,
            c_out: 32,
            kernel: 3,
            stride,
            padding: 0,
            direct,
        };
        let x = values(batch * c_in * size * size);
        let w = values(32 * c_in * 9);
        let b = values(32);
        let dy = values(batch * 32 * g.h_out() * g.w_out());
        // The encoder's convs all fuse the ReLU, so the backward passes mask by its output.
        let y = host::forward(&g, &x, &w, &b, true);
        let gflop = 2.0 * (batch * 32 * c_in * 9 * g.h_out() * g.w_out()) as f64 / 1e9;
        let name = format!("{c_in}x{size}x{size} s{stride}");
        let mut report = |pass: &str, ms: f64| {
            total += ms;
            println!(
                "  {name:<20}  {pass:<10} {ms:>7.2}   {:>7.1}",
                gflop / ms * 1e3
            );
        };
        report(
            "forward",
            time(repeats, || drop(host::forward(&g, &x, &w, &b, true))),
        );
        if c_in == 32 {
            report(
                "input grad",
                time(repeats, || drop(host::input_grad(&g, &w, &dy, Some(&y)))),
            );
        }
        report(
            "weight grad",
            time(repeats, || {
                drop(host::weight_and_bias_grad(&g, &x, &dy, Some(&y)))
            }),
        );
    }
    println!("  total {total:.2} ms");
}
