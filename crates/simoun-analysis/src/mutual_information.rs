//! Mutual information between two paired sets of vectors, estimated from their k-nearest
//! neighbours: Kraskov, Stögbauer and Grassberger (2004), "Estimating mutual
//! information", estimator 1 (their Eq. 8), with the max-norm in every space:
//!
//! `I(X; Y) = psi(k) + psi(N) - < psi(n_x + 1) + psi(n_y + 1) >`
//!
//! where, for each sample, `eps` is the distance to its k-th neighbour in the joint space
//! and `n_x`, `n_y` count the other samples strictly closer than `eps` in each marginal.
//! In nats. The neighbour search is exhaustive (`O(N^2 (d_x + d_y))`): a few thousand
//! samples, as an analysis of a run's replay takes, run in well under a second.

use crate::AnalysisError;
use crate::special::digamma;

/// The KSG estimate of `I(X; Y)` in nats from paired samples `x[i]`, `y[i]` (vectors of
/// any size, each set's all of one size), with `k` neighbours (3 is KSG's usual choice).
pub fn ksg_mutual_information(
    x: &[Vec<f64>],
    y: &[Vec<f64>],
    k: usize,
) -> Result<f64, AnalysisError> {
    let what = "ksg_mutual_information";
    if x.len() != y.len() {
        return Err(AnalysisError::Unpaired {
            what,
            left: x.len(),
            right: y.len(),
        });
    }
    let n = x.len();
    if k == 0 || n <= k {
        return Err(AnalysisError::TooFew {
            what,
            samples: n,
            needed: k.max(1) + 1,
        });
    }
    check(what, x)?;
    check(what, y)?;
    let dist = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0f64, f64::max)
    };
    let mut sum = 0.0;
    let mut joint = Vec::with_capacity(n - 1);
    for i in 0..n {
        joint.clear();
        let (mut dx, mut dy) = (Vec::with_capacity(n - 1), Vec::with_capacity(n - 1));
        for j in (0..n).filter(|&j| j != i) {
            let (a, b) = (dist(&x[i], &x[j]), dist(&y[i], &y[j]));
            joint.push(a.max(b));
            dx.push(a);
            dy.push(b);
        }
        let mut sorted = joint.clone();
        let (_, eps, _) = sorted.select_nth_unstable_by(k - 1, f64::total_cmp);
        let eps = *eps;
        let nx = dx.iter().filter(|&&d| d < eps).count();
        let ny = dy.iter().filter(|&&d| d < eps).count();
        sum += digamma(nx as f64 + 1.0) + digamma(ny as f64 + 1.0);
    }
    Ok(digamma(k as f64) + digamma(n as f64) - sum / n as f64)
}

/// Every sample of one size and finite.
fn check(what: &'static str, set: &[Vec<f64>]) -> Result<(), AnalysisError> {
    let d = set[0].len();
    for (index, s) in set.iter().enumerate() {
        if s.len() != d || d == 0 {
            return Err(AnalysisError::BadSample {
                what,
                index,
                reason: format!("{} values where the first sample has {d}", s.len()),
            });
        }
        if s.iter().any(|v| !v.is_finite()) {
            return Err(AnalysisError::BadSample {
                what,
                index,
                reason: "a value is not a finite number".into(),
            });
        }
    }
    Ok(())
}
