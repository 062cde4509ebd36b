//! A breakdown of one RTI step into its parts, each counted on its own: the model's RK4
//! sensitivity, the linearisation (all `N` sensitivities and cost terms), the QP preparation
//! (condensing and factorisation), the QP feedback (the active-set solve), one EKF step and
//! the tuned pendubot's delay compensation.

use core::hint::black_box;

use firmware_realtime::{Horizon, Ocp, Qp, QpSolution, QpSolver, Robot, N, NU, NX};
use mpc_runtime::qp::OcpQpSolver;
use pendulum_controller::estimator::{Ekf, InputBuffer};
use pendulum_controller::ControllerOptions;

use crate::board;

/// A state of the swing-up (angles and speeds away from zero, where `sin`/`cos` are trivial).
const SWING_STATE: [f32; NX] = [1.0, -0.5, 3.0, -2.0];
/// A torque of the swing-up, N m.
const SWING_TORQUE: f32 = 2.0;
/// The EKF's prediction step: one control period at 500 Hz, s.
const EKF_STEP: f32 = 0.002;

fn count(f: impl FnOnce()) -> u32 {
    let t0 = board::ticks();
    f();
    board::to_count(board::ticks().wrapping_sub(t0))
}

/// Counts the parts at the roll-out from [`SWING_STATE`] under a constant torque with the QP
/// solver `solver` and the OCP `def` (the controller's, borrowed: no second solver in static
/// memory), and prints them.
#[inline(never)]
pub fn run(solver: &mut QpSolver, model: &Robot, def: &Ocp) {
    let mut qp = Qp::new();
    let mut solution = QpSolution::new();
    // A cold start, as a new solver's.
    solver.reset();
    let mut w = Horizon::constant(&SWING_STATE);
    w.u = [[SWING_TORQUE]; N];
    firmware_realtime::roll_out(&mut w, model, &SWING_STATE, &def.interval);
    let sens = count(|| {
        black_box(firmware_realtime::sensitivity(
            model,
            black_box(&w.x[0]),
            &w.u[0],
            def.interval[0],
        ));
    });
    let lin = count(|| {
        black_box(firmware_realtime::linearize(model, def, &w, &mut qp));
    });
    let mut prepared = false;
    let prep = count(|| prepared = firmware_realtime::qp_prepare(solver, &qp).is_ok());
    let x0 = [0.0; NX];
    let fb = count(|| {
        black_box(firmware_realtime::qp_feedback(
            solver,
            &qp,
            &x0,
            &mut solution,
        ));
    });
    let cold_iterations = solution.iterations;
    // The RTI case: the same QP prepared again and solved from the working set just found.
    prepared &= firmware_realtime::qp_prepare(solver, &qp).is_ok();
    let fb_warm = count(|| {
        black_box(firmware_realtime::qp_feedback(
            solver,
            &qp,
            &x0,
            &mut solution,
        ));
    });
    // One EKF step as the acrobot's hardware preset runs it (one 2 ms prediction piece and the
    // update), with the options' filter settings whether or not the case runs the filter.
    let settings = ControllerOptions::<f32, NU, N>::hardware_acrobot().ekf_settings();
    let mut ekf = Ekf::new();
    ekf.restart(&SWING_STATE, &settings);
    let measured = w.x[1];
    let ekf_count = count(|| {
        black_box(firmware_realtime::ekf_predict(
            &mut ekf, model, &w.u[0], EKF_STEP, &settings,
        ));
        black_box(firmware_realtime::ekf_update(
            &mut ekf,
            black_box(&measured),
            &settings,
        ));
    });
    // A delay compensation of 25 ms (the tuned pendubot's until 2026-12-21, now 5 ms; kept so
    // that the count compares with the earlier ones): the state predicted over the window with
    // the torques applied in it, one 2 ms piece each.
    const PROFILED_DELAY: f32 = 0.025;
    let delay = PROFILED_DELAY;
    let mut applied = InputBuffer::<f32, NU>::new();
    // Whole pieces (12.5 -> 13: the oldest one covers the window's start).
    let pieces = (delay / EKF_STEP + 0.5) as usize;
    for i in 0..=pieces {
        applied.push(i as f32 * EKF_STEP, w.u[i % N]);
    }
    let now = pieces as f32 * EKF_STEP;
    let delay_count = count(|| {
        black_box(firmware_realtime::delay_predict(
            &applied,
            model,
            black_box(&SWING_STATE),
            now - delay,
            now,
        ));
    });
    let unit = board::COUNT_UNIT;
    crate::out!("== breakdown of one RTI step ({}) ==", unit);
    crate::out!("RK4 with sensitivities, one interval: {}", sens);
    crate::out!("linearisation, N = {} intervals and cost terms: {}", N, lin);
    crate::out!(
        "QP prepare (condense + factorise): {} (ok: {})",
        prep,
        prepared
    );
    crate::out!("EKF predict (2 ms) + update: {}", ekf_count);
    crate::out!(
        "delay compensation ({} ms, {} pieces): {}",
        (delay * 1000.0 + 0.5) as u32,
        pieces,
        delay_count
    );
    crate::out!(
        "QP feedback (cold active set, {} iterations): {}",
        cold_iterations,
        fb
    );
    crate::out!(
        "QP feedback (warm start from that working set, re-prepared, {} iterations): {}",
        solution.iterations,
        fb_warm
    );
}
