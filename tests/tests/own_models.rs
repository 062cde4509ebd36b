//! Models of other shapes than the double pendulum, compiled by this crate's `build.rs` from
//! `examples/models/` through the public API: their sensitivities and constraint Jacobians
//! against finite differences, and their SQP-RTI closed loops reaching the target.

use examples::own_model::{self, rti_closed_loop};
use mpc_runtime::OcpModel;

/// The cart-pole as compiled in this crate (the tests use part of it).
#[allow(dead_code)]
mod cartpole {
    mpc_runtime::include_model!("cartpole");
}

/// The unicycle as compiled in this crate (the tests use part of it).
#[allow(dead_code)]
mod unicycle {
    mpc_runtime::include_model!("unicycle");
}

/// Central-difference step.
const FD_STEP: f64 = 1e-6;
/// Allowed difference between an exact derivative and its central difference, relative to
/// `1 + |derivative|` (the truncation and rounding error of the difference is about 1e-9 here).
const FD_TOLERANCE: f64 = 1e-6;

/// Pseudo-random points in `[-scale, scale]`, deterministic.
fn points<const N: usize>(seed: u64, scale: f64, count: usize) -> Vec<[f64; N]> {
    let mut s = seed;
    let mut next = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * scale
    };
    (0..count)
        .map(|_| std::array::from_fn(|_| next()))
        .collect()
}

/// `rk4_sensitivity`'s `A` and `B` against central differences of `rk4` (through the model's
/// `OcpModel` implementation), and its `x_next` equal to `rk4`.
fn check_sensitivities<M: OcpModel<f64, NX, NU>, const NX: usize, const NU: usize>(
    model: &M,
    dt: f64,
    seed: u64,
) {
    let xs = points::<NX>(seed, 2.0, 16);
    let us = points::<NU>(seed + 1, 3.0, 16);
    for (x, u) in xs.iter().zip(&us) {
        let s = model.discrete_sensitivity(x, u, dt);
        assert_eq!(s.x_next, model.discrete(x, u, dt));
        for j in 0..NX + NU {
            let (mut xp, mut xm, mut up, mut um) = (*x, *x, *u, *u);
            if j < NX {
                xp[j] += FD_STEP;
                xm[j] -= FD_STEP;
            } else {
                up[j - NX] += FD_STEP;
                um[j - NX] -= FD_STEP;
            }
            let (fp, fm) = (model.discrete(&xp, &up, dt), model.discrete(&xm, &um, dt));
            for i in 0..NX {
                let fd = (fp[i] - fm[i]) / (2.0 * FD_STEP);
                let exact = if j < NX { s.a[i][j] } else { s.b[i][j - NX] };
                assert!(
                    (exact - fd).abs() <= FD_TOLERANCE * (1.0 + exact.abs()),
                    "d x_next[{i}] / d (x, u)[{j}] at x = {x:?}, u = {u:?}: {exact} vs {fd}"
                );
            }
        }
    }
}

#[test]
fn cartpole_sensitivities_match_finite_differences() {
    let model = cartpole::Model::new(own_model::cartpole::PARAMS);
    check_sensitivities(&model, own_model::cartpole::CONTROL_DT, 7);
}

#[test]
fn unicycle_sensitivities_match_finite_differences() {
    let model = unicycle::Model::new(own_model::unicycle::PARAMS);
    check_sensitivities(&model, own_model::unicycle::CONTROL_DT, 11);
}

