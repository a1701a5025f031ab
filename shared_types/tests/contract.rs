//! The contract's rules, without any transport: layout, validation, names, QoS.

use core::mem::{align_of, offset_of, size_of};
use core::time::Duration;

use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use shared_types::*;

fn type_name_of<T: ZeroCopySend>() -> &'static str {
    // SAFETY: reading the type name has no precondition; `unsafe` only marks that the
    // implementer guarantees a matching layout, which the assertions here check.
    unsafe { <T as ZeroCopySend>::type_name() }
}

fn state() -> ActuatorState {
    let mut s = ActuatorState::new(7, 1_000, 12);
    for i in 0..12 {
        s.lengths_m[i] = 0.45 + 0.001 * i as f64;
        s.axis_status[i] = (AxisStatus::ENABLED | AxisStatus::IN_POSITION).bits();
    }
    s.counters = StepCounters {
        steps: 8,
        executed: 5,
        held: 3,
        hold_episodes: 2,
        missed_deadlines: 2,
        overruns: 1,
        skipped: 0,
        max_bus_cycle_ns: 33_000_000,
        bus_cycle_ns: 31_000_000,
    };
    s
}

fn rates() -> JointRates {
    let mut r = JointRates::new(8, 2_000, 12);
    r.source_step = 7;
    r.period_s = 0.1;
    r.stage = ScenarioStage::Docking.raw();
    for i in 0..12 {
        r.rates_mps[i] = 1e-4 * (i as f64 - 6.0);
        r.predicted_lengths_m[i] = 0.45;
    }
    r.task_error = [0.01, -0.02, 0.03, 0.001, -0.002];
    r.sigma_min_task = 0.2;
    r.sigma_min_jd = 0.1;
    r.manipulability = 0.05;
    r
}

fn approved() -> Verdict {
    let mut v = Verdict::new(8, 2_500, 12, VerdictKind::Approved, Reasons::EMPTY);
    v.rates_mps[0] = 1e-4;
    v
}

fn status() -> SupervisorStatus {
    let mut s = SupervisorStatus::new(8, 3_000, SupervisorMode::Running);
    s.commands_checked = 8;
    s.approved = 7;
    s.held = 1;
    s
}

fn truth() -> GroundTruth {
    let mut t = GroundTruth::new(8, 4_000, nodes_for_bays(4) as u32);
    t.time_s = 0.8;
    for (i, node) in t.nodes_m.iter_mut().take(nodes_for_bays(4)).enumerate() {
        *node = [i as f64 * 0.1, 0.2, -0.3];
    }
    t
}

fn control() -> Control {
    Control::new(8, 5_000, ControlCommand::Reset, 42)
}

fn run_info() -> RunInfo {
    let mut i = RunInfo::new(8, 6_000);
    i.launcher_pid = 4242;
    i.state = RunState::Running.raw();
    i.axis_count = 12;
    i.baud = 1_000_000;
    i.time_scale = 3.5;
    i.period_s = 0.25;
    i.wall_period_ns = 71_428_571;
    i.faults.crc_rate = 0.3;
    i.faults.stuck_axes = 1 << 2;
    assert!(write_text(&mut i.scenario, "docking"));
    assert!(write_text(&mut i.bus, "/dev/pts/7"));
    i
}

fn fault(kind: FaultKind) -> FaultRequest {
    FaultRequest::new(8, 7_000, kind, 42)
}

