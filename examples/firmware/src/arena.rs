//! Static storage for the large, long-lived objects (the controller and the timing samples), so
//! that they count as static RAM (`.bss`/`.uninit`) and not as stack, without an allocator.

use core::cell::UnsafeCell;
use core::mem::{align_of, size_of, MaybeUninit};
use core::sync::atomic::{AtomicBool, Ordering};

/// Alignment of the arena (the largest any object here needs).
const ALIGN: usize = 8;

/// A block of uninitialised static memory, used by one object at a time.
#[repr(C, align(8))]
pub struct Arena<const BYTES: usize> {
    bytes: UnsafeCell<MaybeUninit<[u8; BYTES]>>,
    in_use: AtomicBool,
}

// SAFETY: access is serialised by `in_use`; the firmware is single-threaded anyway.
unsafe impl<const BYTES: usize> Sync for Arena<BYTES> {}

impl<const BYTES: usize> Arena<BYTES> {
    /// An empty arena.
    pub const fn new() -> Self {
        Self {
            bytes: UnsafeCell::new(MaybeUninit::uninit()),
            in_use: AtomicBool::new(false),
        }
    }

    /// Lets `init` write a value into the arena (it must initialise the slot), runs `f` on it,
    /// drops it and frees the arena. Panics if the arena is already in use (a nested call).
    /// Writing through the slot keeps a large value's temporary out of the caller's frame.
    pub fn with<T, R>(
        &self,
        init: impl FnOnce(&mut MaybeUninit<T>),
        f: impl FnOnce(&mut T) -> R,
    ) -> R {
        const {
            assert!(size_of::<T>() <= BYTES, "object larger than the arena");
            assert!(
                align_of::<T>() <= ALIGN,
                "object more aligned than the arena"
            );
        }
        assert!(
            !self.in_use.swap(true, Ordering::Acquire),
            "arena already in use"
        );
        let slot = self.bytes.get().cast::<MaybeUninit<T>>();
        // SAFETY: the slot is aligned and large enough (checked above), and no other reference
        // into the arena exists (the `in_use` flag); `init` initialises it (its contract), and
        // the object is dropped before the flag is cleared.
        let r = unsafe {
            init(&mut *slot);
            let p = slot.cast::<T>();
            let r = f(&mut *p);
            p.drop_in_place();
            r
        };
        self.in_use.store(false, Ordering::Release);
        r
    }
}

/// A static value built at compile time (so it lives in `.bss`/`.data`, never on the stack),
/// lent out to one user at a time.
pub struct Slot<T> {
    value: UnsafeCell<T>,
    in_use: AtomicBool,
}

// SAFETY: access is serialised by `in_use`.
unsafe impl<T> Sync for Slot<T> {}

impl<T> Slot<T> {
    /// A slot holding `value`.
    pub const fn new(value: T) -> Self {
        Self {
            value: UnsafeCell::new(value),
            in_use: AtomicBool::new(false),
        }
    }

    /// Runs `f` on the value. Panics if the slot is already lent out (a nested call).
    pub fn with<R>(&self, f: impl FnOnce(&mut T) -> R) -> R {
        assert!(
            !self.in_use.swap(true, Ordering::Acquire),
            "slot already in use"
        );
        // SAFETY: the only reference to the value while `in_use` is set.
        let r = f(unsafe { &mut *self.value.get() });
        self.in_use.store(false, Ordering::Release);
        r
    }
}
