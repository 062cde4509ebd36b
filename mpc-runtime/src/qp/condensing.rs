//! Full condensing and a warm-started dual active-set solver (the fast path for small `N * NU`).
//!
//! # Condensing
//!
//! The states are eliminated: `x_k = Phi_k x0 + Gamma_k v + phi_k` with `v = (u_0, .., u_{N-1})`.
//! [`OcpQpSolver::prepare`] builds the prediction matrices by the forward recursion
//! `Gamma_{k+1} = A_k Gamma_k + B_k E_k` (one pass over the columns per stage), then the dense
//! Hessian `H` block row by block row from one backward cost-to-go recursion
//! `W_k = Q_k + A_k' W_{k+1} A_k` (`H[k, j] = B_k' W_{k+1} Gamma_{k+1}[:, j] + S_k Gamma_k[:, j]`,
//! `O(N^2 NU^2 NX + N NX^3)` after the `O(N^2 NU NX^2)` forward pass), its Cholesky factor `L`, the
//! gradient `g(x0) = g0 + G x0` pre-multiplied by `L^{-1}`, and the state-bound rows
//! `Gamma_k[i, :]`, each pre-multiplied by `L^{-1}` only when it first enters a working set
//! (violations are judged on the primal trajectory, so most rows never need it).
//! [`OcpQpSolver::feedback`] only forms `f = L^{-1} g(x0)` (a matrix-vector product), iterates,
//! and expands the primal-dual solution (see [The feedback](#the-feedback)).
//!
//! A general row `lg <= C_k x_k + D_k u_k <= ug` condenses like a state-bound row: its dense row
//! is `C_k Gamma_k + D_k E_k` (pre-multiplied by `L^{-1}`, nonzero on the inputs `u_0..u_k`) and
//! its offset `C_k (Phi_k x0 + phi_k)`.
//!
//! # Soft bounds
//!
//! Each soft row (a state bound `(k, i)` or a general row `(k, r)`) with a finite side gets one
//! slack `s >= 0` shared by both sides, `lb - s <= x_ki <= ub + s`, with the cost
//! `soft_linear * s + soft_quadratic / 2 * s^2` (equal to the two-slack formulation of [`OcpQp`]
//! whenever `lb <= ub`). The slacks are extra dense variables: `NZ` is the number of dense
//! variables, `N * NU` inputs and `NZ - N * NU` slacks, computed from the problem by
//! [`dense_variables`](super::dense_variables) and checked `NZ >= N * NU` at compile time. A
//! problem with more soft rows than fit is refused by `prepare` with
//! [`QpStatus::SlackCapacity`] (it needs `N * NU + qp.soft_rows()`), one with a negative
//! `soft_linear`
//! with [`QpStatus::NumericalFailure`]. The method needs a strictly convex slack cost; a zero
//! `soft_quadratic` is replaced by [`MIN_SLACK_CURVATURE`].
//!
//! The slacks' non-negativity rows are kept out of the working set. Minimising over the slack,
//! a soft row is an exact L1 + L2 penalty on the violation, and its multiplier `lam` (for the
//! row's violated side) decides its *mode*: while `0 <= lam <= soft_linear` the slack is zero
//! and the row is a hard row (`hard` mode: the slack's non-negativity row is implicitly active
//! with multiplier `soft_linear - lam`); above, the slack is `(lam - soft_linear) /
//! soft_quadratic > 0` and the row carries its slack coordinate (`elastic` mode: the Gram
//! diagonal grows by `1 / soft_quadratic`, the bound moves by `soft_linear / soft_quadratic`).
//! The dual steps treat a hard soft row's multiplier reaching `soft_linear` like one reaching
//! zero (a ratio test: the implicit non-negativity row leaves), turning the row elastic; at the
//! switch both modes give the same point. An elastic row whose multiplier falls below
//! `soft_linear` has a negative slack, a violated row like any other: its non-negativity row
//! enters and is merged at once into its row, which turns hard again. This is Goldfarb-Idnani on
//! the two-slack problem, step for step, with the non-negativity rows held implicitly. A working
//! set of soft rows is then as small as one of hard rows, and the feedback costs about the same
//! with soft bounds as with hard ones.
//!
//! # The active-set method
//!
//! Goldfarb-Idnani's dual method on the least-distance form: with `H = L L'` and
//! `y = L' v + L^{-1} g` the QP is `min 1/2 |y|^2` subject to rows `m' y <= b`. A dual method is
//! the right choice here because (1) the unconstrained minimiser (`y = 0`) is the natural dual
//! feasible start, so a cold start needs no phase 1; (2) it works directly with the factor `L` that
//! `prepare` already computed, so `feedback` does no factorisation of `H`; (3) the work per
//! iteration depends on the small working set (a Cholesky factor of its Gram matrix, updated by a
//! row append or a partial refactorisation), like DAQP; (4) primal infeasibility is detected
//! exactly when a violated row is linearly dependent on the working set with no multiplier to
//! decrease. The working set of the last solve is kept and, with [`CondensingActiveSet::warm_start`],
//! re-entered at the next solve (dropping rows with negative multipliers until the start is dual
//! feasible), which in SQP-RTI typically leaves zero or one iteration.
//!
//! # The feedback
//!
//! Only what depends on `x0` is left to it:
//!
//! - The stored working set is re-entered at the end of [`OcpQpSolver::prepare`]: the Gram
//!   matrix of its rows and its Cholesky factor do not depend on `x0`. The feedback solves for
//!   its multipliers and drops rows (turns hard soft rows elastic) until they are dual feasible,
//!   rarely more than the one solve in RTI. The factor stays valid until the next `prepare`, so
//!   feedbacks for several `x0` on one preparation warm start from each other.
//! - Violations are judged on the primal trajectory: a row's `y`-space violation `m' y - b`
//!   equals its primal violation (`x_ki - ubx_ki`, `lbu_kc - u_kc`, `C_k x_k + D_k u_k - ug`, in
//!   hard mode) at `v = L^{-T} (y - f)`, the states by forward simulation from `x0`: one
//!   triangular solve and one simulation (about `(N NU)^2 / 2 + N NX (NX + NU)` multiply-adds)
//!   instead of a dot product of `y` with every row (`N NX` state rows of up to `N NU` entries).
//!   The `y`-space bounds `b(x0)` are formed only for the rows in or entering the working set;
//!   the slacks' non-negativity of elastic rows is checked on `y`. A step length from the
//!   `y`-space violation is never negative (the two differ by rounding).
//! - The expansion takes the last check's trajectory (when the warm start solved the problem;
//!   after dual steps the multipliers and `y` are solved afresh from the working set first). The
//!   backward sweep for the dynamics multipliers `pi` is left to a caller that asks for it
//!   ([`OcpQpSolver::feedback_primal_until`]: the RTI feedback, whose next preparation fills
//!   it); the primal trajectory is computed into the solution's arrays (the expansion copies
//!   nothing), so after a [`QpStatus::Timeout`] `sol.u`, `sol.x` hold the last check's dual
//!   iterate (no answer) and nothing else is expanded.
//!
//! On the Cortex-M4F (`examples/firmware`, QEMU instruction counts, f32, N = 20, NX = 4, NU = 1,
//! 2026-12-21, session 8) a warm feedback of zero iterations from a working set of 7 rows takes
//! 13 930 instructions (`solver.feedback`, with `pi`; 15 887 before the blocked triangular
//! solves with the working set's factor and with `L'`, 44 500 before the feedback judged rows
//! on the primal trajectory), a cold one of 65 iterations on the robot model's QP 802 366
//! (1 087 088 before the blocked solves, the branch-free violation check, the partial
//! refactorisation and the kept projection after a row leaves), and the controller's RTI
//! feedback call 9 983 (median of the seed presets' closed loops; 12 031 before, 37 900 before
//! the primal check, 15 615 before its copies went).
//!
//! [`OcpQpSolver::feedback_until`] asks its caller before each iteration (a deadline) and stops
//! with [`QpStatus::Timeout`]: a dual iterate violates rows, so it is no answer, but the working
//! set reached is kept and the next solve re-enters it.

// Index loops mirror the matrix formulas of the condensing.
#![allow(clippy::needless_range_loop)]

use super::blocked::{
    backward_solve_blocked, cholesky_blocked, forward_solve_blocked, inverse_column, solve_row,
    solve_rows_blocked, substitute_transposed,
};
use super::common::{check_data, expand_pi, node_bounds, simulate};
use super::dense::{all_finite, axpy, dot};
use super::{OcpQp, OcpQpSolution, OcpQpSolver, QpSettings, QpStatus};
use crate::real::Real;

/// Curvature used for the slacks when `soft_quadratic` is zero (the method needs a strictly
/// convex cost; this approximates a pure L1 penalty).
pub const MIN_SLACK_CURVATURE: f64 = 1e-6;

/// A new row is linearly dependent on the working set when its component orthogonal to it has a
/// squared norm below this many machine epsilons times its squared norm.
const DEPENDENCE_EPSILONS: f64 = 1e4;

