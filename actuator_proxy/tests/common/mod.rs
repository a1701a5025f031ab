//! Shared helpers of the integration tests: an emulator on its own pseudo-terminal pair per
//! test (tests run in parallel), a connected proxy, profiles, Python children that are
//! killed when the test ends, pass or fail.

#![allow(dead_code)]

use actuator_proxy::config::{EmulatorConfig, ProxyConfig};
use actuator_proxy::emulator::PtyEmulator;
use actuator_proxy::line::{self, LineSettings};
use actuator_proxy::proxy::{ActuatorProxy, StepReport};
use controller::rig::Rig;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

pub type Proxy = ActuatorProxy<serialport::TTYPort>;

pub fn rig() -> Rig {
    Rig::paper_default()
}

/// An emulator configuration for tests: the structure off unless asked (it is checked in
/// its own test), everything else default.
pub fn emu_config(baud: u32) -> EmulatorConfig {
    let mut c = EmulatorConfig::default();
    c.bus.baud = baud;
    c.emulator.structure = false;
    c
}

/// A proxy configuration for tests: a response timeout and a drive watchdog generous
/// enough for a loaded CI machine (tests of those two set their own).
pub fn proxy_config(baud: u32) -> ProxyConfig {
    let mut c = ProxyConfig::default();
    c.bus.baud = baud;
    c.master.response_timeout_s = 0.15;
    c.master.watchdog_s = Some(2.0);
    c
}

pub fn spawn(cfg: &EmulatorConfig) -> PtyEmulator {
    PtyEmulator::spawn(&rig(), cfg).expect("emulator starts on a pty")
}

pub fn connect(emu: &PtyEmulator, cfg: &ProxyConfig) -> Proxy {
    let port = line::open(&emu.slave_path, &cfg.bus).expect("open the emulator's pty");
    ActuatorProxy::connect(port, &rig(), cfg).expect("proxy connects")
}

/// The test profile: every actuator on its own sine around 0.51 m, well inside the rated
/// speed (amplitude <= 0.4 mm over a 3 s period).
pub fn sine_lengths(t_s: f64, out: &mut [f64]) {
    for (i, o) in out.iter_mut().enumerate() {
        let amp = 0.0004 * (1.0 + (i % 3) as f64) / 3.0;
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        *o = 0.510004 + sign * amp * (2.0 * std::f64::consts::PI * t_s / 3.0).sin();
    }
}

/// Runs `f(t)` targets each control period for `duration_s`, then keeps the last targets
/// until every axis settled (at most `settle_s`). Calls `each` with every report. Returns
/// the number of steps, or the first report with a fatal fault.
pub fn drive(
    proxy: &mut Proxy,
    duration_s: f64,
    settle_s: f64,
    f: impl Fn(f64, &mut [f64]),
    mut each: impl FnMut(&StepReport),
) -> Result<usize, Box<StepReport>> {
    let n = proxy.axis_count();
    let period = proxy.period_s();
    let mut targets = vec![0.0; n];
    let t0 = Instant::now();
    let mut next = t0;
    let mut steps = 0;
    let mut settle_start = None;
    loop {
        let t = t0.elapsed().as_secs_f64();
        f((t + period).min(duration_s), &mut targets);
        let r = proxy.step_lengths(&targets).expect("step accepted");
        steps += 1;
        each(r);
        if r.has_fatal() {
            return Err(Box::new(r.clone()));
        }
        if t >= duration_s {
            if r.all_settled() {
                return Ok(steps);
            }
            let s = *settle_start.get_or_insert_with(Instant::now);
            assert!(
                s.elapsed().as_secs_f64() < settle_s,
                "axes did not settle: {:?}",
                r.axes()
                    .iter()
                    .map(|a| (a.position_pulses, a.target_pulses, a.status.flags))
                    .collect::<Vec<_>>()
            );
        }
        next += Duration::from_secs_f64(period);
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
}

/// A child process killed (and reaped) when dropped, pass or fail.
pub struct ChildGuard {
    pub child: Child,
    pub name: String,
    lines: Option<std::sync::mpsc::Receiver<String>>,
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl ChildGuard {
    /// Waits for the child to exit within `timeout`; kills it otherwise.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        None
    }

    /// Reads the child's stdout until a line satisfies `pred` (or EOF / timeout); returns
    /// that line. Lines before it are dropped; later calls go on from there.
    pub fn wait_line(&mut self, timeout: Duration, pred: impl Fn(&str) -> bool) -> Option<String> {
        if self.lines.is_none() {
            let out = self.child.stdout.take()?;
            let (tx, rx) = std::sync::mpsc::channel();
            std::thread::spawn(move || {
                let mut r = BufReader::new(out);
                let mut line = String::new();
                loop {
                    line.clear();
                    match r.read_line(&mut line) {
                        Ok(0) | Err(_) => break,
                        Ok(_) => {
                            if tx.send(line.trim_end().to_string()).is_err() {
                                break;
                            }
                        }
                    }
                }
            });
            self.lines = Some(rx);
        }
        let rx = self.lines.as_ref()?;
        let end = Instant::now() + timeout;
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match rx.recv_timeout(left) {
                Ok(l) if pred(&l) => return Some(l),
                Ok(_) => continue,
                Err(_) => return None,
            }
        }
    }

    pub fn new(child: Child, name: &str) -> ChildGuard {
        ChildGuard {
            child,
            name: name.to_string(),
            lines: None,
        }
    }
}

pub fn python_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("python")
}

/// Python 3 with pymodbus, or a clear panic telling how to install it.
pub fn python() -> String {
    let py = std::env::var("PYTHON").unwrap_or_else(|_| "python3".to_string());
    let ok = Command::new(&py)
        .args(["-c", "import pymodbus, serial"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(
        ok,
        "{py} with pymodbus and pyserial is needed: pip install -r actuator_proxy/tests/requirements.txt"
    );
    py
}

pub fn spawn_python(script: &str, args: &[&str]) -> ChildGuard {
    let py = python();
    let child = Command::new(py)
        .arg(python_dir().join(script))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .stdin(Stdio::null())
        .spawn()
        .expect("start python");
    ChildGuard::new(child, script)
}

/// Two pseudo-terminal pairs joined back to back: whatever is written on one slave comes
/// out of the other. Lets two programs that each open a device path talk to each other.
pub struct PtyBridge {
    pub a_path: String,
    pub b_path: String,
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl PtyBridge {
    pub fn new(line: &LineSettings) -> PtyBridge {
        let a = line::pty_pair(line).expect("pty a");
        let b = line::pty_pair(line).expect("pty b");
        let stop = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::new();
        let a_path = a.slave_path.clone();
        let b_path = b.slave_path.clone();
        let a_read = a.master.try_clone_native().expect("clone");
        let b_read = b.master.try_clone_native().expect("clone");
        let pairs = vec![(a_read, b.master), (b_read, a.master)];
        let keep = Arc::new((a.slave, b.slave));
        for (mut from, mut to) in pairs {
            let stop = stop.clone();
            let keep = keep.clone();
            threads.push(std::thread::spawn(move || {
                let _keep = keep;
                let mut buf = [0u8; 512];
                let _ = serialport::SerialPort::set_timeout(&mut from, Duration::from_millis(20));
                while !stop.load(Ordering::SeqCst) {
                    if let Ok(n) = from.read(&mut buf) {
                        if n > 0 && to.write_all(&buf[..n]).is_err() {
                            break;
                        }
                    }
                }
            }));
        }
        PtyBridge {
            a_path,
            b_path,
            stop,
            threads,
        }
    }
}

impl Drop for PtyBridge {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}
