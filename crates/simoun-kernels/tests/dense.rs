//! The host dense layer equals burn's `linear`, forward and all three gradients, on every
//! CPU backend, for the FC head's long input, the MLP heads' wide layers and small shapes.

#![allow(deprecated)]

mod common;

use burn::tensor::module::linear;
use burn::tensor::{Device, Distribution, Tensor};
use common::{assert_close, to_vec};
use simoun_kernels::dense::dense;

/// `(rows, inputs, outputs)`: a head at DMControl size, a ragged split, a tiny layer, the
/// MLP heads' hidden layer (wide: the transposed products) and their first layer on a
/// state vector.
const CASES: [(usize, usize, usize); 5] = [
    (4, 39_200, 50),
    (3, 5_001, 7),
    (2, 3, 2),
    (128, 1024, 1024),
    (128, 30, 1024),
];

#[test]
fn forward_and_gradients_equal_burns_linear() {
    for device in [Device::flex(), Device::ndarray()] {
        let device = device.autodiff();
        device.seed(11);
        for (b, k, n) in CASES {
            let x = Tensor::<2>::random([b, k], Distribution::Normal(0.0, 1.0), &device);
            let w = Tensor::<2>::random([k, n], Distribution::Normal(0.0, 0.02), &device);
            let bias = Tensor::<1>::random([n], Distribution::Normal(0.0, 1.0), &device);
            let r = Tensor::<2>::random([b, n], Distribution::Normal(0.0, 1.0), &device);
            let run = |ours: bool| {
                let (x, w, bias) = (
                    x.clone().require_grad(),
                    w.clone().require_grad(),
                    bias.clone().require_grad(),
                );
                let y = if ours {
                    dense(x.clone(), w.clone(), bias.clone())
                } else {
                    linear(x.clone(), w.clone(), Some(bias.clone()))
                };
                let grads = (y.clone() * r.clone()).sum().backward();
                [
                    to_vec(y),
                    to_vec(x.grad(&grads).unwrap()),
                    to_vec(w.grad(&grads).unwrap()),
                    to_vec(bias.grad(&grads).unwrap()),
                ]
            };
            let ours = run(true);
            let reference = run(false);
            let case = format!("{:?} {b}x{k} -> {n}", device.clone().inner());
            for (part, (o, r)) in ["y", "dx", "dW", "db"]
                .iter()
                .zip(ours.iter().zip(&reference))
            {
                assert_close(&format!("{case} {part}"), o, r);
            }
            // Without autodiff, the same forward values.
            let plain = to_vec(dense(
                x.clone().inner(),
                w.clone().inner(),
                bias.clone().inner(),
            ));
            assert_close(&format!("{case} y without autodiff"), &plain, &reference[0]);
        }
    }
}
