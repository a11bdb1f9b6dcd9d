//! Augmentations of the appearance path (Sec. 3.5); the motion path is never augmented.

use burn::tensor::{Tensor, TensorData};
use rand::Rng;
use rand::distr::Distribution;
use serde::{Deserialize, Serialize};
use simoun_kernels::conv::{ConvChoice, conv2d_padded};

/// Which augmentation the appearance path sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Augmentation {
    /// None.
    None,
    /// Pad 4 (replicating the border) and crop back at a random offset (DrQ).
    Shift,
    /// One random 3x3 convolution per batch (Lee et al.): the paper's default.
    Conv,
    /// Shift or conv, chosen at random for each batch.
    Mixed,
    /// CURL's random crop: each view a random window of frames stored larger than the
    /// encoder's input.
    Crop,
}

/// Random shift on host bytes: `frames` is `[B, k, 3, H, W]` u8; each sample's whole stack
/// moves by the same offset in `[-pad, pad]^2`, with replicated borders.
pub fn random_shift(
    frames: &[u8],
    batch: usize,
    h: usize,
    w: usize,
    pad: usize,
    rng: &mut impl Rng,
) -> Vec<u8> {
    let per_sample = frames.len() / batch;
    let planes = per_sample / (h * w);
    let mut out = vec![0u8; frames.len()];
    for b in 0..batch {
        let dy = rng.random_range(0..=2 * pad) as isize - pad as isize;
        let dx = rng.random_range(0..=2 * pad) as isize - pad as isize;
        for p in 0..planes {
            let base = b * per_sample + p * h * w;
            for y in 0..h {
                let sy = (y as isize + dy).clamp(0, h as isize - 1) as usize;
                let src_row = &frames[base + sy * w..base + (sy + 1) * w];
                let dst_row = &mut out[base + y * w..base + (y + 1) * w];
                for (x, d) in dst_row.iter_mut().enumerate() {
                    *d = src_row[(x as isize + dx).clamp(0, w as isize - 1) as usize];
                }
            }
        }
    }
    out
}

/// A window of every sample of `frames` (`[B, k, 3, hs, ws]` u8) at `[h, w]`: each
/// sample's whole stack at one offset, drawn uniformly in `[0, hs - h] x [0, ws - w]`
/// (CURL's random crop), or the center (`rng = None`: acting and evaluation).
pub fn crop(
    frames: &[u8],
    batch: usize,
    [hs, ws]: [usize; 2],
    [h, w]: [usize; 2],
    mut rng: Option<&mut dyn rand::RngCore>,
) -> Vec<u8> {
    assert!(h <= hs && w <= ws, "a {h}x{w} crop of {hs}x{ws} frames");
    let per_sample = frames.len() / batch;
    let planes = per_sample / (hs * ws);
    let mut out = Vec::with_capacity(batch * planes * h * w);
    for b in 0..batch {
        let (top, left) = match rng.as_deref_mut() {
            Some(rng) => (rng.random_range(0..=hs - h), rng.random_range(0..=ws - w)),
            None => ((hs - h) / 2, (ws - w) / 2),
        };
        for p in 0..planes {
            let base = b * per_sample + p * hs * ws;
            for y in top..top + h {
                let row = base + y * ws + left;
                out.extend_from_slice(&frames[row..row + w]);
            }
        }
    }
    out
}

/// Random convolution: one 3x3, 3-to-3-channel filter with Xavier-normal weights, drawn
/// from `rng`, applied (padding 1) to every frame of `[B, k, 3, H, W]` with the
/// convolution `choice`. Frames with flow planes after their RGB (`[B, k, 5, H, W]`) get
/// it on the RGB planes; the flow passes unchanged (a colour augmentation).
pub fn random_conv(frames: Tensor<5>, rng: &mut impl Rng, choice: ConvChoice) -> Tensor<5> {
    let planes = frames.dims()[2];
    if planes > 3 {
        let flow = frames.clone().narrow(2, 3, planes - 3);
        let rgb = random_conv(simoun_nn::rgb_planes(frames), rng, choice);
        return Tensor::cat(vec![rgb, flow], 2);
    }
    let [b, k, c, h, w] = frames.dims();
    let std = (2.0f32 / (2.0 * (c * 9) as f32)).sqrt();
    let normal = rand_distr_normal(std);
    let weights: Vec<f32> = (0..c * c * 9).map(|_| normal.sample(rng)).collect();
    let device = frames.device();
    let weight = Tensor::<4>::from_data(TensorData::new(weights, [c, c, 3, 3]), &device);
    // Through the encoder's conv op: on the CPU backends all threads work on it (burn's
    // padded conv2d runs there on one thread).
    let bias = Tensor::zeros([c], &device);
    let out = conv2d_padded(frames.reshape([b * k, c, h, w]), weight, bias, 1, choice);
    out.reshape([b, k, c, h, w])
}

