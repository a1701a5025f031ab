//! The proxy's step does not allocate: a counting global allocator (this test binary only)
//! counts the allocations made by the test thread while it runs steps against the emulator
//! over a pseudo-terminal. The emulator runs in another thread and may allocate freely.

mod common;

use common::*;
use rig_emulator::faults::FaultCommand;
use std::time::Instant;

#[global_allocator]
static ALLOCATOR: test_support::CountingAllocator = test_support::CountingAllocator;
use test_support::counting_allocator::counted;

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

    // Steps 0.1 s apart (as the rates' dt says): back to back, a cycle is so short that an
    // axis starting from rest moves less than a pulse in three steps, which the stall
    // check would report.
    let pace = std::time::Duration::from_millis(100);
    let (steps, n) = counted(|| {
        let mut steps = 0;
        for k in 0..10 {
            std::thread::sleep(pace);
            sine_lengths(0.1 * f64::from(k), &mut lengths);
            let r = proxy.step_lengths(&lengths).unwrap();
            assert!(!r.has_fatal(), "{:?}", r.faults);
            std::thread::sleep(pace);
            let r = proxy.step_rates(&rates, 0.1).unwrap();
            assert!(!r.has_fatal(), "{:?}", r.faults);
            steps += 2;
        }
        steps
    });
    assert_eq!(n, 0, "{n} allocations in {steps} steps");

    // Failing steps and the hold path do not allocate either: a bad CRC line, then a
    // silent processor.
    emu.handle.inject(FaultCommand::CrcRate(0.3));
    std::thread::sleep(std::time::Duration::from_millis(20));
    let (_, n) = counted(|| {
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
    let (holding, n) = counted(|| {
        sine_lengths(1.5, &mut lengths);
        match proxy.step_lengths(&lengths) {
            Ok(r) => r.holding,
            Err(_) => true,
        }
    });
    assert!(holding);
    assert_eq!(n, 0, "{n} allocations on the fault and hold path");
}

/// The trio's step (verdict offered, decision, bus step or hold, actuator state filled)
/// does not allocate; neither do the emergency stop and the latched steps after it.
///
/// iceoryx2 0.10 does, and this test pins down how much: publishing a sample allocates once
/// (the loan creates a reference-counted shared state for the sample); receiving does not.
/// The WaitSet's wake-up allocates too (a vector of the triggered
/// descriptors; not measured here). So does a log line, written when a hold episode starts
/// or ends (no tracing subscriber is installed in this test).
#[test]
fn trio_step_does_not_allocate_and_iceoryx2_allocates_once_per_sample_sent() {
    use actuator_proxy::trio::Trio;
    use shared_types::transport::{IpcConfig, IpcNode};
    use shared_types::{ActuatorState, Reasons, Verdict, VerdictKind};

    let emu = spawn(&emu_config(1_000_000));
    let mut proxy = connect(&emu, &proxy_config(1_000_000));
    let period = proxy.period_s();
    let domain = format!("vgtapna{}_", std::process::id());
    let config = IpcConfig::from_args(
        Some(&format!("ap-noalloc-{}", std::process::id())),
        Some(&domain),
        std::time::Duration::from_millis(250),
    )
    .unwrap();
    let node = IpcNode::create(&config, "actuator_proxy").unwrap();
    let mut states = node.publisher::<ActuatorState>().unwrap();
    // Verdicts from the supervisor's node, checked on every sample as the proxy does.
    let supervisor = IpcNode::create(&config, "supervisor").unwrap();
    let verdict_sub = node.subscriber_from::<Verdict>("supervisor").unwrap();
    let mut verdict_pub = supervisor.publisher::<Verdict>().unwrap();
    let mut trio = Trio::new(&proxy, period);
    let mut approved = Verdict::new(0, 1, 12, VerdictKind::Approved, Reasons::EMPTY);
    for (i, r) in approved.rates_mps[..12].iter_mut().enumerate() {
        *r = if i % 2 == 0 { 0.0003 } else { -0.0003 };
    }
    let held = Verdict::new(0, 1, 12, VerdictKind::Held, Reasons::NO_COMMAND);
    // Warm up every path once: executed, held, publish.
    approved.header.step = 0;
    trio.offer_verdict(&approved);
    trio.step(&mut proxy, 0, Instant::now(), || 1);
    states.publish(trio.state()).unwrap();
    trio.step(&mut proxy, 1, Instant::now(), || 1);
    states.publish(trio.state()).unwrap();
    verdict_pub.publish(&approved).unwrap();
    while verdict_sub.receive().unwrap().is_some() {}

    let (executed, n) = counted(|| {
        let mut executed = 0;
        for k in 2..12u64 {
            let mut v = approved;
            v.header.step = k;
            trio.offer_verdict(&v);
            if trio.step(&mut proxy, k, Instant::now(), || k).executed {
                executed += 1;
            }
        }
        // Held verdict, wrong step, no verdict.
        let mut v = held;
        v.header.step = 12;
        trio.offer_verdict(&v);
        assert!(!trio.step(&mut proxy, 12, Instant::now(), || 12).executed);
        let mut v = approved;
        v.header.step = 20;
        trio.offer_verdict(&v);
        assert!(!trio.step(&mut proxy, 13, Instant::now(), || 13).executed);
        executed
    });
    assert_eq!(executed, 10);
    assert_eq!(n, 0, "{n} allocations in the trio's steps");

    let (_, n) = counted(|| {
        trio.emergency_stop(&mut proxy, "test", Reasons::OPERATOR_ESTOP);
        for k in 14..17u64 {
            let mut v = approved;
            v.header.step = k;
            trio.offer_verdict(&v);
            assert!(!trio.step(&mut proxy, k, Instant::now(), || k).executed);
        }
    });
    assert!(trio.emergency_stopped());
    assert_eq!(
        n, 0,
        "{n} allocations in the emergency stop and the latched steps"
    );

    assert_eq!(verdict_sub.stats().bindings, 1);
    // iceoryx2: one allocation per sample published, none per sample received (the origin
    // check included).
    let (_, n) = counted(|| {
        for _ in 0..10 {
            states.publish(trio.state()).unwrap();
        }
    });
    assert_eq!(n, 10, "iceoryx2 publish: {n} allocations for 10 samples");
    let (received, n) = counted(|| {
        for k in 0..5 {
            let mut v = approved;
            v.header.step = 100 + k;
            verdict_pub.publish(&v).unwrap();
        }
        let mut received = 0;
        while let Some(v) = verdict_sub.receive().unwrap() {
            trio.offer_verdict(v.payload());
            received += 1;
        }
        received
    });
    assert_eq!(received, 5);
    assert_eq!(
        n, 5,
        "iceoryx2 publish + receive: {n} allocations for 5 samples"
    );
    drop(verdict_sub);
    drop(verdict_pub);
    drop(states);
    drop(supervisor);
    drop(node);
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&domain) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}