#[test]
fn layout_matches_docs() {
    // The same numbers as the compile-time assertions and docs/ipc.md.
    let table: &[(&str, usize, usize)] = &[
        ("Header", size_of::<Header>(), align_of::<Header>()),
        ("BusHealth", size_of::<BusHealth>(), align_of::<BusHealth>()),
        (
            "StepCounters",
            size_of::<StepCounters>(),
            align_of::<StepCounters>(),
        ),
        (
            "ActuatorState",
            size_of::<ActuatorState>(),
            align_of::<ActuatorState>(),
        ),
        (
            "JointRates",
            size_of::<JointRates>(),
            align_of::<JointRates>(),
        ),
        ("Verdict", size_of::<Verdict>(), align_of::<Verdict>()),
        (
            "SupervisorStatus",
            size_of::<SupervisorStatus>(),
            align_of::<SupervisorStatus>(),
        ),
        (
            "GroundTruth",
            size_of::<GroundTruth>(),
            align_of::<GroundTruth>(),
        ),
        ("Control", size_of::<Control>(), align_of::<Control>()),
        (
            "EmulatorFaults",
            size_of::<EmulatorFaults>(),
            align_of::<EmulatorFaults>(),
        ),
        (
            "RunJudgement",
            size_of::<RunJudgement>(),
            align_of::<RunJudgement>(),
        ),
        ("RunInfo", size_of::<RunInfo>(), align_of::<RunInfo>()),
        (
            "FaultRequest",
            size_of::<FaultRequest>(),
            align_of::<FaultRequest>(),
        ),
        (
            "SimulatorCheckpoint",
            size_of::<SimulatorCheckpoint>(),
            align_of::<SimulatorCheckpoint>(),
        ),
    ];
    let expected: &[(&str, usize, usize)] = &[
        ("Header", 32, 8),
        ("BusHealth", 48, 8),
        ("StepCounters", 72, 8),
        ("ActuatorState", 1144, 8),
        ("JointRates", 888, 8),
        ("Verdict", 448, 8),
        ("SupervisorStatus", 136, 8),
        ("GroundTruth", 2424, 8),
        ("Control", 48, 8),
        ("EmulatorFaults", 56, 8),
        ("RunJudgement", 112, 8),
        ("RunInfo", 1072, 8),
        ("FaultRequest", 72, 8),
        ("SimulatorCheckpoint", 912, 8),
    ];
    assert_eq!(table, expected);

    assert_eq!(offset_of!(ActuatorState, latched), 36);
    assert_eq!(offset_of!(ActuatorState, executed_verdict), 40);
    assert_eq!(offset_of!(ActuatorState, lengths_m), 56);
    assert_eq!(offset_of!(ActuatorState, executed_rates_mps), 440);
    assert_eq!(offset_of!(ActuatorState, axis_status), 824);
    assert_eq!(offset_of!(ActuatorState, bus), 1016);
    assert_eq!(offset_of!(ActuatorState, counters), 1064);
    assert_eq!(offset_of!(JointRates, rates_mps), 56);
    assert_eq!(offset_of!(JointRates, predicted_lengths_m), 440);
    assert_eq!(offset_of!(JointRates, task_error), 824);
    assert_eq!(offset_of!(JointRates, manipulability), 880);
    assert_eq!(offset_of!(Verdict, scale), 56);
    assert_eq!(offset_of!(Verdict, rates_mps), 64);
    assert_eq!(offset_of!(SupervisorStatus, proxy_latched), 44);
    assert_eq!(offset_of!(SupervisorStatus, resets), 112);
    assert_eq!(offset_of!(SupervisorStatus, proxy_foreign_verdicts), 128);
    assert_eq!(offset_of!(GroundTruth, nodes_m), 48);
    assert_eq!(offset_of!(Control, origin_pid), 36);
    assert_eq!(offset_of!(RunInfo, faults), 128);
    assert_eq!(offset_of!(RunInfo, scenario), 184);
    assert_eq!(offset_of!(RunInfo, software), 920);
    assert_eq!(offset_of!(RunInfo, judgement), 952);
    assert_eq!(offset_of!(RunJudgement, outcome), 80);
    assert_eq!(offset_of!(FaultRequest, amount), 64);
    assert_eq!(offset_of!(Control, reasons), 40);
    assert_eq!(offset_of!(SimulatorCheckpoint, attitude), 64);
    assert_eq!(offset_of!(SimulatorCheckpoint, model_lengths_m), 136);
    assert_eq!(offset_of!(SimulatorCheckpoint, start_lengths_m), 520);
    assert_eq!(offset_of!(SimulatorCheckpoint, approach_leg), 904);
    // Every payload starts with the header.
    assert_eq!(offset_of!(ActuatorState, header), 0);
    assert_eq!(offset_of!(JointRates, header), 0);
    assert_eq!(offset_of!(Verdict, header), 0);
    assert_eq!(offset_of!(SupervisorStatus, header), 0);
    assert_eq!(offset_of!(GroundTruth, header), 0);
    assert_eq!(offset_of!(Control, header), 0);
    assert_eq!(offset_of!(RunInfo, header), 0);
    assert_eq!(offset_of!(FaultRequest, header), 0);
}

