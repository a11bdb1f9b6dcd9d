//! The structure attention of Eq. 4-5 as fused CubeCL kernels, for the GPU backends: the
//! `[B, N, M]` maps are never written to device memory, in the forward or the backward.
//!
//! - **Forward** (one cube per tile of up to four query rows, as the device's shared memory
//!   allows): the key frames' scores, their inner softmaxes, the sum, the outer softmax and
//!   `V X^T` stay in registers and shared memory, and each key and value read serves every
//!   row of the tile. It writes the output and, per row, each inner softmax's maximum and
//!   normaliser and the outer softmax's normaliser (`2K + 1` numbers): all that backward
//!   needs to rebuild the row.
//! - **Backward, by rows** (one cube per query row): rebuilds the row's inner maps and `X`
//!   from the statistics, forms `dX = dOut^T V`, the sum's gradient `dS` and each key
//!   frame's `dL_j`, and writes `dQ` and the row's two kinds of dot products (`rowsum(X dX)`
//!   and `rowsum(P_j dS)`, `K + 1` numbers) that the column pass needs.
//! - **Backward, by columns** (one cube per key position): rebuilds the same entries down
//!   a column and sums them into `dV` and every `dK_j`, so no two cubes write one value.
//!
//! The outer softmax needs no running maximum: its inputs are sums of `K` probabilities, so
//! they lie in `[0, K]` and `exp` of them stays below `e^K`.

use burn::backend::{DType, Shape, TensorMetadata};
use burn_cubecl::cubecl;
use burn_cubecl::cubecl::prelude::*;
use burn_cubecl::kernel::into_contiguous;
use burn_cubecl::ops::numeric::empty_device_contiguous_dtype;
use burn_cubecl::tensor::CubeTensor;

/// Units per cube: every kernel strides its positions over this many.
const THREADS: usize = 256;
/// Units per reduction group: a row of values is summed by one group of this many.
const LANES: usize = 32;
/// Reduction groups per cube (rows of values summed at once).
const GROUPS: usize = THREADS / LANES;
/// The forward's tiles of query rows, largest first: the device's shared memory picks.
const TILE_ROWS: [usize; 3] = [4, 2, 1];

/// The sum of `value` over the cube's units ([`cube_sum_rows`] of one value).
#[cube]
fn cube_sum(red: &mut Shared<[f32]>, value: f32) -> f32 {
    let mut values = Array::<f32>::new(1usize);
    values[0] = value;
    cube_sum_rows(red, &mut values, 1usize);
    values[0]
}

/// The sum of `value` over each group of [`LANES`] consecutive units, in every unit of
/// the group ([`group_sum_rows`] of one value).
#[cube]
fn group_sum(red: &mut Shared<[f32]>, value: f32) -> f32 {
    let mut values = Array::<f32>::new(1usize);
    values[0] = value;
    group_sum_rows(red, &mut values, 1usize);
    values[0]
}

/// `scale q . K_j[:, pos]` of the query column in shared memory and key frame `j` (at
/// `base`) of `keys`, over `d` channels of stride `m`.
#[cube]
fn score(
    qs: &Shared<[f32]>,
    keys: &Tensor<f32>,
    base: usize,
    pos: usize,
    scale: f32,
    #[comptime] d: usize,
    #[comptime] m: usize,
) -> f32 {
    let mut acc = 0.0f32;
    for e in 0..d {
        acc += qs[e] * keys[base + e * m + pos];
    }
    acc * scale
}

/// `values[r] <- max over the cube's units of values[r]`, for each of `rows` values at once.
#[cube]
fn cube_max_rows(red: &mut Shared<[f32]>, values: &mut Array<f32>, #[comptime] rows: usize) {
    let unit = UNIT_POS_X as usize;
    #[unroll]
    for r in 0..rows {
        red[r * THREADS + unit] = values[r];
    }
    sync_cube();
    let mut stride = comptime![THREADS / 2].runtime();
    while stride > 0 {
        if unit < stride {
            #[unroll]
            for r in 0..rows {
                red[r * THREADS + unit] =
                    red[r * THREADS + unit].max(red[r * THREADS + unit + stride]);
            }
        }
        sync_cube();
        stride /= 2;
    }
    #[unroll]
    for r in 0..rows {
        values[r] = red[r * THREADS];
    }
    sync_cube();
}

