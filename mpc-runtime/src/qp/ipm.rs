//! Partial condensing and a Riccati-based primal-dual interior-point method (HPIPM's approach).
//!
//! # Partial condensing
//!
//! [`OcpQpSolver::prepare`] groups the `N` stages into blocks of
//! [`RiccatiIpm::block_size`] stages (1 = no condensing, `N` = full condensing). A block has the
//! state at its first node and the inputs of its stages as variables; the states inside it are
//! eliminated (`x_j = Phi_j x_b + Gamma_j u_b + phi_j`), so their bounds become general
//! constraints of the block, and so do the QP's general rows `C_k x_k + D_k u_k`. Larger blocks
//! mean fewer, denser stages: fewer Riccati steps, larger Cholesky factors.
//!
//! # Interior point
//!
//! Every finite bound side `sigma d'z <= b` gets a slack `t >= 0` and a multiplier `lam >= 0`
//! (soft sides also the slack `s >= 0` of the penalty and its multiplier `eta >= 0`). Each
//! iteration eliminates the inequality variables (adding `D' Sigma D` to the Hessian) and solves
//! the remaining equality-constrained LQ problem by a backward Riccati recursion on the blocks,
//! factorised once and solved twice: Mehrotra's predictor and corrector. [`IpmMode::Speed`] uses
//! a fraction-to-boundary factor of 0.995 and no regularisation; [`IpmMode::Robust`] starts more
//! conservatively (0.9, growing towards 1 as `mu` falls), keeps the centring parameter away from
//! zero while steps are short, and retries a failed factorisation with a diagonal
//! regularisation. When the iterations do not converge, the normalised dual iterate is tested as
//! a Farkas certificate, so primal infeasibility is reported as [`QpStatus::Infeasible`].
//!
//! Once the average complementarity is small, an active-set polish (the active set the interior
//! point identified, solved exactly by augmented-Lagrangian refinement on the same Riccati
//! recursion) gives the exact solution and multipliers; it is kept only if it passes a KKT check.

// Index loops mirror the matrix formulas of the Riccati recursion.
#![allow(clippy::needless_range_loop)]

use super::common::{check_data, expand_states_and_pi, node_bounds};
use super::dense::{cholesky, dot};
use super::{IpmMode, OcpQp, OcpQpSolution, OcpQpSolver, QpSettings, QpStatus};
use crate::real::Real;

/// Fraction-to-boundary factor of [`IpmMode::Speed`].
const TAU_SPEED: f64 = 0.995;
/// Initial fraction-to-boundary factor of [`IpmMode::Robust`].
const TAU_ROBUST: f64 = 0.9;
/// Smallest centring parameter of [`IpmMode::Robust`] after a short step.
const SIGMA_MIN_ROBUST: f64 = 0.1;
/// A step shorter than this counts as short (robust mode).
const SHORT_STEP: f64 = 0.1;
/// Relative diagonal regularisation of a retried factorisation (robust mode).
const REGULARISATION: f64 = 1e-10;
/// Initial slack and multiplier value.
const INITIAL_SLACK: f64 = 1.0;
/// The polish is tried once the average complementarity is below this.
const POLISH_MU: f64 = 1e-6;
/// Augmented-Lagrangian refinements of a polish.
const POLISH_ITERATIONS: usize = 12;
/// Augmented-Lagrangian penalty of the polish: large enough for fast multiplier convergence.
const POLISH_PENALTY: f64 = 1e4;
/// The penalty is also capped at this fraction of `tolerance / eps`, so that the rounding of the
/// multiplier updates stays below the tolerance.
const POLISH_ROUNDING: f64 = 0.1;
/// The polish stops when the active constraints hold to this fraction of the tolerance.
const POLISH_FEASIBILITY: f64 = 1e-2;
/// Multipliers above this are tested as an infeasibility certificate during the iterations.
const DUAL_DIVERGENCE: f64 = 1e8;
/// The polish gives up when two refinement steps do not shrink the residuals by this factor.
const POLISH_CONTRACTION: f64 = 0.5;
/// Floor of the polish target, in machine epsilons (matters for `f32`).
const POLISH_EPSILONS: f64 = 10.0;
/// Tolerance of the Farkas certificate test (relative to the normalised duals).
const CERTIFICATE_TOL: f64 = 1e-7;

/// Adds the eliminated curvature `sg d d'` of a general row `d = (dx, du)` of a block to its
/// `Q~` (`qt`), `S~` (`st`, `m x NX` packed) and `R~` (`rt`, `m x m` packed).
#[inline(always)]
fn add_curvature<T: Real, const NX: usize>(
    qt: &mut [[T; NX]; NX],
    st: &mut [T],
    rt: &mut [T],
    m: usize,
    sg: T,
    (dx, du): (&[T; NX], &[T]),
) {
    for a in 0..NX {
        for c in 0..NX {
            qt[a][c] += sg * dx[a] * dx[c];
        }
    }
    for a in 0..du.len() {
        let f = sg * du[a];
        for c in 0..NX {
            st[a * NX + c] += f * dx[c];
        }
        for c in 0..du.len() {
            rt[a * m + c] += f * du[c];
        }
    }
}

/// Interior-point variables of one bound side.
#[derive(Clone, Copy, Debug)]
struct Side<T> {
    /// Side present (finite bound).
    on: bool,
    t: T,
    lam: T,
    /// Soft-penalty slack and its multiplier (used when the row is soft).
    s: T,
    eta: T,
    /// Residual `sigma d'z + t - s - b`.
    rd: T,
    /// Eliminated quantities: `Sigma` and `rho`, and the soft-slack helpers.
    sig: T,
    rho: T,
    qhat: T,
    rshat: T,
    dt: T,
    dlam: T,
    ds: T,
    deta: T,
    /// Right-hand sides of the complementarity equations.
    rm: T,
    rms: T,
    /// Role in the active-set polish.
    act: Act,
    /// Multiplier saved before a polish.
    saved: T,
}

/// Role of a bound side in the active-set polish.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Act {
    /// Inactive: multiplier zero.
    Off,
    /// Active as an equality (hard, or soft at its bound with an unused slack).
    Equal,
    /// Soft and violated: an exact quadratic penalty.
    Penalty,
}

impl<T: Real> Side<T> {
    fn new() -> Self {
        let z = T::ZERO;
        Self {
            on: false,
            t: z,
            lam: z,
            s: z,
            eta: z,
            rd: z,
            sig: z,
            rho: z,
            qhat: z,
            rshat: z,
            dt: z,
            dlam: z,
            ds: z,
            deta: z,
            rm: z,
            rms: z,
            act: Act::Off,
            saved: z,
        }
    }
}

/// A two-sided bound row: `lo <= d'z + offset <= hi`.
#[derive(Clone, Copy, Debug)]
struct Row<T> {
    soft: bool,
    lo: T,
    hi: T,
    /// Value of `d'z + offset` at the iterate, and `d' dz` of the step.
    v: T,
    dv: T,
    side: [Side<T>; 2],
}

impl<T: Real> Row<T> {
    fn new() -> Self {
        let z = T::ZERO;
        Self {
            soft: false,
            lo: z,
            hi: z,
            v: z,
            dv: z,
            side: [Side::new(); 2],
        }
    }
    /// A fresh row `lo <= . <= hi` with a side for each finite bound.
    fn bounded(lo: T, hi: T, soft: bool) -> Self {
        let mut r = Self::new();
        r.lo = lo;
        r.hi = hi;
        r.side[0].on = hi.is_finite();
        r.side[1].on = lo.is_finite();
        r.soft = soft;
        r
    }

