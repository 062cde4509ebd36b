//! STM32F405 at 168 MHz: defmt over RTT for output (probe-rs prints it), the DWT cycle counter
//! for timing, and PA5 driven high while the controller runs (for a scope or logic analyser).
//!
//! Clock tree (RM0090): HSI 16 MHz -> PLL (M = 8, N = 168, P = 2, Q = 7) -> SYSCLK 168 MHz,
//! AHB 168 MHz, APB1 42 MHz, APB2 84 MHz, 48 MHz for USB; flash at 5 wait states with prefetch
//! and both caches on. The HSI needs no crystal, so any STM32F405 board works as it is.

use core::ptr::{read_volatile, write_volatile};

use defmt_rtt as _;
use panic_probe as _;

/// RCC registers.
const RCC: usize = 0x4002_3800;
const RCC_CR: *mut u32 = RCC as *mut u32;
const RCC_PLLCFGR: *mut u32 = (RCC + 0x04) as *mut u32;
const RCC_CFGR: *mut u32 = (RCC + 0x08) as *mut u32;
const RCC_AHB1ENR: *mut u32 = (RCC + 0x30) as *mut u32;
const RCC_APB1ENR: *mut u32 = (RCC + 0x40) as *mut u32;
/// Flash access control register.
const FLASH_ACR: *mut u32 = 0x4002_3C00 as *mut u32;
/// GPIOA registers.
const GPIOA: usize = 0x4002_0000;
const GPIOA_MODER: *mut u32 = GPIOA as *mut u32;
const GPIOA_BSRR: *mut u32 = (GPIOA + 0x18) as *mut u32;
/// PWR control register.
const PWR_CR: *mut u32 = 0x4000_7000 as *mut u32;

const CR_HSION: u32 = 1 << 0;
const CR_HSIRDY: u32 = 1 << 1;
const CR_PLLON: u32 = 1 << 24;
const CR_PLLRDY: u32 = 1 << 25;
/// PLL input divider: 16 MHz / 8 = 2 MHz.
const PLL_M: u32 = 8;
/// VCO multiplier: 2 MHz * 168 = 336 MHz.
const PLL_N: u32 = 168;
/// SYSCLK divider 2 (encoded 0): 168 MHz.
const PLL_P_DIV2: u32 = 0;
/// USB/SDIO divider: 336 / 7 = 48 MHz.
const PLL_Q: u32 = 7;
/// CFGR: SYSCLK from the PLL.
const CFGR_SW_PLL: u32 = 0b10;
const CFGR_SWS_MASK: u32 = 0b11 << 2;
const CFGR_SWS_PLL: u32 = 0b10 << 2;
/// CFGR: APB1 = AHB / 4 (42 MHz).
const CFGR_PPRE1_DIV4: u32 = 0b101 << 10;
/// CFGR: APB2 = AHB / 2 (84 MHz).
const CFGR_PPRE2_DIV2: u32 = 0b100 << 13;
/// Flash wait states for 168 MHz at 2.7-3.6 V.
const FLASH_LATENCY_5WS: u32 = 5;
const FLASH_PRFTEN: u32 = 1 << 8;
const FLASH_ICEN: u32 = 1 << 9;
const FLASH_DCEN: u32 = 1 << 10;
const APB1ENR_PWREN: u32 = 1 << 28;
/// PWR_CR voltage scale 1 (needed above 144 MHz).
const PWR_CR_VOS: u32 = 1 << 14;
const AHB1ENR_GPIOAEN: u32 = 1 << 0;
/// The debug pin: PA5.
const DEBUG_PIN: u32 = 5;

pub use firmware_realtime::clock::{ticks, to_count, COUNTS_PER_US};

/// What the counter counts, after [`to_count`].
pub const COUNT_UNIT: &str = "cycles";

/// Sets the clock to 168 MHz, configures PA5 as an output and starts the DWT cycle counter.
pub fn init() {
    // SAFETY: the RCC, FLASH, PWR and GPIOA registers at their RM0090 addresses, programmed once
    // at start-up before anything else runs.
    unsafe {
        write_volatile(RCC_CR, read_volatile(RCC_CR) | CR_HSION);
        while read_volatile(RCC_CR) & CR_HSIRDY == 0 {}
        write_volatile(RCC_APB1ENR, read_volatile(RCC_APB1ENR) | APB1ENR_PWREN);
        write_volatile(PWR_CR, read_volatile(PWR_CR) | PWR_CR_VOS);
        write_volatile(
            FLASH_ACR,
            FLASH_LATENCY_5WS | FLASH_PRFTEN | FLASH_ICEN | FLASH_DCEN,
        );
        // PLLSRC = HSI (bit 22 clear).
        write_volatile(
            RCC_PLLCFGR,
            PLL_M | (PLL_N << 6) | (PLL_P_DIV2 << 16) | (PLL_Q << 24),
        );
        write_volatile(RCC_CR, read_volatile(RCC_CR) | CR_PLLON);
        while read_volatile(RCC_CR) & CR_PLLRDY == 0 {}
        write_volatile(RCC_CFGR, CFGR_PPRE1_DIV4 | CFGR_PPRE2_DIV2 | CFGR_SW_PLL);
        while read_volatile(RCC_CFGR) & CFGR_SWS_MASK != CFGR_SWS_PLL {}

        write_volatile(RCC_AHB1ENR, read_volatile(RCC_AHB1ENR) | AHB1ENR_GPIOAEN);
        let moder = read_volatile(GPIOA_MODER) & !(0b11 << (2 * DEBUG_PIN));
        write_volatile(GPIOA_MODER, moder | (0b01 << (2 * DEBUG_PIN)));
    }
    let mut cp = cortex_m::Peripherals::take().expect("core peripherals are taken once");
    cp.DCB.enable_trace();
    cp.DWT.enable_cycle_counter();
}

/// Drives the debug pin: high while the controller computes.
#[inline(always)]
pub fn debug_pin(high: bool) {
    let bit = if high {
        1 << DEBUG_PIN
    } else {
        1 << (DEBUG_PIN + 16)
    };
    // SAFETY: BSRR writes are atomic set/reset of single pins.
    unsafe { write_volatile(GPIOA_BSRR, bit) };
}

/// Ends the program: a breakpoint on success (probe-rs exits 0), a panic otherwise (probe-rs
/// prints it and exits non-zero).
pub fn exit(success: bool) -> ! {
    if !success {
        defmt::panic!("firmware checks failed");
    }
    loop {
        cortex_m::asm::bkpt();
    }
}

/// Prints a line through defmt (`{}` placeholders only, shared with semihosting).
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => { defmt::println!($($arg)*) };
}
