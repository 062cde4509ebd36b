//! General rows `lg <= C_k x_k + D_k u_k <= ug` (hard and soft): both QP solvers against
//! Clarabel on random problems, and the slack-capacity error of the active set.

#![cfg(feature = "clarabel")]
mod qp_common;

use mpc_runtime::qp::{dense_variables, CondensingActiveSet, RiccatiIpm};
use mpc_runtime::{IpmMode, OcpQp, OcpQpSolution, OcpQpSolver, QpSettings, QpStatus};
use qp_common::*;

/// General rows per stage in the random problems.
const NC: usize = 2;
/// Smallest distance of a hard row's bound from the feasible point it is placed around: keeps
/// the feasible set of the random problems from being a sliver (on which the IPM's speed mode,
/// without regularisation, may stop with diverging duals).
const MIN_WIDTH: f64 = 0.05;

fn settings() -> QpSettings<f64> {
    QpSettings {
        tolerance: 1e-10,
        max_iterations: 500,
        ..QpSettings::default()
    }
}

/// `qp` with `NC` general rows per stage and no bounds on them yet.
fn lift<const NX: usize, const NU: usize, const N: usize>(
    qp: &OcpQp<f64, NX, NU, N>,
) -> OcpQp<f64, NX, NU, N, NC> {
    let mut g = OcpQp::<f64, NX, NU, N, NC>::new();
    g.a = qp.a;
    g.b = qp.b;
    g.c = qp.c;
    g.q_mat = qp.q_mat;
    g.s_mat = qp.s_mat;
    g.r_mat = qp.r_mat;
    g.q_vec = qp.q_vec;
    g.r_vec = qp.r_vec;
    g.q_mat_n = qp.q_mat_n;
    g.q_vec_n = qp.q_vec_n;
    g.lbu = qp.lbu;
    g.ubu = qp.ubu;
    g.lbx = qp.lbx;
    g.ubx = qp.ubx;
    g.lbx_n = qp.lbx_n;
    g.ubx_n = qp.ubx_n;
    g.soft = qp.soft;
    g.soft_linear = qp.soft_linear;
    g.soft_quadratic = qp.soft_quadratic;
    g.x0 = qp.x0;
    g
}

/// A random problem of kind `kind` with `NC` general rows per stage. The rows' bounds are
/// placed around a feasible point that is not the optimum (the solution of the same problem
/// with other gradients), so that hard rows keep the problem feasible and many are active;
/// soft rows (`soft`) are shifted and may exclude it.
fn random_general<const NX: usize, const NU: usize, const N: usize>(
    rng: &mut Rng,
    kind: Kind,
    push: f64,
    soft: bool,
) -> OcpQp<f64, NX, NU, N, NC> {
    let base: OcpQp<f64, NX, NU, N> = random_qp(rng, kind, push);
    let mut other = base.clone();
    for k in 0..N {
        for v in other.q_vec[k].iter_mut().chain(other.r_vec[k].iter_mut()) {
            *v = 10.0 * rng.range(-1.0, 1.0);
        }
    }
    let mut oracle = mpc_runtime::qp::ClarabelOcpQp::new(ORACLE_TOL);
    let mut feasible = OcpQpSolution::new();
    assert_eq!(oracle.solve(&other, &mut feasible), QpStatus::Solved);
    let mut qp = lift(&base);
    if soft {
        qp.soft_g = [true, rng.chance(0.5)];
        if kind != Kind::Soft {
            qp.soft_linear = rng.range(0.0, 2.0);
            qp.soft_quadratic = rng.range(0.5, 20.0);
        }
    }
    for k in 0..N {
        for r in 0..NC {
            for i in 0..NX {
                qp.c_mat[k][r][i] = rng.range(-1.0, 1.0);
            }
            for c in 0..NU {
                qp.d_mat[k][r][c] = rng.range(-1.0, 1.0);
            }
            if rng.chance(0.3) {
                continue;
            }
            let value: f64 = (0..NX)
                .map(|i| qp.c_mat[k][r][i] * feasible.x[k][i])
                .chain((0..NU).map(|c| qp.d_mat[k][r][c] * feasible.u[k][c]))
                .sum();
            let centre = if qp.soft_g[r] {
                value + rng.range(-0.3, 0.3)
            } else {
                value
            };
            if rng.chance(0.8) {
                qp.lg[k][r] = centre - rng.range(MIN_WIDTH, 0.3);
            }
            if rng.chance(0.8) {
                qp.ug[k][r] = centre + rng.range(MIN_WIDTH, 0.3);
            }
        }
    }
    qp
}

/// Largest primal difference and largest multiplier difference (the general rows' included),
/// the latter relative to `1 + max |multiplier|` of `b`.
fn differences<const NX: usize, const NU: usize, const N: usize>(
    a: &OcpQpSolution<f64, NX, NU, N, NC>,
    b: &OcpQpSolution<f64, NX, NU, N, NC>,
) -> (f64, f64) {
    let diff = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
    };
    let primal = diff(a.x.as_flattened(), b.x.as_flattened())
        .max(diff(&a.x_n, &b.x_n))
        .max(diff(a.u.as_flattened(), b.u.as_flattened()));
    let dual = diff(a.pi.as_flattened(), b.pi.as_flattened())
        .max(diff(a.lam_u.as_flattened(), b.lam_u.as_flattened()))
        .max(diff(
            a.lam_x[1..].as_flattened(),
            b.lam_x[1..].as_flattened(),
        ))
        .max(diff(&a.lam_x_n, &b.lam_x_n))
        .max(diff(a.lam_g.as_flattened(), b.lam_g.as_flattened()));
    let scale = 1.0
        + b.pi
            .as_flattened()
            .iter()
            .chain(b.lam_u.as_flattened())
            .chain(b.lam_x[1..].as_flattened())
            .chain(&b.lam_x_n)
            .chain(b.lam_g.as_flattened())
            .fold(0.0f64, |m, v| m.max(v.abs()));
    (primal, dual / scale)
}

