//! `simoun analyze RUN_DIR --masks DIR`: Fig. 7 of the paper, the structure masks `X^m`
//! and `X^a` of Eq. 5 beside the frames they come from, as PNGs.
//!
//! Each picture is one replay state: its three newest frames (t-2, t-1, t), then the
//! masks of the trained encoder as heat maps (the mean over channels of `|X|`, bilinearly
//! enlarged from the trunk's grid to the frame and scaled to its own maximum), then each
//! mask laid over frame t; a second row shows the same for the encoder at initialisation.

use crate::embedding_analysis::{CheckpointSample, inference_encoder};
use anyhow::{Context, Result, bail};
use burn::tensor::Tensor;
use simoun_sac::Agent;
use std::path::{Path, PathBuf};

/// Panels per row: three frames, two heat maps, two overlays.
const PANELS: usize = 7;
/// Pixels between panels.
const GAP: usize = 2;

/// Writes `states` pictures of the structure masks of `run_dir`'s last checkpoint to
/// `out` (`masks-01.png`, ...), the states drawn from the replay with `seed`. Returns the
/// files written.
pub fn write_mask_figures(
    run_dir: &Path,
    out: &Path,
    states: usize,
    seed: u64,
) -> Result<Vec<PathBuf>> {
    let sample = CheckpointSample::load(run_dir, states, seed)?;
    let k = sample.frames;
    if k < 3 {
        bail!("Fig. 7's masks come from three frames; this run has k = {k}");
    }
    let [h, w] = sample.config.frame_dims();
    let per_stack = k * 3 * h * w;
    let trained = masks(&sample.trained, &sample.stacks, states, [k, h, w])?;
    let initial = masks(&sample.initial, &sample.stacks, states, [k, h, w])?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut written = Vec::new();
    for i in 0..states {
        let stack = &sample.stacks[i * per_stack..(i + 1) * per_stack];
        let frame = |f: usize| -> Vec<[u8; 3]> {
            let base = f * 3 * h * w;
            (0..h * w)
                .map(|p| {
                    [
                        stack[base + p],
                        stack[base + h * w + p],
                        stack[base + 2 * h * w + p],
                    ]
                })
                .collect()
        };
        let frames = [frame(k - 3), frame(k - 2), frame(k - 1)];
        let width = PANELS * w + (PANELS - 1) * GAP;
        let height = 2 * h + GAP;
        let mut image = vec![255u8; width * height * 3];
        for (row, maps) in [&trained[i], &initial[i]].into_iter().enumerate() {
            let heat_m = heat(&maps.0);
            let heat_a = heat(&maps.1);
            let panels: [Vec<[u8; 3]>; PANELS] = [
                frames[0].clone(),
                frames[1].clone(),
                frames[2].clone(),
                heat_m.clone(),
                heat_a.clone(),
                blend(&frames[2], &heat_m, &maps.0),
                blend(&frames[2], &heat_a, &maps.1),
            ];
            for (p, panel) in panels.iter().enumerate() {
                for y in 0..h {
                    for x in 0..w {
                        let at = ((row * (h + GAP) + y) * width + p * (w + GAP) + x) * 3;
                        image[at..at + 3].copy_from_slice(&panel[y * w + x]);
                    }
                }
            }
        }
        let path = out.join(format!("masks-{:02}.png", i + 1));
        write_png(&path, &image, width, height)?;
        written.push(path);
    }
    Ok(written)
}

/// Per state, `(|X^m|, |X^a|)` averaged over channels, enlarged to the frame, in `[0, 1]`.
type MaskPair = (Vec<f32>, Vec<f32>);

fn masks(agent: &Agent, stacks: &[u8], n: usize, [k, h, w]: [usize; 3]) -> Result<Vec<MaskPair>> {
    let encoder = inference_encoder(agent)?;
    let per_stack = k * 3 * h * w;
    let mut out = Vec::with_capacity(n);
    for start in (0..n).step_by(16) {
        let b = 16.min(n - start);
        let obs = agent.obs_tensor_pixels(
            &stacks[start * per_stack..(start + b) * per_stack],
            [b, k, 3, h, w],
        );
        let (x_m, x_a) = encoder.structure_masks(obs).context(
            "the run's encoder has no structural interactive module (agent.encoder.interaction \
             = \"structural\"), so it has no structure masks",
        )?;
        let (m, a) = (to_frame(x_m, h, w), to_frame(x_a, h, w));
        for j in 0..b {
            out.push((
                normalise(&m[j * h * w..(j + 1) * h * w]),
                normalise(&a[j * h * w..(j + 1) * h * w]),
            ));
        }
    }
    Ok(out)
}

/// `[B, c, h', w']` to the mean over channels of its magnitude, bilinearly resized to
/// `h x w`, flattened.
fn to_frame(mask: Tensor<4>, h: usize, w: usize) -> Vec<f32> {
    use burn::tensor::module::interpolate;
    use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
    let magnitude = mask.abs().mean_dim(1);
    let resized = interpolate(
        magnitude,
        InterpolateOptions::new(InterpolateMode::Bilinear)
            .with_align_corners(false)
            .with_output_size([h, w]),
    );
    resized
        .into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .unwrap_or_default()
}

/// Scales to `[0, 1]` by the map's own range (a flat map is all zero).
fn normalise(v: &[f32]) -> Vec<f32> {
    let (lo, hi) = v
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
    let range = hi - lo;
    v.iter()
        .map(|&x| if range > 0.0 { (x - lo) / range } else { 0.0 })
        .collect()
}

/// A black-red-yellow-white heat colour for each value in `[0, 1]`.
fn heat(v: &[f32]) -> Vec<[u8; 3]> {
    v.iter()
        .map(|&x| {
            let x = x.clamp(0.0, 1.0);
            let c = |t: f32| (t.clamp(0.0, 1.0) * 255.0) as u8;
            [c(3.0 * x), c(3.0 * x - 1.0), c(3.0 * x - 2.0)]
        })
        .collect()
}

/// The heat colours over `frame`, weighted by the mask's value.
fn blend(frame: &[[u8; 3]], heat: &[[u8; 3]], mask: &[f32]) -> Vec<[u8; 3]> {
    frame
        .iter()
        .zip(heat)
        .zip(mask)
        .map(|((f, h), &m)| {
            let a = 0.7 * m.clamp(0.0, 1.0);
            [0, 1, 2].map(|c| (f[c] as f32 * (1.0 - a) + h[c] as f32 * a) as u8)
        })
        .collect()
}

fn write_png(path: &Path, rgb: &[u8], width: usize, height: usize) -> Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder
        .write_header()
        .with_context(|| format!("writing {}", path.display()))?;
    writer
        .write_image_data(rgb)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heat_runs_black_to_white_and_blend_keeps_unmasked_pixels() {
        assert_eq!(heat(&[0.0, 1.0]), vec![[0, 0, 0], [255, 255, 255]]);
        assert_eq!(normalise(&[2.0, 4.0, 3.0]), vec![0.0, 1.0, 0.5]);
        assert_eq!(normalise(&[1.0, 1.0]), vec![0.0, 0.0]);
        let frame = [[10, 20, 30], [10, 20, 30]];
        let out = blend(&frame, &[[255, 0, 0], [255, 0, 0]], &[0.0, 1.0]);
        assert_eq!(out[0], [10, 20, 30]);
        assert!(out[1][0] > 150 && out[1][1] < 20);
    }
}
