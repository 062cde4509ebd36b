//! The swing-up NMPC on a Cortex-M4F (see the README's firmware section).
#![no_std]
#![no_main]

mod board;
mod memory;

use core::arch::asm;

/// Runs `n` iterations of a two-instruction loop (`subs`, `bne`).
#[inline(never)]
fn known_loop(n: u32) {
    // SAFETY: register-only arithmetic and a local branch.
    unsafe {
        asm!("1:", "subs {0}, {0}, #1", "bne 1b", inout(reg) n => _, options(nomem, nostack));
    }
}

/// Counts a loop of known length twice and returns (instructions executed, counted).
fn calibrate() -> (u32, u32) {
    const SHORT: u32 = 100_000;
    const LONG: u32 = 1_100_000;
    let t0 = board::ticks();
    known_loop(SHORT);
    let t1 = board::ticks();
    known_loop(LONG);
    let t2 = board::ticks();
    // The difference cancels the call overhead: 2 instructions per extra iteration.
    let executed = 2 * (LONG - SHORT);
    let counted = board::to_count((t2 - t1) - (t1 - t0));
    (executed, counted)
}

#[cortex_m_rt::entry]
fn main() -> ! {
    board::init();
    let (executed, counted) = calibrate();
    out!("calibration: {} loop instructions counted as {} {}", executed, counted, board::COUNT_UNIT);
    let sizes = memory::image_sizes();
    out!("text {} B, data {} B, bss {} B, stack region {} B", sizes.text, sizes.data, sizes.bss, sizes.stack_region);
    out!("stack high-water mark {} B", memory::stack_high_water());
    board::exit(true)
}