#[test]
fn unicycle_obstacle_jacobian_matches_finite_differences() {
    let p = own_model::unicycle::PARAMS;
    for x in points::<3>(5, 2.0, 16) {
        let u = [0.3, -0.2];
        let (jx, ju) = unicycle::obstacle_jacobian(&x, &u, &p);
        assert_eq!(ju, [[0.0; 2]]);
        for j in 0..3 {
            let (mut xp, mut xm) = (x, x);
            xp[j] += FD_STEP;
            xm[j] -= FD_STEP;
            let fd = (unicycle::obstacle(&xp, &u, &p)[0] - unicycle::obstacle(&xm, &u, &p)[0])
                / (2.0 * FD_STEP);
            assert!(
                (jx[0][j] - fd).abs() <= FD_TOLERANCE * (1.0 + fd.abs()),
                "d h / d x[{j}] at {x:?}: {} vs {fd}",
                jx[0][j]
            );
        }
        let h = (x[0] - p[0]).powi(2) + (x[1] - p[1]).powi(2);
        assert!((unicycle::obstacle(&x, &u, &p)[0] - h).abs() < 1e-12);
    }
}

/// The modules this crate compiled are the ones the examples use (same definition, same text).
#[test]
fn modules_match_the_examples_and_name_their_symbols() {
    assert_eq!(cartpole::STATE_NAMES, ["p", "theta", "v", "omega"]);
    assert_eq!(cartpole::INPUT_NAMES, ["force"]);
    assert_eq!(unicycle::INPUT_NAMES, own_model::unicycle::INPUT_NAMES);
    assert_eq!(cartpole::OP_COUNTS, own_model::cartpole::OP_COUNTS);
    assert_eq!(unicycle::OP_COUNTS, own_model::unicycle::OP_COUNTS);
    assert_eq!(unicycle::OBSTACLE_DIM, 1);
    assert_eq!(unicycle::NH, 1);
    // The model's stacked path constraints are the obstacle function and its Jacobians.
    let (p, x, u) = (own_model::unicycle::PARAMS, [0.3, -0.2, 1.0], [0.5, 0.1]);
    let model = unicycle::Model::new(p);
    let pc = model
        .path_constraint::<1>(&x, &u)
        .expect("one path constraint row");
    let (jx, ju) = unicycle::obstacle_jacobian(&x, &u, &p);
    assert_eq!(pc.h, unicycle::obstacle(&x, &u, &p));
    assert_eq!((pc.dh_dx, pc.dh_du), (jx, ju));
    assert!(model.path_constraint::<2>(&x, &u).is_none());
    let cart = cartpole::Model::new(own_model::cartpole::PARAMS);
    assert!(cart.path_constraint::<1>(&[0.0; 4], &[0.0]).is_none());
}

/// Shooting intervals of the cart-pole's horizon (as in the example).
const CARTPOLE_N: usize = own_model::cartpole::INTERVALS;
/// Closed-loop duration of the cart-pole (control intervals, 5 s).
const CARTPOLE_STEPS: usize = 100;
/// Largest distance from upright at the centre of the track at the end: angle (rad), position (m).
const CARTPOLE_TOLERANCE: [f64; 2] = [0.02, 0.02];
/// How far past the track limit the plant may go between the controller's nodes (m).
const TRACK_SLACK: f64 = 0.01;

#[test]
fn cartpole_swings_up_in_closed_loop_within_the_track() {
    use own_model::cartpole::{swing_up, CONTROL_DT, PARAMS, TRACK_LIMIT};
    let model = cartpole::Model::new(PARAMS);
    let x0 = own_model::cartpole::START;
    let def = swing_up::<CARTPOLE_N>();
    let run = rti_closed_loop::<_, 4, 1, CARTPOLE_N, CARTPOLE_N, 0>(
        &model,
        &def,
        x0,
        CONTROL_DT,
        CARTPOLE_STEPS,
    );
    let end = run.x.last().unwrap();
    assert_eq!(run.failed, 0);
    assert!(
        end[1].abs() < CARTPOLE_TOLERANCE[0] && end[0].abs() < CARTPOLE_TOLERANCE[1],
        "not upright at the centre: {end:?}"
    );
    let widest = run.x.iter().map(|x| x[0].abs()).fold(0.0, f64::max);
    assert!(
        widest <= TRACK_LIMIT + TRACK_SLACK,
        "left the track: {widest}"
    );
    let force = run.u.iter().map(|u| u[0].abs()).fold(0.0, f64::max);
    assert!(force <= own_model::cartpole::FORCE_LIMIT);
}