/// Marks a row without a slack.
const NO_SLACK: usize = usize::MAX;

/// Rounds per stored row a warm start may take before it gives up and the solve starts cold.
/// Each round removes a row or turns hard rows elastic, so two per row suffice in exact
/// arithmetic; the margin only guards against rounding.
const WARM_START_ROUNDS: usize = 4;

/// Position of `u_k[c]` in the condensed vector `v`. The inputs are stored last stage first, so
/// that the rows of `Gamma_{k+1}` (which depend on `u_0..u_k`) and of `L^{-1}` are nonzero only
/// in a trailing range, which triangular solves with `L` preserve.
#[inline(always)]
const fn pos<const NU: usize, const N: usize>(k: usize, c: usize) -> usize {
    (N - 1 - k) * NU + c
}

/// Stage and component of position `id` of `v`.
#[inline(always)]
const fn stage_of<const NU: usize, const N: usize>(id: usize) -> (usize, usize) {
    (N - 1 - id / NU, id % NU)
}

/// First position of `v` that node `k + 1`'s state depends on.
#[inline(always)]
const fn row_start<const NU: usize, const N: usize>(k: usize) -> usize {
    (N - 1 - k) * NU
}

/// `srow[k] = A_k srow[k - 1] + B_k E_k` (`Gamma_{k+1}`; row `c` of `E_k` is the unit vector of
/// `u_k[c]`): one pass over the positions `row_start(k)..N * NU` that node `k + 1` depends on
/// (the positions before are never read).
fn propagate_rows<T: Real, const NX: usize, const NU: usize, const N: usize, const NZ: usize>(
    a: &[[T; NX]; NX],
    b: &[[T; NU]; NX],
    srow: &mut [[[T; NZ]; NX]; N],
    k: usize,
) {
    let (nv, lo) = (N * NU, row_start::<NU, N>(k));
    let (done, rest) = srow.split_at_mut(k);
    let next = &mut rest[0];
    // One pass over the columns: NX loads, NX x NX products and NX stores each (vectorisable).
    // (Node 1 has no earlier inputs: `lo + NU == nv`.)
    if let Some(prev) = done.last() {
        for col in lo + NU..nv {
            for i in 0..NX {
                let mut s = T::ZERO;
                for m in 0..NX {
                    s += a[i][m] * prev[m][col];
                }
                next[i][col] = s;
            }
        }
    }
    // (Positions before `lo` are never read: no row of node `k + 1` is used outside
    // `row_start(k)..nv`, so they are not zeroed.)
    for i in 0..NX {
        for c in 0..NU {
            next[i][pos::<NU, N>(k, c)] = b[i][c];
        }
    }
}

/// The next free slack coordinate (`nv + ns`, counting it), or [`QpStatus::SlackCapacity`]
/// when all `NZ - nv` are taken.
#[inline(always)]
fn next_slack<const NZ: usize>(nv: usize, ns: &mut usize) -> Result<usize, QpStatus> {
    if nv + *ns >= NZ {
        return Err(QpStatus::SlackCapacity);
    }
    *ns += 1;
    Ok(nv + *ns - 1)
}

/// The data `prepare` computes: everything that does not depend on `x0`.
#[derive(Clone)]
struct Condensed<
    T,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NZ: usize,
    const NC: usize,
> {
    prepared: bool,
    /// Number of condensed inputs `N * NU`.
    nv: usize,
    /// Number of slacks.
    ns: usize,
    /// `Phi_{k+1}`.
    phi: [[[T; NX]; NX]; N],
    /// `phi_{k+1}`.
    phi_c: [[T; NX]; N],
    /// Lower Cholesky factor of the condensed Hessian (the `nv x nv` block; slacks are diagonal),
    /// with the reciprocal diagonal (see [`cholesky`](super::dense::cholesky)).
    l: [[T; NZ]; NZ],
    /// `linv[i]` is column `i` of `L^{-1}` (nonzero in rows `i..nv`) once solved, when input
    /// row `i` enters a working set ([`Self::project_row`]; `linv[i][i]` is zero before).
    linv: [[T; NZ]; NZ],
    /// `L^{-1} g0`.
    f0: [T; NZ],
    /// `L^{-1} G` (`G` the x0-sensitivity of the gradient).
    fx: [[T; NX]; NZ],
    /// `L^{-1} Gamma_{k+1}[i, :]` once `projected[k][i]`, `Gamma_{k+1}[i, :]` before; nonzero
    /// in entries `row_start(k)..nv` (the inputs `u_0..u_k`; see [`pos`]).
    srow: [[[T; NZ]; NX]; N],
    /// Whether row `(k + 1, i)` has a finite bound.
    has_row: [[bool; NX]; N],
    /// Whether `srow[k][i]` holds its `L^{-1}` form: a bounded state row is solved with `L`
    /// only when it enters a working set ([`Self::project_row`]), since violations are judged
    /// on the primal trajectory and most rows never enter.
    projected: [[bool; NX]; N],
    /// Slack index (a coordinate of `y`) of row `(k + 1, i)`, or [`NO_SLACK`].
    slack: [[usize; NX]; N],
    /// `1 / sqrt(soft_quadratic)`: the slack coordinate of an elastic row.
    inv_sqrt_q: T,
    /// `soft_linear / soft_quadratic`: how far an elastic row's bound moves.
    l_over_q: T,
    /// `soft_linear`: the multiplier at which a soft row switches mode.
    cap: T,
    /// `L^{-1} (C_k Gamma_k + D_k E_k)[r, :]`, nonzero in entries `row_start(k)..nv`.
    grow: [[[T; NZ]; NC]; N],
    /// `C_k Phi_k` and `C_k phi_k` (`Phi_0 = I`, `phi_0 = 0`): the offsets of general rows.
    gphi: [[[T; NX]; NC]; N],
    gphic: [[T; NC]; N],
    /// Whether general row `(k, r)` has a finite bound, and its slack index or [`NO_SLACK`].
    has_g: [[bool; NC]; N],
    gslack: [[usize; NC]; N],
}

/// A constraint row of the least-distance problem: `id < nv` is an input bound, `nv <= id < NZ`
/// the non-negativity of slack coordinate `id` (it only ever enters the working set to turn its
/// elastic row back to hard), `NZ <= id < NZ + N * NX` state row `id - NZ = k * NX + i`
/// (node `k + 1`), `id >= NZ + N * NX` general row `id - NZ - N * NX = k * NC + r` (stage `k`).
/// `upper` picks the side; `elastic` is the mode of a soft state row (see the module
/// documentation; always false for other rows).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Entry {
    id: usize,
    upper: bool,
    elastic: bool,
}

impl Entry {
    /// A row in hard mode.
    const fn hard(id: usize, upper: bool) -> Self {
        Self {
            id,
            upper,
            elastic: false,
        }
    }
}

/// Where a constraint row with `id >= NZ` lives.
#[derive(Clone, Copy)]
enum Located {
    /// State bound `(k, i)` of node `k + 1`.
    State(usize, usize),
    /// General row `(k, r)` of stage `k`.
    General(usize, usize),
}

/// The state or general row of `id >= NZ` (see [`Entry`]).
#[inline(always)]
const fn locate<const NX: usize, const N: usize, const NZ: usize, const NC: usize>(
    id: usize,
) -> Located {
    let sr = id - NZ;
    // (`NC == 0` first: without general rows the branch folds away.)
    if NC == 0 || sr < N * NX {
        Located::State(sr / NX, sr % NX)
    } else {
        let gr = sr - N * NX;
        // (`NC >= 1` whenever a general row exists.)
        let nc = if NC == 0 { 1 } else { NC };
        Located::General(gr / nc, gr % nc)
    }
}

