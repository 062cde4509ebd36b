//! Build-time generator of specialized, allocation-free Rust for NMPC models.
//!
//! The model (here the RealAIGym double pendulum, [`pendulum`]) is built on a hash-consed
//! symbolic expression graph ([`expr`]), differentiated symbolically ([`diff`]), discretised with
//! RK4 ([`integrator`]), turned into Gauss-Newton cost terms ([`cost`]) and emitted as
//! straight-line Rust over fixed-size arrays, generic over `T: mpc_runtime::Real` ([`emit`]).
//! Model parameters, the interval length, weights and references are runtime arguments (a module
//! may fold parameters known at build time: [`PendulumModule::fold_param`]).
//!
//! # Use from `build.rs`
//!
//! ```no_run
//! // build.rs of a crate that depends on `mpc-runtime` and has `mpc-codegen` as a
//! // build-dependency.
//! use mpc_codegen::{Actuation, Builder, PendulumModule};
//!
//! fn main() {
//!     if let Err(e) = Builder::new()
//!         .module(PendulumModule::new("acrobot", Actuation::Acrobot).rk4_substeps(1))
//!         .module(PendulumModule::new("pendubot", Actuation::Pendubot))
//!         .compile()
//!     {
//!         // A generation error (e.g. a non-finite constant) fails the build with its message.
//!         eprintln!("mpc-codegen: {e}");
//!         std::process::exit(1);
//!     }
//! }
//! ```
//!
//! and in `src/lib.rs`:
//!
//! ```ignore
//! include!(concat!(env!("OUT_DIR"), "/op_count.rs"));
//! pub mod acrobot {
//!     include!(concat!(env!("OUT_DIR"), "/acrobot.rs"));
//! }
//! ```
//!
//! Other models: build a [`expr::Graph`], differentiate it with [`diff::jacobian`], describe each
//! function with [`emit::Function`] and pass a [`FunctionModule`] to [`Builder::module`].
//!
//! Files are written to `OUT_DIR` only (or to [`Builder::out_dir`]). Each module file starts with
//! the [`emit::HEADER`] "do not edit" line.
#![deny(missing_docs)]

pub mod cost;
pub mod diff;
pub mod emit;
pub mod expr;
pub mod integrator;
pub mod pendulum;

use std::path::{Path, PathBuf};

pub use diff::DiffMode;
pub use emit::EmittedModule;
pub use emit::{CodegenError, FunctionModule, OpCount};
pub use pendulum::{Actuation, AngleSum, Param, PendulumModule};

/// One module for [`Builder::module`]: the double pendulum or a set of user-defined functions.
#[derive(Clone, Debug)]
pub enum ModuleSpec {
    /// A double-pendulum module.
    Pendulum(PendulumModule),
    /// User-defined functions.
    Functions(FunctionModule),
}

impl ModuleSpec {
    fn name(&self) -> &str {
        match self {
            ModuleSpec::Pendulum(m) => m.name(),
            ModuleSpec::Functions(m) => m.name(),
        }
    }
    fn emit(&self) -> Result<EmittedModule, CodegenError> {
        match self {
            ModuleSpec::Pendulum(m) => m.emit(),
            ModuleSpec::Functions(m) => m.emit(),
        }
    }
}

impl From<PendulumModule> for ModuleSpec {
    fn from(m: PendulumModule) -> Self {
        ModuleSpec::Pendulum(m)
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

    /// Emits every module (and `op_count.rs`, the `OpCount` struct they refer to as
    /// `crate::OpCount`) and writes them. Returns the emitted modules.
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
        write_if_changed(&dir.join("op_count.rs"), &pendulum::op_count_struct()?)?;
        for e in &emitted {
            write_if_changed(&dir.join(format!("{}.rs", e.name)), &e.source)?;
        }
        Ok(emitted)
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