/// `values[r] <- sum over the cube's units of values[r]`, for each of `rows` values at once.
#[cube]
fn cube_sum_rows(red: &mut Shared<[f32]>, values: &mut Array<f32>, #[comptime] rows: usize) {
    let unit = UNIT_POS_X as usize;
    #[unroll]
    for r in 0..rows {
        red[r * THREADS + unit] = values[r];
    }
    sync_cube();
    let mut stride = comptime![THREADS / 2].runtime();
    while stride > 0 {
        if unit < stride {
            #[unroll]
            for r in 0..rows {
                red[r * THREADS + unit] += red[r * THREADS + unit + stride];
            }
        }
        sync_cube();
        stride /= 2;
    }
    #[unroll]
    for r in 0..rows {
        values[r] = red[r * THREADS];
    }
    sync_cube();
}

/// `values[r] <- sum over this unit's group of [`LANES`] units of values[r]`, for each of
/// `rows` values at once.
#[cube]
fn group_sum_rows(red: &mut Shared<[f32]>, values: &mut Array<f32>, #[comptime] rows: usize) {
    let unit = UNIT_POS_X as usize;
    let lane = unit % LANES;
    #[unroll]
    for r in 0..rows {
        red[r * THREADS + unit] = values[r];
    }
    sync_cube();
    let mut stride = comptime![LANES / 2].runtime();
    while stride > 0 {
        if lane < stride {
            #[unroll]
            for r in 0..rows {
                red[r * THREADS + unit] += red[r * THREADS + unit + stride];
            }
        }
        sync_cube();
        stride /= 2;
    }
    #[unroll]
    for r in 0..rows {
        values[r] = red[r * THREADS + unit - lane];
    }
    sync_cube();
}

