//! Times one optimizer step and one soft update over the parameters of a Simoun agent's
//! critic side (twin critic of 1024 hidden units and the 39,200 x 50 feature head): the
//! fused host passes against burn's tensor ops, alternating, on flex.
//!
//! `cargo run --release -p simoun-sac --features flex --example optimizer_step -- [reps]`

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use simoun_nn::{TwinCritic, TwinCriticConfig};
use simoun_sac::{FusedAdam, Moments, soft_update};
use std::time::Instant;

#[derive(Module, Debug)]
struct CriticSide {
    head: Linear,
    critic: TwinCritic,
}

fn grads(m: &CriticSide, device: &Device) -> GradientsParams {
    let x = Tensor::<2>::ones([8, 39_200], device).mul_scalar(0.01);
    let state = m.head.forward(x);
    let action = Tensor::<2>::ones([8, 6], device);
    let (q1, q2) = m.critic.forward(state, action);
    GradientsParams::from_grads((q1 + q2).sum().backward(), m)
}

fn time(mut f: impl FnMut() -> f64, reps: usize) -> (f64, f64) {
    let mut t: Vec<f64> = (0..reps).map(|_| f()).collect();
    t.sort_by(f64::total_cmp);
    (t[0], t[reps / 2])
}

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("reps: a count"))
        .unwrap_or(11);
    let device = Device::flex().autodiff();
    let mut m = CriticSide {
        head: LinearConfig::new(39_200, 50).init(&device),
        critic: TwinCriticConfig::new(50, 6)
            .with_d_hidden(1024)
            .init(&device),
    };
    let moments = Moments {
        beta_1: 0.9,
        beta_2: 0.999,
        epsilon: 1e-8,
    };
    let mut optims: [(&str, ModuleOptimizer); 2] = [
        ("fused Adam", FusedAdam::new(moments).init()),
        ("burn Adam", AdamConfig::new().with_epsilon(1e-8).init()),
    ];
    println!("{} parameters", m.num_params());
    let mut results = vec![Vec::new(); 2];
    for _ in 0..reps {
        for (i, (_, o)) in optims.iter_mut().enumerate() {
            let g = grads(&m, &device);
            let start = Instant::now();
            m = o.step(1e-4, m, g);
            results[i].push(start.elapsed().as_secs_f64() * 1e3);
        }
    }
    for (i, (name, _)) in optims.iter().enumerate() {
        let mut t = results[i].clone();
        t.sort_by(f64::total_cmp);
        println!(
            "{name:12} best {:7.2} ms  median {:7.2} ms",
            t[0],
            t[reps / 2]
        );
    }
    let target = m.clone().no_grad();
    let (best, median) = time(
        || {
            let start = Instant::now();
            let t = soft_update(&m, target.clone(), 0.01);
            let e = start.elapsed().as_secs_f64() * 1e3;
            drop(t);
            e
        },
        reps,
    );
    println!("soft update  best {best:7.2} ms  median {median:7.2} ms");
}
