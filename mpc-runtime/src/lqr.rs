//! The infinite-horizon discrete LQR: the cost-to-go `P` of `x+ = A x + B u` with stage cost
//! `1/2 x' Q x + 1/2 u' R u`, the solution of the discrete algebraic Riccati equation
//!
//! `P = Q + A' P A - A' P B (R + B' P B)^-1 B' P A`.
//!
//! A terminal cost `1/2 (x_N - x_ref)' P (x_N - x_ref)` with this `P`, from the linearisation
//! at the target, makes an MPC's finite horizon cost what the unconstrained infinite horizon
//! would cost near the target: the textbook way to make the closed loop stable there whatever
//! the horizon (Rawlings, Mayne and Diehl, *Model Predictive Control*, §2.5). Set it as
//! [`OcpDefinition::p_terminal`](crate::nlp::OcpDefinition::p_terminal).

use crate::nlp::OcpDefinition;
use crate::qp::dense::{backward_solve_transposed, cholesky, forward_solve};
use crate::{OcpModel, Real};

/// Riccati iterations [`terminal_weight`] allows: the recursion converges linearly at the rate
/// of the closed loop's slowest mode squared, a few hundred steps for a well-damped one.
pub const TERMINAL_MAX_ITER: u32 = 100_000;

/// Relative change per iteration at which [`terminal_weight`] stops, in units of the
/// precision of `T` (about `1e-13` in `f64` and `6e-5` in `f32`).
pub const TERMINAL_TOLERANCE_EPS: f64 = 512.0;

/// The LQR cost-to-go `P` at the target of `def`, for [`OcpDefinition::p_terminal`]: `model`
/// linearised at the terminal reference `x_ref_N` with the last stage's input reference, over
/// the last interval; the stage cost's Gauss-Newton Hessian there (the state term
/// `stage_cost` with weights `q`, scaled as the last stage) and `diag(r)`. So the terminal
/// cost is what holding the target with the unconstrained linear feedback would cost beyond
/// the horizon, with the stage cost of the horizon. A stage cost that is a model's term in
/// `(x, u)` ([`OcpModel::stage_term`]) is refused as `InvalidInput`. `def` is left untouched.
pub fn terminal_weight<M, T, const NX: usize, const NU: usize, const N: usize, const NC: usize>(
    model: &M,
    def: &OcpDefinition<T, NX, NU, N, NC>,
) -> Result<[[T; NX]; NX], RiccatiError>
where
    M: OcpModel<T, NX, NU>,
    T: Real,
{
    let last = N.checked_sub(1).ok_or(RiccatiError::InvalidInput)?;
    let x = &def.x_ref_n;
    let u = &def.u_ref[last];
    if model.stage_term(def.stage_cost, x, u, x, &def.q).is_some() {
        return Err(RiccatiError::InvalidInput);
    }
    let sens = model.discrete_sensitivity(x, u, def.interval[last]);
    let scale = def.scaling[last];
    let mut q = model.state_cost(def.stage_cost, x, x, &def.q).hess;
    for row in q.iter_mut() {
        for v in row.iter_mut() {
            *v *= scale;
        }
    }
    let mut r = [[T::ZERO; NU]; NU];
    for i in 0..NU {
        r[i][i] = scale * def.r[i];
    }
    let tolerance = T::EPSILON * T::lit(TERMINAL_TOLERANCE_EPS);
    discrete_riccati(&sens.a, &sens.b, &q, &r, tolerance, TERMINAL_MAX_ITER)
}

/// Why [`discrete_riccati`] found no solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RiccatiError {
    /// A number of `A`, `B`, `Q` or `R` is not finite, or `Q`, `R` are not symmetric.
    InvalidInput,
    /// `R + B' P B` lost positive definiteness, or the iterate stopped being finite.
    NotPositiveDefinite,
    /// No convergence within the iterations (for example `(A, B)` not stabilisable).
    NoConvergence,
}