impl<
        T: Real,
        const NX: usize,
        const NU: usize,
        const N: usize,
        const NZ: usize,
        const NC: usize,
    > Condensed<T, NX, NU, N, NZ, NC>
{
    fn new() -> Self {
        let z = T::ZERO;
        Self {
            prepared: false,
            nv: N * NU,
            ns: 0,
            phi: [[[z; NX]; NX]; N],
            phi_c: [[z; NX]; N],
            l: [[z; NZ]; NZ],
            linv: [[z; NZ]; NZ],
            f0: [z; NZ],
            fx: [[z; NX]; NZ],
            srow: [[[z; NZ]; NX]; N],
            has_row: [[false; NX]; N],
            projected: [[false; NX]; N],
            slack: [[NO_SLACK; NX]; N],
            inv_sqrt_q: z,
            l_over_q: z,
            cap: z,
            grow: [[[z; NZ]; NC]; N],
            gphi: [[[z; NX]; NC]; N],
            gphic: [[z; NC]; N],
            has_g: [[false; NC]; N],
            gslack: [[NO_SLACK; NC]; N],
        }
    }

    /// The slack index of row `id >= NZ` ([`NO_SLACK`] for a hard row).
    #[inline(always)]
    fn slack_index(&self, id: usize) -> usize {
        match locate::<NX, N, NZ, NC>(id) {
            Located::State(k, i) => self.slack[k][i],
            Located::General(k, r) => self.gslack[k][r],
        }
    }

    /// Solves a bounded state row with `L` (`L^{-1} Gamma_{k+1}[i, :]`), or an input row's
    /// column of `L^{-1}`, if that is not done yet for this preparation: before any use of the
    /// row in `y`-space ([`Self::row`], [`Self::bound`]), i.e. when it enters or re-enters a
    /// working set. Rounded as the rows (columns) solved together in blocks were
    /// ([`solve_row`], [`inverse_column`]). At rest no row is in a working set, and the
    /// preparation solves none: the columns of `L^{-1}` took 11 600 of its Cortex-M4F
    /// instructions, solved all in `prepare`.
    fn project_row(&mut self, e: Entry) {
        if e.id < self.nv {
            if self.linv[e.id][e.id] == T::ZERO {
                inverse_column(&self.l, &mut self.linv, e.id, self.nv);
            }
            return;
        }
        if e.id < NZ {
            return;
        }
        if let Located::State(k, i) = locate::<NX, N, NZ, NC>(e.id) {
            if self.has_row[k][i] && !self.projected[k][i] {
                solve_row(
                    &self.l,
                    &mut self.srow[k][i],
                    row_start::<NU, N>(k),
                    self.nv,
                );
                self.projected[k][i] = true;
            }
        }
    }

    /// The unsigned `v`-part of a row (as a slice starting at coordinate `lo`) and its slack
    /// coordinate ([`NO_SLACK`] unless the row is elastic; a state row must be projected,
    /// [`Self::project_row`]).
    #[inline(always)]
    fn row(&self, e: Entry) -> (&[T], usize, usize) {
        if e.id < self.nv {
            (&self.linv[e.id][e.id..self.nv], e.id, NO_SLACK)
        } else if e.id < NZ {
            (&[], 0, e.id)
        } else {
            let (row, k, s) = match locate::<NX, N, NZ, NC>(e.id) {
                Located::State(k, i) => (&self.srow[k][i], k, self.slack[k][i]),
                Located::General(k, r) => (&self.grow[k][r], k, self.gslack[k][r]),
            };
            let s = if e.elastic { s } else { NO_SLACK };
            let lo = row_start::<NU, N>(k);
            (&row[lo..self.nv], lo, s)
        }
    }

    /// Whether `e` is a soft state row (one that has a mode).
    #[inline(always)]
    fn is_soft(&self, e: Entry) -> bool {
        e.id >= NZ && self.slack_index(e.id) != NO_SLACK
    }

    /// The slack coordinate of soft row `e` (whatever its mode).
    #[inline(always)]
    fn slack_of(&self, e: Entry) -> usize {
        self.slack_index(e.id)
    }

    /// The Gram diagonal term of an elastic row's slack coordinate.
    #[inline(always)]
    fn elastic_curvature(&self) -> T {
        self.inv_sqrt_q * self.inv_sqrt_q
    }

    #[inline(always)]
    fn sign(e: Entry) -> T {
        if e.upper {
            T::ONE
        } else {
            -T::ONE
        }
    }

    fn dot_entries(&self, a: Entry, b: Entry) -> T {
        self.dot_rows(a, self.row(a), b, self.row(b))
    }

    /// [`Self::dot_entries`] of rows already looked up ([`Self::row`]).
    #[inline(always)]
    fn dot_rows(
        &self,
        a: Entry,
        ra: (&[T], usize, usize),
        b: Entry,
        rb: (&[T], usize, usize),
    ) -> T {
        let ((va, la, sa), (vb, lb, sb)) = (ra, rb);
        let lo = la.max(lb);
        let hi = (la + va.len()).min(lb + vb.len());
        let mut d = if hi > lo {
            dot(&va[lo - la..hi - la], &vb[lo - lb..hi - lb])
        } else {
            T::ZERO
        };
        d *= Self::sign(a) * Self::sign(b);
        if sa != NO_SLACK && sa == sb {
            d += self.elastic_curvature();
        }
        d
    }

    #[inline(always)]
    fn row_dot(&self, e: Entry, y: &[T]) -> T {
        let (v, lo, s) = self.row(e);
        let mut d = Self::sign(e) * dot(v, &y[lo..lo + v.len()]);
        if s != NO_SLACK {
            d -= self.inv_sqrt_q * y[s];
        }
        d
    }

    #[inline(always)]
    fn row_axpy(&self, alpha: T, e: Entry, y: &mut [T]) {
        let (v, lo, s) = self.row(e);
        axpy(alpha * Self::sign(e), v, &mut y[lo..lo + v.len()]);
        if s != NO_SLACK {
            y[s] -= alpha * self.inv_sqrt_q;
        }
    }

    /// The primal bounds `(upper, lower)` of row `id` in `qp` (the one prepared: the bounds are
    /// read there, not copied; a slack's non-negativity row has none but its own, `(0, 0)`).
    #[inline(always)]
    fn row_bounds(qp: &OcpQp<T, NX, NU, N, NC>, id: usize) -> (T, T) {
        if id < N * NU {
            let (k, c) = stage_of::<NU, N>(id);
            (qp.ubu[k][c], qp.lbu[k][c])
        } else if id < NZ {
            (T::ZERO, T::ZERO)
        } else {
            match locate::<NX, N, NZ, NC>(id) {
                Located::State(k, i) => {
                    let (lb, ub) = node_bounds(qp, k + 1);
                    (ub[i], lb[i])
                }
                Located::General(k, r) => (qp.ug[k][r], qp.lg[k][r]),
            }
        }
    }

    /// Whether row `e`'s side has a finite bound in `qp` (independent of `x0`).
    fn has_bound(&self, qp: &OcpQp<T, NX, NU, N, NC>, e: Entry) -> bool {
        let (upper, lower) = Self::row_bounds(qp, e.id);
        if e.upper {
            upper.is_finite()
        } else {
            lower.is_finite()
        }
    }

    /// The `y`-space bound `b` of row `e` (`m' y <= b`) for `x0` and `f = L^{-1} g(x0)`: the
    /// primal bound moved by the row's offset at `x0` and by `m' f` (infinite for an absent
    /// side).
    fn bound(&self, qp: &OcpQp<T, NX, NU, N, NC>, e: Entry, f: &[T; NZ], x0: &[T; NX]) -> T {
        let nv = self.nv;
        if nv <= e.id && e.id < NZ {
            return -self.l_over_q;
        }
        let (ub, lb) = Self::row_bounds(qp, e.id);
        // `(offset, m' f)` of the unsigned row.
        let (off, mf) = if e.id < NZ {
            let id = e.id;
            (T::ZERO, dot(&self.linv[id][id..nv], &f[id..nv]))
        } else {
            match locate::<NX, N, NZ, NC>(e.id) {
                Located::State(k, i) => {
                    let lo = row_start::<NU, N>(k);
                    let off = dot(&self.phi[k][i], x0) + self.phi_c[k][i];
                    (off, dot(&self.srow[k][i][lo..nv], &f[lo..nv]))
                }
                Located::General(k, r) => {
                    let lo = row_start::<NU, N>(k);
                    let off = dot(&self.gphi[k][r], x0) + self.gphic[k][r];
                    (off, dot(&self.grow[k][r][lo..nv], &f[lo..nv]))
                }
            }
        };
        let b = if e.upper {
            if ub.is_finite() {
                ub - off + mf
            } else {
                T::INFINITY
            }
        } else if lb.is_finite() {
            off - lb - mf
        } else {
            T::INFINITY
        };
        if e.elastic {
            b - self.l_over_q
        } else {
            b
        }
    }
}

/// The working set and the feedback workspace.
#[derive(Clone)]
struct Work<T, const NX: usize, const NU: usize, const N: usize, const NZ: usize, const NC: usize> {
    /// The initial state of the solve.
    x0: [T; NX],
    /// `L^{-1} g(x0)` (inputs, then slacks).
    f: [T; NZ],
    y: [T; NZ],
    z: [T; NZ],
    g: [T; NZ],
    r: [T; NZ],
    p: [T; NZ],
    lam: [T; NZ],
    ids: [Entry; NZ],
    nw: usize,
    /// Lower triangle of the working set's Gram matrix.
    gram: [[T; NZ]; NZ],
    /// Its Cholesky factor (reciprocal diagonal).
    lw: [[T; NZ]; NZ],
    in_v: [bool; NZ],
    in_s: [[bool; NX]; N],
    in_g: [[bool; NC]; N],
}

