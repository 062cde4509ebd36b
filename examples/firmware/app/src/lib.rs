//! The swing-up NMPC on a Cortex-M4F.
//!
//! Runs the pendubot and the acrobot swing-up in closed loop on the target (10 s simulated each,
//! SQP-RTI at 500 Hz, f32 throughout): first the seed's presets on the simulation's model 1.1,
//! then the hardware presets on the robot's model 1.0 (friction and motor inertia in the plant
//! and in the prediction), each followed by jumps in time and state. Prints per run the median
//! and maximum counts of the RTI phases and of the first calls after the jumps, the stack
//! high-water mark and the image sizes, and exits with status 0 only if every swing-up succeeds
//! and every asserted budget holds.
#![no_std]

mod board;
mod fixed;
mod memory;
// The breakdown is a QEMU measurement: a board image flashed on a robot carries its loop only
// (the one-robot board images' flash, README "Flash and RAM").
#[cfg(feature = "qemu")]
mod profile;
mod stats;
mod swing_up;

use core::arch::asm;
use core::mem::{size_of, MaybeUninit};

use generated::PendulumParams;
use mpc_runtime::qp::QpSettings;
use pendulum_controller::{ControllerOptions, OptionError};

use firmware_realtime::Robot;
use fixed::Fixed;
use swing_up::{Mpc, Samples, DT, NX};

/// Budget on the median of preparation + feedback per step (issue 6), in counts.
const BUDGET_STEP_MEDIAN: u32 = 400_000;
/// Budget on the stack high-water mark, bytes.
const BUDGET_STACK: usize = 32 * 1024;
/// Aims (reported, not asserted; those of the speed work, examples/firmware/README.md "Aims"):
/// preparation + feedback, feedback, code (flash), static RAM, stack.
const AIM_STEP: u32 = 150_000;
const AIM_FEEDBACK: u32 = 15_000;
const AIM_CODE: usize = 128 * 1024;
const AIM_STATIC_RAM: usize = 32 * 1024;
const AIM_STACK: usize = 8 * 1024;
/// How far past its budget a control call of any run (every one: the first, those after the
/// jumps) may end, in thousandths of the budget: the work after the QP's last iteration (its
/// expansion, the fallback or the step, the torques). Measured 2026-12-21: at most 9/1000
/// (examples/firmware/README.md, "The time budget on the board's clock").
const OVERRUN_PER_MILLE: u32 = 20;
/// QP iteration limit of the active-set solver.
const QP_MAX_ITERATIONS: u32 = 100;
/// Hanging down at rest.
const X0: [f32; NX] = [0.0; NX];

/// Static storage for the controller of the robot that runs (each case builds its own in it,
/// in place) and for the running statistics of the per-step counts, taken once at start.
struct Storage {
    controller: &'static mut MaybeUninit<Mpc>,
    samples: &'static mut Samples,
}

impl Storage {
    /// The statics (`cortex_m::singleton!`: in `.bss`, handed out once, no `unsafe` here).
    fn take() -> Self {
        let controller = cortex_m::singleton!(: MaybeUninit<Mpc> = MaybeUninit::uninit());
        let samples = cortex_m::singleton!(: Samples = Samples::new());
        match (controller, samples) {
            (Some(controller), Some(samples)) => Storage {
                controller,
                samples,
            },
            _ => unreachable!("the storage is taken once"),
        }
    }
}

/// Runs `n` iterations of a two-instruction loop (`subs`, `bne`).
#[inline(never)]
fn known_loop(n: u32) {
    // SAFETY: register-only arithmetic and a local branch.
    unsafe {
        asm!("1:", "subs {0}, {0}, #1", "bne 1b", inout(reg) n => _, options(nomem, nostack));
    }
}

