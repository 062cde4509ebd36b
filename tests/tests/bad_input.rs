//! Bad input gives a status, never a panic or a non-finite torque.

use generated::PendulumParams;
use mpc_runtime::nlp::{NlpStatus, NoClock};
use pendulum_controller::{
    ControlStatus, Controller, ControllerOptions, OptionError, QpBackend, SolverType,
};

const N: usize = 20;
type Pendubot = Controller<f64, generated::pendubot::Model<f64>, QpBackend<f64, 1, N, 60>, 1, N>;

fn controller(solver: SolverType, p: [f64; 15]) -> Pendubot {
    let mut o = ControllerOptions::<f64, 1, N>::tuned_pendubot();
    o.solver_type = solver;
    o.nlp_max_iter = 10;
    Pendubot::with_options(o, generated::pendubot::Model { p }).unwrap()
}

#[test]
fn non_finite_measurements_give_zero_torque_and_a_status() {
    let p = PendulumParams::<f64>::model_1_1().to_array();
    for solver in [SolverType::SqpRti, SolverType::Sqp, SolverType::Ddp] {
        let mut c = controller(solver, p);
        for x in [[f64::NAN, 0.0, 0.0, 0.0], [0.0, 0.0, f64::INFINITY, 0.0]] {
            assert_eq!(c.control(&x, 0.0, &NoClock), [0.0, 0.0]);
            assert_eq!(c.last_status(), ControlStatus::InvalidMeasurement);
        }
        assert_eq!(c.control(&[0.0; 4], f64::NAN, &NoClock), [0.0, 0.0]);
        // It recovers on good data.
        let u = c.control(&[0.1, 0.0, 0.0, 0.0], 0.0, &NoClock);
        assert!(
            matches!(c.last_status(), ControlStatus::Solved(_)),
            "{:?}",
            c.last_status()
        );
        assert!(u.iter().all(|v| v.is_finite()));
    }
}

/// States without physical meaning (speeds beyond `limits::MAX_MEASURED_SPEED`, angles whose
/// rounding exceeds `limits::ANGLE_RESOLUTION`) are answered at once with zero torque and their
/// own status; a large but resolved angle is planned from.
#[test]
fn states_beyond_physical_meaning_give_zero_torque_and_a_status() {
    use pendulum_controller::limits::{ANGLE_RESOLUTION, MAX_MEASURED_SPEED};
    let p = PendulumParams::<f64>::model_1_1().to_array();
    let unresolved = 2.0 * ANGLE_RESOLUTION / f64::EPSILON;
    let fast = 1.01 * MAX_MEASURED_SPEED;
    for solver in [SolverType::SqpRti, SolverType::Sqp, SolverType::Ddp] {
        let mut c = controller(solver, p);
        for x in [
            [unresolved, 0.0, 0.0, 0.0],
            [0.0, -unresolved, 0.0, 0.0],
            [0.0, 0.0, fast, 0.0],
            [1e6, -1e6, 1e3, -1e3],
        ] {
            assert_eq!(c.control(&x, 0.0, &NoClock), [0.0, 0.0], "{x:?}");
            assert_eq!(c.last_status(), ControlStatus::OutOfRange, "{x:?}");
        }
        let u = c.control(&[1e3, 0.0, 0.99 * MAX_MEASURED_SPEED, 0.0], 0.0, &NoClock);
        assert_ne!(c.last_status(), ControlStatus::OutOfRange, "{solver:?}");
        assert!(u.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn non_finite_parameters_give_a_failure_status_not_a_nan_torque() {
    let mut p = PendulumParams::<f64>::model_1_1().to_array();
    p[1] = f64::NAN;
    for solver in [SolverType::SqpRti, SolverType::Sqp, SolverType::Ddp] {
        let mut c = controller(solver, p);
        let u = c.control(&[0.1, 0.0, 0.0, 0.0], 0.0, &NoClock);
        assert_eq!(u, [0.0, 0.0], "{solver:?}");
        match c.last_status() {
            ControlStatus::Failed(s) => assert!(
                matches!(
                    s,
                    NlpStatus::NanDetected | NlpStatus::InvalidInput | NlpStatus::QpFailure(_)
                ),
                "{solver:?}: {s:?}"
            ),
            s => panic!("{solver:?}: {s:?}"),
        }
    }
}

#[test]
fn invalid_weights_and_bounds_are_rejected_at_construction_naming_the_option() {
    let p = PendulumParams::<f64>::model_1_1().to_array();
    type Breaker = fn(&mut ControllerOptions<f64, 1, N>);
    let cases: [(&str, Breaker); 5] = [
        ("q", |o| o.q[0] = f64::NAN),
        ("r", |o| o.r[0] = -1.0),
        ("q_final", |o| o.q_final[2] = f64::INFINITY),
        ("velocity_max", |o| o.velocity_max = -3.0),
        ("outer_cycle_dt", |o| o.outer_cycle_dt = 0.0),
    ];
    for (name, break_it) in cases {
        let mut o = ControllerOptions::<f64, 1, N>::tuned_pendubot();
        break_it(&mut o);
        let err = Pendubot::with_options(o, generated::pendubot::Model { p }).err();
        assert!(
            matches!(err, Some(OptionError::OutOfRange { option, .. }) if option == name),
            "{name}: {err:?}"
        );
    }
}

#[test]
fn the_runtime_bounds_torque_by_the_models_motor_limit() {
    use pendulum_controller::limits::MOTOR_TORQUE_LIMIT;
    assert_eq!(MOTOR_TORQUE_LIMIT, generated::TORQUE_LIMIT);
    assert_eq!(MOTOR_TORQUE_LIMIT, examples::model::TORQUE_LIMIT);
    let mut o = ControllerOptions::<f64, 1, N>::tuned_pendubot();
    o.torque_limit = generated::TORQUE_LIMIT * 1.5;
    assert!(o.validate().is_err());
}

/// `new_in` builds in place what `new` returns, and refuses bad options the same way.
#[test]
fn building_in_place_matches_new_and_refuses_bad_options() {
    use core::mem::MaybeUninit;
    let p = PendulumParams::<f64>::model_1_1().to_array();
    let model = generated::pendubot::Model { p };
    let options = ControllerOptions::<f64, 1, N>::tuned_pendubot();
    let qp = || pendulum_controller::qp_backend(&options);
    let mut slot = Box::new(MaybeUninit::<Pendubot>::uninit());
    let placed = Pendubot::new_in(&mut slot, options.clone(), model, qp()).unwrap();
    let mut returned = Pendubot::new(options.clone(), model, qp()).unwrap();
    let x = [0.3, -0.2, 1.0, 0.5];
    assert_eq!(
        placed.control(&x, 0.0, &NoClock),
        returned.control(&x, 0.0, &NoClock)
    );
    let mut bad = options.clone();
    bad.prediction_horizon = -1.0;
    let mut slot = Box::new(MaybeUninit::<Pendubot>::uninit());
    let err = Pendubot::new_in(&mut slot, bad.clone(), model, qp()).err();
    assert_eq!(err, Pendubot::new(bad, model, qp()).err());
    assert!(err.is_some());
}
