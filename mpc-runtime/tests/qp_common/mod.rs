//! Shared helpers of the QP tests: a seeded generator of random OCP-QPs, an LQR reference, a
//! KKT checker and solution comparisons.
#![allow(dead_code)]

use mpc_runtime::{OcpQp, OcpQpSolution, OcpQpSolver, QpStatus};

/// xorshift64* generator (deterministic, seeded).
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [0, 1).
    pub fn unif(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unif()
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.unif() < p
    }
}

/// How a random problem is constrained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// Input bounds only.
    Box,
    /// Input and hard state bounds.
    State,
    /// Input and soft state bounds (possibly violated by every feasible trajectory).
    Soft,
}

/// A random, strictly convex OCP-QP with bounds around a feasible reference trajectory.
/// `push` scales the gradients (larger = more active bounds).
pub fn random_qp<const NX: usize, const NU: usize, const N: usize>(
    rng: &mut Rng,
    kind: Kind,
    push: f64,
) -> OcpQp<f64, NX, NU, N> {
    let mut qp = OcpQp::<f64, NX, NU, N>::new();
    let dt = 0.1;
    for k in 0..N {
        for i in 0..NX {
            for j in 0..NX {
                qp.a[k][i][j] = if i == j { 1.0 } else { 0.0 } + dt * rng.range(-1.0, 1.0);
            }
            for r in 0..NU {
                qp.b[k][i][r] = rng.range(-1.0, 1.0) * 0.5;
            }
            qp.c[k][i] = rng.range(-0.1, 0.1);
        }
        // Joint stage Hessian W W' + eps I of size NX + NU.
        let m = NX + NU;
        let mut w = vec![vec![0.0; m]; m];
        for row in w.iter_mut() {
            for v in row.iter_mut() {
                *v = rng.range(-1.0, 1.0);
            }
        }
        let mut h = vec![vec![0.0; m]; m];
        for i in 0..m {
            for j in 0..m {
                h[i][j] = (0..m).map(|l| w[i][l] * w[j][l]).sum::<f64>() * 0.3;
            }
            h[i][i] += 0.1;
        }
        for i in 0..NX {
            for j in 0..NX {
                qp.q_mat[k][i][j] = h[i][j];
            }
            qp.q_vec[k][i] = push * rng.range(-1.0, 1.0);
        }
        for r in 0..NU {
            for i in 0..NX {
                qp.s_mat[k][r][i] = h[NX + r][i];
            }
            for c in 0..NU {
                qp.r_mat[k][r][c] = h[NX + r][NX + c];
            }
            qp.r_vec[k][r] = push * rng.range(-1.0, 1.0);
        }
    }
    for i in 0..NX {
        for j in 0..NX {
            qp.q_mat_n[i][j] = if i == j { 1.0 } else { 0.0 };
        }
        qp.q_vec_n[i] = push * rng.range(-1.0, 1.0);
        qp.x0[i] = rng.range(-1.0, 1.0);
    }
    if rng.chance(0.5) {
        // Non-diagonal terminal cost.
        for i in 0..NX {
            for j in 0..NX {
                let v = 0.2 * rng.range(-1.0, 1.0);
                qp.q_mat_n[i][j] += v;
                qp.q_mat_n[j][i] += v;
            }
            qp.q_mat_n[i][i] += 1.0;
        }
    }
    if kind == Kind::Soft {
        for i in 0..NX {
            qp.soft[i] = rng.chance(0.6);
        }
        qp.soft[0] = true;
        qp.soft_linear = rng.range(0.0, 2.0);
        qp.soft_quadratic = rng.range(0.5, 20.0);
    }
    // Reference trajectory and bounds around it (soft bounds may exclude it).
    let mut x = qp.x0;
    for k in 0..N {
        let mut u = [0.0; NU];
        for r in 0..NU {
            u[r] = rng.range(-1.0, 1.0);
            let wl = if rng.chance(0.3) {
                0.0
            } else {
                rng.range(0.0, 0.5)
            };
            let wu = if rng.chance(0.3) {
                0.0
            } else {
                rng.range(0.0, 0.5)
            };
            qp.lbu[k][r] = if rng.chance(0.1) {
                f64::NEG_INFINITY
            } else {
                u[r] - wl
            };
            qp.ubu[k][r] = if rng.chance(0.1) {
                f64::INFINITY
            } else {
                u[r] + wu
            };
        }
        let mut nx = [0.0; NX];
        for i in 0..NX {
            nx[i] = qp.c[k][i]
                + (0..NX).map(|j| qp.a[k][i][j] * x[j]).sum::<f64>()
                + (0..NU).map(|r| qp.b[k][i][r] * u[r]).sum::<f64>();
        }
        x = nx;
        if kind != Kind::Box {
            let (lb, ub) = if k + 1 < N {
                (&mut qp.lbx[k + 1], &mut qp.ubx[k + 1])
            } else {
                (&mut qp.lbx_n, &mut qp.ubx_n)
            };
            for i in 0..NX {
                if rng.chance(0.6) {
                    let centre = if qp.soft[i] {
                        x[i] + rng.range(-0.3, 0.3)
                    } else {
                        x[i]
                    };
                    let wl = rng.range(0.0, 0.4);
                    let wu = rng.range(0.0, 0.4);
                    if rng.chance(0.8) {
                        lb[i] = centre - wl;
                    }
                    if rng.chance(0.8) {
                        ub[i] = centre + wu;
                    }
                }
            }
        }
    }
    qp
}

