//! Dense optical flow between consecutive frames: Farnebäck's algorithm (Farnebäck 2003,
//! "Two-frame motion estimation based on polynomial expansion"), written to compute what
//! OpenCV's `calcOpticalFlowFarneback` computes (its CPU path, box window, no initial flow),
//! so that the motion path of the video-recognition encoders of the supplementary's
//! Sec. 3.8 can read real flow instead of frame residuals. A test checks it against
//! OpenCV's output on rendered DMControl frames (docs/performance.md gives the error and
//! the cost per frame).
//!
//! - [`image`]: the grey image, its Gaussian blur and bilinear resize;
//! - [`polynomial`]: the per-pixel quadratic expansion of a neighbourhood;
//! - [`farneback`]: the displacement estimate, refined over a pyramid;
//! - [`planes`]: the field as two byte planes, stored beside a frame's RGB bytes.

pub mod farneback;
pub mod image;
pub mod planes;
pub mod polynomial;

pub use farneback::{FarnebackParams, farneback};
pub use image::GreyImage;
pub use planes::{FLOW_STEPS_PER_PIXEL, FLOW_ZERO_BYTE, flow_byte, flow_of_byte, flow_planes};

/// A dense flow field: per pixel the displacement `(dx, dy)` in pixels from the first
/// frame to the second, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowField {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `dx, dy` per pixel, interleaved.
    pub data: Vec<f32>,
}

impl FlowField {
    /// A zero field.
    pub fn zeros(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0.0; 2 * width * height],
        }
    }

    /// The mean and the largest endpoint error against `other` (same size), in pixels.
    pub fn endpoint_error(&self, other: &FlowField) -> (f64, f64) {
        assert_eq!(
            (self.width, self.height),
            (other.width, other.height),
            "two fields of one size"
        );
        let mut sum = 0.0f64;
        let mut max = 0.0f64;
        for (a, b) in self.data.chunks(2).zip(other.data.chunks(2)) {
            let e = f64::from(a[0] - b[0]).hypot(f64::from(a[1] - b[1]));
            sum += e;
            max = max.max(e);
        }
        (sum / (self.width * self.height) as f64, max)
    }
}
