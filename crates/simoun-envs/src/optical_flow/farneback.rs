//! The displacement estimate. At each level of a pyramid (coarse to fine, the previous
//! level's flow upsampled as the start), both frames are blurred, resized and expanded;
//! then, `iterations` times, each pixel's equations from the two expansions (the second
//! read at the displaced position) are averaged over a `winsize` box window and solved
//! for the displacement. The steps and constants are those of OpenCV's CPU
//! `calcOpticalFlowFarneback` without `OPTFLOW_FARNEBACK_GAUSSIAN` or an initial flow.

use super::FlowField;
use super::image::{GreyImage, resize_channels};
use super::polynomial::{Expansion, expand};
use serde::{Deserialize, Serialize};

/// The algorithm's settings, named as OpenCV's arguments.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FarnebackParams {
    /// Each pyramid level's scale against the one below (0.5).
    pub pyr_scale: f64,
    /// Pyramid levels above the frame (3; fewer when a level would be under 32 pixels).
    pub levels: usize,
    /// Side of the averaging window (15).
    pub winsize: usize,
    /// Refinements per level (3).
    pub iterations: usize,
    /// Half-width of the polynomial expansion's neighbourhood (5).
    pub poly_n: usize,
    /// Standard deviation of the expansion's applicability (1.2).
    pub poly_sigma: f64,
}

impl Default for FarnebackParams {
    /// OpenCV's documented example values (its optical-flow tutorial): `0.5, 3, 15, 3, 5,
    /// 1.2`.
    fn default() -> Self {
        Self {
            pyr_scale: 0.5,
            levels: 3,
            winsize: 15,
            iterations: 3,
            poly_n: 5,
            poly_sigma: 1.2,
        }
    }
}

impl FarnebackParams {
    /// The first setting outside what the algorithm (and OpenCV) accepts, as
    /// `(field, expected)`: a config check names it.
    pub fn invalid(&self) -> Option<(&'static str, &'static str)> {
        if !(self.pyr_scale > 0.0 && self.pyr_scale < 1.0) {
            return Some(("pyr_scale", "between 0 and 1 (exclusive)"));
        }
        if self.winsize == 0 {
            return Some(("winsize", "at least 1"));
        }
        if self.iterations == 0 {
            return Some(("iterations", "at least 1"));
        }
        if self.poly_n != 5 && self.poly_n != 7 {
            return Some(("poly_n", "5 or 7, as OpenCV's"));
        }
        if !(self.poly_sigma > 0.0 && self.poly_sigma.is_finite()) {
            return Some(("poly_sigma", "a positive number"));
        }
        None
    }
}

/// Pixels at the border get these weights in the equations (the expansion is unreliable
/// there), from the edge inwards.
const BORDER_WEIGHTS: [f32; 5] = [0.14, 0.14, 0.4472, 0.4472, 0.4472];

/// Rounds half to even, as OpenCV's `cvRound`.
fn round_even(v: f64) -> i64 {
    let r = v.round();
    if (v - v.trunc()).abs() == 0.5 && (r as i64) % 2 != 0 {
        (r - v.signum()) as i64
    } else {
        r as i64
    }
}

