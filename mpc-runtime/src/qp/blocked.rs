//! Register-blocked triangular kernels on the condensing's fixed-size row-major matrices.
//!
//! The preparation of [`CondensingActiveSet`](super::CondensingActiveSet) spends its time in
//! forward substitutions with the Cholesky factor `L` of the condensed Hessian: the factor's own
//! rows, the columns of `L^{-1}`, the x0-sensitivity of the gradient and the bounded rows of the
//! prediction matrices. Done one vector at a time they are short dot products (about 7 entries
//! on average for `N * NU = 20`) whose set-up and bounds checks cost more than their arithmetic,
//! and each multiply loads both operands. Here `M` right-hand sides are solved at once, in
//! place where they are stored: each entry of `L` is loaded once for all `M`, and the inner
//! loops have no bounds checks. Every result is rounded exactly as the one-vector loop it
//! replaces rounds it (the same products summed in the same order), so the blocking changes no
//! bit.

use crate::real::Real;

/// Widest block: four right-hand sides keep `L[r][q]`, four entries of `x[q]` and four sums in
/// registers on a Cortex-M4F's 32 single-precision registers with room to spare.
const BLOCK: usize = 4;

/// Solves `L x = b` in place for the `M` right-hand sides held transposed in `x` (`x[r][j]`
/// is entry `r` of right-hand side `j`: the layout of `L^{-1} G`, one row per input) on rows
/// `0..hi`, in the order of a sequence of axpys:
/// `x_r = (((b_r - L[r, 0] x_0) - ...) - L[r, r-1] x_{r-1}) * L[r, r]`. `L`'s diagonal holds
/// reciprocals (see [`cholesky`](super::dense::cholesky)).
pub(crate) fn substitute_transposed<T: Real, const NZ: usize, const M: usize>(
    l: &[[T; NZ]; NZ],
    x: &mut [[T; M]; NZ],
    hi: usize,
) {
    for r in 0..hi.min(NZ) {
        let (done, rest) = x.split_at_mut(r);
        let xr = &mut rest[0];
        let lr = &l[r];
        let mut s = *xr;
        for (lq, xq) in lr[..r].iter().zip(done.iter()) {
            for j in 0..M {
                s[j] -= *lq * xq[j];
            }
        }
        for j in 0..M {
            xr[j] = s[j] * lr[r];
        }
    }
}

/// Solves `L x = b` in place on positions `0..x.len()` (at most `NZ`), rounded exactly as
/// [`forward_solve`](super::dense::forward_solve) rounds it:
/// `x_i = (b_i - sum_{q < i} L[i][q] x_q) * L[i][i]` with the sum in the order of a dot
/// product from `q = 0`. [`BLOCK`] rows of `L` at a time: each `x[q]` before the block is
/// loaded once for the block's four sums, and the loops over `q` have no bounds checks.
pub(crate) fn forward_solve_blocked<T: Real, const NZ: usize>(l: &[[T; NZ]; NZ], x: &mut [T]) {
    let n = x.len().min(NZ);
    let mut i0 = 0;
    while i0 + BLOCK <= n {
        let (head, block) = x.split_at_mut(i0);
        let [r0, r1, r2, r3] = [&l[i0], &l[i0 + 1], &l[i0 + 2], &l[i0 + 3]];
        let mut s = [T::ZERO; BLOCK];
        let rows = r0.iter().zip(r1.iter()).zip(r2.iter()).zip(r3.iter());
        for (xq, (((a0, a1), a2), a3)) in head.iter().zip(rows) {
            s[0] += *a0 * *xq;
            s[1] += *a1 * *xq;
            s[2] += *a2 * *xq;
            s[3] += *a3 * *xq;
        }
        // The diagonal block, its first row first.
        let x0 = (block[0] - s[0]) * r0[i0];
        block[0] = x0;
        s[1] += r1[i0] * x0;
        s[2] += r2[i0] * x0;
        s[3] += r3[i0] * x0;
        let x1 = (block[1] - s[1]) * r1[i0 + 1];
        block[1] = x1;
        s[2] += r2[i0 + 1] * x1;
        s[3] += r3[i0 + 1] * x1;
        let x2 = (block[2] - s[2]) * r2[i0 + 2];
        block[2] = x2;
        s[3] += r3[i0 + 2] * x2;
        block[3] = (block[3] - s[3]) * r3[i0 + 3];
        i0 += BLOCK;
    }
    for i in i0..n {
        let (head, rest) = x.split_at_mut(i);
        let row = &l[i];
        let mut s = T::ZERO;
        for (xq, lq) in head.iter().zip(row.iter()) {
            s += *lq * *xq;
        }
        rest[0] = (rest[0] - s) * row[i];
    }
}