#[test]
fn type_names_are_explicit_and_match_the_trait() {
    assert_eq!(type_name_of::<ActuatorState>(), "vgt::ActuatorState");
    assert_eq!(type_name_of::<JointRates>(), "vgt::JointRates");
    assert_eq!(type_name_of::<Verdict>(), "vgt::Verdict");
    assert_eq!(type_name_of::<SupervisorStatus>(), "vgt::SupervisorStatus");
    assert_eq!(type_name_of::<GroundTruth>(), "vgt::GroundTruth");
    assert_eq!(type_name_of::<Control>(), "vgt::Control");
    assert_eq!(type_name_of::<RunInfo>(), "vgt::RunInfo");
    assert_eq!(type_name_of::<FaultRequest>(), "vgt::FaultRequest");
    assert_eq!(type_name_of::<EmulatorFaults>(), "vgt::EmulatorFaults");
    assert_eq!(type_name_of::<RunJudgement>(), "vgt::RunJudgement");
    fn check<T: Payload>() {
        assert_eq!(type_name_of::<T>(), T::TYPE_NAME);
        assert!(T::SERVICE.pubsub_qos().is_some());
        assert_eq!(T::ID.as_str(), T::SERVICE.suffix());
    }
    check::<ActuatorState>();
    check::<JointRates>();
    check::<Verdict>();
    check::<SupervisorStatus>();
    check::<GroundTruth>();
    check::<Control>();
    check::<RunInfo>();
    check::<FaultRequest>();
}

#[test]
fn valid_payloads_pass() {
    assert_eq!(state().validate(), Ok(()));
    assert_eq!(rates().validate(), Ok(()));
    assert_eq!(approved().validate(), Ok(()));
    assert_eq!(status().validate(), Ok(()));
    assert_eq!(truth().validate(), Ok(()));
    assert_eq!(control().validate(), Ok(()));
    assert_eq!(run_info().validate(), Ok(()));
    assert_eq!(run_info().scenario(), Ok("docking"));
    for kind in FaultKind::ALL {
        let mut f = fault(*kind);
        match kind {
            FaultKind::Crc | FaultKind::Noise | FaultKind::Drop => f.rate = 0.25,
            FaultKind::Late => {
                f.rate = 0.1;
                f.seconds = 0.2;
            }
            FaultKind::Silent | FaultKind::Reboot => f.target = 6,
            FaultKind::Stuck => {
                f.target = 11;
                f.on = 1;
            }
            FaultKind::Alarm => f.target = 0,
            FaultKind::Glitch => {
                f.target = 3;
                f.amount = -200.0;
            }
            FaultKind::Garbage => f.amount = 16.0,
            FaultKind::Clear => {}
        }
        assert_eq!(f.validate(), Ok(()), "{kind}");
    }
    let mut scaled = Verdict::new(3, 0, 3, VerdictKind::Scaled, Reasons::RATE_LIMIT);
    scaled.scale = 0.5;
    scaled.rates_mps[1] = -2e-4;
    assert_eq!(scaled.validate(), Ok(()));
    let stop = Verdict::new(
        3,
        0,
        48,
        VerdictKind::EmergencyStop,
        Reasons::OPERATOR_ESTOP,
    );
    assert_eq!(stop.validate(), Ok(()));
    let full = GroundTruth::new(0, 0, MAX_NODES as u32);
    assert_eq!(full.validate(), Ok(()));
    assert_eq!(full.bays(), Some(MAX_BAYS));
}

#[test]
fn zeroed_payloads_are_rejected() {
    use iceoryx2_bb_elementary_traits::zeroable::Zeroable;
    assert!(matches!(
        ActuatorState::new_zeroed().validate(),
        Err(ContractError::WrongVersion { found: 0, .. })
    ));
    assert!(Verdict::new_zeroed().validate().is_err());
    assert!(Control::new_zeroed().validate().is_err());
    assert!(RunInfo::new_zeroed().validate().is_err());
    assert!(FaultRequest::new_zeroed().validate().is_err());
}

