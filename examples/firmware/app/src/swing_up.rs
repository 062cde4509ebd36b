//! The closed loop run on the target: the f32 controller (SQP-RTI) against an f32 plant (the
//! generated two-input RK4 with the torque on the active joint only), from hanging down.

use core::f32::consts::{PI, TAU};

use firmware_realtime::BoardClock;
pub use firmware_realtime::{Mpc, N, NU, NX};
use mpc_runtime::controller::Forecasts;
use mpc_runtime::Real;
use pendulum_controller::{Actuation, ControlStatus, ControllerOptions, Estimator, SolverType};

use crate::board;
use crate::fixed::Fixed;
use crate::stats::{Exact, Series};

/// Plant and control step, s (RealAIGym's simulator step; one control per step: 500 Hz).
pub const DT: f32 = 0.002;
/// Simulated time per robot, s: the robustness benchmark's run, whose final state is judged
/// (`docs/protocols.md` §4). (It was 5 s until 2026-12-21; the hardware acrobot's swing-up on
/// the board's clock then ended upright or not by a few hundred instructions of timing.)
pub const DURATION: f32 = 10.0;
/// Plant steps per run.
pub const STEPS: usize = 5000;
const _: () = assert!((STEPS as f32 * DT - DURATION) * (STEPS as f32 * DT - DURATION) < 1e-12);

/// Steps between trace lines (0.5 s).
const TRACE_EVERY: usize = 250;

/// Success box of the robustness benchmark (`docs/protocols.md` §4) around `(pi, 0, 0, 0)`.
const SUCCESS_TOLERANCE: [f32; NX] = [0.35, 0.35, 1.0, 1.0];

/// Per-step instruction (QEMU) or cycle (board) counts of one run, as running statistics.
pub struct Samples {
    /// `Controller::control`: the RTI feedback phase (on the first step: the warm start).
    pub feedback: Series,
    /// `Controller::prepare`: the RTI preparation phase for the next step.
    pub prepare: Series,
    /// Both phases of the step.
    pub total: Series,
    /// `Controller::control` on the first call after a jump in time and state (see [`jumps`]),
    /// one sample per jump.
    pub after_jump: Exact<{ JUMPS.len() }>,
}

impl Samples {
    /// Empty.
    pub const fn new() -> Self {
        Self {
            feedback: Series::new(),
            prepare: Series::new(),
            total: Series::new(),
            after_jump: Exact::new(),
        }
    }

    /// Empties every series, in place (a new value would be built on the stack).
    pub fn clear(&mut self) {
        for series in [&mut self.feedback, &mut self.prepare, &mut self.total] {
            series.clear();
        }
        self.after_jump.clear();
    }
}

/// What one run measured.
pub struct RunResult {
    /// Final state.
    pub x: [f32; NX],
    /// Largest torque magnitude applied.
    pub max_torque: f32,
    /// Steps without a solve (the held torque was applied).
    pub held: u32,
    /// Steps whose solve did not succeed (fallback or failure).
    pub failed_solves: u32,
    /// Largest torque magnitude on the passive joint (must be exactly 0).
    pub max_passive_torque: f32,
    /// Largest raw angle magnitude reached, rad.
    pub max_angle: f32,
    /// Largest speed magnitude reached, rad/s.
    pub max_speed: f32,
}

/// Runs the closed loop for [`STEPS`] steps from `x0`, recording the counts in `samples`
/// (a control call longer than `budget` counts is counted as over it). `plant` advances the
/// plant by [`DT`] under the two joint torques; `passive` is the passive joint's index.
#[inline(never)]
pub fn run(
    mpc: &mut Mpc,
    x0: [f32; NX],
    mut plant: impl FnMut(&[f32; NX], &[f32; 2]) -> [f32; NX],
    passive: usize,
    budget: u32,
    samples: &mut Samples,
) -> RunResult {
    let clock = BoardClock::new();
    let mut x = x0;
    let mut max_torque: f32 = 0.0;
    let mut failed_solves = 0;
    let mut held = 0;
    let mut max_passive_torque: f32 = 0.0;
    let mut max_angle: f32 = 0.0;
    let mut max_speed: f32 = 0.0;
    for step in 0..STEPS {
        let t = step as f32 * DT;
        board::debug_pin(true);
        let t0 = board::ticks();
        let tau = firmware_realtime::control(mpc, &x, t, &clock);
        let t1 = board::ticks();
        firmware_realtime::prepare(mpc, &clock);
        let t2 = board::ticks();
        board::debug_pin(false);
        samples
            .feedback
            .add(board::to_count(t1.wrapping_sub(t0)), budget);
        samples
            .prepare
            .add(board::to_count(t2.wrapping_sub(t1)), u32::MAX);
        samples
            .total
            .add(board::to_count(t2.wrapping_sub(t0)), u32::MAX);
        match mpc.last_status() {
            ControlStatus::Solved(_) => {}
            ControlStatus::Held => held += 1,
            _ => failed_solves += 1,
        }
        max_torque = max_torque.max(tau[0].abs()).max(tau[1].abs());
        max_passive_torque = max_passive_torque.max(tau[passive].abs());
        x = plant(&x, &tau);
        max_angle = max_angle.max(x[0].abs()).max(x[1].abs());
        max_speed = max_speed.max(x[2].abs()).max(x[3].abs());
        if step % TRACE_EVERY == 0 {
            crate::out!(
                "t {} s: x ({}, {}, {}, {}), tau ({}, {})",
                Fixed(t),
                Fixed(x[0]),
                Fixed(x[1]),
                Fixed(x[2]),
                Fixed(x[3]),
                Fixed(tau[0]),
                Fixed(tau[1])
            );
        }
    }
    RunResult {
        x,
        max_torque,
        held,
        failed_solves,
        max_passive_torque,
        max_angle,
        max_speed,
    }
}

