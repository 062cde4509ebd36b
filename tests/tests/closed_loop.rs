//! The controller in closed loop with the RealAIGym-faithful simulator: the simulation stage's
//! plant (model 1.1) with the tuned presets, and the real robot's (model 1.0, under the
//! real-system stage's limit checks) with the hardware presets.

use examples::competition::{recoveries, recovery_starts_for, swingup_stage, Stage};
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
/// A swing-up from hanging down must be held from this time on (s).
const SWINGUP_DEADLINE: f64 = 3.0;
/// Length of a swing-up run (s).
const SWINGUP_RUN: f64 = 10.0;

/// The preset each stage is run with.
fn preset(stage: Stage) -> Preset {
    match stage {
        Stage::Sim => Preset::Tuned,
        Stage::Hardware => Preset::Hardware,
    }
}

fn controller(robot: Robot, stage: Stage) -> Box<dyn Controller> {
    build_mpc(robot, None, preset(stage), None).unwrap()
}

fn swings_up_and_holds(robot: Robot, stage: Stage) {
    let mut c = controller(robot, stage);
    let run = swingup_stage(c.as_mut(), robot, stage, [0.0; 4], SWINGUP_RUN);
    let from = run.held_up_from();
    assert!(
        from.is_some_and(|t| t <= SWINGUP_DEADLINE),
        "{robot:?} on the {stage:?} stage: held from {from:?}"
    );
    assert!(
        run.max_passive_torque == 0.0,
        "the passive joint got torque"
    );
    assert_eq!(run.violation_resets, 0, "{robot:?}: limit violations");
    assert_eq!(run.safety_stop, None);
}

fn recovers(robot: Robot, stage: Stage, required: usize) {
    let mut c = controller(robot, stage);
    let starts = recovery_starts_for(stage, STARTS, STARTS_SEED);
    let runs = recoveries(c.as_mut(), robot, stage, &starts, RECOVERY_RUN);
    let times: Vec<Option<f64>> = runs.iter().map(|r| r.held_up_from()).collect();
    let ok = times
        .iter()
        .filter(|t| t.is_some_and(|t| t <= RECOVERY_DEADLINE))
        .count();
    let violations: usize = runs.iter().map(|r| r.violation_resets).sum();
    println!("{robot:?} on the {stage:?} stage: {ok}/{STARTS} recovered, {violations} limit violations; times {times:?}");
    assert!(ok >= required, "{robot:?}: only {ok} of {STARTS} recovered");
    assert_eq!(violations, 0, "{robot:?}: limit violations");
    assert!(runs.iter().all(|r| r.max_passive_torque == 0.0));
}

#[test]
fn pendubot_swings_up_from_hanging_down_and_holds() {
    swings_up_and_holds(Robot::Pendubot, Stage::Sim);
}

#[test]
fn acrobot_swings_up_from_hanging_down_and_holds() {
    swings_up_and_holds(Robot::Acrobot, Stage::Sim);
}

#[test]
fn pendubot_recovers_from_random_states() {
    recovers(Robot::Pendubot, Stage::Sim, 48);
}

#[test]
fn acrobot_recovers_from_random_states() {
    recovers(Robot::Acrobot, Stage::Sim, 45);
}

#[test]
fn pendubot_holds_the_real_robot_model_from_hanging_down() {
    swings_up_and_holds(Robot::Pendubot, Stage::Hardware);
}

#[test]
fn acrobot_holds_the_real_robot_model_from_hanging_down() {
    swings_up_and_holds(Robot::Acrobot, Stage::Hardware);
}

#[test]
fn pendubot_recovers_the_real_robot_model_from_random_states() {
    recovers(Robot::Pendubot, Stage::Hardware, 45);
}

#[test]
fn acrobot_recovers_the_real_robot_model_from_random_states() {
    recovers(Robot::Acrobot, Stage::Hardware, 45);
}

/// A state a simulation-stage reset left the pendubot in (competition seed 4 with the embedding
/// cost, 2026-12-21): spinning at up to 90 rad/s on the elbow, beyond twice the 30 rad/s soft
/// bound, so every plan from it was refused as diverged and the frictionless plant, given zero
/// torque, spun until the next reset.
const SPIN: [f64; 4] = [2.126, 10.33, 29.4, -50.7];

#[test]
fn pendubot_recovers_from_a_spin() {
    let mut c = controller(Robot::Pendubot, Stage::Sim);
    let run = swingup_stage(c.as_mut(), Robot::Pendubot, Stage::Sim, SPIN, SWINGUP_RUN);
    let from = run.held_up_from();
    assert!(
        from.is_some_and(|t| t <= SWINGUP_DEADLINE),
        "held from {from:?}"
    );
    assert!(run.max_passive_torque == 0.0);
}