#[test]
fn run_info_and_fault_requests_are_checked() {
    // Text: UTF-8, then zeros only; too long is cut at a character boundary.
    let mut i = run_info();
    i.scenario[20] = b'x';
    assert_eq!(
        i.validate(),
        Err(ContractError::BadText { field: "scenario" })
    );
    let mut i = run_info();
    i.bus[0] = 0xff;
    assert!(i.validate().is_err());
    let mut field = [0u8; 4];
    assert!(!write_text(&mut field, "abcdé"));
    assert_eq!(text_of("f", &field), Ok("abcd"));
    let mut field = [0u8; 5];
    assert!(!write_text(&mut field, "abcdé"));
    assert_eq!(text_of("f", &field), Ok("abcd"));
    // Settings.
    for bad in [0.0, -1.0, f64::NAN] {
        let mut i = run_info();
        i.time_scale = bad;
        assert!(i.validate().is_err(), "time_scale {bad}");
    }
    let mut i = run_info();
    i.baud = 100;
    assert!(i.validate().is_err());
    let mut i = run_info();
    i.wall_period_ns = 0;
    assert!(i.validate().is_err());
    let mut i = run_info();
    i.faults.crc_rate = 1.5;
    assert!(i.validate().is_err());
    let mut i = run_info();
    i.last_fault_outcome = 9;
    assert!(i.validate().is_err());
    i.last_fault_outcome = FaultOutcome::Applied.raw();
    assert_eq!(i.last_fault_outcome(), Ok(Some(FaultOutcome::Applied)));
    // The judgement: known bits, non-negative figures, its outcome text.
    let mut i = run_info();
    i.judgement.known = RunJudgement::TRUTH | RunJudgement::GAP;
    i.judgement.truth_position_m = 2e-4;
    i.judgement.gap_position_m = 5e-5;
    assert!(write_text(&mut i.judgement.outcome, "not-docked"));
    assert_eq!(i.validate(), Ok(()));
    assert!(i.judgement.has(RunJudgement::TRUTH) && !i.judgement.has(RunJudgement::ESTIMATE));
    assert_eq!(i.judgement.outcome(), Ok("not-docked"));
    let mut j = i;
    j.judgement.known = 32;
    assert_eq!(
        j.validate(),
        Err(ContractError::UnknownBits {
            field: "judgement.known",
            bits: 32
        })
    );
    for bad in [-1e-3, f64::NAN, f64::INFINITY] {
        let mut j = i;
        j.judgement.step_gap_m = bad;
        assert!(j.validate().is_err(), "step_gap_m {bad}");
    }
    let mut j = i;
    j.judgement._reserved = 1;
    assert!(j.validate().is_err());
    let mut j = i;
    j.judgement.outcome[20] = b'x';
    assert!(j.validate().is_err());
    // Fault requests: ranges, and the fields a kind does not use must be zero.
    let mut f = fault(FaultKind::Crc);
    f.rate = 1.5;
    assert!(f.validate().is_err());
    f.rate = 0.5;
    f.target = 3;
    assert!(f.validate().is_err(), "crc takes no target");
    let mut f = fault(FaultKind::Silent);
    f.target = 0;
    assert!(f.validate().is_err(), "units start at 1");
    f.target = MAX_UNITS + 1;
    assert!(f.validate().is_err());
    let mut f = fault(FaultKind::Stuck);
    f.target = 48;
    assert!(f.validate().is_err());
    f.target = 2;
    f.on = 2;
    assert!(f.validate().is_err());
    let mut f = fault(FaultKind::Glitch);
    f.amount = 0.5;
    assert!(f.validate().is_err(), "pulses are whole");
    let mut f = fault(FaultKind::Garbage);
    f.amount = 0.0;
    assert!(f.validate().is_err(), "at least one byte");
    f.amount = 2000.0;
    assert!(f.validate().is_err());
    let mut f = fault(FaultKind::Late);
    f.seconds = 61.0;
    assert!(f.validate().is_err());
    let mut f = fault(FaultKind::Clear);
    f.kind = 12;
    assert!(f.validate().is_err());
}