impl<
        T: Real,
        const NX: usize,
        const NU: usize,
        const N: usize,
        const NZ: usize,
        const NC: usize,
    > Work<T, NX, NU, N, NZ, NC>
{
    fn new() -> Self {
        let z = T::ZERO;
        Self {
            x0: [z; NX],
            f: [z; NZ],
            y: [z; NZ],
            z: [z; NZ],
            g: [z; NZ],
            r: [z; NZ],
            p: [z; NZ],
            lam: [z; NZ],
            ids: [Entry::hard(0, true); NZ],
            nw: 0,
            gram: [[z; NZ]; NZ],
            lw: [[z; NZ]; NZ],
            in_v: [false; NZ],
            in_s: [[false; NX]; N],
            in_g: [[false; NC]; N],
        }
    }

    fn set_member(&mut self, id: usize, on: bool) {
        if id < NZ {
            self.in_v[id] = on;
        } else {
            match locate::<NX, N, NZ, NC>(id) {
                Located::State(k, i) => self.in_s[k][i] = on,
                Located::General(k, r) => self.in_g[k][r] = on,
            }
        }
    }

    /// Refactors rows `from..nw` of the working-set Cholesky factor from the Gram matrix, in
    /// their columns `from..`: the columns before `from` depend only on the Gram matrix's
    /// entries there and on the rows before `from`, so the caller keeps them (a mode switch
    /// changes only the diagonal at `from`; [`Self::remove`] moves them up with their rows),
    /// and they hold the values a refactorisation would give, bit for bit.
    fn refactor_from(&mut self, from: usize) -> bool {
        for i in from..self.nw {
            for j in from..=i {
                let s = self.gram[i][j] - dot(&self.lw[i][..j], &self.lw[j][..j]);
                if i == j {
                    if s <= T::ZERO || !s.is_finite() {
                        return false;
                    }
                    self.lw[i][i] = T::ONE / s.sqrt();
                } else {
                    self.lw[i][j] = s * self.lw[j][j];
                }
            }
        }
        true
    }

    /// Removes working-set position `j`.
    fn remove(&mut self, j: usize) -> bool {
        let nw = self.nw;
        let id = self.ids[j].id;
        self.set_member(id, false);
        for i in j..nw - 1 {
            self.ids[i] = self.ids[i + 1];
            self.lam[i] = self.lam[i + 1];
        }
        for i in j..nw - 1 {
            for c in 0..=i + 1 {
                self.gram[i][c] = self.gram[i + 1][c];
            }
        }
        for i in j..nw - 1 {
            for c in j..i + 1 {
                self.gram[i][c] = self.gram[i][c + 1];
            }
        }
        // The factor's columns before `j` move up with their rows (see `refactor_from`).
        for i in j..nw - 1 {
            let (upper, lower) = self.lw.split_at_mut(i + 1);
            upper[i][..j].copy_from_slice(&lower[0][..j]);
        }
        self.nw = nw - 1;
        self.refactor_from(j)
    }
}

/// Full condensing with a warm-started dual active-set (Goldfarb-Idnani) solver.
///
/// `NZ` is the number of dense variables: the `N * NU` inputs plus room for `NZ - N * NU` soft
/// row slacks (use [`dense_variables`](super::dense_variables); `NZ = N * NU` without soft rows).
/// `NC` is the number of general rows per stage (none by default).
#[derive(Clone)]
pub struct CondensingActiveSet<
    T,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NZ: usize,
    const NC: usize = 0,
> {
    /// Solver settings (`tolerance` is the primal feasibility tolerance; `mode` is ignored).
    pub settings: QpSettings<T>,
    /// Start each feedback from the working set of the previous one (read by `prepare`, which
    /// re-enters that working set or, when false, empties it).
    pub warm_start: bool,
    d: Condensed<T, NX, NU, N, NZ, NC>,
    w: Work<T, NX, NU, N, NZ, NC>,
}

impl<
        T: Real,
        const NX: usize,
        const NU: usize,
        const N: usize,
        const NZ: usize,
        const NC: usize,
    > Default for CondensingActiveSet<T, NX, NU, N, NZ, NC>
{
    fn default() -> Self {
        Self::new(QpSettings::default())
    }
}

