//! H.264 MP4 video: the backgrounds of DMControl-GB's video modes are read from it, and the
//! stand-in set (and the tests' known clips) are written to it.
//!
//! Decoding and encoding are OpenH264's (built from its source by the `openh264` crate, so
//! setup installs nothing); the MP4 container is the `mp4` crate's. OpenH264 decodes
//! progressive Baseline, Main and High profile streams: the DMControl-GB clips and anything
//! an ordinary encoder writes. Interlaced streams are refused with an error.

mod mp4_read;
mod mp4_write;
mod resize;
mod standin;

pub use resize::resize_bilinear;
pub use standin::{
    STANDIN_PHOTOS, StandinSet, default_standin_dir, ensure_standin_set, standin_photos_dir,
    write_standin_set,
};

use crate::EnvError;
use std::path::Path;

/// A decoded video: RGB frames, each `height x width x 3`, top row first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Video {
    /// Frame width in pixels.
    pub width: usize,
    /// Frame height in pixels.
    pub height: usize,
    /// The frames in display order.
    pub frames: Vec<Vec<u8>>,
}

impl Video {
    /// Decodes every frame of the first H.264 track of an MP4 file.
    pub fn read_mp4(path: &Path) -> Result<Self, EnvError> {
        mp4_read::read(path, None)
    }

    /// Decodes every frame as [`read_mp4`](Self::read_mp4) does, each bilinearly resized
    /// to `height x width` as it is decoded (a long full-size clip never sits in memory).
    pub fn read_mp4_resized(path: &Path, height: usize, width: usize) -> Result<Self, EnvError> {
        mp4_read::read(path, Some((height, width)))
    }

    /// Encodes the frames as H.264 (OpenH264 at its default fixed quantizer, every frame
    /// kept) into an MP4 file at `fps` frames per second. Width and height must be even.
    pub fn write_mp4(&self, path: &Path, fps: u32) -> Result<(), EnvError> {
        mp4_write::write(self, path, fps)
    }

    /// The video with every frame bilinearly resized to `height x width`.
    pub fn resized(&self, height: usize, width: usize) -> Self {
        Self {
            width,
            height,
            frames: self
                .frames
                .iter()
                .map(|f| resize_bilinear(f, self.height, self.width, height, width))
                .collect(),
        }
    }
}

fn video_error(path: &Path, reason: impl std::fmt::Display) -> EnvError {
    EnvError::Video {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}