#[test]
fn rejects_wrong_version_and_payload_id() {
    let mut s = state();
    s.header.version = CONTRACT_VERSION + 1;
    assert_eq!(
        s.validate(),
        Err(ContractError::WrongVersion {
            found: CONTRACT_VERSION + 1,
            expected: CONTRACT_VERSION
        })
    );
    let mut s = state();
    s.header.payload = PayloadId::Verdict.raw();
    assert_eq!(
        s.validate(),
        Err(ContractError::WrongPayload {
            found: 3,
            expected: 1
        })
    );
}

#[test]
fn rejects_nan_and_inf() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut s = state();
        s.lengths_m[3] = bad;
        assert_eq!(
            s.validate(),
            Err(ContractError::NotFinite {
                field: "lengths_m",
                index: 3
            })
        );
        // Unused slots too.
        let mut s = state();
        s.lengths_m[40] = bad;
        assert_eq!(
            s.validate(),
            Err(ContractError::NotFinite {
                field: "lengths_m",
                index: 40
            })
        );

        let mut r = rates();
        r.rates_mps[0] = bad;
        assert!(matches!(
            r.validate(),
            Err(ContractError::NotFinite {
                field: "rates_mps",
                ..
            })
        ));
        let mut r = rates();
        r.sigma_min_jd = bad;
        assert!(matches!(
            r.validate(),
            Err(ContractError::NotFinite {
                field: "sigma_min_jd",
                ..
            })
        ));
        let mut r = rates();
        r.task_error[4] = bad;
        assert!(matches!(
            r.validate(),
            Err(ContractError::NotFinite {
                field: "task_error",
                index: 4
            })
        ));
        let mut v = approved();
        v.scale = bad;
        assert!(matches!(
            v.validate(),
            Err(ContractError::NotFinite { field: "scale", .. })
        ));
        let mut v = approved();
        v.rates_mps[11] = bad;
        assert!(v.validate().is_err());
        let mut t = truth();
        t.nodes_m[2][1] = bad;
        assert!(matches!(
            t.validate(),
            Err(ContractError::NotFinite {
                field: "nodes_m",
                index: 7
            })
        ));
        let mut t = truth();
        t.time_s = bad;
        assert!(t.validate().is_err());
    }
}

#[test]
fn rejects_bad_enum_values_and_bits() {
    let mut v = approved();
    v.kind = 0;
    assert_eq!(
        v.validate(),
        Err(ContractError::BadEnum {
            name: "VerdictKind",
            value: 0
        })
    );
    v.kind = 99;
    assert!(v.kind().is_err());
    let mut v = approved();
    v.reasons = 1 << 31;
    assert!(matches!(
        v.validate(),
        Err(ContractError::UnknownBits {
            field: "Reasons",
            ..
        })
    ));
    let mut r = rates();
    r.stage = 77;
    assert!(matches!(
        r.validate(),
        Err(ContractError::BadEnum {
            name: "ScenarioStage",
            value: 77
        })
    ));
    let mut s = status();
    s.mode = 0xdead_beef;
    assert!(s.validate().is_err());
    let mut s = status();
    s.latched_faults = 1 << 30;
    assert!(s.validate().is_err());
    let mut s = state();
    s.axis_status[0] = 1 << 20;
    assert!(matches!(
        s.validate(),
        Err(ContractError::UnknownBits {
            field: "AxisStatus",
            ..
        })
    ));
    let mut c = control();
    c.command = 4;
    assert!(c.validate().is_err());
    assert!(Notification::from_event_id(usize::MAX).is_err());
    assert!(Notification::from_event_id(0).is_err());
    for n in Notification::ALL {
        assert_eq!(Notification::from_event_id(n.event_id()), Ok(*n));
    }
    for k in VerdictKind::ALL {
        assert_eq!(VerdictKind::from_raw(k.raw()), Ok(*k));
    }
}

