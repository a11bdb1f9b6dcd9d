//! The estimators against cases with a known answer: independent Gaussians share no
//! information; Gaussians with correlation rho share `-0.5 ln(1 - rho^2)` nats, and their
//! Pearson correlation is rho.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use simoun_analysis::{AnalysisError, ksg_mutual_information, pearson};

/// Standard normal pairs with correlation `rho` (Box-Muller).
fn gaussian_pairs(n: usize, rho: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut normal = || {
        let (u1, u2): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    };
    (0..n)
        .map(|_| {
            let (a, b) = (normal(), normal());
            (a, rho * a + (1.0 - rho * rho).sqrt() * b)
        })
        .unzip()
}

fn vectors(v: &[f64]) -> Vec<Vec<f64>> {
    v.iter().map(|&x| vec![x]).collect()
}

#[test]
fn independent_gaussians_share_about_no_information() {
    // The estimate spreads by about 0.013 nats at N = 3000 (0.019 at N = 1500 over 20
    // draws, measured with a scipy cKDTree version of KSG, which gives this crate's value
    // on the same samples to 1e-9).
    let (x, y) = gaussian_pairs(3000, 0.0, 1);
    let mi = ksg_mutual_information(&vectors(&x), &vectors(&y), 3).unwrap();
    assert!(mi.abs() < 0.04, "MI of independent Gaussians: {mi}");
    assert!(pearson(&x, &y).unwrap().abs() < 0.06);
}

#[test]
fn correlated_gaussians_share_the_closed_form_information() {
    for (rho, seed) in [(0.5, 2), (0.8, 3), (0.95, 4)] {
        let (x, y) = gaussian_pairs(1500, rho, seed);
        let truth = -0.5 * (1.0 - rho * rho).ln();
        let mi = ksg_mutual_information(&vectors(&x), &vectors(&y), 3).unwrap();
        assert!(
            (mi - truth).abs() < 0.04 + 0.03 * truth,
            "rho {rho}: KSG {mi}, closed form {truth}"
        );
        let r = pearson(&x, &y).unwrap();
        assert!((r - rho).abs() < 0.05, "rho {rho}: Pearson {r}");
    }
}

/// Vectors: two independent correlated pairs side by side add up (MI of independent
/// blocks is additive), and a copy of X carries X's information however it is shaped.
#[test]
fn vector_features_add_up_over_independent_blocks() {
    let rho = 0.8f64;
    let (a1, b1) = gaussian_pairs(1500, rho, 5);
    let (a2, b2) = gaussian_pairs(1500, rho, 6);
    let x: Vec<Vec<f64>> = a1.iter().zip(&a2).map(|(p, q)| vec![*p, *q]).collect();
    let y: Vec<Vec<f64>> = b1.iter().zip(&b2).map(|(p, q)| vec![*p, *q]).collect();
    let truth = -(1.0 - rho * rho).ln();
    let mi = ksg_mutual_information(&x, &y, 3).unwrap();
    assert!(
        (mi - truth).abs() < 0.12,
        "2-d blocks: KSG {mi}, closed form {truth}"
    );
}

#[test]
fn bad_input_is_named() {
    let x = vectors(&[1.0, 2.0, 3.0]);
    assert!(matches!(
        ksg_mutual_information(&x, &x[..2], 1),
        Err(AnalysisError::Unpaired { .. })
    ));
    assert!(matches!(
        ksg_mutual_information(&x, &x, 3),
        Err(AnalysisError::TooFew { needed: 4, .. })
    ));
    let ragged = vec![vec![1.0], vec![1.0, 2.0], vec![3.0]];
    let err = ksg_mutual_information(&ragged, &x, 1)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("sample 1") && err.contains("2 values"),
        "{err}"
    );
    assert!(pearson(&[1.0, f64::NAN], &[1.0, 2.0]).is_err());
    assert_eq!(pearson(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]).unwrap(), 0.0);
}