/// The stabilising solution `P` of the discrete algebraic Riccati equation, by the Riccati
/// iteration from `P = Q` (the finite-horizon cost-to-go, which grows to the infinite-horizon
/// one), until the largest change of an entry is at most `tolerance` times the largest entry
/// of `P`, within `max_iter` iterations. `R` must be positive definite. No allocation.
pub fn discrete_riccati<T: Real, const NX: usize, const NU: usize>(
    a: &[[T; NX]; NX],
    b: &[[T; NU]; NX],
    q: &[[T; NX]; NX],
    r: &[[T; NU]; NU],
    tolerance: T,
    max_iter: u32,
) -> Result<[[T; NX]; NX], RiccatiError> {
    let finite = |m: &[T]| m.iter().all(|v| v.is_finite());
    if !(finite(a.as_flattened())
        && finite(b.as_flattened())
        && finite(q.as_flattened())
        && finite(r.as_flattened())
        && is_symmetric(q)
        && is_symmetric(r))
    {
        return Err(RiccatiError::InvalidInput);
    }
    let mut p = *q;
    for _ in 0..max_iter {
        let next = riccati_step(a, b, q, r, &p).ok_or(RiccatiError::NotPositiveDefinite)?;
        let mut change = T::ZERO;
        let mut size = T::ZERO;
        for i in 0..NX {
            for j in 0..NX {
                change = change.max((next[i][j] - p[i][j]).abs());
                size = size.max(next[i][j].abs());
            }
        }
        p = next;
        if !(change.is_finite() && size.is_finite()) {
            return Err(RiccatiError::NotPositiveDefinite);
        }
        if change <= tolerance * size {
            return Ok(p);
        }
    }
    Err(RiccatiError::NoConvergence)
}

/// One step of the Riccati recursion, `Q + A' P A - A' P B (R + B' P B)^-1 B' P A`,
/// symmetrised; `None` when `R + B' P B` is not positive definite.
pub fn riccati_step<T: Real, const NX: usize, const NU: usize>(
    a: &[[T; NX]; NX],
    b: &[[T; NU]; NX],
    q: &[[T; NX]; NX],
    r: &[[T; NU]; NU],
    p: &[[T; NX]; NX],
) -> Option<[[T; NX]; NX]> {
    // P A and P B.
    let mut pa = [[T::ZERO; NX]; NX];
    let mut pb = [[T::ZERO; NU]; NX];
    for i in 0..NX {
        for k in 0..NX {
            for j in 0..NX {
                pa[i][j] += p[i][k] * a[k][j];
            }
            for j in 0..NU {
                pb[i][j] += p[i][k] * b[k][j];
            }
        }
    }
    // S = R + B' P B (factored) and G = B' P A.
    let mut s = [[T::ZERO; NU]; NU];
    let mut g = [[T::ZERO; NX]; NU];
    for i in 0..NU {
        for j in 0..NU {
            s[i][j] = r[i][j];
            for k in 0..NX {
                s[i][j] += b[k][i] * pb[k][j];
            }
        }
        for j in 0..NX {
            for k in 0..NX {
                g[i][j] += b[k][i] * pa[k][j];
            }
        }
    }
    let s = s.as_flattened_mut();
    if !cholesky(s, NU, NU) {
        return None;
    }
    // The gain K = S^-1 G, column by column.
    let mut gain = [[T::ZERO; NX]; NU];
    for j in 0..NX {
        let mut col = [T::ZERO; NU];
        for i in 0..NU {
            col[i] = g[i][j];
        }
        forward_solve(s, NU, NU, &mut col);
        backward_solve_transposed(s, NU, NU, &mut col);
        for i in 0..NU {
            gain[i][j] = col[i];
        }
    }
    let mut next = *q;
    for i in 0..NX {
        for j in 0..NX {
            for k in 0..NX {
                next[i][j] += a[k][i] * pa[k][j];
            }
            for k in 0..NU {
                next[i][j] -= g[k][i] * gain[k][j];
            }
        }
    }
    for i in 0..NX {
        for j in 0..i {
            let mean = T::lit(0.5) * (next[i][j] + next[j][i]);
            next[i][j] = mean;
            next[j][i] = mean;
        }
    }
    Some(next)
}