/// Counts a loop of known length and returns (instructions executed, counted).
fn calibrate() -> (u32, u32) {
    const SHORT: u32 = 100_000;
    const LONG: u32 = 1_100_000;
    let t0 = board::ticks();
    known_loop(SHORT);
    let t1 = board::ticks();
    known_loop(LONG);
    let t2 = board::ticks();
    // The difference cancels the call overhead: 2 instructions per extra iteration.
    let executed = 2 * (LONG - SHORT);
    let counted = board::to_count((t2 - t1) - (t1 - t0));
    (executed, counted)
}

/// One closed-loop run: a controller and the plant it runs against.
struct Case {
    /// What is printed.
    name: &'static str,
    /// The controller's options.
    options: ControllerOptions<f32, 1, { swing_up::N }>,
    /// The prediction model.
    model: Robot,
    /// The plant's parameters.
    plant: PendulumParams<f32>,
    /// The passive joint's index.
    passive: usize,
    /// Whether the raw angles and speeds must stay inside the real-system stage's limits
    /// (`docs/protocols.md` §5).
    within_limits: bool,
}

impl Case {
    /// A preset as the firmware runs it: a seed preset ([`swing_up::options`]) on the
    /// simulation's model 1.1, or a hardware preset ([`swing_up::hardware_options`]) on the
    /// robot's model 1.0, inside the real-system stage's limits.
    fn new(
        name: &'static str,
        preset: ControllerOptions<f32, 1, { swing_up::N }>,
        model: Robot,
        hardware: bool,
    ) -> Self {
        let (options, plant) = if hardware {
            (
                swing_up::hardware_options(preset),
                PendulumParams::model_1_0(),
            )
        } else {
            (swing_up::options(preset), PendulumParams::model_1_1())
        };
        Self {
            name,
            passive: 1 - options.actuation.active_joint(),
            options,
            model,
            plant,
            within_limits: hardware,
        }
    }
}

/// The real-system stage's limit checks (`docs/protocols.md` §5): raw angle, rad, and speed,
/// rad/s.
const ANGLE_LIMIT: f32 = 3.5 * core::f32::consts::PI;
const SPEED_LIMIT: f32 = 20.0;

/// Runs one case: builds its controller in static memory, runs the closed loop and the jumps,
/// reports. Returns whether the swing-up succeeded and the asserted budgets held.
fn robot(case: Case, storage: &mut Storage) -> bool {
    let Case {
        name,
        options,
        model,
        plant,
        passive,
        within_limits,
    } = case;
    // The control call's budget in counts: `max_solve_time` on the board's clock.
    let budget_us = (options.max_solve_time * 1e6) as u64;
    let budget = (budget_us * board::COUNTS_PER_US).min(u64::from(u32::MAX)) as u32;
    let plant_p = plant.to_array();
    let plant = |x: &[f32; NX], tau: &[f32; 2]| generated::two_input::rk4(x, tau, &plant_p, DT);
    memory::repaint_stack();
    let mpc = match build(options, model, storage.controller) {
        Ok(mpc) => mpc,
        Err(error) => {
            report_option_error(name, error);
            return false;
        }
    };
    mpc.mpc_mut().expect_costs(swing_up::prior_forecasts());
    let stack_build = memory::stack_high_water();
    memory::repaint_stack();
    let samples = &mut *storage.samples;
    samples.clear();
    let result = swing_up::run(mpc, X0, plant, passive, budget, samples);
    swing_up::jumps(mpc, swing_up::DURATION, plant, budget, samples);
    let stack_loop = memory::stack_high_water();
    let limits =
        !within_limits || (result.max_angle <= ANGLE_LIMIT && result.max_speed <= SPEED_LIMIT);
    // Every call must keep the budget (the hardware runs' is the robot's; the seed presets'
    // 10 ms too, their warm starts included).
    let bound = budget.saturating_add(budget / 1000 * OVERRUN_PER_MILLE);
    report(
        name,
        &result,
        samples,
        Budgets {
            call: budget,
            bound,
        },
        limits,
        stack_loop,
        stack_build,
    )
}

