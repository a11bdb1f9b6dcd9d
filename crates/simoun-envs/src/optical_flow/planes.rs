//! A flow field as two byte planes, so that it is stored beside a frame's RGB bytes: each
//! displacement `d` (pixels) becomes `128 + 8 d`, rounded and clamped to `[0, 255]`, which
//! keeps an eighth of a pixel over `[-16, 15.875]` px.

use super::FlowField;

/// The byte of zero displacement.
pub const FLOW_ZERO_BYTE: u8 = 128;

/// Quantisation steps per pixel of displacement (an eighth of a pixel each).
pub const FLOW_STEPS_PER_PIXEL: f32 = 8.0;

/// The byte of a displacement `d` in pixels.
pub fn flow_byte(d: f32) -> u8 {
    (f32::from(FLOW_ZERO_BYTE) + FLOW_STEPS_PER_PIXEL * d)
        .round()
        .clamp(0.0, 255.0) as u8
}

/// The displacement in pixels a byte stands for.
pub fn flow_of_byte(b: u8) -> f32 {
    (f32::from(b) - f32::from(FLOW_ZERO_BYTE)) / FLOW_STEPS_PER_PIXEL
}

/// The two planes `[2, height, width]` of `flow`, channel-first: `dx` then `dy`.
pub fn flow_planes(flow: &FlowField) -> Vec<u8> {
    let n = flow.width * flow.height;
    let mut planes = vec![0u8; 2 * n];
    for (i, d) in flow.data.chunks_exact(2).enumerate() {
        planes[i] = flow_byte(d[0]);
        planes[n + i] = flow_byte(d[1]);
    }
    planes
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bytes round trip at an eighth of a pixel, round to the nearest step and clamp
    /// beyond the range; the planes put every `dx` before every `dy`.
    #[test]
    fn bytes_keep_an_eighth_of_a_pixel_and_clamp() {
        assert_eq!(flow_byte(0.0), 128);
        assert_eq!(flow_byte(1.0), 136);
        assert_eq!(flow_byte(-0.125), 127);
        assert_eq!(flow_byte(0.06), 128);
        assert_eq!(flow_byte(0.07), 129);
        assert_eq!(flow_byte(40.0), 255);
        assert_eq!(flow_byte(-40.0), 0);
        for b in 0..=255u8 {
            assert_eq!(flow_byte(flow_of_byte(b)), b);
        }
        let field = FlowField {
            width: 2,
            height: 1,
            data: vec![1.0, -1.0, 0.5, 2.0],
        };
        assert_eq!(flow_planes(&field), vec![136, 132, 120, 144]);
    }
}
