//! The host structure attention (Eq. 4-5) equals burn's composition, values and the
//! gradients of queries, every key frame and values, on every CPU backend, at DMControl's
//! full-resolution shape and at a small odd one, for both readings of the outer softmax.

#![allow(deprecated)]

mod common;

use burn::tensor::{Device, Distribution, Tensor};
use common::{assert_close, to_vec};
use simoun_kernels::structure_attention::{
    OuterNorm, SoftmaxAxis, structure_attention, structure_attention_composed,
    structure_attention_one_map, structure_map,
};

/// The output of `op` on `q`, `keys`, `v` and the gradients of `sum(out * r)` with
/// respect to each, as host values: `[output, dq, dkeys, dv]`.
fn values_and_gradients(
    op: impl Fn(Tensor<3>, Tensor<4>, Tensor<3>) -> Tensor<3>,
    [q, v, r]: [&Tensor<3>; 3],
    keys: &Tensor<4>,
) -> [Vec<f32>; 4] {
    let (q, keys, v) = (
        q.clone().require_grad(),
        keys.clone().require_grad(),
        v.clone().require_grad(),
    );
    let out = op(q.clone(), keys.clone(), v.clone());
    let grads = (out.clone() * r.clone()).sum().backward();
    [
        to_vec(out),
        to_vec(q.grad(&grads).unwrap()),
        to_vec(keys.grad(&grads).unwrap()),
        to_vec(v.grad(&grads).unwrap()),
    ]
}

/// Each of `ours` equals `reference`'s within [`assert_close`], relative to the reference's
/// largest magnitude (gradients through two softmaxes are small), none of them trivial.
fn assert_same_values_and_gradients(case: &str, ours: &[Vec<f32>; 4], reference: &[Vec<f32>; 4]) {
    for (i, what) in ["output", "dq", "dkeys", "dv"].iter().enumerate() {
        let scale = reference[i].iter().fold(0.0f32, |a, x| a.max(x.abs()));
        assert!(scale > 1e-6, "{case} {what} is not trivial");
        let normalised = |v: &[f32]| v.iter().map(|x| x / scale).collect::<Vec<_>>();
        assert_close(
            &format!("{case} {what}"),
            &normalised(&ours[i]),
            &normalised(&reference[i]),
        );
    }
}

