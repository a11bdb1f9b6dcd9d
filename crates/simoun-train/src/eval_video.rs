//! The first evaluation episode of each evaluation as an animated GIF under
//! `RUN_DIR/videos/`, as CURL and DrQ-v2 save eval videos: what a reader looks at before
//! the curves.

use anyhow::{Context, Result};
use simoun_envs::Pixels;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// Hundredths of a second per frame (GIF's unit): 20 frames per second.
const FRAME_DELAY: u16 = 5;

/// Frames of one episode, newest frame of each observation, as RGB.
#[derive(Debug, Default)]
pub struct EvalVideo {
    size: Option<(usize, usize)>,
    frames: Vec<Vec<u8>>,
}

impl EvalVideo {
    /// Adds the newest frame of a pixel observation (channels first, as the envs give it).
    pub fn push(&mut self, pixels: &Pixels) {
        let (h, w) = (pixels.height, pixels.width);
        self.size = Some((h, w));
        let chw = pixels.latest();
        let plane = h * w;
        let rgb = (0..plane)
            .flat_map(|i| [chw[i], chw[plane + i], chw[2 * plane + i]])
            .collect();
        self.frames.push(rgb);
    }

    /// Frames recorded.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether no frame was recorded.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Writes the GIF to `path` (through a temporary file renamed into place, so a reader
    /// never sees half a video).
    pub fn write_gif(&self, path: &Path) -> Result<()> {
        let Some((h, w)) = self.size else {
            return Ok(());
        };
        let part = path.with_extension("gif.part");
        let write = || -> Result<()> {
            let file = BufWriter::new(File::create(&part)?);
            let (gw, gh) = (u16::try_from(w)?, u16::try_from(h)?);
            let mut encoder = gif::Encoder::new(file, gw, gh, &[])?;
            encoder.set_repeat(gif::Repeat::Infinite)?;
            for rgb in &self.frames {
                let mut frame = gif::Frame::from_rgb_speed(gw, gh, rgb, 10);
                frame.delay = FRAME_DELAY;
                encoder.write_frame(&frame)?;
            }
            Ok(())
        };
        write().with_context(|| format!("writing {}", part.display()))?;
        std::fs::rename(&part, path).with_context(|| format!("renaming into {}", path.display()))
    }
}
