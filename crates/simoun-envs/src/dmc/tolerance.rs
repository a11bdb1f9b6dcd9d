//! dm_control's `rewards.tolerance`: 1 inside the bounds, a sigmoid of the distance outside.

/// The sigmoid shape outside the bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sigmoid {
    /// `exp(-0.5 (x s)^2)`.
    Gaussian,
    /// `1 - x s` inside `|x s| < 1`, else 0.
    Linear,
    /// `1 - (x s)^2` inside `|x s| < 1`, else 0.
    Quadratic,
}

/// The default `value_at_margin` of dm_control.
pub const DEFAULT_VALUE_AT_MARGIN: f64 = 0.1;

/// Returns 1 when `lower <= x <= upper`, otherwise `sigmoid(distance / margin)` with the
/// sigmoid scaled so that it equals `value_at_margin` at distance `margin`.
pub fn tolerance(
    x: f64,
    (lower, upper): (f64, f64),
    margin: f64,
    sigmoid: Sigmoid,
    value_at_margin: f64,
) -> f64 {
    debug_assert!(lower <= upper && margin >= 0.0);
    let in_bounds = lower <= x && x <= upper;
    if in_bounds {
        return 1.0;
    }
    if margin == 0.0 {
        return 0.0;
    }
    let d = if x < lower { lower - x } else { x - upper } / margin;
    match sigmoid {
        Sigmoid::Gaussian => {
            let scale = (-2.0 * value_at_margin.ln()).sqrt();
            (-0.5 * (d * scale).powi(2)).exp()
        }
        Sigmoid::Linear => {
            let scaled = d * (1.0 - value_at_margin);
            if scaled.abs() < 1.0 {
                1.0 - scaled
            } else {
                0.0
            }
        }
        Sigmoid::Quadratic => {
            let scaled = d * (1.0 - value_at_margin).sqrt();
            if scaled.abs() < 1.0 {
                1.0 - scaled * scaled
            } else {
                0.0
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_inside_and_value_at_margin_at_margin() {
        for s in [Sigmoid::Gaussian, Sigmoid::Linear, Sigmoid::Quadratic] {
            assert_eq!(tolerance(0.5, (0.0, 1.0), 1.0, s, 0.1), 1.0);
            let at_margin = tolerance(3.0, (0.0, 1.0), 2.0, s, 0.1);
            assert!((at_margin - 0.1).abs() < 1e-12, "{s:?}: {at_margin}");
            let below = tolerance(-2.0, (0.0, 1.0), 2.0, s, 0.1);
            assert!((below - 0.1).abs() < 1e-12, "{s:?}: {below}");
        }
        assert_eq!(tolerance(1.5, (0.0, 1.0), 0.0, Sigmoid::Gaussian, 0.1), 0.0);
    }

    #[test]
    fn linear_reaches_zero_beyond_its_support() {
        // value_at_margin 0: zero exactly at the margin and beyond.
        assert_eq!(
            tolerance(20.0, (10.0, f64::INFINITY), 10.0, Sigmoid::Linear, 0.0),
            1.0
        );
        assert_eq!(
            tolerance(0.0, (10.0, f64::INFINITY), 10.0, Sigmoid::Linear, 0.0),
            0.0
        );
        assert!(
            (tolerance(5.0, (10.0, f64::INFINITY), 10.0, Sigmoid::Linear, 0.0) - 0.5).abs() < 1e-12
        );
    }
}