/// Solves `count` random problems with `solver` and Clarabel and checks agreement to
/// [`AGREE`]; returns how many problems had an active general row.
fn compare<S, const NX: usize, const NU: usize, const N: usize>(
    solver: &mut S,
    seed: u64,
    count: usize,
    soft: bool,
) -> usize
where
    S: OcpQpSolver<f64, NX, NU, N, NC>,
{
    let mut rng = Rng::new(seed);
    let mut active = 0;
    for case in 0..count {
        let push = [1.0, 5.0, 20.0][case % 3];
        let kind = [Kind::Box, Kind::State, Kind::Soft][case % 3];
        let qp = random_general::<NX, NU, N>(&mut rng, kind, push, soft);
        let tag = format!("N={N} NU={NU} seed {seed} case {case} {kind:?} soft rows {soft}");
        let mut sol = OcpQpSolution::new();
        assert_eq!(solver.solve(&qp, &mut sol), QpStatus::Solved, "{tag}");
        let mut oracle = mpc_runtime::qp::ClarabelOcpQp::new(ORACLE_TOL);
        let mut reference = OcpQpSolution::new();
        assert_eq!(oracle.solve(&qp, &mut reference), QpStatus::Solved, "{tag}");
        let (dp, dd) = differences(&sol, &reference);
        assert!(
            dp < AGREE && dd < AGREE,
            "{tag}: primal diff {dp}, dual diff {dd}"
        );
        if reference
            .lam_g
            .as_flattened()
            .iter()
            .any(|l| l.abs() > 1e-6)
        {
            active += 1;
        }
    }
    active
}

#[test]
fn active_set_agrees_with_clarabel_on_general_rows() {
    for soft in [false, true] {
        let s = u64::from(soft) * 100;
        let mut a =
            CondensingActiveSet::<f64, 4, 1, 20, { dense_variables(20, 1, 4, NC) }, NC>::new(
                settings(),
            );
        let mut b =
            CondensingActiveSet::<f64, 4, 2, 12, { dense_variables(12, 2, 4, NC) }, NC>::new(
                settings(),
            );
        let active = compare(&mut a, s + 1, 30, soft) + compare(&mut b, s + 2, 30, soft);
        // Most problems must have active general rows, or the test would prove little.
        assert!(
            active >= 40,
            "only {active} of 60 problems had an active general row"
        );
    }
}

#[test]
fn interior_point_agrees_with_clarabel_on_general_rows() {
    for soft in [false, true] {
        let s = 1000 + u64::from(soft) * 100;
        let mut active = 0;
        for (i, block) in [1, 3, 20].into_iter().enumerate() {
            for mode in [IpmMode::Robust, IpmMode::Speed] {
                let mut ipm =
                    RiccatiIpm::<f64, 4, 1, 20, NC>::new(QpSettings { mode, ..settings() }, block);
                active += compare(&mut ipm, s + i as u64, 10, soft);
            }
            let mut ipm = RiccatiIpm::<f64, 4, 2, 12, NC>::new(settings(), block);
            active += compare(&mut ipm, s + 10 + i as u64, 10, soft);
        }
        assert!(
            active >= 60,
            "only {active} of 90 problems had an active general row"
        );
    }
}

#[test]
fn too_many_soft_rows_is_a_capacity_error() {
    // Input bounds only, and one soft general row with finite bounds on each of the 10 stages
    // (the other row unbounded): 10 inputs and 10 slacks.
    let mut rng = Rng::new(7);
    let mut qp = random_general::<4, 1, 10>(&mut rng, Kind::Box, 1.0, true);
    qp.soft_g = [true, false];
    for k in 0..10 {
        qp.lg[k] = [qp.lg[k][0].max(-1.0), f64::NEG_INFINITY];
        qp.ug[k] = [qp.ug[k][0].min(1.0).max(qp.lg[k][0]), f64::INFINITY];
    }
    assert_eq!(qp.soft_rows(), 10);
    assert_eq!(dense_variables(10, 1, 0, 1), 20);
    let mut sol = OcpQpSolution::new();
    // One dense variable short.
    let mut short = CondensingActiveSet::<f64, 4, 1, 10, 19, NC>::new(settings());
    assert_eq!(short.solve(&qp, &mut sol), QpStatus::SlackCapacity);
    // The computed size fits.
    let mut fits =
        CondensingActiveSet::<f64, 4, 1, 10, { dense_variables(10, 1, 0, 1) }, NC>::new(settings());
    assert_eq!(fits.solve(&qp, &mut sol), QpStatus::Solved);
    // And so does the worst case of the random problems' kind (4 soft states, 2 soft rows).
    let qp = random_general::<4, 1, 10>(&mut rng, Kind::Soft, 1.0, true);
    let mut worst =
        CondensingActiveSet::<f64, 4, 1, 10, { dense_variables(10, 1, 4, NC) }, NC>::new(settings());
    assert_eq!(worst.solve(&qp, &mut sol), QpStatus::Solved);
}