#[test]
fn values_and_gradients_equal_burns_composition() {
    for device in [Device::flex(), Device::ndarray()] {
        let device = device.autodiff();
        device.seed(11);
        // (batch, key frames, key channels, queries, keys, value channels): two key frames
        // over DMControl's 35 x 35 map, and a small odd case with three key frames and
        // fewer keys than queries.
        for (b, nk, d, n, m, c, scale, outer) in [
            (2, 2, 8, 1225, 1225, 16, 1.0, OuterNorm::Softmax),
            (2, 3, 3, 5, 4, 2, 0.5, OuterNorm::Softmax),
            (2, 2, 8, 1225, 1225, 16, 1.0, OuterNorm::Mean),
            (2, 3, 3, 5, 4, 2, 0.5, OuterNorm::Mean),
        ] {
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
            let ours = values_and_gradients(
                |q, k, v| structure_attention(q, k, v, scale, outer, SoftmaxAxis::Keys),
                [&q, &v, &r],
                &keys,
            );
            let reference = values_and_gradients(
                |q, k, v| structure_attention_composed(q, k, v, scale, outer, SoftmaxAxis::Keys),
                [&q, &v, &r],
                &keys,
            );
            let case = format!(
                "{:?} {:?} {outer:?}",
                device.clone().inner(),
                (b, nk, d, n, m, c)
            );
            assert_same_values_and_gradients(&case, &ours, &reference);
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
    let (outer, axis) = (OuterNorm::Softmax, SoftmaxAxis::Keys);
    let tracked = structure_attention(
        q.clone().require_grad(),
        keys.clone(),
        v.clone(),
        1.0,
        outer,
        axis,
    );
    let untracked = structure_attention(q, keys, v, 1.0, outer, axis);
    assert_eq!(to_vec(tracked), to_vec(untracked));
}

/// The two readings of Eq. 4's outer softmax and the two axes, on inputs where the
/// inner softmaxes are sharp: the printed outer softmax flattens every row towards
/// uniform (within e^K of 1/M), the mean keeps the rows' peaks, and the query axis
/// normalises columns instead of rows.
#[test]
fn the_outer_softmax_flattens_and_the_mean_keeps_the_peaks() {
    let device = Device::flex();
    let (b, k, d, n) = (1, 2, 4, 50);
    device.seed(5);
    // Large scores: each inner softmax is close to one-hot.
    let q = Tensor::<3>::random([b, d, n], Distribution::Normal(0.0, 6.0), &device);
    let keys = Tensor::<4>::random([b, k, d, n], Distribution::Normal(0.0, 6.0), &device);
    let row_max = |x: Tensor<3>, dim: usize| -> Vec<f32> { to_vec(x.max_dim(dim)) };
    let sums = |x: Tensor<3>, dim: usize| -> Vec<f32> { to_vec(x.sum_dim(dim)) };
    let printed = structure_map(
        q.clone(),
        keys.clone(),
        1.0,
        OuterNorm::Softmax,
        SoftmaxAxis::Keys,
    );
    let mean = structure_map(
        q.clone(),
        keys.clone(),
        1.0,
        OuterNorm::Mean,
        SoftmaxAxis::Keys,
    );
    let over_queries = structure_map(q, keys, 1.0, OuterNorm::Softmax, SoftmaxAxis::Queries);
    for s in sums(printed.clone(), 2)
        .into_iter()
        .chain(sums(mean.clone(), 2))
    {
        assert!((s - 1.0).abs() < 1e-4, "rows sum to 1: {s}");
    }
    for s in sums(over_queries, 1) {
        assert!(
            (s - 1.0).abs() < 1e-4,
            "the query axis's columns sum to 1: {s}"
        );
    }
    let bound = (k as f32).exp() / n as f32;
    for w in row_max(printed, 2) {
        assert!(
            w <= bound * 1.0001,
            "printed: a weight {w} above e^K / N = {bound}"
        );
    }
    let peaks = row_max(mean, 2);
    let mean_peak = peaks.iter().sum::<f32>() / peaks.len() as f32;
    assert!(
        mean_peak > 0.4,
        "the mean keeps sharp rows: mean peak {mean_peak}"
    );
}

/// The GPU backends' one-map op ([`structure_attention_one_map`], here on flex) equals
/// burn's composition: values and the gradients of queries, every key frame and values,
/// at DMControl's full-resolution shape and a small odd one, for both outer readings.
#[test]
fn the_one_map_op_equals_burns_composition() {
    let device = Device::flex().autodiff();
    device.seed(5);
    for (b, nk, d, n, m, c, scale, outer) in [
        (2, 2, 8, 1225, 1225, 16, 1.0, OuterNorm::Softmax),
        (2, 3, 3, 5, 4, 2, 0.5, OuterNorm::Softmax),
        (2, 2, 8, 1225, 1225, 16, 1.0, OuterNorm::Mean),
        (2, 3, 3, 7, 7, 2, 0.5, OuterNorm::Mean),
    ] {
        let q = Tensor::<3>::random([b, d, n], Distribution::Normal(0.0, 1.0), &device);
        let keys = Tensor::<4>::random([b, nk, d, m], Distribution::Normal(0.0, 1.0), &device);
        let v = Tensor::<3>::random([b, c, m], Distribution::Normal(0.0, 1.0), &device);
        let r = Tensor::<3>::random([b, c, n], Distribution::Normal(0.0, 1.0), &device);
        let ours = values_and_gradients(
            |q, k, v| structure_attention_one_map(q, k, v, scale, outer),
            [&q, &v, &r],
            &keys,
        );
        let reference = values_and_gradients(
            |q, k, v| structure_attention_composed(q, k, v, scale, outer, SoftmaxAxis::Keys),
            [&q, &v, &r],
            &keys,
        );
        let case = format!("{:?} {outer:?}", (b, nk, d, n, m, c));
        assert_same_values_and_gradients(&case, &ours, &reference);
        // Untracked, it gives the tracked values.
        let plain = structure_attention_one_map(q.clone(), keys.clone(), v.clone(), scale, outer);
        assert_close(&format!("{case} untracked"), &to_vec(plain), &ours[0]);
    }
}
