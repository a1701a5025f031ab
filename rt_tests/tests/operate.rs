//! Operating a launched run (issue 10), with the real binaries: one run per prefix and
//! domain, `vgt status` reading the run's own settings, inputs refused before anything
//! starts, Ctrl-C, and a clean run's quiet log and honest summary. Faults, e-stop and reset
//! are in `operate_faults.rs`.

use controller::record::Log;
use controller::rig::PAPER_RIG_TOML;
use rt_tests::operate::{
    alive, count_before, field, one_at_a_time, remove_shm, shm_files, short_scenario, warnings,
    Launched,
};
use rt_tests::process::ChildGuard;
use rt_tests::python;
use rt_tests::workspace::binary;
use std::process::Command;
use std::time::{Duration, Instant};

const DOCKS: Duration = Duration::from_secs(240);

fn scenario() -> String {
    short_scenario().display().to_string()
}

#[test]
fn a_second_launch_of_a_live_run_is_refused_and_runs_side_by_side_both_dock() {
    let _serial = one_at_a_time();
    let sc = scenario();
    // Time scale 1: two runs share the 2-core host, and the drives' watchdog (0.5 s of rig
    // time) must not see a stall of one of them as a lost bus.
    let args = ["--scenario", &sc, "--time-scale", "1"];
    let mut first = Launched::start("same", &args, &[]);
    let first_pid = first.launcher.pid().unwrap();
    let second = Command::new(binary("vgt"))
        .arg("launch")
        .args(args)
        .args(["--prefix", &first.prefix, "--domain", &first.domain])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("run {}", first.prefix))
            && err.contains(&format!("launcher pid {first_pid}")),
        "the refusal names the live run: {err}"
    );
    // (The proxy joins the run only once it identified the processors on the bus.)
    assert!(
        err.contains("supervisor (pid") && err.contains("simulator (pid"),
        "the refusal names the run's processes: {err}"
    );
    assert!(
        !String::from_utf8_lossy(&second.stdout).contains("launched"),
        "the second launch started something"
    );
    // Another prefix, same host: both dock.
    let mut other = Launched::start("other", &args, &[]);
    for run in [&mut first, &mut other] {
        let (code, out) = run.finish(DOCKS);
        assert_eq!(code, Some(0), "{out}\n{}", run.launcher.stderr());
        assert!(out.contains("scenario short-docking: docked"), "{out}");
        assert!(out.contains("0 emergency stops"), "{out}");
    }
}

/// A rig file like the paper's with another control period.
fn rig_with_period(period_s: f64) -> tempfile::TempPath {
    test_support::rigs::written(&test_support::rigs::edited(
        PAPER_RIG_TOML,
        "period_s = 0.25 ",
        &format!("period_s = {period_s} "),
    ))
}