/// Shooting intervals of the unicycle's horizon (as in the example).
const UNICYCLE_N: usize = own_model::unicycle::INTERVALS;
/// Closed-loop duration of the unicycle (control intervals, as in the example).
const UNICYCLE_STEPS: usize = own_model::unicycle::STEPS;
/// Largest distance from the parking pose at the end: position (m), heading (rad).
const UNICYCLE_TOLERANCE: [f64; 2] = [0.05, 0.05];
/// How far inside the obstacle's radius the closed loop's states may come (m): the constraint
/// holds at the controller's nodes, the plant is integrated between them.
const OBSTACLE_TOLERANCE: f64 = 0.01;
/// The unicycle's dense QP: its inputs and one slack per stage for the soft obstacle row.
const UNICYCLE_NZ: usize = mpc_runtime::qp::dense_variables(UNICYCLE_N, 2, 0, unicycle::NH);

#[test]
fn unicycle_parks_in_closed_loop_within_the_corridor_around_the_obstacle() {
    use own_model::unicycle::{clearance, parking, CONTROL_DT, CORRIDOR, OBSTACLE_RADIUS, PARAMS};
    let model = unicycle::Model::new(PARAMS);
    let def = parking::<UNICYCLE_N>();
    let run = rti_closed_loop::<_, 3, 2, UNICYCLE_N, UNICYCLE_NZ, { unicycle::NH }>(
        &model,
        &def,
        own_model::unicycle::START,
        CONTROL_DT,
        UNICYCLE_STEPS,
    );
    let closest = clearance(&run);
    assert!(
        closest >= OBSTACLE_RADIUS - OBSTACLE_TOLERANCE,
        "came {closest} m from the obstacle's centre (radius {OBSTACLE_RADIUS} m)"
    );
    let end = run.x.last().unwrap();
    assert_eq!(run.failed, 0);
    assert!(
        end[0].hypot(end[1]) < UNICYCLE_TOLERANCE[0] && end[2].abs() < UNICYCLE_TOLERANCE[1],
        "not parked: {end:?}"
    );
    for x in &run.x {
        assert!(
            x[1] >= CORRIDOR[0] - 1e-3 && x[1] <= CORRIDOR[1] + 1e-3,
            "left the corridor: {x:?}"
        );
    }
}

/// Without the path constraint the same closed loop drives through the obstacle: the
/// constraint, not the cost or the corridor, keeps it out.
#[test]
fn unicycle_without_the_obstacle_constraint_goes_through_it() {
    use own_model::unicycle::{clearance, parking_ignoring_obstacle, CONTROL_DT, OBSTACLE_RADIUS};
    let model = unicycle::Model::new(own_model::unicycle::PARAMS);
    let run = rti_closed_loop::<_, 3, 2, UNICYCLE_N, { 2 * UNICYCLE_N }, 0>(
        &model,
        &parking_ignoring_obstacle::<UNICYCLE_N>(),
        own_model::unicycle::START,
        CONTROL_DT,
        UNICYCLE_STEPS,
    );
    let closest = clearance(&run);
    assert!(
        closest < OBSTACLE_RADIUS - OBSTACLE_TOLERANCE,
        "kept {closest} m from the obstacle's centre without the constraint"
    );
}

/// Asserts that `solver` refuses `def` for `model` with `InvalidInput`, in a full solve and in
/// a real-time iteration's preparation alike.
fn assert_refused<S, M, const NX: usize, const NU: usize, const N: usize, const NC: usize>(
    solver: &mut S,
    model: &M,
    def: &mpc_runtime::nlp::OcpDefinition<f64, NX, NU, N, NC>,
    x0: &[f64; NX],
) where
    S: mpc_runtime::nlp::NlpSolver<f64, NX, NU, N, NC>,
    M: OcpModel<f64, NX, NU>,
{
    use mpc_runtime::nlp::{NlpStatus, NoClock};
    assert_eq!(
        solver.solve(model, def, x0, 0.0, &NoClock),
        NlpStatus::InvalidInput
    );
    assert_eq!(
        solver.prepare(model, def, 0.1, &NoClock),
        NlpStatus::InvalidInput
    );
}

