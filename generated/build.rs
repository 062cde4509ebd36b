//! Emits the double-pendulum modules into `OUT_DIR` with `mpc-codegen`.

use mpc_codegen::{Actuation, Builder, PendulumModule};

/// RK4 substeps per shooting interval of the controller modules. One RK4 step per 25 ms interval
/// is accurate to well below the model error (see `tests/tests/codegen_rk4_accuracy.rs`).
const CONTROLLER_RK4_SUBSTEPS: usize = 1;

/// Slope of the smooth Coulomb friction `cf atan(k dq)` in the robot's prediction modules. The
/// plant's slope of 100 makes the friction a time constant of a few milliseconds near rest,
/// which one RK4 step per shooting interval cannot follow (it turns unstable); a gentler slope
/// keeps the friction's full size away from rest and its prediction stable. Chosen by the
/// real-system stage's score (README, "The real robot").
const ROBOT_FRICTION_SLOPE: f64 = 2.0;

/// RK4 substeps per shooting interval of the robot's prediction modules.
const ROBOT_RK4_SUBSTEPS: usize = 1;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let result = Builder::new()
        .module(
            PendulumModule::new("acrobot", Actuation::Acrobot)
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS),
        )
        .module(
            PendulumModule::new("pendubot", Actuation::Pendubot)
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS),
        )
        .module(
            PendulumModule::new("acrobot_robot", Actuation::Acrobot)
                .rk4_substeps(ROBOT_RK4_SUBSTEPS)
                .friction_slope(ROBOT_FRICTION_SLOPE),
        )
        .module(
            PendulumModule::new("pendubot_robot", Actuation::Pendubot)
                .rk4_substeps(ROBOT_RK4_SUBSTEPS)
                .friction_slope(ROBOT_FRICTION_SLOPE),
        )
        .module(
            PendulumModule::new("two_input", Actuation::TwoInput)
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS),
        )
        // Both joint torques with the robot's smoothed friction: the offset-free prediction
        // model for model 1.0, which adds an estimated torque on the passive joint too.
        .module(
            PendulumModule::new("two_input_robot", Actuation::TwoInput)
                .rk4_substeps(ROBOT_RK4_SUBSTEPS)
                .friction_slope(ROBOT_FRICTION_SLOPE),
        )
        .compile();
    if let Err(e) = result {
        eprintln!("mpc-codegen failed: {e}");
        std::process::exit(1);
    }
}