#[test]
fn status_reads_the_runs_own_settings_at_time_scales_1_3_5_and_7() {
    let _serial = one_at_a_time();
    let sc = scenario();
    // Time scale 7 needs a slower rig: 0.25 s / 7 = 35.7 ms is shorter than the 51 ms bus
    // cycle at 1 Mbaud, and is refused (see bad_inputs_...); 0.5 s / 7 = 71.4 ms fits.
    let slow = rig_with_period(0.5);
    let slow_text = slow.display().to_string();
    for (scale, rig, period_s, wall_ms) in [
        ("1", None, 0.25, 250.0),
        ("3.5", None, 0.25, 71.43),
        ("7", Some(slow_text.as_str()), 0.5, 71.43),
    ] {
        let mut args = vec!["--scenario", &sc, "--time-scale", scale];
        if let Some(r) = rig {
            args.extend(["--rig", r]);
        }
        let mut run = Launched::start("status", &args, &[]);
        let s = run.status_until(Duration::from_secs(30), |s| {
            s["supervisor"]["mode"] == "running"
        });
        let info = &s["run"];
        assert_eq!(
            info["time_scale"].as_f64(),
            Some(scale.parse().unwrap()),
            "{s}"
        );
        assert_eq!(info["period_s"].as_f64(), Some(period_s), "{s}");
        let wall = s["wall_period_s"]
            .as_f64()
            .expect("the period from the deadline")
            * 1e3;
        assert!((wall - wall_ms).abs() < 0.01, "{wall} ms wall: {s}");
        assert_eq!(info["scenario"], "short-docking", "{s}");
        assert_eq!(info["bus_kind"], "emulator", "{s}");
        assert!(
            info["bus"].as_str().unwrap().starts_with("/dev/pts/"),
            "{s}"
        );
        assert_eq!(info["rig"].as_str(), rig, "{s}");
        assert_eq!(info["rig_sha256"].as_str().unwrap().len(), 64, "{s}");
        assert!(info["started_utc"].as_str().unwrap().ends_with('Z'), "{s}");
        // The run judged by the emulator's truth as it goes: the estimate and the truth side
        // by side, the model-vs-truth gap, the scenario's stated bound; no outcome yet.
        let s = run.status_until(Duration::from_secs(30), |s| {
            !s["run"]["judgement"]["model_gap"].is_null()
        });
        let j = &s["run"]["judgement"];
        assert!(j["outcome"].is_null(), "{s}");
        assert_eq!(j["model_gap_bound_m"].as_f64(), Some(1e-4), "{s}");
        let estimate = j["estimate"]["position_m"].as_f64().expect("an estimate");
        let truth = j["truth"]["position_m"].as_f64().expect("a truth");
        // The port is 20 mm to the side: both see the plane centimetres away, never NaN.
        for e in [estimate, truth] {
            assert!((1e-3..0.05).contains(&e), "{s}");
        }
        let (now, largest) = (
            j["model_gap"]["now_m"].as_f64().unwrap(),
            j["model_gap"]["largest_position_m"].as_f64().unwrap(),
        );
        assert!(now <= largest && largest < 1e-3, "{s}");
        // The text form says the same.
        let text = run.tool("status", &[]);
        let text = String::from_utf8_lossy(&text.stdout);
        assert!(
            text.contains(&format!(
                "time scale {scale}, period {period_s} s ({wall_ms:.2} ms wall)"
            )),
            "{text}"
        );
        assert!(text.contains("docking error: estimate "), "{text}");
        assert!(text.contains("model vs truth: docking plane"), "{text}");
        for process in [
            "launcher",
            "simulator",
            "supervisor",
            "actuator_proxy",
            "rig_emulator",
        ] {
            assert!(text.contains(&format!("process {process} (pid")), "{text}");
        }
        if scale == "3.5" {
            // --watch refreshes once a second until Ctrl-C.
            let watch = ChildGuard::spawn(
                "vgt status --watch",
                Command::new(binary("vgt")).args([
                    "status",
                    "--watch",
                    "--prefix",
                    &run.prefix,
                    "--domain",
                    &run.domain,
                ]),
            )
            .unwrap();
            let mut watch = watch;
            for _ in 0..3 {
                watch
                    .expect_line(Duration::from_secs(10), |l| l.starts_with("run "))
                    .unwrap();
            }
            watch.signal(libc::SIGINT).unwrap();
            assert_eq!(
                watch
                    .wait_timeout(Duration::from_secs(10))
                    .and_then(|s| s.code()),
                Some(0),
                "{}",
                watch.stderr()
            );
        }
        run.launcher.signal(libc::SIGINT).unwrap();
        let (code, out) = run.finish(Duration::from_secs(60));
        assert_eq!(code, Some(130), "{out}");
    }
}

#[test]
fn status_never_panics_on_any_argument() {
    let domain = rt_tests::ipc::unique_domain();
    for args in [
        vec!["--prefix", ""],
        vec!["--prefix", "a b"],
        vec!["--prefix", "/x/"],
        vec!["--prefix", &"p".repeat(200)],
        vec!["--domain", "a/b"],
        vec!["--domain", ""],
        vec!["--time-scale", "0"],
        vec!["--json", "--watch", "--prefix", "nobody-runs-this"],
        vec!["--bogus"],
        vec!["--prefix", "nobody-runs-this"],
    ] {
        let mut cmd = Command::new(binary("vgt"));
        cmd.arg("status").args(&args);
        if !args.contains(&"--domain") {
            cmd.args(["--domain", &domain]);
        }
        let out = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(
            matches!(out.status.code(), Some(1 | 2)),
            "{args:?}: {:?} {err}",
            out.status
        );
    }
    remove_shm(&domain);
}

