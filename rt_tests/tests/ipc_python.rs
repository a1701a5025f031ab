//! A Python program using iceoryx2's own Python bindings (PyPI `iceoryx2`, ctypes mirrors in
//! `rt_tests/python/vgt_ipc.py`) subscribes to the Rust publisher and decodes live samples;
//! this test launches both and checks every decoded field against what was published, and
//! the mirrors' layout and QoS tables against the Rust contract.

use std::collections::BTreeMap;
use std::mem::{align_of, offset_of, size_of};
use std::time::{Duration, Instant};

use rt_tests::ipc::{probe_command, test_config};
use rt_tests::process::ChildGuard;
use rt_tests::{fixtures, python};
use serde_json::Value;
use shared_types::{
    ActuatorState, BusHealth, Control, Deadline, EmulatorFaults, FaultRequest, GroundTruth, Header,
    JointRates, RunInfo, RunJudgement, ServiceId, SimulatorCheckpoint, StepCounters,
    SupervisorStatus, Verdict, MAX_AXES,
};

const PROBE: &str = env!("CARGO_BIN_EXE_ipc_probe");
const PERIOD: Duration = Duration::from_millis(20);

fn json_line(line: &str) -> Value {
    serde_json::from_str(line).unwrap_or_else(|e| panic!("not JSON ({e}): {line}"))
}

fn u(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} is not an unsigned integer in {v}"))
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

fn f_array<const N: usize>(v: &Value, key: &str) -> [f64; N] {
    let items = v[key].as_array().unwrap_or_else(|| panic!("{key} in {v}"));
    assert_eq!(items.len(), N, "{key} length");
    std::array::from_fn(|i| items[i].as_f64().expect("a number"))
}

fn u32_array<const N: usize>(v: &Value, key: &str) -> [u32; N] {
    let items = v[key].as_array().unwrap_or_else(|| panic!("{key} in {v}"));
    assert_eq!(items.len(), N, "{key} length");
    std::array::from_fn(|i| u32::try_from(items[i].as_u64().expect("an integer")).expect("u32"))
}

fn header_from(v: &Value) -> Header {
    Header {
        version: u(v, "version") as u32,
        payload: u(v, "payload") as u32,
        sequence: u(v, "sequence"),
        step: u(v, "step"),
        stamp_ns: u(v, "stamp_ns"),
    }
}

fn state_from(v: &Value) -> ActuatorState {
    let bus = &v["bus"];
    let c = &v["counters"];
    ActuatorState {
        header: header_from(&v["header"]),
        axis_count: u(v, "axis_count") as u32,
        latched: u(v, "latched") as u32,
        executed_verdict: u(v, "executed_verdict"),
        foreign_verdicts: u(v, "foreign_verdicts"),
        lengths_m: f_array::<MAX_AXES>(v, "lengths_m"),
        executed_rates_mps: f_array::<MAX_AXES>(v, "executed_rates_mps"),
        axis_status: u32_array::<MAX_AXES>(v, "axis_status"),
        bus: BusHealth {
            frames_sent: u(bus, "frames_sent"),
            frames_received: u(bus, "frames_received"),
            crc_errors: u(bus, "crc_errors"),
            timeouts: u(bus, "timeouts"),
            retries: u(bus, "retries"),
            max_round_trip_ns: u(bus, "max_round_trip_ns"),
        },
        counters: StepCounters {
            steps: u(c, "steps"),
            executed: u(c, "executed"),
            held: u(c, "held"),
            hold_episodes: u(c, "hold_episodes"),
            missed_deadlines: u(c, "missed_deadlines"),
            overruns: u(c, "overruns"),
            skipped: u(c, "skipped"),
            max_bus_cycle_ns: u(c, "max_bus_cycle_ns"),
            bus_cycle_ns: u(c, "bus_cycle_ns"),
        },
        release_lead_s: f(v, "release_lead_s"),
    }
}

