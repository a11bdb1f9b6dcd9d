//! The fused Adam is burn's Adam: same parameters after several steps, and optimizer
//! records that either one loads and continues from.

#![allow(deprecated)]

mod common;

use burn::nn::{Linear, LinearConfig};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use common::params;
use simoun_sac::{FusedAdam, Moments};

const MOMENTS: Moments = Moments {
    beta_1: 0.9,
    beta_2: 0.999,
    epsilon: 1e-8,
};

fn burn_adam() -> ModuleOptimizer {
    AdamConfig::new()
        .with_beta_1(MOMENTS.beta_1)
        .with_beta_2(MOMENTS.beta_2)
        .with_epsilon(MOMENTS.epsilon)
        .init()
}

/// A layer of 300 x 200 weights: more than one of the fused pass's chunks.
fn layer(device: &Device) -> Linear {
    device.seed(3);
    LinearConfig::new(300, 200).init(device)
}

/// One step on a loss whose gradient differs from parameter to parameter and from step
/// to step (so the moments matter).
fn step(optim: &mut ModuleOptimizer, m: Linear, k: usize, device: &Device) -> Linear {
    let x = Tensor::<2>::from_floats([[0.0; 300]; 4], device)
        .add_scalar(0.01)
        .cumsum(1)
        .mul_scalar((k + 1) as f64);
    let y = m.forward(x);
    let loss = (y.clone() * y).sum().sin();
    let grads = GradientsParams::from_grads(loss.backward(), &m);
    optim.step(1e-2, m, grads)
}

fn assert_close(what: &str, a: &[f32], b: &[f32]) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= 1e-5 * x.abs().max(1.0),
            "{what}: element {i}: {x} vs {y}"
        );
    }
}

#[test]
fn fused_adam_takes_the_same_steps_as_burns_adam() {
    for device in [Device::flex().autodiff(), Device::ndarray().autodiff()] {
        let start = layer(&device);
        let (mut fused, mut reference) = (FusedAdam::new(MOMENTS).init(), burn_adam());
        let (mut a, mut b) = (start.clone(), start.clone());
        for k in 0..5 {
            a = step(&mut fused, a, k, &device);
            b = step(&mut reference, b, k, &device);
        }
        let (pa, pb, p0) = (params(&a), params(&b), params(&start));
        assert_close(&format!("{device:?}"), &pa, &pb);
        let moved = pa
            .iter()
            .zip(&p0)
            .filter(|(x, y)| (*x - *y).abs() > 1e-3)
            .count();
        assert!(moved > pa.len() / 2, "the steps moved the parameters");
    }
}

#[test]
fn fused_adam_runs_on_the_cpu_backends_of_this_build() {
    assert_eq!(
        FusedAdam::runs_fused(&Device::flex().autodiff()),
        cfg!(feature = "flex")
    );
    assert_eq!(
        FusedAdam::runs_fused(&Device::ndarray()),
        cfg!(feature = "ndarray")
    );
}

#[test]
fn adam_records_load_across_the_fused_and_burns_optimizer() {
    let device = Device::flex().autodiff();
    let start = layer(&device);
    // Two steps with one optimizer, then its record continues in the other: the same
    // parameters as two more steps without the hand-over.
    let fused = || FusedAdam::new(MOMENTS).init();
    for (mut first, second) in [(fused(), burn_adam()), (burn_adam(), fused())] {
        let mut m = start.clone();
        for k in 0..2 {
            m = step(&mut first, m, k, &device);
        }
        let mut fresh = second.clone();
        let mut handed = second.from_bytes(first.into_bytes().unwrap()).unwrap();
        let (mut x, mut y, mut z) = (m.clone(), m.clone(), m);
        for k in 2..4 {
            x = step(&mut first, x, k, &device);
            y = step(&mut handed, y, k, &device);
            z = step(&mut fresh, z, k, &device);
        }
        assert_close("after the hand-over", &params(&x), &params(&y));
        assert!(
            params(&z)
                .iter()
                .zip(params(&y))
                .any(|(a, b)| (a - b).abs() > 1e-3),
            "the record carried the moments (a fresh optimizer steps differently)"
        );
    }
}
