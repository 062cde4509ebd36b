//! The structured optimal-control QP (the problem acados hands HPIPM) and its solvers.
//!
//! Stage `k = 0..N-1` has state `x_k` (`NX`) and input `u_k` (`NU`); the terminal state is `x_N`.
//!
//! ```text
//! min  sum_k 1/2 x_k' Q_k x_k + u_k' S_k x_k + 1/2 u_k' R_k u_k + q_k' x_k + r_k' u_k
//!      + 1/2 x_N' Q_N x_N + q_N' x_N  + slack penalties
//! s.t. x_{k+1} = A_k x_k + B_k u_k + c_k,   x_0 = x0 (fixed),
//!      lbu_k <= u_k <= ubu_k,   lbx_k <= x_k <= ubx_k (k >= 1),   lbx_N <= x_N <= ubx_N
//!      lg_k <= C_k x_k + D_k u_k <= ug_k   (k = 0..N-1, `NC` general rows per stage)
//! ```
//!
//! An infinite bound is absent. State bounds and general rows marked soft get a slack `s >= 0`
//! on each side with the penalty `soft_linear * s + 1/2 soft_quadratic * s^2`. The number of
//! general rows `NC` is a const parameter that defaults to `0`: a problem without them stores and
//! computes nothing for them.
//!
//! Solvers: [`CondensingActiveSet`] (full condensing and a warm-started dual active set: the fast
//! path for small `N * NU`), [`RiccatiIpm`] (partial condensing and a Riccati interior point, for
//! long horizons or many inputs) and, with the `clarabel` feature on the host, `ClarabelOcpQp`
//! (the test oracle).
//!
//! Multipliers follow one sign convention: `pi_k` belongs to the dynamics row
//! `A_k x_k + B_k u_k + c_k - x_{k+1} = 0`, and a bound multiplier is signed,
//! `lam = lam_upper - lam_lower`, so that stationarity reads `grad cost + ... + lam = 0`.

use crate::real::Real;

/// Outcome of a QP solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpStatus {
    /// Solved to the requested tolerance.
    Solved,
    /// Stopped at the iteration limit; the iterate is the best available.
    MaxIterations,
    /// The constraints admit no point (detected primal infeasibility).
    Infeasible,
    /// A factorisation failed or the iterates diverged.
    NumericalFailure,
    /// The data contained NaN or an infinite value where a finite one is required.
    NonFiniteData,
    /// The problem has more soft rows than the solver has slack variables for: it needs
    /// `N * NU + qp.soft_rows()` dense variables ([`OcpQp::soft_rows`], [`dense_variables`]).
    /// (A unit variant: a payload would widen every status the solvers pass around.)
    SlackCapacity,
    /// Stopped by the caller's deadline ([`OcpQpSolver::feedback_until`]) before converging.
    /// The iterate is no solution (a dual method's iterate violates rows) and must not be
    /// applied; the working set reached is kept, so that the next solve goes on from it.
    Timeout,
}

/// The number of dense variables of [`CondensingActiveSet`] (its `NZ`) for a problem with `N`
/// stages, `NU` inputs, `soft_states` soft state bounds per node and `soft_rows` soft general
/// rows per stage: one slack per soft row and node (`N` nodes each), `N * NU` inputs.
///
/// ```
/// use mpc_runtime::qp::{dense_variables, CondensingActiveSet};
/// const NZ: usize = dense_variables(20, 2, 0, 1);
/// let qp = CondensingActiveSet::<f64, 3, 2, 20, NZ, 1>::default();
/// assert_eq!(NZ, 60);
/// # let _ = qp;
/// ```
pub const fn dense_variables(n: usize, nu: usize, soft_states: usize, soft_rows: usize) -> usize {
    n * (nu + soft_states + soft_rows)
}

