//! Farnebäck's polynomial expansion: around every pixel, the image is fitted by a
//! quadratic `f(x, y) ~ c + b_y y + b_x x + a_yy y^2 + a_xx x^2 + a_xy x y` under a Gaussian
//! applicability of `2n + 1` taps, by normalised convolution with the basis (separable:
//! a vertical then a horizontal pass, edges replicated). OpenCV's `FarnebackPolyExp`
//! computes the same coefficients; the constant is not kept.

use super::image::GreyImage;

/// The expansion's five coefficients per pixel, `[b_y, b_x, a_yy, a_xx, a_xy]`,
/// interleaved row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Expansion {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Five values per pixel.
    pub data: Vec<f32>,
}

/// The applicability's taps (`g`, `x g`, `x^2 g` for `x` in `-n..=n`) and the entries of
/// the inverted Gram matrix of the basis that the coefficients need.
struct Basis {
    g: Vec<f32>,
    xg: Vec<f32>,
    xxg: Vec<f32>,
    ig11: f64,
    ig03: f64,
    ig33: f64,
    ig55: f64,
}

impl Basis {
    /// The basis of half-width `n` and standard deviation `sigma` (`<= 0`: `0.3 n`).
    fn new(n: usize, sigma: f64) -> Self {
        let sigma = if sigma < f64::from(f32::EPSILON) {
            n as f64 * 0.3
        } else {
            sigma
        };
        let ni = n as isize;
        let raw: Vec<f32> = (-ni..=ni)
            .map(|x| (-((x * x) as f64) / (2.0 * sigma * sigma)).exp() as f32)
            .collect();
        let inv = 1.0 / raw.iter().map(|&v| f64::from(v)).sum::<f64>();
        let g: Vec<f32> = raw.iter().map(|&v| (f64::from(v) * inv) as f32).collect();
        let at = |x: isize| g[(x + ni) as usize];
        let xg: Vec<f32> = (-ni..=ni).map(|x| x as f32 * at(x)).collect();
        let xxg: Vec<f32> = (-ni..=ni).map(|x| (x * x) as f32 * at(x)).collect();
        // The Gram matrix of [1, x, y, x^2, y^2, xy] under g(x) g(y): its nonzero
        // entries, from which the coupled block of [1, x^2, y^2] is inverted.
        let (mut g00, mut g11, mut g33, mut g55) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for y in -ni..=ni {
            for x in -ni..=ni {
                let w = f64::from(at(y)) * f64::from(at(x));
                let (xf, yf) = (x as f64, y as f64);
                g00 += w;
                g11 += w * xf * xf;
                g33 += w * xf.powi(4);
                g55 += w * xf * xf * yf * yf;
            }
        }
        let block = invert_3x3([[g00, g11, g11], [g11, g33, g55], [g11, g55, g33]]);
        Self {
            g,
            xg,
            xxg,
            ig11: 1.0 / g11,
            ig03: block[0][1],
            ig33: block[1][1],
            ig55: 1.0 / g55,
        }
    }
}

/// The inverse of a symmetric positive-definite 3x3 matrix (by its adjugate).
fn invert_3x3(m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let c =
        |r0: usize, r1: usize, c0: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let adj = [
        [c(1, 2, 1, 2), -c(0, 2, 1, 2), c(0, 1, 1, 2)],
        [-c(1, 2, 0, 2), c(0, 2, 0, 2), -c(0, 1, 0, 2)],
        [c(1, 2, 0, 1), -c(0, 2, 0, 1), c(0, 1, 0, 1)],
    ];
    let det = m[0][0] * adj[0][0] + m[0][1] * adj[1][0] + m[0][2] * adj[2][0];
    adj.map(|row| row.map(|v| v / det))
}

