//! What code emitted by `mpc-codegen` refers to besides the [`OcpModel`](crate::OcpModel)
//! interface: the operation counts of its functions and the macro that includes a module.

/// Operation counts of one emitted function (each module has a `<FUNCTION>_OPS` constant per
/// function and an `OP_COUNTS` table).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OpCount {
    /// Additions and subtractions.
    pub adds: usize,
    /// Multiplications (including squares).
    pub muls: usize,
    /// Divisions.
    pub divs: usize,
    /// Negations.
    pub negs: usize,
    /// Calls of sin, cos, sin_cos (one call per pair), atan and tanh.
    pub trig: usize,
    /// Square roots.
    pub sqrt: usize,
    /// Integer powers other than squares.
    pub powi: usize,
}

impl OpCount {
    /// All floating-point operations and calls together.
    pub const fn total(&self) -> usize {
        self.adds + self.muls + self.divs + self.negs + self.trig + self.sqrt + self.powi
    }
}

/// Includes the module `name` that `mpc_codegen::Builder` wrote to `OUT_DIR` from `build.rs`,
/// in the manner of `prost::include_proto!`:
///
/// ```ignore
/// pub mod cartpole {
///     mpc_runtime::include_model!("cartpole");
/// }
/// ```
#[macro_export]
macro_rules! include_model {
    ($name:literal) => {
        include!(concat!(env!("OUT_DIR"), "/", $name, ".rs"));
    };
}
