//! Faults survived rather than only stopped, on the real trio against the rig emulator
//! (issue 14): a paused process rejoins, rogue publishers are refused, a dead simulator is
//! restarted and docks from its checkpoint, a dead supervisor holds the axes and a
//! restarted one runs after a reset, a dead proxy leaves the axes to the drives' watchdog,
//! bus faults latch visibly and end the run when nobody resets them, and a run under a
//! trickle of bus faults docks. Each run is judged from the emulator's ground truth
//! (`rt_tests::watch`): nothing moved without the supervisor's approval, nothing left the
//! stroke range. Each test prints what it measured (the figures of docs/faults.md).

use controller::rig::{Rig, PAPER_RIG_TOML};
use controller::scenario::Scenario;
use rt_tests::trio::{Role, Trio, TrioOptions};
use rt_tests::watch::{batten_length, Watch};
use rt_tests::workspace::binary;
use shared_types::{Reasons, ScenarioStage, SupervisorMode};
use std::process::Command;
use std::time::{Duration, Instant};
use test_support::ChildGuard;

/// Slower than the launcher's 3.5 so that the drives' watchdog (0.5 s rig, 0.25 s wall)
/// survives the stalls of a loaded 2-core host. The short docking (both stages, 20 mm) takes
/// about 15 s; the paper's docking, about 90 s, is kept for the simulator's restart, where
/// the attitude estimate it resumes from has drifted the most.
const SCALE: f64 = 2.0;
/// Generous for a loaded 2-core machine: a docking run plus its holds.
const DOCK_WAIT: Duration = Duration::from_secs(360);
const WAIT: Duration = Duration::from_secs(60);

/// The short docking scenario's file (rt_tests/data).
fn short() -> String {
    rt_tests::operate::short_scenario().display().to_string()
}

fn opts() -> TrioOptions {
    TrioOptions {
        scenario: short(),
        time_scale: SCALE,
        ..TrioOptions::default()
    }
}

fn rig() -> Rig {
    Rig::paper_default()
}

/// A trio that has executed `steps` approved steps.
fn moving(test: &str, opts: &TrioOptions, steps: usize) -> (Trio, Watch) {
    let trio = Trio::start(test, opts);
    let mut w = Watch::default();
    assert!(
        w.until(&trio, WAIT, |w| w.executed() >= steps),
        "{test}: only {} steps executed\nproxy: {}\nsupervisor: {}",
        w.executed(),
        trio.proxy.stderr(),
        trio.supervisor.stderr()
    );
    (trio, w)
}

/// The warnings and errors of every process of the trio (for a failure's message).
fn logs(trio: &Trio) -> String {
    let mut out = String::new();
    for child in [
        &trio.emulator,
        &trio.proxy,
        &trio.simulator,
        &trio.supervisor,
    ] {
        let lines: Vec<String> = child
            .stderr()
            .lines()
            .filter(|l| {
                // Its warnings and errors, and what it said last when it failed ("name: ...").
                l.contains("WARN") || l.contains("ERROR") || l.starts_with(child.name())
            })
            .map(|l| l.chars().take(240).collect())
            .collect();
        let tail = &lines[lines.len().saturating_sub(30)..];
        out.push_str(&format!("--- {}:\n{}\n", child.name(), tail.join("\n")));
    }
    out
}

/// No process of the trio has exited.
fn all_alive(trio: &mut Trio) {
    let mut gone = Vec::new();
    for child in [
        &mut trio.emulator,
        &mut trio.proxy,
        &mut trio.simulator,
        &mut trio.supervisor,
    ] {
        if let Some(s) = child.exited() {
            gone.push(format!("{} ({s})", child.name()));
        }
    }
    assert!(gone.is_empty(), "exited: {gone:?}\n{}", logs(trio));
}