/// Solves `L' x = b` in place on positions `0..x.len()` (at most `NZ`), rounded exactly as
/// [`backward_solve_transposed`](super::dense::backward_solve_transposed) rounds it: each
/// `x[k]` has the products `L[i][k] x_i` subtracted in turn for `i` from the last row down.
/// [`BLOCK`] rows of `L` at a time: each `x[k]` below the block is loaded and stored once for
/// the block's four products, and the loops over `k` have no bounds checks.
pub(crate) fn backward_solve_blocked<T: Real, const NZ: usize>(l: &[[T; NZ]; NZ], x: &mut [T]) {
    let mut i = x.len().min(NZ);
    while i >= BLOCK {
        let i0 = i - BLOCK;
        let (head, block) = x.split_at_mut(i0);
        let [r0, r1, r2, r3] = [&l[i0], &l[i0 + 1], &l[i0 + 2], &l[i0 + 3]];
        // The diagonal block, its last row first.
        let x3 = block[3] * r3[i0 + 3];
        block[3] = x3;
        block[2] -= r3[i0 + 2] * x3;
        block[1] -= r3[i0 + 1] * x3;
        block[0] -= r3[i0] * x3;
        let x2 = block[2] * r2[i0 + 2];
        block[2] = x2;
        block[1] -= r2[i0 + 1] * x2;
        block[0] -= r2[i0] * x2;
        let x1 = block[1] * r1[i0 + 1];
        block[1] = x1;
        block[0] -= r1[i0] * x1;
        let x0 = block[0] * r0[i0];
        block[0] = x0;
        let rows = r3.iter().zip(r2.iter()).zip(r1.iter()).zip(r0.iter());
        for (xk, (((a3, a2), a1), a0)) in head.iter_mut().zip(rows) {
            let mut s = *xk;
            s -= *a3 * x3;
            s -= *a2 * x2;
            s -= *a1 * x1;
            s -= *a0 * x0;
            *xk = s;
        }
        i = i0;
    }
    while i > 0 {
        i -= 1;
        let (head, rest) = x.split_at_mut(i);
        let row = &l[i];
        let xi = rest[0] * row[i];
        rest[0] = xi;
        for (xk, lk) in head.iter_mut().zip(row.iter()) {
            *xk -= *lk * xi;
        }
    }
}

/// Calls `f` with the block widths that cover `0..count`: `(start, width)` for widths of
/// [`BLOCK`], then 1, so that each width is a compile-time constant of its caller (two widths
/// only: each is a copy of the kernels in flash).
#[inline(always)]
fn for_blocks(count: usize, mut f: impl FnMut(usize, usize)) {
    let mut start = 0;
    while start < count {
        let width = if count - start >= BLOCK { BLOCK } else { 1 };
        f(start, width);
        start += width;
    }
}

/// Forward substitution in place of `M` rows with the rows of `L` on positions
/// `lo..hi` (`hi` at most `l.len()`), the rows held as they are stored (no gathering):
/// `v_j[r] = (v_j[r] - sum_{lo <= q < r} L[r][q] v_j[q]) * L[r][r]` with the sum first
/// (`SUM_FIRST`, as a dot product sums) or each product subtracted in turn (as a sequence of
/// axpys does). A row that is zero below its own start (`>= lo`) stays zero there and gets
/// nothing from those positions, so it is rounded as if solved from its start alone. One
/// copy per width and order, shared by its callers (unrolled loops are large in flash).
#[inline(never)]
fn solve_rows_in<T: Real, const NZ: usize, const M: usize, const SUM_FIRST: bool>(
    l: &[[T; NZ]],
    v: &mut [&mut [T; NZ]; M],
    lo: usize,
    hi: usize,
) {
    // (`hi <= l.len()` and `hi <= NZ` restated: no bounds checks in the loops.)
    let hi = hi.min(l.len()).min(NZ);
    for (r, lr) in l.iter().enumerate().take(hi).skip(lo) {
        let mut s = [T::ZERO; M];
        if !SUM_FIRST {
            for j in 0..M {
                s[j] = v[j][r];
            }
        }
        for q in lo..r {
            let lq = lr[q];
            for j in 0..M {
                if SUM_FIRST {
                    s[j] += lq * v[j][q];
                } else {
                    s[j] -= lq * v[j][q];
                }
            }
        }
        for j in 0..M {
            v[j][r] = if SUM_FIRST { v[j][r] - s[j] } else { s[j] } * lr[r];
        }
    }
}