/// The flow from `prev` to `next` (grey frames of one size).
pub fn farneback(prev: &GreyImage, next: &GreyImage, p: &FarnebackParams) -> FlowField {
    assert_eq!(
        (prev.width, prev.height),
        (next.width, next.height),
        "two frames of one size"
    );
    let (w0, h0) = (prev.width, prev.height);
    let mut levels = 0;
    let mut scale = 1.0f64;
    while levels < p.levels {
        scale *= p.pyr_scale;
        if (w0 as f64) * scale < 32.0 || (h0 as f64) * scale < 32.0 {
            break;
        }
        levels += 1;
    }
    let mut flow: Option<FlowField> = None;
    for k in (0..=levels).rev() {
        let scale = (0..k).fold(1.0f64, |s, _| s * p.pyr_scale);
        let sigma = (1.0 / scale - 1.0) * 0.5;
        let smooth = ((round_even(sigma * 5.0) | 1) as usize).max(3);
        let w = round_even(w0 as f64 * scale) as usize;
        let h = round_even(h0 as f64 * scale) as usize;
        let mut current = match &flow {
            None => FlowField::zeros(w, h),
            Some(f) => {
                let mut data = resize_channels(&f.data, 2, f.width, f.height, w, h);
                let up = (1.0 / p.pyr_scale) as f32;
                data.iter_mut().for_each(|v| *v *= up);
                FlowField {
                    width: w,
                    height: h,
                    data,
                }
            }
        };
        let level = |img: &GreyImage| {
            let blurred = img.gaussian_blur(smooth, sigma);
            expand(&blurred.resized(w, h), p.poly_n, p.poly_sigma)
        };
        let (r0, r1) = (level(prev), level(next));
        let mut m = equations(&r0, &r1, &current);
        for i in 0..p.iterations {
            solve_windowed(&m, &mut current, p.winsize);
            if i + 1 < p.iterations {
                m = equations(&r0, &r1, &current);
            }
        }
        flow = Some(current);
    }
    flow.expect("at least the frame's own level")
}

/// Per pixel, the normal equations `[G11, G12, G22, h1, h2]` (in `(y, x)` order) of its
/// displacement update: the mean of both expansions' quadratic terms `A`, and the change
/// of the linear terms between the first frame here and the second at the displaced
/// position (bilinear; outside the frame the second's terms are taken as zero), plus `A d`.
fn equations(r0: &Expansion, r1: &Expansion, flow: &FlowField) -> Vec<f32> {
    let (w, h) = (flow.width, flow.height);
    let mut m = vec![0.0f32; 5 * w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let (dx, dy) = (flow.data[2 * i], flow.data[2 * i + 1]);
            let (fx, fy) = (x as f32 + dx, y as f32 + dy);
            let (x1, y1) = (fx.floor(), fy.floor());
            let a = &r0.data[5 * i..][..5];
            let inside = x1 >= 0.0 && y1 >= 0.0 && (x1 as usize) < w - 1 && (y1 as usize) < h - 1;
            let (mut r2, mut r3, r4, r5, r6);
            if inside {
                let (x1, y1) = (x1 as usize, y1 as usize);
                let (tx, ty) = (fx - x1 as f32, fy - y1 as f32);
                let weights = [
                    (1.0 - tx) * (1.0 - ty),
                    tx * (1.0 - ty),
                    (1.0 - tx) * ty,
                    tx * ty,
                ];
                let corners = [
                    y1 * w + x1,
                    y1 * w + x1 + 1,
                    (y1 + 1) * w + x1,
                    (y1 + 1) * w + x1 + 1,
                ];
                let b = |c: usize| -> f32 {
                    weights
                        .iter()
                        .zip(corners)
                        .map(|(wt, j)| wt * r1.data[5 * j + c])
                        .sum()
                };
                r2 = b(0);
                r3 = b(1);
                r4 = (a[2] + b(2)) * 0.5;
                r5 = (a[3] + b(3)) * 0.5;
                r6 = (a[4] + b(4)) * 0.25;
            } else {
                r2 = 0.0;
                r3 = 0.0;
                r4 = a[2];
                r5 = a[3];
                r6 = a[4] * 0.5;
            }
            r2 = (a[0] - r2) * 0.5;
            r3 = (a[1] - r3) * 0.5;
            r2 += r4 * dy + r6 * dx;
            r3 += r6 * dy + r5 * dx;
            let edge = |v: usize, n: usize| {
                if v < 5 {
                    BORDER_WEIGHTS[v]
                } else if v >= n - 5 {
                    BORDER_WEIGHTS[n - v - 1]
                } else {
                    1.0
                }
            };
            let s = edge(x, w) * edge(y, h);
            let (r2, r3, r4, r5, r6) = (r2 * s, r3 * s, r4 * s, r5 * s, r6 * s);
            let o = &mut m[5 * i..][..5];
            o[0] = r4 * r4 + r6 * r6;
            o[1] = (r4 + r5) * r6;
            o[2] = r5 * r5 + r6 * r6;
            o[3] = r4 * r2 + r6 * r3;
            o[4] = r6 * r2 + r5 * r3;
        }
    }
    m
}

