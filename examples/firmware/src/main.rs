//! The swing-up NMPC on a Cortex-M4F: the entry point of the program of the crate
//! `firmware-app` (examples/firmware/app).
//!
//! A crate of its own so that under fat LTO, whose optimisation after the link runs at the
//! final crate's opt-level, that pass runs at `opt-level = 3` for the real-time path
//! (`firmware-realtime`) while the `board` profile builds the rest (`firmware-app`: start-up,
//! building the controller, the options' checks, the reports) for size: its functions keep
//! LLVM's `optsize` attribute through the link (examples/firmware/README.md, "Flash and RAM").
#![no_std]
#![no_main]

#[cortex_m_rt::entry]
fn main() -> ! {
    firmware_app::main()
}
