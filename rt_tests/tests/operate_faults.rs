//! Operating a launched run through faults, with the real binaries: `vgt estop` and
//! `vgt reset` reporting the outcome, `vgt inject` reaching the emulator for every fault kind
//! (and refused on real drives), the launcher killed (issue 14's orderly end: no row lost,
//! the axes stopped before the emulator, no panic) or paused (the run docks), and a dead
//! simulator restarted (it resumes from its checkpoint: the run docks).

use controller::record::Log;
use controller::rig::{Rig, PAPER_RIG_TOML};
use rt_tests::operate::{alive, one_at_a_time, short_scenario, Launched};
use rt_tests::process::ChildGuard;
use rt_tests::workspace::binary;
use shared_types::{ActuatorState, AxisStatus};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn text(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout: {}\nstderr: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The actuator states that arrive within `d`.
fn states_for(
    sub: &shared_types::transport::ContractSubscriber<ActuatorState>,
    d: Duration,
) -> Vec<ActuatorState> {
    let mut out = Vec::new();
    let end = Instant::now() + d;
    while Instant::now() < end {
        while let Ok(Some(s)) = sub.receive() {
            out.push(*s.payload());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    out
}

fn mode(run: &Launched) -> String {
    run.status_json()["supervisor"]["mode"]
        .as_str()
        .unwrap_or("?")
        .to_string()
}

#[test]
fn estop_stops_the_axes_reset_resumes_and_reset_after_an_alarm_tells_the_truth() {
    let _serial = one_at_a_time();
    // At time scale 1 the drives' 0.5 s watchdog is 0.5 s of wall time: a loaded host's
    // stall does not stop an axis (and latch the proxy) in the middle of the test.
    let sc = short_scenario().display().to_string();
    let mut run = Launched::start("estop", &["--scenario", &sc, "--time-scale", "1"], &[]);
    run.status_until(Duration::from_secs(30), |s| {
        s["supervisor"]["mode"] == "running" && s["actuators"]["step"].as_u64() > Some(6)
    });
    let (_node, states) = run.watch_states();
    let period = Duration::from_millis(250);
    let before = states_for(&states, period * 3);
    let k0 = before.last().expect("states arrive").header.step;

    // E-stop: confirmed, every axis stopped by it within two periods of the request, still.
    let sent = Instant::now();
    let out = run.tool("estop", &[]);
    let took = sent.elapsed();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    assert!(
        text(&out).contains("emergency stop latched"),
        "{}",
        text(&out)
    );
    let after = states_for(&states, Duration::from_secs(3));
    let first = after
        .iter()
        .find(|s| {
            (0..s.lengths().len())
                .all(|i| s.status(i).unwrap().contains(AxisStatus::STOPPED_BY_ESTOP))
        })
        .expect("the proxy reports every axis stopped by the e-stop");
    // The tool's own start-up counts against it: allowed its run time plus two periods.
    let allowed = 2 + (took.as_secs_f64() / period.as_secs_f64()).ceil() as u64;
    assert!(
        first.header.step <= k0 + allowed,
        "stopped at step {} after the request at step {k0} (+{allowed} allowed)",
        first.header.step
    );
    eprintln!(
        "e-stop: requested after step {k0}, every axis stopped by step {} (the tool ran {} ms, the period is {} ms)",
        first.header.step,
        took.as_millis(),
        period.as_millis()
    );
    let still: Vec<&ActuatorState> = after
        .iter()
        .filter(|s| s.header.step >= first.header.step + 2)
        .collect();
    assert!(still.len() > 5);
    for s in &still {
        for (a, b) in s.lengths().iter().zip(still[0].lengths()) {
            assert!(
                (a - b).abs() < 3e-5,
                "an axis moved {} m after the e-stop",
                a - b
            );
        }
    }
    assert_eq!(mode(&run), "emergency_stop");

    // Reset: cleared, and the run goes on (the axes move again).
    let out = run.tool("reset", &[]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    assert!(text(&out).contains("latch cleared"), "{}", text(&out));
    let moving = states_for(&states, Duration::from_secs(2));
    let moved = moving.windows(2).any(|w| {
        w[0].lengths()
            .iter()
            .zip(w[1].lengths())
            .any(|(a, b)| (a - b).abs() > 1e-4)
    });
    assert!(moved, "the run did not go on after the reset");

    // A drive alarm: the supervisor latches; a reset exits 0 only when the latch is clear,
    // and then it stays clear.
    let out = run.tool("inject", &["alarm", "--axis", "3"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    run.status_until(Duration::from_secs(10), |s| {
        s["supervisor"]["mode"] == "emergency_stop"
    });
    let mut cleared = false;
    for _ in 0..5 {
        let out = run.tool("reset", &[]);
        let after = run.status_json();
        let latched = after["supervisor"]["latched_faults"]
            .as_str()
            .unwrap_or("?")
            .to_string();
        match out.status.code() {
            Some(0) => {
                assert_eq!(
                    latched,
                    "none",
                    "reset said cleared: {}\n{after}",
                    text(&out)
                );
                cleared = true;
                break;
            }
            Some(1) => {
                assert!(text(&out).contains("still latched"), "{}", text(&out));
                std::thread::sleep(Duration::from_millis(500));
            }
            other => panic!("reset exit {other:?}: {}", text(&out)),
        }
    }
    assert!(cleared, "the alarm's latch never cleared");
    let (code, out) = run.finish(Duration::from_secs(300));
    assert_eq!(code, Some(0), "{out}\n{}", run.launcher.stderr());
    assert!(out.contains("docked"), "{out}");
}

#[test]
fn inject_reaches_the_emulator_for_every_fault_kind_and_is_refused_on_real_drives() {
    let _serial = one_at_a_time();
    let run = Launched::start("inject", &["--timeout-s", "400"], &[]);
    run.status_until(Duration::from_secs(30), |s| {
        s["supervisor"]["mode"] == "running"
    });
    // (arguments, the emulator's command, what status shows in force afterwards)
    let cases: [(&[&str], &str, Option<&str>); 13] = [
        (&["crc", "--rate", "0.05"], "crc 0.05", Some("crc 0.05")),
        (
            &["noise", "--rate", "0.01"],
            "noise 0.01",
            Some("noise 0.01"),
        ),
        (&["drop", "--rate", "0.01"], "drop 0.01", Some("drop 0.01")),
        (
            &["late", "--rate", "0.01", "--delay-s", "0.01"],
            "late 0.01 0.01",
            Some("late 0.01 0.01"),
        ),
        (&["silent", "--unit", "6"], "silent 6 on", Some("silent 6")),
        (&["silent", "--axis", "11", "--off"], "silent 6 off", None),
        (&["stuck", "--axis", "2"], "stuck 2 on", Some("stuck 2")),
        (&["stuck", "--axis", "2", "--off"], "stuck 2 off", None),
        (&["alarm", "--axis", "3"], "alarm 3", None),
        (
            &["glitch", "--axis", "4", "--pulses", "-5"],
            "glitch 4 -5",
            None,
        ),
        (
            &["reboot", "--unit", "2", "--down-s", "0.1"],
            "reboot 2 0.1",
            None,
        ),
        (&["garbage", "--bytes", "8"], "garbage 8", None),
        (&["clear"], "clear", Some("none")),
    ];
    for (i, (args, command, in_force)) in cases.iter().enumerate() {
        let out = run.tool("inject", args);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {}", text(&out));
        assert!(
            text(&out).contains(&format!("injected into run {}", run.prefix)),
            "{}",
            text(&out)
        );
        let s = run.status_json();
        let info = &s["run"];
        assert_eq!(info["faults_injected"].as_u64(), Some(i as u64 + 1), "{s}");
        assert_eq!(info["last_fault_outcome"], "applied", "{s}");
        let forced: Vec<String> = info["faults_in_force"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap().to_string())
            .collect();
        if let Some(f) = in_force {
            assert!(
                forced.iter().any(|x| x == f),
                "{args:?}: in force {forced:?}"
            );
        }
        // The launcher logged it.
        let logged = format!("fault injected into the rig emulator: {command} ");
        let end = Instant::now() + Duration::from_secs(5);
        while !run.launcher.stderr().contains(&logged) {
            assert!(
                Instant::now() < end,
                "`{logged}` not in {}",
                run.launcher.stderr()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        if *command == "crc 0.05" {
            // It reached the emulator: the proxy counts CRC errors on the real line.
            run.status_until(Duration::from_secs(10), |s| {
                s["actuators"]["crc_errors"].as_u64() > Some(0)
            });
        }
    }
    // Bad requests are refused with the flag named, before anything is sent.
    for (args, says) in [
        (&["crc"][..], "--rate"),
        (&["stuck", "--axis", "12"][..], "axis 12"),
        (
            &["crc", "--rate", "0.1", "--axis", "1"][..],
            "--axis does not apply",
        ),
        (&["late", "--rate", "2"][..], "--rate"),
    ] {
        let out = run.tool("inject", args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        assert!(text(&out).contains(says), "{args:?}: {}", text(&out));
    }
    drop(run);

    // Real drives (an emulator the launcher did not start stands in for them): refused.
    let emulator = ChildGuard::spawn_interactive(
        "rig_emulator",
        Command::new(binary("rig_emulator")).args(["--baud", "1000000", "--print-path"]),
    )
    .unwrap();
    let pty = emulator
        .expect_line(Duration::from_secs(20), |l| l.starts_with("/dev/"))
        .unwrap();
    let mut real = Launched::start(
        "real",
        &[
            "--bus",
            pty.trim(),
            "--baud",
            "1000000",
            "--time-scale",
            "3.5",
        ],
        &[],
    );
    let out = real.tool("inject", &["crc", "--rate", "0.1"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        text(&out).contains("drives real hardware"),
        "{}",
        text(&out)
    );
    let s = real.status_json();
    assert_eq!(s["run"]["bus_kind"], "device", "{s}");
    assert_eq!(s["run"]["faults_injected"].as_u64(), Some(0), "{s}");
    // No truth on real drives: the status has the estimate only, and the scenario's gap
    // bound measured on the emulator.
    let j = &s["run"]["judgement"];
    assert!(j["truth"].is_null() && j["model_gap"].is_null(), "{s}");
    assert_eq!(j["model_gap_bound_m"].as_f64(), Some(1e-4), "{s}");
    real.launcher.signal(libc::SIGINT).unwrap();
    let (code, out) = real.finish(Duration::from_secs(60));
    assert_eq!(code, Some(130), "{out}");
    // No ground truth on real drives: the summary says so, states the bound, and prints
    // no NaN.
    assert!(
        out.contains("final error, truth:    none (real drives); the model's gap to the truth measured on the rig emulator for this scenario: 0.100 mm"),
        "{out}"
    );
    assert!(!out.contains("NaN"), "{out}");
}

#[test]
fn a_killed_launcher_loses_no_row_and_its_children_stop_in_order_without_panicking() {
    let _serial = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().join("kill.csv");
    let record_text = record.display().to_string();
    let mut run = Launched::start("kill", &["--record", &record_text], &[("RUST_LOG", "info")]);
    let pids = run.child_pids();
    let (_node, states) = run.watch_states();
    let seen = states_for(&states, Duration::from_secs(4));
    assert!(seen.len() > 20, "{} states", seen.len());
    run.launcher.kill_9().unwrap();
    let killed_after = states_for(&states, Duration::ZERO);
    let last_seen = killed_after
        .last()
        .or(seen.last())
        .map(|s| s.header.step)
        .unwrap();
    // The children notice (the kernel's SIGTERM; the emulator: its input closed) and stop.
    let end = Instant::now() + Duration::from_secs(30);
    while pids.iter().any(|p| alive(*p)) {
        assert!(
            Instant::now() < end,
            "children outlived the launcher: {pids:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(200));
    let err = run.launcher.stderr();
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains("rig emulator stopped, every axis standing still"),
        "the axes decelerated before the emulator stopped: {err}"
    );
    // Every row the launcher wrote is complete, up to the last step it had seen.
    let text = std::fs::read_to_string(&record).unwrap();
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    let log = Log::parse(complete).expect("every complete row parses");
    let last_t = *log.values("t_s").unwrap().last().unwrap();
    let last_row_step = (last_t / 0.25).round() as u64;
    assert!(
        last_row_step + 2 >= last_seen,
        "the log ends at step {last_row_step}, the run was at {last_seen}"
    );
}

#[test]
fn a_dead_simulator_is_restarted_and_counted() {
    let _serial = one_at_a_time();
    let sc = short_scenario().display().to_string();
    let mut run = Launched::start("restart", &["--scenario", &sc, "--time-scale", "1"], &[]);
    let s = run.status_until(Duration::from_secs(30), |s| {
        s["supervisor"]["mode"] == "running" && s["actuators"]["step"].as_u64() > Some(8)
    });
    let sim = s["run"]["pids"]["simulator"].as_i64().unwrap() as i32;
    // SAFETY: kill(2) of the run's simulator (its pid from the run's own info).
    unsafe {
        libc::kill(sim, libc::SIGKILL);
    }
    let after = run.status_until(Duration::from_secs(20), |s| {
        s["run"]["simulator_restarts"].as_u64() == Some(1)
            && s["run"]["pids"]["simulator"]
                .as_i64()
                .is_some_and(|p| p != 0 && p as i32 != sim)
    });
    let new = after["run"]["pids"]["simulator"].as_i64().unwrap() as i32;
    assert!(alive(new), "the restarted simulator runs");
    let err = run.launcher.stderr();
    assert!(err.contains("the simulator exited"), "{err}");
    assert!(err.contains("restarted it"), "{err}");
    let (code, out) = run.finish(Duration::from_secs(240));
    assert!(out.contains("simulator restarts 1"), "{out}");
    // Docked only if docked in truth too (controller::judge): a restarted simulator that
    // cannot resume from the live state (its model starts the scenario again) says docked
    // where the emulator's truth is far from the port, and the launcher must not call that
    // a success.
    let truth_mm: f64 = out
        .lines()
        .find_map(|l| l.trim().strip_prefix("final error, truth:"))
        .and_then(|r| {
            r.trim()
                .strip_prefix("position ")?
                .split_whitespace()
                .next()?
                .parse()
                .ok()
        })
        .expect("the final true error");
    // The restarted simulator resumes from the checkpoint the dead one left (issue 14): the
    // run docks, in truth too.
    assert_eq!(code, Some(0), "the resumed run docks: {out}");
    assert!(
        truth_mm <= 1.0 && out.contains("scenario short-docking: docked"),
        "exit 0 at {truth_mm} mm from the port: {out}"
    );
    let err = run.launcher.stderr();
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_paused_launcher_is_not_a_stopped_one_and_the_run_docks() {
    let _serial = one_at_a_time();
    let sc = short_scenario().display().to_string();
    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().join("pause.csv");
    let record_text = record.display().to_string();
    let mut run = Launched::start("pause", &["--scenario", &sc, "--record", &record_text], &[]);
    run.status_until(Duration::from_secs(30), |s| {
        s["supervisor"]["mode"] == "running" && s["actuators"]["step"].as_u64() > Some(8)
    });
    let (_node, states) = run.watch_states();
    run.launcher.signal(libc::SIGSTOP).unwrap();
    // The trio goes on without its launcher: it only starts, watches and records.
    let during = states_for(&states, Duration::from_secs(2));
    run.launcher.signal(libc::SIGCONT).unwrap();
    assert!(
        during.len() >= 4,
        "the trio ran on while the launcher was paused: {} states",
        during.len()
    );
    let (code, out) = run.finish(Duration::from_secs(240));
    assert_eq!(code, Some(0), "a paused launcher's run docks: {out}");
    // The rows of the pause were written after it (the launcher reads the queued states).
    let text = std::fs::read_to_string(&record).unwrap();
    let log = Log::parse(&text).expect("the log parses");
    let steps: Vec<u64> = log
        .values("t_s")
        .unwrap()
        .iter()
        .map(|t| (t / 0.25).round() as u64)
        .collect();
    for s in &during {
        assert!(
            steps.contains(&s.header.step),
            "step {} of the pause is in the log",
            s.header.step
        );
    }
    let err = run.launcher.stderr();
    assert!(!err.contains("panicked"), "{err}");
}

/// The paper's rig with `supervisor.latch_timeout_s` = `timeout_s`, in a file of its own.
fn rig_with_latch_timeout(timeout_s: f64) -> tempfile::TempPath {
    let path = test_support::rigs::written(&test_support::rigs::edited(
        PAPER_RIG_TOML,
        "latch_timeout_s = 60.0",
        &format!("latch_timeout_s = {timeout_s}"),
    ));
    Rig::load(&path).unwrap();
    path
}

#[test]
fn a_bus_latch_nobody_resets_ends_the_launched_run_with_its_reason_in_time() {
    let _serial = one_at_a_time();
    let timeout_s = 20.0;
    let scale = 3.5;
    let rig = rig_with_latch_timeout(timeout_s);
    let rig_text = rig.display().to_string();
    let sc = short_scenario().display().to_string();
    let mut run = Launched::start(
        "latchend",
        &[
            "--scenario",
            &sc,
            "--rig",
            &rig_text,
            "--time-scale",
            &scale.to_string(),
        ],
        &[],
    );
    run.status_until(Duration::from_secs(30), |s| {
        s["supervisor"]["mode"] == "running" && s["actuators"]["step"].as_u64() > Some(4)
    });
    let injected = run.tool("inject", &["crc", "--rate", "0.3"]);
    assert!(injected.status.success(), "{}", text(&injected));
    let start = Instant::now();
    // The proxy's latch shows in the status, as the proxy's.
    let s = run.status_until(Duration::from_secs(30), |s| {
        s["supervisor"]["proxy_latched"]
            .as_str()
            .is_some_and(|r| r.contains("bus_fault"))
    });
    let seen = start.elapsed();
    assert!(
        s["supervisor"]["latched_faults"]
            .as_str()
            .is_some_and(|r| r.contains("bus_fault")),
        "{s}"
    );
    let plain = run.tool("status", &[]);
    let plain = String::from_utf8_lossy(&plain.stdout).to_string();
    assert!(
        plain.contains("latched faults [") && plain.contains("the proxy's: [bus_fault"),
        "{plain}"
    );
    let latched = Instant::now();
    let (code, out) = run.finish(Duration::from_secs(120));
    let took = latched.elapsed();
    assert_eq!(code, Some(1), "ended with the latch's reason: {out}");
    let ending = out
        .lines()
        .find(|l| l.contains("stopped: latched ["))
        .unwrap_or_else(|| panic!("the summary names the latch: {out}"));
    assert!(
        ending.contains("bus_fault") && ending.contains("latch_timeout"),
        "{ending}"
    );
    assert!(
        out.contains("latched faults at the end: [") && !out.contains("stopped: supervisor"),
        "{out}"
    );
    // Within the configured time (rig seconds over the time scale), give or take the
    // host's scheduling and the orderly stop.
    let wall = Duration::from_secs_f64(timeout_s / scale);
    assert!(
        took + seen >= wall && took <= wall + Duration::from_secs(20),
        "ended {:.2} s after the latch showed, configured {:.2} s",
        took.as_secs_f64(),
        wall.as_secs_f64()
    );
    let err = run.launcher.stderr();
    assert!(!err.contains("panicked"), "{err}");
    eprintln!(
        "launched, crc 30 % never reset: latch in the status {:.2} s after the errors began; the run ended {:.2} s later (configured {:.2} s wall): {ending}",
        seen.as_secs_f64(),
        took.as_secs_f64(),
        wall.as_secs_f64()
    );
}

#[test]
fn bus_faults_at_one_percent_throughout_a_launched_run_dock_with_the_retries_in_the_summary() {
    let _serial = one_at_a_time();
    let sc = short_scenario().display().to_string();
    let mut run = Launched::start("trickle", &["--scenario", &sc], &[]);
    for args in [
        &["crc", "--rate", "0.01"][..],
        &["drop", "--rate", "0.01"],
        &["late", "--rate", "0.01", "--delay-s", "0.04"],
    ] {
        let o = run.tool("inject", args);
        assert!(o.status.success(), "{}", text(&o));
    }
    // Garbage on the line every second until the run ends.
    let mut garbage = 0;
    let status = loop {
        if let Some(s) = run.launcher.wait_timeout(Duration::from_secs(1)) {
            break s;
        }
        let o = run.tool("inject", &["garbage", "--bytes", "16"]);
        garbage += u32::from(o.status.success());
    };
    std::thread::sleep(Duration::from_millis(100));
    let out = run.launcher.stdout_lines().join("\n");
    assert_eq!(status.code(), Some(0), "docked through the faults: {out}");
    assert!(garbage >= 2, "garbage sent {garbage} times: {out}");
    let proxy = out
        .lines()
        .find(|l| l.contains("actuator_proxy: stopped after"))
        .unwrap_or_else(|| panic!("the proxy's summary: {out}"));
    let count = |word: &str| -> u64 {
        proxy
            .split(word)
            .nth(1)
            .and_then(|r| r.split([',', ';']).next())
            .and_then(|n| n.trim().parse().ok())
            .unwrap_or_else(|| panic!("`{word}` in {proxy}"))
    };
    let (retries, crc, timeouts) = (
        count("bus retries "),
        count("CRC errors "),
        count("timeouts "),
    );
    assert!(
        retries > 0 && crc + timeouts > 0 && retries >= crc.min(timeouts),
        "{proxy}"
    );
    let err = run.launcher.stderr();
    assert!(!err.contains("panicked"), "{err}");
    eprintln!("launched, bus faults at 1 % and garbage every second: docked; {proxy}");
}

/// SIGKILL of the run's `role` (its pid from the run's own info) once the run moves; the
/// launcher restarts it (a new pid) and `vgt status` counts it (JSON and text); returns the
/// status then.
fn kill_and_await_restart(run: &Launched, role: &str) -> serde_json::Value {
    let (counter, said) = match role {
        "supervisor" => ("supervisor_restarts", "supervisor 1, actuator proxy 0"),
        _ => ("proxy_restarts", "supervisor 0, actuator proxy 1"),
    };
    let s = run.status_until(Duration::from_secs(30), |s| {
        s["supervisor"]["mode"] == "running" && s["actuators"]["step"].as_u64() > Some(8)
    });
    let pid = s["run"]["pids"][role].as_i64().unwrap() as i32;
    // SAFETY: kill(2) of one of the run's processes, its pid from the run's own info.
    unsafe {
        libc::kill(pid, libc::SIGKILL);
    }
    let after = run.status_until(Duration::from_secs(30), |s| {
        s["run"]["pids"][role]
            .as_i64()
            .is_some_and(|p| p != 0 && p as i32 != pid && alive(p as i32))
            && s["run"][counter].as_u64() == Some(1)
    });
    let status = text(&run.tool("status", &[]));
    assert!(
        status.contains(&format!("restarts: simulator 0, {said}")),
        "{status}"
    );
    after
}

#[test]
fn a_dead_supervisor_is_restarted_latched_and_after_a_reset_the_run_docks() {
    let _serial = one_at_a_time();
    let sc = short_scenario().display().to_string();
    let mut run = Launched::start("supdead", &["--scenario", &sc, "--time-scale", "2"], &[]);
    kill_and_await_restart(&run, "supervisor");
    // The restarted supervisor comes up latched: nothing moves until an operator's reset.
    let s = run.status_until(Duration::from_secs(30), |s| {
        s["supervisor"]["latched_faults"]
            .as_str()
            .is_some_and(|r| r.contains("restarted"))
    });
    assert_eq!(s["supervisor"]["mode"], "emergency_stop", "{s}");
    let (_node, states) = run.watch_states();
    let held = states_for(&states, Duration::from_secs(1));
    assert!(
        held.len() >= 3 && held.iter().all(|s| s.executed_verdict == 0),
        "the axes hold while the restarted supervisor is latched"
    );
    let out = run.tool("reset", &[]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let (code, out) = run.finish(Duration::from_secs(240));
    assert_eq!(code, Some(0), "docked after the reset: {out}");
    assert!(out.contains("supervisor restarts 1"), "{out}");
    let err = run.launcher.stderr();
    assert!(
        err.contains("restarted it") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn a_dead_proxy_is_restarted_reads_back_and_the_run_docks_with_its_log_going_on() {
    let _serial = one_at_a_time();
    let sc = short_scenario().display().to_string();
    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().join("proxydead.csv");
    let record_text = record.display().to_string();
    let mut run = Launched::start(
        "proxydead",
        &[
            "--scenario",
            &sc,
            "--time-scale",
            "2",
            "--record",
            &record_text,
        ],
        &[],
    );
    kill_and_await_restart(&run, "actuator_proxy");
    let (code, out) = run.finish(Duration::from_secs(240));
    assert_eq!(code, Some(0), "docked after the proxy's restart: {out}");
    assert!(out.contains("proxy restarts 1"), "{out}");
    // The log's time goes on across the restart (the new proxy counts its steps from 0).
    let text = std::fs::read_to_string(&record).unwrap();
    let log = Log::parse(&text).expect("the log parses");
    let t = log.values("t_s").unwrap();
    assert!(
        t.windows(2).all(|w| w[1] > w[0]),
        "the log's time goes forward across the restart"
    );
    let err = run.launcher.stderr();
    assert!(
        err.contains("restarted it") && !err.contains("panicked"),
        "{err}"
    );
}
