//! The proxy and the emulator over a real pseudo-terminal pair: a length profile on all 12
//! axes, read-back to one encoder pulse, the synchronised start, identification and refusal.

mod common;

use actuator_proxy::error::{StartError, StepError};
use actuator_proxy::master::BusMaster;
use actuator_proxy::proxy::ActuatorProxy;
use bus_protocol::line;
use bus_protocol::registers::{
    axis_flags, unit_id, AxisCommandBlock, Command, MotionState, AXES_PER_UNIT,
};
use common::*;
use std::time::Duration;

#[test]
fn profile_on_twelve_axes_reads_back_within_one_pulse() {
    let mut ecfg = emu_config(115_200);
    ecfg.emulator.structure = true;
    let emu = spawn(&ecfg);
    let pcfg = proxy_config(115_200);
    let mut proxy = connect(&emu, &pcfg);
    let rig = rig();
    let mpp = rig.metres_per_pulse();
    let mut reads: Vec<Vec<i32>> = Vec::new();
    let mut lengths: Vec<Vec<f64>> = Vec::new();
    let steps = drive(&mut proxy, 3.0, 6.0, sine_lengths, |r| {
        assert!(r.released, "step {} not released: {:?}", r.seq, r.faults);
        assert!(
            r.faults.is_empty(),
            "faults on a clean line: {:?}",
            r.faults
        );
        reads.push(r.axes().iter().map(|a| a.position_pulses).collect());
        lengths.push(r.axes().iter().map(|a| a.length_m).collect());
    })
    .unwrap_or_else(|r| panic!("fatal fault: {:?}", r.faults));
    // 3 s of profile at the rig's 0.25 s period, then the settling steps.
    assert!(steps >= 12, "only {steps} steps");

    // Every read-back equals what the processors reported, and is within one pulse of the
    // true length at the instant the processor answered.
    let log = emu.handle.log();
    for u in 0..6u8 {
        let served: Vec<_> = log
            .status_reads
            .iter()
            .filter(|s| s.unit == u + 1)
            .collect();
        assert!(served.len() >= reads.len());
        let tail = &served[served.len() - reads.len()..];
        for (k, s) in tail.iter().enumerate() {
            for a in 0..AXES_PER_UNIT {
                let i = usize::from(u) * AXES_PER_UNIT + a;
                assert_eq!(reads[k][i], s.encoders[a], "step {k} actuator {i}");
                let err = (lengths[k][i] - s.true_lengths_m[a]).abs();
                assert!(
                    err <= mpp,
                    "step {k} actuator {i}: read-back {} m, true {} m ({} pulses off)",
                    lengths[k][i],
                    s.true_lengths_m[a],
                    err / mpp
                );
            }
        }
    }
    // The final read-back matches the truth and the targets.
    let r = proxy.read_back();
    let truth = emu.handle.truth();
    for (i, a) in r.axes().iter().enumerate() {
        assert_eq!(a.position_pulses, a.target_pulses, "actuator {i}");
        assert!(
            (a.length_m - truth.lengths_m[i]).abs() <= mpp,
            "actuator {i}"
        );
    }
    // Every step was one synchronised release of all twelve axes.
    assert!(log.releases.len() >= steps);
    for ev in log.releases.iter().rev().take(steps) {
        assert!(ev.broadcast);
    }
    // The structure moved with the actuators and kept its nodes.
    assert_eq!(truth.nodes_m.len(), 3 * (2 * rig.bays + 1));
    assert!(
        truth.structure_error.is_none(),
        "{:?}",
        truth.structure_error
    );
    assert!(truth.structure_t_s > 2.0);
    let stats = r.stats;
    assert_eq!(
        stats.retries + stats.crc_errors + stats.timeouts,
        0,
        "{stats:?}"
    );
    drop(proxy);
    emu.shutdown().expect("emulator ends cleanly");
}