impl<
        T: Real,
        const NX: usize,
        const NU: usize,
        const N: usize,
        const NZ: usize,
        const NC: usize,
    > CondensingActiveSet<T, NX, NU, N, NZ, NC>
{
    /// A solver with the given settings and warm starting on.
    pub fn new(settings: QpSettings<T>) -> Self {
        const { assert!(NZ >= N * NU, "NZ must be at least N * NU") };
        Self {
            settings,
            warm_start: true,
            d: Condensed::new(),
            w: Work::new(),
        }
    }

    /// Forgets the stored working set (the next solve starts cold).
    pub fn reset_working_set(&mut self) {
        let nw = self.w.nw;
        for j in 0..nw {
            let id = self.w.ids[j].id;
            self.w.set_member(id, false);
        }
        self.w.nw = 0;
    }

    /// Size of the working set of the last solve.
    pub fn working_set_size(&self) -> usize {
        self.w.nw
    }

    /// Number of slack variables the prepared problem uses.
    pub fn slack_count(&self) -> usize {
        self.d.ns
    }

    fn prepare_impl(&mut self, qp: &OcpQp<T, NX, NU, N, NC>) -> Result<(), QpStatus> {
        let d = &mut self.d;
        d.prepared = false;
        check_data(qp)?;
        let nv = N * NU;
        let z = T::ZERO;

        // Forward: Phi_{k+1}, phi_{k+1}, Gamma_{k+1} (stored in srow, multiplied by L^{-1} later).
        // Gamma_{k+1} = A_k Gamma_k + B_k E_k in one pass over the columns (see `propagate_rows`).
        for k in 0..N {
            let a = &qp.a[k];
            for i in 0..NX {
                for j in 0..NX {
                    d.phi[k][i][j] = if k == 0 {
                        a[i][j]
                    } else {
                        let mut s = z;
                        for m in 0..NX {
                            s += a[i][m] * d.phi[k - 1][m][j];
                        }
                        s
                    };
                }
                let mut s = qp.c[k][i];
                if k > 0 {
                    for m in 0..NX {
                        s += a[i][m] * d.phi_c[k - 1][m];
                    }
                }
                d.phi_c[k][i] = s;
            }
            propagate_rows(a, &qp.b[k], &mut d.srow, k);
        }

        // Backward: the cost-to-go curvature W_{k+1} = Q_{k+1} + A_{k+1}' W_{k+2} A_{k+1}
        // (W_N = Q_N) gives the whole Hessian block row of stage k from the forward pass,
        //   H[(k, r), (j, c)] = (B_k' W_{k+1})_r Gamma_{k+1}[:, (j, c)] + S_k[r] Gamma_k[:, (j, c)]
        // for j < k and R_k + B_k' W_{k+1} B_k on the diagonal block, and the x0-sensitivity of
        // the gradient G[(k, r), :] = (B_k' W_{k+1})_r Phi_{k+1} + S_k[r] Phi_k (`O(N^2 NX NU)`
        // instead of one adjoint sweep per input). The constant part of the gradient is one
        // adjoint sweep `lam_k = Q_k phi_k + q_k + A_k' lam_{k+1}`.
        let mut w = qp.q_mat_n;
        let mut lam = [z; NX];
        for i in 0..NX {
            let mut s = qp.q_vec_n[i];
            for m in 0..NX {
                s += qp.q_mat_n[i][m] * d.phi_c[N - 1][m];
            }
            lam[i] = s;
        }
        for k in (0..N).rev() {
            let b = &qp.b[k];
            let sm = &qp.s_mat[k];
            let mut bw = [[z; NX]; NU];
            for r in 0..NU {
                for i in 0..NX {
                    let mut s = z;
                    for m in 0..NX {
                        s += b[m][r] * w[m][i];
                    }
                    bw[r][i] = s;
                }
            }
            let lo = row_start::<NU, N>(k);
            for r in 0..NU {
                let row = pos::<NU, N>(k, r);
                // Earlier stages j < k: positions lo + NU..nv. Without a cross term (`S_k` row
                // `r` zero, as in the tracking costs here) its products are skipped: they only
                // add zeros (here and in the gradient's terms below).
                let cross = k > 0 && sm[r].iter().any(|v| *v != z);
                if cross {
                    for col in lo + NU..nv {
                        let mut s = z;
                        for m in 0..NX {
                            s += bw[r][m] * d.srow[k][m][col] + sm[r][m] * d.srow[k - 1][m][col];
                        }
                        d.l[col][row] = s;
                    }
                } else {
                    for col in lo + NU..nv {
                        let mut s = z;
                        for m in 0..NX {
                            s += bw[r][m] * d.srow[k][m][col];
                        }
                        d.l[col][row] = s;
                    }
                }
                for c in 0..NU {
                    let mut s = qp.r_mat[k][r][c];
                    for m in 0..NX {
                        s += bw[r][m] * b[m][c];
                    }
                    d.l[pos::<NU, N>(k, c)][row] = s;
                }
                // G row and the constant gradient.
                for col in 0..NX {
                    let mut s = if k == 0 { sm[r][col] } else { z };
                    for m in 0..NX {
                        s += bw[r][m] * d.phi[k][m][col];
                        if cross {
                            s += sm[r][m] * d.phi[k - 1][m][col];
                        }
                    }
                    d.fx[row][col] = s;
                }
                let mut s = qp.r_vec[k][r];
                for m in 0..NX {
                    s += b[m][r] * lam[m];
                    if cross {
                        s += sm[r][m] * d.phi_c[k - 1][m];
                    }
                }
                d.f0[row] = s;
            }
            if k > 0 {
                let a = &qp.a[k];
                let wa = super::common::mat_mul(&w, a);
                let mut nl = [z; NX];
                for i in 0..NX {
                    for j in 0..NX {
                        let mut s = qp.q_mat[k][i][j];
                        for m in 0..NX {
                            s += a[m][i] * wa[m][j];
                        }
                        w[i][j] = s;
                    }
                    let mut s = qp.q_vec[k][i] + dot(&qp.q_mat[k][i], &d.phi_c[k - 1]);
                    for m in 0..NX {
                        s += a[m][i] * lam[m];
                    }
                    nl[i] = s;
                }
                lam = nl;
            }
        }

        // Factorise, then the columns of L^{-1} and L^{-1} g0, L^{-1} G (the NX right-hand sides
        // of G at once: a row of `fx` holds one entry of each), all by blocked substitutions.
        if !cholesky_blocked(&mut d.l, nv) {
            return Err(QpStatus::NumericalFailure);
        }
        // The columns of `L^{-1}` are solved when their input row enters a working set
        // (`Condensed::project_row`): marked unsolved by a zero diagonal (a solved one holds
        // `1 / L_cc > 0`).
        for (c, col) in d.linv.iter_mut().enumerate().take(nv) {
            col[c] = z;
        }
        forward_solve_blocked(&d.l, &mut d.f0[..nv]);
        substitute_transposed(&d.l, &mut d.fx, nv);
        // General rows (from the raw Gamma_k = srow[k - 1], before its L^{-1} below).
        let mut ns = 0;
        for k in 0..N {
            let lo = row_start::<NU, N>(k);
            for r in 0..NC {
                let cr = &qp.c_mat[k][r];
                let has = qp.lg[k][r].is_finite() || qp.ug[k][r].is_finite();
                d.has_g[k][r] = has;
                d.gslack[k][r] = NO_SLACK;
                if !has {
                    continue;
                }
                if qp.soft_g[r] {
                    d.gslack[k][r] = next_slack::<NZ>(nv, &mut ns)?;
                }
                let row = &mut d.grow[k][r];
                for v in row[lo..nv].iter_mut() {
                    *v = z;
                }
                if k > 0 {
                    for i in 0..NX {
                        axpy(cr[i], &d.srow[k - 1][i][lo..nv], &mut row[lo..nv]);
                    }
                    for j in 0..NX {
                        let mut s = z;
                        for i in 0..NX {
                            s += cr[i] * d.phi[k - 1][i][j];
                        }
                        d.gphi[k][r][j] = s;
                    }
                    d.gphic[k][r] = dot(cr, &d.phi_c[k - 1]);
                } else {
                    d.gphi[k][r] = *cr;
                    d.gphic[k][r] = z;
                }
                for c in 0..NU {
                    row[pos::<NU, N>(k, c)] += qp.d_mat[k][r][c];
                }
            }
        }
        solve_rows_blocked(&d.l, &mut d.grow, &d.has_g, row_start::<NU, N>, nv);
        // State rows: which exist and their slacks (`L^{-1} Gamma` when a row enters a working
        // set: `Condensed::project_row`).
        for k in 0..N {
            let (lb, ub) = node_bounds(qp, k + 1);
            for i in 0..NX {
                let has = lb[i].is_finite() || ub[i].is_finite();
                d.has_row[k][i] = has;
                d.slack[k][i] = NO_SLACK;
                if !has {
                    continue;
                }
                if qp.soft[i] {
                    d.slack[k][i] = next_slack::<NZ>(nv, &mut ns)?;
                }
            }
        }
        d.projected = [[false; NX]; N];
        d.ns = ns;
        if ns > 0 && qp.soft_linear < T::ZERO {
            // A negative L1 penalty has no hard mode (see the module documentation).
            return Err(QpStatus::NumericalFailure);
        }
        let q = qp.soft_quadratic.max(T::lit(MIN_SLACK_CURVATURE));
        d.inv_sqrt_q = T::ONE / q.sqrt();
        d.l_over_q = qp.soft_linear / q;
        d.cap = qp.soft_linear;
        // (The bounds are read from `qp` by the feedback, which gets the same QP: their
        // `y`-space form depends on `x0`, `Condensed::bound`.)
        d.prepared = true;
        if self.warm_start {
            self.reenter_working_set(qp);
        } else {
            self.reset_working_set();
        }
        Ok(())
    }

    /// Stores `x0` and forms `f = L^{-1} g(x0)`: all the `y`-space bounds need (they are formed
    /// only for the rows in or entering the working set, [`Condensed::bound`]).
    fn embed(&mut self, x0: &[T; NX]) {
        let d = &self.d;
        let w = &mut self.w;
        w.x0 = *x0;
        for r in 0..d.nv {
            w.f[r] = d.f0[r] + dot(&d.fx[r], x0);
        }
    }

    /// The primal trajectory of `y`: `v = L^{-T} (y - f)` and the states by forward simulation
    /// from `x0`, into `sol.u`, `sol.x`, `sol.x_n` (the solution's own arrays: the expansion
    /// copies nothing).
    fn primal(&mut self, qp: &OcpQp<T, NX, NU, N, NC>, sol: &mut OcpQpSolution<T, NX, NU, N, NC>) {
        let d = &self.d;
        let w = &mut self.w;
        let nv = d.nv;
        // (`w.z` is free here: the dual step sets it before use.)
        let v = &mut w.z;
        for r in 0..nv {
            v[r] = w.y[r] - w.f[r];
        }
        backward_solve_blocked(&d.l, &mut v[..nv]);
        for k in 0..N {
            for c in 0..NU {
                sol.u[k][c] = v[pos::<NU, N>(k, c)];
            }
        }
        simulate(qp, &w.x0, &sol.u, &mut sol.x, &mut sol.x_n);
    }

    /// The most violated row outside the working set (in hard mode: its slack is zero), judged
    /// on the primal trajectory of `y` (computed here): a row's `y`-space violation `m' y - b`
    /// is its primal violation (`x_ki - ubx_ki`, ...) at `v = L^{-T} (y - f)`; the trajectory is
    /// left in `sol`.
    fn most_violated(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
    ) -> (Entry, T) {
        self.primal(qp, sol);
        let d = &self.d;
        let w = &self.w;
        let y = &w.y;
        let nv = d.nv;
        let mut best = Entry::hard(0, true);
        let mut worst = -T::INFINITY;
        // Violations of the upper and the lower side of row `id`, kept if the worst so far.
        // (A new worst is rare after the first rows: one test on the common path, the
        // update out of it.)
        let mut judge = |val: T, ub: T, lb: T, id: usize| {
            let vu = val - ub;
            let vl = lb - val;
            if vu > worst || vl > worst {
                core::hint::cold_path();
                if vu > worst {
                    worst = vu;
                    best = Entry::hard(id, true);
                }
                if vl > worst {
                    worst = vl;
                    best = Entry::hard(id, false);
                }
            }
        };
        for id in 0..nv {
            let (k, c) = stage_of::<NU, N>(id);
            let out = !w.in_v[id];
            let ub = if out { qp.ubu[k][c] } else { T::INFINITY };
            let lb = if out { qp.lbu[k][c] } else { -T::INFINITY };
            judge(sol.u[k][c], ub, lb, id);
        }
        for k in 0..N {
            let x = if k + 1 < N { &sol.x[k + 1] } else { &sol.x_n };
            let (sbl, sbu) = node_bounds(qp, k + 1);
            // (A row without a bound has infinite ones: its violations are -inf or NaN,
            // never the worst, so `has_row` need not be asked; a row in the working set is
            // judged with infinite bounds, without a branch.)
            for i in 0..NX {
                let out = !w.in_s[k][i];
                let ub = if out { sbu[i] } else { T::INFINITY };
                let lb = if out { sbl[i] } else { -T::INFINITY };
                judge(x[i], ub, lb, NZ + k * NX + i);
            }
            for r in 0..NC {
                if !d.has_g[k][r] || w.in_g[k][r] {
                    continue;
                }
                let val = dot(&qp.c_mat[k][r], &sol.x[k]) + dot(&qp.d_mat[k][r], &sol.u[k]);
                judge(val, qp.ug[k][r], qp.lg[k][r], NZ + N * NX + k * NC + r);
            }
        }
        // Negative slacks of elastic rows (multiplier below `cap`).
        for e in &w.ids[..w.nw] {
            if e.elastic {
                let s = d.slack_of(*e);
                let v = d.l_over_q - d.inv_sqrt_q * y[s];
                if v > worst {
                    worst = v;
                    best = Entry::hard(s, true);
                }
            }
        }
        (best, worst)
    }

    /// Appends `e` to the working set if it is independent; `w.g` holds `A_W a_e` on return.
    /// Returns the Schur complement `d` (the squared new diagonal) and `a_e' a_e`.
    fn project(&mut self, e: Entry) -> (T, T) {
        let nw = self.w.nw;
        // (The entering row looked up once for all.)
        let re = self.d.row(e);
        for j in 0..nw {
            let a = self.w.ids[j];
            self.w.g[j] = self.d.dot_rows(a, self.d.row(a), e, re);
        }
        let ee = self.d.dot_entries(e, e);
        self.w.r[..nw].copy_from_slice(&self.w.g[..nw]);
        forward_solve_blocked(&self.w.lw, &mut self.w.r[..nw]);
        let dd = ee - dot(&self.w.r[..nw], &self.w.r[..nw]);
        (dd, ee)
    }

    /// [`Self::project`] of the same `e` after working-set position `j` left
    /// ([`Work::remove`]): the products `A_W a_e` of the other rows are those of the last
    /// projection (moved up past `j`), and so are the solved entries before `j` (they depend
    /// only on the factor's rows before `j`, which stay); the entries from `j` on are solved
    /// afresh. The same values as a full projection, bit for bit.
    fn project_kept(&mut self, e: Entry, j: usize) -> (T, T) {
        let w = &mut self.w;
        let nw = w.nw;
        w.g.copy_within(j + 1..nw + 1, j);
        for i in j..nw {
            let (done, rest) = w.r.split_at_mut(i);
            let s = w.g[i] - dot(&w.lw[i][..i], done);
            rest[0] = s * w.lw[i][i];
        }
        let ee = self.d.dot_entries(e, e);
        let dd = ee - dot(&self.w.r[..nw], &self.w.r[..nw]);
        (dd, ee)
    }

    fn append(&mut self, e: Entry, dd: T, lam: T) {
        let nw = self.w.nw;
        for j in 0..nw {
            self.w.gram[nw][j] = self.w.g[j];
            self.w.lw[nw][j] = self.w.r[j];
        }
        self.w.gram[nw][nw] = self.d.dot_entries(e, e);
        self.w.lw[nw][nw] = T::ONE / dd.sqrt();
        self.w.ids[nw] = e;
        self.w.lam[nw] = lam;
        self.w.set_member(e.id, true);
        self.w.nw = nw + 1;
    }

    /// Appends `e` (see [`Self::append`]); a slack's non-negativity row is then merged into its
    /// elastic row, which turns hard (same span, the row keeps its multiplier: the implicit
    /// non-negativity row has `cap - lam`), or dropped if that row has left the working set
    /// meanwhile. False when the refactorisation fails.
    fn enter(&mut self, e: Entry, dd: T, lam: T) -> bool {
        self.append(e, dd, lam);
        if e.id < self.d.nv || e.id >= NZ {
            return true;
        }
        let nw = self.w.nw - 1;
        self.w.set_member(e.id, false);
        self.w.nw = nw;
        match (0..nw).find(|&j| self.w.ids[j].elastic && self.d.slack_of(self.w.ids[j]) == e.id) {
            Some(j) => self.toggle_mode(j),
            // The elastic row left during the step: the slack is implicit again.
            None => true,
        }
    }

    /// Solves `G_W lam = -b_W` (the bounds of `qp`, the QP prepared) and sets `y = -A_W' lam`.
    fn resolve_multipliers(&mut self, qp: &OcpQp<T, NX, NU, N, NC>) {
        self.solve_multipliers(qp);
        self.recompute_y();
    }

    /// Solves `G_W lam = -b_W` (the bounds of `qp`, the QP prepared).
    fn solve_multipliers(&mut self, qp: &OcpQp<T, NX, NU, N, NC>) {
        let (d, w) = (&self.d, &mut self.w);
        let nw = w.nw;
        for j in 0..nw {
            w.lam[j] = -d.bound(qp, w.ids[j], &w.f, &w.x0);
        }
        forward_solve_blocked(&w.lw, &mut w.lam[..nw]);
        backward_solve_blocked(&w.lw, &mut w.lam[..nw]);
    }

    fn recompute_y(&mut self) {
        let n = self.d.nv + self.d.ns;
        for v in self.w.y[..n].iter_mut() {
            *v = T::ZERO;
        }
        for j in 0..self.w.nw {
            let (e, l) = (self.w.ids[j], self.w.lam[j]);
            self.d.row_axpy(-l, e, &mut self.w.y);
        }
    }

    /// Dimension of the space the working set and `e` live in: the inputs and the slack
    /// coordinates of the elastic rows among them.
    fn space_dimension(&self, e: Entry) -> usize {
        let w = &self.w.ids[..self.w.nw];
        let elastic = w.iter().filter(|x| x.elastic).count();
        // A slack's non-negativity row whose elastic row has left brings its own coordinate.
        let is_slack_row = self.d.nv <= e.id && e.id < NZ;
        let orphan = is_slack_row && !w.iter().any(|x| x.elastic && self.d.slack_of(*x) == e.id);
        self.d.nv + elastic + usize::from(e.elastic || orphan)
    }

    /// Switches the mode of the soft row at working-set position `j` and refactors from there.
    fn toggle_mode(&mut self, j: usize) -> bool {
        let e = &mut self.w.ids[j];
        e.elastic = !e.elastic;
        let e = *e;
        if e.elastic {
            // Continuity: the slack coordinate starts where the hard row's multiplier is.
            self.w.y[self.d.slack_of(e)] = self.w.lam[j] * self.d.inv_sqrt_q;
        }
        self.w.gram[j][j] = self.d.dot_entries(e, e);
        self.w.refactor_from(j)
    }

    /// Re-enters the stored working set for the prepared rows (the end of `prepare`: the rows'
    /// Gram matrix and its factor do not depend on `x0`), with zero multipliers; rows that no
    /// longer exist, lost their bound or became dependent are left out.
    fn reenter_working_set(&mut self, qp: &OcpQp<T, NX, NU, N, NC>) {
        let old_n = self.w.nw;
        let old = self.w.ids;
        self.reset_working_set();
        let dep = T::EPSILON * T::lit(DEPENDENCE_EPSILONS);
        for &stored in old.iter().take(old_n) {
            let mut e = stored;
            let valid = if e.id < NZ {
                e.id < self.d.nv
            } else if e.id - NZ < N * (NX + NC) {
                match locate::<NX, N, NZ, NC>(e.id) {
                    Located::State(k, i) => self.d.has_row[k][i],
                    Located::General(k, r) => self.d.has_g[k][r],
                }
            } else {
                false
            };
            if !valid {
                continue;
            }
            // The soft flags may have changed since the working set was stored.
            e.elastic = e.elastic && self.d.is_soft(e);
            if !self.d.has_bound(qp, e) {
                continue;
            }
            self.d.project_row(e);
            let (dd, ee) = self.project(e);
            if self.w.nw < self.space_dimension(e) && dd > dep * ee {
                self.append(e, dd, T::ZERO);
            }
        }
    }

    /// Makes the re-entered working set dual feasible for `x0` (multipliers non-negative,
    /// hard soft rows at most `cap`), removing rows or turning hard rows elastic. False if that
    /// fails (the solve then starts cold).
    fn warm_start_set(&mut self, qp: &OcpQp<T, NX, NU, N, NC>) -> bool {
        let old_n = self.w.nw;
        for _ in 0..WARM_START_ROUNDS * (old_n + 1) {
            self.resolve_multipliers(qp);
            // First the implicit non-negativity rows with negative multipliers (hard rows past
            // `cap` turn elastic), then the most negative multiplier. (An elastic row below
            // `cap` is dual feasible: its negative slack is a primal violation.)
            let cap = self.d.cap;
            let mut switched = false;
            for j in 0..self.w.nw {
                let (e, l) = (self.w.ids[j], self.w.lam[j]);
                if self.d.is_soft(e) && !e.elastic && l > cap {
                    if !self.toggle_mode(j) {
                        return false;
                    }
                    switched = true;
                }
            }
            if switched {
                continue;
            }
            let mut jmin = usize::MAX;
            let mut most = T::ZERO;
            for j in 0..self.w.nw {
                if self.w.lam[j] < most {
                    most = self.w.lam[j];
                    jmin = j;
                }
            }
            if jmin == usize::MAX {
                return true;
            }
            if !self.w.remove(jmin) {
                return false;
            }
        }
        false
    }

    /// The dual iterations, each only if `more()` allows it (the primal trajectory of each
    /// check in `sol`).
    fn iterate(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
        more: &mut dyn FnMut() -> bool,
    ) -> (QpStatus, u32) {
        /// What ends a dual step short of the full step.
        #[derive(Clone, Copy)]
        enum Block {
            /// Working-set row `j`'s multiplier reaches zero: it leaves.
            Drop(usize),
            /// Hard soft working-set row `j`'s multiplier reaches `cap`: it turns elastic.
            Switch(usize),
            /// The entering soft row's multiplier reaches `cap`: it enters elastic.
            Entering,
        }
        let tol = self.settings.tolerance;
        let dep = T::EPSILON * T::lit(DEPENDENCE_EPSILONS);
        let n = self.d.nv + self.d.ns;
        let cap = self.d.cap;
        let mut iters = 0u32;
        loop {
            let (mut e, viol) = self.most_violated(qp, sol);
            // (`viol` is finite or -inf: the data were checked.)
            if viol <= tol {
                return (QpStatus::Solved, iters);
            }
            self.d.project_row(e);
            let mut lam_e = T::ZERO;
            // The working-set position of the row that left in the last step, if one did.
            let mut left = None;
            loop {
                iters += 1;
                if iters > self.settings.max_iterations {
                    return (QpStatus::MaxIterations, iters);
                }
                if !more() {
                    return (QpStatus::Timeout, iters - 1);
                }
                let (dd, ee) = match left {
                    Some(j) => self.project_kept(e, j),
                    None => self.project(e),
                };
                let nw = self.w.nw;
                self.w.p[..nw].copy_from_slice(&self.w.r[..nw]);
                backward_solve_blocked(&self.w.lw, &mut self.w.p[..nw]);
                for v in self.w.z[..n].iter_mut() {
                    *v = T::ZERO;
                }
                self.d.row_axpy(T::ONE, e, &mut self.w.z);
                for j in 0..nw {
                    let (ej, pj) = (self.w.ids[j], self.w.p[j]);
                    self.d.row_axpy(-pj, ej, &mut self.w.z);
                }
                let mut t_p = T::INFINITY;
                let mut block = None;
                for j in 0..nw {
                    let (ej, pj, lj) = (self.w.ids[j], self.w.p[j], self.w.lam[j]);
                    // The multiplier moves by `-t * pj`.
                    // (An elastic row leaves at zero like a hard one; below `cap` its slack
                    // is negative, which `most_violated` finds later.)
                    let (ratio, kind) = if pj > T::ZERO {
                        (lj / pj, Block::Drop(j))
                    } else if pj < T::ZERO && self.d.is_soft(ej) && !ej.elastic {
                        ((cap - lj) / -pj, Block::Switch(j))
                    } else {
                        continue;
                    };
                    if ratio < t_p {
                        t_p = ratio;
                        block = Some(kind);
                    }
                }
                if self.d.is_soft(e) && !e.elastic && cap - lam_e < t_p {
                    t_p = cap - lam_e;
                    block = Some(Block::Entering);
                }
                let independent = nw < self.space_dimension(e) && dd > dep * ee;
                let t_f = if independent {
                    let b = self.d.bound(qp, e, &self.w.f, &self.w.x0);
                    // (Never negative: the violation was judged on the primal trajectory, and
                    // rounding may leave it a hair apart from the `y`-space one.)
                    let t_f = (self.d.row_dot(e, &self.w.y) - b) / dd;
                    if t_f < T::ZERO {
                        T::ZERO
                    } else {
                        t_f
                    }
                } else {
                    T::INFINITY
                };
                if block.is_none() && !independent {
                    return (QpStatus::Infeasible, iters);
                }
                // Rounding may leave a multiplier a hair past its limit: never step backwards.
                let t_p = t_p.max(T::ZERO);
                let t = if t_f <= t_p { t_f } else { t_p };
                if !t.is_finite() {
                    return (QpStatus::NumericalFailure, iters);
                }
                axpy(-t, &self.w.z[..n], &mut self.w.y[..n]);
                for j in 0..nw {
                    let pj = self.w.p[j];
                    self.w.lam[j] -= t * pj;
                }
                lam_e += t;
                if t_f <= t_p {
                    if !self.enter(e, dd, lam_e) {
                        return (QpStatus::NumericalFailure, iters);
                    }
                    break;
                }
                let ok = match block {
                    Some(Block::Drop(j)) => {
                        left = Some(j);
                        self.w.remove(j)
                    }
                    Some(Block::Switch(j)) => {
                        left = None;
                        self.toggle_mode(j)
                    }
                    Some(Block::Entering) => {
                        left = None;
                        e.elastic = true;
                        self.w.y[self.d.slack_of(e)] = lam_e * self.d.inv_sqrt_q;
                        true
                    }
                    None => false,
                };
                if !ok {
                    return (QpStatus::NumericalFailure, iters);
                }
            }
        }
    }

    /// The feedback (see [`OcpQpSolver::feedback_until`]), with the dynamics multipliers
    /// `sol.pi` only if `with_pi`.
    fn feedback_impl(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
        more: &mut dyn FnMut() -> bool,
        with_pi: bool,
    ) -> QpStatus {
        sol.iterations = 0;
        if !x0.iter().all(|x| x.is_finite()) {
            return QpStatus::NonFiniteData;
        }
        if !self.d.prepared {
            return QpStatus::NumericalFailure;
        }
        self.embed(x0);
        // (`prepare` re-entered the stored working set; without warm starts it emptied it.)
        if !self.warm_start_set(qp) {
            self.reset_working_set();
            self.recompute_y();
        }
        let (mut status, iters) = self.iterate(qp, sol, more);
        sol.iterations = iters;
        if status == QpStatus::Timeout {
            // No answer (see `QpStatus::Timeout`): nothing to expand, the working set is kept.
            return status;
        }
        // After dual steps the multipliers (and `y` from them) are solved afresh. Without any
        // (the warm start solved it), the warm start has just done that and the primal
        // trajectory of the check is the one of that `y`.
        if status != QpStatus::Solved || iters > 0 {
            if status == QpStatus::Solved {
                self.resolve_multipliers(qp);
            }
            self.primal(qp, sol);
        }
        self.expand(qp, sol, with_pi);
        if status == QpStatus::Infeasible || status == QpStatus::NumericalFailure {
            // Do not warm start the next solve from a failed working set.
            self.reset_working_set();
            return status;
        }
        // (`x` stands in for `pi` when that is left to the caller: `pi` is finite with it.)
        let rest = if with_pi {
            sol.pi.as_flattened()
        } else {
            sol.x.as_flattened()
        };
        let finite = all_finite(sol.u.as_flattened()) && all_finite(rest);
        if !finite {
            status = QpStatus::NumericalFailure;
            self.reset_working_set();
        }
        status
    }

    /// The primal-dual solution: the primal trajectory ([`Self::primal`]) is in `sol` already;
    /// the working set's multipliers (`sol.pi` only if `with_pi`).
    fn expand(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
        with_pi: bool,
    ) {
        let d = &self.d;
        let w = &mut self.w;
        let nv = d.nv;
        let z = T::ZERO;
        for k in 0..N {
            sol.lam_u[k] = [z; NU];
            sol.lam_x[k] = [z; NX];
            sol.lam_g[k] = [z; NC];
        }
        sol.lam_x_n = [z; NX];
        for j in 0..w.nw {
            let e = w.ids[j];
            let l = if e.upper { w.lam[j] } else { -w.lam[j] };
            if e.id < nv {
                let (k, c) = stage_of::<NU, N>(e.id);
                sol.lam_u[k][c] = l;
            } else if e.id >= NZ {
                match locate::<NX, N, NZ, NC>(e.id) {
                    Located::State(k, i) if k + 1 < N => sol.lam_x[k + 1][i] = l,
                    Located::State(_, i) => sol.lam_x_n[i] = l,
                    Located::General(k, r) => sol.lam_g[k][r] = l,
                }
            }
        }
        if with_pi {
            expand_pi(qp, sol);
        }
    }
}

