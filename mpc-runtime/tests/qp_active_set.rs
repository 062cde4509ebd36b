//! Full condensing + dual active set: LQR, Clarabel agreement, infeasibility, bad data, warm
//! start and the prepare/feedback split.

mod qp_common;

#[cfg(feature = "clarabel")]
use mpc_runtime::qp::ClarabelOcpQp;
use mpc_runtime::qp::CondensingActiveSet;
use mpc_runtime::{OcpQp, OcpQpSolution, OcpQpSolver, QpSettings, QpStatus};
use qp_common::*;

/// KKT residual required of our own solutions.
#[cfg(feature = "clarabel")]
const KKT_TOL: f64 = 1e-8;
/// Required agreement with the Riccati recursion.
const LQR_TOL: f64 = 1e-9;

fn settings() -> QpSettings<f64> {
    QpSettings {
        tolerance: 1e-10,
        max_iterations: 500,
        ..QpSettings::default()
    }
}

fn lqr_case<const N: usize, const NU: usize, const NZ: usize>(seed: u64) {
    let mut rng = Rng::new(seed);
    let mut qp: OcpQp<f64, 4, NU, N> = random_qp(&mut rng, Kind::Box, 1.0);
    for k in 0..N {
        qp.lbu[k] = [f64::NEG_INFINITY; NU];
        qp.ubu[k] = [f64::INFINITY; NU];
    }
    let reference = lqr(&qp);
    let mut solver = CondensingActiveSet::<f64, 4, NU, N, NZ>::new(settings());
    let mut sol = OcpQpSolution::new();
    assert_eq!(solver.solve(&qp, &mut sol), QpStatus::Solved);
    let dp = primal_diff(&sol, &reference);
    let dd = dual_diff(&sol, &reference);
    assert!(dp < LQR_TOL, "primal differs from LQR by {dp}");
    assert!(dd < LQR_TOL, "multipliers differ from LQR by {dd}");
}

#[test]
fn unconstrained_equals_lqr() {
    for seed in 0..5 {
        lqr_case::<20, 1, 20>(seed);
        lqr_case::<12, 2, 24>(100 + seed);
    }
}

/// Solves `count` random problems and compares with Clarabel; returns how many had at least
/// `many` active bounds.
#[cfg(feature = "clarabel")]
fn compare<const N: usize, const NU: usize, const NZ: usize>(
    seed: u64,
    count: usize,
    kind: Kind,
    many: usize,
    refined: &mut usize,
) -> usize {
    let mut rng = Rng::new(seed);
    let mut solver = CondensingActiveSet::<f64, 4, NU, N, NZ>::new(settings());
    let mut with_many = 0;
    for case in 0..count {
        let push = [1.0, 5.0, 20.0][case % 3];
        let qp: OcpQp<f64, 4, NU, N> = random_qp(&mut rng, kind, push);
        let mut sol = OcpQpSolution::new();
        let status = solver.solve(&qp, &mut sol);
        let tag = format!("{kind:?} N={N} NU={NU} case {case}");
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
        let s = 1000 * i as u64;
        many += compare::<20, 1, 100>(s + 1, 30, kind, 8, &mut refined);
        many += compare::<10, 1, 50>(s + 2, 20, kind, 8, &mut refined);
        many += compare::<15, 2, 90>(s + 3, 20, kind, 8, &mut refined);
        total += 70;
    }
    assert!(total >= 200);
    println!("{total} problems, {many} with 8 or more active bounds, {refined} needed the refined oracle");
    // The refined oracle is an exception for degenerate problems, not the rule.
    assert!(
        refined * 10 <= total,
        "{refined} of {total} needed the refined oracle"
    );
    // Many of them must have many active bounds.
    assert!(
        many >= total / 4,
        "only {many} of {total} problems had 8 or more active bounds"
    );
}

#[cfg(feature = "clarabel")]
fn infeasible_case<const N: usize, const NU: usize, const NZ: usize>(seed: u64, kind: Kind) {
    let mut rng = Rng::new(seed);
    let mut qp: OcpQp<f64, 4, NU, N> = random_qp(&mut rng, kind, 1.0);
    make_infeasible(&mut qp, (seed % 4) as usize);
    let mut oracle = ClarabelOcpQp::new(ORACLE_TOL);
    let mut sol = OcpQpSolution::new();
    assert_eq!(oracle.solve(&qp, &mut sol), QpStatus::Infeasible);
    let mut solver = CondensingActiveSet::<f64, 4, NU, N, NZ>::new(settings());
    assert_eq!(
        solver.solve(&qp, &mut sol),
        QpStatus::Infeasible,
        "seed {seed} {kind:?}"
    );
}

#[cfg(feature = "clarabel")]
#[test]
fn reports_infeasible() {
    for seed in 0..12 {
        infeasible_case::<20, 1, 100>(
            seed,
            [Kind::Box, Kind::State, Kind::Soft][seed as usize % 3],
        );
        infeasible_case::<10, 2, 60>(
            50 + seed,
            [Kind::Box, Kind::State, Kind::Soft][seed as usize % 3],
        );
    }
}

