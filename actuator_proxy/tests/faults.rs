//! Every injectable fault of the emulator, over a real pseudo-terminal pair: the proxy
//! detects it, reports it, never acts on a corrupted frame; the drive watchdog stops the
//! axes when the proxy goes silent; a broadcast lost to noise is repeated to each processor.

mod common;

use actuator_proxy::master::BusMaster;
use actuator_proxy::proxy::{Fault, StepReport};
use bus_protocol::line;
use bus_protocol::registers::{
    axis_flags, unit_id, AlarmCode, AxisCommandBlock, Command, StopCause, AXES_PER_UNIT,
};
use common::*;
use rig_emulator::emulator::{EmulatorHandle, StatusServe};
use rig_emulator::faults::FaultCommand;
use std::time::{Duration, Instant};

/// Per-unit sequences of what the proxy read back.
#[derive(Default)]
struct Reads(Vec<Vec<[i32; 2]>>);

impl Reads {
    fn record(&mut self, r: &StepReport) {
        if self.0.is_empty() {
            self.0 = vec![Vec::new(); 6];
        }
        for u in 0..6 {
            let a = &r.axes()[2 * u..2 * u + 2];
            if a[0].fresh && a[1].fresh {
                self.0[u].push([a[0].position_pulses, a[1].position_pulses]);
            }
        }
    }

    /// Every value the proxy accepted is what a processor really reported, in order:
    /// nothing from a corrupted frame got through.
    fn check_against(&self, served: &[StatusServe]) {
        for (u, reads) in self.0.iter().enumerate() {
            let sv: Vec<[i32; 2]> = served
                .iter()
                .filter(|s| usize::from(s.unit) == u + 1)
                .map(|s| s.encoders)
                .collect();
            let mut it = sv.iter();
            for (k, r) in reads.iter().enumerate() {
                assert!(
                    it.any(|s| s == r),
                    "unit {}: read {k} {r:?} was never reported by the processor",
                    u + 1
                );
            }
        }
    }
}

fn run_clean_profile(
    emu: &rig_emulator::emulator::PtyEmulator,
    baud: u32,
    duration_s: f64,
    response_timeout_s: f64,
) -> (Reads, StepReport, Vec<Fault>) {
    // A line this bad needs more than the default two retries per transaction.
    let mut pcfg = proxy_config(baud);
    pcfg.master.retries = 4;
    pcfg.master.response_timeout_s = response_timeout_s;
    let mut proxy = connect(emu, &pcfg);
    let mut reads = Reads::default();
    let mut seen = Vec::new();
    drive(&mut proxy, duration_s, 8.0, sine_lengths, |r| {
        reads.record(r);
        seen.extend(r.faults.iter().copied());
    })
    .unwrap_or_else(|r| panic!("fatal fault: {:?}", r.faults));
    let last = proxy.read_back().clone();
    (reads, last, seen)
}

#[test]
fn corrupted_replies_are_rejected_and_retried() {
    let mut cfg = emu_config(1_000_000);
    cfg.faults.crc_error_rate = 0.1;
    cfg.faults.seed = 11;
    let emu = spawn(&cfg);
    // 4 s: about 100 replies (six a step), some 10 of them corrupted.
    let (reads, last, seen) = run_clean_profile(&emu, 1_000_000, 4.0, 0.15);
    let log = emu.handle.log();
    assert!(log.replies_corrupted >= 5, "{log:?}");
    assert_eq!(
        last.stats.crc_errors, log.replies_corrupted,
        "every corrupted reply rejected"
    );
    assert!(seen.iter().any(|f| matches!(
        f,
        Fault::BusRecovered {
            error: actuator_proxy::error::BusError::Crc { .. },
            ..
        }
    )));
    reads.check_against(&log.status_reads);
}

