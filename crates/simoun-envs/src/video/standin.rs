//! A stand-in for DMControl-GB's background videos, made by us from photographs that
//! scikit-image ships, so that tests and new users need no download.
//!
//! Each clip is a slow camera pan and zoom over one photograph, the layout is DMControl-GB's
//! (`video_easy/video{0..9}.mp4`, `video_hard/video{0..99}.mp4`). It is real moving natural
//! content, not the benchmark's clips: scores on it are not comparable with published ones.

use super::{Video, resize_bilinear, video_error};
use crate::EnvError;
use std::path::{Path, PathBuf};

/// The photographs used, by file name in scikit-image's `skimage/data` directory.
pub const STANDIN_PHOTOS: [&str; 10] = [
    "astronaut.png",
    "chelsea.png",
    "coffee.png",
    "motorcycle_left.png",
    "ihc.png",
    "brick.png",
    "grass.png",
    "gravel.png",
    "camera.png",
    "moon.png",
];

/// Side of the square stand-in frames (DMControl-GB needs at least 100).
const SIDE: usize = 128;
/// Frames per clip (a clip loops when an episode outlasts it).
const FRAMES: usize = 100;
/// Frame rate written into the files.
const FPS: u32 = 30;

/// What [`write_standin_set`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StandinSet {
    /// The set's root directory (give it as `distraction.videos`).
    pub root: PathBuf,
    /// Clips written under `video_easy`.
    pub easy: usize,
    /// Clips written under `video_hard`.
    pub hard: usize,
}

/// Where the stand-in set lives by default: `.deps/dmcgb-standin` in this workspace (found
/// from its root at build time), or `None` outside a workspace build.
pub fn default_standin_dir() -> Option<PathBuf> {
    option_env!("SIMOUN_ROOT").map(|root| PathBuf::from(root).join(".deps/dmcgb-standin"))
}

/// scikit-image's `skimage/data` in the project venv, holding the [`STANDIN_PHOTOS`].
pub fn standin_photos_dir() -> Result<PathBuf, EnvError> {
    let venv = crate::venv::project_venv();
    let found = venv
        .iter()
        .flat_map(|v| crate::venv::site_packages(v))
        .find_map(|packages| {
            let dir = packages.join("skimage/data");
            dir.join(STANDIN_PHOTOS[0]).is_file().then_some(dir)
        });
    if let Some(dir) = found {
        return Ok(dir);
    }
    Err(video_error(
        &venv.map_or_else(|| PathBuf::from(".venv/lib"), |v| v.join("lib")),
        "scikit-image's photographs (skimage/data) are not in the project venv: run `cargo xtask setup`",
    ))
}