/// States the plant may be left in by someone else (a reset, a push, a glitch of the
/// measurement): at rest hanging down, at rest at a random pose, fast, at the edge of the
/// real-system stage's angle window, and huge.
pub const JUMPS: [[f32; NX]; 5] = [
    [0.0, 0.0, 0.0, 0.0],
    [2.0, -1.0, 0.0, 0.0],
    [1.0, 3.0, 15.0, -18.0],
    [10.9, 0.0, 0.0, 0.0],
    [1e6, -1e6, 1e3, -1e3],
];
/// Time between the last call and a jump, s: a reset of the real-system stage
/// (`docs/protocols.md` §5).
const JUMP_TIME: f32 = 1.0;
/// Steps of ordinary closed loop after each jump (the solver settles again).
const STEPS_AFTER_JUMP: usize = 25;

/// After a run that ended at `t_end`: jumps in time and state, each followed by a short closed
/// loop; counts the first control call after each jump into `samples.after_jump` (over
/// `budget` counted) and the later calls into the ordinary series. Returns the time reached.
#[inline(never)]
pub fn jumps(
    mpc: &mut Mpc,
    t_end: f32,
    mut plant: impl FnMut(&[f32; NX], &[f32; 2]) -> [f32; NX],
    budget: u32,
    samples: &mut Samples,
) -> f32 {
    let clock = BoardClock::new();
    let mut t = t_end;
    for jump in JUMPS {
        t += JUMP_TIME;
        let mut x = jump;
        for step in 0..STEPS_AFTER_JUMP {
            let t0 = board::ticks();
            let tau = firmware_realtime::control(mpc, &x, t, &clock);
            let t1 = board::ticks();
            firmware_realtime::prepare(mpc, &clock);
            let t2 = board::ticks();
            let count = board::to_count(t1.wrapping_sub(t0));
            if step == 0 {
                samples.after_jump.add(count, budget);
            } else {
                samples.feedback.add(count, budget);
            }
            samples
                .prepare
                .add(board::to_count(t2.wrapping_sub(t1)), u32::MAX);
            x = plant(&x, &tau);
            if !x.iter().all(|v| v.is_finite()) {
                x = jump;
            }
            t += DT;
        }
    }
    t
}

/// `a` wrapped into `[lo, lo + 2 pi)`.
fn wrap_from(a: f32, lo: f32) -> f32 {
    let w = a - TAU * Real::floor((a - lo) / TAU);
    if w >= lo + TAU {
        w - TAU
    } else {
        w
    }
}

/// The success test of `docs/protocols.md` §4: `q1` wrapped into `[0, 2 pi)`, `q2` into
/// `[-pi, pi)`, within `(0.35, 0.35, 1, 1)` of `(pi, 0, 0, 0)`.
pub fn is_success(x: &[f32; NX]) -> bool {
    let e = [wrap_from(x[0], 0.0) - PI, wrap_from(x[1], -PI), x[2], x[3]];
    e.iter()
        .zip(SUCCESS_TOLERANCE.iter())
        .all(|(e, tol)| e.abs() < *tol)
}