/// Makes `qp` provably infeasible: the hard lower bound of state `i` at node 1 lies above the
/// largest value `x_1[i]` reaches with the bounded `u_0` (inputs of stage 0 get finite bounds).
pub fn make_infeasible<const NX: usize, const NU: usize, const N: usize>(
    qp: &mut OcpQp<f64, NX, NU, N>,
    i: usize,
) {
    let mut reach = qp.c[0][i] + (0..NX).map(|j| qp.a[0][i][j] * qp.x0[j]).sum::<f64>();
    for r in 0..NU {
        if !qp.lbu[0][r].is_finite() {
            qp.lbu[0][r] = -1.0;
        }
        if !qp.ubu[0][r].is_finite() {
            qp.ubu[0][r] = 1.0;
        }
        let b = qp.b[0][i][r];
        reach += if b > 0.0 {
            b * qp.ubu[0][r]
        } else {
            b * qp.lbu[0][r]
        };
    }
    qp.soft[i] = false;
    if N > 1 {
        qp.lbx[1][i] = reach + 0.5;
        qp.ubx[1][i] = f64::INFINITY;
    } else {
        qp.lbx_n[i] = reach + 0.5;
        qp.ubx_n[i] = f64::INFINITY;
    }
}

/// LQR by backward Riccati recursion (affine terms included) and the closed-loop rollout:
/// returns the primal solution and the dynamics multipliers `pi_k = P_{k+1} x_{k+1} + p_{k+1}`.
pub fn lqr<const NX: usize, const NU: usize, const N: usize>(
    qp: &OcpQp<f64, NX, NU, N>,
) -> OcpQpSolution<f64, NX, NU, N> {
    use nalgebra::{DMatrix, DVector};
    let m = |a: &[[f64; NX]; NX]| DMatrix::from_fn(NX, NX, |i, j| a[i][j]);
    let mut p = m(&qp.q_mat_n);
    let mut pv = DVector::from_fn(NX, |i, _| qp.q_vec_n[i]);
    let mut gains = Vec::new();
    let mut values = vec![(p.clone(), pv.clone())];
    for k in (0..N).rev() {
        let a = m(&qp.a[k]);
        let b = DMatrix::from_fn(NX, NU, |i, r| qp.b[k][i][r]);
        let c = DVector::from_fn(NX, |i, _| qp.c[k][i]);
        let q = m(&qp.q_mat[k]);
        let s = DMatrix::from_fn(NU, NX, |r, i| qp.s_mat[k][r][i]);
        let r = DMatrix::from_fn(NU, NU, |i, j| qp.r_mat[k][i][j]);
        let qv = DVector::from_fn(NX, |i, _| qp.q_vec[k][i]);
        let rv = DVector::from_fn(NU, |i, _| qp.r_vec[k][i]);
        let pc = &p * &c + &pv;
        let huu = &r + b.transpose() * &p * &b;
        let hux = &s + b.transpose() * &p * &a;
        let hu = &rv + b.transpose() * &pc;
        let hxx = &q + a.transpose() * &p * &a;
        let hx = &qv + a.transpose() * &pc;
        let inv = huu.try_inverse().expect("Huu invertible");
        let kk = -&inv * &hux;
        let kv = -&inv * &hu;
        p = &hxx + hux.transpose() * &kk;
        p = (&p + p.transpose()) * 0.5;
        pv = &hx + hux.transpose() * &kv;
        gains.push((kk, kv));
        values.push((p.clone(), pv.clone()));
    }
    gains.reverse();
    values.reverse();
    let mut sol = OcpQpSolution::<f64, NX, NU, N>::new();
    let mut x = DVector::from_fn(NX, |i, _| qp.x0[i]);
    for k in 0..N {
        let u = &gains[k].0 * &x + &gains[k].1;
        for i in 0..NX {
            sol.x[k][i] = x[i];
        }
        for r in 0..NU {
            sol.u[k][r] = u[r];
        }
        let a = m(&qp.a[k]);
        let b = DMatrix::from_fn(NX, NU, |i, r| qp.b[k][i][r]);
        let c = DVector::from_fn(NX, |i, _| qp.c[k][i]);
        x = &a * &x + &b * &u + &c;
        let pi = &values[k + 1].0 * &x + &values[k + 1].1;
        for i in 0..NX {
            sol.pi[k][i] = pi[i];
        }
    }
    for i in 0..NX {
        sol.x_n[i] = x[i];
    }
    sol
}

