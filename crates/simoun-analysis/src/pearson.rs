//! The Pearson correlation of paired values.

use crate::AnalysisError;

/// `cov(x, y) / (std(x) std(y))` over the pairs `(x_i, y_i)`; 0 when either set is
/// constant. For vector features, pass their elements paired position by position
/// (Table A7's correlation of `|f^m_t|` with the appearance change, element by element).
pub fn pearson(x: &[f64], y: &[f64]) -> Result<f64, AnalysisError> {
    if x.len() != y.len() {
        return Err(AnalysisError::Unpaired {
            what: "pearson",
            left: x.len(),
            right: y.len(),
        });
    }
    if x.len() < 2 {
        return Err(AnalysisError::TooFew {
            what: "pearson",
            samples: x.len(),
            needed: 2,
        });
    }
    if let Some(index) = x.iter().chain(y).position(|v| !v.is_finite()) {
        return Err(AnalysisError::BadSample {
            what: "pearson",
            index: index % x.len(),
            reason: "not a finite number".into(),
        });
    }
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (dx, dy) = (a - mx, b - my);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    if sxx == 0.0 || syy == 0.0 {
        return Ok(0.0);
    }
    Ok(sxy / (sxx * syy).sqrt())
}