#[test]
fn noisy_requests_are_never_executed() {
    let mut cfg = emu_config(1_000_000);
    cfg.faults.request_noise_rate = 0.1;
    cfg.faults.seed = 5;
    let emu = spawn(&cfg);
    let (reads, last, _seen) = run_clean_profile(&emu, 1_000_000, 2.0, 0.05);
    let log = emu.handle.log();
    assert!(log.requests_noised >= 5, "{log:?}");
    assert_eq!(log.noised_accepted, 0, "a frame hit by noise was executed");
    assert!(log.frames_bad >= log.requests_noised);
    assert!(last.stats.timeouts > 0);
    reads.check_against(&log.status_reads);
}

#[test]
fn dropped_and_late_replies_are_survived() {
    let mut cfg = emu_config(1_000_000);
    cfg.faults.drop_reply_rate = 0.04;
    cfg.faults.late_reply_rate = 0.04;
    cfg.faults.late_reply_delay_s = 0.15;
    cfg.faults.seed = 3;
    let emu = spawn(&cfg);
    // The timeout must be shorter than the late delay for a reply to be "late"; the
    // emulator answers nothing else while it holds a late reply back.
    // 5 s: about 130 replies (six a step), some 10 of them dropped or late.
    let (reads, last, seen) = run_clean_profile(&emu, 1_000_000, 5.0, 0.06);
    let log = emu.handle.log();
    assert!(log.replies_dropped + log.replies_late >= 3, "{log:?}");
    assert!(last.stats.timeouts >= log.replies_dropped);
    assert!(seen.iter().any(|f| matches!(f, Fault::BusRecovered { .. })));
    if log.replies_late > 0 {
        assert!(
            last.stats.stray_bytes > 0,
            "late replies were not discarded"
        );
    }
    reads.check_against(&log.status_reads);
}

#[test]
fn garbage_on_the_line_costs_at_most_a_retry() {
    let emu = spawn(&emu_config(115_200));
    let h = emu.handle.clone();
    let mut proxy = connect(&emu, &proxy_config(115_200));
    let mut n = 0;
    let mut reads = Reads::default();
    drive(&mut proxy, 2.0, 8.0, sine_lengths, |r| {
        n += 1;
        if n % 3 == 0 {
            h.inject(FaultCommand::Garbage { bytes: 37 });
        }
        reads.record(r);
    })
    .unwrap_or_else(|r| panic!("fatal fault: {:?}", r.faults));
    let s = proxy.read_back().stats;
    assert!(emu.handle.log().garbage_bytes >= 37 * 3);
    assert!(s.stray_bytes > 0, "{s:?}");
    // No transaction needed more than its retries: nothing failed.
    assert_eq!(s.failures, 0, "{s:?}");
    reads.check_against(&emu.handle.log().status_reads);
}

/// Runs the sine profile until a fatal fault, injecting `fault` after `after_s`.
fn until_fault(
    h: &EmulatorHandle,
    proxy: &mut Proxy,
    after_s: f64,
    fault: FaultCommand,
) -> StepReport {
    let t0 = Instant::now();
    let mut injected = false;
    let r = drive(proxy, 8.0, 1.0, sine_lengths, |_| {
        if !injected && t0.elapsed().as_secs_f64() > after_s {
            h.inject(fault);
            injected = true;
        }
    });
    match r {
        Err(rep) => *rep,
        Ok(_) => panic!("{fault:?} was not detected"),
    }
}

fn moving(h: &EmulatorHandle, over: Duration) -> Vec<bool> {
    let a = h.truth().lengths_m;
    std::thread::sleep(over);
    let b = h.truth().lengths_m;
    a.iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs() > 1e-7)
        .collect()
}

