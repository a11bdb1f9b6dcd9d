//! The one GEMM call of the host ops ([`crate::conv`], [`crate::dense`]): the `gemm`
//! crate's kernels (AVX-512 / AVX2 / NEON chosen at run time) on strided `f32` slices.

pub use gemm::Parallelism;

/// `dst = (accumulate ? dst : 0) + lhs x rhs` for an `m x k` lhs and a `k x n` rhs, each
/// operand given with its `(row, col)` strides; `dst` is row-major `m x n`.
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    (m, n, k): (usize, usize, usize),
    dst: &mut [f32],
    accumulate: bool,
    lhs: &[f32],
    lhs_strides: (usize, usize),
    rhs: &[f32],
    rhs_strides: (usize, usize),
    parallelism: Parallelism,
) {
    matmul_strided(
        (m, n, k),
        dst,
        (n, 1),
        accumulate,
        lhs,
        lhs_strides,
        rhs,
        rhs_strides,
        parallelism,
    );
}

/// [`matmul`] into a `dst` with its own `(row, col)` strides, so that a product can land
/// on a strided view (a shifted image plane, one tap of a kernel) with no copy.
#[allow(clippy::too_many_arguments)]
pub fn matmul_strided(
    (m, n, k): (usize, usize, usize),
    dst: &mut [f32],
    (dst_rs, dst_cs): (usize, usize),
    accumulate: bool,
    lhs: &[f32],
    (lhs_rs, lhs_cs): (usize, usize),
    rhs: &[f32],
    (rhs_rs, rhs_cs): (usize, usize),
    parallelism: Parallelism,
) {
    // SAFETY: `dst` is a live, exclusively borrowed slice of `dst.len()` initialised
    // floats.
    unsafe {
        gemm_raw(
            (m, n, k),
            (dst.as_mut_ptr(), dst.len()),
            (dst_rs, dst_cs),
            accumulate,
            (lhs, (lhs_rs, lhs_cs)),
            (rhs, (rhs_rs, rhs_cs)),
            parallelism,
        );
    }
}

/// The GEMM behind [`matmul_strided`] and [`matmul_uninit`] on a destination pointer.
///
/// # Safety
/// `dst` must point to `dst_len` floats that nothing else accesses during the call; they
/// may be uninitialised only when `accumulate` is off.
#[allow(clippy::too_many_arguments)]
unsafe fn gemm_raw(
    (m, n, k): (usize, usize, usize),
    (dst, dst_len): (*mut f32, usize),
    (dst_rs, dst_cs): (usize, usize),
    accumulate: bool,
    (lhs, (lhs_rs, lhs_cs)): (&[f32], (usize, usize)),
    (rhs, (rhs_rs, rhs_cs)): (&[f32], (usize, usize)),
    parallelism: Parallelism,
) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(
        dst_len > (m - 1) * dst_rs + (n - 1) * dst_cs,
        "gemm destination too small"
    );
    if k == 0 {
        if !accumulate {
            for r in 0..m {
                for c in 0..n {
                    // SAFETY: inside the `dst_len` floats (asserted above).
                    unsafe { dst.add(r * dst_rs + c * dst_cs).write(0.0) };
                }
            }
        }
        return;
    }
    assert!(
        lhs.len() > (m - 1) * lhs_rs + (k - 1) * lhs_cs,
        "gemm lhs too small"
    );
    assert!(
        rhs.len() > (k - 1) * rhs_rs + (n - 1) * rhs_cs,
        "gemm rhs too small"
    );
    // SAFETY: the asserts above keep every index the strides reach inside the slices and
    // the destination, which nothing else accesses (the caller's promise), so it aliases
    // neither operand; with `accumulate` off gemm stores every destination element and
    // loads none. Overlapping dst strides are not used by our callers.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            dst_cs as isize,
            dst_rs as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// [`matmul`] (`accumulate` off) into memory not yet initialised: the product is written
/// to every element of `dst`, which is `m x n` row-major, and nothing is read from it, so
/// an output buffer needs no zeroing first.
#[allow(clippy::too_many_arguments)]
pub fn matmul_uninit<'a>(
    (m, n, k): (usize, usize, usize),
    dst: &'a mut [std::mem::MaybeUninit<f32>],
    lhs: &[f32],
    lhs_strides: (usize, usize),
    rhs: &[f32],
    rhs_strides: (usize, usize),
    parallelism: Parallelism,
) -> &'a mut [f32] {
    assert_eq!(dst.len(), m * n, "gemm destination is not m x n");
    if m == 0 || n == 0 {
        return &mut [];
    }
    // SAFETY: `dst` is exclusively borrowed, `m x n` floats; with `accumulate` off they are
    // written, never read (for `k = 0` too: zeros are stored).
    unsafe {
        gemm_raw(
            (m, n, k),
            (dst.as_mut_ptr().cast::<f32>(), dst.len()),
            (n, 1),
            false,
            (lhs, lhs_strides),
            (rhs, rhs_strides),
            parallelism,
        );
    }
    // SAFETY: every element was written above; `MaybeUninit<f32>` has `f32`'s layout.
    unsafe { &mut *(std::ptr::from_mut(dst) as *mut [f32]) }
}
