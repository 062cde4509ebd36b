//! The seam where the MPC controller of mpc-runtime plugs into the host tool.
//!
//! Until the controller is wired in, building it returns a clear error so that everything else runs.
//!
//! Wiring it in: implement [`Controller`] for the MPC (an adapter around the mpc-runtime controller):
//! - `control` returns the torque for both joints (0 on the passive one);
//! - `after_output` runs the SQP-RTI preparation phase (the simulator, `serve` and `bench` call it right
//!   after the torque has been handed out);
//! - `last_timing` returns, after `after_output`, a [`crate::controller::StepTiming`] for that step
//!   (`feedback_us` of `control`, `prepare_us` of the preparation just run, or `solve_us` for SQP/DDP,
//!   `qp_iterations`, `outcome`), and `None` in steps where the held torque was reused (`mpc_cycle_dt`);
//! - `reset` must bring the controller back to its just-built state: the robustness benchmark builds one
//!   controller per worker thread and resets it before every run, and parallel results equal serial
//!   results only if a reset controller behaves like a new one;
//! - `settings` is a one-line summary (solver, horizon, ...) used in plot titles.
//!
//! Then fill in the two functions below, and switch `DEFAULT_CONTROLLER` in `src/main.rs` to
//! `ControllerKind::Mpc`.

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
