//! The step-time counters: percentiles of what was recorded, saturation at the top, and no
//! allocation when recording (they sit in the processes' step loops).

use startup::step_time::StepTimes;
use std::time::Duration;
use test_support::counting_allocator::allocations_in;

#[global_allocator]
static ALLOCATOR: test_support::CountingAllocator = test_support::CountingAllocator;

#[test]
fn percentiles_are_those_recorded_and_a_step_beyond_the_bound_saturates() {
    let mut t = StepTimes::new();
    assert_eq!(t.to_string(), "no steps");
    for us in 1..=100 {
        t.record(Duration::from_micros(us), Duration::from_micros(2 * us));
    }
    t.record(Duration::from_secs(3600), Duration::ZERO);
    assert_eq!(t.steps(), 101);
    assert_eq!(t.compute().value_at_quantile(0.5), 51);
    // 1 (the zero), then 2, 4, .., 200: the 51st of 101 is 100.
    assert_eq!(t.handled().value_at_quantile(0.5), 100);
    assert_eq!(
        t.compute().max(),
        t.compute().highest_equivalent(10_000_000)
    );
    assert_eq!(t.handled().min(), 1, "a zero time counts as 1 µs");
    let line = t.to_string();
    assert!(line.starts_with("compute p50 51 µs, p99 100 µs"), "{line}");
    assert!(!line.contains("notify"), "no notification recorded: {line}");
    assert!(line.ends_with("101 steps"), "{line}");
    for us in [3, 5, 40] {
        t.record_notify(Duration::from_micros(us));
    }
    assert_eq!(t.notify().value_at_quantile(0.5), 5);
    let line = t.to_string();
    assert!(
        line.contains("; of which notify p50 5 µs, p99 40 µs, max 40 µs; 101 steps"),
        "{line}"
    );
}

#[test]
fn recording_allocates_nothing() {
    let mut t = StepTimes::new();
    let made = allocations_in(|| {
        for us in [1, 10, 1_000, 1_000_000, 50_000_000] {
            t.record(Duration::from_micros(us), Duration::from_micros(us + 5));
            t.record_notify(Duration::from_micros(us / 2));
        }
    });
    assert_eq!(made, 0);
    assert_eq!(t.steps(), 5);
}