#[test]
fn synchronised_start_holds_until_the_broadcast() {
    let emu = spawn(&emu_config(115_200));
    let cfg = proxy_config(115_200);
    let port = line::open(&emu.slave_path, &cfg.bus).unwrap();
    let mut m = BusMaster::new(port, cfg.bus.timing(), cfg.master);
    let mut start = [0i32; 12];
    for u in 0..6 {
        m.configure(unit_id(u), 3000).unwrap();
        let s = m.read_status(unit_id(u)).unwrap();
        for k in 0..2 {
            start[2 * u + k] = s.axes[k].position_pulses;
        }
    }
    // Load all twelve, one processor after the other.
    for u in 0..6 {
        let mut blocks = [AxisCommandBlock::default(); 2];
        for (k, b) in blocks.iter_mut().enumerate() {
            *b = AxisCommandBlock {
                command: Command::Move.code(),
                seq: 42,
                target_pulses: start[2 * u + k] + 60,
                speed: 9000,
                accel: 167,
                decel: 167,
            };
        }
        m.load(unit_id(u), &blocks).unwrap();
    }
    // Nothing moves while they wait.
    std::thread::sleep(Duration::from_millis(300));
    for u in 0..6 {
        let s = m.read_status(unit_id(u)).unwrap();
        for k in 0..2 {
            let a = s.axes[k];
            assert_eq!(a.position_pulses, start[2 * u + k]);
            assert_eq!(a.motion_state, MotionState::Loaded.code());
            assert!(a.flag(axis_flags::LOADED) && !a.flag(axis_flags::MOVING));
        }
    }
    let before = emu.handle.log().releases.len();
    m.release_all(42).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let log = emu.handle.log();
    assert_eq!(
        log.releases.len(),
        before + 1,
        "one broadcast frame released everything"
    );
    let ev = &log.releases[before];
    assert!(ev.broadcast && ev.seq == 42);
    let mut started = ev.started.clone();
    started.sort();
    assert_eq!(started, (0..12).collect::<Vec<_>>());
    for u in 0..6 {
        let s = m.read_status(unit_id(u)).unwrap();
        for k in 0..2 {
            assert!(s.axes[k].flag(axis_flags::MOVING));
            assert_eq!(s.axes[k].applied_seq, 42);
        }
    }
    // A release with another sequence number starts nothing and says why.
    let mut blocks = [AxisCommandBlock::default(); 2];
    blocks[0] = AxisCommandBlock {
        command: Command::Move.code(),
        seq: 50,
        target_pulses: start[0],
        speed: 9000,
        accel: 167,
        decel: 167,
    };
    m.load(unit_id(0), &blocks).unwrap();
    m.release_all(51).unwrap();
    let s = m.read_status(unit_id(0)).unwrap();
    assert_eq!(
        s.axes[0].result,
        bus_protocol::registers::ExecResult::RejectedStale.code()
    );
}

#[test]
fn proxy_refuses_to_run_when_a_processor_is_missing() {
    let mut ecfg = emu_config(115_200);
    ecfg.faults.silent_units = vec![4];
    let emu = spawn(&ecfg);
    let cfg = proxy_config(115_200);
    let port = line::open(&emu.slave_path, &cfg.bus).unwrap();
    let err = match ActuatorProxy::connect(port, &rig(), &cfg) {
        Ok(_) => panic!("connected without processor 4"),
        Err(e) => e,
    };
    match &err {
        StartError::ProcessorMissing {
            unit, first_axis, ..
        } => {
            assert_eq!(*unit, 4);
            assert_eq!(*first_axis, 6);
        }
        other => panic!("unexpected error {other:?}"),
    }
    let msg = err.to_string();
    assert!(
        msg.contains("processor 4") && msg.contains("does not answer"),
        "{msg}"
    );
}

#[test]
fn rates_are_integrated_into_targets() {
    let emu = spawn(&emu_config(1_000_000));
    let mut proxy = connect(&emu, &proxy_config(1_000_000));
    let start: Vec<i32> = proxy
        .report()
        .axes()
        .iter()
        .map(|a| a.position_pulses)
        .collect();
    let rate = 0.0006; // m/s, half the rated speed
    let rates: Vec<f64> = (0..12)
        .map(|i| if i % 2 == 0 { rate } else { -rate })
        .collect();
    for _ in 0..10 {
        let r = proxy.step_rates(&rates, 0.1).unwrap();
        assert!(!r.has_fatal(), "{:?}", r.faults);
        std::thread::sleep(Duration::from_millis(50));
    }
    let expect = (rate * 1.0 / rig().metres_per_pulse()).round() as i32; // 50 pulses
    let r = proxy.report();
    for (i, a) in r.axes().iter().enumerate() {
        let d = a.target_pulses - start[i];
        let want = if i % 2 == 0 { expect } else { -expect };
        assert!(
            (d - want).abs() <= 1,
            "actuator {i}: target moved {d}, expected {want}"
        );
    }
    // A rate below one pulse per step is not lost to rounding: 0.25 pulse per step.
    let slow = 0.25 * rig().metres_per_pulse() / 0.1;
    let start: Vec<i32> = proxy
        .report()
        .axes()
        .iter()
        .map(|a| a.target_pulses)
        .collect();
    for _ in 0..20 {
        proxy.step_rates(&[slow; 12], 0.1).unwrap();
    }
    for (i, a) in proxy.report().axes().iter().enumerate() {
        assert!(
            (a.target_pulses - start[i] - 5).abs() <= 1,
            "actuator {i}: {} pulses for 5",
            a.target_pulses - start[i]
        );
    }
    // Too fast or out of range never reaches the bus.
    let before = proxy.report().stats.transactions;
    let too_fast = vec![0.01; 12];
    assert!(matches!(
        proxy.step_rates(&too_fast, 0.1),
        Err(StepError::TooFast { .. })
    ));
    let mut out = vec![0.51; 12];
    out[3] = 0.7;
    assert!(matches!(
        proxy.step_lengths(&out),
        Err(StepError::OutOfRange { actuator: 3, .. })
    ));
    assert!(matches!(
        proxy.step_lengths(&[0.5; 3]),
        Err(StepError::WrongLength { .. })
    ));
    let mut nan = vec![0.51; 12];
    nan[0] = f64::NAN;
    assert!(matches!(
        proxy.step_lengths(&nan),
        Err(StepError::NonFinite { actuator: 0 })
    ));
    assert_eq!(proxy.read_back().stats.transactions, before + 6);
}