/// The forward: `out` `[B, C, N]` and the row statistics `stats` `[B, N, 2K + 1]` of
/// queries `q` `[B, D, N]`, key frames `keys` `[B, K, D, M]` and values `v` `[B, C, M]`.
/// One cube per tile of `rows` query rows (`CUBE_POS_X`) of batch item `CUBE_POS_Y`: each
/// key and value read serves every row of the tile.
#[allow(clippy::too_many_arguments)]
#[cube(launch)]
fn structure_forward_kernel(
    q: &Tensor<f32>,
    keys: &Tensor<f32>,
    v: &Tensor<f32>,
    out: &mut Tensor<f32>,
    stats: &mut Tensor<f32>,
    scale: f32,
    inv_k: f32,
    #[comptime] n: usize,
    #[comptime] m: usize,
    #[comptime] d: usize,
    #[comptime] c: usize,
    #[comptime] k: usize,
    #[comptime] mean: bool,
    #[comptime] rows: usize,
) {
    let row0 = CUBE_POS_X as usize * rows;
    let b = CUBE_POS_Y as usize;
    let unit = UNIT_POS_X as usize;
    let lane = unit % LANES;
    let group = unit / LANES;
    let per_unit = comptime![m.div_ceil(THREADS)];
    let width = comptime![2 * k + 1];

    let mut red = Shared::<[f32]>::new_slice(comptime![rows * THREADS]);
    let mut qs = Shared::<[f32]>::new_slice(comptime![rows * d]);
    let mut xs = Shared::<[f32]>::new_slice(comptime![rows * m]);
    // The tile's query columns; rows past N read as zeros and are never written.
    let mut i = unit;
    while i < rows * d {
        let row = row0 + i / d;
        let mut value = 0.0f32;
        if row < n {
            value = q[(b * d + i % d) * n + row];
        }
        qs[i] = value;
        i += THREADS;
    }
    sync_cube();

    // The inner softmaxes over the key positions, summed into `sum_p` (row-major by row).
    let mut sum_p = Array::<f32>::new(comptime![rows * per_unit]);
    let mut scores = Array::<f32>::new(comptime![rows * per_unit]);
    let mut row_max = Array::<f32>::new(rows);
    let mut row_sum = Array::<f32>::new(rows);
    #[unroll]
    for i in 0..comptime![rows * per_unit] {
        sum_p[i] = 0.0;
    }
    #[unroll]
    for j in 0..k {
        let base = (b * k + j) * d * m;
        #[unroll]
        for r in 0..rows {
            row_max[r] = f32::new(-3.0e38);
        }
        #[unroll]
        for i in 0..per_unit {
            let pos = unit + i * THREADS;
            #[unroll]
            for r in 0..rows {
                scores[r * per_unit + i] = 0.0;
            }
            if pos < m {
                for e in 0..d {
                    let key = keys[base + e * m + pos];
                    #[unroll]
                    for r in 0..rows {
                        scores[r * per_unit + i] += qs[r * d + e] * key;
                    }
                }
                #[unroll]
                for r in 0..rows {
                    let s = scores[r * per_unit + i] * scale;
                    scores[r * per_unit + i] = s;
                    row_max[r] = row_max[r].max(s);
                }
            }
        }
        cube_max_rows(&mut red, &mut row_max, rows);
        #[unroll]
        for r in 0..rows {
            row_sum[r] = 0.0;
        }
        #[unroll]
        for i in 0..per_unit {
            let pos = unit + i * THREADS;
            #[unroll]
            for r in 0..rows {
                let mut p = 0.0f32;
                if pos < m {
                    p = (scores[r * per_unit + i] - row_max[r]).exp();
                }
                scores[r * per_unit + i] = p;
                row_sum[r] += p;
            }
        }
        cube_sum_rows(&mut red, &mut row_sum, rows);
        #[unroll]
        for r in 0..rows {
            #[unroll]
            for i in 0..per_unit {
                sum_p[r * per_unit + i] += scores[r * per_unit + i] / row_sum[r];
            }
            if unit == 0 && row0 + r < n {
                let stat = (b * n + row0 + r) * width;
                stats[stat + 2 * j] = row_max[r];
                stats[stat + 2 * j + 1] = row_sum[r];
            }
        }
    }

    // The outer softmax (or the mean) into the shared rows `xs`.
    let mut norm = Array::<f32>::new(rows);
    #[unroll]
    for r in 0..rows {
        norm[r] = 1.0;
    }
    if comptime![!mean] {
        #[unroll]
        for r in 0..rows {
            let mut local = 0.0f32;
            #[unroll]
            for i in 0..per_unit {
                let pos = unit + i * THREADS;
                let mut x = 0.0f32;
                if pos < m {
                    x = sum_p[r * per_unit + i].exp();
                }
                sum_p[r * per_unit + i] = x;
                local += x;
            }
            norm[r] = local;
        }
        cube_sum_rows(&mut red, &mut norm, rows);
    }
    #[unroll]
    for r in 0..rows {
        if unit == 0 && row0 + r < n {
            stats[(b * n + row0 + r) * width + 2 * k] = norm[r];
        }
        let mut scale_r = inv_k;
        if comptime![!mean] {
            scale_r = 1.0f32 / norm[r];
        }
        #[unroll]
        for i in 0..per_unit {
            let pos = unit + i * THREADS;
            if pos < m {
                xs[r * m + pos] = sum_p[r * per_unit + i] * scale_r;
            }
        }
    }
    sync_cube();

    // out[:, rows] = V X[rows, :]^T, one group of lanes per channel, every row at once.
    let mut acc = Array::<f32>::new(rows);
    let mut block = 0usize;
    while block < c {
        let ch = block + group;
        #[unroll]
        for r in 0..rows {
            acc[r] = 0.0;
        }
        if ch < c {
            let mut pos = lane;
            while pos < m {
                let value = v[(b * c + ch) * m + pos];
                #[unroll]
                for r in 0..rows {
                    acc[r] += value * xs[r * m + pos];
                }
                pos += LANES;
            }
        }
        group_sum_rows(&mut red, &mut acc, rows);
        #[unroll]
        for r in 0..rows {
            if lane == 0 && ch < c && row0 + r < n {
                out[(b * c + ch) * n + row0 + r] = acc[r];
            }
        }
        block += GROUPS;
    }
}

