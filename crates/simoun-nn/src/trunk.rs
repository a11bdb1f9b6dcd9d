//! The conv trunk of each path: four 3x3 convolutions of 32 channels with ReLU (or a run of
//! them, for encoders that join two trunks halfway).

use crate::init;
use crate::valid_conv::ValidConv2d;
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use simoun_kernels::conv::ConvChoice;

/// Builds a [`ConvTrunk`].
#[derive(Config, Debug)]
pub struct ConvTrunkConfig {
    /// Input channels (3 per frame, `3 (k - 1)` for residuals).
    pub in_channels: usize,
    /// Channels of every layer.
    #[config(default = 32)]
    pub channels: usize,
    /// Stride of every layer after the first: 1 for DMControl, 2 for driving.
    #[config(default = 1)]
    pub later_stride: usize,
    /// Stride of the first layer (2; `later_stride` for the second half of a split trunk).
    #[config(default = 2)]
    pub first_stride: usize,
    /// Number of layers (4; 2 for each half of the early-fusion encoder's trunks).
    #[config(default = 4)]
    pub layers: usize,
    /// The convolution implementation.
    #[config(default = "ConvChoice::default()")]
    pub conv: ConvChoice,
}

impl ConvTrunkConfig {
    /// The trunk, orthogonally initialised.
    pub fn init(&self, device: &Device) -> ConvTrunk {
        let c = self.channels;
        let conv = |c_in, stride| init::conv(c_in, c, 3, stride, device).with_choice(self.conv);
        let first = conv(self.in_channels, self.first_stride);
        ConvTrunk {
            convs: std::iter::once(first)
                .chain((1..self.layers).map(|_| conv(c, self.later_stride)))
                .collect(),
        }
    }

    /// Output height and width for an input of `h x w`; `None` when the frames are too
    /// small for the four 3x3 layers at these strides (or a stride is 0), which a config
    /// check should report before a trunk is built.
    pub fn checked_output_size(&self, h: usize, w: usize) -> Option<(usize, usize)> {
        let layer = |n: usize, s: usize| (n >= 3 && s > 0).then(|| (n - 3) / s + 1);
        if self.layers == 0 {
            return Some((h, w));
        }
        let (mut h, mut w) = (layer(h, self.first_stride)?, layer(w, self.first_stride)?);
        for _ in 1..self.layers {
            h = layer(h, self.later_stride)?;
            w = layer(w, self.later_stride)?;
        }
        Some((h, w))
    }

    /// Output height and width for an input of `h x w`.
    ///
    /// # Panics
    /// If [`Self::checked_output_size`] is `None`.
    pub fn output_size(&self, h: usize, w: usize) -> (usize, usize) {
        self.checked_output_size(h, w).unwrap_or_else(|| {
            panic!(
                "{h}x{w} frames are too small for the trunk's {} layers at later stride {}",
                self.layers, self.later_stride
            )
        })
    }
}

/// Conv + ReLU layers (four unless configured): `[B, C_in, H, W] -> [B, 32, h, w]`.
#[derive(Module, Debug)]
pub struct ConvTrunk {
    convs: Vec<ValidConv2d>,
}

impl ConvTrunk {
    /// The feature map of an image batch.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.convs.iter().fold(x, |x, conv| conv.forward_relu(x))
    }

    /// The feature map with `shift` applied to the input of every layer after the first
    /// (TSM's temporal shift).
    pub fn forward_shifting(
        &self,
        x: Tensor<4>,
        shift: impl Fn(Tensor<4>) -> Tensor<4>,
    ) -> Tensor<4> {
        let (first, rest) = self.convs.split_first().expect("at least one layer");
        rest.iter()
            .fold(first.forward_relu(x), |x, conv| conv.forward_relu(shift(x)))
    }
}
