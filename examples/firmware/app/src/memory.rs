//! Memory figures from the linker symbols of cortex-m-rt's `link.x`: image sizes and the stack
//! high-water mark (the stack is painted with `STACK_PAINT_VALUE` at reset by the `paint-stack`
//! feature; the first word from the bottom that is not paint is the deepest point reached).

use core::ptr::{addr_of, read_volatile, write_volatile};

use cortex_m_rt::STACK_PAINT_VALUE;

extern "C" {
    static __stext: u32;
    static __etext: u32;
    static __srodata: u32;
    static __erodata: u32;
    static __sdata: u32;
    static __edata: u32;
    static __sbss: u32;
    static __ebss: u32;
    static __euninit: u32;
    static _stack_start: u32;
    static _stack_end: u32;
}

/// Sizes of the image, in bytes, as `size` reports them.
pub struct ImageSizes {
    /// Code and read-only data (flash, without the vector table).
    pub text: usize,
    /// Initialised statics (flash and RAM).
    pub data: usize,
    /// Zeroed and uninitialised statics (RAM).
    pub bss: usize,
    /// Stack region: from its lowest address to its start (top).
    pub stack_region: usize,
}

fn addr(p: *const u32) -> usize {
    p as usize
}

/// The image sizes of this firmware.
pub fn image_sizes() -> ImageSizes {
    ImageSizes {
        text: addr(addr_of!(__etext)) - addr(addr_of!(__stext))
            + (addr(addr_of!(__erodata)) - addr(addr_of!(__srodata))),
        data: addr(addr_of!(__edata)) - addr(addr_of!(__sdata)),
        bss: addr(addr_of!(__euninit)) - addr(addr_of!(__sbss)),
        stack_region: stack_top() - stack_bottom(),
    }
}

fn stack_bottom() -> usize {
    addr(addr_of!(_stack_end))
}

fn stack_top() -> usize {
    addr(addr_of!(_stack_start))
}

/// Bytes of stack used at most since reset or the last [`repaint_stack`].
pub fn stack_high_water() -> usize {
    let top = stack_top();
    let mut p = stack_bottom();
    // SAFETY: reads of the stack region's words, all inside RAM; the words below the current
    // stack pointer are not in use.
    while p < top && unsafe { read_volatile(p as *const u32) } == STACK_PAINT_VALUE {
        p += 4;
    }
    top - p
}

/// Paints the unused stack again (from the bottom to below the current stack pointer), so that a
/// later [`stack_high_water`] measures only what runs after this call.
#[inline(never)]
pub fn repaint_stack() {
    /// Words kept free below the stack pointer for this function's own calls.
    const MARGIN: usize = 64;
    let sp = cortex_m::register::msp::read() as usize;
    let end = sp.saturating_sub(MARGIN) & !3;
    let mut p = stack_bottom();
    while p < end {
        // SAFETY: words of the stack region below the live stack (not in use).
        unsafe { write_volatile(p as *mut u32, STACK_PAINT_VALUE) };
        p += 4;
    }
}
