//! The host attention equals burn's composition (transposed matmul, scale, softmax,
//! matmul), values and the gradients of queries, keys and values, on every CPU backend,
//! at the interaction's shape and at a small odd one.

#![allow(deprecated)]

mod common;

use burn::tensor::activation::softmax;
use burn::tensor::{Device, Distribution, Tensor};
use common::{assert_close, to_vec};
use simoun_kernels::attention::attention;

#[test]
fn values_and_gradients_equal_burns_composition() {
    for device in [Device::flex(), Device::ndarray()] {
        let device = device.autodiff();
        device.seed(9);
        // (batch, key channels, queries, keys, value channels): DMControl's 35 x 35 map
        // against 7 x 7 pooled keys, and a small odd case.
        for (b, d, n, m, c) in [(3, 16, 1225, 49, 32), (2, 3, 5, 4, 2)] {
            let normal = |shape: [usize; 3]| {
                Tensor::<3>::random(shape, Distribution::Normal(0.0, 1.0), &device)
            };
            let (q, k, v) = (normal([b, d, n]), normal([b, d, m]), normal([b, c, m]));
            let r = normal([b, c, n]);
            let scale = 1.0 / (d as f64).sqrt();
            let run = |ours: bool| {
                let (q, k, v) = (
                    q.clone().require_grad(),
                    k.clone().require_grad(),
                    v.clone().require_grad(),
                );
                let out = if ours {
                    attention(q.clone(), k.clone(), v.clone(), scale)
                } else {
                    let p = softmax(
                        q.clone()
                            .swap_dims(1, 2)
                            .matmul(k.clone())
                            .mul_scalar(scale),
                        2,
                    );
                    v.clone().matmul(p.swap_dims(1, 2))
                };
                let grads = (out.clone() * r.clone()).sum().backward();
                [
                    to_vec(out),
                    to_vec(q.grad(&grads).unwrap()),
                    to_vec(k.grad(&grads).unwrap()),
                    to_vec(v.grad(&grads).unwrap()),
                ]
            };
            let (ours, reference) = (run(true), run(false));
            let case = format!("{:?} {:?}", device.clone().inner(), (b, d, n, m, c));
            for (i, what) in ["output", "dq", "dk", "dv"].iter().enumerate() {
                assert!(
                    reference[i].iter().any(|x| x.abs() > 1e-3),
                    "{case} {what} is not trivial"
                );
                assert_close(&format!("{case} {what}"), &ours[i], &reference[i]);
            }
        }
    }
}
