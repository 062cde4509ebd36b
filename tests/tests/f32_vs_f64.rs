//! The f32 controller (what the firmware runs) against the f64 controller along the same
//! closed-loop trajectory: the f64 controller drives an f64 plant through a 5 s swing-up, and at
//! every step both controllers get the same measured state. Their torques must agree to a small
//! fraction of the torque limit.
//!
//! The controller setup mirrors `examples/firmware/app/src/swing_up.rs`: SQP-RTI, N = 20 over
//! 0.5 s, one solve per 2 ms plant step, full condensing with the dense active-set QP and hard
//! velocity bounds; the acrobot with the firmware's weights.

use generated::PendulumParams;
use mpc_runtime::nlp::NoClock;
use mpc_runtime::qp::{CondensingActiveSet, QpSettings};
use mpc_runtime::{OcpModel, Real};
use pendulum_controller::{ControlStatus, Controller, ControllerOptions};

const N: usize = 20;
const NX: usize = 4;
/// Plant and control step, s.
const DT: f64 = 0.002;
/// Plant steps (5 s).
const STEPS: usize = 2500;
/// `mpc_cycle_dt` below `DT` so that f32 time differences (good to ~5e-7 s at 5 s) never skip a
/// solve (as in the firmware).
const CYCLE_MARGIN: f64 = 1.0 - 1e-3;
/// QP iteration limit (as in the firmware).
const QP_MAX_ITERATIONS: u32 = 100;
/// The firmware's acrobot weights (stage `Q` = preset / 10, `R` = 1e-4).
const ACROBOT_STAGE_WEIGHTS: [f64; NX] = [10.0, 10.0, 1.0, 1.0];
const ACROBOT_INPUT_WEIGHT: f64 = 1e-4;

/// Bounds on the torque difference as fractions of the torque limit: its median and 95th
/// percentile over the run, and the share of steps where it exceeds [`CLOSE_FRACTION`]. (The
/// maximum and the root mean square are reported, not bounded: where the optimal torque jumps
/// between the limits, a tiny difference in the switching instant is a difference of twice the
/// limit at that step.)
const MEDIAN_FRACTION: f64 = 1e-3;
const P95_FRACTION: f64 = 1e-2;
const CLOSE_FRACTION: f64 = 1e-2;
const FAR_STEPS_SHARE: f64 = 0.02;

type Mpc<T, M> = Controller<T, M, CondensingActiveSet<T, NX, 1, N, N>, 1, N>;

fn build<T: Real, M: OcpModel<T, NX, 1>>(
    mut options: ControllerOptions<T, 1, N>,
    model: M,
) -> Box<Mpc<T, M>> {
    options.mpc_cycle_dt = T::lit(DT * CYCLE_MARGIN);
    options.soft_velocity_bounds = false;
    let qp = CondensingActiveSet::new(QpSettings {
        tolerance: options.qp_solver_tolerance,
        max_iterations: QP_MAX_ITERATIONS,
        mode: options.hpipm_mode,
    });
    Box::new(Controller::new(options, model, qp).expect("valid options"))
}

struct Comparison {
    median: f64,
    rms: f64,
    p95: f64,
    max: f64,
    max_at: f64,
    failed_f32: usize,
    failed_f64: usize,
    final_state: [f64; NX],
    /// All differences, sorted.
    far: Vec<f64>,
}

