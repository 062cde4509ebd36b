//! Emits the double-pendulum modules into `OUT_DIR` with `mpc-codegen`.

use mpc_codegen::{Actuation, Builder, Param, PendulumModule};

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

/// The parameters that are zero in model 1.1, the competition simulation's plant
/// (`docs/model.md` §6): viscous and Coulomb friction and the motor inertia. The `*_sim` modules
/// fold them, so that their friction terms (an `atan` each) and motor-inertia terms vanish.
const MODEL_1_1_ZEROS: [Param; 5] = [Param::B1, Param::B2, Param::Cf1, Param::Cf2, Param::Ir];

/// `module` with the parameters model 1.1 has zero folded.
fn model_1_1_folded(module: PendulumModule) -> PendulumModule {
    MODEL_1_1_ZEROS
        .iter()
        .fold(module, |m, &k| m.fold_param(k, 0.0))
}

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
        .module(model_1_1_folded(
            PendulumModule::new("acrobot_sim", Actuation::Acrobot)
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS),
        ))
        .module(model_1_1_folded(
            PendulumModule::new("pendubot_sim", Actuation::Pendubot)
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS),
        ))
        .module(
            PendulumModule::new("two_input", Actuation::TwoInput)
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS),
        )
        .compile();
    if let Err(e) = result {
        eprintln!("mpc-codegen failed: {e}");
        std::process::exit(1);
    }
}