#[test]
fn non_finite_data_is_reported() {
    let mut rng = Rng::new(7);
    let base: OcpQp<f64, 4, 1, 20> = random_qp(&mut rng, Kind::State, 1.0);
    let mut solver = CondensingActiveSet::<f64, 4, 1, 20, 20>::new(settings());
    check_non_finite_rejected(&mut solver, &base);
}

#[test]
fn warm_start_equals_cold_start_and_saves_iterations() {
    let mut rng = Rng::new(11);
    let mut warm = CondensingActiveSet::<f64, 4, 1, 20, 100>::new(settings());
    let mut cold = CondensingActiveSet::<f64, 4, 1, 20, 100>::new(settings());
    cold.warm_start = false;
    let (mut warm_iters, mut cold_iters) = (0, 0);
    for case in 0..30 {
        let kind = [Kind::State, Kind::Soft][case % 2];
        let qp: OcpQp<f64, 4, 1, 20> = random_qp(&mut rng, kind, 10.0);
        let mut a = OcpQpSolution::new();
        let mut b = OcpQpSolution::new();
        assert_eq!(cold.solve(&qp, &mut a), QpStatus::Solved);
        // Warm: first a solve from a perturbed x0 (sets the working set), then the real one.
        assert!(warm.prepare(&qp).is_ok());
        let mut x0 = qp.x0;
        x0[0] += 0.01;
        let mut tmp = OcpQpSolution::new();
        assert_eq!(warm.feedback(&qp, &x0, &mut tmp), QpStatus::Solved);
        assert_eq!(warm.feedback(&qp, &qp.x0, &mut b), QpStatus::Solved);
        assert!(
            primal_diff(&a, &b) < 1e-9,
            "case {case}: {}",
            primal_diff(&a, &b)
        );
        assert!(
            dual_diff(&a, &b) < 1e-8,
            "case {case}: {}",
            dual_diff(&a, &b)
        );
        warm_iters += b.iterations;
        cold_iters += a.iterations;
    }
    assert!(
        warm_iters < cold_iters,
        "warm {warm_iters} vs cold {cold_iters} iterations"
    );
}

#[test]
fn prepare_feedback_with_other_x0_equals_solve() {
    let mut rng = Rng::new(21);
    let mut split = CondensingActiveSet::<f64, 4, 2, 15, 90>::new(settings());
    let mut whole = CondensingActiveSet::<f64, 4, 2, 15, 90>::new(settings());
    for case in 0..20 {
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
            assert!(primal_diff(&a, &b) < 1e-9);
            assert!(dual_diff(&a, &b) < 1e-8);
        }
    }
}

/// Input agreement required of the `f32` build (what a Cortex-M4F runs).
const F32_AGREE: f64 = 1e-3;

#[test]
fn f32_matches_f64() {
    let mut rng = Rng::new(31);
    let s64 = settings();
    let s32 = QpSettings::<f32> {
        tolerance: 1e-5,
        max_iterations: 500,
        ..QpSettings::default()
    };
    let mut a64 = CondensingActiveSet::<f64, 4, 1, 20, 100>::new(s64);
    let mut a32 = CondensingActiveSet::<f32, 4, 1, 20, 100>::new(s32);
    for case in 0..20 {
        let kind = [Kind::Box, Kind::State, Kind::Soft][case % 3];
        let qp: OcpQp<f64, 4, 1, 20> = random_qp(&mut rng, kind, 1.0);
        let (mut x, mut y) = (OcpQpSolution::new(), OcpQpSolution::new());
        assert_eq!(a64.solve(&qp, &mut x), QpStatus::Solved);
        assert_eq!(
            a32.solve(&to_f32(&qp), &mut y),
            QpStatus::Solved,
            "case {case}"
        );
        let d = input_diff_f32(&y, &x);
        assert!(
            d < F32_AGREE,
            "case {case} {kind:?}: f32 inputs differ by {d}"
        );
    }
}

