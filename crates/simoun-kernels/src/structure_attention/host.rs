//! The structure attention of Eq. 4-5 on raw `f32` buffers, batch items in parallel and
//! each item in blocks of [`BLOCK_ROWS`] query rows: one GEMM against the key frames side
//! by side `[K_1 | ... | K_K]` gives a block's scores, the inner softmaxes, their sum and
//! the outer softmax run on rows still in cache, and the block's columns of `V X^T` are
//! written at once. Backward recomputes a block's scores the same way. No `N x M` map is
//! held in scratch: only the kept `X` of a tracked pass is map-sized.

use crate::host_gemm::{Parallelism, matmul, matmul_strided, matmul_uninit};
use crate::host_tensor::{written_in_chunks, written_together};
use crate::softmax::host::{
    scaled_exp_in_place, scaled_grad_in_place, scaled_grad_over_exp, scaled_in_place,
};
use std::mem::MaybeUninit;
use std::ops::Range;

/// Query rows per block: a block's scores and map rows (`R x K M` and `R x M` floats,
/// 353 KB at DMControl's 1225 positions and two key frames) stay in a core's L2 while
/// the softmaxes and the weighted sum read them, instead of streaming 6 MB maps through
/// memory a dozen times per item. 24 is four of the GEMM microkernel's 6 columns, so
/// the weighted sum `V X_block^T` has no ragged edge; measured against 12, 16, 32 and 48
/// with `examples/structure_attention.rs` on a 2-core AVX2 machine (16: 0.58 of the GEMM
/// limit, 24: 0.61, the others lower).
pub const BLOCK_ROWS: usize = 24;

/// Sizes of one call: queries `[B, D, N]`, keys `[B, K, D, M]`, values `[B, C, M]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StructureGeometry {
    /// Batch items `B`.
    pub batch: usize,
    /// Key frames `K` (two in Eq. 4: `t-2` and `t`).
    pub key_frames: usize,
    /// Query and key channels `D`.
    pub key_dim: usize,
    /// Query positions `N` (rows of `X`).
    pub queries: usize,
    /// Key positions `M` (columns of `X`, the softmaxes' length).
    pub keys: usize,
    /// Value channels `C`.
    pub channels: usize,
}

impl StructureGeometry {
    fn q_len(&self) -> usize {
        self.key_dim * self.queries
    }
    fn k_len(&self) -> usize {
        self.key_dim * self.keys
    }
    fn keys_len(&self) -> usize {
        self.key_frames * self.k_len()
    }
    /// Columns of the joined keys `[K_1 | ... | K_K]`: every key frame's positions.
    fn joined(&self) -> usize {
        self.key_frames * self.keys
    }
    fn v_len(&self) -> usize {
        self.channels * self.keys
    }
    fn out_len(&self) -> usize {
        self.channels * self.queries
    }
    /// Floats of one `X` map.
    pub fn map_len(&self) -> usize {
        self.queries * self.keys
    }

    /// The query rows of each block, in order.
    fn blocks(&self) -> impl Iterator<Item = Range<usize>> + use<> {
        let n = self.queries;
        (0..n)
            .step_by(BLOCK_ROWS)
            .map(move |start| start..(start + BLOCK_ROWS).min(n))
    }

    /// Multiply-adds of one forward pass (scores, then the weighted sum), times two for
    /// FLOPs: what the benches divide the time by.
    pub fn forward_flops(&self) -> f64 {
        let (b, n, m) = (self.batch, self.queries, self.keys);
        let scores = self.key_frames * self.key_dim;
        2.0 * (b * n * m * (scores + self.channels)) as f64
    }

    /// FLOPs of one backward pass: the recomputed scores, `dX` and `dV`, and `dK`, `dQ`.
    pub fn backward_flops(&self) -> f64 {
        let (b, n, m) = (self.batch, self.queries, self.keys);
        let scores = self.key_frames * self.key_dim;
        2.0 * (b * n * m * (3 * scores + 2 * self.channels)) as f64
    }
}

