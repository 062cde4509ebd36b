//! The seam where the MPC controller of mpc-runtime plugs into the host tool.
//!
//! Until the controller is wired in, building it returns a clear error so that everything else runs.

use crate::controller::{Controller, SolverChoice};
use crate::model::Robot;

/// Message returned while the MPC controller is not wired in.
pub const NOT_AVAILABLE: &str =
    "the MPC controller is not available yet in this build; use --controller pd or --controller zero";

/// Build the MPC controller for `robot` with `solver`, from the `--config` TOML text or the preset.
pub fn build_mpc(
    robot: Robot,
    solver: SolverChoice,
    config_toml: Option<&str>,
) -> Result<Box<dyn Controller>, String> {
    let _ = (robot, solver, config_toml);
    Err(NOT_AVAILABLE.into())
}

/// The MPC preset for `robot` as a TOML document with every option.
pub fn default_mpc_config(robot: Robot) -> Result<String, String> {
    let _ = robot;
    Err(NOT_AVAILABLE.into())
}
