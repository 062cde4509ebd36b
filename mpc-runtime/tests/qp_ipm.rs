//! Partial condensing + Riccati interior point: LQR, Clarabel agreement (several block sizes,
//! both modes), infeasibility, bad data and the prepare/feedback split.

mod qp_common;

#[cfg(feature = "clarabel")]
use mpc_runtime::qp::ClarabelOcpQp;
use mpc_runtime::qp::RiccatiIpm;
use mpc_runtime::{IpmMode, OcpQp, OcpQpSolution, OcpQpSolver, QpSettings, QpStatus};
use qp_common::*;

/// KKT residual required of our own solutions.
#[cfg(feature = "clarabel")]
const KKT_TOL: f64 = 1e-8;
/// Required agreement with the Riccati recursion.
const LQR_TOL: f64 = 1e-9;

fn settings(mode: IpmMode) -> QpSettings<f64> {
    QpSettings {
        tolerance: 1e-11,
        max_iterations: 100,
        mode,
    }
}

fn lqr_case<const N: usize, const NU: usize>(seed: u64, block: usize) {
    let mut rng = Rng::new(seed);
    let mut qp: OcpQp<f64, 4, NU, N> = random_qp(&mut rng, Kind::Box, 1.0);
    for k in 0..N {
        qp.lbu[k] = [f64::NEG_INFINITY; NU];
        qp.ubu[k] = [f64::INFINITY; NU];
    }
    let reference = lqr(&qp);
    let mut solver = RiccatiIpm::<f64, 4, NU, N>::new(settings(IpmMode::Speed), block);
    let mut sol = OcpQpSolution::new();
    assert_eq!(solver.solve(&qp, &mut sol), QpStatus::Solved);
    let dp = primal_diff(&sol, &reference);
    let dd = dual_diff(&sol, &reference);
    assert!(
        dp < LQR_TOL,
        "block {block}: primal differs from LQR by {dp}"
    );
    assert!(
        dd < LQR_TOL,
        "block {block}: multipliers differ from LQR by {dd}"
    );
}

#[test]
fn unconstrained_equals_lqr() {
    for seed in 0..4 {
        for block in [1, 3, 20] {
            lqr_case::<20, 1>(seed, block);
        }
        for block in [1, 4, 12] {
            lqr_case::<12, 2>(100 + seed, block);
        }
    }
}

#[cfg(feature = "clarabel")]
fn compare<const N: usize, const NU: usize>(
    seed: u64,
    count: usize,
    kind: Kind,
    many: usize,
    refined: &mut usize,
) -> usize {
    let mut rng = Rng::new(seed);
    let mut with_many = 0;
    for case in 0..count {
        let push = [1.0, 5.0, 20.0][case % 3];
        let block = [1, 2, 5, N][case % 4];
        let mode = [IpmMode::Robust, IpmMode::Speed][case % 2];
        let mut solver = RiccatiIpm::<f64, 4, NU, N>::new(settings(mode), block);
        let qp: OcpQp<f64, 4, NU, N> = random_qp(&mut rng, kind, push);
        let mut sol = OcpQpSolution::new();
        let status = solver.solve(&qp, &mut sol);
        let tag = format!("{kind:?} N={N} NU={NU} case {case} block {block} {mode:?}");
        assert_eq!(status, QpStatus::Solved, "{tag}");
        let kkt = kkt_residual(&qp, &sol);
        assert!(kkt < KKT_TOL, "{tag}: KKT residual {kkt}");
        if check_against_oracle(&qp, &sol, &tag) {
            *refined += 1;
        }
        if active_count(&sol) >= many {
            with_many += 1;
        }
    }
    with_many
}

#[cfg(feature = "clarabel")]
#[test]
fn agrees_with_clarabel_on_random_problems() {
    let mut many = 0;
    let mut total = 0;
    let mut refined = 0;
    for (i, kind) in [Kind::Box, Kind::State, Kind::Soft].into_iter().enumerate() {
        let s = 5000 + 1000 * i as u64;
        many += compare::<20, 1>(s + 1, 30, kind, 8, &mut refined);
        many += compare::<10, 1>(s + 2, 20, kind, 8, &mut refined);
        many += compare::<15, 2>(s + 3, 20, kind, 8, &mut refined);
        total += 70;
    }
    assert!(total >= 200);
    println!("{total} problems, {many} with 8 or more active bounds, {refined} needed the refined oracle");
    // The refined oracle is an exception for degenerate problems, not the rule.
    assert!(
        refined * 10 <= total,
        "{refined} of {total} needed the refined oracle"
    );
    assert!(
        many >= total / 4,
        "only {many} of {total} problems had 8 or more active bounds"
    );
}