/// The stand-in set at `dir`, written there first (atomically, so concurrent runs agree)
/// when it is not complete. Returns whether it was written now.
pub fn ensure_standin_set(dir: &Path) -> Result<bool, EnvError> {
    if dir.join("video_hard/video99.mp4").is_file() && dir.join("video_easy/video9.mp4").is_file() {
        return Ok(false);
    }
    let parent = dir.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(|e| video_error(parent, e))?;
    let partial = parent.join(format!(
        ".{}.partial-{}",
        dir.file_name()
            .map(|n| n.to_string_lossy())
            .unwrap_or_default(),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&partial);
    write_standin_set(&standin_photos_dir()?, &partial)?;
    match std::fs::rename(&partial, dir) {
        Ok(()) => Ok(true),
        // Another process finished first: its set is the same.
        Err(_) if dir.join("video_hard/video99.mp4").is_file() => {
            let _ = std::fs::remove_dir_all(&partial);
            Ok(false)
        }
        Err(e) => Err(video_error(dir, e)),
    }
}

/// Writes the stand-in set under `out` from the [`STANDIN_PHOTOS`] in `photos`: ten
/// gentle pans (one per photograph) for video-easy, a hundred faster pans with zoom (ten
/// paths per photograph) for video-hard. Deterministic: the same photographs give the
/// same clips.
pub fn write_standin_set(photos: &Path, out: &Path) -> Result<StandinSet, EnvError> {
    let images = STANDIN_PHOTOS
        .iter()
        .map(|name| read_png_rgb(&photos.join(name)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut written = [0usize; 2];
    for (slot, (dir, count)) in [("video_easy", 10usize), ("video_hard", 100)]
        .into_iter()
        .enumerate()
    {
        let dir = out.join(dir);
        std::fs::create_dir_all(&dir).map_err(|e| video_error(&dir, e))?;
        for i in 0..count {
            let (photo, path) = (i % images.len(), i / images.len());
            let pan = Pan::new(slot == 1, path, photo);
            let clip = pan.clip(&images[photo]);
            clip.write_mp4(&dir.join(format!("video{i}.mp4")), FPS)?;
            written[slot] += 1;
        }
    }
    Ok(StandinSet {
        root: out.to_path_buf(),
        easy: written[0],
        hard: written[1],
    })
}

/// One camera path over a photograph: a square window whose center follows a Lissajous
/// curve and whose size breathes, in fractions of the photograph's shorter side.
struct Pan {
    window: f32,
    zoom: f32,
    speed: [f32; 2],
    phase: [f32; 2],
}

impl Pan {
    fn new(hard: bool, path: usize, photo: usize) -> Self {
        let k = (path * 7 + photo * 3) as f32;
        if hard {
            Self {
                window: 0.45 + 0.03 * (path % 4) as f32,
                zoom: 0.15,
                speed: [1.0 + (path % 3) as f32, 1.0 + ((path + 1) % 2) as f32],
                phase: [0.7 * k, 1.3 * k],
            }
        } else {
            Self {
                window: 0.7,
                zoom: 0.0,
                speed: [1.0, 1.0],
                phase: [0.0, 0.25 * std::f32::consts::PI + 0.3 * k],
            }
        }
    }

    fn clip(&self, photo: &Rgb) -> Video {
        let short = photo.width.min(photo.height) as f32;
        let frames = (0..FRAMES)
            .map(|t| {
                let a = std::f32::consts::TAU * t as f32 / FRAMES as f32;
                let side = (short * self.window * (1.0 + self.zoom * a.sin())).min(short - 1.0);
                let span = |len: usize| len as f32 - side;
                let cx =
                    span(photo.width) * 0.5 * (1.0 + (self.speed[0] * a + self.phase[0]).sin());
                let cy =
                    span(photo.height) * 0.5 * (1.0 + (self.speed[1] * a + self.phase[1]).cos());
                let window = photo.crop(cx as usize, cy as usize, side as usize);
                resize_bilinear(&window, side as usize, side as usize, SIDE, SIDE)
            })
            .collect();
        Video {
            width: SIDE,
            height: SIDE,
            frames,
        }
    }
}

/// An RGB photograph, HWC.
struct Rgb {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl Rgb {
    fn crop(&self, left: usize, top: usize, side: usize) -> Vec<u8> {
        let mut out = Vec::with_capacity(side * side * 3);
        for y in top..top + side {
            let row = (y * self.width + left) * 3;
            out.extend_from_slice(&self.data[row..row + side * 3]);
        }
        out
    }
}

/// Reads an 8-bit grey, grey-alpha, RGB or RGBA (or palette) PNG as RGB.
fn read_png_rgb(path: &Path) -> Result<Rgb, EnvError> {
    let err = |e: &dyn std::fmt::Display| video_error(path, e);
    let file = std::fs::File::open(path).map_err(|e| {
        err(&format!(
            "{e} (the stand-in videos are made from scikit-image's photographs: run `cargo xtask setup`)"
        ))
    })?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().map_err(|e| err(&e))?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| err(&"the image is too large"))?;
    let mut buf = vec![0u8; size];
    let info = reader.next_frame(&mut buf).map_err(|e| err(&e))?;
    let channels = info.color_type.samples();
    let (width, height) = (info.width as usize, info.height as usize);
    let data = buf[..width * height * channels]
        .chunks_exact(channels)
        .flat_map(|p| match channels {
            1 | 2 => [p[0], p[0], p[0]],
            _ => [p[0], p[1], p[2]],
        })
        .collect();
    Ok(Rgb {
        width,
        height,
        data,
    })
}