/// The row pass of the backward: `dq` `[B, D, N]` and the row dot products `dots`
/// `[B, N, K + 1]` (`rowsum(P_j dS)` for each key frame `j`, then `rowsum(X dX)`), from the
/// forward's inputs, its `stats` and the output's gradient `d_out` `[B, C, N]`.
#[allow(clippy::too_many_arguments)]
#[cube(launch)]
fn structure_backward_rows_kernel(
    q: &Tensor<f32>,
    keys: &Tensor<f32>,
    v: &Tensor<f32>,
    stats: &Tensor<f32>,
    d_out: &Tensor<f32>,
    dq: &mut Tensor<f32>,
    dots: &mut Tensor<f32>,
    scale: f32,
    inv_k: f32,
    #[comptime] n: usize,
    #[comptime] m: usize,
    #[comptime] d: usize,
    #[comptime] c: usize,
    #[comptime] k: usize,
    #[comptime] mean: bool,
) {
    let row = CUBE_POS_X as usize;
    let b = CUBE_POS_Y as usize;
    let unit = UNIT_POS_X as usize;
    let lane = unit % LANES;
    let group = unit / LANES;
    let per_unit = comptime![m.div_ceil(THREADS)];
    let d_blocks = comptime![d.div_ceil(GROUPS)];
    let stat = (b * n + row) * comptime![2 * k + 1];
    let dot = (b * n + row) * comptime![k + 1];

    let mut red = Shared::<[f32]>::new_slice(THREADS);
    let mut qs = Shared::<[f32]>::new_slice(d);
    let mut gs = Shared::<[f32]>::new_slice(c);
    let mut dls = Shared::<[f32]>::new_slice(m);
    let mut e = unit;
    while e < d {
        qs[e] = q[(b * d + e) * n + row];
        e += THREADS;
    }
    let mut ch = unit;
    while ch < c {
        gs[ch] = d_out[(b * c + ch) * n + row];
        ch += THREADS;
    }
    sync_cube();

    // The row's inner maps P_j and X, rebuilt from the statistics.
    let mut p = Array::<f32>::new(comptime![k * per_unit]);
    let mut x = Array::<f32>::new(per_unit);
    #[unroll]
    for i in 0..per_unit {
        x[i] = 0.0;
    }
    #[unroll]
    for j in 0..k {
        let base = (b * k + j) * d * m;
        let row_max = stats[stat + 2 * j];
        let row_sum = stats[stat + 2 * j + 1];
        #[unroll]
        for i in 0..per_unit {
            let pos = unit + i * THREADS;
            let mut pj = 0.0f32;
            if pos < m {
                pj = (score(&qs, keys, base, pos, scale, d, m) - row_max).exp() / row_sum;
            }
            p[j * per_unit + i] = pj;
            x[i] += pj;
        }
    }
    let outer_sum = stats[stat + 2 * k];
    // dX = dOut^T V along the row, and t = rowsum(X dX).
    let mut dx = Array::<f32>::new(per_unit);
    let mut local_t = 0.0f32;
    #[unroll]
    for i in 0..per_unit {
        let pos = unit + i * THREADS;
        let mut xi = 0.0f32;
        let mut g = 0.0f32;
        if pos < m {
            if comptime![mean] {
                xi = x[i] * inv_k;
            } else {
                xi = x[i].exp() / outer_sum;
            }
            for ch in 0..c {
                g += gs[ch] * v[(b * c + ch) * m + pos];
            }
        }
        x[i] = xi;
        dx[i] = g;
        local_t += xi * g;
    }
    let t = cube_sum(&mut red, local_t);
    // dS: through the outer softmax, or the mean's 1/K.
    #[unroll]
    for i in 0..per_unit {
        if comptime![mean] {
            dx[i] /= k as f32;
        } else {
            dx[i] = x[i] * (dx[i] - t);
        }
    }

    // dL_j = scale P_j (dS - rowsum(P_j dS)); dQ[:, row] = sum_j K_j dL_j^T.
    let mut dq_acc = Array::<f32>::new(d_blocks);
    #[unroll]
    for blk in 0..d_blocks {
        dq_acc[blk] = 0.0;
    }
    #[unroll]
    for j in 0..k {
        let base = (b * k + j) * d * m;
        let mut local_r = 0.0f32;
        #[unroll]
        for i in 0..per_unit {
            local_r += p[j * per_unit + i] * dx[i];
        }
        let r = cube_sum(&mut red, local_r);
        #[unroll]
        for i in 0..per_unit {
            let pos = unit + i * THREADS;
            if pos < m {
                dls[pos] = scale * p[j * per_unit + i] * (dx[i] - r);
            }
        }
        sync_cube();
        #[unroll]
        for blk in 0..d_blocks {
            let e = blk * GROUPS + group;
            let mut acc = 0.0f32;
            if e < d {
                let mut pos = lane;
                while pos < m {
                    acc += keys[base + e * m + pos] * dls[pos];
                    pos += LANES;
                }
            }
            dq_acc[blk] += group_sum(&mut red, acc);
        }
        if unit == 0 {
            dots[dot + j] = r;
        }
    }
    if unit == 0 {
        dots[dot + k] = t;
    }
    #[unroll]
    for blk in 0..d_blocks {
        let e = blk * GROUPS + group;
        if lane == 0 && e < d {
            dq[(b * d + e) * n + row] = dq_acc[blk];
        }
    }
}

