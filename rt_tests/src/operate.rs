//! What the tests of operating a launched run share: a short docking scenario, the run's
//! settings and processes as `vgt status --json` reports them, the tools run against a run,
//! the run's `/dev/shm` files and a watch on its actuator states.

use crate::process::ChildGuard;
use crate::workspace::binary;
use serde_json::Value;
use shared_types::transport::{ContractSubscriber, IpcConfig, IpcNode};
use shared_types::ActuatorState;
use std::path::PathBuf;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// A docking scenario that docks in about 22 s of rig time (a port 20 mm to the side, both
/// stages): `rt_tests/data/short-docking.toml`.
pub fn short_scenario() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/short-docking.toml")
}

/// One launching test at a time in a test binary: every launched run is four processes on a
/// 2-core host, and a run starved by its neighbours stalls (its bus times out, the proxy
/// latches) for reasons that are not the test's. Hold the guard for the test's length.
/// (Under cargo-nextest, the test command, every test is a process of its own and the
/// `launched-trio` test group of `.config/nextest.toml` bounds them instead: three at once.)
pub fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|p| p.into_inner())
}

/// A launched run: the launcher, its prefix and domain.
pub struct Launched {
    /// `vgt launch`.
    pub launcher: ChildGuard,
    /// The run's prefix.
    pub prefix: String,
    /// The run's domain.
    pub domain: String,
}

impl Launched {
    /// `vgt launch` with `extra` arguments in a run of its own; returns once it printed
    /// `launched` (its processes are up).
    pub fn start(test: &str, extra: &[&str], env: &[(&str, &str)]) -> Launched {
        let prefix = crate::ipc::unique_prefix(test).to_string();
        let domain = crate::ipc::unique_domain();
        let mut cmd = Command::new(binary("vgt"));
        cmd.args(["launch", "--prefix", &prefix, "--domain", &domain])
            .args(extra);
        for (k, v) in env {
            cmd.env(k, v);
        }
        let launcher = ChildGuard::spawn("vgt launch", &mut cmd).expect("vgt launch starts");
        launcher
            .expect_line(Duration::from_secs(60), |l| l.starts_with("launched"))
            .unwrap();
        Launched {
            launcher,
            prefix,
            domain,
        }
    }

    /// `vgt TOOL --prefix P --domain D ARGS...`, run to its end.
    pub fn tool(&self, tool: &str, args: &[&str]) -> Output {
        Command::new(binary("vgt"))
            .arg(tool)
            .args(["--prefix", &self.prefix, "--domain", &self.domain])
            .args(args)
            .output()
            .expect("vgt runs")
    }

    /// `vgt status --json`, parsed.
    pub fn status_json(&self) -> Value {
        let out = self.tool("status", &["--json"]);
        let text = String::from_utf8_lossy(&out.stdout);
        serde_json::from_str(text.trim()).unwrap_or_else(|e| {
            panic!(
                "vgt status --json printed no JSON ({e}): {text}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        })
    }

    /// `vgt status --json` asked until `done` accepts it (every 0.3 s, `timeout` at most).
    pub fn status_until(&self, timeout: Duration, mut done: impl FnMut(&Value) -> bool) -> Value {
        let end = Instant::now() + timeout;
        loop {
            let s = self.status_json();
            if done(&s) {
                return s;
            }
            assert!(
                Instant::now() < end,
                "status never satisfied the test: {s}\nlauncher: {}",
                self.launcher.stderr()
            );
            std::thread::sleep(Duration::from_millis(300));
        }
    }

    /// The pids of the launcher's children, from the run's own info.
    pub fn child_pids(&self) -> Vec<i32> {
        let s = self.status_until(Duration::from_secs(30), |s| {
            s["run"]["pids"]["actuator_proxy"].as_u64().unwrap_or(0) != 0
        });
        let pids = &s["run"]["pids"];
        ["simulator", "supervisor", "actuator_proxy", "rig_emulator"]
            .iter()
            .filter_map(|n| pids[n].as_i64().filter(|p| *p != 0))
            .map(|p| p as i32)
            .collect()
    }

    /// An observer node in the run and its subscriber of the actuator states.
    pub fn watch_states(&self) -> (IpcNode, ContractSubscriber<ActuatorState>) {
        let config = IpcConfig::from_args(
            Some(&self.prefix),
            Some(&self.domain),
            Duration::from_secs(1),
        )
        .unwrap()
        .observer();
        let node = IpcNode::create(&config, &format!("vgt-test-{}", std::process::id())).unwrap();
        let states = node.subscriber::<ActuatorState>().unwrap();
        (node, states)
    }

    /// Waits for the launcher to exit; its exit status and every stdout line.
    pub fn finish(&mut self, timeout: Duration) -> (Option<i32>, String) {
        let status = self.launcher.wait_timeout(timeout);
        let status = status.unwrap_or_else(|| {
            panic!(
                "vgt launch did not end within {timeout:?}: {}",
                self.launcher.stderr()
            )
        });
        // The rest of its output: its stdout closed with it.
        while self
            .launcher
            .next_line(Duration::from_millis(500))
            .is_some()
        {}
        (status.code(), self.launcher.stdout_lines().join("\n"))
    }
}

impl Drop for Launched {
    fn drop(&mut self) {
        // The launcher first (its children follow it), then the domain's files.
        let _ = self.launcher.kill_9();
        remove_shm(&self.domain);
    }
}

/// True while process `pid` exists (and is not a zombie).
pub fn alive(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| {
            let state = s
                .rsplit(')')
                .next()
                .and_then(|r| r.split_whitespace().next());
            state != Some("Z")
        })
        .unwrap_or(false)
}

/// The files of iceoryx2 domain `domain` in `/dev/shm`.
pub fn shm_files(domain: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(domain))
                .collect()
        })
        .unwrap_or_default()
}

/// Removes the files of `domain` from `/dev/shm` (after a test that checked them).
pub fn remove_shm(domain: &str) {
    for f in shm_files(domain) {
        let _ = std::fs::remove_file(PathBuf::from("/dev/shm").join(f));
    }
}

/// The lines of `text` logged at WARN or ERROR (`tracing`'s level field).
pub fn warnings(text: &str) -> Vec<&str> {
    text.lines()
        .filter(|l| {
            l.split_whitespace()
                .nth(1)
                .is_some_and(|level| level == "WARN" || level == "ERROR")
        })
        .collect()
}

/// The number after `key` in `line` (`... 12 held ...` with key "held" reads backwards:
/// use [`count_before`]; `held=12` reads forwards: use this).
pub fn field(line: &str, key: &str) -> Option<u64> {
    line.split_whitespace()
        .find_map(|w| w.strip_prefix(&format!("{key}=")))
        .and_then(|v| v.trim_matches(|c: char| !c.is_ascii_digit()).parse().ok())
}

/// The number just before the word `word` in `line` (`104 approved`).
pub fn count_before(line: &str, word: &str) -> Option<u64> {
    let words: Vec<&str> = line.split_whitespace().collect();
    words
        .windows(2)
        .find(|w| w[1].trim_end_matches([',', ';', ':']) == word)
        .and_then(|w| w[0].parse().ok())
}
