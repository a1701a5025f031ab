//! A whole control step (model update from the lengths, chain, generalized Jacobians,
//! task-priority solve, stroke and speed limits) never touches the heap, in every kind of
//! scenario: a counting global allocator (this test binary's own) sees nothing.

use controller::control::Controller;
use controller::rig::Rig;
use controller::scenario::{Scenario, SHIPPED};
#[global_allocator]
static ALLOCATOR: test_support::CountingAllocator = test_support::CountingAllocator;
use test_support::counting_allocator::allocations;

#[test]
fn control_steps_do_not_allocate() {
    let rig = Rig::paper_default();
    for (name, _) in SHIPPED {
        let scenario = Scenario::load(name, &rig).unwrap();
        let mut lengths = vec![scenario.start_length_m; rig.actuator_count()];
        let mut controller = Controller::new(&rig, &scenario, &lengths).unwrap();
        let mut stages = [false; 3];
        for _ in 0..1200 {
            let before = allocations();
            let cmd = controller.step(&lengths).unwrap();
            let after = allocations();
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
    assert!(allocations() > 0 && probe[0] == 1);
}
