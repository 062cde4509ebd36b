//! What several test files share: the pendulum controller with the tests' horizon and QP size.

use mpc_runtime::{OcpModel, Real};
use pendulum_controller::{Controller, ControllerOptions, QpBackend, NX};

/// Shooting intervals of the tests' controllers.
pub const N: usize = 20;
/// Dense-QP capacity: one input per node plus one slack per soft velocity-bound row.
pub const NZ: usize = N + 2 * N;

/// The one-input pendulum controller on the dense QP.
pub type Mpc<T, M> = Controller<T, M, QpBackend<T, 1, N, NZ>, 1, N>;

/// A controller with options `o` (which must be valid) on `model`, on the heap.
pub fn build<T: Real, M: OcpModel<T, NX, 1>>(
    o: ControllerOptions<T, 1, N>,
    model: M,
) -> Box<Mpc<T, M>> {
    Box::new(Mpc::with_options(o, model).expect("valid options"))
}