/// `v[k][i] = L^{-1} v[k][i]` on positions `lo(k)..hi` for the rows with `mask[k][i]`
/// (dot-product order, as a one-row forward substitution), [`BLOCK`] rows at a time in the
/// order `k`, `i` (rows of neighbouring `k` share a block: with `lo(k)` close for close `k`,
/// few zeros are carried). Each row must be zero below its `lo(k)` (the condensed rows are).
pub(crate) fn solve_rows_blocked<T: Real, const NZ: usize, const R: usize, const K: usize>(
    l: &[[T; NZ]; NZ],
    v: &mut [[[T; NZ]; R]; K],
    mask: &[[bool; R]; K],
    lo: impl Fn(usize) -> usize,
    hi: usize,
) {
    let flat = v.as_flattened_mut();
    let mut idx = [0; BLOCK];
    let mut from = hi;
    let mut m = 0;
    for (k, mk) in mask.iter().enumerate() {
        for (i, _) in mk.iter().enumerate().filter(|(_, on)| **on) {
            idx[m] = k * R + i;
            from = from.min(lo(k));
            m += 1;
            if m == BLOCK {
                // (Distinct rows in range: the error case does not occur.)
                if let Ok(mut rows) = flat.get_disjoint_mut(idx) {
                    solve_rows_in::<T, NZ, BLOCK, true>(l, &mut rows, from, hi);
                }
                m = 0;
                from = hi;
            }
        }
    }
    // The rest one by one, each from its own start.
    for &id in &idx[..m] {
        if let Some(row) = flat.get_mut(id) {
            solve_row(l, row, lo(id / R.max(1)), hi);
        }
    }
}

/// One row `v` solved with `L` in place from its start `lo` (zero before it) to `hi`: rounded
/// as [`solve_rows_blocked`] rounds it among others.
pub(crate) fn solve_row<T: Real, const NZ: usize>(
    l: &[[T; NZ]; NZ],
    v: &mut [T; NZ],
    lo: usize,
    hi: usize,
) {
    solve_rows_in::<T, NZ, 1, true>(l, &mut [v], lo, hi);
}

/// Columns `c0..c0 + M` of `L^{-1}` (rows `c0..n`) into `linv[c]`, solved in place in the
/// order of the row-by-row axpy recursion `T_r = (e_r - sum_m L[r, m] T_m) / L[r, r]`.
#[inline(always)]
fn inverse_columns<T: Real, const NZ: usize, const M: usize>(
    l: &[[T; NZ]; NZ],
    linv: &mut [[T; NZ]; NZ],
    c0: usize,
    n: usize,
) {
    // (Distinct rows in range: the error case does not occur.)
    if let Ok(mut cols) = linv.get_disjoint_mut(core::array::from_fn(|j| c0 + j)) {
        for (j, col) in cols.iter_mut().enumerate() {
            for v in col[c0..n].iter_mut() {
                *v = T::ZERO;
            }
            col[c0 + j] = T::ONE;
        }
        solve_rows_in::<T, NZ, M, false>(l, &mut cols, c0, n);
    }
}

/// `linv[c]` = column `c` of `L^{-1}` (rows `c..n`; the entries above the diagonal are left as
/// they are), alone: rounded as [`inverse_blocked`] rounds it among the others (in a block from
/// `c0 < c` the rows `c0..c` of the column are zero and subtract only zeros from sums that
/// start at `+0` or `1`, which leaves them as they are).
pub(crate) fn inverse_column<T: Real, const NZ: usize>(
    l: &[[T; NZ]; NZ],
    linv: &mut [[T; NZ]; NZ],
    c: usize,
    n: usize,
) {
    inverse_columns::<T, NZ, 1>(l, linv, c, n);
}

/// `linv[c]` = column `c` of `L^{-1}` for `c < n` (rows `c..n`, zero in the rows of its block
/// above `c`; the other entries above the diagonal are left as they are, zero from
/// construction).
#[cfg(test)]
pub(crate) fn inverse_blocked<T: Real, const NZ: usize>(
    l: &[[T; NZ]; NZ],
    linv: &mut [[T; NZ]; NZ],
    n: usize,
) {
    for_blocks(n, |c0, width| match width {
        BLOCK => inverse_columns::<T, NZ, BLOCK>(l, linv, c0, n),
        _ => inverse_columns::<T, NZ, 1>(l, linv, c0, n),
    });
}

