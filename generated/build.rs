//! Emits the double-pendulum modules into `OUT_DIR` with `mpc-codegen`.

use mpc_codegen::{Actuation, Builder, PendulumModule};

/// RK4 substeps per shooting interval of the controller modules. One RK4 step per 25 ms interval
/// is accurate to well below the model error (see `tests/tests/codegen_rk4_accuracy.rs`).
const CONTROLLER_RK4_SUBSTEPS: usize = 1;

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
            PendulumModule::new("two_input", Actuation::TwoInput)
                .rk4_substeps(CONTROLLER_RK4_SUBSTEPS),
        )
        .compile();
    if let Err(e) = result {
        eprintln!("mpc-codegen failed: {e}");
        std::process::exit(1);
    }
}