impl<
        T: Real,
        const NX: usize,
        const NU: usize,
        const N: usize,
        const NZ: usize,
        const NC: usize,
    > OcpQpSolver<T, NX, NU, N, NC> for CondensingActiveSet<T, NX, NU, N, NZ, NC>
{
    fn prepare(&mut self, qp: &OcpQp<T, NX, NU, N, NC>) -> Result<(), QpStatus> {
        if N == 0 {
            return Err(QpStatus::NumericalFailure);
        }
        self.prepare_impl(qp)
    }

    fn feedback(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
    ) -> QpStatus {
        self.feedback_until(qp, x0, sol, &mut || true)
    }

    fn feedback_until(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
        more: &mut dyn FnMut() -> bool,
    ) -> QpStatus {
        self.feedback_impl(qp, x0, sol, more, true)
    }

    /// Leaves `sol.pi` (the backward sweep of the expansion) to the caller.
    fn feedback_primal_until(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
        more: &mut dyn FnMut() -> bool,
    ) -> (QpStatus, bool) {
        (self.feedback_impl(qp, x0, sol, more, false), true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small QP with input bounds, state bounds (one component soft), a general row and some
    /// sides absent; entries from a fixed pseudo-random sequence.
    fn small_qp() -> OcpQp<f64, 2, 1, 5, 1> {
        let mut seed = 7u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut qp = OcpQp::<f64, 2, 1, 5, 1>::new();
        for k in 0..5 {
            qp.a[k] = [
                [1.0 + 0.1 * next(), 0.1],
                [0.1 * next(), 1.0 + 0.1 * next()],
            ];
            qp.b[k] = [[0.1 * next()], [0.1 + 0.05 * next()]];
            qp.c[k] = [0.01 * next(), 0.01 * next()];
            qp.q_mat[k] = [[1.0, 0.0], [0.0, 0.5]];
            qp.r_mat[k] = [[0.1]];
            qp.q_vec[k] = [next(), next()];
            qp.r_vec[k] = [next()];
            qp.lbu[k] = [-0.5 + 0.1 * next()];
            qp.ubu[k] = if k == 2 { [f64::INFINITY] } else { [0.5] };
            qp.lbx[k] = [-1.0, -0.3];
            qp.ubx[k] = [1.0, if k == 3 { f64::INFINITY } else { 0.3 }];
            qp.c_mat[k] = [[next(), next()]];
            qp.d_mat[k] = [[next()]];
            qp.lg[k] = [-0.4];
            qp.ug[k] = if k == 1 { [f64::INFINITY] } else { [0.4] };
        }
        qp.q_mat_n = [[2.0, 0.0], [0.0, 1.0]];
        qp.lbx_n = [-1.0, -0.2];
        qp.ubx_n = [1.0, 0.2];
        qp.soft = [false, true];
        qp.soft_linear = 1.0;
        qp.soft_quadratic = 10.0;
        qp
    }

    /// A state row solved when it enters (`project_row`) is the row `prepare` would have solved
    /// with all the others in blocks, bit for bit.
    #[test]
    fn rows_projected_on_entry_equal_the_blocked_solve() {
        let qp = small_qp();
        let mut s = CondensingActiveSet::<f64, 2, 1, 5, 10, 1>::new(QpSettings::default());
        assert!(s.prepare(&qp).is_ok());
        let mut all = s.d.srow;
        solve_rows_blocked(&s.d.l, &mut all, &s.d.has_row, row_start::<1, 5>, s.d.nv);
        let mut compared = 0;
        for k in 0..5 {
            for i in 0..2 {
                if !s.d.has_row[k][i] {
                    continue;
                }
                assert!(!s.d.projected[k][i]);
                s.d.project_row(Entry::hard(10 + k * 2 + i, true));
                assert!(s.d.projected[k][i]);
                for (a, b) in s.d.srow[k][i].iter().zip(&all[k][i]) {
                    assert_eq!(a.to_bits(), b.to_bits(), "row ({k}, {i})");
                }
                compared += 1;
            }
        }
        assert!(compared >= 5, "only {compared} rows bounded");
        // The columns of `L^{-1}`, solved on entry, against all of them in blocks.
        let mut all = s.d.linv;
        crate::qp::blocked::inverse_blocked(&s.d.l, &mut all, s.d.nv);
        for c in 0..s.d.nv {
            assert_eq!(s.d.linv[c][c], 0.0, "column {c} solved before it entered");
            s.d.project_row(Entry::hard(c, c % 2 == 0));
            for (a, b) in s.d.linv[c].iter().zip(&all[c]) {
                assert_eq!(a.to_bits(), b.to_bits(), "column {c}");
            }
        }
    }

    /// Removing a working-set row keeps the factor's columns before it (moved up) and
    /// refactors the rest: the factor a full refactorisation gives, bit for bit, wherever the
    /// row was; so does a changed diagonal entry (a mode switch).
    #[test]
    fn partial_refactorisations_equal_full_ones() {
        const M: usize = 7;
        for j in 0..M {
            let mut w = Work::<f64, 2, 1, 5, 10, 1>::new();
            w.nw = M;
            for r in 0..M {
                w.ids[r] = Entry::hard(r, true);
                for c in 0..=r {
                    // A Gram matrix of vectors with entries of mixed signs (positive definite).
                    let v =
                        |i: usize, q: usize| ((i * 5 + q * 3) % 7) as f64 - 2.9 + 0.1 * q as f64;
                    w.gram[r][c] = (0..M).map(|q| v(r, q) * v(c, q)).sum::<f64>()
                        + if r == c { 0.3 } else { 0.0 };
                }
            }
            assert!(w.refactor_from(0));
            let mut switched = w.clone();
            switched.gram[j][j] += 0.7;
            assert!(switched.refactor_from(j));
            assert!(w.remove(j));
            for (partial, n) in [(&mut w, M - 1), (&mut switched, M)] {
                let mut full = partial.clone();
                assert!(full.refactor_from(0));
                for r in 0..n {
                    for c in 0..=r {
                        assert_eq!(
                            partial.lw[r][c].to_bits(),
                            full.lw[r][c].to_bits(),
                            "{j} {r} {c}"
                        );
                    }
                }
            }
        }
    }

    /// After a working-set row leaves, the kept projection of the entering row
    /// (`project_kept`) is the full one (`project`), bit for bit, wherever the row was.
    #[test]
    fn kept_projections_equal_full_ones() {
        let qp = small_qp();
        // Two inputs and two state rows (of the 5 dimensions); the entering row another state
        // row.
        let rows = [
            Entry::hard(pos::<1, 5>(0, 0), true),
            Entry::hard(10 + 2, false),
            Entry::hard(pos::<1, 5>(3, 0), false),
            Entry::hard(10 + 2 * 2 + 1, true),
        ];
        let entering = Entry::hard(10 + 3 * 2, true);
        for j in 0..rows.len() {
            let mut s = CondensingActiveSet::<f64, 2, 1, 5, 10, 1>::new(QpSettings::default());
            s.warm_start = false;
            assert!(s.prepare(&qp).is_ok());
            for e in rows {
                s.d.project_row(e);
                let (dd, _) = s.project(e);
                assert!(dd > 0.0);
                s.append(e, dd, 0.0);
            }
            assert_eq!(s.w.nw, rows.len());
            s.d.project_row(entering);
            s.project(entering);
            let mut full = s.clone();
            assert!(s.w.remove(j) && full.w.remove(j));
            let (dd, ee) = s.project_kept(entering, j);
            let (dd_full, ee_full) = full.project(entering);
            assert_eq!(
                (dd.to_bits(), ee.to_bits()),
                (dd_full.to_bits(), ee_full.to_bits())
            );
            for i in 0..s.w.nw {
                assert_eq!(s.w.g[i].to_bits(), full.w.g[i].to_bits(), "{j} {i}");
                assert_eq!(s.w.r[i].to_bits(), full.w.r[i].to_bits(), "{j} {i}");
            }
        }
    }

    /// The primal-space check judges what the `y`-space rows say: for every row with a finite
    /// side and any `y`, `m' y - b(x0)` equals the row's primal value at `v = L^{-T} (y - f)`
    /// minus its bound (to rounding).
    #[test]
    fn primal_violations_equal_the_y_space_ones() {
        let qp = small_qp();
        let mut s = CondensingActiveSet::<f64, 2, 1, 5, 10, 1>::new(QpSettings::default());
        assert!(s.prepare(&qp).is_ok());
        s.embed(&[0.3, -0.2]);
        let mut sol = OcpQpSolution::new();
        let mut checked = 0;
        for trial in 0..3 {
            for r in 0..s.d.nv {
                s.w.y[r] = 0.3 * (r as f64 + trial as f64).sin();
            }
            s.primal(&qp, &mut sol);
            let mut rows = [(0, 0.0, 0.0, 0.0); 5 * (1 + 2 + 1)];
            let mut n = 0;
            for k in 0..5 {
                // Input `u_k`, the state rows of node `k + 1`, the general row of stage `k`.
                let id = pos::<1, 5>(k, 0);
                rows[n] = (id, sol.u[k][0], qp.lbu[k][0], qp.ubu[k][0]);
                n += 1;
                let (lb, ub) = node_bounds(&qp, k + 1);
                let x = if k + 1 < 5 { sol.x[k + 1] } else { sol.x_n };
                for i in 0..2 {
                    rows[n] = (10 + k * 2 + i, x[i], lb[i], ub[i]);
                    n += 1;
                }
                let g = dot(&qp.c_mat[k][0], &sol.x[k]) + qp.d_mat[k][0][0] * sol.u[k][0];
                rows[n] = (10 + 5 * 2 + k, g, qp.lg[k][0], qp.ug[k][0]);
                n += 1;
            }
            for &(id, val, lb, ub) in &rows[..n] {
                for (upper, bound) in [(true, ub), (false, lb)] {
                    if !bound.is_finite() {
                        continue;
                    }
                    let e = Entry::hard(id, upper);
                    s.d.project_row(e);
                    let y_space = s.d.row_dot(e, &s.w.y) - s.d.bound(&qp, e, &s.w.f, &s.w.x0);
                    let primal = if upper { val - bound } else { bound - val };
                    assert!(
                        (y_space - primal).abs() < 1e-12,
                        "row {id} upper {upper}: {y_space} vs {primal}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 3 * 5 * 5, "only {checked} sides checked");
    }
}
