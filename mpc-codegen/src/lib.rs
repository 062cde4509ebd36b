//! Build-time compiler from an optimal control problem's model to specialised, allocation-free
//! Rust for the `no_std` solvers of `mpc-runtime`.
//!
//! # Your own model
//!
//! A cart-pole (`x = (p, theta, v, omega)`, `theta = 0` upright, force `u` on the cart), in the
//! `build.rs` of a crate that depends on `mpc-runtime` and has `mpc-codegen` as a
//! build-dependency:
//!
//! ```no_run
//! use mpc_codegen::{Builder, Ocp};
//!
//! fn main() {
//!     let ocp = Ocp::new("cartpole");
//!     let [_p, theta, v, omega] = ocp.states(["p", "theta", "v", "omega"]);
//!     let [force] = ocp.inputs(["force"]);
//!     let [m_cart, m_pole, l, g] = ocp.params(["m_cart", "m_pole", "l", "g"]);
//!     let (s, c) = (theta.sin(), theta.cos());
//!     let den = m_cart + m_pole * s * s;
//!     let acc = (force + m_pole * s * (l * omega * omega - g * c)) / den;
//!     let alpha = (g * s - c * acc) / l;
//!     ocp.dynamics([v, omega, acc, alpha]);
//!     // The stage and terminal costs default to the term `linear`,
//!     // `1/2 sum w_i (x_i - x_ref_i)^2`; others are named, `ocp.state_cost("energy", ..)`,
//!     // and selected at run time by `cartpole::cost_term::ENERGY`.
//!     // A definition error (e.g. a non-finite constant) fails the build with its message.
//!     Builder::new()
//!         .module(ocp.build().rk4_substeps(2))
//!         .compile_or_exit();
//! }
//! ```
//!
//! and in `src/lib.rs`:
//!
//! ```ignore
//! pub mod cartpole {
//!     mpc_runtime::include_model!("cartpole");
//! }
//! ```
//!
//! `cartpole::Model::new(p)` is an `mpc_runtime::OcpModel`: hand it to `SqpSolver` (SQP or
//! SQP-RTI) or `DdpSolver`. Path constraints `ocp.constraint(name, doc, [h..])` are emitted
//! with their Jacobians and stacked in `OcpModel::path_constraint` (`NH` rows), which SQP and
//! SQP-RTI enforce for an `OcpDefinition` with `NC = NH` (the unicycle's obstacle,
//! `--example unicycle`). The whole example, closed loop and plot, is
//! `cargo run --release --example cartpole`; the README's "Your own model" walks through it.
//! What a module holds is listed in [`ocp`].
//!
//! # Inside
//!
//! Expressions live on a hash-consed symbolic graph ([`expr`], wrapped by [`Ex`] with operator
//! overloading), are differentiated symbolically ([`diff`]), discretised with RK4
//! ([`integrator`]), turned into Gauss-Newton cost terms ([`cost`]) and emitted as
//! straight-line Rust over fixed-size arrays, generic over `T: mpc_runtime::Real` ([`emit`]): a
//! value used more than once gets a `let`, a sine and a cosine of one argument become one
//! `sin_cos` call. Parameters, the interval length, weights and references are runtime
//! arguments (a module may fold parameters known at build time: [`OcpModule::fold_param`]).
//! Lower level: build an [`expr::Graph`], describe functions with [`emit::Function`]
//! and pass a [`FunctionModule`] to [`Builder::module`].
//!
//! Files are written to `OUT_DIR` only (or to [`Builder::out_dir`]). Each module file starts with
//! the [`emit::HEADER`] "do not edit" line.
#![deny(missing_docs)]

pub mod cost;
pub mod diff;
pub mod emit;
pub mod expr;
pub mod integrator;
pub mod ocp;

use std::path::{Path, PathBuf};

pub use diff::DiffMode;
pub use emit::EmittedModule;
pub use emit::{CodegenError, FunctionModule, OpCount};
pub use ocp::{Ex, Ocp, OcpModule, SensitivityForm};

/// One module for [`Builder::module`]: an optimal control problem's model or a set of
/// user-defined functions.
#[derive(Clone, Debug)]
pub enum ModuleSpec {
    /// A model defined with [`Ocp`].
    Ocp(Box<OcpModule>),
    /// User-defined functions.
    Functions(FunctionModule),
}

impl ModuleSpec {
    fn name(&self) -> &str {
        match self {
            ModuleSpec::Ocp(m) => m.name(),
            ModuleSpec::Functions(m) => m.name(),
        }
    }
    fn emit(&self) -> Result<EmittedModule, CodegenError> {
        match self {
            ModuleSpec::Ocp(m) => m.emit(),
            ModuleSpec::Functions(m) => m.emit(),
        }
    }
}

impl From<OcpModule> for ModuleSpec {
    fn from(m: OcpModule) -> Self {
        ModuleSpec::Ocp(Box::new(m))
    }
}

impl From<Ocp> for ModuleSpec {
    fn from(ocp: Ocp) -> Self {
        ModuleSpec::Ocp(Box::new(ocp.build()))
    }
}

impl From<FunctionModule> for ModuleSpec {
    fn from(m: FunctionModule) -> Self {
        ModuleSpec::Functions(m)
    }
}

/// Generates a set of modules into `OUT_DIR`, in the manner of `prost-build`.
#[derive(Clone, Debug, Default)]
pub struct Builder {
    modules: Vec<ModuleSpec>,
    out_dir: Option<PathBuf>,
}

impl Builder {
    /// An empty builder.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a module; it is written to `<out_dir>/<name>.rs`.
    pub fn module(mut self, module: impl Into<ModuleSpec>) -> Self {
        self.modules.push(module.into());
        self
    }

    /// Writes to `dir` instead of the `OUT_DIR` environment variable.
    pub fn out_dir(mut self, dir: impl AsRef<Path>) -> Self {
        self.out_dir = Some(dir.as_ref().to_path_buf());
        self
    }

    /// Emits every module and writes each to `<out_dir>/<name>.rs`. Returns the emitted modules.
    pub fn compile(&self) -> Result<Vec<EmittedModule>, CodegenError> {
        let dir = match &self.out_dir {
            Some(d) => d.clone(),
            None => std::env::var_os("OUT_DIR")
                .map(PathBuf::from)
                .ok_or_else(|| {
                    CodegenError::Config(
                        "OUT_DIR is not set (call from build.rs or set out_dir)".into(),
                    )
                })?,
        };
        let mut names: Vec<&str> = self.modules.iter().map(|m| m.name()).collect();
        names.sort_unstable();
        if names.windows(2).any(|w| w[0] == w[1]) {
            return Err(CodegenError::Config(
                "two modules have the same name".into(),
            ));
        }
        let emitted = self
            .modules
            .iter()
            .map(|m| m.emit())
            .collect::<Result<Vec<_>, _>>()?;
        for e in &emitted {
            write_if_changed(&dir.join(format!("{}.rs", e.name)), &e.source)?;
        }
        Ok(emitted)
    }

    /// [`Builder::compile`] for `build.rs`: a definition or write error fails the build with
    /// its message on stderr (exit status 1).
    pub fn compile_or_exit(&self) {
        if let Err(e) = self.compile() {
            eprintln!("mpc-codegen failed: {e}");
            std::process::exit(1);
        }
    }
}

/// Writes `text` unless the file already holds it (keeps mtimes stable for incremental builds).
fn write_if_changed(path: &Path, text: &str) -> Result<(), CodegenError> {
    if std::fs::read_to_string(path).is_ok_and(|old| old == text) {
        return Ok(());
    }
    std::fs::write(path, text)?;
    Ok(())
}