/// Largest absolute difference of the primal parts (`x`, `x_N`, `u`).
pub fn primal_diff<const NX: usize, const NU: usize, const N: usize>(
    a: &OcpQpSolution<f64, NX, NU, N>,
    b: &OcpQpSolution<f64, NX, NU, N>,
) -> f64 {
    let mut d: f64 = 0.0;
    for k in 0..N {
        for i in 0..NX {
            d = d.max((a.x[k][i] - b.x[k][i]).abs());
        }
        for r in 0..NU {
            d = d.max((a.u[k][r] - b.u[k][r]).abs());
        }
    }
    for i in 0..NX {
        d = d.max((a.x_n[i] - b.x_n[i]).abs());
    }
    d
}

/// Largest absolute difference of the multipliers (`pi`, `lam_u`, `lam_x` of nodes `1..N`).
pub fn dual_diff<const NX: usize, const NU: usize, const N: usize>(
    a: &OcpQpSolution<f64, NX, NU, N>,
    b: &OcpQpSolution<f64, NX, NU, N>,
) -> f64 {
    let mut d: f64 = 0.0;
    for k in 0..N {
        for i in 0..NX {
            d = d.max((a.pi[k][i] - b.pi[k][i]).abs());
            if k > 0 {
                d = d.max((a.lam_x[k][i] - b.lam_x[k][i]).abs());
            }
        }
        for r in 0..NU {
            d = d.max((a.lam_u[k][r] - b.lam_u[k][r]).abs());
        }
    }
    for i in 0..NX {
        d = d.max((a.lam_x_n[i] - b.lam_x_n[i]).abs());
    }
    d
}

