//! Replay batches as device tensors, with L_con's augmented views.

use super::Agent;
use crate::config::RlAugmentation;
use burn::tensor::Device;
use burn::tensor::{DType, Int, Tensor, TensorData};
use rand_chacha::ChaCha12Rng;
use simoun_losses::{Augmentation, ContrastivePairing, crop, random_conv, random_shift};
use simoun_replay::Batch;
use std::borrow::Cow;

/// A batch on the device: observations as `[B, k, c, H, W]` in `[0, 1]` for pixels (`c`
/// planes per frame: RGB, and the flow's two where the motion path reads it) or
/// `[B, S]` for states (then stored as `[B, 1, 1, 1, S]`).
#[derive(Debug, Clone)]
pub struct BatchTensors {
    /// Observations as the RL losses see them: clean for Simoun (Sec. 3.2: augmented
    /// frames serve representation learning only), the first augmented view for the
    /// baselines that augment them (`rl_augmentation`). `L_Q`, `L_pi`, `L_tran`, `L_re`
    /// and the curiosity read it.
    pub obs: Tensor<5>,
    /// Next observations, as `obs`.
    pub next_obs: Tensor<5>,
    /// DrQ's further views of the observations (`q_augmentations - 1`), whose Q losses
    /// are averaged with `obs`'s.
    pub extra_obs: Vec<Tensor<5>>,
    /// DrQ's further views of the next observations (`target_augmentations - 1`), whose
    /// targets are averaged with `next_obs`'s.
    pub extra_next_obs: Vec<Tensor<5>>,
    /// SVEA's strongly augmented copy of `obs` (random conv), when SVEA is on.
    pub strong_obs: Option<Tensor<5>>,
    /// L_con's query view of the observations (augmented), for the online encoder.
    pub obs_query: Tensor<5>,
    /// L_con's key view (augmented), for the momentum encoder.
    pub obs_key: Tensor<5>,
    /// Actions `[B, A]`.
    pub action: Tensor<2>,
    /// Environment rewards `[B, 1]`.
    pub reward: Tensor<2>,
    /// The largest `|r^e|` of the batch, taken on the host where the rewards come from:
    /// Eq. 13's `r^e_max` follows it without a read from the device.
    pub reward_abs_max: f32,
    /// 0 after terminal steps `[B, 1]`.
    pub not_done: Tensor<2>,
}

impl Agent {
    /// Device tensors of a sampled pixel batch of frames stored at `[height, width]`
    /// (larger than the encoder's input only for crops). L_con's two views get the
    /// configured augmentation; the RL losses' frames get `rl_augmentation`'s (none for
    /// Simoun).
    pub fn pixel_batch(&mut self, batch: &Batch<u8>, stored: [usize; 2]) -> BatchTensors {
        let size = self.encoder_size().unwrap_or(stored);
        let b = batch.size;
        let channels = self
            .config
            .encoder
            .as_ref()
            .map_or(3, |e| e.frame_channels());
        let shape = [b, batch.stack, channels, size[0], size[1]];
        let device = self.device.clone();
        let to_tensor = |bytes: &[u8]| unit_tensor(bytes, shape, &device);
        let mode = match self.config.augmentation {
            Augmentation::Mixed => {
                if rand::Rng::random::<bool>(&mut self.rng) {
                    Augmentation::Shift
                } else {
                    Augmentation::Conv
                }
            }
            other => other,
        };
        let obs_bytes = centered(&batch.obs, b, stored, size);
        // Simoun's clean stacks and next stacks share all but one frame per sample.
        let (obs, clean_next) = match self.config.rl_augmentation {
            RlAugmentation::None => {
                let next_bytes = centered(&batch.next_obs, b, stored, size);
                let (obs, next) = unit_pair(&obs_bytes, &next_bytes, shape, &self.device);
                (obs, Some(next))
            }
            _ => (to_tensor(&obs_bytes), None),
        };
        let conv = self
            .config
            .encoder
            .as_ref()
            .map(|e| e.conv)
            .unwrap_or_default();
        let [h, w] = size;
        let view = |rng: &mut ChaCha12Rng| match mode {
            Augmentation::None => obs.clone(),
            Augmentation::Shift => to_tensor(&random_shift(&obs_bytes, b, h, w, 4, rng)),
            Augmentation::Conv | Augmentation::Mixed => random_conv(obs.clone(), rng, conv),
            Augmentation::Crop => to_tensor(&crop(&batch.obs, b, stored, size, Some(rng))),
        };
        // Eq. 3's clean anchor reads the RL pass's features: no query view is drawn.
        let (query, key) = match self.config.contrastive_pairing {
            ContrastivePairing::AugmentedViews => {
                let query = view(&mut self.rng);
                (query, view(&mut self.rng))
            }
            ContrastivePairing::CleanAnchor => (obs.clone(), view(&mut self.rng)),
        };
        let augmented = self.config.rl_augmentation;
        let (obs, next_obs, extra_obs, extra_next_obs) = match clean_next {
            Some(next) => (obs, next, vec![], vec![]),
            None => {
                let mut view = |bytes: &[u8]| match augmented {
                    RlAugmentation::Shift => to_tensor(&random_shift(
                        &centered(bytes, b, stored, size),
                        b,
                        h,
                        w,
                        4,
                        &mut self.rng,
                    )),
                    _ => to_tensor(&crop(bytes, b, stored, size, Some(&mut self.rng))),
                };
                let mut obs_views: Vec<_> = (0..self.config.q_augmentations)
                    .map(|_| view(&batch.obs))
                    .collect();
                let mut next_views: Vec<_> = (0..self.config.target_augmentations)
                    .map(|_| view(&batch.next_obs))
                    .collect();
                let (obs, next_obs) = (obs_views.remove(0), next_views.remove(0));
                (obs, next_obs, obs_views, next_views)
            }
        };
        let strong_obs = self
            .config
            .svea
            .map(|_| random_conv(obs.clone(), &mut self.rng, conv));
        BatchTensors {
            extra_obs,
            extra_next_obs,
            strong_obs,
            ..self.tensors(obs, next_obs, [query, key], batch)
        }
    }

