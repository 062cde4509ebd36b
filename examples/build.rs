//! Emits the example models (`models/`) into `OUT_DIR` with `mpc-codegen`'s public API.

#[path = "models/cartpole.rs"]
mod cartpole;
#[path = "models/unicycle.rs"]
mod unicycle;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=models");
    let result = mpc_codegen::Builder::new()
        .module(cartpole::cartpole())
        .module(unicycle::unicycle())
        .compile();
    if let Err(e) = result {
        eprintln!("mpc-codegen failed: {e}");
        std::process::exit(1);
    }
}