/// Whether `m` equals its transpose exactly.
pub fn is_symmetric<T: Real, const M: usize>(m: &[[T; M]; M]) -> bool {
    (0..M).all(|i| (0..i).all(|j| m[i][j] == m[j][i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The double integrator over 0.1 s.
    fn double_integrator() -> ([[f64; 2]; 2], [[f64; 1]; 2]) {
        let dt = 0.1;
        ([[1.0, dt], [0.0, 1.0]], [[0.5 * dt * dt], [dt]])
    }

    #[test]
    fn solves_the_riccati_equation_of_the_double_integrator() {
        let (a, b) = double_integrator();
        let q = [[1.0, 0.0], [0.0, 0.1]];
        let r = [[0.01]];
        let p = discrete_riccati(&a, &b, &q, &r, 1e-14, 100_000).unwrap();
        // The fixed point: one more step changes nothing.
        let again = riccati_step(&a, &b, &q, &r, &p).unwrap();
        for i in 0..2 {
            for j in 0..2 {
                assert!((again[i][j] - p[i][j]).abs() <= 1e-10 * p[0][0].abs());
            }
        }
        // Positive definite and stabilising: the closed loop A - B K has spectral radius < 1.
        assert!(p[0][0] > 0.0 && p[0][0] * p[1][1] - p[0][1] * p[1][0] > 0.0);
        let pb = [
            p[0][0] * b[0][0] + p[0][1] * b[1][0],
            p[1][0] * b[0][0] + p[1][1] * b[1][0],
        ];
        let s = r[0][0] + b[0][0] * pb[0] + b[1][0] * pb[1];
        let k = [
            (pb[0] * a[0][0] + pb[1] * a[1][0]) / s,
            (pb[0] * a[0][1] + pb[1] * a[1][1]) / s,
        ];
        let cl = [
            [a[0][0] - b[0][0] * k[0], a[0][1] - b[0][0] * k[1]],
            [a[1][0] - b[1][0] * k[0], a[1][1] - b[1][0] * k[1]],
        ];
        let (tr, det) = (
            cl[0][0] + cl[1][1],
            cl[0][0] * cl[1][1] - cl[0][1] * cl[1][0],
        );
        // A 2x2 matrix is Schur stable iff |det| < 1 and |tr| < 1 + det.
        assert!(det.abs() < 1.0 && tr.abs() < 1.0 + det, "tr {tr} det {det}");
    }

    #[test]
    fn the_scalar_equation_has_its_closed_form() {
        // x+ = a x + b u: P = q + a^2 P - a^2 b^2 P^2 / (r + b^2 P), a quadratic in P.
        let (a, b, q, r) = (1.2_f64, 0.5, 2.0, 0.3);
        let p = discrete_riccati(&[[a]], &[[b]], &[[q]], &[[r]], 1e-14, 10_000).unwrap()[0][0];
        // b^2 P^2 + (r (1 - a^2) - q b^2) P - q r = 0, the positive root.
        let (qa, qb, qc) = (b * b, r * (1.0 - a * a) - q * b * b, -q * r);
        let exact = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        assert!((p - exact).abs() < 1e-12 * exact, "{p} vs {exact}");
    }

    #[test]
    fn refuses_what_has_no_solution() {
        let (a, b) = double_integrator();
        let q = [[1.0, 0.0], [0.0, 0.1]];
        assert_eq!(
            discrete_riccati(&a, &b, &q, &[[f64::NAN]], 1e-12, 1000),
            Err(RiccatiError::InvalidInput)
        );
        assert_eq!(
            discrete_riccati(&a, &b, &[[1.0, 0.5], [0.0, 1.0]], &[[0.01]], 1e-12, 1000),
            Err(RiccatiError::InvalidInput)
        );
        assert_eq!(
            discrete_riccati(&a, &b, &q, &[[-1.0]], 1e-12, 1000),
            Err(RiccatiError::NotPositiveDefinite)
        );
        // An unstable mode the input cannot reach: the cost-to-go grows without bound.
        let unreachable = [[1.5, 0.0], [0.0, 1.0]];
        let b = [[0.0], [1.0]];
        assert_eq!(
            discrete_riccati(&unreachable, &b, &q, &[[0.01]], 1e-12, 100),
            Err(RiccatiError::NoConvergence)
        );
    }
}