/// Rows `i0..i0 + M` of the Cholesky factor (see [`cholesky_blocked`]), in place; false when
/// a pivot is not positive and finite.
#[inline(always)]
fn cholesky_rows<T: Real, const NZ: usize, const M: usize>(
    a: &mut [[T; NZ]; NZ],
    i0: usize,
) -> bool {
    let (done, rest) = a.split_at_mut(i0);
    // (Distinct rows in range for a block inside the matrix: the error case does not occur.)
    let Ok(mut v) = rest.get_disjoint_mut(core::array::from_fn(|j| j)) else {
        return false;
    };
    // Columns left of the block: forward substitution with the finished rows of `L`.
    solve_rows_in::<T, NZ, M, true>(done, &mut v, 0, i0);
    // The diagonal block, one column `r` of `L` after the other (block rows `t..M`).
    for t in 0..M {
        let r = i0 + t;
        let mut s = [T::ZERO; M];
        for q in 0..r.min(NZ) {
            let lt = v[t][q];
            for j in t..M {
                s[j] += v[j][q] * lt;
            }
        }
        let p = v[t][r] - s[t];
        if p <= T::ZERO || !p.is_finite() {
            return false;
        }
        let d = T::ONE / p.sqrt();
        v[t][r] = d;
        for j in t + 1..M {
            v[j][r] = (v[j][r] - s[j]) * d;
        }
    }
    true
}

