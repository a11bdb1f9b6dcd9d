//! Bilinear resizing of RGB frames, as DMControl-GB fits a background to the observation.

/// Resizes an `sh x sw` RGB (HWC) image to `dh x dw` by bilinear interpolation with
/// half-pixel centers (PyTorch's `interpolate(mode="bilinear", align_corners=False)`),
/// truncating to bytes as DMControl-GB's `(bg * 255).byte()` does.
pub fn resize_bilinear(src: &[u8], sh: usize, sw: usize, dh: usize, dw: usize) -> Vec<u8> {
    debug_assert_eq!(src.len(), sh * sw * 3);
    let axis = |d: usize, s: usize| -> Vec<(usize, usize, f32)> {
        let scale = s as f32 / d as f32;
        (0..d)
            .map(|i| {
                let x = ((i as f32 + 0.5) * scale - 0.5).max(0.0);
                let x0 = (x.floor() as usize).min(s - 1);
                let x1 = (x0 + 1).min(s - 1);
                (x0, x1, x - x0 as f32)
            })
            .collect()
    };
    let rows = axis(dh, sh);
    let cols = axis(dw, sw);
    let mut out = vec![0u8; dh * dw * 3];
    for (y, &(y0, y1, ly)) in rows.iter().enumerate() {
        for (x, &(x0, x1, lx)) in cols.iter().enumerate() {
            for c in 0..3 {
                let p = |yy: usize, xx: usize| src[(yy * sw + xx) * 3 + c] as f32;
                let top = p(y0, x0) * (1.0 - lx) + p(y0, x1) * lx;
                let bottom = p(y1, x0) * (1.0 - lx) + p(y1, x1) * lx;
                out[(y * dw + x) * 3 + c] = (top * (1.0 - ly) + bottom * ly) as u8;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_size_is_the_identity() {
        let src: Vec<u8> = (0..4 * 6 * 3).map(|i| (i * 7 % 256) as u8).collect();
        assert_eq!(resize_bilinear(&src, 4, 6, 4, 6), src);
    }

    #[test]
    fn halving_averages_pixel_pairs_and_doubling_interpolates() {
        // One row 0, 100, 200, 250 (all channels): halving samples at 0.5 and 2.5.
        let row = [0u8, 100, 200, 250];
        let src: Vec<u8> = row.iter().flat_map(|&v| [v, v, v]).collect();
        let half = resize_bilinear(&src, 1, 4, 1, 2);
        assert_eq!(half, vec![50, 50, 50, 225, 225, 225]);
        // Doubling 0, 100: outputs at -0.25 (clamped to 0), 0.25, 0.75, 1.25 (edge).
        let two: Vec<u8> = [0u8, 100].iter().flat_map(|&v| [v, v, v]).collect();
        let up = resize_bilinear(&two, 1, 2, 1, 4);
        let reds: Vec<u8> = up.chunks(3).map(|p| p[0]).collect();
        assert_eq!(reds, vec![0, 25, 75, 100]);
    }
}
