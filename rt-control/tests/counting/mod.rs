//! A global allocator that counts the allocations this thread makes while
//! counting is on, for the tests that prove a piece of the 1 kHz cycle
//! never allocates. Each test crate installs it:
//! `#[global_allocator] static GLOBAL: counting::Counting = counting::Counting;`

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

pub struct Counting;

static COUNTED: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // const-initialised and without a destructor: safe to read inside the
    // allocator, it never allocates itself.
    static ON: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if ON.with(Cell::get) {
        COUNTED.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` with counting on.
pub fn counted<R>(f: impl FnOnce() -> R) -> R {
    ON.with(|c| c.set(true));
    let r = f();
    ON.with(|c| c.set(false));
    r
}

/// Allocations counted so far, in every `counted` window of the process.
pub fn allocations() -> usize {
    COUNTED.load(Ordering::Relaxed)
}
