//! Fault injection on the running trio (real emulator on a pty, real proxy, simulator and
//! supervisor on iceoryx2): each of the supervisor's checks provoked, the verdict and reason
//! it gives, and that nothing unapproved reached the bus (the measured lengths obey the
//! verdicts).

use controller::rig::{Rig, PAPER_RIG_TOML};
use rt_tests::trio::{launch_vgt, Trio, TrioOptions};
use rt_tests::workspace::binary;
use shared_types::transport::monotonic_ns;
use shared_types::{ActuatorState, JointRates, Reasons, SupervisorMode, Verdict, VerdictKind};
use std::process::Command;
use std::time::Duration;
use tempfile::TempPath;
use test_support::rigs;

const WAIT: Duration = Duration::from_secs(40);

fn rig_file(from: &str, to: &str) -> TempPath {
    let path = rigs::written(&rigs::edited(PAPER_RIG_TOML, from, to));
    Rig::load(&path).expect("the edited rig is valid");
    path
}

fn kind(v: &Verdict) -> VerdictKind {
    v.kind().unwrap()
}

#[test]
fn rates_over_the_supervisors_rated_speed_are_scaled_and_the_bus_obeys() {
    // The supervisor believes the motors are rated at half the speed the simulator plans for.
    let rig = rig_file(
        "rated_speed_rad_per_s = 5.759586531581287",
        "rated_speed_rad_per_s = 2.8797932657906435",
    );
    let slow = Rig::load(&rig).unwrap().rated_actuator_speed_m_per_s();
    let trio = Trio::start(
        "rate",
        &TrioOptions {
            supervisor_rig: Some(rig.to_path_buf()),
            ..Default::default()
        },
    );
    let mut scaled = 0;
    let found = Trio::watch(&trio.verdicts, WAIT, |v| {
        if kind(v) == VerdictKind::Scaled && v.reasons().unwrap().contains(Reasons::RATE_LIMIT) {
            let fastest = v.rates().iter().fold(0.0f64, |m, r| m.max(r.abs()));
            assert!(
                fastest <= slow * (1.0 + 1e-9),
                "scaled verdict still {fastest} m/s"
            );
            scaled += 1;
        }
        scaled >= 10
    });
    assert!(found, "no rate-limited verdicts");
    // The measured motion never beats the supervisor's rated speed (plus four encoder pulses:
    // a read-back is quantised and referred to its step's start).
    let period = Rig::paper_default().control.period_s;
    let _ = trio.states.receive_latest();
    let mut last: Option<ActuatorState> = None;
    let mut steps = 0;
    Trio::watch(&trio.states, Duration::from_secs(5), |s| {
        if let Some(p) = &last {
            let dt = (s.header.step - p.header.step) as f64 * period;
            for (a, b) in s.lengths().iter().zip(p.lengths()) {
                assert!(
                    (a - b).abs() <= slow * dt + 5e-5,
                    "an axis moved {} m in {dt} s",
                    (a - b).abs()
                );
            }
            steps += 1;
        }
        last = Some(*s);
        false
    });
    assert!(steps > 10);
}

#[test]
fn a_command_beyond_the_supervisors_stroke_is_held_and_the_axis_stays_inside() {
    let rig = rig_file("soft_max_length_m = 0.620", "soft_max_length_m = 0.540");
    let trio = Trio::start(
        "stroke",
        &TrioOptions {
            supervisor_rig: Some(rig.to_path_buf()),
            ..Default::default()
        },
    );
    let held = Trio::watch(&trio.verdicts, Duration::from_secs(90), |v| {
        kind(v) == VerdictKind::Held && v.reasons().unwrap().contains(Reasons::STROKE_MAX)
    });
    assert!(held, "no stroke hold");
    let mut longest = 0.0f64;
    Trio::watch(&trio.states, Duration::from_secs(3), |s| {
        longest = s.lengths().iter().fold(longest, |m, l| m.max(*l));
        false
    });
    assert!(
        longest < 0.540 + 2e-3,
        "an axis reached {longest} m past the held command"
    );
}