    /// The encoder's input `[height, width]` (`None` in state mode).
    pub(super) fn encoder_size(&self) -> Option<[usize; 2]> {
        self.config.encoder.as_ref().map(|e| [e.height, e.width])
    }

    /// Device tensors of a sampled state batch (`frame_len` values per state).
    pub fn state_batch(&self, batch: &Batch<f32>) -> BatchTensors {
        let shape = [batch.size, 1, 1, 1, batch.frame_len];
        let t =
            |v: &[f32]| Tensor::<5>::from_data(TensorData::new(v.to_vec(), shape), &self.device);
        let obs = t(&batch.obs);
        self.tensors(obs.clone(), t(&batch.next_obs), [obs.clone(), obs], batch)
    }

    fn tensors<T>(
        &self,
        obs: Tensor<5>,
        next_obs: Tensor<5>,
        [obs_query, obs_key]: [Tensor<5>; 2],
        batch: &Batch<T>,
    ) -> BatchTensors {
        let b = batch.size;
        let col =
            |v: &[f32]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [b, 1]), &self.device);
        BatchTensors {
            obs,
            next_obs,
            extra_obs: vec![],
            extra_next_obs: vec![],
            strong_obs: None,
            obs_query,
            obs_key,
            action: Tensor::from_data(
                TensorData::new(batch.action.clone(), [b, self.action_dim]),
                &self.device,
            ),
            reward: col(&batch.reward),
            reward_abs_max: batch.reward.iter().fold(0.0, |m, r| m.max(r.abs())),
            not_done: col(&batch.not_done),
        }
    }

    /// Observation tensor for acting from host frames of `shape`, center-cropped to the
    /// encoder's input where they are stored larger (CURL's crop).
    pub fn obs_tensor_pixels(&self, obs: &[u8], shape: [usize; 5]) -> Tensor<5> {
        let [b, k, c, hs, ws] = shape;
        match self.encoder_size() {
            Some([h, w]) if [h, w] != [hs, ws] => {
                let cropped = crop(obs, b, [hs, ws], [h, w], None);
                unit_tensor(&cropped, [b, k, c, h, w], &self.device)
            }
            _ => unit_tensor(obs, shape, &self.device),
        }
    }

    /// Observation tensor for acting from a state vector.
    pub fn obs_tensor_state(&self, state: &[f32]) -> Tensor<5> {
        Tensor::from_data(
            TensorData::new(state.to_vec(), [1, 1, 1, 1, state.len()]),
            &self.device,
        )
    }
}

/// Stacks stored at `stored` at the encoder's `size`: the stored bytes themselves
/// (borrowed: no copy on Simoun's path), or their center crop.
fn centered(bytes: &[u8], batch: usize, stored: [usize; 2], size: [usize; 2]) -> Cow<'_, [u8]> {
    if stored == size {
        Cow::Borrowed(bytes)
    } else {
        Cow::Owned(crop(bytes, batch, stored, size, None))
    }
}

/// Pixel bytes `shape` uploaded as bytes (a quarter of the floats' size: on a GPU the
/// upload crosses the bus) and made floats in `[0, 1]` on the device, `x / 255` as the
/// host would compute it. A device without byte tensors (wgpu: WGSL has no `u8`) gets
/// the same bytes packed four to a 32-bit word, unpacked there.
pub(super) fn unit_tensor(bytes: &[u8], shape: [usize; 5], device: &Device) -> Tensor<5> {
    let values = if device.supports_dtype(DType::U8) {
        let data = TensorData::new(bytes.to_vec(), shape);
        Tensor::<5, Int>::from_data(data, (device, DType::U8))
    } else {
        unpacked_words(bytes, device).reshape(shape)
    };
    values.float().div_scalar(255.0)
}