/// Waits for the docking, every process alive, and judges the run by the truth.
fn docks(trio: &mut Trio, w: &mut Watch, scenario: &str, what: &str) {
    let start = Instant::now();
    let docked = w.until(trio, DOCK_WAIT, |w| w.docked);
    all_alive(trio);
    assert!(
        docked,
        "{what}: not docked (stage {:?}, step {}, status {:?})\n{}",
        w.stage,
        w.step(),
        w.status(),
        logs(trio)
    );
    // The last motion settles into the truth.
    w.during(trio, Duration::from_secs(1));
    let rig = rig();
    let audit = w.audit(&rig).unwrap_or_else(|e| panic!("{what}: {e}"));
    let scenario = Scenario::load(scenario, &rig).unwrap();
    let error = w.true_docking_error_m(&rig, &scenario);
    let held = w.status().map_or(0, |s| s.held);
    eprintln!(
        "{what}: docked {:.0} s after the fault, {} steps executed, {held} held; true docking error {:.2} mm; truth inside the executed envelope (end gap {:.3} mm), stroke margin kept; {} holds interrupted a move; the watch missed {} states, {} verdicts unverified",
        start.elapsed().as_secs_f64(),
        audit.executed,
        error * 1e3,
        audit.worst_end_gap_m * 1e3,
        audit.interruptions,
        audit.missed_states,
        audit.unverified
    );
    assert!(
        error < 5e-3,
        "{what}: the truth docked {:.2} mm off",
        error * 1e3
    );
}

/// The largest true length change of any axis between two truth samples.
fn truth_moved(w: &Watch, from: usize, to: usize) -> f64 {
    let (a, b) = (&w.truths[from], &w.truths[to]);
    (0..12)
        .map(|i| (batten_length(a, i) - batten_length(b, i)).abs())
        .fold(0.0, f64::max)
}

/// `role` (a `Role`, or `None` for the emulator) paused for 2 s, then resumed: the run docks.
fn pause(role: Option<Role>) {
    let name = format!("{role:?}");
    let (mut trio, mut w) = moving(&format!("pause-{name}"), &opts(), 20);
    let signal = |trio: &mut Trio, sig| {
        match role {
            Some(r) => trio.child(r).signal(sig),
            None => trio.emulator.signal(sig),
        }
        .unwrap()
    };
    signal(&mut trio, libc::SIGSTOP);
    w.during(&trio, Duration::from_secs(2));
    signal(&mut trio, libc::SIGCONT);
    docks(
        &mut trio,
        &mut w,
        &short(),
        &format!("{name} paused for 2 s"),
    );
}

#[test]
fn a_paused_simulator_rejoins_and_the_run_docks() {
    pause(Some(Role::Simulator));
}

#[test]
fn a_paused_supervisor_rejoins_and_the_run_docks() {
    pause(Some(Role::Supervisor));
}

#[test]
fn a_paused_proxy_rejoins_and_the_run_docks() {
    pause(Some(Role::Proxy));
}

#[test]
fn a_paused_emulator_rejoins_and_the_run_docks() {
    pause(None);
}

/// The `rogue` binary against `trio`'s run, optionally as another user.
fn rogue(trio: &Trio, args: &[&str], as_nobody: bool) -> ChildGuard {
    let period_ns = trio.config.period().as_nanos().to_string();
    let run = [
        "--prefix",
        trio.config.prefix().as_str(),
        "--domain",
        trio.config.domain().unwrap(),
        "--period-ns",
        &period_ns,
    ];
    let mut cmd = if as_nobody {
        let mut c = Command::new("setpriv");
        c.args(["--reuid=nobody", "--regid=nogroup", "--clear-groups", "--"])
            .arg(env!("CARGO_BIN_EXE_rogue"));
        c
    } else {
        Command::new(env!("CARGO_BIN_EXE_rogue"))
    };
    cmd.args(run).args(args);
    ChildGuard::spawn("rogue", &mut cmd).unwrap()
}