/// The column pass of the backward: `dkeys` `[B, K, D, M]` and `dv` `[B, C, M]` at key
/// position `CUBE_POS_X` of batch item `CUBE_POS_Y`, summed over the query rows.
#[allow(clippy::too_many_arguments)]
#[cube(launch)]
fn structure_backward_columns_kernel(
    q: &Tensor<f32>,
    keys: &Tensor<f32>,
    v: &Tensor<f32>,
    stats: &Tensor<f32>,
    dots: &Tensor<f32>,
    d_out: &Tensor<f32>,
    dkeys: &mut Tensor<f32>,
    dv: &mut Tensor<f32>,
    scale: f32,
    inv_k: f32,
    #[comptime] n: usize,
    #[comptime] m: usize,
    #[comptime] d: usize,
    #[comptime] c: usize,
    #[comptime] k: usize,
    #[comptime] mean: bool,
) {
    let col = CUBE_POS_X as usize;
    let b = CUBE_POS_Y as usize;
    let unit = UNIT_POS_X as usize;
    let lane = unit % LANES;
    let group = unit / LANES;
    let per_unit = comptime![n.div_ceil(THREADS)];
    let width = comptime![2 * k + 1];

    let mut red = Shared::<[f32]>::new_slice(THREADS);
    let mut ks = Shared::<[f32]>::new_slice(comptime![k * d]);
    let mut vs = Shared::<[f32]>::new_slice(c);
    let mut rows = Shared::<[f32]>::new_slice(n);
    let mut i = unit;
    while i < k * d {
        // Entry (j, e) of the column: key frame j, channel e.
        let j = i / d;
        let e = i % d;
        ks[i] = keys[((b * k + j) * d + e) * m + col];
        i += THREADS;
    }
    let mut ch = unit;
    while ch < c {
        vs[ch] = v[(b * c + ch) * m + col];
        ch += THREADS;
    }
    sync_cube();

    // Down the column: P_j, X, dX, dS and dL_j at each of this unit's query rows.
    let mut x = Array::<f32>::new(per_unit);
    let mut dl = Array::<f32>::new(comptime![k * per_unit]);
    #[unroll]
    for i in 0..per_unit {
        let row = unit + i * THREADS;
        let mut xi = 0.0f32;
        if row < n {
            let stat = (b * n + row) * width;
            let dot = (b * n + row) * comptime![k + 1];
            let mut sum_p = 0.0f32;
            #[unroll]
            for j in 0..k {
                let mut s = 0.0f32;
                for e in 0..d {
                    s += q[(b * d + e) * n + row] * ks[j * d + e];
                }
                let pj = (s * scale - stats[stat + 2 * j]).exp() / stats[stat + 2 * j + 1];
                dl[j * per_unit + i] = pj;
                sum_p += pj;
            }
            let mut g = 0.0f32;
            for ch in 0..c {
                g += d_out[(b * c + ch) * n + row] * vs[ch];
            }
            xi = sum_p * inv_k;
            let mut ds = g * inv_k;
            if comptime![!mean] {
                xi = sum_p.exp() / stats[stat + 2 * k];
                ds = xi * (g - dots[dot + k]);
            }
            #[unroll]
            for j in 0..k {
                let pj = dl[j * per_unit + i];
                dl[j * per_unit + i] = scale * pj * (ds - dots[dot + j]);
            }
        } else {
            #[unroll]
            for j in 0..k {
                dl[j * per_unit + i] = 0.0;
            }
        }
        x[i] = xi;
    }

    // dV[:, col] = dOut X[:, col].
    #[unroll]
    for i in 0..per_unit {
        let row = unit + i * THREADS;
        if row < n {
            rows[row] = x[i];
        }
    }
    sync_cube();
    let mut block = 0usize;
    while block < c {
        let ch = block + group;
        let mut acc = 0.0f32;
        if ch < c {
            let mut row = lane;
            while row < n {
                acc += d_out[(b * c + ch) * n + row] * rows[row];
                row += LANES;
            }
        }
        let total = group_sum(&mut red, acc);
        if lane == 0 && ch < c {
            dv[(b * c + ch) * m + col] = total;
        }
        block += GROUPS;
    }

    // dK_j[:, col] = Q dL_j[:, col].
    #[unroll]
    for j in 0..k {
        #[unroll]
        for i in 0..per_unit {
            let row = unit + i * THREADS;
            if row < n {
                rows[row] = dl[j * per_unit + i];
            }
        }
        sync_cube();
        let mut block = 0usize;
        while block < d {
            let e = block + group;
            let mut acc = 0.0f32;
            if e < d {
                let mut row = lane;
                while row < n {
                    acc += q[(b * d + e) * n + row] * rows[row];
                    row += LANES;
                }
            }
            let total = group_sum(&mut red, acc);
            if lane == 0 && e < d {
                dkeys[((b * k + j) * d + e) * m + col] = total;
            }
            block += GROUPS;
        }
    }
}