fn verdict_from(v: &Value) -> Verdict {
    Verdict {
        header: header_from(&v["header"]),
        kind: u(v, "kind") as u32,
        reasons: u(v, "reasons") as u32,
        axis_count: u(v, "axis_count") as u32,
        _reserved: u(v, "_reserved") as u32,
        command_sequence: u(v, "command_sequence"),
        scale: f(v, "scale"),
        rates_mps: f_array::<MAX_AXES>(v, "rates_mps"),
    }
}

macro_rules! rust_layout {
    ($ty:ty, $name:literal, [$($field:ident),*]) => {{
        let mut offsets = BTreeMap::new();
        $( offsets.insert(stringify!($field).to_string(), offset_of!($ty, $field) as u64); )*
        ($name, size_of::<$ty>() as u64, align_of::<$ty>() as u64, offsets)
    }};
}

fn check_layout(layout: &Value) {
    let structs = &layout["structs"];
    let expected = [
        rust_layout!(
            Header,
            "Header",
            [version, payload, sequence, step, stamp_ns]
        ),
        rust_layout!(
            BusHealth,
            "BusHealth",
            [
                frames_sent,
                frames_received,
                crc_errors,
                timeouts,
                retries,
                max_round_trip_ns
            ]
        ),
        rust_layout!(
            StepCounters,
            "StepCounters",
            [
                steps,
                executed,
                held,
                hold_episodes,
                missed_deadlines,
                overruns,
                skipped,
                max_bus_cycle_ns,
                bus_cycle_ns
            ]
        ),
        rust_layout!(
            ActuatorState,
            "ActuatorState",
            [
                header,
                axis_count,
                latched,
                executed_verdict,
                foreign_verdicts,
                lengths_m,
                executed_rates_mps,
                axis_status,
                bus,
                counters,
                release_lead_s
            ]
        ),
        rust_layout!(
            JointRates,
            "JointRates",
            [
                header,
                axis_count,
                stage,
                source_step,
                period_s,
                rates_mps,
                predicted_lengths_m,
                task_error,
                sigma_min_task,
                sigma_min_jd,
                manipulability
            ]
        ),
        rust_layout!(
            Verdict,
            "Verdict",
            [
                header,
                kind,
                reasons,
                axis_count,
                _reserved,
                command_sequence,
                scale,
                rates_mps
            ]
        ),
        rust_layout!(
            SupervisorStatus,
            "SupervisorStatus",
            [
                header,
                mode,
                latched_faults,
                last_reasons,
                proxy_latched,
                commands_checked,
                approved,
                scaled,
                held,
                emergency_stops,
                missed_deadlines_simulator,
                missed_deadlines_proxy,
                contract_violations,
                resets,
                foreign_samples,
                proxy_foreign_verdicts
            ]
        ),
        rust_layout!(
            GroundTruth,
            "GroundTruth",
            [header, node_count, _reserved, time_s, nodes_m]
        ),
        rust_layout!(
            Control,
            "Control",
            [header, command, origin_pid, reasons, _reserved]
        ),
        rust_layout!(
            EmulatorFaults,
            "EmulatorFaults",
            [
                crc_rate,
                noise_rate,
                drop_rate,
                late_rate,
                late_delay_s,
                stuck_axes,
                silent_units,
                _reserved
            ]
        ),
        rust_layout!(
            RunInfo,
            "RunInfo",
            [
                header,
                launcher_pid,
                state,
                axis_count,
                bus_kind,
                baud,
                simulator_restarts,
                time_scale,
                period_s,
                wall_period_ns,
                started_unix_ns,
                pids,
                faults_injected,
                last_fault_stamp_ns,
                last_fault_origin_pid,
                last_fault_outcome,
                faults,
                scenario,
                rig,
                rig_sha256,
                bus,
                record,
                software,
                judgement,
                supervisor_restarts,
                proxy_restarts
            ]
        ),
        rust_layout!(
            RunJudgement,
            "RunJudgement",
            [
                known,
                _reserved,
                estimate_position_m,
                estimate_angle_rad,
                truth_position_m,
                truth_angle_rad,
                gap_position_m,
                gap_angle_rad,
                step_gap_m,
                fastest_true_m_per_s,
                gap_bound_m,
                outcome
            ]
        ),
        rust_layout!(
            FaultRequest,
            "FaultRequest",
            [header, kind, origin_pid, target, on, rate, seconds, amount]
        ),
        rust_layout!(
            SimulatorCheckpoint,
            "SimulatorCheckpoint",
            [
                header,
                axis_count,
                stage,
                scenario_id,
                controller_steps,
                singular_steps,
                outcome,
                attitude,
                centre_m,
                progress_best,
                progress_at_s,
                model_lengths_m,
                start_lengths_m,
                approach_leg,
                _reserved
            ]
        ),
    ];
    assert_eq!(
        structs.as_object().map(|o| o.len()),
        Some(expected.len()),
        "{structs}"
    );
    for (name, size, align, offsets) in expected {
        let py = &structs[name];
        assert_eq!(u(py, "size"), size, "{name} size");
        assert_eq!(u(py, "align"), align, "{name} alignment");
        assert_eq!(py["type_name"], format!("vgt::{name}"), "{name} type name");
        let py_offsets: BTreeMap<String, u64> = py["offsets"]
            .as_object()
            .expect("offsets")
            .iter()
            .map(|(k, v)| (k.clone(), v.as_u64().expect("offset")))
            .collect();
        assert_eq!(py_offsets, offsets, "{name} offsets");
    }
}