#[test]
fn a_stuck_axis_latches_an_emergency_stop_until_reset() {
    let mut trio = Trio::start("stuck", &TrioOptions::default());
    // Let it move first, then jam actuator 2.
    assert!(Trio::watch(&trio.verdicts, WAIT, |v| kind(v)
        == VerdictKind::Approved
        && v.header.step > 20));
    trio.emulator.send_line("stuck 2 on").unwrap();
    let stopped = Trio::watch(&trio.verdicts, WAIT, |v| {
        kind(v) == VerdictKind::EmergencyStop
    });
    assert!(stopped, "no emergency stop for a stuck axis");
    let status = trio.latest_status(Duration::from_secs(2)).expect("status");
    assert_eq!(status.mode().unwrap(), SupervisorMode::EmergencyStop);
    let latched = status.latched_faults().unwrap();
    assert!(
        latched.contains(Reasons::FOLLOWING_ERROR) || latched.contains(Reasons::AXIS_FAULT),
        "latched {latched}"
    );
    // Latched: still stopped a while later, and the axes are still.
    std::thread::sleep(Duration::from_secs(1));
    assert_eq!(
        trio.latest_status(Duration::from_secs(1))
            .unwrap()
            .mode()
            .unwrap(),
        SupervisorMode::EmergencyStop
    );
    // Clear the jam and reset from another process, as an operator would.
    trio.emulator.send_line("stuck 2 off").unwrap();
    trio.emulator.send_line("clear").unwrap();
    // `vgt reset` exits 0 only once the latch stays clear: the drive's overflow may still be
    // read once after the first reset (the fault is still there, so it latches again), and
    // the operator resets again, as the tool says.
    let mut said = Vec::new();
    let cleared = (0..5).any(|_| {
        let out = Command::new(binary("vgt"))
            .args(["reset", "--prefix", &trio.config.prefix().to_string()])
            .args(["--domain", trio.config.domain().unwrap()])
            .output()
            .unwrap();
        said.push(String::from_utf8_lossy(&out.stdout).into_owned());
        out.status.success()
    });
    assert!(cleared, "{said:?}");
    let left = Trio::watch(&trio.status, WAIT, |s| {
        s.mode().unwrap() != SupervisorMode::EmergencyStop
    });
    assert!(
        left,
        "the reset did not clear the latch\nsupervisor: {}\nproxy: {}",
        trio.supervisor.stderr(),
        trio.proxy.stderr()
    );
}

#[test]
fn broken_and_stale_commands_are_held_with_their_reasons() {
    let mut trio = Trio::start("rogue", &TrioOptions::default());
    assert!(Trio::watch(&trio.verdicts, WAIT, |v| kind(v)
        == VerdictKind::Approved
        && v.header.step > 5));
    // The supervisor judges only the simulator's commands: this test takes its place (a
    // node of that name, once the simulator and its publisher are gone).
    trio.simulator.kill_9().unwrap();
    let node = shared_types::transport::IpcNode::create(&trio.config, "simulator").unwrap();
    let mut rogue = node.publisher::<JointRates>().unwrap();
    // A command for a step long gone.
    let mut stale = JointRates::new(1, monotonic_ns().unwrap(), 12);
    stale.period_s = Rig::paper_default().control.period_s;
    stale.predicted_lengths_m[..12].fill(0.51);
    rogue.publish(&stale).unwrap();
    // A NaN straight into shared memory, bypassing the contract's checks.
    let mut nan = stale;
    nan.header.step = u64::MAX / 2;
    nan.rates_mps[0] = f64::NAN;
    rogue.publisher().send_copy(nan).unwrap();
    let _ = rogue.heartbeat();
    let mut reasons = Reasons::default();
    Trio::watch(&trio.verdicts, Duration::from_secs(5), |v| {
        if kind(v) == VerdictKind::Held {
            reasons |= v.reasons().unwrap();
        }
        reasons.contains(Reasons::STALE_COMMAND) && reasons.contains(Reasons::NON_FINITE)
    });
    assert!(
        reasons.contains(Reasons::STALE_COMMAND),
        "held for {reasons}"
    );
    assert!(reasons.contains(Reasons::NON_FINITE), "held for {reasons}");
}