/// The shapes of one structure attention: batch, query and key positions, query/key
/// channels, value channels, key frames.
#[derive(Debug, Clone, Copy)]
struct Dims {
    b: usize,
    n: usize,
    m: usize,
    d: usize,
    c: usize,
    k: usize,
}

impl Dims {
    /// The shapes of queries `[B, D, N]`, key frames `[B, K, D, M]` and values `[B, C, M]`.
    fn of(q: &Shape, keys: &Shape, v: &Shape) -> Self {
        let [b, d, n] = q.dims::<3>();
        let [_, k, _, m] = keys.dims::<4>();
        let c = v.dims::<3>()[1];
        Self { b, n, m, d, c, k }
    }

    /// The shapes of three tensors ([`Dims::of`]).
    fn of_tensors(q: &CubeTensor, keys: &CubeTensor, v: &CubeTensor) -> Self {
        Self::of(&q.shape(), &keys.shape(), &v.shape())
    }

    /// Whether the three shapes agree (the kernels index by them unchecked), with at least
    /// one key frame.
    fn agree(q: &Shape, keys: &Shape, v: &Shape) -> bool {
        if q.num_dims() != 3 || keys.num_dims() != 4 || v.num_dims() != 3 {
            return false;
        }
        let ([b, d, _], [kb, k, kd, m], [vb, _, vm]) =
            (q.dims::<3>(), keys.dims::<4>(), v.dims::<3>());
        kb == b && vb == b && kd == d && vm == m && k > 0
    }

