//! The hardware presets' rules for the real robot: raw angles kept inside the limit window by the
//! choice of the upright target, and the time budget of a call kept on the controller's own
//! clock, first calls after a jump and fuzzed states included.

use core::f64::consts::PI;
use generated::PendulumParams;
use mpc_runtime::nlp::{Clock, ModelledClock};
use pendulum_controller::{Controller, ControllerOptions, QpBackend};

const N: usize = 20;
/// The dense QP's capacity: inputs plus one slack per soft speed-bound row.
const NZ: usize = N + 2 * N;
/// The simulator's and the controller's cycle (s).
const DT: f64 = 0.002;

type Pendubot =
    Controller<f64, generated::pendubot_robot::Model<f64>, QpBackend<f64, 1, N, NZ>, 1, N>;
type Acrobot =
    Controller<f64, generated::acrobot_robot::Model<f64>, QpBackend<f64, 1, N, NZ>, 1, N>;

fn pendubot() -> Pendubot {
    let p = PendulumParams::<f64>::model_1_0().to_array();
    Pendubot::with_options(
        ControllerOptions::hardware_pendubot(),
        generated::pendubot_robot::Model { p },
    )
    .unwrap()
}

fn acrobot() -> Acrobot {
    let p = PendulumParams::<f64>::model_1_0().to_array();
    Acrobot::with_options(
        ControllerOptions::hardware_acrobot(),
        generated::acrobot_robot::Model { p },
    )
    .unwrap()
}

#[test]
fn the_target_is_the_nearest_upright_turn_with_room_inside_the_window() {
    let clock = ModelledClock::default();
    let mut c = pendubot();
    // Nearest upright of q1 = 2.9 pi would be 3 pi, only half a turn from the 3.5 pi limit:
    // the target is pi instead. q2 = 1.9 pi aims at 2 pi (1.5 pi of room).
    c.control(&[2.9 * PI, 1.9 * PI, 0.0, 0.0], 0.0, &clock);
    assert_eq!(c.target()[..2], [PI, 2.0 * PI]);
    // After a jump (a reset): q1 = -2.9 pi aims at -pi; q2 = 3.2 pi, nearest 4 pi, at 2 pi.
    c.control(&[-2.9 * PI, 3.2 * PI, 0.0, 0.0], 1.0, &clock);
    assert_eq!(c.target()[..2], [-PI, 2.0 * PI]);
    // Without a jump the target stays while the angle is within 1.5 pi of it.
    c.reset();
    let mut t = 0.0;
    c.control(&[PI, 0.0, 0.0, 0.0], t, &clock);
    assert_eq!(c.target()[0], PI);
    for q1 in [0.5 * PI, 0.0, -0.4 * PI] {
        t += DT;
        c.control(&[q1, 0.0, 0.0, 0.0], t, &clock);
        assert_eq!(c.target()[0], PI, "q1 = {q1}");
    }
    // Past it, the nearest other turn with room takes over.
    t += DT;
    c.control(&[-0.6 * PI, 0.0, 0.0, 0.0], t, &clock);
    assert_eq!(c.target()[0], -PI);
}

/// The controller's own (modelled) clock time of each of `calls` calls at 500 Hz, with a jump
/// every `jump_every` calls and the state of `state(k)`.
fn call_costs<M>(
    c: &mut Controller<f64, M, QpBackend<f64, 1, N, NZ>, 1, N>,
    calls: usize,
    jump_every: usize,
    state: impl Fn(usize) -> [f64; 4],
) -> Vec<u64>
where
    M: mpc_runtime::OcpModel<f64, 4, 1>,
{
    let clock = ModelledClock::default();
    let mut t = 0.0;
    (0..calls)
        .map(|k| {
            t += if k.is_multiple_of(jump_every) {
                1.0
            } else {
                DT
            };
            let before = clock.micros();
            let u = c.control(&state(k), t, &clock);
            assert!(u.iter().all(|v| v.is_finite()));
            c.prepare(&clock);
            clock.micros() - before
        })
        .collect()
}

/// The margin of a call over its budget: the work that follows the last check of the deadline
/// (one SQP iteration's QP and line search, modelled).
const MARGIN_US: u64 = 200;

