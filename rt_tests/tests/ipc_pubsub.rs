//! The IPC contract between real processes: the `ipc_probe` binary publishes, this test
//! process subscribes through a WaitSet with the services' deadlines. No mocks: real
//! iceoryx2 shared memory, real processes, `kill -9`.

use std::time::{Duration, Instant};

use rt_tests::fixtures;
use rt_tests::ipc::{probe_command, test_config, IsolatedDomain};
use rt_tests::process::ChildGuard;
use shared_types::transport::iceoryx2::prelude::*;
use shared_types::transport::iceoryx2::waitset::WaitSetRunResult;
use shared_types::transport::{
    monotonic_ns, CleanupScope, ContractSubscriber, IpcNode, Liveness, TransportError,
};
use shared_types::{ActuatorState, ContractError, Payload, Verdict};

const PROBE: &str = env!("CARGO_BIN_EXE_ipc_probe");
const PERIOD: Duration = Duration::from_millis(20);
const STARTUP: Duration = Duration::from_secs(20);

/// Waits on `waitset` until `step(None)` says done or `timeout` passes; `step(Some(id))`
/// handles each attachment that woke the WaitSet (and also says whether it is done).
fn pump(
    waitset: &WaitSet<ipc::Service>,
    timeout: Duration,
    mut step: impl FnMut(Option<WaitSetAttachmentId<ipc::Service>>) -> bool,
) -> bool {
    let end = Instant::now() + timeout;
    loop {
        if step(None) {
            return true;
        }
        let left = end.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return false;
        }
        let r = waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    step(Some(id));
                    CallbackProgression::Continue
                },
                left.min(Duration::from_millis(200)),
            )
            .expect("the WaitSet runs");
        assert!(
            !matches!(
                r,
                WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest
            ),
            "interrupted"
        );
    }
}

fn drain<T: Payload>(
    sub: &ContractSubscriber<T>,
    out: &mut Vec<T>,
    errors: &mut Vec<ContractError>,
) {
    loop {
        match sub.receive() {
            Ok(Some(sample)) => out.push(*sample.payload()),
            Ok(None) => return,
            Err(TransportError::Contract { error, .. }) => errors.push(error),
            Err(e) => panic!("receive failed: {e}"),
        }
    }
}

fn check_states(got: &[ActuatorState], first_step: u64, axes: u32) {
    let mut last_stamp = 0;
    for (i, s) in got.iter().enumerate() {
        let mut expected = fixtures::actuator_state(first_step + i as u64, axes, s.header.stamp_ns);
        expected.header.sequence = i as u64 + 1;
        assert_eq!(*s, expected, "actuator state #{i} differs");
        assert!(
            s.header.stamp_ns >= last_stamp,
            "timestamps go back at #{i}"
        );
        last_stamp = s.header.stamp_ns;
    }
}

fn check_verdicts(got: &[Verdict], first_step: u64, axes: u32) {
    for (i, v) in got.iter().enumerate() {
        let mut expected = fixtures::verdict(first_step + i as u64, axes, v.header.stamp_ns);
        expected.header.sequence = i as u64 + 1;
        assert_eq!(*v, expected, "verdict #{i} differs");
        assert_eq!(v.kind(), Ok(fixtures::verdict_kind(first_step + i as u64)));
    }
}