/// One item's inputs.
struct Item<'a> {
    q: &'a [f32],
    keys: &'a [f32],
    v: &'a [f32],
}

impl<'a> Item<'a> {
    fn of(g: &StructureGeometry, b: usize, q: &'a [f32], keys: &'a [f32], v: &'a [f32]) -> Self {
        Self {
            q: &q[b * g.q_len()..][..g.q_len()],
            keys: &keys[b * g.keys_len()..][..g.keys_len()],
            v: &v[b * g.v_len()..][..g.v_len()],
        }
    }

    fn key(&self, g: &StructureGeometry, j: usize) -> &'a [f32] {
        &self.keys[j * g.k_len()..][..g.k_len()]
    }
}

/// Per-thread buffers, none of them map-sized: the item's joined keys `[D, K M]`, a
/// block's scores (then the inner softmaxes' exponentials, then their gradients)
/// `[R, K M]` with each softmax's `1 / sum` `[R, K]`, and a block's rows `[R, M]` (the
/// untracked map, or its gradient).
struct Scratch {
    joined: Vec<f32>,
    scores: Vec<f32>,
    inv: Vec<f32>,
    rows: Vec<f32>,
}

impl Scratch {
    fn new(g: &StructureGeometry) -> Self {
        let rows = BLOCK_ROWS.min(g.queries);
        Self {
            joined: vec![0.0; g.key_dim * g.joined()],
            scores: vec![0.0; rows * g.joined()],
            inv: vec![0.0; rows * g.key_frames],
            rows: vec![0.0; rows * g.keys],
        }
    }

    /// Lays the item's key frames side by side: row `d` of `[K_1 | ... | K_K]`.
    fn join_keys(&mut self, g: &StructureGeometry, item: &Item) {
        let (m, joined) = (g.keys, g.joined());
        for j in 0..g.key_frames {
            for (d, src) in item.key(g, j).chunks(m).enumerate() {
                self.joined[d * joined + j * m..][..m].copy_from_slice(src);
            }
        }
    }

    /// The inner softmaxes `softmax_rows(scale Q^T K_j)` of the query rows `rows`, laid
    /// out `[R, K, M]` and held as exponentials in `scores` and `1 / sum` per softmax in
    /// `inv` (the softmax is their product, multiplied where it is read): one GEMM of
    /// depth `D` against the joined keys, then every `M`-long segment exponentiated.
    fn inner_softmaxes(
        &mut self,
        g: &StructureGeometry,
        item: &Item,
        rows: &Range<usize>,
        scale: f32,
    ) {
        let (n, joined) = (g.queries, g.joined());
        let p = &mut self.scores[..rows.len() * joined];
        // `Q^T` of the block read transposed through its strides.
        matmul(
            (rows.len(), joined, g.key_dim),
            p,
            false,
            &item.q[rows.start..],
            (1, n),
            &self.joined,
            (joined, 1),
            Parallelism::None,
        );
        scaled_exp_in_place(p, g.keys, scale, &mut self.inv[..rows.len() * g.key_frames]);
    }
}

/// `X` rows from a block's inner softmaxes (exponentials `e` `[R, K, M]`, inverse sums
/// `inv` `[R, K]`): their sum over the key frames, then the outer softmax, or the
/// division by `K` when `mean`. Every element of `x` is written.
fn structure_rows<'x>(
    g: &StructureGeometry,
    e: &[f32],
    inv: &[f32],
    x: &'x mut [MaybeUninit<f32>],
    mean: bool,
) -> &'x mut [f32] {
    let (m, k, joined) = (g.keys, g.key_frames, g.joined());
    for ((x, e), inv) in x.chunks_mut(m).zip(e.chunks(joined)).zip(inv.chunks(k)) {
        for (slot, first) in x.iter_mut().zip(&e[..m]) {
            slot.write(first * inv[0]);
        }
    }
    // SAFETY: every row was written above; `MaybeUninit<f32>` has `f32`'s layout.
    let x = unsafe { &mut *(std::ptr::from_mut(x) as *mut [f32]) };
    for ((x, e), inv) in x.chunks_mut(m).zip(e.chunks(joined)).zip(inv.chunks(k)) {
        for (e, inv) in e.chunks(m).zip(inv).skip(1) {
            x.iter_mut().zip(e).for_each(|(x, e)| *x += e * inv);
        }
    }
    if mean {
        let inv = 1.0 / k as f32;
        x.iter_mut().for_each(|x| *x *= inv);
    } else {
        scaled_in_place(x, m, 1.0);
    }
    x
}