#[test]
fn a_silent_simulator_holds_the_axes() {
    let mut trio = Trio::start("silent", &TrioOptions::default());
    assert!(Trio::watch(&trio.verdicts, WAIT, |v| kind(v)
        == VerdictKind::Approved
        && v.header.step > 30));
    trio.simulator.kill_9().unwrap();
    let holding = Trio::watch(&trio.status, Duration::from_secs(5), |s| {
        s.mode().unwrap() == SupervisorMode::Holding
            && s.last_reasons()
                .unwrap()
                .contains(Reasons::SIMULATOR_SILENT)
    });
    assert!(
        holding,
        "the supervisor did not notice the silent simulator"
    );
    // Nothing is approved any more, so the axes stand still (from the newest state on).
    std::thread::sleep(Duration::from_secs(1));
    let _ = trio.states.receive_latest();
    let mut first: Option<ActuatorState> = None;
    let mut worst = 0.0f64;
    Trio::watch(&trio.states, Duration::from_secs(2), |s| {
        let f = first.get_or_insert(*s);
        for (a, b) in s.lengths().iter().zip(f.lengths()) {
            worst = worst.max((a - b).abs());
        }
        false
    });
    assert!(
        first.is_some() && worst < 3e-5,
        "axes moved {worst} m with nothing approved"
    );
}

#[test]
fn a_process_that_cannot_be_restarted_dying_under_launch_stops_the_run_and_names_it() {
    let (mut launch, prefix, _) = launch_vgt("die", &["--timeout-s", "60"]);
    launch
        .expect_line(Duration::from_secs(30), |l| l.starts_with("launched"))
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    // A dead simulator, supervisor or proxy is restarted (operate_faults.rs); the rig
    // emulator (the rig itself) is not. Find this run's and kill it hard.
    let pid = std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .find_map(|e| {
            let pid: i32 = e.file_name().to_string_lossy().parse().ok()?;
            let cmdline = std::fs::read(e.path().join("cmdline")).ok()?;
            let args: Vec<String> = cmdline
                .split(|b| *b == 0)
                .map(|a| String::from_utf8_lossy(a).into_owned())
                .collect();
            (args[0].ends_with("/rig_emulator")
                && args
                    .windows(2)
                    .any(|w| w[0] == "--prefix" && w[1] == prefix))
            .then_some(pid)
        })
        .expect("the run's rig emulator");
    unsafe {
        libc::kill(pid, libc::SIGKILL);
    }
    let status = launch
        .wait_timeout(Duration::from_secs(20))
        .expect("the launcher stops");
    assert_eq!(status.code(), Some(3), "{status}");
    let mut lines = Vec::new();
    while let Some(l) = launch.next_line(Duration::from_millis(100)) {
        lines.push(l);
    }
    let text = lines.join("\n");
    assert!(text.contains("rig_emulator exited unexpectedly"), "{text}");
}

#[test]
fn a_task_jacobian_near_its_singularity_is_slowed() {
    // The supervisor is told the docking task's Jacobian gets too weak already at σ 0.5
    // (stopping at 0.2): the real one runs at 0.23..0.34 in stage 2, so the commands are
    // scaled, by (σ − 0.2)/0.3.
    let text = rigs::edited(
        &rigs::edited(
            PAPER_RIG_TOML,
            "sigma_task_slow = 0.02",
            "sigma_task_slow = 0.5",
        ),
        "sigma_task_stop = 0.004",
        "sigma_task_stop = 0.2",
    );
    let rig = rigs::written(&text);
    Rig::load(&rig).expect("the edited rig is valid");
    let trio = Trio::start(
        "sigma",
        &TrioOptions {
            supervisor_rig: Some(rig.to_path_buf()),
            time_scale: 3.5,
            ..Default::default()
        },
    );
    let mut scaled = false;
    let found = Trio::watch(&trio.verdicts, Duration::from_secs(90), |v| {
        let low = v.reasons().unwrap().contains(Reasons::SIGMA_TASK_LOW);
        if low && kind(v) == VerdictKind::Scaled {
            assert!(v.scale > 0.0 && v.scale < 1.0, "scale {}", v.scale);
            scaled = true;
        }
        scaled
    });
    assert!(found, "no verdict scaled for a weak task Jacobian");
}
