//! The double pendulum's swing-up and stabilisation controller, one user of `mpc-runtime`'s
//! generic MPC controller ([`mpc_runtime::controller::Mpc`]): what is the pendulum's lives here,
//! shared by the command-line tool, the Python package and the firmware.
//!
//! - [`options`]: every option of the seed paper's controller, typed, with its presets
//!   (`docs/seed-controller.md`), the allowed ranges ([`options::limits`]) and the mapping to the
//!   OCP ([`ControllerOptions::ocp`]).
//! - [`controller`]: the [`Controller`]: joint angles and turns and the target choice, the
//!   torques on the two joints (exactly zero on the passive one), the stall push, PID tracking,
//!   friction compensation, on the generic controller.
//! - [`identification`]: online identification of the prediction model's parameters
//!   (`docs/estimator.md` §6).
//! - [`estimator`]: the input buffer and delay compensation, the EKF and the offset-free
//!   [`estimator::Disturbed`] wrapper (`docs/estimator.md`).
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]
// `!(a > b)` is meant: it is true for NaN, which must fail the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod controller;
pub mod estimator;
pub mod identification;
pub mod options;
#[cfg(feature = "serde")]
mod serde_array;

pub use controller::{qp_backend, wrap_pi, Controller, QpBackend};
pub use mpc_runtime::controller::ControlStatus;
pub use options::{
    limits, Actuation, ControllerOptions, Estimator, OptionError, QpSolverKind, Range, SolverType,
    NX,
};