/// A zero-mean normal sampler built from uniforms (Box-Muller), to keep rand's core only.
fn rand_distr_normal(std: f32) -> impl Distribution<f32> {
    rand::distr::StandardUniform.map(move |(u1, u2): (f32, f32)| {
        let u1 = u1.max(f32::MIN_POSITIVE);
        std * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f32::consts::PI * u2).cos()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A random conv of frames with flow planes changes their RGB planes exactly as it
    /// changes RGB frames (the same draw) and passes the flow planes through.
    #[test]
    fn random_conv_leaves_flow_planes_alone() {
        use burn::tensor::{Device, Distribution};
        let device = Device::default();
        let frames = Tensor::<5>::random([2, 3, 5, 8, 8], Distribution::Uniform(0.0, 1.0), &device);
        let out = random_conv(
            frames.clone(),
            &mut rand::rngs::StdRng::seed_from_u64(9),
            ConvChoice::default(),
        );
        let rgb = random_conv(
            frames.clone().narrow(2, 0, 3),
            &mut rand::rngs::StdRng::seed_from_u64(9),
            ConvChoice::default(),
        );
        let diff = |a: Tensor<5>, b: Tensor<5>| (a - b).abs().max().into_scalar::<f32>();
        assert_eq!(
            diff(out.clone().narrow(2, 3, 2), frames.clone().narrow(2, 3, 2)),
            0.0
        );
        assert!(diff(out.clone().narrow(2, 0, 3), rgb) < 1e-6);
        assert!(
            diff(out.narrow(2, 0, 3), frames.narrow(2, 0, 3)) > 1e-3,
            "colours change"
        );
    }

    /// Every cropped sample is the window of its own stack at one offset within range
    /// (all planes alike); offsets vary between samples; the center crop is centered.
    #[test]
    fn crop_takes_one_window_per_sample() {
        let (batch, planes, hs, ws, h, w) = (16, 6, 12, 10, 8, 7);
        let frames: Vec<u8> = (0..batch * planes * hs * ws)
            .map(|i| (i * 7 % 251) as u8)
            .collect();
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let out = crop(&frames, batch, [hs, ws], [h, w], Some(&mut rng));
        assert_eq!(out.len(), batch * planes * h * w);
        let at =
            |b: usize, p: usize, y: usize, x: usize| frames[((b * planes + p) * hs + y) * ws + x];
        let mut offsets = std::collections::HashSet::new();
        for b in 0..batch {
            let sample = &out[b * planes * h * w..(b + 1) * planes * h * w];
            let found: Vec<(usize, usize)> = (0..=hs - h)
                .flat_map(|t| (0..=ws - w).map(move |l| (t, l)))
                .filter(|&(t, l)| {
                    (0..planes).all(|p| {
                        (0..h).all(|y| {
                            (0..w).all(|x| sample[(p * h + y) * w + x] == at(b, p, t + y, l + x))
                        })
                    })
                })
                .collect();
            assert_eq!(found.len(), 1, "sample {b} is one window of its stack");
            offsets.insert(found[0]);
        }
        assert!(offsets.len() > 4, "offsets vary: {offsets:?}");
        let center = crop(&frames, 1, [hs, ws], [h, w], None);
        assert_eq!(center[0], at(0, 0, (hs - h) / 2, (ws - w) / 2));
        assert_eq!(
            center[h * w - 1],
            at(0, 0, (hs - h) / 2 + h - 1, (ws - w) / 2 + w - 1)
        );
    }
}
