//! Chooses the memory map for the feature (QEMU mps2-an386 or STM32F405), puts it where the
//! linker finds it as `memory.x`, and passes the linker scripts: cortex-m-rt's `link.x`, and
//! defmt's `defmt.x` for the hardware build.

use std::{env, fs, path::PathBuf};

fn main() {
    let qemu = env::var_os("CARGO_FEATURE_QEMU").is_some();
    let hardware = env::var_os("CARGO_FEATURE_HARDWARE").is_some();
    let memory = match (qemu, hardware) {
        (true, false) => "memory-qemu.x",
        (false, true) => "memory-stm32f405.x",
        _ => panic!(
            "enable exactly one of the features `qemu` (default) or `hardware` \
             (`--no-default-features --features hardware`)"
        ),
    };
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy(memory, out.join("memory.x")).expect("copy the memory map");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed={memory}");
    println!("cargo:rerun-if-changed=build.rs");
    // Keep sections unaligned to pages in the ELF (smaller file, exact addresses).
    println!("cargo:rustc-link-arg=--nmagic");
    println!("cargo:rustc-link-arg=-Tlink.x");
    if hardware {
        println!("cargo:rustc-link-arg=-Tdefmt.x");
    }
}
