//! The board's counter and the controller's clock on it, here on the real-time path (the
//! control call reads the clock a dozen times): QEMU's CMSDK timer under `-icount` (feature
//! `qemu`) or the STM32F405's DWT cycle counter (feature `hardware`). The firmware's `board`
//! module starts them and re-exports these.

use core::cell::Cell;

use mpc_runtime::nlp::Clock;

#[cfg(all(feature = "qemu", feature = "hardware"))]
compile_error!("enable exactly one of the features `qemu` and `hardware`");
#[cfg(not(any(feature = "qemu", feature = "hardware")))]
compile_error!("enable one of the features `qemu` (QEMU's timer) and `hardware` (the DWT)");

#[cfg(feature = "qemu")]
mod counter {
    use core::ptr::read_volatile;

    /// Base of CMSDK APB timer 0.
    pub const TIMER0: usize = 0x4000_0000;
    /// Its current value; counts down and reloads at zero.
    pub const VALUE: *mut u32 = (TIMER0 + 0x4) as *mut u32;
    /// Virtual nanoseconds per instruction under `-icount shift=6`.
    const NS_PER_INSTRUCTION: u64 = 1 << 6;
    /// Nanoseconds per tick of the 25 MHz timer.
    const NS_PER_TICK: u64 = 40;

    /// Counts per microsecond the controller's time budget assumes: QEMU's virtual time runs at
    /// 64 ns per instruction, far slower than a board, so the budget counts instructions as
    /// cycles of a 168 MHz core at one instruction per cycle and cuts where it would on the
    /// board.
    pub const COUNTS_PER_US: u64 = 168;

    /// Raw ticks since the timer was started (wraps after 2^32 ticks, 171 s of virtual time).
    #[inline(always)]
    pub fn ticks() -> u32 {
        // SAFETY: a read of the timer's value register.
        u32::MAX - unsafe { read_volatile(VALUE) }
    }

    /// Instructions in an interval of `ticks`.
    #[inline]
    pub fn to_count(ticks: u32) -> u32 {
        (u64::from(ticks) * NS_PER_TICK / NS_PER_INSTRUCTION) as u32
    }
}

#[cfg(feature = "hardware")]
mod counter {
    /// SYSCLK in Hz.
    pub const SYSCLK_HZ: u32 = 168_000_000;

    /// Counts per microsecond (the controller's time budget runs on the cycle counter).
    pub const COUNTS_PER_US: u64 = (SYSCLK_HZ / 1_000_000) as u64;

    /// Cycles since the counter was started (wraps after 2^32 cycles, 25.6 s).
    #[inline(always)]
    pub fn ticks() -> u32 {
        cortex_m::peripheral::DWT::cycle_count()
    }

    /// Cycles in an interval of `ticks` (the counter counts cycles already).
    #[inline]
    pub fn to_count(ticks: u32) -> u32 {
        ticks
    }
}

pub use counter::*;

/// The controller's clock for its time budget: the board's counter, in microseconds of the
/// board (see [`COUNTS_PER_US`]), extended to 64 bits.
pub struct BoardClock {
    last: Cell<u32>,
    /// Whole microseconds so far.
    us: Cell<u64>,
    /// Counts so far not yet a whole microsecond (below [`COUNTS_PER_US`]).
    rem: Cell<u32>,
}

/// [`COUNTS_PER_US`] as a 32-bit divisor: the clock divides in 32 bits (one `udiv`; a 64-bit
/// division is a library call of about 40 instructions on the Cortex-M4).
const COUNTS_PER_US_U32: u32 = {
    assert!(COUNTS_PER_US <= u32::MAX as u64);
    COUNTS_PER_US as u32
};

impl BoardClock {
    /// A clock starting now.
    pub fn new() -> Self {
        Self {
            last: Cell::new(ticks()),
            us: Cell::new(0),
            rem: Cell::new(0),
        }
    }
}

impl Default for BoardClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for BoardClock {
    fn micros(&self) -> u64 {
        let now = ticks();
        let delta = now.wrapping_sub(self.last.get());
        self.last.set(now);
        // The whole microseconds of all counts so far, `floor(total / COUNTS_PER_US)`, kept as
        // microseconds and a remainder.
        let counts = u64::from(self.rem.get()) + u64::from(to_count(delta));
        let (us, rem) = match u32::try_from(counts) {
            Ok(c) => (u64::from(c / COUNTS_PER_US_U32), c % COUNTS_PER_US_U32),
            // (Over 25 s of cycles since the last reading.)
            Err(_) => (counts / COUNTS_PER_US, (counts % COUNTS_PER_US) as u32),
        };
        self.rem.set(rem);
        let total = self.us.get() + us;
        self.us.set(total);
        total
    }
}
