//! The grey `f32` image Farnebäck's algorithm works on, and the two filters it needs, each
//! as OpenCV computes it for `f32` images: the separable Gaussian blur (reflect-101
//! borders, OpenCV's kernels) and the bilinear resize (pixel centres aligned, edges
//! clamped).

/// A grey image of `f32` values, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct GreyImage {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// The values, row-major.
    pub data: Vec<f32>,
}

impl GreyImage {
    /// The image of grey bytes `bytes` (`width x height`, row-major).
    pub fn from_bytes(bytes: &[u8], width: usize, height: usize) -> Self {
        assert_eq!(bytes.len(), width * height, "one byte per pixel");
        Self {
            width,
            height,
            data: bytes.iter().map(|&b| f32::from(b)).collect(),
        }
    }

    /// The grey bytes of an RGB frame stored channel-first (`[3, height, width]`, what
    /// the envs give), with OpenCV's `RGB2GRAY` weights and rounding (fixed point at 14
    /// bits: 0.299, 0.587, 0.114).
    pub fn grey_bytes_of_rgb(rgb: &[u8], width: usize, height: usize) -> Vec<u8> {
        let n = width * height;
        assert_eq!(rgb.len(), 3 * n, "three channels");
        let (r, rest) = rgb.split_at(n);
        let (g, b) = rest.split_at(n);
        (0..n)
            .map(|i| {
                let v = 4899 * u32::from(r[i]) + 9617 * u32::from(g[i]) + 1868 * u32::from(b[i]);
                ((v + (1 << 13)) >> 14) as u8
            })
            .collect()
    }

    /// The value at `(x, y)`.
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// A separable Gaussian blur with a `ksize`-tap kernel of standard deviation `sigma`
    /// (OpenCV's `GaussianBlur`: `sigma <= 0` takes its fixed small kernels), borders
    /// reflected without repeating the edge (`dcb|abcd|cba`).
    pub fn gaussian_blur(&self, ksize: usize, sigma: f64) -> GreyImage {
        let kernel = gaussian_kernel(ksize, sigma);
        let r = ksize / 2;
        let (w, h) = (self.width, self.height);
        let mut rows = vec![0.0f32; w * h];
        for y in 0..h {
            let src = &self.data[y * w..(y + 1) * w];
            for x in 0..w {
                let mut s = 0.0f32;
                for (i, k) in kernel.iter().enumerate() {
                    s += k * src[reflect_101(x as isize + i as isize - r as isize, w)];
                }
                rows[y * w + x] = s;
            }
        }
        let mut data = vec![0.0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut s = 0.0f32;
                for (i, k) in kernel.iter().enumerate() {
                    s += k * rows[reflect_101(y as isize + i as isize - r as isize, h) * w + x];
                }
                data[y * w + x] = s;
            }
        }
        GreyImage {
            width: w,
            height: h,
            data,
        }
    }

    /// The image resized to `width x height` by bilinear interpolation with OpenCV's
    /// `INTER_LINEAR` mapping (`x_src = (x + 0.5) w_src / w - 0.5`, clamped at the edges).
    pub fn resized(&self, width: usize, height: usize) -> GreyImage {
        GreyImage {
            width,
            height,
            data: resize_channels(&self.data, 1, self.width, self.height, width, height),
        }
    }
}

/// Bilinear resize of an interleaved image of `channels` channels, as [`GreyImage::resized`].
pub fn resize_channels(
    src: &[f32],
    channels: usize,
    sw: usize,
    sh: usize,
    dw: usize,
    dh: usize,
) -> Vec<f32> {
    let xs = taps(sw, dw);
    let ys = taps(sh, dh);
    let mut out = vec![0.0f32; dw * dh * channels];
    for (dy, &(y0, fy)) in ys.iter().enumerate() {
        let y1 = (y0 + 1).min(sh - 1);
        for (dx, &(x0, fx)) in xs.iter().enumerate() {
            let x1 = (x0 + 1).min(sw - 1);
            for c in 0..channels {
                let p = |x: usize, y: usize| src[(y * sw + x) * channels + c];
                let top = p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx;
                let bottom = p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx;
                out[(dy * dw + dx) * channels + c] = top * (1.0 - fy) + bottom * fy;
            }
        }
    }
    out
}

