//! The host convolution equals burn's `conv2d`, forward and both gradients, on every CPU
//! backend: a wrong index in im2col, col2im or a GEMM stride would break these.

#![allow(deprecated)]

mod common;

use burn::tensor::activation::relu;
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Distribution, Tensor};
use common::{assert_close, to_vec};
use simoun_kernels::conv::{
    ConvChoice, conv2d_padded, conv2d_valid, conv2d_valid_relu, host_conv_serves,
};

/// The default choice: the host op, with its direct kernels where the CPU has them.
const fn default_choice() -> ConvChoice {
    ConvChoice {
        implementation: simoun_kernels::ConvImplementation::Auto,
        direct_kernels: true,
    }
}

/// `(batch, c_in, h, w, c_out, kernel, stride)` as the encoder uses them, and odd ones.
/// The two encoder-sized ones span several blocks of columns (`conv::host` works on
/// 512 KB blocks of output rows).
const CASES: [(usize, usize, usize, usize, usize, usize, usize); 7] = [
    (2, 9, 84, 84, 32, 3, 2),
    (1, 32, 43, 43, 4, 3, 1),
    (4, 9, 21, 21, 8, 3, 2),
    (3, 8, 12, 11, 8, 3, 1),
    (2, 6, 17, 19, 5, 3, 2),
    (3, 8, 7, 7, 4, 1, 1),
    (2, 3, 9, 8, 2, 1, 2),
];

fn cpu_devices() -> Vec<Device> {
    vec![Device::flex(), Device::ndarray()]
}

fn check_gradients(device: Device, x_needs_grad: bool, rectify: bool) {
    let device = device.autodiff();
    device.seed(7);
    assert!(host_conv_serves(&device));
    for (b, c, h, w, o, k, s) in CASES {
        let x = Tensor::<4>::random([b, c, h, w], Distribution::Normal(0.0, 1.0), &device);
        let weight = Tensor::<4>::random([o, c, k, k], Distribution::Normal(0.0, 0.3), &device);
        // A small bias: both output signs occur even where a 1x1 kernel sees 3 inputs.
        let bias = Tensor::<1>::random([o], Distribution::Normal(0.0, 0.1), &device);
        let ho = (h - k) / s + 1;
        let wo = (w - k) / s + 1;
        let r = Tensor::<4>::random([b, o, ho, wo], Distribution::Normal(0.0, 1.0), &device);

        let run = |ours: bool| {
            let x = if x_needs_grad {
                x.clone().require_grad()
            } else {
                x.clone()
            };
            let weight = weight.clone().require_grad();
            let bias = bias.clone().require_grad();
            let y = match (ours, rectify) {
                (true, false) => {
                    conv2d_valid(x.clone(), weight.clone(), bias.clone(), s, default_choice())
                }
                (true, true) => {
                    conv2d_valid_relu(x.clone(), weight.clone(), bias.clone(), s, default_choice())
                }
                (false, _) => {
                    let options = ConvOptions::new([s, s], [0, 0], [1, 1], 1);
                    let y = conv2d(x.clone(), weight.clone(), Some(bias.clone()), options);
                    if rectify { relu(y) } else { y }
                }
            };
            let grads = (y.clone() * r.clone()).sum().backward();
            let dx = x.grad(&grads).map(to_vec);
            (
                to_vec(y),
                dx,
                to_vec(weight.grad(&grads).unwrap()),
                to_vec(bias.grad(&grads).unwrap()),
            )
        };
        let (y, dx, dw, db) = run(true);
        let (y_ref, dx_ref, dw_ref, db_ref) = run(false);
        let case = format!(
            "{:?} {b}x{c}x{h}x{w} -> {o}, k{k} s{s}, relu {rectify}",
            device.clone().inner()
        );
        if rectify {
            // Both signs occur, so the mask matters.
            assert!(
                y_ref.contains(&0.0) && y_ref.iter().any(|v| *v > 0.0),
                "{case}"
            );
        }
        assert_close(&format!("{case} y"), &y, &y_ref);
        assert_close(&format!("{case} dW"), &dw, &dw_ref);
        assert_close(&format!("{case} db"), &db, &db_ref);
        match (dx, dx_ref) {
            (Some(dx), Some(dx_ref)) => assert_close(&format!("{case} dx"), &dx, &dx_ref),
            (None, None) => assert!(!x_needs_grad),
            (a, b) => panic!("{case}: dx present {} vs {}", a.is_some(), b.is_some()),
        }
    }
}