#[test]
fn rejects_counts_out_of_range() {
    for bad in [0u32, 1, 2, 4, 49, 51, u32::MAX] {
        let mut s = state();
        s.axis_count = bad;
        assert!(
            matches!(
                s.validate(),
                Err(ContractError::CountOutOfRange {
                    field: "axis_count",
                    ..
                }) | Err(ContractError::UnusedNotZero { .. })
            ),
            "axis_count {bad}: {:?}",
            s.validate()
        );
        // Accessors never panic on a bad count.
        assert!(s.lengths().len() <= MAX_AXES);
    }
    let mut s = state();
    s.axis_count = 51;
    assert!(matches!(
        s.validate(),
        Err(ContractError::CountOutOfRange { value: 51, .. })
    ));
    // A count smaller than the data leaves non-zero entries beyond it.
    let mut s = state();
    s.axis_count = 9;
    assert_eq!(
        s.validate(),
        Err(ContractError::UnusedNotZero {
            field: "lengths_m",
            index: 9
        })
    );
    for bad in [0u32, 3, 6, 10, 12, 102, u32::MAX] {
        let mut t = truth();
        t.node_count = bad;
        assert!(
            matches!(
                t.validate(),
                Err(ContractError::CountOutOfRange {
                    field: "node_count",
                    ..
                })
            ),
            "node_count {bad}"
        );
        assert!(t.nodes().len() <= MAX_NODES);
    }
    let mut v = approved();
    v.axis_count = 60;
    assert!(v.validate().is_err());
    assert!(v.rates().len() <= MAX_AXES);
}

#[test]
fn step_counters_read_as_the_summary_line() {
    assert_eq!(
        state().counters.to_string(),
        "steps 8: executed 5, held 3 (2 episodes), missed deadlines 2, overruns 1, skipped 0, longest bus cycle 33.0 ms"
    );
}

#[test]
fn rejects_inconsistent_step_counters() {
    let mut s = state();
    s.counters.executed += 1;
    assert!(matches!(
        s.validate(),
        Err(ContractError::Inconsistent { .. })
    ));
    let mut s = state();
    s.counters.hold_episodes = 4;
    assert!(matches!(
        s.validate(),
        Err(ContractError::Inconsistent { .. })
    ));
    let mut s = state();
    s.counters.missed_deadlines = 4;
    assert!(matches!(
        s.validate(),
        Err(ContractError::Inconsistent { .. })
    ));
    let mut s = state();
    s.counters.bus_cycle_ns = s.counters.max_bus_cycle_ns + 1;
    assert!(matches!(
        s.validate(),
        Err(ContractError::Inconsistent { .. })
    ));
    let mut s = state();
    s.counters.steps = u64::MAX;
    s.counters.executed = u64::MAX;
    assert!(s.validate().is_err(), "an overflowing sum is not the count");
}