#[test]
fn silent_processor_is_reported_and_the_others_stop() {
    let emu = spawn(&emu_config(115_200));
    let h = emu.handle.clone();
    let mut proxy = connect(&emu, &proxy_config(115_200));
    let rep = until_fault(
        &h,
        &mut proxy,
        0.6,
        FaultCommand::Silent { unit: 3, on: true },
    );
    assert!(
        rep.faults
            .iter()
            .any(|f| matches!(f, Fault::UnitUnreachable { unit: 3, .. })),
        "{:?}",
        rep.faults
    );
    assert!(rep.holding && proxy.holding());
    // Every axis stops: the reachable ones on the proxy's DECEL_STOP, the silent
    // processor's on its own watchdog.
    std::thread::sleep(Duration::from_millis(1500));
    assert!(moving(&h, Duration::from_millis(300)).iter().all(|m| !m));
    let r = proxy.read_back();
    for (i, a) in r.axes().iter().enumerate() {
        if i / 2 == 2 {
            assert!(!a.fresh, "actuator {i} of the silent processor read back");
        } else {
            assert!(a.fresh);
            assert!(
                !a.status.flag(axis_flags::MOVING),
                "actuator {i} still moving"
            );
        }
    }
    assert!(matches!(
        proxy.step_lengths(&[0.51; 12]),
        Err(actuator_proxy::error::StepError::Holding)
    ));
}

#[test]
fn stuck_axis_is_detected() {
    let emu = spawn(&emu_config(1_000_000));
    let h = emu.handle.clone();
    let mut proxy = connect(&emu, &proxy_config(1_000_000));
    let rep = until_fault(
        &h,
        &mut proxy,
        0.4,
        FaultCommand::Stuck { axis: 4, on: true },
    );
    assert!(
        rep.faults.iter().any(|f| matches!(
            f,
            Fault::Stalled { actuator: 4 } | Fault::FollowingError { actuator: 4 }
        )),
        "{:?}",
        rep.faults
    );
    assert!(rep.faults.iter().filter(|f| f.is_fatal()).all(|f| matches!(
        f,
        Fault::Stalled { actuator: 4 } | Fault::FollowingError { actuator: 4 }
    )));
}

#[test]
fn axis_alarm_is_detected_and_reset() {
    let emu = spawn(&emu_config(1_000_000));
    let h = emu.handle.clone();
    let mut proxy = connect(&emu, &proxy_config(1_000_000));
    let rep = until_fault(&h, &mut proxy, 0.3, FaultCommand::Alarm { axis: 7 });
    assert!(
        rep.faults.iter().any(|f| *f
            == Fault::AxisAlarm {
                actuator: 7,
                code: AlarmCode::DriveFault.code()
            }),
        "{:?}",
        rep.faults
    );
    assert_eq!(rep.axes()[7].status.stop_cause, StopCause::Alarm.code());
    // The operator's reset clears it and the proxy runs again.
    std::thread::sleep(Duration::from_millis(800));
    let r = proxy.reset().expect("reset");
    assert!(!r.has_fatal(), "{:?}", r.faults);
    let targets: Vec<f64> = r.axes().iter().map(|a| a.length_m).collect();
    let r = proxy.step_lengths(&targets).unwrap();
    assert!(!r.has_fatal(), "{:?}", r.faults);
}

#[test]
fn encoder_glitch_is_detected() {
    let emu = spawn(&emu_config(1_000_000));
    let h = emu.handle.clone();
    let mut proxy = connect(&emu, &proxy_config(1_000_000));
    let rep = until_fault(
        &h,
        &mut proxy,
        0.3,
        FaultCommand::Glitch {
            axis: 2,
            pulses: 120,
        },
    );
    assert!(
        rep.faults
            .iter()
            .any(|f| matches!(f, Fault::EncoderJump { actuator: 2, .. })),
        "{:?}",
        rep.faults
    );
}

#[test]
fn small_encoder_glitch_is_caught_by_the_drive() {
    // A glitch just beyond the overflow limit (41.7 pulses): the drive's deviation counter
    // overflows at once, the proxy's jump check sees it too.
    let emu = spawn(&emu_config(1_000_000));
    let h = emu.handle.clone();
    let mut proxy = connect(&emu, &proxy_config(1_000_000));
    let rep = until_fault(
        &h,
        &mut proxy,
        0.3,
        FaultCommand::Glitch {
            axis: 9,
            pulses: -45,
        },
    );
    assert!(
        rep.faults.iter().any(|f| matches!(
            f,
            Fault::EncoderJump { actuator: 9, .. } | Fault::FollowingError { actuator: 9 }
        )),
        "{:?}",
        rep.faults
    );
}

