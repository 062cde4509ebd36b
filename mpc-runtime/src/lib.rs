//! A `no_std`, allocation-free runtime for nonlinear model predictive control.
//!
//! All memory is sized at compile time from the problem's dimensions (const generics), built
//! once and reused by every solve. Solvers return statuses and never panic.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]
// `!(a > b)` is meant: it is true for NaN, which must fail the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod controller;
pub mod estimator;
pub mod nlp;
pub mod problem;
pub mod qp;
pub mod real;
#[cfg(feature = "serde")]
mod serde_array;

pub use problem::{OcpModel, Sensitivity, StateCost, StateQuadratic};
pub use qp::{
    CondensingActiveSet, IpmMode, OcpQp, OcpQpSolution, OcpQpSolver, QpSettings, QpStatus,
    RiccatiIpm,
};
pub use real::Real;