/// The expansion of `img` over `2n + 1` taps (OpenCV's `poly_n`, 5 or 7, is this
/// half-width `n`) with applicability `sigma` (its `poly_sigma`).
pub fn expand(img: &GreyImage, n: usize, sigma: f64) -> Expansion {
    let basis = Basis::new(n, sigma);
    let (w, h) = (img.width, img.height);
    let (g, xg, xxg) = (&basis.g, &basis.xg, &basis.xxg);
    let mut out = vec![0.0f32; 5 * w * h];
    // One row of the vertical pass, [sum g, sum y g, sum y^2 g] per column, with n
    // replicated columns on each side.
    let mut row = vec![0.0f32; 3 * (w + 2 * n)];
    for y in 0..h {
        let centre = &img.data[y * w..(y + 1) * w];
        for (x, &v) in centre.iter().enumerate() {
            let at = 3 * (x + n);
            row[at] = v * g[n];
            row[at + 1] = 0.0;
            row[at + 2] = 0.0;
        }
        for k in 1..=n {
            let above = &img.data[y.saturating_sub(k) * w..][..w];
            let below = &img.data[(y + k).min(h - 1) * w..][..w];
            for x in 0..w {
                let at = 3 * (x + n);
                let p = above[x] + below[x];
                row[at] += g[n + k] * p;
                row[at + 1] += xg[n + k] * (below[x] - above[x]);
                row[at + 2] += xxg[n + k] * p;
            }
        }
        for x in 0..n {
            for c in 0..3 {
                row[3 * x + c] = row[3 * n + c];
                row[3 * (w + n + x) + c] = row[3 * (w + n - 1) + c];
            }
        }
        for x in 0..w {
            let r = |dx: isize, c: usize| row[(3 * (x + n) as isize + 3 * dx) as usize + c];
            let mut b1 = f64::from(r(0, 0) * g[n]);
            let mut b3 = f64::from(r(0, 1) * g[n]);
            let mut b5 = f64::from(r(0, 2) * g[n]);
            let (mut b2, mut b4, mut b6) = (0.0f64, 0.0f64, 0.0f64);
            for k in 1..=n {
                let ki = k as isize;
                let (gk, xgk, xxgk) = (
                    f64::from(g[n + k]),
                    f64::from(xg[n + k]),
                    f64::from(xxg[n + k]),
                );
                let tg = f64::from(r(ki, 0) + r(-ki, 0));
                b1 += tg * gk;
                b4 += tg * xxgk;
                b2 += f64::from(r(ki, 0) - r(-ki, 0)) * xgk;
                b3 += f64::from(r(ki, 1) + r(-ki, 1)) * gk;
                b6 += f64::from(r(ki, 1) - r(-ki, 1)) * xgk;
                b5 += f64::from(r(ki, 2) + r(-ki, 2)) * gk;
            }
            let o = &mut out[5 * (y * w + x)..][..5];
            o[0] = (b3 * basis.ig11) as f32;
            o[1] = (b2 * basis.ig11) as f32;
            o[2] = (b1 * basis.ig03 + b5 * basis.ig33) as f32;
            o[3] = (b1 * basis.ig03 + b4 * basis.ig33) as f32;
            o[4] = (b6 * basis.ig55) as f32;
        }
    }
    Expansion {
        width: w,
        height: h,
        data: out,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A quadratic image is its own expansion away from the edges.
    #[test]
    fn a_quadratic_image_gives_back_its_coefficients() {
        let (w, h) = (24, 20);
        let f = |x: f64, y: f64| 0.5 * x * x - 0.25 * y * y + 0.3 * x * y + 2.0 * x - y + 7.0;
        let img = GreyImage {
            width: w,
            height: h,
            data: (0..w * h)
                .map(|i| f((i % w) as f64, (i / w) as f64) as f32)
                .collect(),
        };
        let e = expand(&img, 5, 1.1);
        let (x0, y0) = (12usize, 10usize);
        let c = &e.data[5 * (y0 * w + x0)..][..5];
        // Around (x0, y0): d/dy = -0.5 y0 + 0.3 x0 - 1, d/dx = x0 + 0.3 y0 + 2.
        let (xf, yf) = (x0 as f32, y0 as f32);
        let expected = [
            -0.5 * yf + 0.3 * xf - 1.0,
            xf + 0.3 * yf + 2.0,
            -0.25,
            0.5,
            0.3,
        ];
        for (got, want) in c.iter().zip(expected) {
            assert!((got - want).abs() < 1e-3, "{c:?} against {expected:?}");
        }
    }
}