    /// The row statistics' shape `[B, N, 2K + 1]`: each inner softmax's maximum and
    /// normaliser, and the outer softmax's normaliser.
    fn stats_shape(&self) -> Shape {
        Shape::new([self.b, self.n, 2 * self.k + 1])
    }

    /// The shared memory (bytes) of the forward with tiles of `rows` query rows.
    fn forward_bytes(&self, rows: usize) -> usize {
        4 * rows * (THREADS + self.d + self.m)
    }

    /// The largest shared memory (bytes) the backward's kernels ask for.
    fn backward_bytes(&self) -> usize {
        let rows = THREADS + self.d + self.c + self.m;
        let columns = THREADS + self.k * self.d + self.c + self.n;
        4 * rows.max(columns)
    }

    /// The forward's tile of query rows: the most of [`TILE_ROWS`] whose shared memory fits
    /// `limit` bytes.
    fn tile_rows(&self, limit: usize) -> usize {
        TILE_ROWS
            .into_iter()
            .find(|&rows| self.forward_bytes(rows) <= limit)
            .unwrap_or(1)
    }
}

/// The shared memory (bytes) that every device the kernels target offers a cube: the least
/// that Vulkan and WebGPU guarantee (CUDA cards offer 48 KB). [`fused_serves_shapes`]
/// measures against it rather than the device's own limit, so that the choice between the
/// fused kernels and the one-map path, and with it the shape of what a tracked evaluation
/// saves, follows from the shapes alone: burn's `Fusion` has to know that shape before
/// the kernels run. The forward's tile of rows still grows to the device's own limit.
pub const GUARANTEED_SHARED_BYTES: usize = 16 * 1024;

/// Whether the fused kernels serve inputs of these shapes and element types: f32 tensors
/// whose shapes agree, and rows of positions within [`GUARANTEED_SHARED_BYTES`]
/// (DMControl's 1225 positions take 6.3 KB per row). Inputs they do not serve go to the
/// one-map composition, whose burn ops report a shape mismatch.
pub fn fused_serves_shapes(q: &Shape, keys: &Shape, v: &Shape, dtypes: [DType; 3]) -> bool {
    if !Dims::agree(q, keys, v) {
        return false;
    }
    let dims = Dims::of(q, keys, v);
    let limit = GUARANTEED_SHARED_BYTES;
    dtypes.iter().all(|&dtype| dtype == DType::F32)
        && dims.forward_bytes(1) <= limit
        && dims.backward_bytes() <= limit
        && dims.n <= u16::MAX as usize
        && dims.m <= u16::MAX as usize
        && dims.b <= u16::MAX as usize
}

/// The shape of the row statistics [`fused_forward`] saves for inputs of these shapes.
pub fn stats_shape(q: &Shape, keys: &Shape, v: &Shape) -> Shape {
    Dims::of(q, keys, v).stats_shape()
}

/// [`fused_serves_shapes`] of the three tensors.
pub fn fused_serves(q: &CubeTensor, keys: &CubeTensor, v: &CubeTensor) -> bool {
    fused_serves_shapes(
        &q.shape(),
        &keys.shape(),
        &v.shape(),
        [q.dtype, keys.dtype, v.dtype],
    )
}

/// A contiguous f32 tensor of `shape` on `like`'s device, to be written by a kernel.
fn empty_like(like: &CubeTensor, shape: Shape) -> CubeTensor {
    empty_device_contiguous_dtype(like.client.clone(), like.device.clone(), shape, DType::F32)
}