    /// Signed multiplier `lam_upper - lam_lower`.
    fn signed(&self) -> T {
        let mut l = T::ZERO;
        if self.side[0].on {
            l += self.side[0].lam;
        }
        if self.side[1].on {
            l -= self.side[1].lam;
        }
        l
    }
    /// The eliminated curvature and signed right-hand side of the row.
    fn sig_rho(&self) -> (T, T) {
        let (mut sg, mut rh) = (T::ZERO, T::ZERO);
        if self.side[0].on {
            sg += self.side[0].sig;
            rh += self.side[0].rho;
        }
        if self.side[1].on {
            sg += self.side[1].sig;
            rh -= self.side[1].rho;
        }
        (sg, rh)
    }
}

/// Partially condensed Riccati interior-point solver.
#[derive(Clone)]
pub struct RiccatiIpm<T, const NX: usize, const NU: usize, const N: usize, const NC: usize = 0> {
    /// Tolerance, iteration limit and mode.
    pub settings: QpSettings<T>,
    /// Stages per partial-condensing block (clamped to `1..=N`; read by `prepare`).
    pub block_size: usize,
    /// Finish with an active-set polish (exact active-set solution and multipliers).
    pub polish: bool,
    prepared: bool,
    polish_iterations: u32,
    polish_attempts: u32,
    nb: usize,
    /// First stage of each block (`start[nb] = N` is implied).
    start: [usize; N],
    /// Block of each node `j` (`0..N`), and whether `j` starts its block.
    node_block: [usize; N],
    /// Offsets of block `b` into the packed `m`-vector and `m x m` buffers.
    off_m: [usize; N],
    off_mm: [usize; N],
    // Condensed block data.
    abar: [[[T; NX]; NX]; N],
    cbar: [[T; NX]; N],
    qbar: [[[T; NX]; NX]; N],
    qvbar: [[T; NX]; N],
    /// `B_b'` (`m x NX`), `S_b` (`m x NX`), packed.
    bbar_t: [[[T; NX]; NU]; N],
    sbar: [[[T; NX]; NU]; N],
    /// `R_b` (`m x m`), packed.
    rbar: [[[[T; NU]; N]; NU]; N],
    rvbar: [[T; NU]; N],
    /// Node maps inside blocks: `x_j = Phi_j x_b + Gamma_j u_b + phi_j` (`Gamma_j` rows of length `m_b`).
    phi: [[[T; NX]; NX]; N],
    gam: [[[[T; NU]; N]; NX]; N],
    phic: [[T; NX]; N],
    // Bound rows.
    urow: [[Row<T>; NU]; N],
    /// State rows of nodes `1..=N` (index `j - 1`).
    xrow: [[Row<T>; NX]; N],
    /// General rows of stages `0..N`, and their coefficients in the block variables of their
    /// stage's block `b`: `C_k Phi_k` (on `x_b`), `C_k Gamma_k + D_k E_k` (on `u_b`, the first
    /// `(k - k0 + 1) NU` entries) and the offset `C_k phi_k`.
    grow: [[Row<T>; NC]; N],
    gdx: [[[T; NX]; NC]; N],
    gdu: [[[[T; NU]; N]; NC]; N],
    goff: [[T; NC]; N],
    soft_l: T,
    soft_q: T,
    // Iterate: block states (`x_b`, `b < nb`, plus the terminal), inputs, dynamics multipliers.
    xb: [[T; NX]; N],
    xt: [T; NX],
    u: [[T; NU]; N],
    pi: [[T; NX]; N],
    dxb: [[T; NX]; N],
    dxt: [T; NX],
    du: [[T; NU]; N],
    dpi: [[T; NX]; N],
    // Residuals.
    rx: [[T; NX]; N],
    rxt: [T; NX],
    ru: [[T; NU]; N],
    rb: [[T; NX]; N],
    // Riccati workspace.
    /// `P_{b+1}` for block `b`.
    p: [[[T; NX]; NX]; N],
    pv: [[T; NX]; N],
    lfac: [[[[T; NU]; N]; NU]; N],
    yfac: [[[T; NX]; NU]; N],
    wv: [[T; NU]; N],
    gx: [[T; NX]; N],
    gxt: [T; NX],
    gu: [[T; NU]; N],
    st: [[[T; NX]; NU]; N],
    rt: [[[[T; NU]; N]; NU]; N],
}

impl<T: Real, const NX: usize, const NU: usize, const N: usize, const NC: usize> Default
    for RiccatiIpm<T, NX, NU, N, NC>
{
    fn default() -> Self {
        Self::new(QpSettings::default(), 1)
    }
}