/// `bytes` as 32-bit little-endian words (the last one zero-padded), uploaded as the
/// device's 32-bit ints and split back into one int per byte, in order.
fn unpacked_words(bytes: &[u8], device: &Device) -> Tensor<1, Int> {
    let words: Vec<i32> = bytes
        .chunks(4)
        .map(|c| {
            let mut w = [0u8; 4];
            w[..c.len()].copy_from_slice(c);
            i32::from_le_bytes(w)
        })
        .collect();
    let n = words.len();
    let words = Tensor::<1, Int>::from_data(TensorData::new(words, [n]), (device, DType::I32));
    // Byte j of a word is bits 8j..8j+8; the arithmetic shift's sign bits are masked off.
    let lanes: Vec<Tensor<1, Int>> = (0..4)
        .map(|j| {
            words
                .clone()
                .bitwise_right_shift_scalar(8 * j)
                .bitwise_and_scalar(0xff)
        })
        .collect();
    Tensor::<1, Int>::stack::<2>(lanes, 1)
        .reshape([4 * n])
        .narrow(0, 0, bytes.len())
}

/// A batch's stacks and next stacks (`shape` each) as unit floats. A next stack from the
/// replay is its stack shifted by one frame, so each sample's `k + 1` distinct frames are
/// uploaded once and both tensors are views of them (at batch 128, 84x84, `k = 3`: 10.8 MB
/// of bytes where the two stacks as floats were 65 MB); a batch whose stacks are not
/// shifted (made by hand) is uploaded as two.
pub(super) fn unit_pair(
    obs: &[u8],
    next: &[u8],
    shape: [usize; 5],
    device: &Device,
) -> (Tensor<5>, Tensor<5>) {
    let [b, k, c, h, w] = shape;
    let frame = c * h * w;
    let stack = k * frame;
    let shifted = (0..b).all(|i| {
        let (o, n) = (
            &obs[i * stack..(i + 1) * stack],
            &next[i * stack..(i + 1) * stack],
        );
        o[frame..] == n[..stack - frame]
    });
    if !shifted {
        return (
            unit_tensor(obs, shape, device),
            unit_tensor(next, shape, device),
        );
    }
    let mut joined = Vec::with_capacity(b * (stack + frame));
    for i in 0..b {
        joined.extend_from_slice(&obs[i * stack..(i + 1) * stack]);
        joined.extend_from_slice(&next[(i + 1) * stack - frame..(i + 1) * stack]);
    }
    let frames = unit_tensor(&joined, [b, k + 1, c, h, w], device);
    (frames.clone().narrow(1, 0, k), frames.narrow(1, 1, k))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(t: Tensor<5>) -> Vec<f32> {
        crate::agent::device_reads::read_floats(t)
    }

    /// The shared upload gives the stacks the separate uploads give, bit for bit, and a
    /// batch that is not shifted falls back to two uploads with the same values.
    #[test]
    fn a_shared_upload_gives_both_stacks() {
        let device = Device::flex();
        let (b, k, frame) = (3, 3, 3 * 2 * 2);
        let shape = [b, k, 3, 2, 2];
        let frames: Vec<Vec<u8>> = (0..b * (k + 1))
            .map(|f| (0..frame).map(|i| (f * 37 + i * 11) as u8).collect())
            .collect();
        let stacks = |offset: usize| -> Vec<u8> {
            let mut out = Vec::new();
            for s in 0..b {
                for j in 0..k {
                    out.extend_from_slice(&frames[s * (k + 1) + j + offset]);
                }
            }
            out
        };
        let (obs, next) = (stacks(0), stacks(1));
        let host = |bytes: &[u8]| {
            bytes
                .iter()
                .map(|&x| f32::from(x) / 255.0)
                .collect::<Vec<_>>()
        };
        let (o, n) = unit_pair(&obs, &next, shape, &device);
        assert_eq!(values(o), host(&obs));
        assert_eq!(values(n), host(&next));
        let mut unshifted = next.clone();
        unshifted[0] ^= 1;
        let (o, n) = unit_pair(&obs, &unshifted, shape, &device);
        assert_eq!(values(o), host(&obs));
        assert_eq!(values(n), host(&unshifted));
    }

    /// The packed upload of devices without byte tensors gives every byte back in order,
    /// the high ones (sign bit of the word) and a last word that is only partly filled too.
    #[test]
    fn packed_words_unpack_to_the_bytes() {
        let device = Device::flex();
        let bytes: Vec<u8> = (0..4 * 6 + 3).map(|i| (i * 53 + 200) as u8).collect();
        let unpacked =
            crate::agent::device_reads::read_floats(unpacked_words(&bytes, &device).float());
        let expected: Vec<f32> = bytes.iter().map(|&b| f32::from(b)).collect();
        assert_eq!(unpacked, expected);
        assert!(bytes.iter().any(|&b| b >= 128));
    }
}