#[cfg(feature = "clarabel")]
fn infeasible_case<const N: usize, const NU: usize>(seed: u64, kind: Kind, block: usize) {
    let mut rng = Rng::new(seed);
    let mut qp: OcpQp<f64, 4, NU, N> = random_qp(&mut rng, kind, 1.0);
    make_infeasible(&mut qp, (seed % 4) as usize);
    let mut oracle = ClarabelOcpQp::new(ORACLE_TOL);
    let mut sol = OcpQpSolution::new();
    assert_eq!(oracle.solve(&qp, &mut sol), QpStatus::Infeasible);
    for mode in [IpmMode::Robust, IpmMode::Speed] {
        let mut solver = RiccatiIpm::<f64, 4, NU, N>::new(settings(mode), block);
        assert_eq!(
            solver.solve(&qp, &mut sol),
            QpStatus::Infeasible,
            "seed {seed} {kind:?} block {block} {mode:?}"
        );
    }
}

#[cfg(feature = "clarabel")]
#[test]
fn reports_infeasible() {
    let kinds = [Kind::Box, Kind::State, Kind::Soft];
    for seed in 0..12 {
        infeasible_case::<20, 1>(
            seed,
            kinds[seed as usize % 3],
            [1, 4, 20][seed as usize % 3],
        );
        infeasible_case::<10, 2>(
            50 + seed,
            kinds[seed as usize % 3],
            [1, 3][seed as usize % 2],
        );
    }
}

#[test]
fn non_finite_data_is_reported() {
    let mut rng = Rng::new(7);
    let base: OcpQp<f64, 4, 1, 20> = random_qp(&mut rng, Kind::State, 1.0);
    let mut solver = RiccatiIpm::<f64, 4, 1, 20>::new(settings(IpmMode::Robust), 4);
    check_non_finite_rejected(&mut solver, &base);
}

#[test]
fn prepare_feedback_with_other_x0_equals_solve() {
    let mut rng = Rng::new(21);
    for case in 0..12 {
        let block = [1, 3, 15][case % 3];
        let mut split = RiccatiIpm::<f64, 4, 2, 15>::new(settings(IpmMode::Robust), block);
        let mut whole = RiccatiIpm::<f64, 4, 2, 15>::new(settings(IpmMode::Robust), block);
        let kind = [Kind::Box, Kind::State, Kind::Soft][case % 3];
        let mut qp: OcpQp<f64, 4, 2, 15> = random_qp(&mut rng, kind, 5.0);
        assert!(split.prepare(&qp).is_ok());
        let x0 = [
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        ];
        let mut a = OcpQpSolution::new();
        let sa = split.feedback(&qp, &x0, &mut a);
        qp.x0 = x0;
        let mut b = OcpQpSolution::new();
        let sb = whole.solve(&qp, &mut b);
        assert_eq!(sa, sb);
        if sa == QpStatus::Solved {
            assert!(primal_diff(&a, &b) < 1e-12);
            assert!(dual_diff(&a, &b) < 1e-12);
        }
    }
}

/// Input agreement required of the `f32` interior point. Most problems agree to ~1e-6; on a few
/// heavily constrained ones the polish (whose penalty `f32` rounding keeps small) does not
/// finish and the interior point stops at its tolerance, a few 1e-3 away. (The `f32` active
/// set, the embedded fast path, is held to 1e-3 in `qp_active_set.rs`.)
const F32_AGREE: f64 = 1e-2;

#[test]
fn f32_matches_f64() {
    let mut rng = Rng::new(32);
    let s32 = QpSettings::<f32> {
        tolerance: 1e-4,
        max_iterations: 100,
        mode: IpmMode::Robust,
    };
    let mut worst: f64 = 0.0;
    for case in 0..20 {
        let kind = [Kind::Box, Kind::State, Kind::Soft][case % 3];
        let block = [1, 4, 20][case % 3];
        let qp: OcpQp<f64, 4, 1, 20> = random_qp(&mut rng, kind, 1.0);
        let mut i64s = RiccatiIpm::<f64, 4, 1, 20>::new(settings(IpmMode::Robust), block);
        let mut i32s = RiccatiIpm::<f32, 4, 1, 20>::new(s32, block);
        let (mut x, mut y) = (OcpQpSolution::new(), OcpQpSolution::new());
        assert_eq!(i64s.solve(&qp, &mut x), QpStatus::Solved);
        let st = i32s.solve(&to_f32(&qp), &mut y);
        assert_eq!(st, QpStatus::Solved, "case {case} {kind:?} block {block}");
        let d = input_diff_f32(&y, &x);
        worst = worst.max(d);
    }
    assert!(worst < F32_AGREE, "f32 inputs differ by up to {worst}");
}
