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

/// Independent partial sums of [`all_finite`] and [`sums_finite`]: one chain of dependent
/// additions makes them latency-bound; four let the host's compiler use two-lane vector
/// products and sums (`check_data`'s 1 200 entries per RTI step: about 0.6 against 2 us in a
/// micro-benchmark, 149 -> 93 M instructions in the acrobot's bench run). The Cortex-M4F has
/// neither vectors nor a latency to hide: one chain there, whose instruction counts the
/// firmware's deadlines are tuned on.
#[cfg(not(target_arch = "arm"))]
const FINITE_LANES: usize = 4;
#[cfg(target_arch = "arm")]
const FINITE_LANES: usize = 1;

/// True when every entry is finite. (`x * 0` is zero for a finite `x` and NaN otherwise: a
/// product and a sum per entry and one test at the end, instead of a test and a branch each;
/// `FINITE_LANES` partial sums.)
/// Out of line, like `sums_finite` and `add_to`: one loop for every length, where an
/// inlined copy is unrolled at each of its callers (kilobytes of flash on the Cortex-M4).
#[inline(never)]
pub fn all_finite<T: Real>(a: &[T]) -> bool {
    let mut acc = [T::ZERO; FINITE_LANES];
    let chunks = a.chunks_exact(FINITE_LANES);
    for x in chunks.remainder() {
        acc[0] += *x * T::ZERO;
    }
    for c in chunks {
        for (s, x) in acc.iter_mut().zip(c) {
            *s += *x * T::ZERO;
        }
    }
    acc.iter().fold(T::ZERO, |s, a| s + *a) == T::ZERO
}

/// True when every sum `a[i] + b[i]` is finite (without storing them; see [`all_finite`]).
#[inline(never)]
pub(crate) fn sums_finite<T: Real>(a: &[T], b: &[T]) -> bool {
    let n = a.len().min(b.len());
    let (a, b) = (a.get(..n).unwrap_or(&[]), b.get(..n).unwrap_or(&[]));
    let mut acc = [T::ZERO; FINITE_LANES];
    let (ca, cb) = (a.chunks_exact(FINITE_LANES), b.chunks_exact(FINITE_LANES));
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        acc[0] += (*x + *y) * T::ZERO;
    }
    for (ca, cb) in ca.zip(cb) {
        for ((s, x), y) in acc.iter_mut().zip(ca).zip(cb) {
            *s += (*x + *y) * T::ZERO;
        }
    }
    acc.iter().fold(T::ZERO, |s, a| s + *a) == T::ZERO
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Every length around the lanes, one non-finite value at every position (and none): the
    /// partial sums see each entry.
    #[test]
    fn finiteness_checks_see_every_entry() {
        const LENGTHS: usize = 3 * FINITE_LANES + 2;
        for n in 0..=LENGTHS {
            // Finite extremes: the products are zeros of either sign.
            let finite: Vec<f64> = (0..n)
                .map(|i| [f64::MAX, -0.0, -f64::MAX, 1e-300][i % 4])
                .collect();
            assert!(all_finite(&finite), "{n}");
            let zeros = vec![0.0; n];
            assert!(sums_finite(&finite, &zeros), "{n}");
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                for i in 0..n {
                    let mut a = finite.clone();
                    a[i] = bad;
                    assert!(!all_finite(&a), "{n} {i} {bad}");
                    assert!(!sums_finite(&a, &zeros), "{n} {i} {bad}");
                    assert!(!sums_finite(&zeros, &a), "{n} {i} {bad}");
                    assert!(!all_finite(
                        &a.iter().map(|&x| x as f32).collect::<Vec<_>>()
                    ));
                }
            }
            // A sum that overflows is not finite.
            if n > 0 {
                let mut big = zeros.clone();
                big[n - 1] = f64::MAX;
                assert!(all_finite(&big) && !sums_finite(&big, &big), "{n}");
            }
        }
    }
}
