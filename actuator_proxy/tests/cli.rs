//! The two binaries as an operator runs them: help, clear errors on bad input, identifying
//! the processors, a profile driven over the emulator's pty, fault injection on the
//! emulator's standard input. (The trio mode, over shared memory:
//! `rt_tests/tests/proxy_trio_ipc.rs`.)

mod common;

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;
use test_support::{binary, ChildGuard};

const PROXY: &str = env!("CARGO_BIN_EXE_actuator_proxy");

/// The rig emulator's binary (another crate's: built by `cargo build --workspace --bins`).
fn emulator() -> PathBuf {
    binary("rig_emulator")
}

/// A test's scratch folder, removed when the test ends, pass or fail.
fn scratch() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("actuator_proxy-cli-")
        .tempdir()
        .unwrap()
}

fn run(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(PROXY).args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

struct Emu {
    guard: ChildGuard,
    path: String,
}

impl Emu {
    fn start(args: &[&str]) -> Emu {
        let mut cmd = Command::new(emulator());
        cmd.args(args).env("RUST_LOG", "warn");
        let guard = ChildGuard::spawn_interactive("rig_emulator", &mut cmd).unwrap();
        let line = guard
            .expect_line(Duration::from_secs(20), |l| l.contains("listening on"))
            .expect("emulator prints its device");
        let path = line
            .split("listening on ")
            .nth(1)
            .and_then(|s| s.split_whitespace().next())
            .unwrap()
            .to_string();
        Emu { guard, path }
    }

    fn send(&mut self, line: &str) {
        self.guard.send_line(line).unwrap();
    }
}

fn profile(dir: &tempfile::TempDir, name: &str, duration_s: f64) -> PathBuf {
    let p = dir.path().join(name);
    let mut times = Vec::new();
    let mut rows = Vec::new();
    let mut t = 0.0;
    while t <= duration_s + 1e-9 {
        let mut r = vec![0.0; 12];
        common::sine_lengths(t, &mut r);
        times.push(t);
        rows.push(r);
        t += 0.25;
    }
    std::fs::write(&p, actuator_proxy::profile::Profile::to_csv(&times, &rows)).unwrap();
    p
}

#[test]
fn help_texts_explain_the_binaries() {
    let (code, out, _) = run(&["--help"]);
    assert_eq!(code, 0);
    for s in [
        "--bus",
        "--profile",
        "--record",
        "--identify",
        "--prefix",
        "--domain",
        "--time-scale",
        "holding: no approval for step k",
        "Exit status",
        "refuses to run",
    ] {
        assert!(out.contains(s), "proxy help lacks {s}:\n{out}");
    }
    let o = Command::new(emulator()).arg("--help").output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    for s in [
        "--device",
        "pseudo-terminal",
        "silent UNIT on|off",
        "reboot UNIT",
        "--truth-log",
        "--time-scale",
        "--prefix",
        "ground truth",
    ] {
        assert!(out.contains(s), "emulator help lacks {s}:\n{out}");
    }
}

#[test]
fn bad_input_gives_clear_errors() {
    let (code, _, err) = run(&[]);
    assert_eq!(code, 2);
    assert!(err.contains("--bus"), "{err}");
    let (code, _, err) = run(&["--bus", "/dev/nonexistent-tty-for-test"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("cannot open serial device /dev/nonexistent-tty-for-test"),
        "{err}"
    );
    let (code, _, err) = run(&["--bus", "/dev/nonexistent-tty-for-test", "--identify"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("cannot open serial device /dev/nonexistent-tty-for-test"),
        "{err}"
    );
    let (code, _, err) = run(&["--bus", "/dev/null", "--baud", "fast"]);
    assert_eq!(code, 2);
    assert!(err.contains("fast"), "{err}");
    let (code, _, err) = run(&["--bus", "/dev/null", "--time-scale", "0"]);
    assert_eq!(code, 1);
    assert!(err.contains("--time-scale"), "{err}");
    let (code, _, err) = run(&["--bus", "/dev/null", "--identify", "--profile", "x.csv"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("--identify") && err.contains("--profile"),
        "{err}"
    );
    let dir = scratch();
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, "[master]\nretries = 3\ntimeout = 1\n").unwrap();
    let (code, _, err) = run(&["--bus", "/dev/null", "--config", cfg.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("bad.toml") && err.contains("timeout"), "{err}");
    std::fs::write(&cfg, "[master]\nresponse_timeout_s = -1\n").unwrap();
    let (code, _, err) = run(&["--bus", "/dev/null", "--config", cfg.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("master.response_timeout_s"), "{err}");
    let prof = dir.path().join("bad.csv");
    std::fs::write(&prof, "t_s,l0_m\n0,0.5\n").unwrap();
    let (code, _, err) = run(&["--bus", "/dev/null", "--profile", prof.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("header"), "{err}");
    let o = Command::new(emulator())
        .args(["--baud", "12"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bus.baud"));
}

#[test]
fn identify_prints_every_processor_and_axis() {
    let emu = Emu::start(&["--baud", "1000000"]);
    let (code, out, err) = run(&["--bus", &emu.path, "--baud", "1000000", "--identify"]);
    assert_eq!(code, 0, "stdout:\n{out}\nstderr:\n{err}");
    for unit in 1..=6 {
        assert!(
            out.contains(&format!(
                "processor {unit}: PMC-2(98)H id 0x2098, register map 1.2"
            )),
            "{out}"
        );
    }
    // One line per actuator, stopped at the emulator's start length (0.51 m on the pulse
    // grid).
    let axes: Vec<&str> = out
        .lines()
        .filter(|l| l.contains(" 0.5100") && l.contains("stopped"))
        .collect();
    assert_eq!(axes.len(), 12, "{out}");
}

#[test]
fn binaries_drive_a_profile_over_the_pty() {
    let mut emu = Emu::start(&["--baud", "1000000"]);
    let dir = scratch();
    let prof = profile(&dir, "sine.csv", 1.5);
    let rec = dir.path().join("record.csv");
    let (code, out, err) = run(&[
        "--bus",
        &emu.path,
        "--baud",
        "1000000",
        "--profile",
        prof.to_str().unwrap(),
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "stdout:\n{out}\nstderr:\n{err}");
    assert!(out.contains("processor 6: PMC-2(98)H"), "{out}");
    assert!(out.contains("every axis settled"), "{out}");
    let csv = std::fs::read_to_string(&rec).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("t_s,seq,bus_cycle_s,released,holding,target0_m"));
    // 1.5 s of profile at the rig's 0.25 s period, then the settling steps.
    assert!(lines.count() >= 6);
    // The emulator answers `status` with its truth.
    emu.send("status");
    let truth = emu
        .guard
        .expect_line(Duration::from_secs(5), |l| l.starts_with("truth"))
        .expect("status line");
    assert!(truth.contains("l11_m="), "{truth}");
}

#[test]
fn fault_commands_on_the_emulator_stop_the_proxy() {
    let mut emu = Emu::start(&["--baud", "1000000"]);
    emu.send("silent 2 on");
    std::thread::sleep(Duration::from_millis(300));
    let (code, _, err) = run(&["--bus", &emu.path, "--baud", "1000000", "--identify"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("processor 2") && err.contains("does not answer"),
        "{err}"
    );
    emu.send("silent 2 off");
    emu.send("nonsense 3");
    std::thread::sleep(Duration::from_millis(300));
    // A drive alarm in the middle of a profile: the proxy stops, says which axis, exit 2.
    let dir = scratch();
    let prof = profile(&dir, "long.csv", 20.0);
    let mut cmd = Command::new(PROXY);
    cmd.args(["--bus", &emu.path, "--baud", "1000000", "--profile"])
        .arg(&prof)
        .env("RUST_LOG", "error");
    let mut proxy = ChildGuard::spawn("actuator_proxy", &mut cmd).unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    emu.send("alarm 3");
    let fault = proxy
        .expect_line(Duration::from_secs(10), |l| l.starts_with("FAULT"))
        .ok();
    let status = proxy.wait_timeout(Duration::from_secs(10));
    let fault = fault.expect("a FAULT line");
    assert!(fault.contains("actuator 3: drive alarm"), "{fault}");
    assert_eq!(status.and_then(|s| s.code()), Some(2));
}
