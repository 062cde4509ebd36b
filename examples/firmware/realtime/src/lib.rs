//! The firmware's real-time path, in a crate of its own so that a profile can optimise it for
//! speed while the firmware crate (start-up, building the controller, the options' checks, the
//! reports) is optimised for size (`--profile board`, examples/firmware/README.md "Flash and
//! RAM").
//!
//! A generic function is compiled in the crate that instantiates it, at that crate's
//! opt-level: the controller's and the solvers' code (generic over the model, the QP solver and
//! the sizes) would be compiled in the firmware crate if the firmware called it. It calls
//! instead the non-generic entry points here ([`control`], [`prepare`] and the breakdown's parts),
//! so that every generic instance they need is compiled in this crate.
#![no_std]

pub mod clock;
mod robot;

pub use clock::BoardClock;
pub use robot::Robot;

use core::mem::MaybeUninit;
use mpc_runtime::nlp::{OcpDefinition, Trajectory};

use mpc_runtime::qp::{
    CondensingActiveSet, OcpQp, OcpQpSolution, OcpQpSolver, QpSettings, QpStatus,
};
use mpc_runtime::{OcpModel, Sensitivity};
use pendulum_controller::estimator::{Ekf, EkfSettings, InputBuffer};
use pendulum_controller::{Controller, ControllerOptions, OptionError};

/// Shooting intervals of the horizon.
pub const N: usize = 20;
/// Inputs of the single-input models.
pub const NU: usize = 1;
/// States.
pub const NX: usize = 4;
/// Dense variables of the condensed QP: the `N * NU` inputs only. Soft velocity bounds would
/// add one slack per bound row (two velocities at nodes `1..=N`: `NZ = 60`), which makes the QP
/// solver's storage 84 KB instead of 17 KB; the firmware uses hard velocity bounds instead.
pub const NZ: usize = N * NU;

/// The QP solver: full condensing and the dense dual active-set method.
pub type QpSolver = CondensingActiveSet<f32, NX, NU, N, NZ>;
/// The controller of one robot.
pub type Mpc = Controller<f32, Robot, QpSolver, NU, N>;
/// The OCP of the controller's options.
pub type Ocp = OcpDefinition<f32, NX, NU, N>;
/// A trajectory of the horizon.
pub type Horizon = Trajectory<f32, NX, NU, N>;
/// The OCP's QP.
pub type Qp = OcpQp<f32, NX, NU, N>;
/// A solution of the OCP's QP.
pub type QpSolution = OcpQpSolution<f32, NX, NU, N>;

/// `Controller::new_in_with`: the controller of `options` predicting with `model` and a QP
/// solver of `settings`, built in place in `slot`. Here and not in the firmware crate: built
/// for size, the construction kept the controller's parts as temporaries on the stack (34.7 KB
/// at `opt-level = "z"` against 14.1 KB), over the firmware's 32 KiB stack budget.
#[inline(never)]
pub fn build(
    slot: &mut MaybeUninit<Mpc>,
    options: ControllerOptions<f32, NU, N>,
    model: Robot,
    settings: QpSettings<f32>,
) -> Result<&mut Mpc, OptionError> {
    Mpc::new_in_with(slot, options, model, || QpSolver::new(settings))
}

/// `Controller::control`: the RTI feedback for measurement `x` at time `t` (on the first call
/// and after a jump the warm start), on `clock`; the joint torques.
#[inline(never)]
pub fn control(mpc: &mut Mpc, x: &[f32; NX], t: f32, clock: &BoardClock) -> [f32; 2] {
    mpc.control(x, t, clock)
}

/// `Controller::prepare`: the RTI preparation for the next call, on `clock`.
#[inline(never)]
pub fn prepare(mpc: &mut Mpc, clock: &BoardClock) {
    mpc.prepare(clock)
}

/// The model's RK4 step with its sensitivities, one interval of `dt` from `x` under `u`.
#[inline(never)]
pub fn sensitivity(
    model: &Robot,
    x: &[f32; NX],
    u: &[f32; NU],
    dt: f32,
) -> Sensitivity<f32, NX, NU> {
    model.discrete_sensitivity(x, u, dt)
}

/// `w` rolled out from `x0` under its inputs over `interval` (`Trajectory::roll_out`).
#[inline(never)]
pub fn roll_out(w: &mut Horizon, model: &Robot, x0: &[f32; NX], interval: &[f32; N]) {
    w.roll_out(model, x0, interval)
}

/// The OCP `def` linearised at `w` into `qp` (`nlp::linearize`, no Levenberg term): the cost,
/// `None` if not finite.
#[inline(never)]
pub fn linearize(model: &Robot, def: &Ocp, w: &Horizon, qp: &mut Qp) -> Option<f32> {
    mpc_runtime::nlp::linearize(model, def, w, 0.0, qp)
}

/// The QP solver's preparation of `qp` (condensing and factorisation).
#[inline(never)]
pub fn qp_prepare(solver: &mut QpSolver, qp: &Qp) -> Result<(), QpStatus> {
    solver.prepare(qp)
}

/// The QP solver's feedback: the prepared `qp` solved for the initial state `x0` into
/// `solution`.
#[inline(never)]
pub fn qp_feedback(
    solver: &mut QpSolver,
    qp: &Qp,
    x0: &[f32; NX],
    solution: &mut QpSolution,
) -> QpStatus {
    solver.feedback(qp, x0, solution)
}

/// The EKF's prediction over `dt` under `u` with `model` (`Ekf::predict`); whether it
/// succeeded.
#[inline(never)]
pub fn ekf_predict(
    ekf: &mut Ekf<f32>,
    model: &Robot,
    u: &[f32; NU],
    dt: f32,
    settings: &EkfSettings<f32>,
) -> bool {
    ekf.predict(model, u, dt, settings)
}

/// The EKF's update with the measured angles and speeds `z` (`Ekf::update`); whether it
/// succeeded.
#[inline(never)]
pub fn ekf_update(ekf: &mut Ekf<f32>, z: &[f32; NX], settings: &EkfSettings<f32>) -> bool {
    ekf.update(z, settings)
}

/// The delay compensation: `x`, measured at `from`, predicted to `to` under the inputs
/// `applied` holds (`InputBuffer::predict`).
#[inline(never)]
pub fn delay_predict(
    applied: &InputBuffer<f32, NU>,
    model: &Robot,
    x: &[f32; NX],
    from: f32,
    to: f32,
) -> [f32; NX] {
    applied.predict(model, x, from, to)
}