#[test]
fn reboot_is_detected_as_lost_state() {
    let emu = spawn(&emu_config(1_000_000));
    let h = emu.handle.clone();
    let mut proxy = connect(&emu, &proxy_config(1_000_000));
    let rep = until_fault(
        &h,
        &mut proxy,
        0.3,
        FaultCommand::Reboot {
            unit: 5,
            down_s: 0.3,
        },
    );
    assert!(
        rep.faults.iter().any(|f| matches!(
            f,
            Fault::UnitUnreachable { unit: 5, .. } | Fault::UnitRebooted { unit: 5, .. }
        )),
        "{:?}",
        rep.faults
    );
    // Once it is back it says so: new boot count, not configured.
    let end = Instant::now() + Duration::from_secs(5);
    let r = loop {
        std::thread::sleep(Duration::from_millis(100));
        let r = proxy.read_back();
        if r.axes()[8].fresh || Instant::now() > end {
            break r.clone();
        }
    };
    assert!(
        r.faults.iter().any(|f| matches!(
            f,
            Fault::UnitRebooted {
                unit: 5,
                boot_count: 2
            }
        )),
        "{:?}",
        r.faults
    );
    // Its counters restarted at zero (the position reference is gone), and it refused to
    // move although it may have been sent a MOVE before the proxy noticed.
    assert_eq!(r.axes()[8].position_pulses, 0);
    assert_eq!(r.axes()[9].position_pulses, 0);
    // An instant reboot (no silence) is caught by the boot counter alone.
    let r = proxy.reset().expect("reset accepts the new boot");
    assert!(!r.has_fatal(), "{:?}", r.faults);
    h.inject(FaultCommand::Reboot {
        unit: 2,
        down_s: 0.0,
    });
    std::thread::sleep(Duration::from_millis(100));
    let r = proxy.read_back();
    assert!(
        r.faults.iter().any(|f| matches!(
            f,
            Fault::UnitRebooted {
                unit: 2,
                boot_count: 2
            }
        )),
        "{:?}",
        r.faults
    );
}

#[test]
fn drive_watchdog_stops_every_axis_when_the_proxy_goes_silent() {
    let emu = spawn(&emu_config(1_000_000));
    let h = emu.handle.clone();
    let mut pcfg = proxy_config(1_000_000);
    pcfg.master.watchdog_s = None; // the rig's 0.5 s
    let mut proxy = connect(&emu, &pcfg);
    // One long move on every axis (5 mm, about 5 s at rated speed), then silence.
    let far: Vec<f64> = (0..12)
        .map(|i| if i % 2 == 0 { 0.5151 } else { 0.5049 })
        .collect();
    let r = proxy.step_lengths(&far).unwrap();
    assert!(r.released && !r.has_fatal(), "{:?}", r.faults);
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        moving(&h, Duration::from_millis(100)).iter().all(|m| *m),
        "not all moving"
    );
    // watchdog 0.5 s + deceleration (about 0.5 s at 2 mm/s²).
    std::thread::sleep(Duration::from_millis(1400));
    let still = moving(&h, Duration::from_millis(300));
    assert!(still.iter().all(|m| !m), "still moving: {still:?}");
    assert_eq!(h.log().watchdog_stops, 12);
    let r = proxy.read_back();
    for (i, a) in r.axes().iter().enumerate() {
        assert_eq!(
            a.status.stop_cause,
            StopCause::Watchdog.code(),
            "actuator {i}"
        );
        assert!(
            a.position_pulses != a.target_pulses,
            "actuator {i} reached its target"
        );
    }
    assert_eq!(
        r.faults
            .iter()
            .filter(|f| matches!(f, Fault::DriveWatchdog { .. }))
            .count(),
        12
    );
}