impl<T: Real, const NX: usize, const NU: usize, const N: usize, const NC: usize>
    RiccatiIpm<T, NX, NU, N, NC>
{
    /// A solver with the given settings and partial-condensing block size.
    pub fn new(settings: QpSettings<T>, block_size: usize) -> Self {
        let z = T::ZERO;
        Self {
            settings,
            block_size,
            polish: true,
            prepared: false,
            polish_iterations: 0,
            polish_attempts: 0,
            nb: 0,
            start: [0; N],
            node_block: [0; N],
            off_m: [0; N],
            off_mm: [0; N],
            abar: [[[z; NX]; NX]; N],
            cbar: [[z; NX]; N],
            qbar: [[[z; NX]; NX]; N],
            qvbar: [[z; NX]; N],
            bbar_t: [[[z; NX]; NU]; N],
            sbar: [[[z; NX]; NU]; N],
            rbar: [[[[z; NU]; N]; NU]; N],
            rvbar: [[z; NU]; N],
            phi: [[[z; NX]; NX]; N],
            gam: [[[[z; NU]; N]; NX]; N],
            phic: [[z; NX]; N],
            urow: [[Row::new(); NU]; N],
            xrow: [[Row::new(); NX]; N],
            grow: [[Row::new(); NC]; N],
            gdx: [[[z; NX]; NC]; N],
            gdu: [[[[z; NU]; N]; NC]; N],
            goff: [[z; NC]; N],
            soft_l: z,
            soft_q: z,
            xb: [[z; NX]; N],
            xt: [z; NX],
            u: [[z; NU]; N],
            pi: [[z; NX]; N],
            dxb: [[z; NX]; N],
            dxt: [z; NX],
            du: [[z; NU]; N],
            dpi: [[z; NX]; N],
            rx: [[z; NX]; N],
            rxt: [z; NX],
            ru: [[z; NU]; N],
            rb: [[z; NX]; N],
            p: [[[z; NX]; NX]; N],
            pv: [[z; NX]; N],
            lfac: [[[[z; NU]; N]; NU]; N],
            yfac: [[[z; NX]; NU]; N],
            wv: [[z; NU]; N],
            gx: [[z; NX]; N],
            gxt: [z; NX],
            gu: [[z; NU]; N],
            st: [[[z; NX]; NU]; N],
            rt: [[[[z; NU]; N]; NU]; N],
        }
    }

    /// Refinement steps of the last active-set polish.
    pub fn polish_iterations(&self) -> u32 {
        self.polish_iterations
    }

    /// Active-set polishes tried in the last solve.
    pub fn polish_attempts(&self) -> u32 {
        self.polish_attempts
    }

    /// Number of blocks of the prepared problem.
    pub fn block_count(&self) -> usize {
        self.nb
    }

    #[inline(always)]
    fn bend(&self, b: usize) -> usize {
        if b + 1 < self.nb {
            self.start[b + 1]
        } else {
            N
        }
    }

    #[inline(always)]
    fn m(&self, b: usize) -> usize {
        (self.bend(b) - self.start[b]) * NU
    }

    fn prepare_impl(&mut self, qp: &OcpQp<T, NX, NU, N, NC>) -> Result<(), QpStatus> {
        self.prepared = false;
        check_data(qp)?;
        let z = T::ZERO;
        let bs = self.block_size.clamp(1, N);
        let nb = N.div_ceil(bs);
        self.nb = nb;
        let (mut om, mut omm) = (0, 0);
        for b in 0..nb {
            self.start[b] = b * bs;
        }
        for b in 0..nb {
            self.off_m[b] = om;
            self.off_mm[b] = omm;
            let m = self.m(b);
            om += m;
            omm += m * m;
        }
        for j in 0..N {
            self.node_block[j] = j / bs;
        }
        // Condense each block.
        for b in 0..nb {
            let (k0, k1, m) = (self.start[b], self.bend(b), self.m(b));
            let (om, omm) = (self.off_m[b], self.off_mm[b]);
            let mut qb = [[z; NX]; NX];
            let mut qv = [z; NX];
            {
                let sb =
                    &mut self.sbar.as_flattened_mut().as_flattened_mut()[om * NX..(om + m) * NX];
                for v in sb.iter_mut() {
                    *v = z;
                }
            }
            {
                let rb = &mut self
                    .rbar
                    .as_flattened_mut()
                    .as_flattened_mut()
                    .as_flattened_mut()[omm..omm + m * m];
                for v in rb.iter_mut() {
                    *v = z;
                }
            }
            for v in self.rvbar.as_flattened_mut()[om..om + m].iter_mut() {
                *v = z;
            }
            // Node k0: identity map.
            for i in 0..NX {
                for jj in 0..NX {
                    self.phi[k0][i][jj] = if i == jj { T::ONE } else { z };
                }
                self.phic[k0][i] = z;
                for v in self.gam[k0][i].as_flattened_mut()[..m].iter_mut() {
                    *v = z;
                }
            }
            for k in k0..k1 {
                let loc = (k - k0) * NU;
                // Cost of stage k in block variables.
                let phik = self.phi[k];
                let phick = self.phic[k];
                let gk = self.gam[k];
                let g = |i: usize, c: usize| gk[i].as_flattened()[c];
                // General rows of stage k in block variables.
                for r in 0..NC {
                    let cr = &qp.c_mat[k][r];
                    for jj in 0..NX {
                        let mut s = z;
                        for l in 0..NX {
                            s += cr[l] * phik[l][jj];
                        }
                        self.gdx[k][r][jj] = s;
                    }
                    self.goff[k][r] = dot(cr, &phick);
                    let du = self.gdu[k][r].as_flattened_mut();
                    for c in 0..loc {
                        let mut s = z;
                        for l in 0..NX {
                            s += cr[l] * g(l, c);
                        }
                        du[c] = s;
                    }
                    du[loc..loc + NU].copy_from_slice(&qp.d_mat[k][r]);
                }
                let mut qphi = [[z; NX]; NX]; // Q_k Phi_k
                for i in 0..NX {
                    for jj in 0..NX {
                        let mut s = z;
                        for l in 0..NX {
                            s += qp.q_mat[k][i][l] * phik[l][jj];
                        }
                        qphi[i][jj] = s;
                    }
                }
                // Gradient of stage k at the block's zero: w = Q_k phi_k + q_k (x part), S_k phi_k + r_k (u part).
                let mut wq = [z; NX];
                for i in 0..NX {
                    wq[i] = dot(&qp.q_mat[k][i], &phick) + qp.q_vec[k][i];
                }
                let mut wr = [z; NU];
                for r in 0..NU {
                    wr[r] = dot(&qp.s_mat[k][r], &phick) + qp.r_vec[k][r];
                }
                for i in 0..NX {
                    for jj in 0..NX {
                        let mut s = z;
                        for l in 0..NX {
                            s += phik[l][i] * qphi[l][jj];
                        }
                        qb[i][jj] += s;
                    }
                    let mut s = z;
                    for l in 0..NX {
                        s += phik[l][i] * wq[l];
                    }
                    qv[i] += s;
                }
                // The cross term (E u)' S (Phi x + Gamma u + phi) feeds S_bar, R_bar and r_bar.
                let sb =
                    &mut self.sbar.as_flattened_mut().as_flattened_mut()[om * NX..(om + m) * NX];
                let rb = &mut self
                    .rbar
                    .as_flattened_mut()
                    .as_flattened_mut()
                    .as_flattened_mut()[omm..omm + m * m];
                let rv = &mut self.rvbar.as_flattened_mut()[om..om + m];
                for c in 0..m {
                    // S_bar[c][:] += Gamma_k[:, c]' Q Phi + (E' S Phi)[c]
                    for jj in 0..NX {
                        let mut s = z;
                        for l in 0..NX {
                            s += g(l, c) * qphi[l][jj];
                        }
                        sb[c * NX + jj] += s;
                    }
                    let mut s = z;
                    for l in 0..NX {
                        s += g(l, c) * wq[l];
                    }
                    rv[c] += s;
                }
                for r in 0..NU {
                    let c = loc + r;
                    for jj in 0..NX {
                        let mut s = z;
                        for l in 0..NX {
                            s += qp.s_mat[k][r][l] * phik[l][jj];
                        }
                        sb[c * NX + jj] += s;
                    }
                    rv[c] += wr[r];
                }
                // R_bar += Gamma' Q Gamma + E' S Gamma + Gamma' S' E + E' R E.
                for c1 in 0..loc {
                    let mut qgc = [z; NX];
                    for i in 0..NX {
                        let mut s = z;
                        for l in 0..NX {
                            s += qp.q_mat[k][i][l] * g(l, c1);
                        }
                        qgc[i] = s;
                    }
                    for c2 in 0..loc {
                        let mut s = z;
                        for l in 0..NX {
                            s += g(l, c2) * qgc[l];
                        }
                        rb[c2 * m + c1] += s;
                    }
                    for r in 0..NU {
                        let mut s = z;
                        for l in 0..NX {
                            s += qp.s_mat[k][r][l] * g(l, c1);
                        }
                        rb[(loc + r) * m + c1] += s;
                        rb[c1 * m + loc + r] += s;
                    }
                }
                for r in 0..NU {
                    for c in 0..NU {
                        rb[(loc + r) * m + loc + c] += qp.r_mat[k][r][c];
                    }
                }
                // Propagate to node k + 1.
                let a = &qp.a[k];
                let mut nphi = [[z; NX]; NX];
                let mut nphic = [z; NX];
                for i in 0..NX {
                    for jj in 0..NX {
                        let mut s = z;
                        for l in 0..NX {
                            s += a[i][l] * phik[l][jj];
                        }
                        nphi[i][jj] = s;
                    }
                    nphic[i] = dot(&a[i], &phick) + qp.c[k][i];
                }
                let mut ng = [[[z; NU]; N]; NX];
                for i in 0..NX {
                    let row = ng[i].as_flattened_mut();
                    for c in 0..loc {
                        let mut s = z;
                        for l in 0..NX {
                            s += a[i][l] * g(l, c);
                        }
                        row[c] = s;
                    }
                    row[loc..loc + NU].copy_from_slice(&qp.b[k][i]);
                }
                if k + 1 < k1 {
                    self.phi[k + 1] = nphi;
                    self.phic[k + 1] = nphic;
                    self.gam[k + 1] = ng;
                } else {
                    self.abar[b] = nphi;
                    self.cbar[b] = nphic;
                    let bt = &mut self.bbar_t.as_flattened_mut().as_flattened_mut()
                        [om * NX..(om + m) * NX];
                    for c in 0..m {
                        for i in 0..NX {
                            bt[c * NX + i] = ng[i].as_flattened()[c];
                        }
                    }
                }
            }
            self.qbar[b] = qb;
            self.qvbar[b] = qv;
        }
        // Bound rows.
        for k in 0..N {
            for c in 0..NU {
                self.urow[k][c] = Row::bounded(qp.lbu[k][c], qp.ubu[k][c], false);
            }
        }
        for j in 1..=N {
            let (lb, ub) = node_bounds(qp, j);
            for i in 0..NX {
                self.xrow[j - 1][i] = Row::bounded(lb[i], ub[i], qp.soft[i]);
            }
        }
        for k in 0..N {
            for c in 0..NC {
                self.grow[k][c] = Row::bounded(qp.lg[k][c], qp.ug[k][c], qp.soft_g[c]);
            }
        }
        self.soft_l = qp.soft_linear;
        // A negative curvature would make the QP unbounded in the slack; treat it as zero.
        self.soft_q = qp.soft_quadratic.max(T::ZERO);
        self.prepared = true;
        Ok(())
    }

    /// Whether node `j` (`1..=N`) is a block state (first node of a block, or the terminal).
    #[inline(always)]
    fn is_block_state(&self, j: usize) -> bool {
        j == N || self.start[self.node_block[j]] == j
    }

    /// Value of state `i` at node `j` (`1..=N`) from block variables `xb`, `xt`, `u`.
    fn node_value(
        &self,
        j: usize,
        i: usize,
        xb: &[[T; NX]; N],
        xt: &[T; NX],
        u: &[[T; NU]; N],
    ) -> T {
        if j == N {
            return xt[i];
        }
        let b = self.node_block[j];
        if self.start[b] == j {
            return xb[b][i];
        }
        let k0 = self.start[b];
        let m = (j - k0) * NU;
        dot(&self.phi[j][i], &xb[b])
            + dot(
                &self.gam[j][i].as_flattened()[..m],
                &u[k0..].as_flattened()[..m],
            )
    }

    /// The block of stage `k` and the number of its block inputs a general row of `k` reads.
    #[inline(always)]
    fn general_span(&self, k: usize) -> (usize, usize) {
        let b = self.node_block[k];
        (b, (k - self.start[b] + 1) * NU)
    }

    /// Adds `f * (coefficients of general row (k, r))` to `gx` (on `x_b`, unless `b = 0`: `x_0`
    /// is fixed) and `gu` (on `u_b`): the row's `D' lam` or `D' rho`.
    fn add_general(
        gx: &mut [[T; NX]; N],
        gu: &mut [[T; NU]; N],
        (b, mk, om): (usize, usize, usize),
        (dx, du): (&[T; NX], &[T]),
        f: T,
    ) {
        if b > 0 {
            for a in 0..NX {
                gx[b][a] += f * dx[a];
            }
        }
        let gu = &mut gu.as_flattened_mut()[om..om + mk];
        for c in 0..mk {
            gu[c] += f * du[c];
        }
    }

    /// Constraint values `v` (or `dv` for a step) of every row.
    fn row_values(&mut self, step: bool) {
        let (xb, xt, u) = if step {
            (self.dxb, self.dxt, self.du)
        } else {
            (self.xb, self.xt, self.u)
        };
        for k in 0..N {
            for c in 0..NU {
                if step {
                    self.urow[k][c].dv = u[k][c];
                } else {
                    self.urow[k][c].v = u[k][c];
                }
            }
        }
        for j in 1..=N {
            for i in 0..NX {
                let mut v = self.node_value(j, i, &xb, &xt, &u);
                if step {
                    self.xrow[j - 1][i].dv = v;
                } else {
                    if !self.is_block_state(j) {
                        v += self.phic[j][i];
                    }
                    self.xrow[j - 1][i].v = v;
                }
            }
        }
        for k in 0..N {
            let (b, mk) = self.general_span(k);
            let uk = &u[self.start[b]..].as_flattened()[..mk];
            for r in 0..NC {
                let v =
                    dot(&self.gdx[k][r], &xb[b]) + dot(&self.gdu[k][r].as_flattened()[..mk], uk);
                if step {
                    self.grow[k][r].dv = v;
                } else {
                    self.grow[k][r].v = v + self.goff[k][r];
                }
            }
        }
    }

    fn for_each_row(&mut self, mut f: impl FnMut(&mut Row<T>)) {
        for r in self.urow.as_flattened_mut() {
            f(r);
        }
        for r in self.xrow.as_flattened_mut() {
            f(r);
        }
        for r in self.grow.as_flattened_mut() {
            f(r);
        }
    }

    /// Initial point.
    fn initialise(&mut self, x0: &[T; NX]) {
        let z = T::ZERO;
        let one = T::lit(INITIAL_SLACK);
        self.xb = [[z; NX]; N];
        self.xb[0] = *x0;
        self.xt = [z; NX];
        self.u = [[z; NU]; N];
        self.pi = [[z; NX]; N];
        self.row_values(false);
        self.for_each_row(|r| {
            let soft = r.soft;
            let (v, lo, hi) = (r.v, r.lo, r.hi);
            for (s, side) in r.side.iter_mut().enumerate() {
                if !side.on {
                    continue;
                }
                let gap = if s == 0 { hi - v } else { v - lo };
                side.t = gap.max(one);
                side.lam = one;
                if soft {
                    side.s = one;
                    side.eta = one;
                }
            }
        });
    }

    /// Stationarity and dynamics residuals at the iterate (`with_cost = false` gives the
    /// homogeneous part used by the infeasibility certificate). Returns the largest entry.
    fn residuals(&mut self, qp: &OcpQp<T, NX, NU, N, NC>, x0: &[T; NX], with_cost: bool) -> T {
        let z = T::ZERO;
        let nb = self.nb;
        let mut worst = z;
        for b in 0..nb {
            let (k0, m) = (self.start[b], self.m(b));
            let (om, omm) = (self.off_m[b], self.off_mm[b]);
            let sb = &self.sbar.as_flattened().as_flattened()[om * NX..(om + m) * NX];
            let rbm = &self.rbar.as_flattened().as_flattened().as_flattened()[omm..omm + m * m];
            let bt = &self.bbar_t.as_flattened().as_flattened()[om * NX..(om + m) * NX];
            let rv = &self.rvbar.as_flattened()[om..om + m];
            let x = if b == 0 { *x0 } else { self.xb[b] };
            let ub = &self.u.as_flattened()[om..om + m];
            let _ = k0;
            // x-stationarity (not for block 0, whose state is fixed).
            if b > 0 {
                for i in 0..NX {
                    let mut s = -self.pi[b - 1][i];
                    for l in 0..NX {
                        s += self.abar[b][l][i] * self.pi[b][l];
                    }
                    if with_cost {
                        s += dot(&self.qbar[b][i], &x) + self.qvbar[b][i];
                        for c in 0..m {
                            s += sb[c * NX + i] * ub[c];
                        }
                    }
                    s += self.xrow[self.start[b] - 1][i].signed();
                    self.rx[b][i] = s;
                }
            }
            let ru = &mut self.ru.as_flattened_mut()[om..om + m];
            for c in 0..m {
                let mut s = dot(&bt[c * NX..c * NX + NX], &self.pi[b]);
                if with_cost {
                    s +=
                        rv[c] + dot(&sb[c * NX..c * NX + NX], &x) + dot(&rbm[c * m..c * m + m], ub);
                }
                s += self.urow.as_flattened()[om + c].signed();
                ru[c] = s;
            }
            // Dynamics residual A x + B u + c - x_next.
            let next = if b + 1 < nb { self.xb[b + 1] } else { self.xt };
            for i in 0..NX {
                let mut s = self.cbar[b][i] + dot(&self.abar[b][i], &x) - next[i];
                for c in 0..m {
                    s += bt[c * NX + i] * ub[c];
                }
                self.rb[b][i] = s;
            }
        }
        // General rows: add D' lam to the block's x and u residuals.
        for j in 1..N {
            if self.is_block_state(j) {
                continue;
            }
            let b = self.node_block[j];
            let (k0, om) = (self.start[b], self.off_m[b]);
            let mj = (j - k0) * NU;
            for i in 0..NX {
                let l = self.xrow[j - 1][i].signed();
                if l == z {
                    continue;
                }
                if b > 0 {
                    for jj in 0..NX {
                        self.rx[b][jj] += l * self.phi[j][i][jj];
                    }
                }
                let g = self.gam[j][i].as_flattened();
                let ru = &mut self.ru.as_flattened_mut()[om..om + mj];
                for c in 0..mj {
                    ru[c] += l * g[c];
                }
            }
        }
        for k in 0..N {
            let (b, mk) = self.general_span(k);
            for r in 0..NC {
                let l = self.grow[k][r].signed();
                if l != z {
                    let coef = (&self.gdx[k][r], &self.gdu[k][r].as_flattened()[..mk]);
                    Self::add_general(&mut self.rx, &mut self.ru, (b, mk, self.off_m[b]), coef, l);
                }
            }
        }
        for i in 0..NX {
            let mut s = -self.pi[nb - 1][i] + self.xrow[N - 1][i].signed();
            if with_cost {
                s += dot(&qp.q_mat_n[i], &self.xt) + qp.q_vec_n[i];
            }
            self.rxt[i] = s;
        }
        for b in 0..nb {
            if b > 0 {
                for v in self.rx[b] {
                    worst = worst.max(v.abs());
                }
            }
            for v in self.rb[b] {
                worst = worst.max(v.abs());
            }
        }
        for v in self.ru.as_flattened() {
            worst = worst.max(v.abs());
        }
        for v in self.rxt {
            worst = worst.max(v.abs());
        }
        worst
    }

    /// Bound residuals `rd` of every side; returns the largest and the average complementarity.
    fn bound_residuals(&mut self) -> (T, T) {
        let mut worst = T::ZERO;
        let mut comp = T::ZERO;
        let mut count = 0usize;
        self.for_each_row(|r| {
            let (v, lo, hi, soft) = (r.v, r.lo, r.hi, r.soft);
            for (k, side) in r.side.iter_mut().enumerate() {
                if !side.on {
                    continue;
                }
                let mut rd = if k == 0 { v - hi } else { lo - v } + side.t;
                if soft {
                    rd -= side.s;
                    comp += side.eta * side.s;
                    count += 1;
                }
                side.rd = rd;
                worst = worst.max(rd.abs());
                comp += side.lam * side.t;
                count += 1;
            }
        });
        let mu = if count > 0 {
            comp / T::lit(count as f64)
        } else {
            T::ZERO
        };
        (worst, mu)
    }

    /// Eliminates the inequality variables: `Sigma`, `rho` of every side from `rm`, `rms`.
    fn eliminate(&mut self) {
        let (l, q) = (self.soft_l, self.soft_q);
        self.for_each_row(|r| {
            let soft = r.soft;
            for side in r.side.iter_mut() {
                if !side.on {
                    continue;
                }
                if soft {
                    side.qhat = q + side.eta / side.s;
                    let rs = l + q * side.s - side.lam - side.eta;
                    side.rshat = rs + side.rms / side.s;
                    let den = side.t + side.lam / side.qhat;
                    side.sig = side.lam / den;
                    side.rho =
                        (side.lam * side.rd - side.rm + side.lam * side.rshat / side.qhat) / den;
                } else {
                    side.sig = side.lam / side.t;
                    side.rho = (side.lam * side.rd - side.rm) / side.t;
                }
            }
        });
    }

    /// Recovers the inequality steps from `dv`.
    fn recover(&mut self) {
        self.for_each_row(|r| {
            let (soft, dv) = (r.soft, r.dv);
            for (k, side) in r.side.iter_mut().enumerate() {
                if !side.on {
                    continue;
                }
                let delta = if k == 0 { dv } else { -dv };
                if soft {
                    side.dlam = side.sig * delta + side.rho;
                    side.ds = (side.dlam - side.rshat) / side.qhat;
                    side.dt = -side.rd - delta + side.ds;
                    side.deta = (-side.rms - side.eta * side.ds) / side.s;
                } else {
                    side.dt = -side.rd - delta;
                    side.dlam = (-side.rm - side.lam * side.dt) / side.t;
                }
            }
        });
    }

    /// Largest step in `(0, 1]` keeping all slacks and multipliers non-negative.
    fn max_step(&mut self) -> T {
        let mut alpha = T::ONE;
        self.for_each_row(|r| {
            let soft = r.soft;
            for side in r.side.iter() {
                if !side.on {
                    continue;
                }
                let mut pairs = [
                    (side.t, side.dt),
                    (side.lam, side.dlam),
                    (T::ONE, T::ZERO),
                    (T::ONE, T::ZERO),
                ];
                if soft {
                    pairs[2] = (side.s, side.ds);
                    pairs[3] = (side.eta, side.deta);
                }
                for (v, d) in pairs {
                    if d < T::ZERO {
                        let a = -v / d;
                        if a < alpha {
                            alpha = a;
                        }
                    }
                }
            }
        });
        alpha
    }

    /// Backward Riccati factorisation of the Newton matrix for the current `Sigma`s.
    fn factorise(&mut self, qp: &OcpQp<T, NX, NU, N, NC>, reg: T) -> bool {
        let z = T::ZERO;
        let nb = self.nb;
        // Terminal P.
        let mut pn = qp.q_mat_n;
        for i in 0..NX {
            pn[i][i] += self.xrow[N - 1][i].sig_rho().0;
        }
        self.p[nb - 1] = pn;
        for b in (0..nb).rev() {
            let (k0, k1, m) = (self.start[b], self.bend(b), self.m(b));
            let (om, omm) = (self.off_m[b], self.off_mm[b]);
            // Q~, S~, R~ with the eliminated bounds.
            let mut qt = self.qbar[b];
            let st = &mut self.st.as_flattened_mut().as_flattened_mut()[om * NX..(om + m) * NX];
            st.copy_from_slice(&self.sbar.as_flattened().as_flattened()[om * NX..(om + m) * NX]);
            let rt = &mut self
                .rt
                .as_flattened_mut()
                .as_flattened_mut()
                .as_flattened_mut()[omm..omm + m * m];
            rt.copy_from_slice(
                &self.rbar.as_flattened().as_flattened().as_flattened()[omm..omm + m * m],
            );
            if b > 0 {
                for i in 0..NX {
                    qt[i][i] += self.xrow[k0 - 1][i].sig_rho().0;
                }
            }
            for c in 0..m {
                rt[c * m + c] += self.urow.as_flattened()[om + c].sig_rho().0;
            }
            for j in k0 + 1..k1 {
                let mj = (j - k0) * NU;
                for i in 0..NX {
                    let sg = self.xrow[j - 1][i].sig_rho().0;
                    if sg == z {
                        continue;
                    }
                    let row = (&self.phi[j][i], &self.gam[j][i].as_flattened()[..mj]);
                    add_curvature(&mut qt, st, rt, m, sg, row);
                }
            }
            for k in k0..k1 {
                let mk = (k - k0 + 1) * NU;
                for r in 0..NC {
                    let sg = self.grow[k][r].sig_rho().0;
                    if sg == z {
                        continue;
                    }
                    let row = (&self.gdx[k][r], &self.gdu[k][r].as_flattened()[..mk]);
                    add_curvature(&mut qt, st, rt, m, sg, row);
                }
            }
            // B'P (m x NX), then R~ + B'PB, S~ + B'PA.
            let p = self.p[b];
            let bt = &self.bbar_t.as_flattened().as_flattened()[om * NX..(om + m) * NX];
            let yf = &mut self.yfac.as_flattened_mut().as_flattened_mut()[om * NX..(om + m) * NX];
            let lf = &mut self
                .lfac
                .as_flattened_mut()
                .as_flattened_mut()
                .as_flattened_mut()[omm..omm + m * m];
            let a = &self.abar[b];
            for c in 0..m {
                let mut btp = [z; NX];
                for i in 0..NX {
                    let mut s = z;
                    for l in 0..NX {
                        s += bt[c * NX + l] * p[l][i];
                    }
                    btp[i] = s;
                }
                for c2 in 0..=c {
                    lf[c * m + c2] = rt[c * m + c2] + dot(&btp, &bt[c2 * NX..c2 * NX + NX]);
                }
                lf[c * m + c] += reg * (T::ONE + lf[c * m + c].abs());
                for i in 0..NX {
                    let mut s = st[c * NX + i];
                    for l in 0..NX {
                        s += btp[l] * a[l][i];
                    }
                    yf[c * NX + i] = s;
                }
            }
            if !cholesky(lf, m, m) {
                return false;
            }
            // Y = L^{-1} Rux, column by column (row-major m x NX storage).
            for r in 0..m {
                for i in 0..NX {
                    let mut s = yf[r * NX + i];
                    for c in 0..r {
                        s -= lf[r * m + c] * yf[c * NX + i];
                    }
                    yf[r * NX + i] = s * lf[r * m + r];
                }
            }
            if b > 0 {
                // P_b = Q~ + A'PA - Y'Y.
                let pa = super::common::mat_mul(&p, a);
                let mut pb = [[z; NX]; NX];
                for i in 0..NX {
                    for jj in 0..=i {
                        let mut s = qt[i][jj];
                        for l in 0..NX {
                            s += a[l][i] * pa[l][jj];
                        }
                        for r in 0..m {
                            s -= yf[r * NX + i] * yf[r * NX + jj];
                        }
                        pb[i][jj] = s;
                        pb[jj][i] = s;
                    }
                }
                self.p[b - 1] = pb;
            }
        }
        true
    }

    /// Forms the Newton right-hand side from the residuals and the `rho`s, and solves with the
    /// current factorisation (backward vector recursion, forward substitution).
    fn solve_newton(&mut self) {
        let z = T::ZERO;
        let nb = self.nb;
        // Gradients g = r + D' rho.
        self.gx = self.rx;
        self.gu = self.ru;
        self.gxt = self.rxt;
        for k in 0..N {
            for c in 0..NU {
                self.gu[k][c] += self.urow[k][c].sig_rho().1;
            }
        }
        for j in 1..=N {
            for i in 0..NX {
                let rho = self.xrow[j - 1][i].sig_rho().1;
                if rho == z {
                    continue;
                }
                if j == N {
                    self.gxt[i] += rho;
                    continue;
                }
                let b = self.node_block[j];
                let k0 = self.start[b];
                if k0 == j {
                    self.gx[b][i] += rho;
                } else {
                    let mj = (j - k0) * NU;
                    if b > 0 {
                        for a in 0..NX {
                            self.gx[b][a] += rho * self.phi[j][i][a];
                        }
                    }
                    let g = self.gam[j][i].as_flattened();
                    let gu = &mut self.gu.as_flattened_mut()[self.off_m[b]..self.off_m[b] + mj];
                    for c in 0..mj {
                        gu[c] += rho * g[c];
                    }
                }
            }
        }
        for k in 0..N {
            let (b, mk) = self.general_span(k);
            for r in 0..NC {
                let rho = self.grow[k][r].sig_rho().1;
                if rho != z {
                    let coef = (&self.gdx[k][r], &self.gdu[k][r].as_flattened()[..mk]);
                    Self::add_general(
                        &mut self.gx,
                        &mut self.gu,
                        (b, mk, self.off_m[b]),
                        coef,
                        rho,
                    );
                }
            }
        }
        // Backward vector pass.
        self.pv[nb - 1] = self.gxt;
        for b in (0..nb).rev() {
            let (m, om, omm) = (self.m(b), self.off_m[b], self.off_mm[b]);
            let p = &self.p[b];
            let mut pr = self.pv[b];
            for i in 0..NX {
                pr[i] += dot(&p[i], &self.rb[b]);
            }
            let bt = &self.bbar_t.as_flattened().as_flattened()[om * NX..(om + m) * NX];
            let lf = &self.lfac.as_flattened().as_flattened().as_flattened()[omm..omm + m * m];
            let yf = &self.yfac.as_flattened().as_flattened()[om * NX..(om + m) * NX];
            let gu = &self.gu.as_flattened()[om..om + m];
            let w = &mut self.wv.as_flattened_mut()[om..om + m];
            for r in 0..m {
                let mut s = gu[r] + dot(&bt[r * NX..r * NX + NX], &pr);
                for c in 0..r {
                    s -= lf[r * m + c] * w[c];
                }
                w[r] = s * lf[r * m + r];
            }
            if b > 0 {
                let mut pvb = self.gx[b];
                for i in 0..NX {
                    for l in 0..NX {
                        pvb[i] += self.abar[b][l][i] * pr[l];
                    }
                    for r in 0..m {
                        pvb[i] -= yf[r * NX + i] * w[r];
                    }
                }
                self.pv[b - 1] = pvb;
            }
        }
        // Forward pass.
        let mut dx = [z; NX];
        self.dxb[0] = dx;
        for b in 0..nb {
            let (m, om, omm) = (self.m(b), self.off_m[b], self.off_mm[b]);
            let lf = &self.lfac.as_flattened().as_flattened().as_flattened()[omm..omm + m * m];
            let yf = &self.yfac.as_flattened().as_flattened()[om * NX..(om + m) * NX];
            let bt = &self.bbar_t.as_flattened().as_flattened()[om * NX..(om + m) * NX];
            let w = &self.wv.as_flattened()[om..om + m];
            let du = &mut self.du.as_flattened_mut()[om..om + m];
            for r in 0..m {
                du[r] = -(dot(&yf[r * NX..r * NX + NX], &dx) + w[r]);
            }
            for r in (0..m).rev() {
                let v = du[r] * lf[r * m + r];
                du[r] = v;
                for c in 0..r {
                    du[c] -= lf[r * m + c] * v;
                }
            }
            let mut nx = self.rb[b];
            for i in 0..NX {
                nx[i] += dot(&self.abar[b][i], &dx);
                for r in 0..m {
                    nx[i] += bt[r * NX + i] * du[r];
                }
            }
            let p = &self.p[b];
            for i in 0..NX {
                self.dpi[b][i] = dot(&p[i], &nx) + self.pv[b][i];
            }
            if b + 1 < nb {
                self.dxb[b + 1] = nx;
            } else {
                self.dxt = nx;
            }
            dx = nx;
        }
        self.row_values(true);
    }

    fn set_rm(&mut self, sigma_mu: T, corrector: bool) {
        self.for_each_row(|r| {
            for side in r.side.iter_mut() {
                if !side.on {
                    continue;
                }
                side.rm = side.lam * side.t - sigma_mu;
                side.rms = side.eta * side.s - sigma_mu;
                if corrector {
                    side.rm += side.dlam * side.dt;
                    side.rms += side.deta * side.ds;
                }
            }
        });
    }

    /// Complementarity after a step `alpha` along the current direction.
    fn mu_after(&mut self, alpha: T) -> T {
        let mut comp = T::ZERO;
        let mut count = 0usize;
        self.for_each_row(|r| {
            let soft = r.soft;
            for side in r.side.iter() {
                if !side.on {
                    continue;
                }
                comp += (side.lam + alpha * side.dlam) * (side.t + alpha * side.dt);
                count += 1;
                if soft {
                    comp += (side.eta + alpha * side.deta) * (side.s + alpha * side.ds);
                    count += 1;
                }
            }
        });
        if count > 0 {
            comp / T::lit(count as f64)
        } else {
            T::ZERO
        }
    }

    fn take_step(&mut self, alpha: T) {
        let nb = self.nb;
        for b in 1..nb {
            for i in 0..NX {
                self.xb[b][i] += alpha * self.dxb[b][i];
            }
        }
        for i in 0..NX {
            self.xt[i] += alpha * self.dxt[i];
        }
        for (u, du) in self
            .u
            .as_flattened_mut()
            .iter_mut()
            .zip(self.du.as_flattened())
        {
            *u += alpha * *du;
        }
        for b in 0..nb {
            for i in 0..NX {
                self.pi[b][i] += alpha * self.dpi[b][i];
            }
        }
        self.for_each_row(|r| {
            let soft = r.soft;
            for side in r.side.iter_mut() {
                if !side.on {
                    continue;
                }
                side.t += alpha * side.dt;
                side.lam += alpha * side.dlam;
                if soft {
                    side.s += alpha * side.ds;
                    side.eta += alpha * side.deta;
                }
            }
        });
        self.row_values(false);
    }

    /// Largest dynamics or hard-bound multiplier.
    fn max_dual(&mut self) -> T {
        let mut nu = T::ZERO;
        for b in 0..self.nb {
            for v in self.pi[b] {
                nu = nu.max(v.abs());
            }
        }
        self.for_each_row(|r| {
            for side in r.side.iter() {
                if side.on && !r.soft {
                    nu = nu.max(side.lam);
                }
            }
        });
        nu
    }

    /// Tests the current (normalised) duals as a Farkas certificate of primal infeasibility.
    fn infeasibility_certificate(&mut self, qp: &OcpQp<T, NX, NU, N, NC>, x0: &[T; NX]) -> bool {
        let z = T::ZERO;
        let nb = self.nb;
        let mut nu = z;
        for b in 0..nb {
            for v in self.pi[b] {
                nu = nu.max(v.abs());
            }
        }
        let mut soft_lam = z;
        self.for_each_row(|r| {
            for side in r.side.iter() {
                if side.on {
                    if r.soft {
                        soft_lam = soft_lam.max(side.lam);
                    } else {
                        nu = nu.max(side.lam);
                    }
                }
            }
        });
        if nu <= z || !nu.is_finite() {
            return false;
        }
        let tol = T::lit(CERTIFICATE_TOL);

        // Homogeneous stationarity (the cost is dropped): A' pi - pi_prev + D' lam = 0.
        self.residuals(qp, x0, false);
        let mut worst = z;
        for b in 1..nb {
            for v in self.rx[b] {
                worst = worst.max(v.abs());
            }
        }
        for v in self.ru.as_flattened() {
            worst = worst.max(v.abs());
        }
        for v in self.rxt {
            worst = worst.max(v.abs());
        }

        // Value e'y + f'y_in with pi_{-1} = -(A_0' pi_0 + D_x0' lam).
        let mut value = z;
        for b in 0..nb {
            value -= dot(&self.pi[b], &self.cbar[b]);
        }
        let mut pim1 = [z; NX];
        for i in 0..NX {
            for l in 0..NX {
                pim1[i] -= self.abar[0][l][i] * self.pi[0][l];
            }
        }
        for j in 1..self.bend(0) {
            for i in 0..NX {
                let l = self.xrow[j - 1][i].signed();
                for a in 0..NX {
                    pim1[a] -= l * self.phi[j][i][a];
                }
            }
        }
        for k in 0..self.bend(0) {
            for r in 0..NC {
                let l = self.grow[k][r].signed();
                for a in 0..NX {
                    pim1[a] -= l * self.gdx[k][r][a];
                }
            }
        }
        value += dot(&pim1, x0);
        for k in 0..N {
            for c in 0..NC {
                let (r, off) = (&self.grow[k][c], self.goff[k][c]);
                if r.soft {
                    continue;
                }
                if r.side[0].on {
                    value += r.side[0].lam * (r.hi - off);
                }
                if r.side[1].on {
                    value += r.side[1].lam * (off - r.lo);
                }
            }
        }
        for j in 1..=N {
            let off_j = !self.is_block_state(j);
            for i in 0..NX {
                let r = &self.xrow[j - 1][i];
                if r.soft {
                    continue;
                }
                let off = if off_j { self.phic[j][i] } else { z };
                if r.side[0].on {
                    value += r.side[0].lam * (r.hi - off);
                }
                if r.side[1].on {
                    value += r.side[1].lam * (off - r.lo);
                }
            }
        }
        for r in self.urow.as_flattened() {
            if r.side[0].on {
                value += r.side[0].lam * r.hi;
            }
            if r.side[1].on {
                value -= r.side[1].lam * r.lo;
            }
        }
        value / nu < -tol && worst / nu <= tol && soft_lam / nu <= tol
    }

    /// Active-set polish: fixes the active set the interior point identified, solves the
    /// resulting equality-constrained QP by augmented-Lagrangian refinement on the same Riccati
    /// recursion (fixed penalty, factorised once), and accepts the result only if it satisfies
    /// the KKT conditions to the tolerance. Restores the iterate otherwise.
    fn polish(&mut self, qp: &OcpQp<T, NX, NU, N, NC>, x0: &[T; NX]) -> bool {
        let z = T::ZERO;
        let tol = self.settings.tolerance;
        self.polish_attempts += 1;
        // The multiplier update adds `rho * e`, whose rounding (`rho * eps * |v|`) must stay well
        // below the tolerance.
        let rho = T::lit(POLISH_PENALTY)
            .min(T::lit(POLISH_ROUNDING) * tol / T::EPSILON)
            .max(T::ONE);
        let (l, q) = (self.soft_l, self.soft_q);
        let (xb, xt, u, pi) = (self.xb, self.xt, self.u, self.pi);
        // Classify.
        self.for_each_row(|r| {
            let soft = r.soft;
            for side in r.side.iter_mut() {
                side.saved = side.lam;
                if !side.on {
                    continue;
                }
                side.act = if soft && side.s > side.eta {
                    Act::Penalty
                } else if side.lam > side.t {
                    Act::Equal
                } else {
                    Act::Off
                };
                if side.act == Act::Off {
                    side.lam = z;
                }
                side.sig = match side.act {
                    Act::Off => z,
                    Act::Equal => rho,
                    Act::Penalty => q,
                };
            }
        });
        let ok_fact = self.factorise(qp, z);
        let mut ok = ok_fact;
        if ok {
            // Refine to a fraction of the tolerance, but not below what the precision allows.
            let fine = (tol * T::lit(POLISH_FEASIBILITY)).max(T::EPSILON * T::lit(POLISH_EPSILONS));
            // Residual measures of the last two refinement steps.
            let mut previous = [T::INFINITY; 2];
            for it in 0..POLISH_ITERATIONS {
                self.polish_iterations = it as u32;
                let stat = self.residuals(qp, x0, true);
                let mut worst = z;
                self.for_each_row(|r| {
                    let (v, lo, hi) = (r.v, r.lo, r.hi);
                    for (k, side) in r.side.iter_mut().enumerate() {
                        if !side.on {
                            continue;
                        }
                        let e = if k == 0 { v - hi } else { lo - v };
                        side.rho = match side.act {
                            Act::Off => z,
                            Act::Equal => {
                                worst = worst.max(e.abs());
                                rho * e
                            }
                            Act::Penalty => l + q * e - side.lam,
                        };
                    }
                });
                if !(stat.is_finite() && worst.is_finite()) {
                    ok = false;
                    break;
                }
                if stat <= fine && worst <= fine {
                    break;
                }
                // Stalling refinement (at the rounding floor, or for a wrong active set): stop and
                // let the KKT check decide.
                let measure = stat.max(worst);
                if measure > T::lit(POLISH_CONTRACTION) * previous[0] {
                    break;
                }
                previous = [previous[1], measure];
                self.solve_newton();
                let nb = self.nb;
                for b in 1..nb {
                    for i in 0..NX {
                        self.xb[b][i] += self.dxb[b][i];
                    }
                }
                for i in 0..NX {
                    self.xt[i] += self.dxt[i];
                }
                for (uu, du) in self
                    .u
                    .as_flattened_mut()
                    .iter_mut()
                    .zip(self.du.as_flattened())
                {
                    *uu += *du;
                }
                for b in 0..nb {
                    for i in 0..NX {
                        self.pi[b][i] += self.dpi[b][i];
                    }
                }
                self.row_values(false);
                self.for_each_row(|r| {
                    let (v, lo, hi) = (r.v, r.lo, r.hi);
                    for (k, side) in r.side.iter_mut().enumerate() {
                        if !side.on {
                            continue;
                        }
                        let e = if k == 0 { v - hi } else { lo - v };
                        match side.act {
                            Act::Off => {}
                            Act::Equal => side.lam += rho * e,
                            Act::Penalty => side.lam = l + q * e,
                        }
                    }
                });
            }
        }
        if ok {
            // Verify the KKT conditions of the polished point.
            let stat = self.residuals(qp, x0, true);
            ok = stat <= tol;
            let soft_l = l;
            self.for_each_row(|r| {
                let (v, lo, hi, soft) = (r.v, r.lo, r.hi, r.soft);
                for (k, side) in r.side.iter().enumerate() {
                    if !side.on {
                        continue;
                    }
                    let e = if k == 0 { v - hi } else { lo - v };
                    let good = match side.act {
                        Act::Off => e <= tol,
                        Act::Equal => {
                            side.lam >= -tol
                                && e.abs() <= tol
                                && (!soft || side.lam <= soft_l + tol)
                        }
                        Act::Penalty => e >= -tol,
                    };
                    ok = ok && good;
                }
            });
        }
        if !ok {
            self.xb = xb;
            self.xt = xt;
            self.u = u;
            self.pi = pi;
            self.for_each_row(|r| {
                for side in r.side.iter_mut() {
                    side.lam = side.saved;
                }
            });
            self.row_values(false);
            // The IPM continues from the restored iterate: recompute its residuals.
            self.residuals(qp, x0, true);
            self.bound_residuals();
        }
        ok
    }

    fn run(&mut self, qp: &OcpQp<T, NX, NU, N, NC>, x0: &[T; NX]) -> (QpStatus, u32) {
        let robust = self.settings.mode == IpmMode::Robust;
        let tol = self.settings.tolerance;
        self.initialise(x0);
        self.polish_attempts = 0;
        let mut last_alpha = T::ONE;
        let mut iters = 0u32;
        loop {
            let stat = self.residuals(qp, x0, true);
            let (ineq, mu) = self.bound_residuals();
            if !(stat.is_finite() && ineq.is_finite() && mu.is_finite()) {
                return (QpStatus::NumericalFailure, iters);
            }
            let converged = stat <= tol && ineq <= tol && mu <= tol;
            if self.polish && (converged || mu <= T::lit(POLISH_MU)) && self.polish(qp, x0) {
                return (QpStatus::Solved, iters);
            }
            if converged {
                return (QpStatus::Solved, iters);
            }
            if iters >= self.settings.max_iterations {
                return (QpStatus::MaxIterations, iters);
            }
            iters += 1;
            // Predictor.
            self.set_rm(T::ZERO, false);
            self.eliminate();
            if !self.factorise(qp, T::ZERO)
                && (!robust || !self.factorise(qp, T::lit(REGULARISATION)))
            {
                return (QpStatus::NumericalFailure, iters);
            }
            self.solve_newton();
            self.recover();
            let alpha_aff = self.max_step();
            let mu_aff = self.mu_after(alpha_aff);
            let mut sigma = if mu > T::ZERO {
                let r = mu_aff / mu;
                r * r * r
            } else {
                T::ZERO
            };
            if robust && last_alpha < T::lit(SHORT_STEP) {
                sigma = sigma.max(T::lit(SIGMA_MIN_ROBUST));
            }
            sigma = sigma.min(T::ONE);
            // Corrector (same factorisation).
            self.set_rm(sigma * mu, true);
            self.eliminate();
            self.solve_newton();
            self.recover();
            let alpha_max = self.max_step();
            let tau = if robust {
                T::lit(TAU_ROBUST).max(T::ONE - mu)
            } else {
                T::lit(TAU_SPEED)
            };
            let alpha = (tau * alpha_max).min(T::ONE);
            if !alpha.is_finite() {
                return (QpStatus::NumericalFailure, iters);
            }
            self.take_step(alpha);
            last_alpha = alpha;
            // Diverging multipliers: test them as an infeasibility certificate right away.
            if self.max_dual() > T::lit(DUAL_DIVERGENCE) && self.infeasibility_certificate(qp, x0) {
                return (QpStatus::Infeasible, iters);
            }
        }
    }

    fn expand(
        &self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
    ) {
        sol.u = self.u;
        for k in 0..N {
            for c in 0..NU {
                sol.lam_u[k][c] = self.urow[k][c].signed();
            }
        }
        sol.lam_x[0] = [T::ZERO; NX];
        for j in 1..N {
            for i in 0..NX {
                sol.lam_x[j][i] = self.xrow[j - 1][i].signed();
            }
        }
        for i in 0..NX {
            sol.lam_x_n[i] = self.xrow[N - 1][i].signed();
        }
        for k in 0..N {
            for r in 0..NC {
                sol.lam_g[k][r] = self.grow[k][r].signed();
            }
        }
        expand_states_and_pi(qp, x0, sol);
    }
}

impl<T: Real, const NX: usize, const NU: usize, const N: usize, const NC: usize>
    OcpQpSolver<T, NX, NU, N, NC> for RiccatiIpm<T, NX, NU, N, NC>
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
        sol.iterations = 0;
        if !x0.iter().all(|x| x.is_finite()) {
            return QpStatus::NonFiniteData;
        }
        if !self.prepared {
            return QpStatus::NumericalFailure;
        }
        let (mut status, iters) = self.run(qp, x0);
        sol.iterations = iters;
        if status != QpStatus::Solved && self.infeasibility_certificate(qp, x0) {
            status = QpStatus::Infeasible;
        }
        self.expand(qp, x0, sol);
        if status == QpStatus::Solved
            && !(sol.u.as_flattened().iter().all(|v| v.is_finite())
                && sol.pi.as_flattened().iter().all(|v| v.is_finite()))
        {
            status = QpStatus::NumericalFailure;
        }
        status
    }
}
