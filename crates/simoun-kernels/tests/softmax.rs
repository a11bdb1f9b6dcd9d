//! The host softmax equals burn's `softmax` over the last dimension, values and input
//! gradient, on every CPU backend, at the interaction's shape and a small one.

#![allow(deprecated)]

mod common;

use burn::tensor::activation::softmax;
use burn::tensor::{Device, Distribution, Tensor};
use common::to_vec;
use simoun_kernels::softmax::softmax_last_dim;

#[test]
fn values_and_gradients_equal_burns_softmax() {
    for device in [Device::flex(), Device::ndarray()] {
        let device = device.autodiff();
        device.seed(5);
        for shape in [[3, 1225, 49], [2, 4, 3]] {
            let x = Tensor::<3>::random(shape, Distribution::Normal(0.0, 3.0), &device);
            let r = Tensor::<3>::random(shape, Distribution::Normal(0.0, 1.0), &device);
            let run = |ours: bool| {
                let x = x.clone().require_grad();
                let y = if ours {
                    softmax_last_dim(x.clone())
                } else {
                    softmax(x.clone(), 2)
                };
                let grads = (y.clone() * r.clone()).sum().backward();
                (to_vec(y), to_vec(x.grad(&grads).unwrap()))
            };
            let (y, dx) = run(true);
            let (y_ref, dx_ref) = run(false);
            let case = format!("{:?} {shape:?}", device.clone().inner());
            for (what, got, want) in [("y", &y, &y_ref), ("dx", &dx, &dx_ref)] {
                for (i, (g, w)) in got.iter().zip(want.iter()).enumerate() {
                    assert!((g - w).abs() < 1e-5, "{case} {what}[{i}]: {g} vs {w}");
                }
            }
        }
    }
}
