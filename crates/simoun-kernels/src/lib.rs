//! simoun's CPU kernels: host ops for burn's flex and ndarray backends, each a backend
//! extension with our own backward, and dispatch functions that run burn's ops on every
//! other backend.
//!
//! - [`conv`]: valid and padded convolutions (direct AVX-512 and AVX2 kernels, GEMM paths), ReLU
//!   fused;
//! - [`dense`]: the FC layer; [`softmax`]: rows; [`attention`]: `V softmax(s Q^T K)^T`;
//! - [`structure_attention`]: Eq. 4-5's `X = softmax(sum_j softmax(Q^T K_j))` and `V X^T`;
//! - [`adam`], [`blend`]: the optimizer's step and the target networks' momentum update as
//!   one pass each;
//! - [`host_tensor`], [`host_gemm`]: host views of CPU tensors and the one GEMM call.

pub mod adam;
pub mod attention;
pub mod blend;
pub mod conv;
mod cpu;
pub mod dense;
pub mod host_gemm;
pub mod host_tensor;
pub mod softmax;
pub mod structure_attention;

pub use conv::{ConvChoice, ConvImplementation, conv2d_padded, conv2d_valid, conv2d_valid_relu};