/// Largest KKT residual of `sol` for `qp` (stationarity, dynamics, x0, bound feasibility,
/// multiplier signs and complementarity, soft-slack optimality), in the sign convention of
/// `mpc_runtime::qp`.
pub fn kkt_residual<const NX: usize, const NU: usize, const N: usize>(
    qp: &OcpQp<f64, NX, NU, N>,
    sol: &OcpQpSolution<f64, NX, NU, N>,
) -> f64 {
    let mut res: f64 = 0.0;
    for i in 0..NX {
        res = res.max((sol.x[0][i] - qp.x0[i]).abs());
    }
    // Bound check of one value with signed multiplier `lam`.
    let bound = |v: f64, lb: f64, ub: f64, lam: f64, soft: bool| -> f64 {
        let (lu, ll) = (lam.max(0.0), (-lam).max(0.0));
        let mut r: f64 = 0.0;
        if soft {
            let (su, sl) = ((v - ub).max(0.0), (lb - v).max(0.0));
            // Per side: slack s = violation, its multiplier eta = l + q s - lam must be
            // non-negative with eta s = 0; lam >= 0 with lam (gap) = 0 where not violated.
            for (s, l, gap) in [(su, lu, ub - v), (sl, ll, v - lb)] {
                if !gap.is_finite() {
                    r = r.max(l);
                    continue;
                }
                let eta = qp.soft_linear + qp.soft_quadratic * s - l;
                r = r.max((-eta).max(0.0)).max((eta * s).abs());
                r = r.max((l * gap.max(0.0)).abs());
            }
        } else {
            r = r.max((lb - v).max(0.0)).max((v - ub).max(0.0));
            r = r.max(if ub.is_finite() {
                (lu * (ub - v)).abs()
            } else {
                lu
            });
            r = r.max(if lb.is_finite() {
                (ll * (v - lb)).abs()
            } else {
                ll
            });
        }
        r
    };
    for k in 0..N {
        let xk = &sol.x[k];
        let uk = &sol.u[k];
        let next = if k + 1 < N { &sol.x[k + 1] } else { &sol.x_n };
        for i in 0..NX {
            let dyn_res = qp.c[k][i]
                + (0..NX).map(|j| qp.a[k][i][j] * xk[j]).sum::<f64>()
                + (0..NU).map(|r| qp.b[k][i][r] * uk[r]).sum::<f64>()
                - next[i];
            res = res.max(dyn_res.abs());
        }
        for r in 0..NU {
            let g = qp.r_vec[k][r]
                + (0..NU).map(|c| qp.r_mat[k][r][c] * uk[c]).sum::<f64>()
                + (0..NX).map(|i| qp.s_mat[k][r][i] * xk[i]).sum::<f64>()
                + (0..NX).map(|i| qp.b[k][i][r] * sol.pi[k][i]).sum::<f64>()
                + sol.lam_u[k][r];
            res = res.max(g.abs());
            res = res.max(bound(
                uk[r],
                qp.lbu[k][r],
                qp.ubu[k][r],
                sol.lam_u[k][r],
                false,
            ));
        }
        if k > 0 {
            for i in 0..NX {
                let g = qp.q_vec[k][i]
                    + (0..NX).map(|j| qp.q_mat[k][i][j] * xk[j]).sum::<f64>()
                    + (0..NU).map(|r| qp.s_mat[k][r][i] * uk[r]).sum::<f64>()
                    + (0..NX).map(|j| qp.a[k][j][i] * sol.pi[k][j]).sum::<f64>()
                    - sol.pi[k - 1][i]
                    + sol.lam_x[k][i];
                res = res.max(g.abs());
                res = res.max(bound(
                    xk[i],
                    qp.lbx[k][i],
                    qp.ubx[k][i],
                    sol.lam_x[k][i],
                    qp.soft[i],
                ));
            }
        }
    }
    for i in 0..NX {
        let g = qp.q_vec_n[i] + (0..NX).map(|j| qp.q_mat_n[i][j] * sol.x_n[j]).sum::<f64>()
            - sol.pi[N - 1][i]
            + sol.lam_x_n[i];
        res = res.max(g.abs());
        res = res.max(bound(
            sol.x_n[i],
            qp.lbx_n[i],
            qp.ubx_n[i],
            sol.lam_x_n[i],
            qp.soft[i],
        ));
    }
    res
}

