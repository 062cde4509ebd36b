//! Emits the double-pendulum modules into `OUT_DIR` with `mpc-codegen`'s public API; the model
//! itself is `models/pendulum.rs`.

#[allow(dead_code)]
#[path = "models/pendulum.rs"]
mod pendulum;

use mpc_codegen::{Builder, SensitivityForm};
use pendulum::{model_1_1_folded, model_1_1_unidentified_folded, Actuation, Pendulum};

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

/// How the simulation stage's prediction modules (`*_sim`, `*_sim_identified`) differentiate
/// their shooting intervals: the stage Jacobians chained, about a quarter fewer operations than
/// reverse mode through the interval (`docs/measurements.md`, "Model compiler benchmarks"). The
/// other modules keep the default: the f32 controller test (`tests/tests/f32_vs_f64.rs`) and
/// the firmware run `acrobot`, `pendubot` and the robot modules, whose closed-loop torques
/// differ with any change of rounding in the chattering first 0.25 s of a swing-up from rest
/// (measured: 76 steps of the acrobot's 2 500 more than 1 % of the limit apart, against 41
/// with reverse mode and 50 allowed), while their f32 sensitivities are as accurate.
const SIM_SENSITIVITY: SensitivityForm = SensitivityForm::ChainedStages;

/// Whether the simulation stage's prediction modules emit each state cost term that shares work
/// with the interval together with it (`OcpModule::fuse_state_costs`: the embedding cost's and
/// the energy cost's sines and cosines of the angles, once per node instead of twice). The
/// other modules do not: the firmware, whose flash is short, builds them.
const SIM_FUSE_STATE_COSTS: bool = true;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=models/pendulum.rs");
    let robot = |a| Pendulum {
        friction_slope: ROBOT_FRICTION_SLOPE,
        ..Pendulum::new(a)
    };
    Builder::new()
        .module(
            Pendulum::new(Actuation::Acrobot)
                .module("acrobot")
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS),
        )
        .module(
            Pendulum::new(Actuation::Pendubot)
                .module("pendubot")
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS),
        )
        .module(
            robot(Actuation::Acrobot)
                .module("acrobot_robot")
                .rk4_substeps(ROBOT_RK4_SUBSTEPS),
        )
        .module(
            robot(Actuation::Pendubot)
                .module("pendubot_robot")
                .rk4_substeps(ROBOT_RK4_SUBSTEPS),
        )
        .module(model_1_1_folded(
            Pendulum::new(Actuation::Acrobot)
                .module("acrobot_sim")
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS)
                .sensitivity(SIM_SENSITIVITY)
                .fuse_state_costs(SIM_FUSE_STATE_COSTS),
        ))
        .module(model_1_1_folded(
            Pendulum::new(Actuation::Pendubot)
                .module("pendubot_sim")
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS)
                .sensitivity(SIM_SENSITIVITY)
                .fuse_state_costs(SIM_FUSE_STATE_COSTS),
        ))
        // Only the Coulomb friction folded: what the online identification predicts with.
        .module(model_1_1_unidentified_folded(
            Pendulum::new(Actuation::Acrobot)
                .module("acrobot_sim_identified")
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS)
                .sensitivity(SIM_SENSITIVITY)
                .fuse_state_costs(SIM_FUSE_STATE_COSTS),
        ))
        .module(model_1_1_unidentified_folded(
            Pendulum::new(Actuation::Pendubot)
                .module("pendubot_sim_identified")
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS)
                .sensitivity(SIM_SENSITIVITY)
                .fuse_state_costs(SIM_FUSE_STATE_COSTS),
        ))
        .module(
            Pendulum::new(Actuation::TwoInput)
                .module("two_input")
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS),
        )
        // Both joint torques with the robot's smoothed friction: the offset-free prediction
        // model for model 1.0, which adds an estimated torque on the passive joint too.
        .module(
            robot(Actuation::TwoInput)
                .module("two_input_robot")
                .rk4_substeps(ROBOT_RK4_SUBSTEPS),
        )
        .compile_or_exit();
}