#[test]
fn rejects_out_of_range_and_inconsistent_values() {
    let mut s = state();
    s.lengths_m[0] = -0.4;
    assert_eq!(
        s.validate(),
        Err(ContractError::OutOfRange {
            field: "lengths_m",
            index: 0
        })
    );
    let mut s = state();
    s.latched = 1 << 31;
    assert!(matches!(
        s.validate(),
        Err(ContractError::UnknownBits { .. })
    ));
    // Executed rates need the verdict they came from.
    let mut s = state();
    s.executed_rates_mps[0] = 1e-4;
    assert!(matches!(
        s.validate(),
        Err(ContractError::Inconsistent { .. })
    ));
    s.executed_verdict = 3;
    assert_eq!(s.validate(), Ok(()));
    s.executed_rates_mps[20] = 1e-4;
    assert!(matches!(
        s.validate(),
        Err(ContractError::UnusedNotZero { .. })
    ));
    // The proxy's latch is among the latched faults.
    let mut st = status();
    st.proxy_latched = Reasons::BUS_FAULT.bits();
    assert!(st.validate().is_err());
    st.latched_faults = (Reasons::BUS_FAULT | Reasons::AXIS_FAULT).bits();
    st.mode = SupervisorMode::Holding.raw();
    assert_eq!(st.validate(), Ok(()));
    let mut c = control();
    c._reserved = 1;
    assert!(c.validate().is_err());
    let mut c = control();
    c.reasons = (Reasons::LATCH_TIMEOUT | Reasons::BUS_FAULT).bits();
    assert_eq!(c.validate(), Ok(()));
    // The checkpoint: empty is never valid; a unit attitude, positive lengths.
    assert!(SimulatorCheckpoint::EMPTY.validate().is_err());
    let mut cp = SimulatorCheckpoint::new(5, 0, 12);
    cp.model_lengths_m[..12].fill(0.5);
    cp.start_lengths_m[..12].fill(0.51);
    assert_eq!(cp.validate(), Ok(()));
    assert_eq!(cp.outcome(), Ok(None));
    let mut bad = cp;
    bad.attitude = [1.0, 1.0, 0.0, 0.0];
    assert!(bad.validate().is_err());
    let mut bad = cp;
    bad.outcome = 9;
    assert!(bad.validate().is_err());
    bad.outcome = RunOutcome::Docked.raw();
    assert_eq!(bad.outcome(), Ok(Some(RunOutcome::Docked)));
    let mut bad = cp;
    bad.start_lengths_m[3] = 0.0;
    assert!(bad.validate().is_err());
    let mut bad = cp;
    bad.approach_leg = 7;
    assert_eq!(bad.validate(), Ok(()));
    bad._reserved = 1;
    assert!(bad.validate().is_err());
    let mut r = rates();
    r.period_s = 0.0;
    assert!(r.validate().is_err());
    let mut r = rates();
    r.sigma_min_task = -1e-9;
    assert!(r.validate().is_err());
    let mut r = rates();
    r.source_step = r.header.step + 1;
    assert!(matches!(
        r.validate(),
        Err(ContractError::Inconsistent { .. })
    ));
    // Verdict consistency.
    let mut v = approved();
    v.scale = 0.5;
    assert!(matches!(
        v.validate(),
        Err(ContractError::Inconsistent { .. })
    ));
    let mut v = approved();
    v.reasons = Reasons::RATE_LIMIT.bits();
    assert!(v.validate().is_err());
    let mut v = Verdict::new(1, 0, 3, VerdictKind::Scaled, Reasons::RATE_LIMIT);
    v.scale = 1.0;
    assert!(v.validate().is_err());
    v.scale = 0.5;
    v.reasons = 0;
    assert!(v.validate().is_err());
    let mut v = Verdict::new(1, 0, 3, VerdictKind::Held, Reasons::NO_COMMAND);
    assert_eq!(v.validate(), Ok(()));
    v.rates_mps[0] = 1e-3;
    assert!(v.validate().is_err());
    let v = Verdict::new(1, 0, 3, VerdictKind::EmergencyStop, Reasons::EMPTY);
    assert!(v.validate().is_err());
    let mut v = approved();
    v.scale = 1.5;
    assert!(matches!(
        v.validate(),
        Err(ContractError::OutOfRange { field: "scale", .. })
    ));
    // Supervisor status consistency.
    let s = SupervisorStatus::new(1, 0, SupervisorMode::EmergencyStop);
    assert!(s.validate().is_err());
    let mut s = status();
    s.approved = s.commands_checked + 1;
    assert!(s.validate().is_err());
    let mut s = status();
    s.approved = u64::MAX;
    s.held = u64::MAX;
    assert!(s.validate().is_err());
    let mut t = truth();
    t.time_s = -1.0;
    assert!(t.validate().is_err());
}

#[test]
fn errors_display_without_heap() {
    use core::fmt::Write;
    struct Buf([u8; 256], usize);
    impl Write for Buf {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            let end = self.1 + s.len();
            if end > self.0.len() {
                return Err(core::fmt::Error);
            }
            self.0[self.1..end].copy_from_slice(s.as_bytes());
            self.1 = end;
            Ok(())
        }
    }
    let mut b = Buf([0; 256], 0);
    write!(
        b,
        "{}",
        ContractError::NotFinite {
            field: "lengths_m",
            index: 3
        }
    )
    .unwrap();
    assert_eq!(&b.0[..b.1], b"lengths_m[3] is NaN or infinite");
    assert_eq!(
        (Reasons::RATE_LIMIT | Reasons::LATCHED).to_string(),
        "rate_limit|latched"
    );
    assert_eq!(Reasons::EMPTY.to_string(), "none");
    assert_eq!(VerdictKind::EmergencyStop.to_string(), "emergency_stop");
}