/// The structured OCP-QP, stored stage by stage with compile-time dimensions (`NC` general
/// rows per stage, none by default).
#[derive(Clone, Debug)]
pub struct OcpQp<T, const NX: usize, const NU: usize, const N: usize, const NC: usize = 0> {
    /// Dynamics matrices `A_k`.
    pub a: [[[T; NX]; NX]; N],
    /// Dynamics matrices `B_k`.
    pub b: [[[T; NU]; NX]; N],
    /// Dynamics offsets `c_k`.
    pub c: [[T; NX]; N],
    /// Stage state Hessians `Q_k`.
    pub q_mat: [[[T; NX]; NX]; N],
    /// Stage cross terms `S_k` (`NU x NX`).
    pub s_mat: [[[T; NX]; NU]; N],
    /// Stage input Hessians `R_k`.
    pub r_mat: [[[T; NU]; NU]; N],
    /// Stage state gradients `q_k`.
    pub q_vec: [[T; NX]; N],
    /// Stage input gradients `r_k`.
    pub r_vec: [[T; NU]; N],
    /// Terminal Hessian `Q_N`.
    pub q_mat_n: [[T; NX]; NX],
    /// Terminal gradient `q_N`.
    pub q_vec_n: [T; NX],
    /// Input lower bounds.
    pub lbu: [[T; NU]; N],
    /// Input upper bounds.
    pub ubu: [[T; NU]; N],
    /// State lower bounds of stages `1..N-1` (entry 0 is ignored: `x_0` is fixed).
    pub lbx: [[T; NX]; N],
    /// State upper bounds of stages `1..N-1` (entry 0 is ignored).
    pub ubx: [[T; NX]; N],
    /// Terminal state lower bounds.
    pub lbx_n: [T; NX],
    /// Terminal state upper bounds.
    pub ubx_n: [T; NX],
    /// Which state bounds are soft (per state, at every node).
    pub soft: [bool; NX],
    /// Linear slack penalty (L1) of the soft bounds.
    pub soft_linear: T,
    /// Quadratic slack penalty (L2) of the soft bounds.
    pub soft_quadratic: T,
    /// The fixed initial state.
    pub x0: [T; NX],
    /// State matrices `C_k` of the general rows (`NC x NX`).
    pub c_mat: [[[T; NX]; NC]; N],
    /// Input matrices `D_k` of the general rows (`NC x NU`).
    pub d_mat: [[[T; NU]; NC]; N],
    /// Lower bounds `lg_k` of the general rows.
    pub lg: [[T; NC]; N],
    /// Upper bounds `ug_k` of the general rows.
    pub ug: [[T; NC]; N],
    /// Which general rows are soft (per row, at every stage; same penalty as the soft bounds).
    pub soft_g: [bool; NC],
}

impl<T: Real, const NX: usize, const NU: usize, const N: usize, const NC: usize>
    OcpQp<T, NX, NU, N, NC>
{
    /// A QP with zero data and no bounds.
    pub fn new() -> Self {
        let z = T::ZERO;
        let inf = T::INFINITY;
        Self {
            a: [[[z; NX]; NX]; N],
            b: [[[z; NU]; NX]; N],
            c: [[z; NX]; N],
            q_mat: [[[z; NX]; NX]; N],
            s_mat: [[[z; NX]; NU]; N],
            r_mat: [[[z; NU]; NU]; N],
            q_vec: [[z; NX]; N],
            r_vec: [[z; NU]; N],
            q_mat_n: [[z; NX]; NX],
            q_vec_n: [z; NX],
            lbu: [[-inf; NU]; N],
            ubu: [[inf; NU]; N],
            lbx: [[-inf; NX]; N],
            ubx: [[inf; NX]; N],
            lbx_n: [-inf; NX],
            ubx_n: [inf; NX],
            soft: [false; NX],
            soft_linear: z,
            soft_quadratic: z,
            x0: [z; NX],
            c_mat: [[[z; NX]; NC]; N],
            d_mat: [[[z; NU]; NC]; N],
            lg: [[-inf; NC]; N],
            ug: [[inf; NC]; N],
            soft_g: [false; NC],
        }
    }

    /// The number of soft rows with a finite side (state bounds on nodes `1..=N`, general rows
    /// on stages `0..N`): the slacks [`CondensingActiveSet`] needs.
    pub fn soft_rows(&self) -> usize {
        let mut n = 0;
        for j in 1..=N {
            let (lb, ub) = common::node_bounds(self, j);
            for i in 0..NX {
                n += usize::from(self.soft[i] && (lb[i].is_finite() || ub[i].is_finite()));
            }
        }
        for k in 0..N {
            for r in 0..NC {
                let finite = self.lg[k][r].is_finite() || self.ug[k][r].is_finite();
                n += usize::from(self.soft_g[r] && finite);
            }
        }
        n
    }
}

impl<T: Real, const NX: usize, const NU: usize, const N: usize, const NC: usize> Default
    for OcpQp<T, NX, NU, N, NC>
{
    fn default() -> Self {
        Self::new()
    }
}

/// A primal-dual solution of an [`OcpQp`] (`Copy`: one block copy, not a field-by-field clone
/// through temporaries).
#[derive(Clone, Copy, Debug)]
pub struct OcpQpSolution<T, const NX: usize, const NU: usize, const N: usize, const NC: usize = 0> {
    /// States `x_0..x_{N-1}`.
    pub x: [[T; NX]; N],
    /// Terminal state `x_N`.
    pub x_n: [T; NX],
    /// Inputs `u_0..u_{N-1}`.
    pub u: [[T; NU]; N],
    /// Dynamics multipliers `pi_k` (of `A_k x_k + B_k u_k + c_k - x_{k+1} = 0`).
    pub pi: [[T; NX]; N],
    /// Signed input-bound multipliers.
    pub lam_u: [[T; NU]; N],
    /// Signed state-bound multipliers of stages `1..N-1` (entry 0 unused).
    pub lam_x: [[T; NX]; N],
    /// Signed terminal state-bound multipliers.
    pub lam_x_n: [T; NX],
    /// Signed multipliers of the general rows.
    pub lam_g: [[T; NC]; N],
    /// Iterations the solver took.
    pub iterations: u32,
}

