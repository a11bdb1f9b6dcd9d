//! Attention on raw `f32` buffers, batch items in parallel, each as four (forward) or
//! five (backward) strided GEMMs and a softmax over rows of scores that stay in one
//! buffer.

use crate::host_gemm::{Parallelism, matmul, matmul_uninit};
use crate::softmax::host::{scaled_grad_in_place, scaled_in_place};
use rayon::prelude::*;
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
    let (mut out, mut p) = (Vec::new(), Vec::new());
    spare(&mut out, g.batch * g.out_len())
        .par_chunks_mut(g.out_len().max(1))
        .zip(spare(&mut p, g.batch * g.p_len()).par_chunks_mut(g.p_len().max(1)))
        .enumerate()
        .for_each(|(b, (out, p))| {
            let q = &q[b * g.q_len()..][..g.q_len()];
            let k = &k[b * g.k_len()..][..g.k_len()];
            let v = &v[b * g.v_len()..][..g.v_len()];
            let none = Parallelism::None;
            // Scores Q^T K: `q` read transposed through its strides.
            let p = matmul_uninit((n, m, g.key_dim), p, q, (1, n), k, (m, 1), none);
            scaled_in_place(p, m, scale);
            // V P^T.
            matmul_uninit((g.channels, n, m), out, v, (m, 1), p, (1, m), none);
        });
    // SAFETY: the loop wrote every batch item's chunk of both buffers (`matmul_uninit`
    // writes its whole destination).
    unsafe {
        out.set_len(g.batch * g.out_len());
        p.set_len(g.batch * g.p_len());
    }
    (out, p)
}

/// The first `len` floats of `v`'s spare capacity, reserved here, for a loop that writes
/// all of them before `set_len`.
fn spare(v: &mut Vec<f32>, len: usize) -> &mut [MaybeUninit<f32>] {
    v.reserve_exact(len);
    &mut v.spare_capacity_mut()[..len]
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
    let (mut dq, mut dk, mut dv) = (Vec::new(), Vec::new(), Vec::new());
    spare(&mut dq, g.batch * g.q_len())
        .par_chunks_mut(g.q_len().max(1))
        .zip(spare(&mut dk, g.batch * g.k_len()).par_chunks_mut(g.k_len().max(1)))
        .zip(spare(&mut dv, g.batch * g.v_len()).par_chunks_mut(g.v_len().max(1)))
        .enumerate()
        .for_each_init(
            || vec![0.0f32; g.p_len()],
            |ds, (b, ((dq, dk), dv))| {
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
            },
        );
    // SAFETY: the loop wrote every batch item's chunk of the three buffers.
    unsafe {
        dq.set_len(g.batch * g.q_len());
        dk.set_len(g.batch * g.k_len());
        dv.set_len(g.batch * g.v_len());
    }
    (dq, dk, dv)
}