/// A caller's deadline stops the dual iterations: `feedback_until` returns `Timeout` after
/// exactly the iterations it allowed, keeps the working set reached, and the next solves go on
/// from it to the same solution as an unstopped solve.
#[test]
fn a_deadline_stops_the_iterations_and_the_next_solve_goes_on() {
    let mut rng = Rng::new(23);
    let mut tested = 0;
    for case in 0..20 {
        let qp: OcpQp<f64, 4, 1, 20> = random_qp(&mut rng, Kind::State, 10.0);
        let mut free = CondensingActiveSet::<f64, 4, 1, 20, 20>::new(settings());
        let mut reference = OcpQpSolution::new();
        assert_eq!(free.solve(&qp, &mut reference), QpStatus::Solved);
        let needed = reference.iterations;
        if needed < 4 {
            continue;
        }
        tested += 1;
        let allowed = needed / 2;
        let mut stopped = CondensingActiveSet::<f64, 4, 1, 20, 20>::new(settings());
        let mut sol = OcpQpSolution::new();
        let mut asked = 0;
        let status = stopped.solve_until(&qp, &mut sol, &mut || {
            asked += 1;
            asked <= allowed
        });
        assert_eq!(status, QpStatus::Timeout, "case {case}");
        assert_eq!(sol.iterations, allowed, "case {case}");
        assert!(
            stopped.working_set_size() > 0,
            "case {case}: working set dropped"
        );
        // Goes on from the working set reached: fewer iterations than from cold.
        assert_eq!(stopped.feedback(&qp, &qp.x0, &mut sol), QpStatus::Solved);
        assert!(
            sol.iterations < needed,
            "case {case}: {} >= {needed}",
            sol.iterations
        );
        assert!(primal_diff(&sol, &reference) < 1e-9, "case {case}");
    }
    assert!(
        tested >= 5,
        "only {tested} problems needed 4 or more iterations"
    );
}

/// The RTI case: `prepare` of the next, slightly changed QP re-enters the working set of the
/// last solve (factored there, before any `x0`), and the feedback from it reaches the solution
/// of a cold solve, in fewer iterations.
#[test]
fn the_working_set_prepare_re_enters_warm_starts_the_next_qp() {
    let mut rng = Rng::new(31);
    let mut warm = CondensingActiveSet::<f64, 4, 1, 20, 100>::new(settings());
    let mut cold = CondensingActiveSet::<f64, 4, 1, 20, 100>::new(settings());
    cold.warm_start = false;
    let (mut warm_iters, mut cold_iters, mut entered) = (0, 0, 0);
    for case in 0..30 {
        let kind = [Kind::State, Kind::Soft][case % 2];
        let qp: OcpQp<f64, 4, 1, 20> = random_qp(&mut rng, kind, 10.0);
        let mut first = OcpQpSolution::new();
        assert_eq!(warm.solve(&qp, &mut first), QpStatus::Solved);
        let stored = warm.working_set_size();
        // The next linearisation: gradients and the initial state moved a little.
        let mut next = qp.clone();
        for k in 0..20 {
            next.r_vec[k][0] += 0.01 * rng.range(-1.0, 1.0);
            next.q_vec[k][0] += 0.01 * rng.range(-1.0, 1.0);
        }
        next.x0[1] += 0.01;
        assert!(warm.prepare(&next).is_ok());
        // Re-entered at once (no row of a solved working set is dependent).
        assert_eq!(warm.working_set_size(), stored, "case {case}");
        entered += stored;
        let mut a = OcpQpSolution::new();
        let mut b = OcpQpSolution::new();
        assert_eq!(warm.feedback(&next, &next.x0, &mut a), QpStatus::Solved);
        assert_eq!(cold.solve(&next, &mut b), QpStatus::Solved);
        assert!(
            primal_diff(&a, &b) < 1e-9,
            "case {case}: {}",
            primal_diff(&a, &b)
        );
        assert!(
            dual_diff(&a, &b) < 1e-8,
            "case {case}: {}",
            dual_diff(&a, &b)
        );
        warm_iters += a.iterations;
        cold_iters += b.iterations;
    }
    assert!(entered > 30, "only {entered} rows re-entered");
    assert!(
        2 * warm_iters < cold_iters,
        "warm {warm_iters} vs cold {cold_iters} iterations"
    );
}

/// `feedback_primal_until` leaves the dynamics multipliers, `fill_pi` fills them: together
/// bit for bit what `feedback` gives.
#[test]
fn the_primal_feedback_and_fill_pi_equal_the_feedback() {
    let mut rng = Rng::new(41);
    let mut full = CondensingActiveSet::<f64, 4, 1, 20, 100>::new(settings());
    let mut primal = CondensingActiveSet::<f64, 4, 1, 20, 100>::new(settings());
    for case in 0..12 {
        let kind = [Kind::Box, Kind::State, Kind::Soft][case % 3];
        let qp: OcpQp<f64, 4, 1, 20> = random_qp(&mut rng, kind, 10.0);
        assert!(full.prepare(&qp).is_ok());
        assert!(primal.prepare(&qp).is_ok());
        let mut a = OcpQpSolution::new();
        let mut b = OcpQpSolution::new();
        // (A non-zero `pi` on entry: the primal feedback must leave it as it is.)
        b.pi = [[1.0; 4]; 20];
        assert_eq!(full.feedback(&qp, &qp.x0, &mut a), QpStatus::Solved);
        let (status, pending) = primal.feedback_primal_until(&qp, &qp.x0, &mut b, &mut || true);
        assert_eq!(status, QpStatus::Solved);
        assert!(pending);
        assert_eq!(b.pi, [[1.0; 4]; 20], "case {case}");
        assert_eq!((a.x, a.x_n, a.u), (b.x, b.x_n, b.u), "case {case}");
        b.fill_pi(&qp);
        assert_eq!(a.pi, b.pi, "case {case}");
    }
}