#[test]
fn ipc_two_processes_deliver_every_field_in_order() {
    const COUNT: usize = 40;
    const FIRST: u64 = 100;
    let axes = 48;
    let config = test_config("in_order", PERIOD);
    let node = IpcNode::create(&config, "test").expect("node");
    let states = node
        .subscriber::<ActuatorState>()
        .expect("state subscriber");
    let verdicts = node.subscriber::<Verdict>().expect("verdict subscriber");
    assert_eq!(states.deadline(), Some(2 * PERIOD));
    let waitset = node.waitset().expect("waitset");
    let state_guard = states.attach_to(&waitset).expect("attach");
    let verdict_guard = verdicts.attach_to(&waitset).expect("attach");

    let started = Instant::now();
    let mut probe = ChildGuard::spawn(
        "ipc_probe",
        probe_command(PROBE, &config).args([
            "--count",
            &COUNT.to_string(),
            "--start-step",
            &FIRST.to_string(),
            "--axes",
            &axes.to_string(),
        ]),
    )
    .expect("spawn the probe");
    probe
        .expect_line(STARTUP, |l| l.starts_with("READY"))
        .unwrap();

    let (mut got_s, mut got_v, mut errors) = (Vec::new(), Vec::new(), Vec::new());
    let mut missed = 0;
    let mut worst_latency_ns = 0u64;
    let ok = pump(&waitset, Duration::from_secs(30), |id| {
        let Some(id) = id else {
            return got_s.len() >= COUNT && got_v.len() >= COUNT;
        };
        if id.has_event_from(&state_guard) {
            let ev = states.take_events().expect("events");
            assert_eq!(ev.unknown, 0);
            let before = got_s.len();
            drain(&states, &mut got_s, &mut errors);
            let now = monotonic_ns().expect("clock");
            for s in &got_s[before..] {
                worst_latency_ns = worst_latency_ns.max(now.saturating_sub(s.header.stamp_ns));
            }
        }
        if id.has_event_from(&verdict_guard) {
            verdicts.take_events().expect("events");
            drain(&verdicts, &mut got_v, &mut errors);
        }
        if id.has_missed_deadline(&state_guard) || id.has_missed_deadline(&verdict_guard) {
            missed += 1;
        }
        false
    });
    assert!(
        ok,
        "only {} states and {} verdicts arrived",
        got_s.len(),
        got_v.len()
    );
    probe.expect_success(Duration::from_secs(10)).unwrap();
    assert!(errors.is_empty(), "contract violations: {errors:?}");
    assert_eq!(got_s.len(), COUNT);
    assert_eq!(got_v.len(), COUNT);
    check_states(&got_s, FIRST, axes);
    check_verdicts(&got_v, FIRST, axes);
    let stats = states.stats();
    assert_eq!(
        (stats.received, stats.rejected, stats.gaps),
        (COUNT as u64, 0, 0)
    );
    assert_eq!(stats.last_sequence, Some(COUNT as u64));
    assert_eq!(verdicts.stats().gaps, 0);
    eprintln!(
        "{COUNT} states + {COUNT} verdicts in {:?}; worst publish-to-receive latency {} us; \
         {missed} missed deadlines (probe start-up included)",
        started.elapsed(),
        worst_latency_ns / 1000
    );
}

#[test]
fn ipc_invalid_samples_in_shared_memory_are_rejected() {
    const COUNT: u64 = 12;
    let config = test_config("invalid", PERIOD);
    let node = IpcNode::create(&config, "test").expect("node");
    let states = node.subscriber::<ActuatorState>().expect("subscriber");
    let waitset = node.waitset().expect("waitset");
    let guard = states.attach_to(&waitset).expect("attach");
    let mut probe = ChildGuard::spawn(
        "ipc_probe",
        probe_command(PROBE, &config).args([
            "--count",
            &COUNT.to_string(),
            "--payloads",
            "state",
            "--corrupt-every",
            "3",
        ]),
    )
    .expect("spawn the probe");
    probe
        .expect_line(STARTUP, |l| l.starts_with("READY"))
        .unwrap();
    let (mut got, mut errors) = (Vec::new(), Vec::new());
    let ok = pump(&waitset, Duration::from_secs(30), |id| {
        if id.is_some_and(|id| id.has_event_from(&guard)) {
            states.take_events().expect("events");
            drain(&states, &mut got, &mut errors);
        }
        got.len() as u64 >= COUNT
    });
    assert!(ok, "only {} valid states arrived", got.len());
    let done = probe
        .expect_line(Duration::from_secs(10), |l| l.starts_with("DONE"))
        .unwrap();
    assert!(done.contains("corrupt=4"), "{done}");
    probe.expect_success(Duration::from_secs(10)).unwrap();
    // Steps 3, 6, 9, 12 carried a NaN length written straight into shared memory.
    assert_eq!(
        errors,
        vec![
            ContractError::NotFinite {
                field: "lengths_m",
                index: 0
            };
            4
        ]
    );
    check_states(&got, 1, fixtures::DEFAULT_AXES);
    let stats = states.stats();
    assert_eq!((stats.received, stats.rejected, stats.gaps), (COUNT, 4, 0));
}

