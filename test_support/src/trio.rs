//! The real rig emulator and process trio started one by one (not through `vgt launch`), so a
//! test can give each its own arguments, type fault commands into the emulator, and watch
//! the run's shared memory from the test process. Everything is stopped when it drops.
//! Also the two steps of a run started through `vgt launch`: [`launch_vgt`] and
//! [`status_until_running`].

use crate::ipc::{unique_domain, unique_prefix};
use crate::process::ChildGuard;
use crate::workspace::binary;
use crate::workspace::root;
use shared_types::transport::{ContractSubscriber, IpcConfig, IpcNode};
use shared_types::{ActuatorState, GroundTruth, JointRates, Payload, SupervisorStatus, Verdict};
use std::path::PathBuf;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// The control period of the shipped rig file (`config/rig.toml`, `control.period_s`), s:
/// what every process of a trio started without `--rig` uses.
pub fn shipped_rig_period_s() -> f64 {
    let path = root().join("config/rig.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let rig: toml::Table = text
        .parse()
        .unwrap_or_else(|e| panic!("{} is not TOML: {e}", path.display()));
    rig.get("control")
        .and_then(|c| c.get("period_s"))
        .and_then(toml::Value::as_float)
        .unwrap_or_else(|| panic!("{} has no control.period_s", path.display()))
}

/// How to start a trio.
#[derive(Clone, Debug)]
pub struct TrioOptions {
    /// The scenario the simulator runs (shipped name or file).
    pub scenario: String,
    /// Every process's `--time-scale`.
    pub time_scale: f64,
    /// A rig file for the supervisor alone (its limits are what it enforces).
    pub supervisor_rig: Option<PathBuf>,
    /// The line speed of the emulator and the proxy, bits/s.
    pub baud: u32,
}

impl Default for TrioOptions {
    fn default() -> Self {
        Self {
            scenario: "docking".into(),
            time_scale: 2.0,
            supervisor_rig: None,
            baud: 1_000_000,
        }
    }
}

impl TrioOptions {
    /// The arguments every process of the trio takes: prefix, domain and time scale.
    pub fn common_args(&self, prefix: &str, domain: &str) -> Vec<String> {
        vec![
            "--prefix".into(),
            prefix.into(),
            "--domain".into(),
            domain.into(),
            "--time-scale".into(),
            self.time_scale.to_string(),
        ]
    }
}

/// One of the trio's processes (to restart it: [`Trio::respawn`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// `simulator`.
    Simulator,
    /// `supervisor`.
    Supervisor,
    /// `actuator_proxy`.
    Proxy,
}

/// A running emulator + proxy + simulator + supervisor, and a node to watch them.
pub struct Trio {
    /// The rig emulator (its standard input takes fault commands).
    pub emulator: ChildGuard,
    /// The actuator proxy.
    pub proxy: ChildGuard,
    /// The simulator.
    pub simulator: ChildGuard,
    /// The supervisor.
    pub supervisor: ChildGuard,
    /// The run's IPC configuration.
    pub config: IpcConfig,
    /// The test's own node in the run.
    pub node: IpcNode,
    /// The supervisor's verdicts (only the supervisor's: the subscriber is bound to it).
    pub verdicts: ContractSubscriber<Verdict>,
    /// The proxy's actuator states (only the proxy's).
    pub states: ContractSubscriber<ActuatorState>,
    /// The supervisor's status.
    pub status: ContractSubscriber<SupervisorStatus>,
    /// The simulator's commands (only the simulator's).
    pub rates: ContractSubscriber<JointRates>,
    /// The emulator's ground truth.
    pub truth: ContractSubscriber<GroundTruth>,
    /// The arguments every process took, and the emulator's device.
    common: Vec<String>,
    pty: String,
    opts: TrioOptions,
}

