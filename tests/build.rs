//! Compiles the example models (`examples/models/`) once more in this crate, through
//! `mpc-codegen`'s public API, so that the tests check that a generated module compiles in a
//! crate of its user, not only that its text looks right.

#[path = "../examples/models/cartpole.rs"]
mod cartpole;
#[path = "../examples/models/unicycle.rs"]
mod unicycle;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=../examples/models");
    let result = mpc_codegen::Builder::new()
        .module(cartpole::cartpole())
        .module(unicycle::unicycle())
        .compile();
    if let Err(e) = result {
        eprintln!("mpc-codegen failed: {e}");
        std::process::exit(1);
    }
}