/// An `OcpDefinition` asking for more path constraints than the model has is refused with a
/// status of its own, not solved with missing rows.
#[test]
fn path_constraint_count_mismatch_is_invalid_input() {
    use mpc_runtime::nlp::sqp::{SqpSettings, SqpSolver};
    use mpc_runtime::nlp::{NlpSolver, NoClock, OcpDefinition};
    use mpc_runtime::qp::CondensingActiveSet;
    let model = unicycle::Model::new(own_model::unicycle::PARAMS);
    let def = OcpDefinition::<f64, 3, 2, 10, 2>::new(1.0);
    let qp = CondensingActiveSet::<f64, 3, 2, 10, 20, 2>::default();
    let mut solver = SqpSolver::new(SqpSettings::default(), qp);
    let x0 = own_model::unicycle::START;
    assert_refused(&mut solver, &model, &def, &x0);
    // The model's own count is accepted.
    let def = OcpDefinition::<f64, 3, 2, 10, { unicycle::NH }>::new(1.0);
    let qp = CondensingActiveSet::<f64, 3, 2, 10, 20, { unicycle::NH }>::default();
    let mut solver = SqpSolver::new(SqpSettings::default(), qp);
    assert!(solver.solve(&model, &def, &x0, 0.0, &NoClock).is_usable());
}

/// A cost term the model does not define (the cart-pole has only `linear`) is refused by every
/// solver with `InvalidInput`, not evaluated; the model's own terms are accepted.
#[test]
fn cost_term_the_model_lacks_is_invalid_input() {
    use mpc_runtime::nlp::ddp::{DdpSettings, DdpSolver};
    use mpc_runtime::nlp::sqp::{SqpSettings, SqpSolver};
    use mpc_runtime::nlp::{NlpSolver, NoClock, OcpDefinition};
    use mpc_runtime::qp::CondensingActiveSet;
    use mpc_runtime::CostTerm;
    const N: usize = 10;
    const NX: usize = cartpole::NX;
    const NU: usize = cartpole::NU;
    let model = cartpole::Model::new(own_model::cartpole::PARAMS);
    assert_eq!(cartpole::COST_TERM_NAMES, ["linear"]);
    assert_eq!(model.cost_terms(), 1);
    let x0 = [0.0; NX];
    let missing = CostTerm::new(1);
    for (stage, terminal) in [(missing, CostTerm::LINEAR), (CostTerm::LINEAR, missing)] {
        let mut def = OcpDefinition::<f64, NX, NU, N>::new(1.0);
        def.stage_cost = stage;
        def.terminal_cost = terminal;
        let qp = CondensingActiveSet::<f64, NX, NU, N, { N * NU }>::default();
        let mut sqp = SqpSolver::new(SqpSettings::default(), qp);
        assert_refused(&mut sqp, &model, &def, &x0);
        let mut ddp = DdpSolver::new(DdpSettings::default());
        assert_refused(&mut ddp, &model, &def, &x0);
        def.stage_cost = cartpole::cost_term::LINEAR;
        def.terminal_cost = cartpole::cost_term::LINEAR;
        assert!(sqp.solve(&model, &def, &x0, 0.0, &NoClock).is_usable());
        assert!(ddp.solve(&model, &def, &x0, 0.0, &NoClock).is_usable());
    }
}