fn compare<M32, M64>(
    c32: &mut Mpc<f32, M32>,
    c64: &mut Mpc<f64, M64>,
    active_joint: usize,
) -> Comparison
where
    M32: OcpModel<f32, NX, 1>,
    M64: OcpModel<f64, NX, 1>,
{
    let p = PendulumParams::<f64>::model_1_1().to_array();
    let mut x = [0.0f64; NX];
    let mut diffs = Vec::with_capacity(STEPS);
    let (mut max, mut max_at) = (0.0f64, 0.0);
    let (mut failed_f32, mut failed_f64) = (0, 0);
    for step in 0..STEPS {
        let t = step as f64 * DT;
        let tau64 = c64.control(&x, t, &NoClock);
        let tau32 = c32.control(&x.map(|v| v as f32), t as f32, &NoClock);
        for (status, failed) in [
            (c64.last_status(), &mut failed_f64),
            (c32.last_status(), &mut failed_f32),
        ] {
            if !matches!(status, ControlStatus::Solved(_)) {
                *failed += 1;
            }
        }
        c64.prepare(&NoClock);
        c32.prepare(&NoClock);
        assert_eq!(
            tau32[1 - active_joint],
            0.0,
            "passive joint must get no torque"
        );
        let d = (tau32[active_joint] as f64 - tau64[active_joint]).abs();
        if d > max {
            max = d;
            max_at = t;
        }
        diffs.push(d);
        x = generated::two_input::rk4(&x, &tau64, &p, DT);
    }
    let rms = (diffs.iter().map(|d| d * d).sum::<f64>() / STEPS as f64).sqrt();
    diffs.sort_by(f64::total_cmp);
    let p95 = diffs[STEPS * 95 / 100];
    let median = diffs[STEPS / 2];
    Comparison {
        median,
        far: diffs,
        rms,
        p95,
        max,
        max_at,
        failed_f32,
        failed_f64,
        final_state: x,
    }
}

fn check(name: &str, c: &Comparison, torque_limit: f64) {
    let far_steps = c
        .far
        .iter()
        .filter(|d| **d > CLOSE_FRACTION * torque_limit)
        .count();
    println!(
        "{name}: torque difference f32 - f64: median {:.2e} N m, 95th percentile {:.2e} N m, \
         rms {:.2e} N m, max {:.3} N m at t = {:.3} s (limit {torque_limit} N m); steps over \
         {CLOSE_FRACTION} x limit: {far_steps} of {STEPS}; unsuccessful solves f32 {}, f64 {}; \
         final state {:.3?}",
        c.median, c.p95, c.rms, c.max, c.max_at, c.failed_f32, c.failed_f64, c.final_state
    );
    assert!(c.rms.is_finite() && c.max.is_finite());
    assert_eq!(c.failed_f64, 0, "{name}: the f64 controller failed");
    assert_eq!(c.failed_f32, 0, "{name}: the f32 controller failed");
    assert!(
        c.median <= MEDIAN_FRACTION * torque_limit,
        "{name}: median difference {} N m",
        c.median
    );
    assert!(
        c.p95 <= P95_FRACTION * torque_limit,
        "{name}: 95th percentile difference {} N m",
        c.p95
    );
    assert!(
        far_steps as f64 <= FAR_STEPS_SHARE * STEPS as f64,
        "{name}: {far_steps} steps differ by more than {CLOSE_FRACTION} x the limit"
    );
}

#[test]
fn pendubot_f32_torques_follow_f64() {
    let p32 = PendulumParams::<f32>::model_1_1().to_array();
    let p64 = PendulumParams::<f64>::model_1_1().to_array();
    let o64 = ControllerOptions::<f64, 1, N>::pendubot();
    let limit = o64.torque_limit;
    let mut c32 = build(
        ControllerOptions::<f32, 1, N>::pendubot(),
        generated::pendubot::Model::new(p32),
    );
    let mut c64 = build(o64, generated::pendubot::Model::new(p64));
    let c = compare(&mut c32, &mut c64, 0);
    check("pendubot", &c, limit);
}

#[test]
fn acrobot_f32_torques_follow_f64() {
    let p32 = PendulumParams::<f32>::model_1_1().to_array();
    let p64 = PendulumParams::<f64>::model_1_1().to_array();
    let mut o64 = ControllerOptions::<f64, 1, N>::acrobot();
    o64.q = ACROBOT_STAGE_WEIGHTS;
    o64.r = [ACROBOT_INPUT_WEIGHT];
    let mut o32 = ControllerOptions::<f32, 1, N>::acrobot();
    o32.q = ACROBOT_STAGE_WEIGHTS.map(|v| v as f32);
    o32.r = [ACROBOT_INPUT_WEIGHT as f32];
    let limit = o64.torque_limit;
    let mut c32 = build(o32, generated::acrobot::Model::new(p32));
    let mut c64 = build(o64, generated::acrobot::Model::new(p64));
    let c = compare(&mut c32, &mut c64, 1);
    check("acrobot", &c, limit);
}