#[test]
fn mechanical_limit_stops_the_member_and_is_reported() {
    let mut cfg = emu_config(1_000_000);
    let mut init = vec![0.51; 12];
    init[0] = 0.6507;
    cfg.emulator.initial_lengths_m = Some(init);
    let emu = spawn(&cfg);
    let pcfg = proxy_config(1_000_000);
    {
        // A raw bus client may command beyond the soft range; the limiter stops it.
        let port = line::open(&emu.slave_path, &pcfg.bus).unwrap();
        let mut m = BusMaster::new(port, pcfg.bus.timing(), pcfg.master);
        m.configure(unit_id(0), 5000).unwrap();
        let s = m.read_status(unit_id(0)).unwrap();
        let beyond = s.axes[0].position_pulses + 500;
        let mut blocks = [AxisCommandBlock::default(); AXES_PER_UNIT];
        blocks[0] = AxisCommandBlock {
            command: Command::Move.code(),
            seq: 1,
            target_pulses: beyond,
            speed: 9000,
            accel: 167,
            decel: 167,
        };
        m.load(unit_id(0), &blocks).unwrap();
        m.release_all(1).unwrap();
        std::thread::sleep(Duration::from_millis(1200));
        let s = m.read_status(unit_id(0)).unwrap();
        assert_eq!(s.axes[0].stop_cause, StopCause::Limit.code());
        assert!(s.axes[0].flag(axis_flags::LIMIT));
    }
    let truth = emu.handle.truth();
    assert!(truth.lengths_m[0] <= 0.651 + 1e-9 && truth.lengths_m[0] > 0.6508);
    let mut proxy = connect(&emu, &pcfg);
    let r = proxy.read_back();
    assert!(
        r.faults.contains(&Fault::Limit { actuator: 0 }),
        "{:?}",
        r.faults
    );
}

