//! The pixel encoder an agent runs: Simoun's dual path or one of the encodings it is
//! compared with, behind one type so that the agent's update reads the same for all.

use crate::dual_path::{DualPathEncoder, EncoderOutput};
use crate::early_fusion::EarlyFusionEncoder;
use crate::head::FeatureHead;
use crate::single_path::{SinglePathEncoder, SinglePathInput};
use burn::module::Module;
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// Which encoder reads the frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EncoderArchitecture {
    /// Simoun: the motion path on residuals and the appearance path on frames, with the
    /// interaction and the fusion.
    #[default]
    DualPath,
    /// Stacked frames (SAC, CURL, DrQ, SVEA, DeepMDP; Fig. 6 left and right).
    Stacked,
    /// Each frame encoded apart, the maps concatenated (Fig. 6 left).
    IndividualFrames,
    /// Flare's latent flow (Fig. 6 left, the Flare baseline).
    LatentFlow,
    /// The motion path alone (Fig. 6 middle).
    MotionPath,
    /// The appearance path alone, on the newest frame (Fig. 6 middle).
    AppearancePath,
    /// **[R]** TSM's single stream with temporal shifts (Sec. 3.8, Fig. A11b).
    TemporalShift,
    /// **[R]** Convolutional early fusion of a flow stream and an appearance stream
    /// (Sec. 3.8, Fig. A11b).
    EarlyFusion,
}

impl EncoderArchitecture {
    /// How a single-path architecture reads the frames (`None` for the two-stream ones).
    pub fn single_path_input(self) -> Option<SinglePathInput> {
        match self {
            Self::DualPath | Self::EarlyFusion => None,
            Self::Stacked => Some(SinglePathInput::Stacked),
            Self::IndividualFrames => Some(SinglePathInput::IndividualFrames),
            Self::LatentFlow => Some(SinglePathInput::LatentFlow),
            Self::MotionPath => Some(SinglePathInput::Residuals),
            Self::AppearancePath => Some(SinglePathInput::NewestFrame),
            Self::TemporalShift => Some(SinglePathInput::TemporalShift),
        }
    }
}

/// Simoun's dual-path encoder, a single-path one, or the early-fusion one.
// An agent holds two (online and momentum), moved only when an optimizer or a soft update
// replaces them: the size difference costs nothing worth a Box through burn's Module.
#[allow(clippy::large_enum_variant)]
#[derive(Module, Debug)]
pub enum PixelEncoder {
    /// Motion and appearance paths.
    DualPath(DualPathEncoder),
    /// One trunk and one head.
    SinglePath(SinglePathEncoder),
    /// Two streams joined halfway, one head.
    EarlyFusion(EarlyFusionEncoder),
}

impl PixelEncoder {
    /// The state and features of a batch `[B, k, c, H, W]`. A single path (and the early
    /// fusion) has one feature, which is the state and serves as both the motion and the
    /// appearance feature (so that Simoun's losses apply to it, as Fig. 6 left compares
    /// them).
    pub fn forward(&self, obs: Tensor<5>) -> EncoderOutput {
        match self {
            Self::DualPath(e) => e.forward(obs),
            Self::SinglePath(e) => single_output(e.forward(obs)),
            Self::EarlyFusion(e) => single_output(e.forward(obs)),
        }
    }

    /// [`Self::forward`] and the conv map a single path's head reads (`[B, maps * C, h, w]`),
    /// from one trunk pass: a second head on that map (DrQ's actor's) reads it. `None`
    /// for the two-stream encoders, whose state is no single head's.
    pub fn forward_with_head_input(&self, obs: Tensor<5>) -> Option<(EncoderOutput, Tensor<4>)> {
        match self {
            Self::SinglePath(e) => {
                let map = e.head_input(obs);
                Some((single_output(e.head().forward(map.clone())), map))
            }
            Self::DualPath(_) | Self::EarlyFusion(_) => None,
        }
    }

    /// The conv map a single path's head reads, without the head (see
    /// [`Self::forward_with_head_input`]); `None` for the two-stream encoders.
    pub fn head_input(&self, obs: Tensor<5>) -> Option<Tensor<4>> {
        match self {
            Self::SinglePath(e) => Some(e.head_input(obs)),
            Self::DualPath(_) | Self::EarlyFusion(_) => None,
        }
    }

    /// The single path's head (`None` for the two-stream encoders).
    pub fn feature_head(&self) -> Option<&FeatureHead> {
        match self {
            Self::SinglePath(e) => Some(e.head()),
            Self::DualPath(_) | Self::EarlyFusion(_) => None,
        }
    }

    /// [`DualPathEncoder::forward_with_frame_features`]; `None` for a single path, which
    /// has no per-frame appearance features.
    pub fn forward_with_frame_features(
        &self,
        obs: Tensor<5>,
    ) -> Option<(EncoderOutput, Vec<Tensor<2>>)> {
        match self {
            Self::DualPath(e) => Some(e.forward_with_frame_features(obs)),
            Self::SinglePath(_) | Self::EarlyFusion(_) => None,
        }
    }

    /// The appearance feature of an augmented `view` of `obs` (L_con's queries and keys):
    /// see [`DualPathEncoder::appearance`]; a single path and the early fusion encode the view.
    pub fn appearance(&self, obs: Tensor<5>, view: Tensor<5>) -> Tensor<2> {
        match self {
            Self::DualPath(e) => e.appearance(obs, view),
            Self::SinglePath(e) => e.forward(view),
            Self::EarlyFusion(e) => e.forward(view),
        }
    }

    /// The structural interaction's beta, if there is one.
    pub fn beta(&self) -> Option<f32> {
        match self {
            Self::DualPath(e) => e.beta(),
            Self::SinglePath(_) | Self::EarlyFusion(_) => None,
        }
    }

    /// The structural interaction's beta as a `[1]` tensor, if there is one: read it with
    /// other values, where every read from a GPU is a synchronisation.
    pub fn beta_tensor(&self) -> Option<Tensor<1>> {
        match self {
            Self::DualPath(e) => e.beta_tensor(),
            Self::SinglePath(_) | Self::EarlyFusion(_) => None,
        }
    }

    /// The dual-path encoder, if this is one (the embedding analyses read its paths).
    pub fn dual_path(&self) -> Option<&DualPathEncoder> {
        match self {
            Self::DualPath(e) => Some(e),
            Self::SinglePath(_) | Self::EarlyFusion(_) => None,
        }
    }
}

fn single_output(feature: Tensor<2>) -> EncoderOutput {
    EncoderOutput {
        state: feature.clone(),
        motion: feature.clone(),
        appearance: feature,
    }
}