/// Number of active (nonzero-multiplier) bounds.
pub fn active_count<const NX: usize, const NU: usize, const N: usize>(
    sol: &OcpQpSolution<f64, NX, NU, N>,
) -> usize {
    let tiny = 1e-7;
    sol.lam_u
        .as_flattened()
        .iter()
        .filter(|l| l.abs() > tiny)
        .count()
        + sol.lam_x[1..]
            .as_flattened()
            .iter()
            .filter(|l| l.abs() > tiny)
            .count()
        + sol.lam_x_n.iter().filter(|l| l.abs() > tiny).count()
}

/// Largest absolute multiplier (`pi`, `lam_u`, `lam_x`, `lam_x_n`).
pub fn max_abs_dual<const NX: usize, const NU: usize, const N: usize>(
    sol: &OcpQpSolution<f64, NX, NU, N>,
) -> f64 {
    sol.pi
        .as_flattened()
        .iter()
        .chain(sol.lam_u.as_flattened())
        .chain(sol.lam_x[1..].as_flattened())
        .chain(&sol.lam_x_n)
        .fold(0.0, |m, v| m.max(v.abs()))
}

/// Tolerance of the oracle (the 1e-10).
pub const ORACLE_TOL: f64 = 1e-10;
/// Tighter oracle tolerance, used only when Clarabel at [`ORACLE_TOL`] is the less accurate of
/// the two solutions (larger KKT residual) on a degenerate problem.
pub const ORACLE_TOL_REFINED: f64 = 1e-12;
/// Required agreement with the oracle (multipliers: relative to `1 + max |dual|`).
pub const AGREE: f64 = 1e-6;

#[cfg(feature = "clarabel")]
/// Compares `sol` with Clarabel's solution of `qp`, panicking with `tag` on disagreement.
/// Returns true when the refined oracle was needed.
pub fn check_against_oracle<const NX: usize, const NU: usize, const N: usize>(
    qp: &OcpQp<f64, NX, NU, N>,
    sol: &OcpQpSolution<f64, NX, NU, N>,
    tag: &str,
) -> bool {
    use mpc_runtime::qp::ClarabelOcpQp;
    use mpc_runtime::{OcpQpSolver, QpStatus};
    let mut refined = false;
    let mut tol = ORACLE_TOL;
    loop {
        let mut oracle = ClarabelOcpQp::new(tol);
        let mut reference = OcpQpSolution::new();
        assert_eq!(
            oracle.solve(qp, &mut reference),
            QpStatus::Solved,
            "oracle, {tag}"
        );
        let dp = primal_diff(sol, &reference);
        let dd = dual_diff(sol, &reference);
        let scale = 1.0 + max_abs_dual(&reference);
        if dp < AGREE && dd < AGREE * scale {
            return refined;
        }
        let (ko, ks) = (kkt_residual(qp, &reference), kkt_residual(qp, sol));
        assert!(
            !refined && ko > ks,
            "{tag}: primal diff {dp}, dual diff {dd} (scale {scale}), KKT {ks:e} vs oracle {ko:e}"
        );
        refined = true;
        tol = ORACLE_TOL_REFINED;
    }
}

