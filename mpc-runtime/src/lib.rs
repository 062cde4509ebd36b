//! A `no_std`, allocation-free runtime for nonlinear model predictive control.
//!
//! # Your own model
//!
//! `mpc-codegen` compiles a model defined in `build.rs` (see its crate docs for the cart-pole)
//! into a module with a `Model<T>` implementing [`OcpModel`]; include it with
//! [`include_model!`] and hand it to a solver. The cart-pole swing-up with SQP-RTI
//! (`cargo run --release --example cartpole`):
//!
//! ```ignore
//! pub mod cartpole {
//!     mpc_runtime::include_model!("cartpole");
//! }
//!
//! let model = cartpole::Model::new([1.0, 0.1, 0.8, 9.81]); // m_cart, m_pole, l, g
//! let mut def = OcpDefinition::<f64, 4, 1, 20>::new(1.0); // 1 s in 20 intervals
//! def.q = [10.0, 10.0, 0.1, 0.1];
//! def.r = [1e-3];
//! def.set_input_bounds([-80.0], [80.0]); // references and bounds are per node
//! let inf = f64::INFINITY;
//! def.set_state_bounds([-1.0, -inf, -inf, -inf], [1.0, inf, inf, inf], true); // the track
//! const NZ: usize = qp::dense_variables(20, 1, 0, 0); // inputs plus soft-row slacks
//! let qp = CondensingActiveSet::<f64, 4, 1, 20, NZ>::new(QpSettings::default());
//! let mut solver = SqpSolver::new(SqpSettings::default(), qp);
//! solver.solve(&model, &def, &x, 0.0, &NoClock); // a full SQP solve first (NlpSolver)
//! loop {
//!     let u = solver.iterate().u[0]; // apply, measure x
//!     solver.prepare(&model, &def, dt, &NoClock); // shifts the iterate by dt, linearises
//!     solver.feedback(&model, &def, &x, &NoClock);
//! }
//! ```
//!
//! Every NLP solver (SQP, SQP-RTI, DDP) has this one calling convention,
//! [`nlp::NlpSolver`]: it is told the time since the last step and moves its iterate ahead
//! itself. [`controller::Mpc`] is a generic MPC controller around one of them (a solve every
//! cycle, the input held in between, warm start, fallback on the stored plan, clipping, one
//! deadline per call, statuses); what a model's user knows beyond the OCP comes in through
//! [`controller::Hooks`]. The double pendulum's controller (the `pendulum-controller` crate) is
//! one user of it, the cart-pole's closed loop (`examples/src/own_model.rs`) another.
//!
//! Cost terms are the model's: it names its Gauss-Newton cost terms, in `x`
//! (`Ocp::state_cost` in `mpc-codegen`) or in `(x, u)` (`Ocp::stage_cost`), its module holds a
//! [`CostTerm`] selector per name (`cost_term::LINEAR`, always there, and the model's own), and
//! the OCP picks one for the stages and a state term for the terminal node
//! (`OcpDefinition::stage_cost`, `terminal_cost`); a state term's stage cost gets the input term
//! `1/2 (u - u_ref)' diag(r) (u - u_ref)` added, a stage term has its own. A term the model does
//! not have ([`OcpModel::cost_terms`], [`OcpModel::stage_terms`]) is refused as
//! `NlpStatus::InvalidInput`.
//!
//! The terminal cost may add a full matrix, `OcpDefinition::p_terminal`, for example the
//! infinite-horizon LQR cost-to-go at the target that [`lqr::terminal_weight`] computes from the
//! model (the discrete Riccati equation, [`lqr::discrete_riccati`]).
//!
//! Path constraints `lh_k <= h(x_k, u_k) <= uh_k` (`Ocp::constraint` in the model, hard or soft)
//! are enforced by SQP and SQP-RTI with an `OcpDefinition<T, NX, NU, N, NC>` (`NC` rows, 0 by
//! default) and both QP solvers' general rows; the unicycle example keeps out of an obstacle
//! this way (`docs/own-models.md` §3).
//!
//! All memory is sized at compile time from the problem's dimensions (const generics), built
//! once and reused by every solve. Solvers return statuses and never panic.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]
// `!(a > b)` is meant: it is true for NaN, which must fail the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod codegen;
pub mod controller;
pub mod lqr;
pub mod nlp;
pub mod problem;
pub mod qp;
pub mod real;

pub use codegen::OpCount;
pub use problem::{
    CostTerm, OcpModel, PathConstraint, Sensitivity, StageQuadratic, StateQuadratic,
};
pub use qp::{
    CondensingActiveSet, IpmMode, OcpQp, OcpQpSolution, OcpQpSolver, QpSettings, QpStatus,
    RiccatiIpm,
};
pub use real::Real;