impl Trio {
    /// Starts everything with a unique prefix and domain.
    pub fn start(test: &str, opts: &TrioOptions) -> Trio {
        let prefix = unique_prefix(test).to_string();
        let domain = unique_domain();
        let period = Duration::from_secs_f64(shipped_rig_period_s() / opts.time_scale);
        let config = IpcConfig::from_args(Some(&prefix), Some(&domain), period).unwrap();
        let node = IpcNode::create(&config, "test").unwrap();
        let verdicts = node.subscriber_from::<Verdict>("supervisor").unwrap();
        let states = node
            .subscriber_from::<ActuatorState>("actuator_proxy")
            .unwrap();
        let status = node.subscriber::<SupervisorStatus>().unwrap();
        let rates = node.subscriber_from::<JointRates>("simulator").unwrap();
        let truth = node.subscriber::<GroundTruth>().unwrap();
        let baud = opts.baud.to_string();
        let common = opts.common_args(&prefix, &domain);
        let emulator = ChildGuard::spawn_interactive(
            "rig_emulator",
            Command::new(binary("rig_emulator")).args(&common).args([
                "--baud",
                &baud,
                "--print-path",
            ]),
        )
        .unwrap();
        let pty = emulator
            .expect_line(Duration::from_secs(20), |l| l.starts_with("/dev/"))
            .unwrap()
            .trim()
            .to_string();
        let supervisor = spawn(Role::Supervisor, &common, &pty, opts);
        let simulator = spawn(Role::Simulator, &common, &pty, opts);
        let proxy = spawn(Role::Proxy, &common, &pty, opts);
        Trio {
            emulator,
            proxy,
            simulator,
            supervisor,
            config,
            node,
            verdicts,
            states,
            status,
            rates,
            truth,
            common,
            pty,
            opts: opts.clone(),
        }
    }

    /// Starts `role` again with the arguments it first had (the old process must be gone:
    /// [`ChildGuard::kill_9`]); the new one replaces it in the trio.
    pub fn respawn(&mut self, role: Role) {
        let child = spawn(role, &self.common, &self.pty, &self.opts);
        match role {
            Role::Simulator => self.simulator = child,
            Role::Supervisor => self.supervisor = child,
            Role::Proxy => self.proxy = child,
        }
    }

    /// The process of `role`.
    pub fn child(&mut self, role: Role) -> &mut ChildGuard {
        match role {
            Role::Simulator => &mut self.simulator,
            Role::Supervisor => &mut self.supervisor,
            Role::Proxy => &mut self.proxy,
        }
    }

    /// Collects samples of `sub` until `done` says so or `timeout` passes; returns whether
    /// `done` was satisfied.
    pub fn watch<T: Payload + Copy>(
        sub: &ContractSubscriber<T>,
        timeout: Duration,
        mut done: impl FnMut(&T) -> bool,
    ) -> bool {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            loop {
                match sub.receive() {
                    Ok(Some(s)) => {
                        if done(s.payload()) {
                            return true;
                        }
                    }
                    Ok(None) => break,
                    Err(_) => {}
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }

    /// The newest supervisor status within `timeout`.
    pub fn latest_status(&self, timeout: Duration) -> Option<SupervisorStatus> {
        let mut last = None;
        Trio::watch(&self.status, timeout, |s| {
            last = Some(*s);
            false
        });
        last
    }
}

/// Starts the process of `role` of a trio.
fn spawn(role: Role, common: &[String], pty: &str, opts: &TrioOptions) -> ChildGuard {
    let baud = opts.baud.to_string();
    let (name, mut cmd) = match role {
        Role::Supervisor => {
            let mut c = Command::new(binary("supervisor"));
            if let Some(r) = &opts.supervisor_rig {
                c.arg("--rig").arg(r);
            }
            ("supervisor", c)
        }
        Role::Simulator => {
            let mut c = Command::new(binary("simulator"));
            c.args(["--scenario", &opts.scenario]);
            ("simulator", c)
        }
        Role::Proxy => {
            let mut c = Command::new(binary("actuator_proxy"));
            c.args(["--bus", pty, "--baud", &baud]);
            ("actuator_proxy", c)
        }
    };
    ChildGuard::spawn(name, cmd.args(common)).unwrap()
}

/// `vgt launch` of a run of its own (a unique prefix and domain) with `extra` arguments:
/// the launcher (stopped when it drops), the run's prefix and its domain.
pub fn launch_vgt(test: &str, extra: &[&str]) -> (ChildGuard, String, String) {
    let prefix = unique_prefix(test).to_string();
    let domain = unique_domain();
    let mut cmd = Command::new(binary("vgt"));
    cmd.args(["launch", "--prefix", &prefix, "--domain", &domain])
        .args(extra);
    let child = ChildGuard::spawn("vgt launch", &mut cmd).expect("vgt launch starts");
    (child, prefix, domain)
}

/// `vgt status` of a run, asked every 0.5 s until its supervisor reports running (for 10 s
/// at most): the last answer, and whether it said so.
pub fn status_until_running(prefix: &str, domain: &str) -> (Output, bool) {
    let mut last = None;
    for _ in 0..20 {
        std::thread::sleep(Duration::from_millis(500));
        let out = Command::new(binary("vgt"))
            .args(["status", "--prefix", prefix, "--domain", domain])
            .output()
            .expect("vgt status runs");
        let running = String::from_utf8_lossy(&out.stdout).contains("supervisor: mode running");
        if running {
            return (out, true);
        }
        last = Some(out);
    }
    (last.expect("asked at least once"), false)
}