impl<T: Real, const NX: usize, const NU: usize, const N: usize, const NC: usize>
    OcpQpSolution<T, NX, NU, N, NC>
{
    /// An all-zero solution.
    pub fn new() -> Self {
        let z = T::ZERO;
        Self {
            x: [[z; NX]; N],
            x_n: [z; NX],
            u: [[z; NU]; N],
            pi: [[z; NX]; N],
            lam_u: [[z; NU]; N],
            lam_x: [[z; NX]; N],
            lam_x_n: [z; NX],
            lam_g: [[z; NC]; N],
            iterations: 0,
        }
    }

    /// Fills the dynamics multipliers `pi` of this solution of `qp` from its primal trajectory
    /// and bound multipliers (the backward sweep of the stationarity conditions in the states):
    /// what [`OcpQpSolver::feedback_primal_until`] may leave undone.
    pub fn fill_pi(&mut self, qp: &OcpQp<T, NX, NU, N, NC>) {
        common::expand_pi(qp, self);
    }
}

impl<T: Real, const NX: usize, const NU: usize, const N: usize, const NC: usize> Default
    for OcpQpSolution<T, NX, NU, N, NC>
{
    fn default() -> Self {
        Self::new()
    }
}

/// How an interior-point solver trades speed for robustness (HPIPM's modes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum IpmMode {
    /// Fewest operations per iteration; fine on well-conditioned problems.
    Speed,
    /// Careful step and regularisation choices (what the seed used, `ROBUST`).
    #[default]
    Robust,
}

/// Settings shared by the QP solvers.
#[derive(Clone, Copy, Debug)]
pub struct QpSettings<T> {
    /// Tolerance on the KKT residuals (the seed's `qp_solver_tolerance`).
    pub tolerance: T,
    /// Iteration limit.
    pub max_iterations: u32,
    /// Interior-point mode (ignored by the active-set solver).
    pub mode: IpmMode,
}

impl<T: Real> Default for QpSettings<T> {
    fn default() -> Self {
        Self {
            tolerance: T::lit(1e-8),
            max_iterations: 100,
            mode: IpmMode::Robust,
        }
    }
}

/// A solver of [`OcpQp`]s, split in the SQP-RTI way: [`prepare`](Self::prepare) does all that does
/// not depend on the initial state, [`feedback`](Self::feedback) the rest.
pub trait OcpQpSolver<
    T: Real,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize = 0,
>
{
    /// Factorises and condenses everything of `qp` that does not depend on `qp.x0`. Data that
    /// are not finite (a NaN bound included) are refused with [`QpStatus::NonFiniteData`]
    /// before anything else (the RTI preparation relies on it).
    fn prepare(&mut self, qp: &OcpQp<T, NX, NU, N, NC>) -> Result<(), QpStatus>;
    /// Solves the prepared `qp` (the same data as given to `prepare`) for initial state `x0`.
    /// `sol` may hold a warm start on entry.
    fn feedback(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
    ) -> QpStatus;
    /// [`feedback`](Self::feedback) that asks `more` before each iteration and stops with
    /// [`QpStatus::Timeout`] when it answers false (a deadline: see
    /// [`Deadline::nested`](crate::nlp::Deadline::nested)). The default ignores `more`: for
    /// solvers whose iterations are few and bounded (the interior point's).
    fn feedback_until(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
        more: &mut dyn FnMut() -> bool,
    ) -> QpStatus {
        let _ = more;
        self.feedback(qp, x0, sol)
    }
    /// [`feedback_until`](Self::feedback_until) for a caller that needs the primal solution at
    /// once and the dynamics multipliers only later: a solver may leave `sol.pi` unset and
    /// returns `true` with the status when it did; the caller then fills it with
    /// [`OcpQpSolution::fill_pi`] from the same `qp` when it needs it. The default solves in
    /// full (`false`).
    fn feedback_primal_until(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
        more: &mut dyn FnMut() -> bool,
    ) -> (QpStatus, bool) {
        (self.feedback_until(qp, x0, sol, more), false)
    }
    /// Forgets warm-start information, so that the next solve behaves as a new solver's.
    fn reset(&mut self) {}
    /// `prepare` then `feedback` with `qp.x0`; a non-finite `qp.x0` is reported as
    /// [`QpStatus::NonFiniteData`] before any other finding about the data.
    fn solve(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
    ) -> QpStatus {
        self.solve_until(qp, sol, &mut || true)
    }
    /// [`solve`](Self::solve) with the feedback of [`feedback_until`](Self::feedback_until).
    fn solve_until(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
        more: &mut dyn FnMut() -> bool,
    ) -> QpStatus {
        if !qp.x0.iter().all(|x| x.is_finite()) {
            sol.iterations = 0;
            return QpStatus::NonFiniteData;
        }
        match self.prepare(qp) {
            Ok(()) => self.feedback_until(qp, &qp.x0, sol, more),
            Err(status) => status,
        }
    }
}

mod blocked;
#[cfg(feature = "clarabel")]
pub mod clarabel_backend;
mod common;
pub mod condensing;
pub mod dense;
pub mod ipm;

#[cfg(feature = "clarabel")]
pub use clarabel_backend::ClarabelOcpQp;
pub use condensing::CondensingActiveSet;
pub use ipm::RiccatiIpm;