/// Builds the controller in `slot` (`Controller::new_in_with`: in place, not returned through
/// the stack; in `firmware_realtime`, see [`firmware_realtime::build`]), in its own frame, so
/// that the construction's temporaries do not stay on the stack during the control loop. The
/// options' error if they are invalid (the construction checks them).
fn build(
    options: ControllerOptions<f32, 1, { swing_up::N }>,
    model: Robot,
    slot: &mut MaybeUninit<Mpc>,
) -> Result<&mut Mpc, OptionError> {
    let settings = qp_settings(&options);
    firmware_realtime::build(slot, options, model, settings)
}

/// Prints why the options of case `name` were refused, field by field (defmt, the board's
/// output, does not format `Display`).
fn report_option_error(name: &str, error: OptionError) {
    match error {
        OptionError::Invalid(option) => {
            out!("{}: invalid controller option {}", name, option);
        }
        OptionError::OutOfRange {
            option,
            value,
            range,
        } => {
            out!(
                "{}: controller option {} = {} is outside {}..{}",
                name,
                option,
                Fixed(value as f32),
                Fixed(range.min as f32),
                Fixed(range.max as f32)
            );
        }
    }
}

/// The QP solver's settings from the controller options.
fn qp_settings(options: &ControllerOptions<f32, 1, { swing_up::N }>) -> QpSettings<f32> {
    QpSettings {
        tolerance: options.qp_solver_tolerance,
        max_iterations: QP_MAX_ITERATIONS,
        mode: options.hpipm_mode,
    }
}

/// The time budgets of one run, in counts.
struct Budgets {
    /// A control call's (`max_solve_time` on the board's clock).
    call: u32,
    /// The bound asserted on every control call (the budget and its margin).
    bound: u32,
}

/// Prints the figures of one run and checks its success test and budgets.
fn report(
    name: &str,
    result: &swing_up::RunResult,
    samples: &Samples,
    budgets: Budgets,
    within_limits: bool,
    stack: usize,
    stack_build: usize,
) -> bool {
    let unit = board::COUNT_UNIT;
    let budget = budgets.call;
    let fb = samples.feedback.summary();
    let prep = samples.prepare.summary();
    let total = samples.total.summary();
    let jump = samples.after_jump.summary();
    let x = result.x;
    let success = swing_up::is_success(&x);
    out!(
        "== {}: {} s closed loop, SQP-RTI, N = {}, 500 Hz ==",
        name,
        swing_up::DURATION as u32,
        swing_up::N
    );
    out!(
        "final state q1 {} q2 {} dq1 {} dq2 {}; max |tau| {} N m, passive {} N m; max |q| {} rad, max |dq| {} rad/s; held steps {}, unsuccessful solves {}",
        Fixed(x[0]),
        Fixed(x[1]),
        Fixed(x[2]),
        Fixed(x[3]),
        Fixed(result.max_torque),
        Fixed(result.max_passive_torque),
        Fixed(result.max_angle),
        Fixed(result.max_speed),
        result.held,
        result.failed_solves
    );
    out!(
        "feedback  median {} max {} {} (steps >= 1: max {}; first call {}); calls over the budget of {}: {}",
        fb.median,
        fb.max,
        unit,
        fb.max_after_first,
        fb.first,
        budget,
        fb.over
    );
    // Every control call: the ordinary ones, the first, the first after each jump.
    let max_call = fb.max.max(jump.max);
    out!(
        "every control call (the first and those after the jumps included): max {}, bound {} (the budget + {}/1000)",
        max_call,
        budgets.bound,
        OVERRUN_PER_MILLE
    );
    out!(
        "prepare   median {} max {} {} (steps >= 1: max {})",
        prep.median,
        prep.max,
        unit,
        prep.max_after_first
    );
    out!(
        "step      median {} max {} {} (steps >= 1: max {}); first step (warm start) {}",
        total.median,
        total.max,
        unit,
        total.max_after_first,
        total.first
    );
    out!(
        "first call after a jump: median {} max {} {}; over the budget of {}: {} of {}",
        jump.median,
        jump.max,
        unit,
        budget,
        jump.over,
        swing_up::JUMPS.len()
    );
    out!(
        "stack high-water mark: control loop {} B, building the controller {} B (medians to within {})",
        stack,
        stack_build,
        stats::RELATIVE_RESOLUTION
    );
    let checks = [
        ("swing-up success (docs/protocols.md 4)", success),
        ("passive torque exactly 0", result.max_passive_torque == 0.0),
        (
            "inside the stage's limits (docs/protocols.md 5)",
            within_limits,
        ),
        ("step median <= 400 000", total.median <= BUDGET_STEP_MEDIAN),
        ("stack <= 32 KiB", stack.max(stack_build) <= BUDGET_STACK),
        (
            "every control call within the budget and its margin",
            max_call <= budgets.bound,
        ),
    ];
    let mut ok = true;
    for (what, pass) in checks {
        out!("check {}: {}", what, if pass { "pass" } else { "FAIL" });
        ok &= pass;
    }
    out!(
        "aims: step median {} <= {}: {}; feedback median {} <= {}: {}; stack {} <= {}: {}",
        total.median,
        AIM_STEP,
        verdict(total.median <= AIM_STEP),
        fb.median,
        AIM_FEEDBACK,
        verdict(fb.median <= AIM_FEEDBACK),
        stack,
        AIM_STACK,
        verdict(stack <= AIM_STACK)
    );
    ok
}

