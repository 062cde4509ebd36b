//! Host-only backend: the [`OcpQp`] handed to Clarabel as a sparse QP (feature `clarabel`).
//!
//! Variables are `x_0, u_0, x_1, u_1, .., x_N` followed by one slack per soft bound side. The
//! initial state and the dynamics are equality rows, every finite bound side (of a variable or of
//! a general row `C_k x_k + D_k u_k`) one non-negative row, so
//! Clarabel's duals map one to one onto the multipliers of [`OcpQpSolution`].

// Index loops mirror the matrix layout.
#![allow(clippy::needless_range_loop)]

extern crate std;

use std::vec::Vec;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use super::common::check_data;
use super::{OcpQp, OcpQpSolution, OcpQpSolver, QpStatus};
use crate::real::Real;

/// Clarabel solving an [`OcpQp`]; allocates, so for the host only (tests, desktop use).
#[derive(Clone, Debug)]
pub struct ClarabelOcpQp {
    /// Absolute and relative gap and feasibility tolerance handed to Clarabel.
    pub tolerance: f64,
    /// Clarabel's iteration limit.
    pub max_iterations: u32,
    /// Clarabel's own status of the last solve.
    pub last_status: Option<SolverStatus>,
}

impl Default for ClarabelOcpQp {
    fn default() -> Self {
        Self::new(1e-8)
    }
}

impl ClarabelOcpQp {
    /// A backend with all of Clarabel's tolerances set to `tolerance`.
    pub fn new(tolerance: f64) -> Self {
        Self {
            tolerance,
            max_iterations: 200,
            last_status: None,
        }
    }
}

/// Triplet lists of a sparse matrix.
#[derive(Default)]
struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, r: usize, c: usize, v: f64) {
        if v != 0.0 {
            self.rows.push(r);
            self.cols.push(c);
            self.vals.push(v);
        }
    }
}

/// Where a bound row's dual goes.
#[derive(Clone, Copy)]
enum Target {
    U(usize, usize),
    X(usize, usize),
    XN(usize),
    G(usize, usize),
}