#[test]
fn bad_inputs_are_refused_before_anything_starts() {
    let missing = std::env::temp_dir().join(format!("no-such-folder-{}", std::process::id()));
    let record = missing.join("run.csv");
    let record_text = record.display().to_string();
    let cases: [(&[&str], &[&str]); 5] = [
        (
            &["--record", &record_text],
            &[&record_text, "does not exist"],
        ),
        (
            &["--time-scale", "20"],
            &[
                "--time-scale 20",
                "12.5 ms",
                "shortest bus cycle",
                "ms at 1000000 baud",
            ],
        ),
        (&["--time-scale", "NaN"], &["--time-scale NaN", "finite"]),
        (
            &["--bus", "/dev/no-such-bus"],
            &["--bus /dev/no-such-bus", "cannot open"],
        ),
        (&["--baud", "7"], &["--baud 7"]),
    ];
    for (args, says) in cases {
        let prefix = rt_tests::ipc::unique_prefix("bad").to_string();
        let domain = rt_tests::ipc::unique_domain();
        let out = Command::new(binary("vgt"))
            .args(["launch", "--prefix", &prefix, "--domain", &domain])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        for s in says {
            assert!(err.contains(s), "{args:?}: `{s}` not in: {err}");
        }
        assert!(
            !String::from_utf8_lossy(&out.stdout).contains("launched"),
            "{args:?}"
        );
        // Nothing started: no process of the run ever created a node or a service.
        assert_eq!(shm_files(&domain), Vec::<String>::new(), "{args:?}");
    }
    assert!(!missing.exists());
}

