//! Attention on raw `f32` buffers, batch items in parallel, each as four (forward) or
//! five (backward) strided GEMMs and a softmax over rows of scores that stay in one
//! buffer.

use crate::host_gemm::{Parallelism, matmul, matmul_uninit};
use crate::host_tensor::written_together;
use crate::softmax::host::{scaled_grad_in_place, scaled_in_place};
use std::mem::MaybeUninit;

/// Sizes of one attention call: `q [B, D, N]`, `k [B, D, M]`, `v [B, C, M]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AttentionGeometry {
    /// Batch items `B`.
    pub batch: usize,
    /// Query and key channels `D`.
    pub key_dim: usize,
    /// Query positions `N`.
    pub queries: usize,
    /// Key positions `M` (the softmax's length).
    pub keys: usize,
    /// Value channels `C`.
    pub channels: usize,
}

impl AttentionGeometry {
    fn q_len(&self) -> usize {
        self.key_dim * self.queries
    }
    fn k_len(&self) -> usize {
        self.key_dim * self.keys
    }
    fn v_len(&self) -> usize {
        self.channels * self.keys
    }
    fn out_len(&self) -> usize {
        self.channels * self.queries
    }
    fn p_len(&self) -> usize {
        self.queries * self.keys
    }
}

/// The output `[B, C, N]` and the attention weights `[B, N, M]` (kept for backward).
pub fn forward(
    g: &AttentionGeometry,
    q: &[f32],
    k: &[f32],
    v: &[f32],
    scale: f32,
) -> (Vec<f32>, Vec<f32>) {
    let (n, m) = (g.queries, g.keys);
    let fill = |(): &mut (), b: usize, [out, p]: [&mut [MaybeUninit<f32>]; 2]| {
        let q = &q[b * g.q_len()..][..g.q_len()];
        let k = &k[b * g.k_len()..][..g.k_len()];
        let v = &v[b * g.v_len()..][..g.v_len()];
        let none = Parallelism::None;
        // Scores Q^T K: `q` read transposed through its strides.
        let p = matmul_uninit((n, m, g.key_dim), p, q, (1, n), k, (m, 1), none);
        scaled_in_place(p, m, scale);
        // V P^T.
        matmul_uninit((g.channels, n, m), out, v, (m, 1), p, (1, m), none);
    };
    // SAFETY: `matmul_uninit` writes its whole destination, so `fill` writes both chunks.
    let [out, p] = unsafe {
        written_together(
            [g.batch * g.out_len(), g.batch * g.p_len()],
            [g.out_len(), g.p_len()],
            || (),
            fill,
        )
    };
    (out, p)
}

/// Gradients `(dq, dk, dv)` from the output gradient `d_out` `[B, C, N]` and the weights
/// `p` that [`forward`] returned.
#[allow(clippy::too_many_arguments)]
pub fn backward(
    g: &AttentionGeometry,
    q: &[f32],
    k: &[f32],
    v: &[f32],
    p: &[f32],
    d_out: &[f32],
    scale: f32,
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let (n, m, c, d) = (g.queries, g.keys, g.channels, g.key_dim);
    let fill = |ds: &mut Vec<f32>, b: usize, [dq, dk, dv]: [&mut [MaybeUninit<f32>]; 3]| {
        let q = &q[b * g.q_len()..][..g.q_len()];
        let k = &k[b * g.k_len()..][..g.k_len()];
        let v = &v[b * g.v_len()..][..g.v_len()];
        let p = &p[b * g.p_len()..][..g.p_len()];
        let d_out = &d_out[b * g.out_len()..][..g.out_len()];
        let none = Parallelism::None;
        // dP = dOut^T V, dV = dOut P.
        matmul((n, m, c), ds, false, d_out, (1, n), v, (m, 1), none);
        matmul_uninit((c, m, n), dv, d_out, (n, 1), p, (m, 1), none);
        // Through the softmax and the scale: dS.
        scaled_grad_in_place(ds, p, m, scale);
        // dQ = K dS^T, dK = Q dS.
        matmul_uninit((d, n, m), dq, k, (m, 1), ds, (1, m), none);
        matmul_uninit((d, m, n), dk, q, (n, 1), ds, (m, 1), none);
    };
    // SAFETY: `matmul_uninit` writes its whole destination, so `fill` writes all three
    // chunks.
    let [dq, dk, dv] = unsafe {
        written_together(
            [g.q_len(), g.k_len(), g.v_len()].map(|len| g.batch * len),
            [g.q_len(), g.k_len(), g.v_len()],
            || vec![0.0f32; g.p_len()],
            fill,
        )
    };
    (dq, dk, dv)
}
