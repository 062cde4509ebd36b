//! The controller in closed loop with the RealAIGym-faithful simulator (competition plant).

use examples::competition::{recoveries, recovery_starts, swingup};
use examples::controller::Controller;
use examples::model::Robot;
use examples::mpc_glue::{build_mpc, Preset};

/// Seed of the random recovery starts.
const STARTS_SEED: u64 = 7;
/// Number of random starts.
const STARTS: usize = 50;
/// Each recovery must be upright and held within this time (s).
const RECOVERY_DEADLINE: f64 = 5.0;
/// Length of each recovery run (s): the hold must last past the deadline.
const RECOVERY_RUN: f64 = 8.0;

fn controller(robot: Robot) -> Box<dyn Controller> {
    build_mpc(robot, None, Preset::Tuned, None).unwrap()
}

fn swings_up_and_holds(robot: Robot) {
    let mut c = controller(robot);
    let run = swingup(c.as_mut(), robot, [0.0; 4], 10.0);
    let from = run.held_up_from();
    assert!(
        from.is_some_and(|t| t <= 3.0),
        "{robot:?}: held from {from:?}"
    );
    assert!(
        run.max_passive_torque == 0.0,
        "the passive joint got torque"
    );
}

fn recovers(robot: Robot, required: usize) {
    let mut c = controller(robot);
    let starts = recovery_starts(STARTS, STARTS_SEED);
    let times = recoveries(c.as_mut(), robot, &starts, RECOVERY_RUN);
    let ok = times
        .iter()
        .filter(|t| t.is_some_and(|t| t <= RECOVERY_DEADLINE))
        .count();
    println!("{robot:?}: {ok}/{STARTS} recovered; times {times:?}");
    assert!(ok >= required, "{robot:?}: only {ok} of {STARTS} recovered");
}

#[test]
fn pendubot_swings_up_from_hanging_down_and_holds() {
    swings_up_and_holds(Robot::Pendubot);
}

#[test]
fn acrobot_swings_up_from_hanging_down_and_holds() {
    swings_up_and_holds(Robot::Acrobot);
}

#[test]
fn pendubot_recovers_from_random_states() {
    recovers(Robot::Pendubot, 48);
}

#[test]
fn acrobot_recovers_from_random_states() {
    recovers(Robot::Acrobot, 45);
}
