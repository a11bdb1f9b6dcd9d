//! `L_con` (the appearance objective, Eq. 3): InfoNCE between two augmented views of the
//! same observation, the other observations of the batch as negatives. The similarity is
//! a switch: CURL's learnable bilinear `q^T W k` (keys from the momentum encoder), or the
//! plain dot product `q^T k` that Eq. 3 prints.

use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::Initializer;
use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Int, Tensor};
use serde::{Deserialize, Serialize};

/// The similarity of queries and keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Similarity {
    /// CURL's `q^T W k` with a learnable `W`.
    Bilinear,
    /// `q^T k`, as Eq. 3 is printed.
    Dot,
}

/// Builds a [`Contrastive`] head.
#[derive(Config, Debug)]
pub struct ContrastiveConfig {
    /// Size of queries and keys.
    pub d_latent: usize,
    /// The similarity.
    #[config(default = "Similarity::Bilinear")]
    pub similarity: Similarity,
}

impl ContrastiveConfig {
    /// The head; a bilinear `W` is drawn like CURL's `torch.rand`.
    pub fn init(&self, device: &Device) -> Contrastive {
        Contrastive {
            w: (self.similarity == Similarity::Bilinear).then(|| {
                Initializer::Uniform { min: 0.0, max: 1.0 }
                    .init([self.d_latent, self.d_latent], device)
            }),
        }
    }
}

/// The InfoNCE head (`W` for the bilinear similarity, nothing for the dot product).
#[derive(Module, Debug)]
pub struct Contrastive {
    w: Option<Param<Tensor<2>>>,
}

impl Contrastive {
    /// A bilinear head with a given `W` (for tests and imports).
    pub fn from_weight(w: Tensor<2>) -> Self {
        Self {
            w: Some(Param::from_tensor(w)),
        }
    }

    /// The dot-product head of Eq. 3.
    pub fn dot() -> Self {
        Self { w: None }
    }

    /// `[B, B]` logits `q W k^T` (or `q k^T`), minus each row's max for stability (as
    /// CURL).
    pub fn logits(&self, queries: Tensor<2>, keys: Tensor<2>) -> Tensor<2> {
        let logits = match &self.w {
            Some(w) => queries.matmul(w.val().matmul(keys.transpose())),
            None => queries.matmul(keys.transpose()),
        };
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
