//! A global allocator that counts allocations, for the tests that prove a code path never
//! touches the heap. A test binary installs it with
//!
//! ```
//! #[global_allocator]
//! static ALLOCATOR: test_support::CountingAllocator = test_support::CountingAllocator;
//!
//! fn main() {
//!     let n = test_support::counting_allocator::allocations_in(|| vec![1u8; 16]);
//!     assert_eq!(n, 1);
//! }
//! ```
//!
//! Each thread has its own count: the tests of one binary run in parallel threads, and another
//! test's allocations must not be counted against the path under test. Counting in a binary
//! that did not install it panics rather than report a reassuring zero.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};

/// The counting allocator (the system allocator underneath).
pub struct CountingAllocator;

thread_local! {
    // `const` and without a destructor: reading it never allocates, even from here.
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

/// Set by the first allocation through [`CountingAllocator`].
static INSTALLED: AtomicBool = AtomicBool::new(false);

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        INSTALLED.store(true, Ordering::Relaxed);
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations so far on this thread.
///
/// # Panics
/// When the test binary did not install [`CountingAllocator`] as its global allocator.
pub fn allocations() -> usize {
    assert!(
        INSTALLED.load(Ordering::Relaxed),
        "install test_support::CountingAllocator as the #[global_allocator] of this test binary"
    );
    COUNT.with(|c| c.get())
}

/// What `f` returns, and the allocations it made on this thread.
pub fn counted<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = allocations();
    let r = f();
    (r, allocations() - before)
}

/// Allocations `f` makes on this thread (its result kept from the optimiser).
pub fn allocations_in<R>(f: impl FnOnce() -> R) -> usize {
    let (r, n) = counted(f);
    std::hint::black_box(r);
    n
}