#[test]
fn a_broadcast_hit_by_noise_is_repeated_to_every_processor() {
    let emu = spawn(&emu_config(115_200));
    let pcfg = proxy_config(115_200);
    let (tap, mut proxy) = LineTap::connected(&emu, &pcfg);
    let target: Vec<f64> = proxy
        .report()
        .axes()
        .iter()
        .enumerate()
        .map(|(i, a)| a.length_m + if i % 2 == 0 { 2e-4 } else { -2e-4 })
        .collect();
    let repeated = |r: &StepReport| -> Vec<u8> {
        r.faults
            .iter()
            .filter_map(|f| match f {
                Fault::BroadcastRepeated { unit } => Some(*unit),
                _ => None,
            })
            .collect()
    };
    // The step table (unit 0, function 16, address 0x0200) is hit on the line: no processor
    // executes it, each is sent its MOVEs and the release on its own.
    tap.corrupt_next(&[0x00, 0x10, 0x02, 0x00], 1);
    let r = proxy.step_lengths(&target).unwrap().clone();
    assert_eq!(tap.corrupted(), 1);
    assert!(r.released && !r.has_fatal(), "{:?}", r.faults);
    assert_eq!(repeated(&r), [1, 2, 3, 4, 5, 6]);
    for (i, a) in r.axes().iter().enumerate() {
        assert!(a.fresh, "actuator {i}");
        assert_eq!(a.status.applied_seq, r.seq, "actuator {i}");
    }
    let log = emu.handle.log();
    assert!(log.frames_bad >= 1, "{log:?}");
    let released: Vec<_> = log.releases.iter().filter(|e| e.seq == r.seq).collect();
    assert_eq!(released.len(), 6, "{released:?}");
    assert!(released
        .iter()
        .all(|e| !e.broadcast && e.started.len() == AXES_PER_UNIT));
    // The next step is one broadcast again.
    let r = proxy.step_lengths(&target).unwrap().clone();
    assert!(r.faults.is_empty(), "{:?}", r.faults);
    let log = emu.handle.log();
    let ev = log.releases.iter().rev().find(|e| e.seq == r.seq).unwrap();
    assert!(ev.broadcast && ev.started.len() == 12, "{ev:?}");
    // A held step: its DECEL_STOP broadcast (unit 0, function 16 at 0x0100) is hit; each
    // processor is sent the stop on its own, and every axis applies it.
    tap.corrupt_next(&[0x00, 0x10, 0x01, 0x00], 1);
    let h = proxy.hold_step().clone();
    assert_eq!(tap.corrupted(), 2);
    assert!(!h.has_fatal(), "{:?}", h.faults);
    assert_eq!(repeated(&h), [1, 2, 3, 4, 5, 6]);
    let stop_seq = h.axes()[0].status.applied_seq;
    assert_ne!(stop_seq, r.seq);
    assert!(h.axes().iter().all(|a| a.status.applied_seq == stop_seq));
    let end = Instant::now() + Duration::from_secs(10);
    loop {
        let b = proxy.read_back();
        if b.axes().iter().all(|a| !a.status.flag(axis_flags::MOVING)) {
            // Decelerated by the stop, or (on a loaded host, where the emulator ran on
            // before the stop arrived) already done at its target: never stopped otherwise.
            for (i, a) in b.axes().iter().enumerate() {
                assert!(
                    [StopCause::Decelerated.code(), StopCause::Done.code()]
                        .contains(&a.status.stop_cause),
                    "actuator {i}: stop cause {}",
                    a.status.stop_cause
                );
            }
            break;
        }
        assert!(Instant::now() < end, "axes still moving after the hold");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A line that delivers the step's broadcast late (a USB adapter's latency, a stalled
/// host): the processors start the axes when it arrives, not when the proxy sent it. The
/// proxy counts the step from the processors' release age, and the trio's state refers
/// its read-back to the boundary along the lead they say, not the proxy's clock.
#[test]
fn a_release_the_line_holds_up_is_counted_from_when_the_processors_started_it() {
    use actuator_proxy::trio::Trio;
    use shared_types::{Reasons, Verdict, VerdictKind};

    let emu = spawn(&emu_config(115_200));
    let pcfg = proxy_config(115_200);
    let (tap, mut proxy) = LineTap::connected(&emu, &pcfg);
    let mut trio = Trio::new(&proxy, proxy.period_s());
    let mut approved = Verdict::new(0, 1, 12, VerdictKind::Approved, Reasons::EMPTY);
    for (i, r) in approved.rates_mps[..12].iter_mut().enumerate() {
        *r = if i % 2 == 0 { 0.0004 } else { -0.0004 };
    }
    let mut step = |k: u64, trio: &mut Trio, proxy: &mut Proxy| {
        approved.header.step = k;
        trio.offer_verdict(&approved);
        let done = trio.step(proxy, k, Instant::now(), || k + 1);
        assert!(done.executed, "step {k}: {:?}", proxy.report().faults);
        let late: Vec<f64> = proxy
            .report()
            .axes()
            .iter()
            .map(|a| a.release_late_s)
            .collect();
        (late, trio.state().release_lead_s)
    };
    let (late, lead_on_time) = step(0, &mut trio, &mut proxy);
    assert!(late.iter().all(|l| l.abs() < 0.03), "on time: {late:?}");
    // The step table goes by broadcast (unit 0, function 16); the line holds it 80 ms.
    tap.hold_next(&[0x00, 0x10], 1, Duration::from_millis(80));
    let (late, lead_held) = step(1, &mut trio, &mut proxy);
    // At least the hold (the time scale is 1), and not a period more.
    assert!(
        late.iter().all(|l| (0.075..0.25).contains(l)),
        "held 80 ms: {late:?}"
    );
    assert!(
        lead_held >= lead_on_time + 0.075,
        "the state's lead {lead_held} s counts the hold (on time {lead_on_time} s)"
    );
}