/// The fused forward: the output `[B, C, N]` and the row statistics `[B, N, 2K + 1]` that
/// [`fused_backward`] rebuilds the maps from. Callers check [`fused_serves`] first.
pub fn fused_forward(
    q: CubeTensor,
    keys: CubeTensor,
    v: CubeTensor,
    scale: f32,
    mean: bool,
) -> (CubeTensor, CubeTensor) {
    let (q, keys, v) = (
        into_contiguous(q),
        into_contiguous(keys),
        into_contiguous(v),
    );
    let s = Dims::of_tensors(&q, &keys, &v);
    let out = empty_like(&q, Shape::new([s.b, s.c, s.n]));
    let stats = empty_like(&q, s.stats_shape());
    let client = q.client.clone();
    let rows = s.tile_rows(client.properties().hardware.max_shared_memory_size);
    structure_forward_kernel::launch(
        &client,
        CubeCount::Static(s.n.div_ceil(rows) as u32, s.b as u32, 1),
        CubeDim::new_1d(THREADS as u32),
        q.into_tensor_arg(),
        keys.into_tensor_arg(),
        v.into_tensor_arg(),
        out.clone().into_tensor_arg(),
        stats.clone().into_tensor_arg(),
        scale,
        1.0 / s.k as f32,
        s.n,
        s.m,
        s.d,
        s.c,
        s.k,
        mean,
        rows,
    );
    (out, stats)
}

/// The fused backward from the forward's inputs, its row statistics and the output's
/// gradient: the gradients of the queries, the key frames and the values.
pub fn fused_backward(
    q: CubeTensor,
    keys: CubeTensor,
    v: CubeTensor,
    stats: CubeTensor,
    d_out: CubeTensor,
    scale: f32,
    mean: bool,
) -> (CubeTensor, CubeTensor, CubeTensor) {
    let (q, keys, v) = (
        into_contiguous(q),
        into_contiguous(keys),
        into_contiguous(v),
    );
    let (stats, d_out) = (into_contiguous(stats), into_contiguous(d_out));
    let s = Dims::of_tensors(&q, &keys, &v);
    let dq = empty_like(&q, Shape::new([s.b, s.d, s.n]));
    let dots = empty_like(&q, Shape::new([s.b, s.n, s.k + 1]));
    let dkeys = empty_like(&q, Shape::new([s.b, s.k, s.d, s.m]));
    let dv = empty_like(&q, Shape::new([s.b, s.c, s.m]));
    let client = q.client.clone();
    structure_backward_rows_kernel::launch(
        &client,
        CubeCount::Static(s.n as u32, s.b as u32, 1),
        CubeDim::new_1d(THREADS as u32),
        q.clone().into_tensor_arg(),
        keys.clone().into_tensor_arg(),
        v.clone().into_tensor_arg(),
        stats.clone().into_tensor_arg(),
        d_out.clone().into_tensor_arg(),
        dq.clone().into_tensor_arg(),
        dots.clone().into_tensor_arg(),
        scale,
        1.0 / s.k as f32,
        s.n,
        s.m,
        s.d,
        s.c,
        s.k,
        mean,
    );
    structure_backward_columns_kernel::launch(
        &client,
        CubeCount::Static(s.m as u32, s.b as u32, 1),
        CubeDim::new_1d(THREADS as u32),
        q.into_tensor_arg(),
        keys.into_tensor_arg(),
        v.into_tensor_arg(),
        stats.into_tensor_arg(),
        dots.into_tensor_arg(),
        d_out.into_tensor_arg(),
        dkeys.clone().into_tensor_arg(),
        dv.clone().into_tensor_arg(),
        scale,
        1.0 / s.k as f32,
        s.n,
        s.m,
        s.d,
        s.c,
        s.k,
        mean,
    );
    (dq, dkeys, dv)
}