/// The unicycle's stage term in `(x, u)` (`tracking_cost`: the state residuals plus the input
/// residuals with the model's input weights) selected as the stage cost gives SQP and DDP the
/// same solution as the linear state term plus the solvers' input term with those weights, and
/// not the one without the input term.
#[test]
fn unicycle_stage_term_is_the_stage_cost() {
    use mpc_runtime::nlp::ddp::{DdpSettings, DdpSolver};
    use mpc_runtime::nlp::sqp::{SqpSettings, SqpSolver};
    use mpc_runtime::nlp::{NlpSolver, NoClock, OcpDefinition, Trajectory};
    use mpc_runtime::qp::CondensingActiveSet;
    use own_model::unicycle::{parking_ignoring_obstacle, INPUT_WEIGHTS, PARAMS, START};
    const N: usize = 20;
    let model = unicycle::Model::new(PARAMS);
    assert_eq!(model.stage_terms(), 1);
    assert_eq!(
        unicycle::cost_term::TRACKING_COST.index(),
        model.cost_terms()
    );
    let reference = parking_ignoring_obstacle::<N>();
    assert_eq!(reference.r, INPUT_WEIGHTS);
    let mut with_term = reference.clone();
    with_term.stage_cost = unicycle::cost_term::TRACKING_COST;
    with_term.r = [0.0; unicycle::NU];
    let mut without_inputs = reference.clone();
    without_inputs.r = [0.0; unicycle::NU];
    let sqp = |def: &OcpDefinition<f64, 3, 2, N>| {
        let qp = CondensingActiveSet::<f64, 3, 2, N, { 2 * N }>::default();
        let mut solver = SqpSolver::new(SqpSettings::default(), qp);
        assert!(solver.solve(&model, def, &START, 0.0, &NoClock).is_usable());
        *solver.iterate()
    };
    let ddp = |def: &OcpDefinition<f64, 3, 2, N>| {
        let mut solver = DdpSolver::new(DdpSettings::default());
        assert!(solver.solve(&model, def, &START, 0.0, &NoClock).is_usable());
        *solver.iterate()
    };
    let distance = |a: &Trajectory<f64, 3, 2, N>, b: &Trajectory<f64, 3, 2, N>| {
        a.u.iter()
            .flatten()
            .zip(b.u.iter().flatten())
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
    };
    for solve in [&sqp as &dyn Fn(&_) -> _, &ddp] {
        let (a, b, c) = (solve(&reference), solve(&with_term), solve(&without_inputs));
        assert!(distance(&a, &b) < 1e-6, "{}", distance(&a, &b));
        assert!(distance(&a, &c) > 1e-2, "{}", distance(&a, &c));
    }
}

/// The unicycle's stage cost in `(x, u)`: its value is the state cost plus the input term, its
/// gradients match central differences of the value, its Hessian is `J^T W J`.
#[test]
fn unicycle_stage_cost_in_state_and_input() {
    let p = own_model::unicycle::PARAMS;
    let r = own_model::unicycle::INPUT_WEIGHTS;
    let w = [3.0, 2.0, 0.5];
    let x_ref = [0.4, -0.3, 0.2];
    let xs = points::<3>(21, 2.0, 8);
    let us = points::<2>(22, 1.0, 8);
    for (x, u) in xs.iter().zip(&us) {
        let q = unicycle::tracking_cost(x, u, &x_ref, &w, &p);
        let state = unicycle::state_cost_linear(x, &x_ref, &w, &p);
        let input = 0.5 * (r[0] * u[0] * u[0] + r[1] * u[1] * u[1]);
        assert!((q.value - (state.value + input)).abs() < 1e-12);
        let value =
            |x: &[f64; 3], u: &[f64; 2]| unicycle::tracking_cost(x, u, &x_ref, &w, &p).value;
        for j in 0..5 {
            let (mut xp, mut xm, mut up, mut um) = (*x, *x, *u, *u);
            if j < 3 {
                xp[j] += FD_STEP;
                xm[j] -= FD_STEP;
            } else {
                up[j - 3] += FD_STEP;
                um[j - 3] -= FD_STEP;
            }
            let fd = (value(&xp, &up) - value(&xm, &um)) / (2.0 * FD_STEP);
            let exact = if j < 3 { q.grad_x[j] } else { q.grad_u[j - 3] };
            assert!(
                (exact - fd).abs() <= FD_TOLERANCE * (1.0 + fd.abs()),
                "gradient {j}: {exact} vs {fd}"
            );
        }
        assert_eq!(q.hess_xx, state.hess);
        assert_eq!(q.hess_xu, [[0.0; 2]; 3]);
        assert_eq!(q.hess_uu, [[r[0], 0.0], [0.0, r[1]]]);
    }
}