/// Averages the equations over a `block x block` box (edges replicated, running sums in
/// `f64`) and solves each pixel's 2x2 system (regularised by 1e-3) for its displacement.
fn solve_windowed(m: &[f32], flow: &mut FlowField, block: usize) {
    let (w, h) = (flow.width, flow.height);
    let r = block / 2;
    let row = |y: isize| (y.clamp(0, h as isize - 1) as usize) * w * 5;
    // The vertical sum of rows y - r ..= y per column and channel, slid down the image.
    let mut vertical = vec![0.0f64; 5 * w];
    for d in -(r as isize)..=(r as isize) {
        let at = row(d);
        for (v, &x) in vertical.iter_mut().zip(&m[at..at + 5 * w]) {
            *v += f64::from(x);
        }
    }
    let scale = 1.0 / (block * block) as f64;
    let col = |x: isize| x.clamp(0, w as isize - 1) as usize * 5;
    for y in 0..h {
        if y > 0 {
            let (add, sub) = (row((y + r) as isize), row(y as isize - r as isize - 1));
            for (i, v) in vertical.iter_mut().enumerate() {
                *v += f64::from(m[add + i]) - f64::from(m[sub + i]);
            }
        }
        let mut s = [0.0f64; 5];
        for d in -(r as isize)..=(r as isize) {
            let at = col(d);
            for (c, v) in s.iter_mut().enumerate() {
                *v += vertical[at + c];
            }
        }
        for x in 0..w {
            if x > 0 {
                let (add, sub) = (col((x + r) as isize), col(x as isize - r as isize - 1));
                for (c, v) in s.iter_mut().enumerate() {
                    *v += vertical[add + c] - vertical[sub + c];
                }
            }
            let [g11, g12, g22, h1, h2] = s.map(|v| v * scale);
            let idet = 1.0 / (g11 * g22 - g12 * g12 + 1e-3);
            let i = y * w + x;
            flow.data[2 * i] = ((g11 * h2 - g12 * h1) * idet) as f32;
            flow.data[2 * i + 1] = ((g22 * h1 - g12 * h2) * idet) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth pattern moved by a known sub-pixel shift: the flow inside the frame is
    /// that shift.
    #[test]
    fn a_translated_pattern_gives_its_shift() {
        let (w, h) = (64, 64);
        let pattern = |x: f64, y: f64| {
            120.0 + 60.0 * (x * 0.31).sin() * (y * 0.23).cos() + 40.0 * ((x + y) * 0.17).sin()
        };
        let (sx, sy) = (1.3, -0.7);
        let frame = |ox: f64, oy: f64| GreyImage {
            width: w,
            height: h,
            data: (0..w * h)
                .map(|i| pattern((i % w) as f64 - ox, (i / w) as f64 - oy) as f32)
                .collect(),
        };
        let flow = farneback(
            &frame(0.0, 0.0),
            &frame(sx, sy),
            &FarnebackParams::default(),
        );
        let (mut ex, mut ey, mut n) = (0.0f64, 0.0f64, 0.0f64);
        for y in 16..48 {
            for x in 16..48 {
                let i = y * w + x;
                ex += f64::from(flow.data[2 * i]);
                ey += f64::from(flow.data[2 * i + 1]);
                n += 1.0;
            }
        }
        let (mx, my) = (ex / n, ey / n);
        assert!(
            (mx - sx).abs() < 0.05 && (my - sy).abs() < 0.05,
            "{mx} {my}"
        );
    }

    #[test]
    fn rounding_is_half_to_even() {
        assert_eq!(round_even(2.5), 2);
        assert_eq!(round_even(3.5), 4);
        assert_eq!(round_even(2.4), 2);
        assert_eq!(round_even(-2.5), -2);
    }
}
