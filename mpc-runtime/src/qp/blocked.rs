//! Register-blocked triangular kernels on the condensing's fixed-size row-major matrices.
//!
//! The preparation of [`CondensingActiveSet`](super::CondensingActiveSet) spends its time in
//! forward substitutions with the Cholesky factor `L` of the condensed Hessian: the factor's own
//! rows, the columns of `L^{-1}`, the x0-sensitivity of the gradient and the bounded rows of the
//! prediction matrices. Done one vector at a time they are short dot products (about 7 entries
//! on average for `N * NU = 20`) whose set-up and bounds checks cost more than their arithmetic,
//! and each multiply loads both operands. Here `M` right-hand sides are solved at once, held
//! transposed (`x[r][j]` is entry `r` of right-hand side `j`): each entry of `L` is loaded once
//! for all `M`, the `M` entries of `x[q]` are adjacent, and the inner loops run over iterators
//! without bounds checks. Every result is rounded exactly as the one-vector loop it replaces
//! rounds it (the same products summed in the same order), so the blocking changes no bit.

use crate::real::Real;

/// Widest block: four right-hand sides keep `L[r][q]`, four entries of `x[q]` and four sums in
/// registers on a Cortex-M4F's 32 single-precision registers with room to spare.
const BLOCK: usize = 4;

/// How a substitution sums its products (see [`substitute`]).
#[derive(Clone, Copy)]
pub(crate) enum Order {
    /// `x_r = (b_r - (L[r, lo] x_lo + ... + L[r, r-1] x_{r-1})) * L[r, r]`: the sum first (as a
    /// dot product computes it).
    SumFirst,
    /// `x_r = (((b_r - L[r, lo] x_lo) - ...) - L[r, r-1] x_{r-1}) * L[r, r]`: each product
    /// subtracted in turn (as a sequence of axpys computes it).
    Subtract,
}

/// Solves `L x = b` in place for the `M` right-hand sides held transposed in `x`, on rows
/// `lo..hi` (entries below `lo` are taken as zero). `L`'s diagonal holds reciprocals (see
/// [`cholesky`](super::dense::cholesky)).
#[inline(always)]
pub(crate) fn substitute<T: Real, const NZ: usize, const M: usize>(
    l: &[[T; NZ]; NZ],
    x: &mut [[T; M]; NZ],
    lo: usize,
    hi: usize,
    order: Order,
) {
    match order {
        Order::SumFirst => substitute_in::<T, NZ, M, true>(l, x, lo, hi),
        Order::Subtract => substitute_in::<T, NZ, M, false>(l, x, lo, hi),
    }
}

