//! The two ways to run: under QEMU (`qemu`, default) or on an STM32F405 (`hardware`).

#[cfg(all(feature = "qemu", feature = "hardware"))]
compile_error!("enable exactly one of the features `qemu` and `hardware`");

#[cfg(feature = "hardware")]
mod hardware;
#[cfg(feature = "hardware")]
pub use hardware::*;

#[cfg(feature = "qemu")]
mod qemu;
#[cfg(feature = "qemu")]
pub use qemu::*;
