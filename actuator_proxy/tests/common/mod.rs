//! Shared helpers of the integration tests: an emulator on its own pseudo-terminal pair per
//! test (tests run in parallel), a connected proxy, profiles, Python children that are
//! killed when the test ends, pass or fail.

#![allow(dead_code)]

use actuator_proxy::config::ProxyConfig;
use actuator_proxy::proxy::{ActuatorProxy, StepReport};
use bus_protocol::line::{self, LineSettings};
use controller::rig::Rig;
use rig_emulator::config::EmulatorConfig;
use rig_emulator::emulator::PtyEmulator;
use std::io::{Read, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use test_support::ChildGuard;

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

fn python_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("python")
}

/// A pymodbus script of `tests/python/` with `args`, killed when the guard drops; a clear
/// panic telling how to install pymodbus when it is missing.
pub fn spawn_python(script: &str, args: &[&str]) -> ChildGuard {
    test_support::python::check(
        &["pymodbus", "serial"],
        "pymodbus",
        &python_dir().join("..").join("requirements.txt"),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mut cmd = test_support::python::command(&python_dir().join(script));
    cmd.args(args);
    ChildGuard::spawn(script, &mut cmd).expect("start python")
}

/// Two pseudo-terminal pairs joined back to back: whatever is written on one slave comes
/// out of the other. Lets two programs that each open a device path talk to each other.
pub struct PtyBridge {
    pub a_path: String,
    pub b_path: String,
    _copiers: Copiers,
}

impl PtyBridge {
    pub fn new(line: &LineSettings) -> PtyBridge {
        let a = line::pty_pair(line).expect("pty a");
        let b = line::pty_pair(line).expect("pty b");
        let a_path = a.slave_path.clone();
        let b_path = b.slave_path.clone();
        let a_read = a.master.try_clone_native().expect("clone");
        let b_read = b.master.try_clone_native().expect("clone");
        let keep = Arc::new((a.slave, b.slave));
        let copiers = Copiers::start(vec![(a_read, b.master), (b_read, a.master)], keep, None);
        PtyBridge {
            a_path,
            b_path,
            _copiers: copiers,
        }
    }
}

/// A tap on the line between the proxy and the emulator: the proxy opens `path`, the tap
/// copies both ways and can corrupt one byte of chosen request frames (line noise that
/// every processor hears) or hold chosen requests up (an adapter that delivers late).
pub struct LineTap {
    pub path: String,
    corrupter: Arc<Mutex<Corrupter>>,
    _copiers: Copiers,
}

/// Corrupts the next request frames that start with `header`; holds up the next chunks of
/// requests that start with `held_header`.
#[derive(Default)]
struct Corrupter {
    header: Vec<u8>,
    remaining: usize,
    matched: usize,
    corrupted: usize,
    held_header: Vec<u8>,
    held_remaining: usize,
    hold: Duration,
}

impl Corrupter {
    /// How long to hold `bytes` (the start of a read) up before passing them on.
    fn hold_for(&mut self, bytes: &[u8]) -> Duration {
        if self.held_remaining > 0 && bytes.starts_with(&self.held_header) {
            self.held_remaining -= 1;
            return self.hold;
        }
        Duration::ZERO
    }

    fn filter(&mut self, bytes: &mut [u8]) {
        for b in bytes.iter_mut() {
            if self.remaining == 0 {
                return;
            }
            if *b == self.header[self.matched] {
                self.matched += 1;
            } else {
                self.matched = usize::from(*b == self.header[0]);
            }
            if self.matched == self.header.len() {
                // The last header byte flipped: the frame's CRC fails everywhere.
                *b ^= 0x01;
                self.matched = 0;
                self.remaining -= 1;
                self.corrupted += 1;
            }
        }
    }
}

impl LineTap {
    pub fn new(device: &str, line: &LineSettings) -> LineTap {
        let to_emulator = line::open(device, line).expect("open the emulator's pty");
        let from_emulator = to_emulator.try_clone_native().expect("clone");
        let pair = line::pty_pair(line).expect("tap pty");
        let path = pair.slave_path.clone();
        let from_proxy = pair.master.try_clone_native().expect("clone");
        let corrupter = Arc::new(Mutex::new(Corrupter::default()));
        let copiers = Copiers::start(
            vec![(from_proxy, to_emulator), (from_emulator, pair.master)],
            Arc::new(pair.slave),
            Some(corrupter.clone()),
        );
        LineTap {
            path,
            corrupter,
            _copiers: copiers,
        }
    }

    /// A tap on `emu`'s line and a proxy connected through it.
    pub fn connected(emu: &PtyEmulator, cfg: &ProxyConfig) -> (LineTap, Proxy) {
        let tap = LineTap::new(&emu.slave_path, &cfg.bus);
        let port = line::open(&tap.path, &cfg.bus).expect("open the tap's pty");
        let proxy = ActuatorProxy::connect(port, &rig(), cfg).expect("connects through the tap");
        (tap, proxy)
    }

    /// Corrupts the next `count` requests whose first bytes are `header`.
    pub fn corrupt_next(&self, header: &[u8], count: usize) {
        let mut c = self.corrupter.lock().unwrap();
        c.header = header.to_vec();
        c.remaining = count;
        c.matched = 0;
    }

    /// Holds the next `count` requests whose first bytes are `header` up for `hold` (and
    /// the line behind them).
    pub fn hold_next(&self, header: &[u8], count: usize, hold: Duration) {
        let mut c = self.corrupter.lock().unwrap();
        c.held_header = header.to_vec();
        c.held_remaining = count;
        c.hold = hold;
    }

    /// Requests corrupted so far.
    pub fn corrupted(&self) -> usize {
        self.corrupter.lock().unwrap().corrupted
    }
}

/// Threads copying bytes from each `from` to its `to` until dropped; the first direction
/// goes through `filter`, if any.
struct Copiers {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Copiers {
    fn start<K: Send + Sync + 'static>(
        pairs: Vec<(serialport::TTYPort, serialport::TTYPort)>,
        keep: Arc<K>,
        filter: Option<Arc<Mutex<Corrupter>>>,
    ) -> Copiers {
        let stop = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::new();
        for (k, (mut from, mut to)) in pairs.into_iter().enumerate() {
            let stop = stop.clone();
            let keep = keep.clone();
            let filter = if k == 0 { filter.clone() } else { None };
            threads.push(std::thread::spawn(move || {
                let _keep = keep;
                let mut buf = [0u8; 512];
                let _ = serialport::SerialPort::set_timeout(&mut from, Duration::from_millis(20));
                while !stop.load(Ordering::SeqCst) {
                    if let Ok(n) = from.read(&mut buf) {
                        if let Some(f) = &filter {
                            let hold = f.lock().unwrap().hold_for(&buf[..n]);
                            if !hold.is_zero() {
                                std::thread::sleep(hold);
                            }
                            f.lock().unwrap().filter(&mut buf[..n]);
                        }
                        if n > 0 && to.write_all(&buf[..n]).is_err() {
                            break;
                        }
                    }
                }
            }));
        }
        Copiers { stop, threads }
    }
}

impl Drop for Copiers {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}