/// Stage state weights of the acrobot: the preset's `diag(100, 100, 10, 10)` / 10. With the
/// preset's weights the acrobot's RTI iterates settle at a local minimum near hanging down
/// (`q2` about -0.11 rad, 0.1 N m), in f64 on the host as well as in f32 here; a stage cost ten
/// times weaker against the same terminal cost swings it up within 5 s.
#[cfg(not(any(feature = "robot-pendubot", feature = "robot-acrobot")))]
pub const ACROBOT_STAGE_WEIGHTS: [f32; NX] = [10.0, 10.0, 1.0, 1.0];
/// Input weight of the acrobot: with the preset's 1e-6 the condensed Hessian is badly
/// conditioned for f32 (400-600 QP failures per run with an earlier QP solver; none now, but the
/// f32 torques then leave the f64 ones by over 1 % of the limit on 3.3 % of the steps, against
/// 1.8 % with 1e-4: `tests/tests/f32_vs_f64.rs`).
#[cfg(not(any(feature = "robot-pendubot", feature = "robot-acrobot")))]
pub const ACROBOT_INPUT_WEIGHT: f32 = 1e-4;

/// The acrobot preset with [`ACROBOT_STAGE_WEIGHTS`] and [`ACROBOT_INPUT_WEIGHT`].
#[cfg(not(any(feature = "robot-pendubot", feature = "robot-acrobot")))]
pub fn acrobot_options() -> ControllerOptions<f32, NU, N> {
    let mut o = ControllerOptions::acrobot();
    o.q = ACROBOT_STAGE_WEIGHTS;
    o.r = [ACROBOT_INPUT_WEIGHT];
    o
}

/// The hardware preset (`ControllerOptions::hardware_pendubot` / `hardware_acrobot`) as the
/// firmware runs it, with [`options`]' changes and SQP-RTI in place of the preset's SQP of up to
/// four iterations: one SQP iteration costs about 340 000 instructions here (linearisation,
/// condensing and a cold QP), more than the 1.5 ms budget of 252 000 at 168 MHz, so the call
/// does only the RTI feedback and the preparation follows once the torque is out. The acrobot's
/// preset damps the steps (`levenberg_marquardt`): its undamped SQP-RTI needed QPs that the
/// deadline cut (126 unsuccessful solves in 5 000 steps, against 1), and where it cut them
/// decided whether the swing-up succeeded. The acrobot runs the preset's EKF, whose step but the state's correction `Controller::prepare` makes
/// (feedback median 13 311 instructions, 29 695 with the whole step in the call). The
/// pendubot runs without it: this loop (SQP-RTI, hard speed bounds, the plant's steep Coulomb
/// friction against the model's smoothed one) balances it only while the velocities are exact.
/// Velocity noise of 0.005 rad/s (f32) or 0.02 rad/s (f64) without any filter already leaves it
/// swinging about upright, as do the filter's own errors of a few hundredths of a rad/s where
/// the model's friction is wrong, in f64 as in f32. The f32 filter itself agrees with the f64
/// one and its covariance stays positive definite (`docs/estimator.md` §4).
pub fn hardware_options(preset: ControllerOptions<f32, NU, N>) -> ControllerOptions<f32, NU, N> {
    let mut o = options(preset);
    o.solver_type = SolverType::SqpRti;
    if o.actuation == Actuation::Shoulder {
        o.estimator = Estimator::None;
    }
    o
}

/// What one SQP iteration costs here, in counts (instructions under QEMU, cycles on the board),
/// rounded up: linearisation 53 000, condensing 98 000, a cold QP 117 000, and the line search
/// (the breakdown the run prints; 290 000-340 000 in the README).
pub const PRIOR_ITERATION: u64 = 340_000;
/// What one RTI preparation costs, counts, rounded up: median 172 000-176 000, at most 175 300
/// (hardware runs, 2026-12-21).
pub const PRIOR_PREPARATION: u64 = 180_000;
/// What one RTI feedback costs, counts, rounded up: the whole control call's median was 37 900,
/// 54 300 with the EKF's whole step in it (2026-12-15); kept as the conservative prior.
pub const PRIOR_FEEDBACK: u64 = 60_000;

/// The controller's forecasts before its first call (`Mpc::expect_costs`), on the board's clock:
/// without them the first call's warm start starts an SQP iteration of unknown cost, more than a
/// 1.5 ms budget.
pub fn prior_forecasts() -> Forecasts {
    let us = |counts: u64| counts / board::COUNTS_PER_US;
    Forecasts {
        iteration_us: us(PRIOR_ITERATION),
        preparation_us: us(PRIOR_PREPARATION),
        feedback_us: us(PRIOR_FEEDBACK),
    }
}

/// The seed's preset with one solve per plant step and hard velocity bounds (see [`NZ`]).
pub fn options(mut preset: ControllerOptions<f32, NU, N>) -> ControllerOptions<f32, NU, N> {
    // The controller's due test allows for f32's rounding of the step times.
    preset.mpc_cycle_dt = DT;
    preset.soft_velocity_bounds = false;
    preset
}
