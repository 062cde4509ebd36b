//! QEMU `mps2-an386` (Cortex-M4F): semihosting for output and the exit status, and the CMSDK
//! APB timer 0 for deterministic instruction counts.
//!
//! Under `-icount shift=6,align=off,sleep=off` QEMU advances virtual time by 2^6 ns = 64 ns per
//! executed instruction, and the timer counts that virtual time at the board's 25 MHz (40 ns per
//! tick), so instructions = ticks * 40 / 64 = ticks * 5 / 8. The count is of instructions, not
//! cycles: QEMU models no pipeline, wait states, caches or FPU latencies.

use core::ptr::write_volatile;

use panic_semihosting as _;

pub use firmware_realtime::clock::{ticks, to_count, COUNTS_PER_US};
use firmware_realtime::clock::{TIMER0, VALUE};

/// Control register (bit 0: enable).
const CTRL: *mut u32 = TIMER0 as *mut u32;
/// Reload value.
const RELOAD: *mut u32 = (TIMER0 + 0x8) as *mut u32;
/// CTRL bit that starts the timer.
const CTRL_ENABLE: u32 = 1;

/// What the counter counts, after [`to_count`].
pub const COUNT_UNIT: &str = "instructions";

/// Starts the free-running timer from its maximum.
pub fn init() {
    // SAFETY: the CMSDK timer's registers at their documented addresses; nothing else uses them.
    unsafe {
        write_volatile(CTRL, 0);
        write_volatile(RELOAD, u32::MAX);
        write_volatile(VALUE, u32::MAX);
        write_volatile(CTRL, CTRL_ENABLE);
    }
}

/// Ends the program: QEMU exits with status 0 on success, 1 otherwise.
pub fn exit(success: bool) -> ! {
    use cortex_m_semihosting::debug;
    debug::exit(if success {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    #[allow(clippy::empty_loop)]
    loop {}
}

/// Prints a line through semihosting (`{}` placeholders only, shared with defmt).
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => { cortex_m_semihosting::hprintln!($($arg)*) };
}

/// No pin on QEMU.
#[inline(always)]
pub fn debug_pin(_high: bool) {}

/// Bytes of the HardFault handler's own stack: enough for a semihosting report.
const FAULT_STACK_BYTES: usize = 2048;

/// The HardFault handler's stack (8-byte aligned, as the AAPCS wants at a call). A static:
/// flip-link puts the statics above the main stack, so an overflow never reaches it.
#[repr(C, align(8))]
struct FaultStack([u8; FAULT_STACK_BYTES]);

/// Only the HardFault handler uses it, through its top address.
static mut FAULT_STACK: FaultStack = FaultStack([0; FAULT_STACK_BYTES]);

extern "C" {
    /// The lowest address of the main stack (cortex-m-rt's `link.x`; flip-link puts it at the
    /// start of RAM, so that an overflow faults).
    static _stack_end: u32;
}

// A fault (for example a stack overflow, which flip-link turns into one) ends the run with a
// failure status and a report instead of hanging. The hardware has stacked the exception frame
// on the faulting stack, which after an overflow is below RAM: the handler must not touch that
// stack. It takes the faulting stack pointer (MSP or PSP, per EXC_RETURN in lr) into r0, moves
// MSP to its own stack, and only then enters Rust.
core::arch::global_asm!(
    ".section .HardFault.user, \"ax\"",
    ".global HardFault",
    ".type HardFault,%function",
    ".thumb_func",
    "HardFault:",
    "    mov r0, lr",
    "    movs r1, #4",
    "    tst r0, r1",
    "    bne 0f",
    "    mrs r0, MSP",
    "    b 1f",
    "0:  mrs r0, PSP",
    "1:  ldr r1, ={stack}",
    "    add.w r1, r1, #{size}",
    "    msr MSP, r1",
    "    b {report}",
    ".size HardFault, . - HardFault",
    stack = sym FAULT_STACK,
    size = const FAULT_STACK_BYTES,
    report = sym hard_fault_report,
);

/// The report of the HardFault handler, on its own stack. `sp` is the stack pointer the fault
/// left: below the end of the stack, no frame could be stacked there (an overflow).
unsafe extern "C" fn hard_fault_report(sp: usize) -> ! {
    let end = core::ptr::addr_of!(_stack_end) as usize;
    if sp < end {
        cortex_m_semihosting::hprintln!(
            "HardFault: stack overflow (stack pointer {:#010x} below the end of the stack {:#010x})",
            sp,
            end
        );
    } else {
        // SAFETY: the frame was stacked at `sp`, inside the stack.
        let frame = unsafe { &*(sp as *const cortex_m_rt::ExceptionFrame) };
        cortex_m_semihosting::hprintln!("HardFault at pc {:#010x}", frame.pc());
    }
    exit(false)
}

/// With the `stack-overflow` feature: recurses until the stack overflows, to show that the
/// fault is reported (it never returns).
#[cfg(feature = "stack-overflow")]
pub fn overflow_the_stack() {
    /// Bytes each level of the recursion keeps on the stack.
    const FRAME: usize = 256;
    #[inline(never)]
    #[allow(unconditional_recursion)]
    fn deeper(depth: u32) -> u32 {
        let pad = core::hint::black_box([depth as u8; FRAME]);
        deeper(depth + 1).wrapping_add(u32::from(pad[0]))
    }
    cortex_m_semihosting::hprintln!("stack-overflow: recursing until the stack overflows");
    deeper(0);
}