/// In-place lower Cholesky factor of the leading `n x n` block (only the lower triangle is
/// read and written; the diagonal holds the reciprocals `1 / L_ii`), [`BLOCK`] rows at a time.
/// The same arithmetic as [`cholesky`](super::dense::cholesky), bit for bit. Returns false
/// when the matrix is not numerically positive definite.
pub(crate) fn cholesky_blocked<T: Real, const NZ: usize>(a: &mut [[T; NZ]; NZ], n: usize) -> bool {
    let mut ok = true;
    for_blocks(n, |i0, width| {
        ok = ok
            && match width {
                BLOCK => cholesky_rows::<T, NZ, BLOCK>(a, i0),
                _ => cholesky_rows::<T, NZ, 1>(a, i0),
            };
    });
    ok
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qp::dense::{cholesky, dot};

    const NZ: usize = 11;

    /// A symmetric positive definite matrix with entries of mixed signs and magnitudes.
    fn spd(n: usize) -> [[f64; NZ]; NZ] {
        let mut b = [[0.0; NZ]; NZ];
        for (i, row) in b.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = ((i * 7 + j * 3) % 5) as f64 - 1.7 + 0.1 * (i as f64 - j as f64).sin();
            }
        }
        let mut a = [[0.0; NZ]; NZ];
        for i in 0..n {
            for j in 0..n {
                a[i][j] = (0..n).map(|k| b[i][k] * b[j][k]).sum::<f64>();
            }
            a[i][i] += 0.5;
        }
        a
    }

    /// Every size from 1 to NZ, so that every mix of block widths is used.
    #[test]
    fn blocked_kernels_match_the_scalar_loops_bit_for_bit() {
        for n in 1..=NZ {
            let a = spd(n);
            let mut reference = a;
            assert!(cholesky(reference.as_flattened_mut(), n, NZ));
            let mut blocked = a;
            assert!(cholesky_blocked(&mut blocked, n));
            for i in 0..n {
                for j in 0..=i {
                    assert_eq!(
                        blocked[i][j].to_bits(),
                        reference[i][j].to_bits(),
                        "{n} {i} {j}"
                    );
                }
            }
            let l = reference;
            // Columns of L^{-1} against the row-by-row axpy recursion.
            let mut rows = [[0.0; NZ]; NZ];
            for r in 0..n {
                rows[r][r] = 1.0;
                for m in 0..r {
                    for c in 0..=m {
                        let t = rows[m][c];
                        rows[r][c] += -l[r][m] * t;
                    }
                }
                for c in 0..=r {
                    rows[r][c] *= l[r][r];
                }
            }
            let mut linv = [[0.0; NZ]; NZ];
            inverse_blocked(&l, &mut linv, n);
            for c in 0..n {
                for r in c..n {
                    assert_eq!(linv[c][r].to_bits(), rows[r][c].to_bits(), "{n} {r} {c}");
                }
            }
            // Trailing solves of several rows (starting at different positions) against
            // one-row forward substitution.
            let mut v = [[[0.0; NZ]; 3]; 4];
            let mut mask = [[true; 3]; 4];
            // 4 + 4 + 1 rows or 4 + 4 + 2 (blocks of 4 and single rows).
            mask[1][n % 3] = false;
            if n % 2 == 0 {
                mask[3][0] = false;
                mask[2][2] = false;
            }
            let lo = |k: usize| (n * (3 - k)) / 4;
            for (k, vk) in v.iter_mut().enumerate() {
                for (i, row) in vk.iter_mut().enumerate() {
                    for (c, x) in row.iter_mut().enumerate().skip(lo(k)) {
                        *x = (c as f64 * 0.37 - (k * 3 + i) as f64).cos();
                    }
                }
            }
            let mut expected = v;
            for (k, vk) in expected.iter_mut().enumerate() {
                for (i, row) in vk.iter_mut().enumerate() {
                    if !mask[k][i] {
                        continue;
                    }
                    for r in lo(k)..n {
                        let s = dot(&l[r][lo(k)..r], &row[lo(k)..r]);
                        row[r] = (row[r] - s) * l[r][r];
                    }
                }
            }
            solve_rows_blocked(&l, &mut v, &mask, lo, n);
            for (got, want) in v.as_flattened().iter().zip(expected.as_flattened()) {
                for c in 0..NZ {
                    assert_eq!(got[c].to_bits(), want[c].to_bits(), "{n} {c}");
                }
            }
        }
    }

    /// `L^{-1} G` with the right-hand sides held transposed, against the row-by-row axpys.
    #[test]
    fn transposed_substitution_matches_the_axpy_rows_bit_for_bit() {
        for n in 1..=NZ {
            let mut l = spd(n);
            assert!(cholesky(l.as_flattened_mut(), n, NZ));
            let mut x = [[0.0; 3]; NZ];
            for (r, row) in x.iter_mut().enumerate() {
                for (j, v) in row.iter_mut().enumerate() {
                    *v = (r as f64 * 0.71 + j as f64).sin();
                }
            }
            let mut expected = x;
            for r in 0..n {
                let (done, rest) = expected.split_at_mut(r);
                for m in 0..r {
                    for j in 0..3 {
                        rest[0][j] += -l[r][m] * done[m][j];
                    }
                }
                for v in rest[0].iter_mut() {
                    *v *= l[r][r];
                }
            }
            substitute_transposed(&l, &mut x, n);
            for (got, want) in x.iter().zip(&expected) {
                for j in 0..3 {
                    assert_eq!(got[j].to_bits(), want[j].to_bits(), "{n} {j}");
                }
            }
        }
    }

    /// The blocked triangular solves against the one-row loops of `dense`, bit for bit, for
    /// every length (every mix of blocks and single rows).
    #[test]
    fn blocked_solves_match_the_dense_ones_bit_for_bit() {
        use crate::qp::dense::{backward_solve_transposed, forward_solve};
        for n in 0..=NZ {
            let mut l = spd(n.max(1));
            assert!(cholesky(l.as_flattened_mut(), n.max(1), NZ));
            let b: [f64; NZ] = core::array::from_fn(|i| (i as f64 * 0.53 - 1.1).sin());
            let (mut fwd, mut fwd_ref) = (b, b);
            forward_solve_blocked(&l, &mut fwd[..n]);
            forward_solve(l.as_flattened(), n, NZ, &mut fwd_ref[..n]);
            let (mut bwd, mut bwd_ref) = (b, b);
            backward_solve_blocked(&l, &mut bwd[..n]);
            backward_solve_transposed(l.as_flattened(), n, NZ, &mut bwd_ref[..n]);
            for i in 0..NZ {
                assert_eq!(fwd[i].to_bits(), fwd_ref[i].to_bits(), "forward {n} {i}");
                assert_eq!(bwd[i].to_bits(), bwd_ref[i].to_bits(), "backward {n} {i}");
            }
        }
    }

    #[test]
    fn a_matrix_that_is_not_positive_definite_is_refused() {
        let mut a = spd(6);
        a[4][4] = -1.0;
        assert!(!cholesky_blocked(&mut a, 6));
        let mut b = spd(6);
        b[0][0] = f64::NAN;
        assert!(!cholesky_blocked(&mut b, 6));
    }
}