/// Waits for `child` to exit, watching the run meanwhile (a test that stops polling loses
/// samples); its exit code.
fn exit_code(w: &mut Watch, trio: &Trio, child: &mut ChildGuard) -> Option<i32> {
    let mut status = None;
    w.until(trio, WAIT, |_| {
        status = status.or_else(|| child.exited());
        status.is_some()
    });
    status.and_then(|s| s.code())
}

/// Waits for the rogue's verdict line (`refused: ...`, `publishing`).
fn rogue_says(r: &ChildGuard, prefix: &str) -> String {
    r.expect_line(Duration::from_secs(20), |l| l.starts_with(prefix))
        .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn rogues_started_mid_run_are_refused_at_open_and_the_run_docks() {
    let (mut trio, mut w) = moving("rogues", &opts(), 20);
    for (service, mode) in [
        ("verdict", "bias"),
        ("verdict", "flood"),
        ("verdict", "forged"),
        ("joint_rates", "bias"),
    ] {
        let mut r = rogue(&trio, &["--service", service, "--mode", mode], false);
        let line = rogue_says(&r, "refused");
        assert!(line.contains("cannot publish"), "{service} {mode}: {line}");
        assert_eq!(exit_code(&mut w, &trio, &mut r), Some(3));
        eprintln!("rogue {service} --mode {mode}: {line}");
    }
    // Another user cannot even join the run: iceoryx2's files are its owner's only.
    let mut r = rogue(&trio, &["--service", "verdict", "--mode", "flood"], true);
    let line = rogue_says(&r, "refused");
    assert!(line.contains("cannot create the node"), "{line}");
    assert_eq!(exit_code(&mut w, &trio, &mut r), Some(3));
    eprintln!("rogue as nobody: {line}");
    let domain = trio.config.domain().unwrap().to_string();
    let mut checked = 0;
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        for path in walk(std::path::Path::new(dir)) {
            let name = path.to_string_lossy().to_string();
            if !name.contains(&domain) {
                continue;
            }
            use std::os::unix::fs::PermissionsExt;
            let meta = std::fs::symlink_metadata(&path).unwrap();
            let mode = meta.permissions().mode();
            if name.ends_with(".global_mgmt") {
                // iceoryx2's per-domain node counter (4 bytes, no payload) is shared with
                // every user by design (docs/ipc.md, trust model).
                continue;
            }
            if meta.is_dir() {
                assert_eq!(mode & 0o002, 0, "{name}: {mode:o} writable by others");
            } else {
                assert_eq!(mode & 0o066, 0, "{name}: {mode:o} open to group or others");
            }
            checked += 1;
        }
    }
    assert!(checked > 10, "only {checked} files of the run found");
    let pty = std::fs::metadata(trio_pty(&trio)).unwrap();
    use std::os::unix::fs::PermissionsExt;
    assert_eq!(
        pty.permissions().mode() & 0o077,
        0,
        "the pty is not its owner's only"
    );
    assert_eq!(
        w.status()
            .map_or(0, |s| s.foreign_samples + s.proxy_foreign_verdicts),
        0
    );
    docks(&mut trio, &mut w, &short(), "rogues refused at open");
}

/// Every path under `dir` (files and directories).
fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        }
        out.push(p);
    }
    out
}

/// The emulator's device, as the proxy's command line names it.
fn trio_pty(trio: &Trio) -> String {
    let pid = trio.proxy.pid().unwrap();
    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap();
    let args: Vec<String> = cmdline
        .split(|b| *b == 0)
        .map(|a| String::from_utf8_lossy(a).into_owned())
        .collect();
    let i = args.iter().position(|a| a == "--bus").unwrap();
    args[i + 1].clone()
}

