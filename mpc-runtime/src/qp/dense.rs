//! Small dense kernels on slices with runtime sizes (no allocation, no panics on valid sizes).

use crate::real::Real;

/// Dot product of two equally long slices.
#[inline(always)]
pub fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    let mut s = T::ZERO;
    for (x, y) in a.iter().zip(b.iter()) {
        s += *x * *y;
    }
    s
}

/// `y += alpha * x`.
#[inline(always)]
pub fn axpy<T: Real>(alpha: T, x: &[T], y: &mut [T]) {
    for (yi, xi) in y.iter_mut().zip(x.iter()) {
        *yi += alpha * *xi;
    }
}

/// True when every entry is finite. (`x * 0` is zero for a finite `x` and NaN otherwise: a
/// product and a sum per entry and one test at the end, instead of a test and a branch each.)
/// Out of line, like [`sums_finite`] and [`add_to`]: one rolled loop for every length, where an
/// inlined copy is unrolled at each of its callers (kilobytes of flash on the Cortex-M4).
#[inline(never)]
pub fn all_finite<T: Real>(a: &[T]) -> bool {
    let mut acc = T::ZERO;
    for x in a {
        acc += *x * T::ZERO;
    }
    acc == T::ZERO
}

/// True when every sum `a[i] + b[i]` is finite (without storing them; see [`all_finite`]).
#[inline(never)]
pub(crate) fn sums_finite<T: Real>(a: &[T], b: &[T]) -> bool {
    let mut acc = T::ZERO;
    for (x, y) in a.iter().zip(b) {
        acc += (*x + *y) * T::ZERO;
    }
    acc == T::ZERO
}

/// `a += b` (see [`all_finite`] for why out of line).
#[inline(never)]
pub(crate) fn add_to<T: Real>(a: &mut [T], b: &[T]) {
    for (x, y) in a.iter_mut().zip(b) {
        *x += *y;
    }
}

/// True when no entry is NaN (infinite entries are allowed: absent bounds).
pub fn no_nan<T: Real>(a: &[T]) -> bool {
    // NaN is the only value not comparable with itself.
    a.iter().fold(true, |ok, x| ok & x.partial_cmp(x).is_some())
}

/// In-place lower Cholesky factor of the leading `n x n` block of a row-major matrix with row
/// stride `ld` (only the lower triangle is read and written). The diagonal holds the
/// *reciprocals* `1 / L_ii` on return (solves then multiply instead of divide). Returns false
/// when the matrix is not numerically positive definite.
pub fn cholesky<T: Real>(a: &mut [T], n: usize, ld: usize) -> bool {
    for i in 0..n {
        for j in 0..=i {
            let s = a[i * ld + j] - dot(&a[i * ld..i * ld + j], &a[j * ld..j * ld + j]);
            if i == j {
                if s <= T::ZERO || !s.is_finite() {
                    return false;
                }
                a[i * ld + i] = T::ONE / s.sqrt();
            } else {
                a[i * ld + j] = s * a[j * ld + j];
            }
        }
    }
    true
}

/// Solves `L x = b` in place (`L` from [`cholesky`]: reciprocal diagonal; row-major, stride `ld`).
pub fn forward_solve<T: Real>(l: &[T], n: usize, ld: usize, x: &mut [T]) {
    for i in 0..n {
        let row = &l[i * ld..i * ld + i];
        let s = x[i] - dot(row, &x[..i]);
        x[i] = s * l[i * ld + i];
    }
}

/// Solves `L' x = b` in place (`L` from [`cholesky`]: reciprocal diagonal).
pub fn backward_solve_transposed<T: Real>(l: &[T], n: usize, ld: usize, x: &mut [T]) {
    for i in (0..n).rev() {
        let xi = x[i] * l[i * ld + i];
        x[i] = xi;
        for k in 0..i {
            x[k] -= l[i * ld + k] * xi;
        }
    }
}