/// `chunk` written with zeros and viewed as initialised (an output that GEMMs then fill
/// block by block through strides).
fn zeroed(chunk: &mut [MaybeUninit<f32>]) -> &mut [f32] {
    chunk.fill(MaybeUninit::new(0.0));
    // SAFETY: every element was written just above; `MaybeUninit<f32>` has `f32`'s layout.
    unsafe { &mut *(std::ptr::from_mut(chunk) as *mut [f32]) }
}

/// The output `V X^T` `[B, C, N]`, and the maps `X` `[B, N, M]` when `keep_maps` (for
/// backward; an untracked pass keeps none); `mean` replaces the outer softmax by the sum
/// over the key frames.
pub fn forward(
    g: &StructureGeometry,
    q: &[f32],
    keys: &[f32],
    v: &[f32],
    scale: f32,
    mean: bool,
    keep_maps: bool,
) -> (Vec<f32>, Option<Vec<f32>>) {
    assert!(g.key_frames > 0, "structure attention needs a key frame");
    let (n, m) = (g.queries, g.keys);
    // One item: each block's rows of X (into `kept`, or scratch), then its columns of
    // the output `V X^T`.
    let item_pass = |s: &mut Scratch,
                     b: usize,
                     out: &mut [MaybeUninit<f32>],
                     mut kept: Option<&mut [MaybeUninit<f32>]>| {
        let item = Item::of(g, b, q, keys, v);
        s.join_keys(g, &item);
        let out = zeroed(out);
        for rows in g.blocks() {
            s.inner_softmaxes(g, &item, &rows, scale);
            let Scratch {
                scores,
                inv,
                rows: x_rows,
                ..
            } = s;
            let x_slots = match kept.as_deref_mut() {
                Some(kept) => &mut kept[rows.start * m..rows.end * m],
                // SAFETY: `f32` and `MaybeUninit<f32>` share their layout; the slots are
                // only written through this view before they are read.
                None => unsafe {
                    &mut *(std::ptr::from_mut(&mut x_rows[..rows.len() * m])
                        as *mut [MaybeUninit<f32>])
                },
            };
            let x = structure_rows(g, scores, inv, x_slots, mean);
            matmul_strided(
                (g.channels, rows.len(), m),
                &mut out[rows.start..],
                (n, 1),
                false,
                item.v,
                (m, 1),
                x,
                (1, m),
                Parallelism::None,
            );
        }
    };
    if keep_maps {
        let fill = |s: &mut Scratch, b, [out, x]: [&mut [MaybeUninit<f32>]; 2]| {
            item_pass(s, b, out, Some(x));
        };
        // SAFETY: `zeroed` writes the whole output chunk, `structure_rows` every block's
        // rows of the map, and the blocks cover all `N` rows.
        let [out, x] = unsafe {
            written_together(
                [g.batch * g.out_len(), g.batch * g.map_len()],
                [g.out_len(), g.map_len()],
                || Scratch::new(g),
                fill,
            )
        };
        return (out, Some(x));
    }
    let fill = |s: &mut Scratch, b, out: &mut [MaybeUninit<f32>]| item_pass(s, b, out, None);
    // SAFETY: `zeroed` writes the whole chunk.
    let out =
        unsafe { written_in_chunks(g.batch * g.out_len(), g.out_len(), || Scratch::new(g), fill) };
    (out, None)
}