/// [`substitute`] in one order: one copy per block width and order, shared by its callers
/// (the unrolled loops are large for a microcontroller's flash).
#[inline(never)]
fn substitute_in<T: Real, const NZ: usize, const M: usize, const SUM_FIRST: bool>(
    l: &[[T; NZ]; NZ],
    x: &mut [[T; M]; NZ],
    lo: usize,
    hi: usize,
) {
    for r in lo..hi {
        let (done, rest) = x.split_at_mut(r);
        let xr = &mut rest[0];
        let lr = &l[r];
        let terms = lr[lo..r].iter().zip(&done[lo..]);
        if SUM_FIRST {
            let mut s = [T::ZERO; M];
            for (lq, xq) in terms {
                for j in 0..M {
                    s[j] += *lq * xq[j];
                }
            }
            for j in 0..M {
                xr[j] = (xr[j] - s[j]) * lr[r];
            }
        } else {
            let mut s = *xr;
            for (lq, xq) in terms {
                for j in 0..M {
                    s[j] -= *lq * xq[j];
                }
            }
            for j in 0..M {
                xr[j] = s[j] * lr[r];
            }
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

/// Forward substitution of the rows `v[k][i]`, `(k, i, lo) = rows[j]` for `j < M`, each on
/// positions `lo..hi` with `L`: gathered, solved with [`substitute`] from the smallest `lo`
/// (a row's zeros below its own `lo` stay zeros and add nothing to its sums, so each row is
/// rounded as if solved alone), scattered back. Entries below a row's `lo` are untouched.
#[inline(always)]
fn solve_rows<T: Real, const NZ: usize, const R: usize, const K: usize, const M: usize>(
    l: &[[T; NZ]; NZ],
    v: &mut [[[T; NZ]; R]; K],
    rows: &[(usize, usize, usize)],
    hi: usize,
) {
    let mut x = [[T::ZERO; M]; NZ];
    let mut from = hi;
    for (j, &(k, i, lo)) in rows.iter().enumerate().take(M) {
        from = from.min(lo);
        for (xc, vc) in x[lo..hi].iter_mut().zip(&v[k][i][lo..hi]) {
            xc[j] = *vc;
        }
    }
    substitute::<T, NZ, M>(l, &mut x, from, hi, Order::SumFirst);
    for (j, &(k, i, lo)) in rows.iter().enumerate().take(M) {
        for (xc, vc) in x[lo..hi].iter().zip(&mut v[k][i][lo..hi]) {
            *vc = xc[j];
        }
    }
}

/// `v[k][i] = L^{-1} v[k][i]` on positions `lo(k)..hi` for the rows with `mask[k][i]`
/// (dot-product order, as a one-row forward substitution), [`BLOCK`] rows at a time in the
/// order `k`, `i` (rows of neighbouring `k` share a block: with `lo(k)` close for close `k`,
/// few zeros are carried).
pub(crate) fn solve_rows_blocked<T: Real, const NZ: usize, const R: usize, const K: usize>(
    l: &[[T; NZ]; NZ],
    v: &mut [[[T; NZ]; R]; K],
    mask: &[[bool; R]; K],
    lo: impl Fn(usize) -> usize,
    hi: usize,
) {
    let mut rows = [(0, 0, 0); BLOCK];
    let mut m = 0;
    for (k, mk) in mask.iter().enumerate() {
        for (i, _) in mk.iter().enumerate().filter(|(_, on)| **on) {
            rows[m] = (k, i, lo(k));
            m += 1;
            if m == BLOCK {
                solve_rows::<T, NZ, R, K, BLOCK>(l, v, &rows, hi);
                m = 0;
            }
        }
    }
    for part in rows[..m].chunks(1) {
        solve_rows::<T, NZ, R, K, 1>(l, v, part, hi);
    }
}

/// Columns `c0..c0 + M` of `L^{-1}` (rows `c0..n`) into `linv[c]` (entries below the diagonal
/// of `L^{-1}` only; the others are left as they are). Each column is solved in the order of
/// the row-by-row axpy recursion `T_r = (e_r - sum_m L[r, m] T_m) / L[r, r]`.
#[inline(always)]
fn inverse_columns<T: Real, const NZ: usize, const M: usize>(
    l: &[[T; NZ]; NZ],
    linv: &mut [[T; NZ]; NZ],
    c0: usize,
    n: usize,
) {
    let mut x = [[T::ZERO; M]; NZ];
    for j in 0..M {
        x[c0 + j][j] = T::ONE;
    }
    substitute::<T, NZ, M>(l, &mut x, c0, n, Order::Subtract);
    for j in 0..M {
        let c = c0 + j;
        for (dst, src) in linv[c][c..n].iter_mut().zip(&x[c..n]) {
            *dst = src[j];
        }
    }
}

/// `linv[c]` = column `c` of `L^{-1}` for `c < n` (rows `c..n`; the entries above the diagonal
/// are left as they are, zero from construction).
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

/// Rows `i0..i0 + M` of the Cholesky factor (see [`cholesky_blocked`]); false when a pivot is
/// not positive and finite.
#[inline(always)]
fn cholesky_rows<T: Real, const NZ: usize, const M: usize>(
    a: &mut [[T; NZ]; NZ],
    i0: usize,
) -> bool {
    let end = i0 + M;
    // x[c][j] = a[i0 + j][c] (entries right of the diagonal are gathered but never read).
    let mut x = [[T::ZERO; M]; NZ];
    for (c, xc) in x.iter_mut().enumerate().take(end) {
        for j in 0..M {
            xc[j] = a[i0 + j][c];
        }
    }
    // Columns left of the block: forward substitution with the finished rows of `L`.
    substitute::<T, NZ, M>(a, &mut x, 0, i0, Order::SumFirst);
    // The diagonal block, one row of `L` (block row t) after the other.
    for t in 0..M {
        let r = i0 + t;
        let (done, rest) = x.split_at_mut(r);
        let xr = &mut rest[0];
        let mut s = [T::ZERO; M];
        for xq in done.iter() {
            for j in t..M {
                s[j] += xq[j] * xq[t];
            }
        }
        let p = xr[t] - s[t];
        if p <= T::ZERO || !p.is_finite() {
            return false;
        }
        let d = T::ONE / p.sqrt();
        xr[t] = d;
        for j in t + 1..M {
            xr[j] = (xr[j] - s[j]) * d;
        }
    }
    for j in 0..M {
        for (dst, src) in a[i0 + j][..=i0 + j].iter_mut().zip(&x) {
            *dst = src[j];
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