#[test]
fn ipc_killed_publisher_is_detected_cleaned_and_restarts() {
    // Its own iceoryx2 domain: no other process can clean the dead node before we do.
    let isolated = IsolatedDomain::new("kill9", PERIOD);
    let config = isolated.config().clone();
    let prefix = *config.prefix();
    let scope = CleanupScope::Prefix(&prefix);
    let probe_name = format!("{prefix}/probe");
    let node = IpcNode::create(&config, "test").expect("node");
    // Opened before the kill: opening a service later would let iceoryx2 clean the dead node
    // itself (`cleanup_dead_nodes_on_open`), and this test wants to prove our helper does it.
    let factory = node.pubsub::<ActuatorState>().expect("service");
    let states = node.subscriber::<ActuatorState>().expect("subscriber");
    let waitset = node.waitset().expect("waitset");
    let guard = states.attach_to(&waitset).expect("attach");
    let (mut got, mut errors) = (Vec::new(), Vec::new());

    // 1. A publisher runs ...
    let mut probe = ChildGuard::spawn(
        "ipc_probe (first)",
        probe_command(PROBE, &config).args(["--forever", "--payloads", "state"]),
    )
    .expect("spawn the probe");
    probe
        .expect_line(STARTUP, |l| l.starts_with("PUBLISHING"))
        .unwrap();
    let pid = probe.pid().expect("pid") as i32;
    assert!(pump(&waitset, Duration::from_secs(30), |id| {
        if id.is_some_and(|id| id.has_event_from(&guard)) {
            states.take_events().expect("events");
            drain(&states, &mut got, &mut errors);
        }
        got.len() >= 5
    }));
    assert_eq!(factory.dynamic_config().number_of_publishers(), 1);

    // 2. ... and is killed with SIGKILL: no chance to clean up.
    let status = probe.kill_9().expect("kill");
    assert!(!status.success());
    let killed = Instant::now();

    // 3. Its silence shows as a missed deadline on the WaitSet.
    let mut missed = false;
    assert!(
        pump(&waitset, Duration::from_secs(5), |id| {
            if let Some(id) = id {
                if id.has_event_from(&guard) {
                    states.take_events().expect("events");
                    drain(&states, &mut got, &mut errors);
                }
                if id.has_missed_deadline(&guard) {
                    missed = true;
                }
            }
            missed
        }),
        "no missed deadline after the kill"
    );
    let silence = killed.elapsed();
    assert!(
        silence < Duration::from_secs(2),
        "deadline seen after {silence:?}"
    );

    // 4. The dead node and its publisher port are still registered ...
    let nodes = node.list_nodes(scope).expect("list");
    let dead: Vec<_> = nodes
        .iter()
        .filter(|n| n.liveness == Liveness::Dead)
        .collect();
    assert_eq!(dead.len(), 1, "{nodes:?}");
    assert_eq!(dead[0].name.as_deref(), Some(probe_name.as_str()));
    assert_eq!(dead[0].pid, Some(pid));
    assert_eq!(factory.dynamic_config().number_of_publishers(), 1);

    // 5. ... until the helper removes them.
    let report = node.remove_dead_nodes(scope).expect("cleanup");
    assert_eq!(
        (report.dead, report.removed, report.failed),
        (1, 1, 0),
        "{report:?}"
    );
    assert_eq!(report.removed_names, vec![probe_name.clone()]);
    assert_eq!(factory.dynamic_config().number_of_publishers(), 0);
    let nodes = node.list_nodes(scope).expect("list");
    assert!(
        nodes.iter().all(|n| n.liveness == Liveness::Alive),
        "{nodes:?}"
    );
    assert_eq!(node.remove_dead_nodes(scope).expect("cleanup").dead, 0);

    // 6. Listeners are told that a peer died (the service's notifier_dead_event).
    let mut peers_died = 0;
    assert!(
        pump(&waitset, Duration::from_secs(5), |id| {
            if id.is_some_and(|id| id.has_event_from(&guard)) {
                peers_died += states.take_events().expect("events").peers_died;
            }
            peers_died > 0
        }),
        "no peer-died event"
    );

    // 7. A new publisher with the same prefix starts and is heard.
    let before = got.len();
    let mut probe = ChildGuard::spawn(
        "ipc_probe (restarted)",
        probe_command(PROBE, &config).args([
            "--count",
            "5",
            "--payloads",
            "state",
            "--start-step",
            "1000",
        ]),
    )
    .expect("spawn the probe again");
    assert!(pump(&waitset, Duration::from_secs(30), |id| {
        if id.is_some_and(|id| id.has_event_from(&guard)) {
            states.take_events().expect("events");
            drain(&states, &mut got, &mut errors);
        }
        got.len() >= before + 5
    }));
    probe.expect_success(Duration::from_secs(10)).unwrap();
    assert!(errors.is_empty(), "{errors:?}");
    check_states(&got[before..], 1000, fixtures::DEFAULT_AXES);
    assert!(
        states.stats().gaps >= 1,
        "the restart shows as a sequence gap"
    );
    eprintln!("kill -9 seen as a missed deadline after {silence:?}");
}