/// Gradients `(dq, dkeys, dv)` from the output gradient `d_out` `[B, C, N]` and the maps
/// `x` that [`forward`] kept (with the same `mean`); the inner softmaxes are recomputed
/// block by block (one GEMM of depth `D` against the joined keys) rather than stored.
#[allow(clippy::too_many_arguments)]
pub fn backward(
    g: &StructureGeometry,
    q: &[f32],
    keys: &[f32],
    v: &[f32],
    x: &[f32],
    d_out: &[f32],
    scale: f32,
    mean: bool,
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let (n, m, c, d, joined) = (g.queries, g.keys, g.channels, g.key_dim, g.joined());
    let none = Parallelism::None;
    type Buffers = (Scratch, Vec<f32>);
    let fill = |(s, dk_joined): &mut Buffers, b, [dq, dkeys, dv]: [&mut [MaybeUninit<f32>]; 3]| {
        let item = Item::of(g, b, q, keys, v);
        let x = &x[b * g.map_len()..][..g.map_len()];
        let d_out = &d_out[b * g.out_len()..][..g.out_len()];
        s.join_keys(g, &item);
        // dV = dOut X over the whole kept map: one GEMM of depth N.
        matmul_uninit((c, m, n), dv, d_out, (n, 1), x, (m, 1), none);
        let dq = zeroed(dq);
        for rows in g.blocks() {
            let r = rows.len();
            // The block's dX = dOut^T V, then through the outer softmax (or the mean):
            // dZ, the gradient of each inner softmax's output.
            let dz = &mut s.rows[..r * m];
            matmul(
                (r, m, c),
                dz,
                false,
                &d_out[rows.start..],
                (1, n),
                item.v,
                (m, 1),
                none,
            );
            if mean {
                let inv = 1.0 / g.key_frames as f32;
                dz.iter_mut().for_each(|d| *d *= inv);
            } else {
                scaled_grad_in_place(dz, &x[rows.start * m..rows.end * m], m, 1.0);
            }
            // dS_j from the recomputed P_j, written over it.
            s.inner_softmaxes(g, &item, &rows, scale);
            let Scratch {
                scores: ds,
                inv,
                rows: dz,
                ..
            } = s;
            let ds = &mut ds[..r * joined];
            let rows_of = ds
                .chunks_mut(joined)
                .zip(dz.chunks(m))
                .zip(inv.chunks(g.key_frames));
            for ((e, dz), inv) in rows_of {
                for (e, inv) in e.chunks_mut(m).zip(inv) {
                    scaled_grad_over_exp(e, *inv, dz, scale);
                }
            }
            // dK (joined) += Q_block dS; dQ_block = sum_j K_j dS_j^T.
            matmul(
                (d, joined, r),
                dk_joined,
                rows.start > 0,
                &item.q[rows.start..],
                (n, 1),
                ds,
                (joined, 1),
                none,
            );
            for j in 0..g.key_frames {
                matmul_strided(
                    (d, r, m),
                    &mut dq[rows.start..],
                    (n, 1),
                    j > 0,
                    item.key(g, j),
                    (m, 1),
                    &ds[j * m..],
                    (1, joined),
                    none,
                );
            }
        }
        // The joined dK back into the key frames' layout `[K, D, M]`.
        for (j, dk) in dkeys.chunks_mut(g.k_len()).enumerate() {
            for (dd, dst) in dk.chunks_mut(m).enumerate() {
                for (slot, v) in dst.iter_mut().zip(&dk_joined[dd * joined + j * m..][..m]) {
                    slot.write(*v);
                }
            }
        }
    };
    // SAFETY: `matmul_uninit` writes dV whole, `zeroed` dQ (which the blocks' GEMMs then
    // fill), and the final copy every element of each dK_j.
    let [dq, dkeys, dv] = unsafe {
        written_together(
            [g.q_len(), g.keys_len(), g.v_len()].map(|len| g.batch * len),
            [g.q_len(), g.keys_len(), g.v_len()],
            || (Scratch::new(g), vec![0.0f32; d * joined]),
            fill,
        )
    };
    (dq, dkeys, dv)
}