fn check_qos(layout: &Value) {
    for service in ServiceId::ALL {
        let name = service.suffix();
        if let Some(q) = service.pubsub_qos() {
            let py = &layout["pubsub_qos"][name];
            assert_eq!(u(py, "max_publishers"), q.max_publishers as u64, "{name}");
            assert_eq!(u(py, "max_subscribers"), q.max_subscribers as u64, "{name}");
            assert_eq!(u(py, "max_nodes"), q.max_nodes as u64, "{name}");
            assert_eq!(u(py, "history_size"), q.history_size as u64, "{name}");
            assert_eq!(
                u(py, "subscriber_max_buffer_size"),
                q.subscriber_max_buffer_size as u64,
                "{name}"
            );
            assert_eq!(
                u(py, "subscriber_max_borrowed_samples"),
                q.subscriber_max_borrowed_samples as u64,
                "{name}"
            );
            assert_eq!(
                py["enable_safe_overflow"].as_bool(),
                Some(q.enable_safe_overflow),
                "{name}"
            );
        } else {
            assert!(layout["pubsub_qos"][name].is_null(), "{name}");
        }
        let e = service.event_qos();
        let py = &layout["event_qos"][name];
        assert_eq!(u(py, "max_notifiers"), e.max_notifiers as u64, "{name}");
        assert_eq!(u(py, "max_listeners"), e.max_listeners as u64, "{name}");
        assert_eq!(u(py, "max_nodes"), e.max_nodes as u64, "{name}");
        assert_eq!(
            u(py, "event_id_max_value"),
            e.event_id_max_value as u64,
            "{name}"
        );
        let periods = match e.deadline {
            Deadline::None => None,
            Deadline::Periods(n) => Some(u64::from(n)),
        };
        assert_eq!(py["deadline_periods"].as_u64(), periods, "{name}");
        assert_eq!(
            u(py, "notifier_created_event"),
            e.notifier_created_event.event_id() as u64
        );
        assert_eq!(
            u(py, "notifier_dropped_event"),
            e.notifier_dropped_event.event_id() as u64
        );
        assert_eq!(
            u(py, "notifier_dead_event"),
            e.notifier_dead_event.event_id() as u64
        );
    }
}

