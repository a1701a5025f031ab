//! The proxy's step does not allocate: a counting global allocator (this test binary only)
//! counts the allocations made by the test thread while it runs steps against the emulator
//! over a pseudo-terminal. The emulator runs in another thread and may allocate freely.

mod common;

use actuator_proxy::faults::FaultCommand;
use common::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counted() {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        counted();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        counted();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        counted();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, ALLOCATIONS.load(Ordering::SeqCst) - before)
}

#[test]
fn proxy_step_does_not_allocate() {
    let emu = spawn(&emu_config(1_000_000));
    let mut proxy = connect(&emu, &proxy_config(1_000_000));
    let mut lengths = [0.0f64; 12];
    let rates = [
        0.0003f64, -0.0003, 0.0002, -0.0002, 0.0001, 0.0, 0.0003, -0.0003, 0.0002, -0.0002, 0.0001,
        0.0,
    ];
    // Warm up (first use of every code path).
    sine_lengths(0.1, &mut lengths);
    proxy.step_lengths(&lengths).unwrap();
    proxy.step_rates(&rates, 0.1).unwrap();
    proxy.read_back();

    let (steps, n) = count(|| {
        let mut steps = 0;
        for k in 0..10 {
            sine_lengths(0.1 * f64::from(k), &mut lengths);
            let r = proxy.step_lengths(&lengths).unwrap();
            assert!(!r.has_fatal());
            let r = proxy.step_rates(&rates, 0.1).unwrap();
            assert!(!r.has_fatal());
            steps += 2;
        }
        steps
    });
    assert_eq!(n, 0, "{n} allocations in {steps} steps");

    // Failing steps and the hold path do not allocate either: a bad CRC line, then a
    // silent processor.
    emu.handle.inject(FaultCommand::CrcRate(0.3));
    std::thread::sleep(std::time::Duration::from_millis(20));
    let (_, n) = count(|| {
        for k in 0..4 {
            sine_lengths(1.0 + 0.1 * f64::from(k), &mut lengths);
            let _ = proxy.step_lengths(&lengths);
        }
    });
    assert_eq!(n, 0, "{n} allocations with CRC errors");
    emu.handle.inject(FaultCommand::CrcRate(0.0));
    emu.handle
        .inject(FaultCommand::Silent { unit: 2, on: true });
    std::thread::sleep(std::time::Duration::from_millis(20));
    let (holding, n) = count(|| {
        sine_lengths(1.5, &mut lengths);
        match proxy.step_lengths(&lengths) {
            Ok(r) => r.holding,
            Err(_) => true,
        }
    });
    assert!(holding);
    assert_eq!(n, 0, "{n} allocations on the fault and hold path");
}
