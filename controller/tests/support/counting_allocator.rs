//! A global allocator that counts allocations, for the tests that prove a code path never
//! touches the heap. Each test binary that includes this module gets its own counter, and
//! each thread its own count: tests of one binary run in parallel threads, and another
//! test's allocations must not be counted against the path under test.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;
thread_local! {
    // `const` and without a destructor: reading it never allocates, even from here.
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations so far on this thread.
pub fn allocations() -> usize {
    COUNT.with(|c| c.get())
}

/// What `f` returns, and the allocations it made on this thread.
#[allow(dead_code)] // not every test binary that includes this module needs it
pub fn counted<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = allocations();
    let r = f();
    (r, allocations() - before)
}

/// Allocations `f` makes on this thread (its result kept from the optimiser).
#[allow(dead_code)] // not every test binary that includes this module needs it
pub fn allocations_in<R>(f: impl FnOnce() -> R) -> usize {
    let (r, n) = counted(f);
    std::hint::black_box(r);
    n
}