#[test]
fn calls_keep_the_budget_on_the_controllers_own_clock() {
    let budget = (ControllerOptions::<f64, 1, N>::hardware_pendubot().max_solve_time * 1e6) as u64;
    // Hanging down, upright, and fast states, every tenth call after a jump (a warm start).
    let state = |k: usize| {
        let s = (k as f64 * 0.7).sin();
        [PI * (1.0 + s), 2.0 * s, 15.0 * s, -12.0 * s]
    };
    for costs in [
        call_costs(&mut pendubot(), 300, 10, state),
        call_costs(&mut acrobot(), 300, 10, state),
    ] {
        let worst = *costs.iter().max().unwrap();
        assert!(
            worst <= budget + MARGIN_US,
            "a call used {worst} us of a {budget} us budget"
        );
        // The warm starts do use the budget: the test would see an unbounded one.
        assert!(worst > budget / 4, "{worst}");
    }
    // Fuzzed finite states, huge values included.
    let huge = |k: usize| {
        let e = (k % 600) as i32 - 300;
        let v = 10f64.powi(e) * if k.is_multiple_of(3) { -1.0 } else { 1.0 };
        [v, -v, v, v * 0.5]
    };
    let worst = *call_costs(&mut acrobot(), 600, 7, huge)
        .iter()
        .max()
        .unwrap();
    assert!(worst <= budget + MARGIN_US, "a fuzzed call used {worst} us");
}

/// The modelled clock of a core `FACTOR` times slower than this machine (the Cortex-M4F at
/// 168 MHz: one RTI step of about 300 000 instructions, against about 40 modelled us here):
/// there one SQP iteration and one RTI preparation each cost more than the 1.5 ms budget.
struct SlowCore {
    clock: ModelledClock,
}

impl SlowCore {
    const FACTOR: u64 = 45;
}

impl Clock for SlowCore {
    fn micros(&self) -> u64 {
        self.clock.micros()
    }

    fn charge(&self, us: u64) {
        self.clock.charge(us * Self::FACTOR);
    }
}

/// Jumps in time and state on the [`SlowCore`], each followed by ordinary calls: the first call
/// after every jump but the very first keeps the budget, and the next call solves.
fn jumps_on_a_slow_core<M>(c: &mut Controller<f64, M, QpBackend<f64, 1, N, NZ>, 1, N>)
where
    M: mpc_runtime::OcpModel<f64, 4, 1>,
{
    use pendulum_controller::ControlStatus;
    let p = PendulumParams::<f64>::model_1_0().to_array();
    let budget = (c.options().max_solve_time * 1e6) as u64;
    let core = SlowCore {
        clock: ModelledClock::default(),
    };
    let mut t = 0.0;
    for jump in 0..20 {
        t += 1.0;
        let s = (jump as f64 * 1.3).sin();
        let mut x = [PI * s, 2.0 * s, 10.0 * s, -8.0 * s];
        for k in 0..10 {
            let before = core.micros();
            let u = c.control(&x, t, &core);
            let spent = core.micros() - before;
            c.prepare(&core);
            assert!(u.iter().all(|v| v.is_finite()));
            // The first call of all learns what the work costs.
            if k == 0 && jump > 0 {
                assert!(spent <= budget, "jump {jump}: {spent} us of {budget}");
            }
            // The preparation deferred to `prepare` is ready for the next call.
            if k == 1 {
                assert!(
                    matches!(c.last_status(), ControlStatus::Solved(_)),
                    "jump {jump}: {:?}",
                    c.last_status()
                );
            }
            x = generated::two_input::rk4(&x, &u, &p, DT);
            t += DT;
        }
    }
}

#[test]
fn on_a_slow_core_the_first_call_after_a_jump_answers_within_the_budget() {
    use pendulum_controller::SolverType;
    let p = PendulumParams::<f64>::model_1_0().to_array();
    // As the firmware runs the presets: SQP-RTI, the preparation after the torque is out.
    let mut pendubot = ControllerOptions::hardware_pendubot();
    pendubot.solver_type = SolverType::SqpRti;
    let mut acrobot = ControllerOptions::hardware_acrobot();
    acrobot.solver_type = SolverType::SqpRti;
    jumps_on_a_slow_core(
        &mut Pendubot::with_options(pendubot, generated::pendubot_robot::Model { p }).unwrap(),
    );
    jumps_on_a_slow_core(
        &mut Acrobot::with_options(acrobot, generated::acrobot_robot::Model { p }).unwrap(),
    );
}
