//! Emits the example models (`models/`) into `OUT_DIR` with `mpc-codegen`'s public API.

#[path = "models/mod.rs"]
mod models;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=models");
    models::compile();
}