/// The same problem in `f32`.
pub fn to_f32<const NX: usize, const NU: usize, const N: usize>(
    qp: &OcpQp<f64, NX, NU, N>,
) -> OcpQp<f32, NX, NU, N> {
    let mut q = OcpQp::<f32, NX, NU, N>::new();
    let cast = |d: &mut [f32], s: &[f64]| {
        for (a, b) in d.iter_mut().zip(s) {
            *a = *b as f32;
        }
    };
    cast(
        q.a.as_flattened_mut().as_flattened_mut(),
        qp.a.as_flattened().as_flattened(),
    );
    cast(
        q.b.as_flattened_mut().as_flattened_mut(),
        qp.b.as_flattened().as_flattened(),
    );
    cast(q.c.as_flattened_mut(), qp.c.as_flattened());
    cast(
        q.q_mat.as_flattened_mut().as_flattened_mut(),
        qp.q_mat.as_flattened().as_flattened(),
    );
    cast(
        q.s_mat.as_flattened_mut().as_flattened_mut(),
        qp.s_mat.as_flattened().as_flattened(),
    );
    cast(
        q.r_mat.as_flattened_mut().as_flattened_mut(),
        qp.r_mat.as_flattened().as_flattened(),
    );
    cast(q.q_vec.as_flattened_mut(), qp.q_vec.as_flattened());
    cast(q.r_vec.as_flattened_mut(), qp.r_vec.as_flattened());
    cast(q.q_mat_n.as_flattened_mut(), qp.q_mat_n.as_flattened());
    cast(&mut q.q_vec_n, &qp.q_vec_n);
    cast(q.lbu.as_flattened_mut(), qp.lbu.as_flattened());
    cast(q.ubu.as_flattened_mut(), qp.ubu.as_flattened());
    cast(q.lbx.as_flattened_mut(), qp.lbx.as_flattened());
    cast(q.ubx.as_flattened_mut(), qp.ubx.as_flattened());
    cast(&mut q.lbx_n, &qp.lbx_n);
    cast(&mut q.ubx_n, &qp.ubx_n);
    cast(&mut q.x0, &qp.x0);
    q.soft = qp.soft;
    q.soft_linear = qp.soft_linear as f32;
    q.soft_quadratic = qp.soft_quadratic as f32;
    q
}

/// Largest difference of the inputs of an `f32` and an `f64` solution.
pub fn input_diff_f32<const NX: usize, const NU: usize, const N: usize>(
    a: &OcpQpSolution<f32, NX, NU, N>,
    b: &OcpQpSolution<f64, NX, NU, N>,
) -> f64 {
    a.u.as_flattened()
        .iter()
        .zip(b.u.as_flattened())
        .fold(0.0, |m, (x, y)| m.max((*x as f64 - y).abs()))
}

/// Every non-finite datum (dynamics, cost, bounds, x0, penalties, and x0 at feedback) is
/// reported as `NonFiniteData`, and the solver still solves clean data afterwards.
pub fn check_non_finite_rejected<S: OcpQpSolver<f64, 4, 1, 20>>(
    solver: &mut S,
    base: &OcpQp<f64, 4, 1, 20>,
) {
    let mut sol = OcpQpSolution::new();
    let edits: [fn(&mut OcpQp<f64, 4, 1, 20>); 6] = [
        |q| q.a[3][1][2] = f64::NAN,
        |q| q.q_mat[5][0][0] = f64::INFINITY,
        |q| q.r_vec[2][0] = f64::NAN,
        |q| q.lbx[4][1] = f64::NAN,
        |q| q.x0[0] = f64::INFINITY,
        |q| q.soft_linear = f64::NAN,
    ];
    for edit in edits {
        let mut qp = base.clone();
        edit(&mut qp);
        assert_eq!(solver.solve(&qp, &mut sol), QpStatus::NonFiniteData);
    }
    assert!(solver.prepare(base).is_ok());
    assert_eq!(
        solver.feedback(base, &[f64::NAN; 4], &mut sol),
        QpStatus::NonFiniteData
    );
    assert_eq!(solver.solve(base, &mut sol), QpStatus::Solved);
    assert!(sol.u.as_flattened().iter().all(|u| u.is_finite()));
}