fn verdict(met: bool) -> &'static str {
    if met {
        "met"
    } else {
        "missed"
    }
}

#[cfg(all(feature = "robot-pendubot", feature = "robot-acrobot"))]
compile_error!(
    "a board image holds one robot: enable at most one of `robot-pendubot` and `robot-acrobot`"
);

/// Whether this is a board image of one robot (its hardware case alone).
const BOARD_IMAGE: bool = cfg!(any(feature = "robot-pendubot", feature = "robot-acrobot"));

/// The closed-loop runs: the seed's presets on model 1.1, then the hardware presets on model
/// 1.0; a board image runs its robot's hardware case only.
const CASES: usize = if BOARD_IMAGE { 1 } else { 4 };

/// The pendubot's hardware case (`p_real`: model 1.0's parameters).
#[cfg(not(feature = "robot-acrobot"))]
fn pendubot_hardware(p_real: [f32; generated::NP]) -> Case {
    Case::new(
        "pendubot, hardware preset, model 1.0 plant",
        ControllerOptions::hardware_pendubot(),
        Robot::PendubotHardware(generated::pendubot_robot::Model::new(p_real)),
        true,
    )
}

/// The acrobot's hardware case (`p_real`: model 1.0's parameters).
#[cfg(not(feature = "robot-pendubot"))]
fn acrobot_hardware(p_real: [f32; generated::NP]) -> Case {
    Case::new(
        "acrobot, hardware preset, model 1.0 plant",
        ControllerOptions::hardware_acrobot(),
        Robot::AcrobotHardware(generated::acrobot_robot::Model::new(p_real)),
        true,
    )
}

/// Run `k` of [`CASES`] (`p`: model 1.1's parameters, `p_real`: model 1.0's).
#[cfg(not(any(feature = "robot-pendubot", feature = "robot-acrobot")))]
#[inline(never)]
fn case(k: usize, p: [f32; generated::NP], p_real: [f32; generated::NP]) -> Case {
    match k {
        0 => Case::new(
            "pendubot",
            ControllerOptions::pendubot(),
            Robot::Pendubot(generated::pendubot_sim::Model::new(p)),
            false,
        ),
        1 => Case::new(
            "acrobot",
            swing_up::acrobot_options(),
            Robot::Acrobot(generated::acrobot_sim::Model::new(p)),
            false,
        ),
        2 => pendubot_hardware(p_real),
        _ => acrobot_hardware(p_real),
    }
}

