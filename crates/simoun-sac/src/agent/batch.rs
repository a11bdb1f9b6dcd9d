//! Replay batches as device tensors, with L_con's augmented views.

use super::Agent;
use burn::tensor::{Tensor, TensorData};
use rayon::prelude::*;
use simoun_losses::{Augmentation, random_conv, random_shift};
use simoun_replay::Batch;

/// A batch on the device: observations as `[B, k, 3, H, W]` in `[0, 1]` for pixels or
/// `[B, S]` for states (then stored as `[B, 1, 1, 1, S]`).
#[derive(Debug, Clone)]
pub struct BatchTensors {
    /// Observations, never augmented: what `L_Q`, `L_pi`, `L_tran`, `L_re` and the
    /// curiosity read (Sec. 3.2: augmented frames serve representation learning only).
    pub obs: Tensor<5>,
    /// Next observations, never augmented.
    pub next_obs: Tensor<5>,
    /// L_con's query view of the observations (augmented), for the online encoder.
    pub obs_query: Tensor<5>,
    /// L_con's key view (augmented), for the momentum encoder.
    pub obs_key: Tensor<5>,
    /// Actions `[B, A]`.
    pub action: Tensor<2>,
    /// Environment rewards `[B, 1]`.
    pub reward: Tensor<2>,
    /// 0 after terminal steps `[B, 1]`.
    pub not_done: Tensor<2>,
}

impl Agent {
    /// Device tensors of a sampled pixel batch of `[height, width]` frames; L_con's two
    /// views get the configured augmentation (nothing else is augmented).
    pub fn pixel_batch(&mut self, batch: &Batch<u8>, [height, width]: [usize; 2]) -> BatchTensors {
        let (b, h, w) = (batch.size, height, width);
        let shape = [b, batch.stack, 3, h, w];
        let to_tensor = |bytes: &[u8]| {
            Tensor::<5>::from_data(TensorData::new(unit_floats(bytes), shape), &self.device)
        };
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
        let obs = to_tensor(&batch.obs);
        let conv = self
            .config
            .encoder
            .as_ref()
            .map(|e| e.conv)
            .unwrap_or_default();
        let (query, key) = match mode {
            Augmentation::None => (obs.clone(), obs.clone()),
            Augmentation::Shift => (
                to_tensor(&random_shift(&batch.obs, b, h, w, 4, &mut self.rng)),
                to_tensor(&random_shift(&batch.obs, b, h, w, 4, &mut self.rng)),
            ),
            Augmentation::Conv | Augmentation::Mixed => (
                random_conv(obs.clone(), &mut self.rng, conv),
                random_conv(obs.clone(), &mut self.rng, conv),
            ),
        };
        let next_obs = to_tensor(&batch.next_obs);
        self.tensors(obs, next_obs, [query, key], batch)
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
            obs_query,
            obs_key,
            action: Tensor::from_data(
                TensorData::new(batch.action.clone(), [b, self.action_dim]),
                &self.device,
            ),
            reward: col(&batch.reward),
            not_done: col(&batch.not_done),
        }
    }

    /// Observation tensor for acting from host values.
    pub fn obs_tensor_pixels(&self, obs: &[u8], shape: [usize; 5]) -> Tensor<5> {
        Tensor::from_data(TensorData::new(unit_floats(obs), shape), &self.device)
    }

    /// Observation tensor for acting from a state vector.
    pub fn obs_tensor_state(&self, state: &[f32]) -> Tensor<5> {
        Tensor::from_data(
            TensorData::new(state.to_vec(), [1, 1, 1, 1, state.len()]),
            &self.device,
        )
    }
}

/// Pixel bytes as floats in `[0, 1]`, converted on all threads (a batch of 128 stacks
/// is 8 M bytes, done twice per update).
fn unit_floats(bytes: &[u8]) -> Vec<f32> {
    bytes.par_iter().map(|&x| f32::from(x) / 255.0).collect()
}
