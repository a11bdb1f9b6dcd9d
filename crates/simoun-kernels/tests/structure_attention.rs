//! The host structure attention (Eq. 4-5) equals burn's composition, values and the
//! gradients of queries, every key frame and values, on every CPU backend, at DMControl's
//! full-resolution shape and at a small odd one.

#![allow(deprecated)]

mod common;

use burn::tensor::{Device, Distribution, Tensor};
use common::{assert_close, to_vec};
use simoun_kernels::structure_attention::{structure_attention, structure_attention_composed};

#[test]
fn values_and_gradients_equal_burns_composition() {
    for device in [Device::flex(), Device::ndarray()] {
        let device = device.autodiff();
        device.seed(11);
        // (batch, key frames, key channels, queries, keys, value channels): two key frames
        // over DMControl's 35 x 35 map, and a small odd case with three key frames and
        // fewer keys than queries.
        for (b, nk, d, n, m, c, scale) in [(2, 2, 8, 1225, 1225, 16, 1.0), (2, 3, 3, 5, 4, 2, 0.5)]
        {
            let normal = |shape: Vec<usize>| {
                Tensor::<3>::random(
                    [shape[0], shape[1], shape[2]],
                    Distribution::Normal(0.0, 1.0),
                    &device,
                )
            };
            let q = normal(vec![b, d, n]);
            let keys = Tensor::<4>::random([b, nk, d, m], Distribution::Normal(0.0, 1.0), &device);
            let v = normal(vec![b, c, m]);
            let r = normal(vec![b, c, n]);
            let run = |ours: bool| {
                let (q, keys, v) = (
                    q.clone().require_grad(),
                    keys.clone().require_grad(),
                    v.clone().require_grad(),
                );
                let out = if ours {
                    structure_attention(q.clone(), keys.clone(), v.clone(), scale)
                } else {
                    structure_attention_composed(q.clone(), keys.clone(), v.clone(), scale)
                };
                let grads = (out.clone() * r.clone()).sum().backward();
                [
                    to_vec(out),
                    to_vec(q.grad(&grads).unwrap()),
                    to_vec(keys.grad(&grads).unwrap()),
                    to_vec(v.grad(&grads).unwrap()),
                ]
            };
            let (ours, reference) = (run(true), run(false));
            let case = format!("{:?} {:?}", device.clone().inner(), (b, nk, d, n, m, c));
            for (i, what) in ["output", "dq", "dkeys", "dv"].iter().enumerate() {
                let scale = reference[i].iter().fold(0.0f32, |a, x| a.max(x.abs()));
                assert!(scale > 1e-6, "{case} {what} is not trivial");
                // Gradients through two softmaxes are small: compare relative to them.
                let normalised = |v: &[f32]| v.iter().map(|x| x / scale).collect::<Vec<_>>();
                assert_close(
                    &format!("{case} {what}"),
                    &normalised(&ours[i]),
                    &normalised(&reference[i]),
                );
            }
        }
    }
}

#[test]
fn an_untracked_pass_gives_the_tracked_values() {
    let device = Device::flex().autodiff();
    device.seed(3);
    let q = Tensor::<3>::random([2, 4, 30], Distribution::Normal(0.0, 1.0), &device);
    let keys = Tensor::<4>::random([2, 2, 4, 30], Distribution::Normal(0.0, 1.0), &device);
    let v = Tensor::<3>::random([2, 6, 30], Distribution::Normal(0.0, 1.0), &device);
    let tracked = structure_attention(q.clone().require_grad(), keys.clone(), v.clone(), 1.0);
    let untracked = structure_attention(q, keys, v, 1.0);
    assert_eq!(to_vec(tracked), to_vec(untracked));
}