impl<T: Real, const NX: usize, const NU: usize, const N: usize, const NC: usize>
    OcpQpSolver<T, NX, NU, N, NC> for ClarabelOcpQp
{
    fn prepare(&mut self, qp: &OcpQp<T, NX, NU, N, NC>) -> Result<(), QpStatus> {
        match check_data(qp) {
            Err(QpStatus::NonFiniteData) => Err(QpStatus::NonFiniteData),
            // Empty bound pairs are left to Clarabel's infeasibility detection.
            _ => Ok(()),
        }
    }

    fn feedback(
        &mut self,
        qp: &OcpQp<T, NX, NU, N, NC>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N, NC>,
    ) -> QpStatus {
        self.last_status = None;
        if let Err(s) = OcpQpSolver::<T, NX, NU, N, NC>::prepare(self, qp) {
            return s;
        }
        if !x0.iter().all(|v| v.is_finite()) {
            return QpStatus::NonFiniteData;
        }
        let f = |v: T| v.to_f64();
        let stage = NX + NU;
        let xi = |k: usize| k * stage;
        let ui = |k: usize| k * stage + NX;
        let nz = N * stage + NX;

        // Soft slacks: one per finite side of each soft state bound.
        let mut p = Triplets::default();
        let mut q = std::vec![0.0; nz];
        let mut ns = 0;
        let mut bound_rows: Vec<(usize, f64, f64, usize, Target)> = Vec::new(); // (var, sign, b, slack+1, target)
        for k in 0..N {
            for i in 0..NX {
                for j in 0..=i {
                    // Upper triangle of P: (row j, column i).
                    p.push(xi(k) + j, xi(k) + i, f(qp.q_mat[k][j][i]));
                }
                for r in 0..NU {
                    // u_r x_i cross term, upper triangle since x comes before u.
                    p.push(xi(k) + i, ui(k) + r, f(qp.s_mat[k][r][i]));
                }
                q[xi(k) + i] = f(qp.q_vec[k][i]);
            }
            for r in 0..NU {
                for c in 0..=r {
                    p.push(ui(k) + c, ui(k) + r, f(qp.r_mat[k][c][r]));
                }
                q[ui(k) + r] = f(qp.r_vec[k][r]);
                let (lb, ub) = (f(qp.lbu[k][r]), f(qp.ubu[k][r]));
                if ub.is_finite() {
                    bound_rows.push((ui(k) + r, 1.0, ub, 0, Target::U(k, r)));
                }
                if lb.is_finite() {
                    bound_rows.push((ui(k) + r, -1.0, -lb, 0, Target::U(k, r)));
                }
            }
        }
        for i in 0..NX {
            for j in 0..=i {
                p.push(xi(N) + j, xi(N) + i, f(qp.q_mat_n[j][i]));
            }
            q[xi(N) + i] = f(qp.q_vec_n[i]);
        }
        for k in 1..=N {
            let (lb, ub) = if k < N {
                (&qp.lbx[k], &qp.ubx[k])
            } else {
                (&qp.lbx_n, &qp.ubx_n)
            };
            for i in 0..NX {
                let target = if k < N {
                    Target::X(k, i)
                } else {
                    Target::XN(i)
                };
                for (sign, b) in [(1.0, f(ub[i])), (-1.0, -f(lb[i]))] {
                    if b.is_finite() {
                        let slack = if qp.soft[i] {
                            ns += 1;
                            ns
                        } else {
                            0
                        };
                        bound_rows.push((xi(k) + i, sign, b, slack, target));
                    }
                }
            }
        }
        // General rows: `var` is unused, the coefficients are `C_k`, `D_k` (see `Target::G`).
        for k in 0..N {
            for r in 0..NC {
                for (sign, b) in [(1.0, f(qp.ug[k][r])), (-1.0, -f(qp.lg[k][r]))] {
                    if b.is_finite() {
                        let slack = if qp.soft_g[r] {
                            ns += 1;
                            ns
                        } else {
                            0
                        };
                        bound_rows.push((0, sign, b, slack, Target::G(k, r)));
                    }
                }
            }
        }
        let nvar = nz + ns;
        q.resize(nvar, 0.0);
        for s in 0..ns {
            p.push(nz + s, nz + s, f(qp.soft_quadratic));
            q[nz + s] = f(qp.soft_linear);
        }

        // Constraints: equalities (x_0, dynamics), then bounds, then slack signs.
        let mut a = Triplets::default();
        let mut b = Vec::new();
        for i in 0..NX {
            a.push(i, xi(0) + i, 1.0);
            b.push(f(x0[i]));
        }
        for k in 0..N {
            for i in 0..NX {
                let row = b.len();
                for j in 0..NX {
                    a.push(row, xi(k) + j, f(qp.a[k][i][j]));
                }
                for r in 0..NU {
                    a.push(row, ui(k) + r, f(qp.b[k][i][r]));
                }
                a.push(row, xi(k + 1) + i, -1.0);
                b.push(-f(qp.c[k][i]));
            }
        }
        let n_eq = b.len();
        for &(var, sign, bb, slack, target) in &bound_rows {
            let row = b.len();
            if let Target::G(k, r) = target {
                for i in 0..NX {
                    a.push(row, xi(k) + i, sign * f(qp.c_mat[k][r][i]));
                }
                for c in 0..NU {
                    a.push(row, ui(k) + c, sign * f(qp.d_mat[k][r][c]));
                }
            } else {
                a.push(row, var, sign);
            }
            if slack > 0 {
                a.push(row, nz + slack - 1, -1.0);
            }
            b.push(bb);
        }
        for s in 0..ns {
            let row = b.len();
            a.push(row, nz + s, -1.0);
            b.push(0.0);
        }
        let m = b.len();
        let pm = CscMatrix::new_from_triplets(nvar, nvar, p.rows, p.cols, p.vals);
        let am = CscMatrix::new_from_triplets(m, nvar, a.rows, a.cols, a.vals);
        let cones = [
            SupportedConeT::ZeroConeT(n_eq),
            SupportedConeT::NonnegativeConeT(m - n_eq),
        ];
        let tol = self.tolerance;
        let settings = DefaultSettings::<f64> {
            verbose: false,
            max_iter: self.max_iterations,
            tol_gap_abs: tol,
            tol_gap_rel: tol,
            tol_feas: tol,
            tol_infeas_abs: tol,
            tol_infeas_rel: tol,
            tol_ktratio: tol,
            ..DefaultSettings::default()
        };
        let mut solver = match DefaultSolver::new(&pm, &q, &am, &b, &cones, settings) {
            Ok(s) => s,
            Err(_) => return QpStatus::NumericalFailure,
        };
        solver.solve();
        let res = &solver.solution;
        self.last_status = Some(res.status);
        sol.iterations = res.iterations;
        let status = match res.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => QpStatus::Solved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return QpStatus::Infeasible
            }
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
            _ => return QpStatus::NumericalFailure,
        };
        let x = &res.x;
        let z = &res.z;
        for k in 0..N {
            for i in 0..NX {
                sol.x[k][i] = T::lit(x[xi(k) + i]);
                sol.pi[k][i] = T::lit(z[NX + k * NX + i]);
                sol.lam_x[k][i] = T::ZERO;
            }
            for r in 0..NU {
                sol.u[k][r] = T::lit(x[ui(k) + r]);
                sol.lam_u[k][r] = T::ZERO;
            }
            sol.lam_g[k] = [T::ZERO; NC];
        }
        for i in 0..NX {
            sol.x_n[i] = T::lit(x[xi(N) + i]);
            sol.lam_x_n[i] = T::ZERO;
        }
        for (row, &(_, sign, _, _, target)) in bound_rows.iter().enumerate() {
            let l = T::lit(sign * z[n_eq + row]);
            match target {
                Target::U(k, r) => sol.lam_u[k][r] += l,
                Target::X(k, i) => sol.lam_x[k][i] += l,
                Target::XN(i) => sol.lam_x_n[i] += l,
                Target::G(k, r) => sol.lam_g[k][r] += l,
            }
        }
        status
    }
}
