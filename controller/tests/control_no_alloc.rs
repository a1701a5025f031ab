//! A whole control step (model update from the lengths, chain, generalized Jacobians,
//! task-priority solve, stroke and speed limits) never touches the heap, in every kind of
//! scenario: a counting global allocator (this test binary's own) sees nothing.

use controller::control::Controller;
use controller::rig::Rig;
use controller::scenario::{Scenario, SHIPPED};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn control_steps_do_not_allocate() {
    let rig = Rig::paper_default();
    for (name, _) in SHIPPED {
        let scenario = Scenario::load(name, &rig).unwrap();
        let mut lengths = vec![scenario.start_length_m; rig.actuator_count()];
        let mut controller = Controller::new(&rig, &scenario, &lengths).unwrap();
        let mut stages = [false; 3];
        for _ in 0..1200 {
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            let cmd = controller.step(&lengths).unwrap();
            let after = ALLOCATIONS.load(Ordering::SeqCst);
            assert_eq!(
                after - before,
                0,
                "{name}: a step allocated {} times",
                after - before
            );
            stages[cmd.stage as usize] = true;
            if cmd.finished.is_some() {
                break;
            }
            for (l, r) in lengths.iter_mut().zip(&cmd.rates) {
                *l += r * rig.control.period_s;
            }
        }
        assert!(
            stages[2],
            "{name}: stage 2 (inverse kinematics) was exercised"
        );
    }
    let probe = std::hint::black_box(vec![1u8]);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > 0 && probe[0] == 1);
}
