//! `L_con` (the appearance objective): InfoNCE between two augmentations of the same
//! observation, the other observations of the batch as negatives, with CURL's learnable
//! bilinear similarity `q^T W k` and keys from the momentum encoder.

use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::Initializer;
use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Int, Tensor};

/// Builds a [`Contrastive`] head.
#[derive(Config, Debug)]
pub struct ContrastiveConfig {
    /// Size of queries and keys.
    pub d_latent: usize,
}

impl ContrastiveConfig {
    /// The head with `W` drawn like CURL's `torch.rand`.
    pub fn init(&self, device: &Device) -> Contrastive {
        Contrastive {
            w: Initializer::Uniform { min: 0.0, max: 1.0 }
                .init([self.d_latent, self.d_latent], device),
        }
    }
}

/// The bilinear InfoNCE head.
#[derive(Module, Debug)]
pub struct Contrastive {
    w: Param<Tensor<2>>,
}

impl Contrastive {
    /// A head with a given `W` (for tests and imports).
    pub fn from_weight(w: Tensor<2>) -> Self {
        Self {
            w: Param::from_tensor(w),
        }
    }

    /// `[B, B]` logits `q W k^T`, minus each row's max for stability (as CURL).
    pub fn logits(&self, queries: Tensor<2>, keys: Tensor<2>) -> Tensor<2> {
        let logits = queries.matmul(self.w.val().matmul(keys.transpose()));
        let max = logits.clone().max_dim(1).detach();
        logits - max
    }

    /// Cross-entropy of each query against its own key (the diagonal). Keys are detached:
    /// they come from the momentum encoder.
    pub fn loss(&self, queries: Tensor<2>, keys: Tensor<2>) -> Tensor<1> {
        let [b, _] = queries.dims();
        let device = queries.device();
        let log_p = log_softmax(self.logits(queries, keys.detach()), 1);
        let labels = Tensor::<1, Int>::arange(0..b as i64, &device).reshape([b, 1]);
        log_p.gather(1, labels).mean().neg()
    }
}
