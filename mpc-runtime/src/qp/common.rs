//! Helpers shared by the QP solvers: data checks and the primal-dual expansion.

// Index loops mirror the matrix formulas.
#![allow(clippy::needless_range_loop)]

use super::dense::{all_finite, dot, no_nan};
use super::{OcpQp, OcpQpSolution, QpStatus};
use crate::real::Real;

/// Checks that all cost and dynamics data are finite and no bound is NaN
/// ([`QpStatus::NonFiniteData`]), and that no bound pair is empty ([`QpStatus::Infeasible`]).
pub(crate) fn check_data<
    T: Real,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize,
>(
    qp: &OcpQp<T, NX, NU, N, NC>,
) -> Result<(), QpStatus> {
    // (`all_finite`: a product and a sum per entry, one test per array: the data are valid in
    // every call that matters.)
    let finite = all_finite::<T>;
    let ok = finite(qp.a.as_flattened().as_flattened())
        && finite(qp.b.as_flattened().as_flattened())
        && finite(qp.c.as_flattened())
        && finite(qp.q_mat.as_flattened().as_flattened())
        && finite(qp.s_mat.as_flattened().as_flattened())
        && finite(qp.r_mat.as_flattened().as_flattened())
        && finite(qp.q_vec.as_flattened())
        && finite(qp.r_vec.as_flattened())
        && finite(qp.q_mat_n.as_flattened())
        && finite(&qp.q_vec_n)
        && qp.soft_linear.is_finite()
        && qp.soft_quadratic.is_finite()
        && finite(qp.c_mat.as_flattened().as_flattened())
        && finite(qp.d_mat.as_flattened().as_flattened());
    // The bound pairs in one pass each: a pair is usable when `lb <= ub` (false for a NaN),
    // `lb < inf` and `ub > -inf`; only when one is not are the bounds searched for a NaN
    // (the data's finding, reported first) to tell it from an empty pair. Node 0's state
    // bounds have no pair test (`x0` is fixed), only the NaN test.
    let from = 1.min(N);
    let ordered = all_usable(qp.lbu.as_flattened(), qp.ubu.as_flattened())
        & all_usable(qp.lbx[from..].as_flattened(), qp.ubx[from..].as_flattened())
        & all_usable(&qp.lbx_n, &qp.ubx_n)
        & all_usable(qp.lg.as_flattened(), qp.ug.as_flattened());
    let bounds_no_nan = || {
        no_nan(qp.lbu.as_flattened())
            && no_nan(qp.ubu.as_flattened())
            && no_nan(qp.lbx.as_flattened())
            && no_nan(qp.ubx.as_flattened())
            && no_nan(&qp.lbx_n)
            && no_nan(&qp.ubx_n)
            && no_nan(qp.lg.as_flattened())
            && no_nan(qp.ug.as_flattened())
    };
    let node0_no_nan =
        no_nan(qp.lbx[..from].as_flattened()) && no_nan(qp.ubx[..from].as_flattened());
    if !ok || !node0_no_nan || (!ordered && !bounds_no_nan()) {
        return Err(QpStatus::NonFiniteData);
    }
    if !ordered {
        return Err(QpStatus::Infeasible);
    }
    Ok(())
}

/// True when every bound pair is usable: `lb <= ub` (false if either is NaN), `lb` not `+inf`
/// and `ub` not `-inf`. Without short-circuiting; out of line (one loop for every length).
#[inline(never)]
fn all_usable<T: Real>(lb: &[T], ub: &[T]) -> bool {
    lb.iter().zip(ub).fold(true, |ok, (l, u)| {
        ok & (*l <= *u) & (*l != T::INFINITY) & (*u != -T::INFINITY)
    })
}

/// State bounds `(lb, ub)` of node `j` (`1..=N`).
#[inline(always)]
pub(crate) fn node_bounds<
    T: Real,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize,
>(
    qp: &OcpQp<T, NX, NU, N, NC>,
    j: usize,
) -> (&[T; NX], &[T; NX]) {
    if j < N {
        (&qp.lbx[j], &qp.ubx[j])
    } else {
        (&qp.lbx_n, &qp.ubx_n)
    }
}

/// The states `xs[k] = x_k` (`x_0 = x0`) and `x_n = x_N` of the inputs `u` by forward
/// simulation of the QP's dynamics.
#[inline(always)]
pub(crate) fn simulate<
    T: Real,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize,
>(
    qp: &OcpQp<T, NX, NU, N, NC>,
    x0: &[T; NX],
    u: &[[T; NU]; N],
    xs: &mut [[T; NX]; N],
    x_n: &mut [T; NX],
) {
    let mut x = *x0;
    for k in 0..N {
        xs[k] = x;
        let mut nx = qp.c[k];
        for (i, ni) in nx.iter_mut().enumerate() {
            *ni += dot(&qp.a[k][i], &x) + dot(&qp.b[k][i], &u[k]);
        }
        x = nx;
    }
    *x_n = x;
}

/// Given `sol.u`, `x0` and the bound multipliers in `sol`, fills the states by forward
/// simulation and the dynamics multipliers by [`expand_pi`].
pub(crate) fn expand_states_and_pi<
    T: Real,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize,
>(
    qp: &OcpQp<T, NX, NU, N, NC>,
    x0: &[T; NX],
    sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
) {
    simulate(qp, x0, &sol.u, &mut sol.x, &mut sol.x_n);
    expand_pi(qp, sol);
}

/// Given the primal trajectory and the bound multipliers in `sol`, fills the dynamics
/// multipliers by the backward sweep of the stationarity conditions in the states
/// (`pi_{k-1} = Q_k x_k + S_k' u_k + q_k + A_k' pi_k + lam_x_k + C_k' lam_g_k`).
pub(crate) fn expand_pi<
    T: Real,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize,
>(
    qp: &OcpQp<T, NX, NU, N, NC>,
    sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
) {
    let z = T::ZERO;
    if N == 0 {
        return;
    }
    let mut pi = [z; NX];
    for (i, pii) in pi.iter_mut().enumerate() {
        *pii = dot(&qp.q_mat_n[i], &sol.x_n) + qp.q_vec_n[i] + sol.lam_x_n[i];
    }
    sol.pi[N - 1] = pi;
    for k in (1..N).rev() {
        let mut np = [z; NX];
        for (i, npi) in np.iter_mut().enumerate() {
            let mut s = dot(&qp.q_mat[k][i], &sol.x[k]) + qp.q_vec[k][i] + sol.lam_x[k][i];
            for r in 0..NU {
                s += qp.s_mat[k][r][i] * sol.u[k][r];
            }
            for m in 0..NX {
                s += qp.a[k][m][i] * pi[m];
            }
            for r in 0..NC {
                s += qp.c_mat[k][r][i] * sol.lam_g[k][r];
            }
            *npi = s;
        }
        pi = np;
        sol.pi[k - 1] = pi;
    }
}

/// The product `A B` of two `NX x NX` matrices.
#[inline(always)]
pub(crate) fn mat_mul<T: Real, const NX: usize>(
    a: &[[T; NX]; NX],
    b: &[[T; NX]; NX],
) -> [[T; NX]; NX] {
    let mut c = [[T::ZERO; NX]; NX];
    for i in 0..NX {
        for j in 0..NX {
            let mut s = T::ZERO;
            for l in 0..NX {
                s += a[i][l] * b[l][j];
            }
            c[i][j] = s;
        }
    }
    c
}
