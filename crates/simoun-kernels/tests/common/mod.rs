//! What the host-op tests share: reading tensors back and comparing within a tolerance.

#![allow(dead_code)]

use burn::tensor::Tensor;

/// A tensor's values.
pub fn to_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

/// `got` equals `want` within `1e-4` of the larger of 1 and `want`'s largest magnitude.
pub fn assert_close(what: &str, got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    let scale = want.iter().fold(1.0f32, |m, v| m.max(v.abs()));
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= 1e-4 * scale,
            "{what}[{i}]: {g} vs {w} (scale {scale})"
        );
    }
}