#[test]
fn sigint_stops_the_run_in_order_and_leaves_a_complete_self_describing_log() {
    let _serial = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().join("sigint.csv");
    let record_text = record.display().to_string();
    let mut run = Launched::start("sigint", &["--record", &record_text], &[]);
    let pids = run.child_pids();
    assert_eq!(pids.len(), 4, "{pids:?}");
    // Some rows first.
    let end = Instant::now() + Duration::from_secs(60);
    let rows = |t: String| t.lines().filter(|l| !l.starts_with('#')).count();
    while std::fs::read_to_string(&record).map_or(0, rows) < 80 {
        assert!(Instant::now() < end, "no rows: {}", run.launcher.stderr());
        std::thread::sleep(Duration::from_millis(100));
    }
    run.launcher.signal(libc::SIGINT).unwrap();
    let (code, out) = run.finish(Duration::from_secs(60));
    assert_eq!(code, Some(130), "{out}\n{}", run.launcher.stderr());
    assert!(out.contains("interrupted"), "{out}");
    assert!(!out.contains("NaN"), "{out}");
    assert!(out.contains("actuator_proxy: stopped after"), "{out}");
    assert!(
        out.contains("axes moving 0"),
        "the emulator stopped last: {out}"
    );
    for pid in &pids {
        assert!(!alive(*pid), "process {pid} outlived its launcher");
    }
    // Every process removed its shared memory; iceoryx2 keeps only the domain's 16-byte
    // management segment.
    let left: Vec<String> = shm_files(&run.domain)
        .into_iter()
        .filter(|f| !f.ends_with(".global_mgmt"))
        .collect();
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    remove_shm(&run.domain);

    // The log: complete to its last row, with its metadata.
    let text = std::fs::read_to_string(&record).unwrap();
    assert!(text.ends_with('\n'), "the last row is cut");
    let log = Log::parse(&text).expect("every row parses");
    for key in [
        "format",
        "scenario",
        "rig",
        "rig_sha256",
        "time_scale",
        "line_speed_baud",
        "software_version",
        "contract_version",
        "started_utc",
        "stage_codes",
        "verdict_codes",
        "reason_bits",
    ] {
        assert!(
            log.meta(key).is_some_and(|v| !v.is_empty()),
            "metadata {key}"
        );
    }
    assert_eq!(log.meta("scenario"), Some("docking"));
    assert_eq!(log.meta("time_scale"), Some("3.5"));
    assert_eq!(log.meta("line_speed_baud"), Some("1000000"));
    assert_eq!(
        log.meta("contract_version"),
        Some(shared_types::CONTRACT_VERSION.to_string().as_str())
    );
    let rows_line = out
        .lines()
        .find(|l| l.contains("run log:") && l.contains("rows)"))
        .expect("the log's path at the end");
    assert!(rows_line.contains(&record_text), "{rows_line}");
    let rows: usize = rows_line
        .rsplit('(')
        .next()
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert_eq!(log.rows.len(), rows, "the summary's rows are the log's");
    // Stage and verdict codes are the contract's.
    for s in log.values("stage").unwrap() {
        assert!((1.0..=5.0).contains(&s), "stage {s}");
    }
    let verdicts = log.values("verdict").unwrap();
    assert!(verdicts.iter().all(|v| (0.0..=4.0).contains(v)));
    assert!(verdicts.iter().filter(|&&v| v == 1.0).count() > 40);
    // The Python reader reads the same log.
    let py = python::command("runlog.py").arg(&record).output().unwrap();
    assert!(
        py.status.success(),
        "{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();
    assert_eq!(v["rows"].as_u64(), Some(rows as u64));
    assert_eq!(v["metadata"]["scenario"], "docking");
    assert_eq!(v["columns"].as_array().unwrap().len(), log.columns.len());
}

#[test]
fn a_clean_launch_is_quiet_and_its_summary_agrees_with_the_processes() {
    let _serial = one_at_a_time();
    let sc = scenario();
    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().join("clean.csv");
    let record_text = record.display().to_string();
    // At time scale 1 the 250 ms period leaves a loaded host room; INFO shows the
    // processes' own stop lines.
    let mut run = Launched::start(
        "clean",
        &[
            "--scenario",
            &sc,
            "--time-scale",
            "1",
            "--record",
            &record_text,
        ],
        &[("RUST_LOG", "info")],
    );
    let (code, out) = run.finish(DOCKS);
    let err = run.launcher.stderr();
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert_eq!(warnings(&err), Vec::<&str>::new(), "a clean run warned");
    assert!(err.matches("progress: step").count() >= 2, "{err}");
    assert!(
        out.contains(&format!("run log: {record_text}\n")),
        "the path at the start: {out}"
    );
    // The supervisor's counts in the summary are the ones it logged when it stopped.
    let logged = err
        .lines()
        .find(|l| l.contains("supervisor stopped"))
        .expect("the supervisor's stop line");
    let summary = out
        .lines()
        .find(|l| l.trim_start().starts_with("supervisor:"))
        .expect("the summary's supervisor line");
    for (key, word) in [
        ("commands", "commands"),
        ("approved", "approved"),
        ("scaled", "scaled"),
        ("held", "held"),
        ("emergency_stops", "emergency"),
    ] {
        assert_eq!(
            field(logged, key),
            count_before(summary, word),
            "{key}: {logged} vs {summary}"
        );
    }
    // The proxy's own stop summary is shown.
    assert!(out.contains("actuator_proxy: stopped after"), "{out}");
    // The log's verdicts are the summary's.
    let log = Log::parse(&std::fs::read_to_string(&record).unwrap()).unwrap();
    let seen = out
        .lines()
        .find(|l| l.contains("steps seen by the launcher"))
        .unwrap();
    let verdicts = log.values("verdict").unwrap();
    for (code, word) in [(1.0, "approved"), (2.0, "scaled"), (3.0, "held")] {
        let n = verdicts.iter().filter(|&&v| v == code).count() as u64;
        assert_eq!(Some(n), count_before(seen, word), "{word}: {seen}");
    }
    // The contract's stage codes: approach (2) then docking (3) to the end (docked, 4, once
    // the simulator says so).
    let stages = log.values("stage").unwrap();
    assert!(stages.contains(&2.0) && stages.contains(&3.0), "{stages:?}");
    assert!(matches!(stages.last(), Some(&(3.0 | 4.0))), "{stages:?}");
    assert!(!out.contains("NaN"), "{out}");
}

#[test]
fn on_a_terminal_the_progress_line_updates_in_place() {
    let _serial = one_at_a_time();
    use std::io::Read;
    use std::os::fd::FromRawFd;
    let (mut master, mut slave) = (0, 0);
    // SAFETY: openpty fills two descriptors we then own; no name, termios or size given.
    let r = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(r, 0, "openpty: {}", std::io::Error::last_os_error());
    // SAFETY: both descriptors are ours alone from here on.
    let (mut master, slave) = unsafe {
        (
            std::fs::File::from_raw_fd(master),
            std::fs::File::from_raw_fd(slave),
        )
    };
    let reader = std::thread::spawn(move || {
        let mut out = Vec::new();
        // Ends with EIO once the last holder of the terminal's other side is gone.
        let _ = master.read_to_end(&mut out);
        String::from_utf8_lossy(&out).into_owned()
    });
    let prefix = rt_tests::ipc::unique_prefix("tty").to_string();
    let domain = rt_tests::ipc::unique_domain();
    let sc = scenario();
    let mut child = Command::new(binary("vgt"))
        .args([
            "launch",
            "--scenario",
            &sc,
            "--prefix",
            &prefix,
            "--domain",
            &domain,
        ])
        .stdout(std::process::Stdio::null())
        .stderr(slave)
        .spawn()
        .unwrap();
    let end = Instant::now() + DOCKS;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > end {
            let _ = child.kill();
            panic!("vgt launch did not end");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(status.success(), "{status}");
    let tty = reader.join().unwrap();
    let updates = tty.matches("\r\u{1b}[Kstep ").count();
    assert!(updates >= 5, "{updates} in-place updates: {tty:?}");
    assert!(
        !tty.contains("progress:"),
        "plain lines on a terminal: {tty:?}"
    );
    remove_shm(&domain);
}