/// One full SQP solve of the unicycle's parking problem from the start with the obstacle as a
/// hard path constraint (stages 1.., the first stage's row depends on the measurement only) and
/// as the example's soft one, with both QP solvers: each converges to the KKT tolerance, keeps
/// the obstacle's radius at every node, and the two QP solvers give the same optimum.
#[test]
fn unicycle_sqp_keeps_the_obstacle_with_both_qp_solvers() {
    use mpc_runtime::nlp::sqp::{SqpSettings, SqpSolver};
    use mpc_runtime::nlp::{NlpSolver, NlpStatus, NoClock, Trajectory};
    use mpc_runtime::qp::{CondensingActiveSet, RiccatiIpm};
    use own_model::unicycle::{parking, OBSTACLE_RADIUS, PARAMS, START};
    const NH: usize = unicycle::NH;
    /// Agreement of the two QP solvers' SQP optima (inputs).
    const SAME_OPTIMUM: f64 = 1e-6;
    /// SQP's KKT tolerance here: with the soft row, the interior point's QP steps are exact to
    /// about its own tolerance only, and SQP's stationarity stalls near 3e-7 (the active set
    /// reaches 6e-9).
    const KKT_TOLERANCE: f64 = 1e-6;
    let model = unicycle::Model::new(PARAMS);
    let soft = parking::<UNICYCLE_N>();
    let mut hard = soft.clone();
    hard.soft_h = [false];
    hard.lh[0] = [f64::NEG_INFINITY];
    for def in [soft, hard] {
        let settings = SqpSettings {
            nlp_max_iter: 200,
            kkt_tolerance: KKT_TOLERANCE,
            ..SqpSettings::default()
        };
        let mut guess = Trajectory::constant(&START);
        guess.roll_out(&model, &START, &def.interval);
        let qp = CondensingActiveSet::<f64, 3, 2, UNICYCLE_N, UNICYCLE_NZ, NH>::default();
        let mut active_set = SqpSolver::new(settings, qp);
        NlpSolver::set_guess(&mut active_set, &guess);
        let qp = RiccatiIpm::<f64, 3, 2, UNICYCLE_N, NH>::new(Default::default(), 5);
        let mut ipm = SqpSolver::new(settings, qp);
        NlpSolver::set_guess(&mut ipm, &guess);
        let tag = format!("soft {:?}", def.soft_h);
        assert_eq!(
            active_set.solve(&model, &def, &START, 0.0, &NoClock),
            NlpStatus::Success,
            "{tag}"
        );
        assert_eq!(
            ipm.solve(&model, &def, &START, 0.0, &NoClock),
            NlpStatus::Success,
            "{tag}"
        );
        let w = &active_set.w;
        for x in w.x.iter().skip(1) {
            let d = unicycle::obstacle(x, &[0.0; 2], &PARAMS)[0].sqrt();
            assert!(
                d >= OBSTACLE_RADIUS - 1e-6,
                "{tag}: node at {d} m from the centre"
            );
        }
        // The constraint is active somewhere (else this would prove little).
        assert!(
            active_set.lam().lam_g.iter().any(|l| l[0].abs() > 1e-6),
            "{tag}"
        );
        let diff =
            w.u.iter()
                .zip(&ipm.w.u)
                .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (p - q).abs()))
                .fold(0.0, f64::max);
        assert!(diff < SAME_OPTIMUM, "{tag}: inputs differ by {diff}");
    }
}