/// The one case of a board image (`k` is 0; `p`, model 1.1's parameters, is unused).
#[cfg(any(feature = "robot-pendubot", feature = "robot-acrobot"))]
#[inline(never)]
fn case(_k: usize, _p: [f32; generated::NP], p_real: [f32; generated::NP]) -> Case {
    #[cfg(feature = "robot-pendubot")]
    return pendubot_hardware(p_real);
    #[cfg(feature = "robot-acrobot")]
    return acrobot_hardware(p_real);
}

/// What the breakdown of one RTI step runs: the seed's pendubot on model 1.1 (the figures of
/// earlier reports), or in a board image its own case.
#[cfg(all(
    feature = "qemu",
    not(any(feature = "robot-pendubot", feature = "robot-acrobot"))
))]
fn profile_case(p: [f32; generated::NP], _p_real: [f32; generated::NP]) -> Case {
    Case::new(
        "profile",
        ControllerOptions::pendubot(),
        Robot::Pendubot(generated::pendubot_sim::Model::new(p)),
        false,
    )
}

/// What the breakdown of one RTI step runs: in a board image its own case.
#[cfg(all(
    feature = "qemu",
    any(feature = "robot-pendubot", feature = "robot-acrobot")
))]
fn profile_case(p: [f32; generated::NP], p_real: [f32; generated::NP]) -> Case {
    case(0, p, p_real)
}

/// The breakdown of one RTI step, on a controller built for it in the controller's storage
/// (it borrows that controller's QP solver and OCP).
#[cfg(feature = "qemu")]
fn breakdown(p: [f32; generated::NP], p_real: [f32; generated::NP], storage: &mut Storage) {
    let Case { options, model, .. } = profile_case(p, p_real);
    let Ok(mpc) = build(options, model, storage.controller) else {
        unreachable!("the profile's options are a case's")
    };
    let def = mpc.mpc().ocp().clone();
    match mpc.mpc_mut().solver_mut().sqp_mut() {
        Some(sqp) => profile::run(&mut sqp.qp_solver, &model, &def),
        None => unreachable!("the profile's options pick SQP-RTI"),
    }
}

/// The firmware's program (called by the binary's entry point): the calibration, the closed
/// loops, the breakdown and the image's sizes; ends the run with the verdict.
pub fn main() -> ! {
    board::init();
    #[cfg(feature = "stack-overflow")]
    board::overflow_the_stack();
    let (executed, counted) = calibrate();
    out!(
        "calibration: {} loop instructions counted as {} {}",
        executed,
        counted,
        board::COUNT_UNIT
    );
    let p = PendulumParams::<f32>::model_1_1().to_array();
    let p_real = PendulumParams::<f32>::model_1_0().to_array();
    let mut storage = Storage::take();
    let mut ok = true;
    // One case at a time: an array of all four in this frame (their options, 4.5 KB) would
    // stay on the stack under every controller's construction.
    for k in 0..CASES {
        ok &= robot(case(k, p, p_real), &mut storage);
    }
    #[cfg(feature = "qemu")]
    breakdown(p, p_real, &mut storage);
    let sizes = memory::image_sizes();
    let static_ram = sizes.data + sizes.bss;
    out!("== image ==");
    out!(
        "text {} B (code and read-only data in flash), data {} B, bss {} B, heap none, stack region {} B",
        sizes.text,
        sizes.data,
        sizes.bss,
        sizes.stack_region
    );
    out!(
        "static RAM {} B: controller {} B, timing statistics {} B (measurement only), other {} B",
        static_ram,
        size_of::<Mpc>(),
        size_of::<Samples>(),
        static_ram.saturating_sub(size_of::<Mpc>() + size_of::<Samples>())
    );
    out!(
        "aims: code {} <= {}: {}; static RAM {} <= {}: {}",
        sizes.text,
        AIM_CODE,
        verdict(sizes.text <= AIM_CODE),
        static_ram,
        AIM_STATIC_RAM,
        verdict(static_ram <= AIM_STATIC_RAM)
    );
    out!("result: {}", if ok { "all checks pass" } else { "FAILED" });
    board::exit(ok)
}
