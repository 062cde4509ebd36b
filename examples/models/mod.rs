//! The example models, shared by the `build.rs` of `examples` and of `tests`.

pub mod cartpole;
pub mod unicycle;

/// Emits every example model into `OUT_DIR` (a build script's `main`).
pub fn compile() {
    mpc_codegen::Builder::new()
        .module(cartpole::cartpole())
        .module(unicycle::unicycle())
        .compile_or_exit();
}