/// Per destination index: the left source index and the weight of the right one.
fn taps(source: usize, dest: usize) -> Vec<(usize, f32)> {
    let scale = source as f64 / dest as f64;
    (0..dest)
        .map(|d| {
            let f = (d as f64 + 0.5) * scale - 0.5;
            let s = f.floor();
            let (s, w) = if s < 0.0 {
                (0, 0.0)
            } else if s as usize >= source - 1 {
                (source - 1, 0.0)
            } else {
                (s as usize, (f - s) as f32)
            };
            (s, w)
        })
        .collect()
}

/// Index `i` of a row of `n` reflected at both ends without repeating the edge.
fn reflect_101(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let mut i = i;
    while i < 0 || i >= n {
        i = if i < 0 { -i } else { 2 * n - 2 - i };
    }
    i as usize
}

/// OpenCV's `getGaussianKernel` for `f32`: the binomial tables for `ksize <= 7` and
/// `sigma <= 0`, else `exp(-(i - c)^2 / (2 sigma^2))` normalised, with `sigma <= 0` taken
/// as `0.3 ((ksize - 1) / 2 - 1) + 0.8`.
pub fn gaussian_kernel(ksize: usize, sigma: f64) -> Vec<f32> {
    if sigma <= 0.0 {
        let table: Option<&[f32]> = match ksize {
            1 => Some(&[1.0]),
            3 => Some(&[0.25, 0.5, 0.25]),
            5 => Some(&[0.0625, 0.25, 0.375, 0.25, 0.0625]),
            7 => Some(&[
                0.03125, 0.109375, 0.21875, 0.28125, 0.21875, 0.109375, 0.03125,
            ]),
            _ => None,
        };
        if let Some(t) = table {
            return t.to_vec();
        }
    }
    let sigma = if sigma > 0.0 {
        sigma
    } else {
        ((ksize as f64 - 1.0) * 0.5 - 1.0) * 0.3 + 0.8
    };
    let c = (ksize as f64 - 1.0) * 0.5;
    let raw: Vec<f64> = (0..ksize)
        .map(|i| (-(i as f64 - c).powi(2) / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = raw.iter().sum();
    raw.iter().map(|v| (v / sum) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_and_kernels_follow_opencv() {
        assert_eq!(reflect_101(-1, 5), 1);
        assert_eq!(reflect_101(-2, 5), 2);
        assert_eq!(reflect_101(5, 5), 3);
        assert_eq!(reflect_101(6, 5), 2);
        let k = gaussian_kernel(5, 1.0);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!(k[2] > k[1] && k[1] > k[0] && (k[0] - k[4]).abs() < 1e-9);
        assert_eq!(gaussian_kernel(3, 0.0), [0.25, 0.5, 0.25]);
    }

    #[test]
    fn a_halving_resize_averages_pixel_pairs_and_a_blur_keeps_a_constant() {
        let img = GreyImage {
            width: 4,
            height: 2,
            data: vec![0.0, 2.0, 4.0, 6.0, 0.0, 2.0, 4.0, 6.0],
        };
        assert_eq!(img.resized(2, 1).data, [1.0, 5.0]);
        // Doubling: the edges clamp, the inside interpolates at quarter offsets.
        let up = img.resized(8, 2);
        assert_eq!(up.data[..8], [0.0, 0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.0]);
        let flat = GreyImage {
            width: 5,
            height: 4,
            data: vec![3.0; 20],
        };
        let blurred = flat.gaussian_blur(5, 1.3);
        assert!(blurred.data.iter().all(|v| (v - 3.0).abs() < 1e-5));
        assert_eq!(
            GreyImage::grey_bytes_of_rgb(&[255, 0, 0, 255, 0, 0], 2, 1),
            [76, 150]
        );
    }
}
