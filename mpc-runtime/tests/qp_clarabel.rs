//! The Clarabel backend: LQR, its multipliers (KKT in the sign convention of `qp`), bad data,
//! and cross-checks of the two in-house solvers against each other.

#![cfg(feature = "clarabel")]

mod qp_common;

use mpc_runtime::qp::{ClarabelOcpQp, CondensingActiveSet, RiccatiIpm};
use mpc_runtime::{OcpQp, OcpQpSolution, OcpQpSolver, QpSettings, QpStatus};
use qp_common::*;

/// Required agreement with the Riccati recursion.
const LQR_TOL: f64 = 1e-9;
/// KKT residual required of Clarabel's solutions at the oracle tolerance.
const ORACLE_KKT: f64 = 1e-7;
/// Agreement required between the two exact in-house solvers.
const CROSS_TOL: f64 = 1e-8;

#[test]
fn unconstrained_equals_lqr() {
    for seed in 0..5 {
        let mut rng = Rng::new(300 + seed);
        let mut qp: OcpQp<f64, 4, 2, 15> = random_qp(&mut rng, Kind::Box, 1.0);
        for k in 0..15 {
            qp.lbu[k] = [f64::NEG_INFINITY; 2];
            qp.ubu[k] = [f64::INFINITY; 2];
        }
        let reference = lqr(&qp);
        let mut solver = ClarabelOcpQp::new(ORACLE_TOL);
        let mut sol = OcpQpSolution::new();
        assert_eq!(solver.solve(&qp, &mut sol), QpStatus::Solved);
        let dp = primal_diff(&sol, &reference);
        let dd = dual_diff(&sol, &reference);
        assert!(dp < LQR_TOL, "primal differs from LQR by {dp}");
        assert!(dd < LQR_TOL, "multipliers differ from LQR by {dd}");
    }
}

#[test]
fn multipliers_satisfy_kkt_in_our_sign_convention() {
    let mut rng = Rng::new(77);
    let mut oracle = ClarabelOcpQp::new(ORACLE_TOL);
    for case in 0..30 {
        let kind = [Kind::Box, Kind::State, Kind::Soft][case % 3];
        let qp: OcpQp<f64, 4, 1, 20> = random_qp(&mut rng, kind, 5.0);
        let mut sol = OcpQpSolution::new();
        assert_eq!(oracle.solve(&qp, &mut sol), QpStatus::Solved);
        let kkt = kkt_residual(&qp, &sol);
        assert!(kkt < ORACLE_KKT, "case {case} {kind:?}: KKT {kkt}");
        // Flipping the sign convention must break stationarity (the check can fail).
        let mut flipped = sol;
        for l in flipped.lam_u.as_flattened_mut() {
            *l = -*l;
        }
        if active_count(&sol) > 0 {
            assert!(kkt_residual(&qp, &flipped) > 1e-3);
        }
    }
}

#[test]
fn non_finite_data_is_reported() {
    let mut rng = Rng::new(8);
    let base: OcpQp<f64, 4, 1, 10> = random_qp(&mut rng, Kind::State, 1.0);
    let mut solver = ClarabelOcpQp::new(ORACLE_TOL);
    let mut sol = OcpQpSolution::new();
    let mut qp = base.clone();
    qp.b[2][1][0] = f64::NAN;
    assert_eq!(solver.solve(&qp, &mut sol), QpStatus::NonFiniteData);
    let mut qp = base.clone();
    qp.x0[3] = f64::NEG_INFINITY;
    assert_eq!(solver.solve(&qp, &mut sol), QpStatus::NonFiniteData);
    assert_eq!(solver.solve(&base, &mut sol), QpStatus::Solved);
}

#[test]
fn active_set_and_interior_point_agree() {
    let mut rng = Rng::new(99);
    let settings = QpSettings {
        tolerance: 1e-11,
        max_iterations: 500,
        ..QpSettings::default()
    };
    let mut active = CondensingActiveSet::<f64, 4, 2, 12, 72>::new(settings);
    for case in 0..40 {
        let kind = [Kind::Box, Kind::State, Kind::Soft][case % 3];
        let qp: OcpQp<f64, 4, 2, 12> = random_qp(&mut rng, kind, [0.5, 3.0, 10.0][case % 3]);
        let mut ipm = RiccatiIpm::<f64, 4, 2, 12>::new(settings, 1 + case % 12);
        let (mut a, mut b) = (OcpQpSolution::new(), OcpQpSolution::new());
        assert_eq!(active.solve(&qp, &mut a), QpStatus::Solved, "case {case}");
        let st = ipm.solve(&qp, &mut b);
        assert_eq!(
            st,
            QpStatus::Solved,
            "case {case}: {} iterations, {} polish attempts, {} steps",
            b.iterations,
            ipm.polish_attempts(),
            ipm.polish_iterations()
        );
        let dp = primal_diff(&a, &b);
        let dd = dual_diff(&a, &b);
        assert!(dp < CROSS_TOL, "case {case} {kind:?}: primal {dp}");
        assert!(
            dd < CROSS_TOL * (1.0 + max_abs_dual(&a)),
            "case {case} {kind:?}: dual {dd}"
        );
    }
}
