//! Compiles the example models (`examples/models/`) once more in this crate, through
//! `mpc-codegen`'s public API, so that the tests check that a generated module compiles in a
//! crate of its user, not only that its text looks right.

#[path = "../examples/models/mod.rs"]
mod models;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=../examples/models");
    models::compile();
}