#[test]
fn ipc_python_decodes_live_actuator_states_and_verdicts() {
    const COUNT: usize = 30;
    const FIRST: u64 = 500;
    let bindings = python::check_bindings().unwrap_or_else(|e| panic!("{e}"));
    let config = test_config("python", PERIOD);
    let started = Instant::now();
    let mut py = ChildGuard::spawn(
        "subscribe.py",
        python::command("subscribe.py").args([
            "--prefix",
            config.prefix().as_str(),
            "--period-ms",
            &PERIOD.as_millis().to_string(),
            "--count",
            &COUNT.to_string(),
            "--timeout-s",
            "60",
        ]),
    )
    .expect("spawn python");

    let layout = json_line(
        &py.expect_line(Duration::from_secs(30), |l| l.contains("\"layout\""))
            .unwrap(),
    );
    assert_eq!(layout["bindings"], bindings.as_str());
    assert_eq!(
        u(&layout, "contract_version"),
        shared_types::CONTRACT_VERSION as u64
    );
    check_layout(&layout);
    check_qos(&layout);
    let ready = json_line(
        &py.expect_line(Duration::from_secs(30), |l| l.contains("\"ready\""))
            .unwrap(),
    );
    // The Python side got the deadline the Rust contract gives this period.
    let deadline_ns = (2 * PERIOD).as_nanos() as u64;
    assert_eq!(
        ready["deadline_ns"],
        serde_json::json!([deadline_ns, deadline_ns])
    );

    // The probe starts publishing once Python's subscribers are connected: nothing is lost.
    let mut probe = ChildGuard::spawn(
        "ipc_probe",
        probe_command(PROBE, &config).args([
            "--count",
            &(COUNT + 10).to_string(),
            "--start-step",
            &FIRST.to_string(),
            "--wait-subscribers",
            "1",
        ]),
    )
    .expect("spawn the probe");

    let (mut states, mut verdicts) = (Vec::new(), Vec::new());
    let mut missed = 0;
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        let left = end.saturating_duration_since(Instant::now());
        let Some(line) = py.next_line(left) else {
            panic!(
                "python stopped or timed out after {} states, {} verdicts; stderr: {}; probe: {}",
                states.len(),
                verdicts.len(),
                py.stderr(),
                probe.stderr()
            );
        };
        let v = json_line(&line);
        match v["type"].as_str() {
            Some("sample") if v["service"] == "actuator_state" => {
                states.push(state_from(&v["payload"]))
            }
            Some("sample") if v["service"] == "verdict" => {
                verdicts.push(verdict_from(&v["payload"]))
            }
            Some("missed_deadline") => missed += 1,
            Some("done") => break,
            _ => panic!("unexpected line from python: {line}"),
        }
    }
    py.expect_success(Duration::from_secs(10)).unwrap();
    probe.expect_success(Duration::from_secs(30)).unwrap();

    assert_eq!(states.len(), COUNT);
    assert_eq!(verdicts.len(), COUNT);
    for (i, got) in states.iter().enumerate() {
        let step = FIRST + i as u64;
        let mut expected =
            fixtures::actuator_state(step, fixtures::DEFAULT_AXES, got.header.stamp_ns);
        expected.header.sequence = i as u64 + 1;
        assert_eq!(*got, expected, "state #{i} as decoded by Python");
    }
    for (i, got) in verdicts.iter().enumerate() {
        let step = FIRST + i as u64;
        let mut expected = fixtures::verdict(step, fixtures::DEFAULT_AXES, got.header.stamp_ns);
        expected.header.sequence = i as u64 + 1;
        assert_eq!(*got, expected, "verdict #{i} as decoded by Python");
    }
    // All four verdict kinds went through.
    let kinds: std::collections::BTreeSet<u32> = verdicts.iter().map(|v| v.kind).collect();
    assert_eq!(kinds.len(), 4);
    eprintln!(
        "python (iceoryx2 {bindings}) decoded {COUNT} states + {COUNT} verdicts in {:?} \
         ({missed} missed deadlines while waiting for the probe)",
        started.elapsed()
    );
}