#[test]
fn gradients_equal_burns_conv2d() {
    for device in cpu_devices() {
        check_gradients(device, true, false);
    }
}

#[test]
fn fused_relu_gradients_equal_burns_conv2d_then_relu() {
    for device in cpu_devices() {
        check_gradients(device, true, true);
    }
}

#[test]
fn weight_gradients_without_an_input_gradient() {
    for device in cpu_devices() {
        check_gradients(device, false, false);
    }
}

#[test]
fn forward_without_autodiff_equals_burns_conv2d() {
    for device in cpu_devices() {
        device.seed(3);
        for (b, c, h, w, o, k, s) in CASES {
            let x = Tensor::<4>::random([b, c, h, w], Distribution::Normal(0.0, 1.0), &device);
            let weight = Tensor::<4>::random([o, c, k, k], Distribution::Normal(0.0, 0.3), &device);
            let bias = Tensor::<1>::random([o], Distribution::Normal(0.0, 1.0), &device);
            let options = ConvOptions::new([s, s], [0, 0], [1, 1], 1);
            let want = to_vec(conv2d(
                x.clone(),
                weight.clone(),
                Some(bias.clone()),
                options,
            ));
            let got = to_vec(conv2d_valid(
                x.clone(),
                weight.clone(),
                bias.clone(),
                s,
                default_choice(),
            ));
            assert_close("forward", &got, &want);
            let rectified = to_vec(conv2d_valid_relu(x, weight, bias, s, default_choice()));
            let want: Vec<f32> = want.iter().map(|v| v.max(0.0)).collect();
            assert_close("forward relu", &rectified, &want);
        }
    }
}

#[test]
fn padded_conv_equals_burns_padded_conv2d() {
    for device in cpu_devices() {
        let device = device.autodiff();
        device.seed(9);
        // The random-conv augmentation's shape (3 -> 3, 3x3, pad 1) and wider padding.
        for (b, c, h, w, o, k, p) in [(4, 3, 12, 10, 3, 3, 1), (2, 4, 7, 9, 5, 3, 2)] {
            let x = Tensor::<4>::random([b, c, h, w], Distribution::Normal(0.0, 1.0), &device);
            let weight = Tensor::<4>::random([o, c, k, k], Distribution::Normal(0.0, 0.3), &device);
            let bias = Tensor::<1>::random([o], Distribution::Normal(0.0, 1.0), &device);
            let r = Tensor::<4>::random(
                [b, o, h + 2 * p - k + 1, w + 2 * p - k + 1],
                Distribution::Normal(0.0, 1.0),
                &device,
            );
            let run = |ours: bool| {
                let (x, weight, bias) = (
                    x.clone().require_grad(),
                    weight.clone().require_grad(),
                    bias.clone().require_grad(),
                );
                let y = if ours {
                    conv2d_padded(x.clone(), weight.clone(), bias.clone(), p, default_choice())
                } else {
                    let options = ConvOptions::new([1, 1], [p, p], [1, 1], 1);
                    conv2d(x.clone(), weight.clone(), Some(bias.clone()), options)
                };
                let grads = (y.clone() * r.clone()).sum().backward();
                [
                    to_vec(y),
                    to_vec(x.grad(&grads).unwrap()),
                    to_vec(weight.grad(&grads).unwrap()),
                    to_vec(bias.grad(&grads).unwrap()),
                ]
            };
            let (ours, reference) = (run(true), run(false));
            let case = format!(
                "{:?} {b}x{c}x{h}x{w} -> {o}, k{k} pad {p}",
                device.clone().inner()
            );
            for (part, (a, e)) in ["y", "dx", "dW", "db"]
                .iter()
                .zip(ours.iter().zip(&reference))
            {
                assert_close(&format!("{case} {part}"), a, e);
            }
        }
    }
}