#[test]
fn prefixes_and_service_names() {
    let p = Prefix::new("test-ipc_42/run.1").unwrap();
    let mut name = String::new();
    ServiceId::ActuatorState.write_name(&p, &mut name).unwrap();
    assert_eq!(name, "test-ipc_42/run.1/actuator_state");
    assert_eq!(Prefix::default().as_str(), DEFAULT_PREFIX);
    assert_eq!(Prefix::new(""), Err(PrefixError::Empty));
    assert_eq!(
        Prefix::new("a b"),
        Err(PrefixError::BadCharacter { position: 1 })
    );
    assert_eq!(Prefix::new("/a"), Err(PrefixError::BadSeparator));
    assert_eq!(Prefix::new("a/"), Err(PrefixError::BadSeparator));
    assert_eq!(Prefix::new("a//b"), Err(PrefixError::BadSeparator));
    assert_eq!(
        Prefix::new("é"),
        Err(PrefixError::BadCharacter { position: 0 })
    );
    let long = "x".repeat(MAX_PREFIX_LEN + 1);
    assert_eq!(
        Prefix::new(&long),
        Err(PrefixError::TooLong {
            len: MAX_PREFIX_LEN + 1
        })
    );
    assert!(Prefix::new(&long[..MAX_PREFIX_LEN]).is_ok());
    let suffixes: Vec<_> = ServiceId::ALL.iter().map(|s| s.suffix()).collect();
    assert_eq!(
        suffixes,
        [
            "actuator_state",
            "joint_rates",
            "verdict",
            "supervisor_status",
            "ground_truth",
            "control",
            "estop",
            "run_info",
            "fault_request"
        ]
    );
}

#[test]
fn qos_is_coherent() {
    for s in ServiceId::ALL {
        let e = s.event_qos();
        assert!(e.event_id_max_value >= Notification::EmergencyStop.event_id());
        assert!(e.max_nodes >= 8);
        if let Some(q) = s.pubsub_qos() {
            assert!(q.enable_safe_overflow, "{s}: a publisher must never block");
            assert!(q.subscriber_max_buffer_size >= q.history_size.max(1));
            assert!(q.max_subscribers >= 4);
            assert!(
                e.max_notifiers >= q.max_publishers,
                "{s}: one notifier per publisher"
            );
        }
    }
    // One publisher (and one notifier) per role: a second process is refused at open.
    for s in [
        ServiceId::ActuatorState,
        ServiceId::JointRates,
        ServiceId::Verdict,
        ServiceId::SupervisorStatus,
    ] {
        assert_eq!(s.pubsub_qos().unwrap().max_publishers, 1, "{s}");
        assert_eq!(s.event_qos().max_notifiers, 1, "{s}");
    }
    assert!(ServiceId::SimulatorCheckpoint.pubsub_qos().is_none());
    assert!(!ServiceId::ALL.contains(&ServiceId::SimulatorCheckpoint));
    assert!(ServiceId::Control.pubsub_qos().unwrap().max_publishers > 2);
    assert!(ServiceId::EmergencyStop.event_qos().max_notifiers > 2);
    assert!(ServiceId::EmergencyStop.pubsub_qos().is_none());
    // Commands are never replayed.
    assert_eq!(ServiceId::JointRates.pubsub_qos().unwrap().history_size, 0);
    assert_eq!(ServiceId::Verdict.pubsub_qos().unwrap().history_size, 0);
    assert_eq!(ServiceId::Control.pubsub_qos().unwrap().history_size, 0);
    assert_eq!(
        ServiceId::FaultRequest.pubsub_qos().unwrap().history_size,
        0
    );
    // One launcher per run; a late tool gets its settings at once, whatever the period.
    let run = ServiceId::RunInfo.pubsub_qos().unwrap();
    assert_eq!((run.max_publishers, run.history_size), (1, 1));
    assert_eq!(
        ServiceId::RunInfo
            .event_qos()
            .deadline
            .duration(Duration::from_millis(100)),
        None
    );
    let period = Duration::from_millis(100);
    assert_eq!(
        ServiceId::Verdict.event_qos().deadline.duration(period),
        Some(Duration::from_millis(200))
    );
    assert_eq!(
        ServiceId::Control.event_qos().deadline.duration(period),
        None
    );
    assert_eq!(Deadline::Periods(2).duration(Duration::ZERO), None);
}