/// `vgt TOOL` (`reset`, `status`) of the trio's run, which must succeed; its standard
/// output. (No flag must match the run: `vgt status` reads its period from the services,
/// and shows what a run without a launcher has.)
fn vgt(tool: &str, trio: &Trio) -> String {
    let out = Command::new(binary("vgt"))
        .args([tool, "--prefix", trio.config.prefix().as_str()])
        .args(["--domain", trio.config.domain().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "vgt {tool}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

#[test]
fn a_dead_supervisor_holds_the_axes_refuses_a_rogue_in_its_place_and_a_restarted_one_runs_after_reset(
) {
    let (mut trio, mut w) = moving("deadsup", &opts(), 20);
    trio.supervisor.kill_9().unwrap();
    let killed = Instant::now();
    // Within a period or two the proxy holds; then nothing moves.
    w.during(&trio, Duration::from_secs(1));
    let settled = w.truths.len();
    w.during(&trio, Duration::from_secs(1));
    let still = truth_moved(&w, settled - 1, w.truths.len() - 1);
    assert!(
        still < 3e-5,
        "axes moved {still} m with the supervisor dead"
    );

    // A rogue takes the dead supervisor's slot and approves the commands, biased: the proxy
    // refuses every one (it is not the supervisor's node), the axes stay.
    let before = w.truths.len();
    let mut r = rogue(
        &trio,
        &[
            "--service",
            "verdict",
            "--mode",
            "bias",
            "--duration-s",
            "4",
        ],
        false,
    );
    rogue_says(&r, "publishing");
    assert_eq!(exit_code(&mut w, &trio, &mut r), Some(0));
    // Its last line may still be on its way from the pipe when it has exited: waited for.
    let sent: u64 = rogue_says(&r, "published ")
        .strip_prefix("published ")
        .and_then(|n| n.parse().ok())
        .unwrap();
    w.during(&trio, Duration::from_millis(500));
    let refused = w.states.last().unwrap().foreign_verdicts;
    assert!(
        sent >= 5 && refused >= sent / 2,
        "sent {sent}, refused {refused}"
    );
    assert!(w
        .states
        .iter()
        .rev()
        .take(10)
        .all(|s| s.executed_verdict == 0));
    let moved = truth_moved(&w, before, w.truths.len() - 1);
    assert!(moved < 3e-5, "the rogue moved an axis {moved} m");
    let log = trio.proxy.stderr();
    assert!(
        log.contains("refused a verdict sample from node") && log.contains("/rogue"),
        "{log}"
    );

    // A restarted supervisor comes up latched, shows the refusals, and runs after a reset.
    trio.respawn(Role::Supervisor);
    assert!(
        w.until(&trio, WAIT, |w| w
            .status()
            .is_some_and(|s| s.mode() == Ok(SupervisorMode::EmergencyStop)
                && s.latched_faults().unwrap().contains(Reasons::RESTARTED)
                && s.proxy_foreign_verdicts >= refused)),
        "the restarted supervisor is not latched: {:?}\n{}",
        w.status(),
        trio.supervisor.stderr()
    );
    let s = *w.status().unwrap();
    assert!(s.proxy_foreign_verdicts <= refused + 1);
    assert!(s
        .last_reasons()
        .unwrap()
        .contains(Reasons::FOREIGN_PUBLISHER));
    let status = vgt("status", &trio);
    assert!(
        status.contains("restarted") && status.contains("foreign_publisher"),
        "{status}"
    );
    eprintln!(
        "dead supervisor: axes still within 1 s; rogue: {sent} verdicts sent, {refused} refused; restarted latched {:.1} s after the kill",
        killed.elapsed().as_secs_f64()
    );
    vgt("reset", &trio);
    docks(
        &mut trio,
        &mut w,
        &short(),
        "supervisor killed, rogue refused, restarted and reset",
    );
}

#[test]
fn a_killed_simulator_restarts_from_its_checkpoint_and_the_run_docks() {
    let full = TrioOptions {
        scenario: "docking".into(),
        ..opts()
    };
    let (mut trio, mut w) = moving("deadsim", &full, 10);
    // Into stage 2, where the free endplane's attitude estimate matters.
    assert!(
        w.until(&trio, DOCK_WAIT, |w| w.stage
            == Some(ScenarioStage::Docking)
            && w.executed() > 200),
        "stage 2 not reached: {:?}",
        w.stage
    );
    trio.simulator.kill_9().unwrap();
    let killed = Instant::now();
    assert!(
        w.until(&trio, WAIT, |w| w.status().is_some_and(|s| s
            .last_reasons()
            .unwrap()
            .contains(Reasons::SIMULATOR_SILENT))),
        "the supervisor did not notice"
    );
    let noticed = killed.elapsed();
    // A rogue in the simulator's place: its commands are refused, shown, not judged.
    let mut r = rogue(
        &trio,
        &["--service", "joint_rates", "--duration-s", "3"],
        false,
    );
    rogue_says(&r, "publishing");
    assert_eq!(exit_code(&mut w, &trio, &mut r), Some(0));
    assert!(
        w.until(&trio, WAIT, |w| w.status().is_some_and(|s| s
            .foreign_samples
            > 0
            && s.last_reasons()
                .unwrap()
                .contains(Reasons::FOREIGN_PUBLISHER))),
        "the refused commands are not in the status: {:?}",
        w.status()
    );
    let log = trio.supervisor.stderr();
    assert!(
        log.contains("refused a joint_rates sample from node"),
        "{log}"
    );
    // The restarted simulator resumes from the checkpoint the dead one left.
    trio.respawn(Role::Simulator);
    docks(
        &mut trio,
        &mut w,
        "docking",
        "simulator killed in stage 2 and restarted",
    );
    let log = trio.simulator.stderr();
    assert!(
        log.contains("resuming the run from the checkpoint"),
        "{log}"
    );
    // The held steps, counted by the resumed simulator (from its checkpoint's step to the
    // first state it planned from) and by the supervisor (its missed deadlines).
    let held: u64 = log
        .lines()
        .find(|l| l.contains("since the checkpoint were held"))
        .and_then(|l| l.split("held=").nth(1))
        .and_then(|h| h.split_whitespace().next())
        .and_then(|h| h.parse().ok())
        .unwrap_or_else(|| panic!("no held count in the log:\n{log}"));
    let silent = w.status().unwrap().missed_deadlines_simulator;
    assert!(
        held > 10 && silent > 0,
        "{held} steps held, {silent} missed deadlines"
    );
    eprintln!(
        "dead simulator: noticed in {:.0} ms, {held} steps held until the restarted one resumed ({silent} missed deadlines)",
        noticed.as_secs_f64() * 1e3
    );
}

#[test]
fn a_killed_proxy_leaves_the_axes_to_the_watchdog_and_a_restarted_one_moves_nothing_before_reading_back(
) {
    let rig = rig();
    let (mut trio, mut w) = moving("deadproxy", &opts(), 30);
    let kill_ns = shared_types::transport::monotonic_ns().unwrap();
    let at_kill = w.truths.len() - 1;
    trio.proxy.kill_9().unwrap();
    // The drives stop their axes within the watchdog's timeout (emulated time), decelerating.
    w.during(&trio, Duration::from_secs(2));
    let stopped_at = (at_kill..w.truths.len() - 1)
        .find(|&k| truth_moved(&w, k, w.truths.len() - 1) < 1.5e-5)
        .expect("the axes never stood still");
    let stop_s = (w.truths[stopped_at].header.stamp_ns.saturating_sub(kill_ns)) as f64 * 1e-9;
    let watchdog_wall = rig.drive.watchdog_s / SCALE;
    let period_wall = rig.control.period_s / SCALE;
    assert!(
        stop_s <= watchdog_wall + 2.0 * period_wall + 0.2,
        "stood still {stop_s:.2} s after the kill (watchdog {watchdog_wall:.2} s)"
    );
    let coasted = truth_moved(&w, at_kill, w.truths.len() - 1);
    let bound =
        rig.rated_actuator_speed_m_per_s() * (rig.drive.watchdog_s + 2.0 * rig.control.period_s);
    assert!(coasted <= bound, "coasted {coasted} m, at most {bound}");
    // Stopped by the drives themselves: at the end of the last step's move (a move lasts a
    // period) or by their watchdog (a longer one); nobody commanded a stop.
    trio.emulator.send_line("status").unwrap();
    let status = trio
        .emulator
        .expect_line(Duration::from_secs(10), |l| l.starts_with("truth"))
        .unwrap();
    let causes: Vec<u16> = status
        .split_whitespace()
        .find_map(|w| w.strip_prefix("stop_causes="))
        .unwrap()
        .split(',')
        .map(|c| c.parse().unwrap())
        .collect();
    assert!(
        causes.iter().all(|&c| c == 1 || c == 6),
        "stop causes {causes:?} (1 done, 6 watchdog)"
    );
    let rest = w.truths.len() - 1;
    // A restarted proxy identifies the processors, reads back, and moves nothing until it
    // is told to: its first states execute nothing and the truth has not moved.
    let states_before = w.states.len();
    trio.respawn(Role::Proxy);
    assert!(
        w.until(&trio, WAIT, |w| w.states.len() > states_before),
        "no state from the restarted proxy: {}",
        trio.proxy.stderr()
    );
    let first = w.states[states_before];
    assert_eq!(first.executed_verdict, 0);
    let first_truth = w
        .truths
        .iter()
        .rposition(|t| t.header.stamp_ns <= first.header.stamp_ns)
        .unwrap();
    assert!(
        truth_moved(&w, rest, first_truth) < 1.5e-5,
        "moved before reading back"
    );
    eprintln!(
        "dead proxy: axes coasted {:.3} mm and stood still {:.2} s after the kill (watchdog {:.2} s wall)",
        coasted * 1e3,
        stop_s,
        watchdog_wall
    );
    docks(&mut trio, &mut w, &short(), "proxy killed and restarted");
}

/// Waits for the proxy's latch in the supervisor's status; the time it took.
fn latch_seen(trio: &Trio, w: &mut Watch, since: Instant) -> Duration {
    assert!(
        w.until(trio, WAIT, |w| w.status().is_some_and(|s| s
            .proxy_latched()
            .unwrap()
            .contains(Reasons::BUS_FAULT))),
        "the proxy's latch is not in the status: {:?}\n{}",
        w.status(),
        trio.proxy.stderr()
    );
    since.elapsed()
}

#[test]
fn crc_errors_latch_the_proxy_visibly_and_after_a_reset_the_run_docks() {
    let (mut trio, mut w) = moving("crc", &opts(), 20);
    trio.emulator.send_line("crc 0.3").unwrap();
    let start = Instant::now();
    let seen = latch_seen(&trio, &mut w, start);
    let status = vgt("status", &trio);
    assert!(
        status.contains("latched faults [") && status.contains("bus_fault"),
        "{status}"
    );
    let s = *w.status().unwrap();
    assert_eq!(s.mode(), Ok(SupervisorMode::Holding));
    let left = Duration::from_secs(10).saturating_sub(start.elapsed());
    w.during(&trio, left);
    trio.emulator.send_line("clear").unwrap();
    // Still latched after the line is clean: only a reset clears it.
    w.during(&trio, Duration::from_secs(1));
    assert!(w
        .status()
        .unwrap()
        .proxy_latched()
        .unwrap()
        .contains(Reasons::BUS_FAULT));
    vgt("reset", &trio);
    assert!(
        w.until(&trio, WAIT, |w| w
            .status()
            .is_some_and(|s| s.latched_faults == 0)),
        "the reset did not clear the latch: {:?}",
        w.status()
    );
    eprintln!(
        "crc 30 %: the latch showed in the status {:.2} s after the errors began",
        seen.as_secs_f64()
    );
    docks(
        &mut trio,
        &mut w,
        &short(),
        "CRC errors at 30 % for 10 s, then a reset",
    );
}

#[test]
fn a_latch_nobody_resets_ends_the_run_with_its_reason_in_time() {
    let timeout_s = 20.0;
    let path = test_support::rigs::written(&test_support::rigs::edited(
        PAPER_RIG_TOML,
        "latch_timeout_s = 60.0",
        &format!("latch_timeout_s = {timeout_s}"),
    ));
    Rig::load(&path).unwrap();
    let opts = TrioOptions {
        supervisor_rig: Some(path.to_path_buf()),
        ..opts()
    };
    let (mut trio, mut w) = moving("latchtimeout", &opts, 20);
    trio.emulator.send_line("crc 0.3").unwrap();
    let start = Instant::now();
    latch_seen(&trio, &mut w, start);
    let latched = Instant::now();
    let wall = Duration::from_secs_f64(timeout_s / SCALE);
    let status = trio
        .supervisor
        .wait_timeout(wall + WAIT)
        .expect("the supervisor ends the run");
    let took = latched.elapsed();
    assert_eq!(status.code(), Some(3), "{}", trio.supervisor.stderr());
    let line = trio
        .supervisor
        .expect_line(Duration::from_secs(5), |l| l.starts_with("run ended:"))
        .unwrap();
    assert!(
        line.contains("bus_fault") && line.contains("latch_timeout"),
        "{line}"
    );
    // The configured time, give or take a period and the host's scheduling.
    assert!(
        took >= wall.saturating_sub(Duration::from_millis(300))
            && took <= wall + Duration::from_secs(3),
        "ended {:.2} s after the latch, configured {:.2} s",
        took.as_secs_f64(),
        wall.as_secs_f64()
    );
    w.poll(&trio);
    let last = w.status().unwrap();
    assert_eq!(last.mode(), Ok(SupervisorMode::Stopping));
    assert!(last
        .last_reasons()
        .unwrap()
        .contains(Reasons::LATCH_TIMEOUT));
    // The others stop on the shutdown it sent.
    for child in [&mut trio.simulator, &mut trio.proxy] {
        assert!(
            child.wait_timeout(Duration::from_secs(20)).is_some(),
            "{} still runs",
            child.name()
        );
    }
    eprintln!(
        "latch timeout {timeout_s} s rig ({:.2} s wall): the run ended {:.2} s after the latch: {line}",
        wall.as_secs_f64(),
        took.as_secs_f64()
    );
}

#[test]
fn bus_faults_at_one_percent_throughout_dock_with_the_retries_counted() {
    let mut trio = Trio::start("trickle", &opts());
    let mut w = Watch::default();
    for c in ["crc 0.01", "drop 0.01", "late 0.01 0.04"] {
        trio.emulator.send_line(c).unwrap();
    }
    let start = Instant::now();
    // Garbage on the line every two seconds until docked.
    let mut next_garbage = Instant::now();
    while !w.docked && start.elapsed() < DOCK_WAIT {
        if Instant::now() >= next_garbage {
            trio.emulator.send_line("garbage 16").unwrap();
            next_garbage += Duration::from_secs(2);
        }
        w.during(&trio, Duration::from_millis(200));
        all_alive(&mut trio);
    }
    docks(&mut trio, &mut w, &short(), "bus faults at 1 % throughout");
    let bus = w.states.last().unwrap().bus;
    assert!(
        bus.retries > 0 && bus.crc_errors > 0 && bus.timeouts > 0,
        "{bus:?}"
    );
    trio.proxy.signal(libc::SIGTERM).unwrap();
    let summary = trio
        .proxy
        .expect_line(Duration::from_secs(20), |l| l.contains("stopped after"))
        .unwrap();
    let retries: u64 = summary
        .split("bus retries ")
        .nth(1)
        .and_then(|r| r.split(',').next())
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("{summary}"));
    assert!(retries >= bus.retries, "{summary}");
    eprintln!("bus faults at 1 %: {bus:?}; {summary}");
}
