//! The rig emulator: the control processors on one serial line, with honest line timing,
//! injectable faults and the free-floating structure's true motion.
//!
//! Timing model. A real line delivers a frame's last byte `n x char time` after its first;
//! a pseudo-terminal delivers it at once. The emulator therefore takes a request as ended at
//! `max(last byte seen, first byte seen + n x char time)`, needs the 3.5-character silence
//! after that to recognise the end (as a Modbus slave must), waits its turnaround, and
//! writes the reply when its last byte would have left a real UART (`+ reply bytes x char
//! time`). A master that is honest in the same way (the actuator proxy's bus master) then sees on a
//! pty the same cycle time as on a real line.
//!
//! Two clocks. The line runs on the wall clock (the bytes keep their honest timing). The
//! motors, the drives' watchdogs, the processors' reboots, the scheduled fault events and
//! the structure run on the *emulated* clock, which goes [`Emulator::set_time_scale`] times
//! faster than the wall clock: at time scale X a motor moves X times further per wall
//! second, as a run sped up by X needs (its control period is the rig's divided by X).
//! Every time in [`Truth`], [`ReleaseEvent`], [`StatusServe`] and the fault log is emulated
//! time.
//!
//! Ground truth samples. With [`Emulator::set_truth_period`] the structure is also sampled
//! at every broadcast RELEASE, the instant a control step's motion starts (the structure is
//! advanced to it), and once per period of emulated time while no release comes; each
//! sample is handed to [`EmulatorHooks::truth`] by [`Emulator::run_with`], e.g. to publish
//! it. A sample at the release comes before the step's read-back, so whoever pairs the
//! truth with the actuator state of the step sees the truth at the step's start.

use crate::config::EmulatorConfig;
use crate::faults::{FaultCommand, FaultEvent, LineFaults};
use crate::motor::{Axis, AxisParams};
use crate::slave::{ControlProcessor, Handled};
use bus_protocol::line::{LineSettings, LineTiming};
use bus_protocol::registers::{input, AlarmCode, AXES_PER_UNIT, BROADCAST_UNIT};
use bus_protocol::rtu::{self, FrameVec};
use controller::model::plant::Plant;
use controller::rig::Rig;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serialport::SerialPort;
use std::io::ErrorKind;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Why the emulator stopped.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum EmulatorError {
    #[error("serial line I/O error: {0}")]
    Io(String),
    #[error(transparent)]
    Line(#[from] bus_protocol::error::LineError),
    #[error("cannot build the structure's model: {0}")]
    Structure(String),
}

/// One sample of the structure's truth, taken once per truth period of emulated time.
#[derive(Clone, Copy, Debug)]
pub struct TruthSample<'a> {
    /// Samples taken before this one (0 for the first).
    pub step: u64,
    /// Emulated time of the sample, seconds since the line loop started.
    pub t_s: f64,
    /// Inertial node positions (plane p, node j at 3p + j) at `t_s`.
    pub nodes_m: &'a [[f64; 3]],
    /// True actuator lengths at `t_s` (chain order).
    pub lengths_m: &'a [f64],
}

/// What [`Emulator::run_with`] calls from the line loop. Both must return quickly: the line
/// loop (and its reply timing) waits for them.
pub trait EmulatorHooks {
    /// A truth sample is due (see [`Emulator::set_truth_period`]).
    fn truth(&mut self, _sample: &TruthSample<'_>) {}
    /// Called once per loop iteration (at least every `emulator.tick_s`); `false` stops the
    /// loop as [`EmulatorHandle::stop`] does.
    fn keep_running(&mut self) -> bool {
        true
    }
}

/// No hooks.
pub struct NoHooks;

impl EmulatorHooks for NoHooks {}

/// The ground truth the emulator keeps.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Truth {
    /// Emulated time, seconds since start.
    pub t_s: f64,
    /// True actuator lengths (chain order).
    pub lengths_m: Vec<f64>,
    /// What each encoder reads.
    pub encoders: Vec<i32>,
    /// Each axis's MOTION_STATE register (`registers::MotionState` codes).
    pub motion_states: Vec<u16>,
    /// Each axis's STOP_CAUSE register (`registers::StopCause` codes).
    pub stop_causes: Vec<u16>,
    /// Inertial node positions of the free-floating structure (plane p, node j at 3p + j),
    /// at `structure_t_s`; empty when the structure is off.
    pub nodes_m: Vec<[f64; 3]>,
    /// Time of the last structure update.
    pub structure_t_s: f64,
    /// Why the structure stopped updating, if it did.
    pub structure_error: Option<String>,
}

/// A RELEASE seen by the processors.
#[derive(Clone, Debug, PartialEq)]
pub struct ReleaseEvent {
    pub t_s: f64,
    pub seq: u16,
    /// Actuators whose MOVE started on it.
    pub started: Vec<usize>,
    /// True when it came by broadcast.
    pub broadcast: bool,
}

/// A status read the emulator answered, with the truth at that instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StatusServe {
    pub t_s: f64,
    pub unit: u8,
    pub encoders: [i32; AXES_PER_UNIT],
    pub true_lengths_m: [f64; AXES_PER_UNIT],
}

/// Everything the emulator counted.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EmulatorLog {
    /// Valid frames (CRC and shape) received.
    pub frames_ok: u64,
    /// Chunks of line data that held no valid frame, or noise before a frame.
    pub frames_bad: u64,
    /// Requests hit by injected line noise.
    pub requests_noised: u64,
    /// Noised requests that still passed the CRC (must stay 0: never act on a corrupt frame).
    pub noised_accepted: u64,
    /// Replies written.
    pub replies: u64,
    /// Replies written with an injected corruption.
    pub replies_corrupted: u64,
    /// Replies withheld (drop fault).
    pub replies_dropped: u64,
    /// Replies sent late.
    pub replies_late: u64,
    /// Frames to a silent, rebooting or absent processor.
    pub unanswered: u64,
    /// Broadcast frames executed.
    pub broadcasts: u64,
    /// Axes stopped by the drive watchdog.
    pub watchdog_stops: u64,
    /// Injected garbage bytes.
    pub garbage_bytes: u64,
    pub releases: Vec<ReleaseEvent>,
    pub status_reads: Vec<StatusServe>,
    /// Fault commands applied, with their time.
    pub faults_applied: Vec<(f64, String)>,
}

const MAX_STATUS_LOG: usize = 200_000;
const MAX_RELEASE_LOG: usize = 100_000;

struct Shared {
    truth: Mutex<Truth>,
    log: Mutex<EmulatorLog>,
    control: Mutex<Vec<FaultCommand>>,
    stop: AtomicBool,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// A handle on a running emulator: truth, log, fault injection, stop.
#[derive(Clone)]
pub struct EmulatorHandle {
    shared: Arc<Shared>,
}

impl EmulatorHandle {
    /// A copy of the current truth.
    pub fn truth(&self) -> Truth {
        lock(&self.shared.truth).clone()
    }

    /// A copy of the log.
    pub fn log(&self) -> EmulatorLog {
        lock(&self.shared.log).clone()
    }

    /// Runs `f` on the log without copying it.
    pub fn with_log<R>(&self, f: impl FnOnce(&EmulatorLog) -> R) -> R {
        f(&lock(&self.shared.log))
    }

    /// Queues a fault command; the line loop applies it within one tick.
    pub fn inject(&self, c: FaultCommand) {
        lock(&self.shared.control).push(c);
    }

    /// Asks the line loop to stop.
    pub fn stop(&self) {
        self.shared.stop.store(true, Ordering::SeqCst);
    }

    /// True once a stop was asked for.
    pub fn stopping(&self) -> bool {
        self.shared.stop.load(Ordering::SeqCst)
    }
}

/// An emulator running in its own thread on a pseudo-terminal pair (tests, benches).
pub struct PtyEmulator {
    pub handle: EmulatorHandle,
    /// The device a bus master opens.
    pub slave_path: String,
    thread: Option<JoinHandle<Result<(), EmulatorError>>>,
}

impl PtyEmulator {
    /// Creates a pty pair and runs the emulator on its master side.
    pub fn spawn(rig: &Rig, cfg: &EmulatorConfig) -> Result<PtyEmulator, EmulatorError> {
        let pair = bus_protocol::line::pty_pair(&cfg.bus)?;
        let mut emu = Emulator::new(rig, cfg)?;
        let handle = emu.handle();
        let slave_path = pair.slave_path.clone();
        let thread = std::thread::Builder::new()
            .name("rig-emulator".into())
            .spawn(move || {
                let mut master = pair.master;
                let _keep_open = pair.slave;
                emu.run(&mut master)
            })
            .map_err(|e| EmulatorError::Io(e.to_string()))?;
        Ok(PtyEmulator {
            handle,
            slave_path,
            thread: Some(thread),
        })
    }

    /// Stops the emulator and returns how its loop ended.
    pub fn shutdown(mut self) -> Result<(), EmulatorError> {
        self.handle.stop();
        match self.thread.take() {
            Some(t) => t
                .join()
                .unwrap_or_else(|_| Err(EmulatorError::Io("emulator thread panicked".into()))),
            None => Ok(()),
        }
    }
}

impl Drop for PtyEmulator {
    fn drop(&mut self) {
        self.handle.stop();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The emulated rig on one line.
pub struct Emulator {
    timing: LineTiming,
    line: LineSettings,
    turnaround_s: f64,
    tick_s: f64,
    procs: Vec<ControlProcessor>,
    axes: usize,
    faults: LineFaults,
    silent: Vec<bool>,
    down_until: Vec<Option<f64>>,
    events: Vec<FaultEvent>,
    rng: StdRng,
    t0: Instant,
    /// Emulated seconds per wall second.
    time_scale: f64,
    /// Wall time of the last motor advance.
    last_advance_s: f64,
    structure: Option<Plant>,
    structure_period_s: f64,
    structure_last_s: f64,
    lengths_scratch: Vec<f64>,
    /// Truth sampling: period (emulated s), next sample time, samples taken, the sample.
    truth_period_s: Option<f64>,
    next_truth_s: f64,
    truth_step: u64,
    truth_ready: bool,
    truth_t_s: f64,
    truth_nodes: Vec<[f64; 3]>,
    truth_lengths: Vec<f64>,
    shared: Arc<Shared>,
}

impl Emulator {
    /// An emulator of `rig` configured by `cfg` (already validated).
    pub fn new(rig: &Rig, cfg: &EmulatorConfig) -> Result<Emulator, EmulatorError> {
        let n_axes = rig.actuator_count();
        let units = bus_protocol::registers::units_for(n_axes);
        let e = &cfg.emulator;
        let lag = e.servo_time_constant_s.unwrap_or(rig.drive.servo_lag_s);
        let params = AxisParams::from_rig(rig, lag, e.lower_end_stop_margin_m);
        let initial: Vec<f64> = (0..n_axes).map(|i| cfg.initial_length(i)).collect();
        let watchdog_ms = (rig.drive.watchdog_s * 1000.0).round().clamp(0.0, 65_535.0) as u16;
        let mut procs = Vec::with_capacity(units);
        for u in 0..units {
            let mk = |k: usize| {
                let i = u * AXES_PER_UNIT + k;
                // A processor's second axis may have no actuator (odd counts): park it.
                Axis::new(
                    params,
                    initial.get(i).copied().unwrap_or(rig.actuator.min_length_m),
                )
            };
            procs.push(ControlProcessor::new(
                bus_protocol::registers::unit_id(u),
                watchdog_ms,
                [mk(0), mk(1)],
            ));
        }
        let mut lengths = vec![0.0; n_axes];
        for (i, l) in lengths.iter_mut().enumerate() {
            let (u, a) = bus_protocol::registers::actuator_location(i);
            *l = procs[u].axes()[a].true_length_m();
        }
        let structure = if e.structure {
            Some(
                Plant::new(&rig.model(), &lengths)
                    .map_err(|err| EmulatorError::Structure(err.to_string()))?,
            )
        } else {
            None
        };
        let mut truth = Truth {
            lengths_m: lengths.clone(),
            ..Default::default()
        };
        if let Some(p) = &structure {
            truth.nodes_m = p.nodes().iter().map(|v| [v.x, v.y, v.z]).collect();
        }
        let mut silent = vec![false; units];
        for u in &cfg.faults.silent_units {
            if let Some(s) = silent.get_mut(usize::from(*u).wrapping_sub(1)) {
                *s = true;
            }
        }
        for a in &cfg.faults.stuck_axes {
            let (u, k) = bus_protocol::registers::actuator_location(*a);
            if let Some(p) = procs.get_mut(u) {
                p.axes_mut()[k].set_stuck(true);
            }
        }
        let mut events = cfg.faults.events.clone();
        events.sort_by(|a, b| b.at_s.total_cmp(&a.at_s));
        let shared = Arc::new(Shared {
            truth: Mutex::new(truth),
            log: Mutex::new(EmulatorLog::default()),
            control: Mutex::new(Vec::new()),
            stop: AtomicBool::new(false),
        });
        let mut emu = Emulator {
            timing: cfg.bus.timing(),
            line: cfg.bus,
            turnaround_s: e.turnaround_s,
            tick_s: e.tick_s,
            procs,
            axes: n_axes,
            faults: LineFaults::from_config(&cfg.faults),
            silent,
            down_until: vec![None; units],
            events,
            rng: StdRng::seed_from_u64(cfg.faults.seed),
            t0: Instant::now(),
            time_scale: 1.0,
            last_advance_s: 0.0,
            structure,
            structure_period_s: e.structure_update_s,
            structure_last_s: 0.0,
            truth_period_s: None,
            next_truth_s: 0.0,
            truth_step: 0,
            truth_ready: false,
            truth_t_s: 0.0,
            truth_nodes: Vec::new(),
            truth_lengths: lengths.clone(),
            lengths_scratch: lengths,
            shared,
        };
        emu.publish_truth(0.0);
        Ok(emu)
    }

    /// A handle for truth, log, faults and stop.
    pub fn handle(&self) -> EmulatorHandle {
        EmulatorHandle {
            shared: self.shared.clone(),
        }
    }

    /// Makes the emulated clock (motors, drive watchdogs, reboots, scheduled fault events,
    /// structure) run `time_scale` times faster than the wall clock; the line keeps wall
    /// timing. Set it before [`Self::run`].
    pub fn set_time_scale(&mut self, time_scale: f64) {
        if time_scale.is_finite() && time_scale > 0.0 {
            self.time_scale = time_scale;
        }
    }

    /// Samples the structure's truth at every broadcast release and, while none comes, once
    /// per `period_s` of emulated time (the first sample at time 0), for
    /// [`EmulatorHooks::truth`]. Needs the structure (`emulator.structure`).
    pub fn set_truth_period(&mut self, period_s: f64) {
        if period_s.is_finite() && period_s > 0.0 {
            self.truth_period_s = Some(period_s);
            self.next_truth_s = 0.0;
            if let Some(p) = &self.structure {
                self.truth_nodes = p.nodes().iter().map(|v| [v.x, v.y, v.z]).collect();
            }
        }
    }

    /// Wall seconds since the line loop started.
    fn now_s(&self) -> f64 {
        self.t0.elapsed().as_secs_f64()
    }

    /// Emulated time of wall time `wall_s`.
    fn emulated(&self, wall_s: f64) -> f64 {
        wall_s * self.time_scale
    }

    fn sleep_until(&self, t_s: f64) {
        let d = t_s - self.now_s();
        if d > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(d));
        }
    }

    /// Runs the line until [`EmulatorHandle::stop`]. The port must already be open and
    /// configured ([`bus_protocol::line::open`] for a real port; a pty needs nothing).
    pub fn run(&mut self, port: &mut dyn SerialPort) -> Result<(), EmulatorError> {
        self.run_with(port, &mut NoHooks)
    }

    /// [`Self::run`] with hooks: truth samples, and a way to stop from the loop itself.
    pub fn run_with(
        &mut self,
        port: &mut dyn SerialPort,
        hooks: &mut dyn EmulatorHooks,
    ) -> Result<(), EmulatorError> {
        self.t0 = Instant::now();
        self.last_advance_s = 0.0;
        self.structure_last_s = 0.0;
        let mut rx = [0u8; 2 * rtu::MAX_FRAME];
        let mut rx_len = 0usize;
        let mut first_rx = 0.0;
        let mut last_rx = 0.0;
        tracing::info!(
            units = self.procs.len(),
            axes = self.axes,
            baud = self.line.baud,
            "rig emulator running"
        );
        while !self.shared.stop.load(Ordering::SeqCst) {
            if self.truth_ready {
                self.truth_ready = false;
                hooks.truth(&TruthSample {
                    step: self.truth_step - 1,
                    t_s: self.truth_t_s,
                    nodes_m: &self.truth_nodes,
                    lengths_m: &self.truth_lengths,
                });
            }
            if !hooks.keep_running() {
                self.shared.stop.store(true, Ordering::SeqCst);
                break;
            }
            let now = self.now_s();
            self.apply_control(now, port)?;
            let frame_end = if rx_len > 0 {
                let modelled = f64::max(last_rx, first_rx + self.timing.wire_s(rx_len));
                Some(modelled)
            } else {
                None
            };
            if let Some(end) = frame_end {
                if now >= end + self.timing.t35_s {
                    let mut chunk = [0u8; 2 * rtu::MAX_FRAME];
                    chunk[..rx_len].copy_from_slice(&rx[..rx_len]);
                    let n = rx_len;
                    rx_len = 0;
                    self.process_chunk(&mut chunk[..n], end, port)?;
                    continue;
                }
            }
            let wait = match frame_end {
                Some(end) => (end + self.timing.t35_s - now).clamp(20e-6, self.tick_s),
                None => self.tick_s,
            };
            port.set_timeout(Duration::from_secs_f64(wait))
                .map_err(|e| EmulatorError::Io(e.to_string()))?;
            match port.read(&mut rx[rx_len..]) {
                Ok(0) => {}
                Ok(n) => {
                    let t = self.now_s();
                    if rx_len == 0 {
                        first_rx = t;
                    }
                    rx_len += n;
                    last_rx = t;
                    if rx_len == rx.len() {
                        // No silence for two frames' worth of bytes: noise. Drop it.
                        rx_len = 0;
                        self.count_bad();
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                    ) => {}
                Err(e) => return Err(EmulatorError::Io(e.to_string())),
            }
            let t = self.now_s();
            self.advance_to(t);
        }
        Ok(())
    }

    fn count_bad(&mut self) {
        for p in &mut self.procs {
            p.count_rx_error();
        }
        lock(&self.shared.log).frames_bad += 1;
    }

    fn process_chunk(
        &mut self,
        chunk: &mut [u8],
        end_s: f64,
        port: &mut dyn SerialPort,
    ) -> Result<(), EmulatorError> {
        // Byte hit by injected noise, if any.
        let mut noised: Option<usize> = None;
        if self.faults.request_noise_rate > 0.0
            && self.rng.random::<f64>() < self.faults.request_noise_rate
        {
            let bit = self.rng.random_range(0..chunk.len() * 8);
            chunk[bit / 8] ^= 1 << (bit % 8);
            noised = Some(bit / 8);
            lock(&self.shared.log).requests_noised += 1;
        }
        let mut offset = 0usize;
        while offset < chunk.len() {
            match rtu::find_request(&chunk[offset..]) {
                None => {
                    self.count_bad();
                    break;
                }
                Some((start, len)) => {
                    if start > 0 {
                        self.count_bad();
                    }
                    let begin = offset + start;
                    let end = begin + len;
                    if noised.is_some_and(|b| (begin..end).contains(&b)) {
                        // A frame with a flipped bit passed the CRC: must never happen.
                        lock(&self.shared.log).noised_accepted += 1;
                    }
                    let mut frame = FrameVec::new();
                    // len <= MAX_FRAME by construction of find_request.
                    let _ = frame.extend_from_slice(&chunk[begin..end]);
                    offset = end;
                    self.dispatch(&frame, end_s, port)?;
                }
            }
        }
        Ok(())
    }

    fn dispatch(
        &mut self,
        frame: &[u8],
        end_s: f64,
        port: &mut dyn SerialPort,
    ) -> Result<(), EmulatorError> {
        let wall = self.now_s();
        self.advance_to(wall);
        let now = self.emulated(wall);
        lock(&self.shared.log).frames_ok += 1;
        let unit = frame[0];
        let mut resp = FrameVec::new();
        if unit == BROADCAST_UNIT {
            let mut started = Vec::new();
            let mut release = None;
            for (u, p) in self.procs.iter_mut().enumerate() {
                if self.silent[u] || self.down_until[u].is_some() {
                    continue;
                }
                if p.handle(frame, now, &mut resp) == Handled::Broadcast {
                    if let Some(seq) = p.last_effects.release {
                        release = Some(seq);
                        for (k, s) in p.last_effects.started.iter().enumerate() {
                            if *s {
                                started.push(u * AXES_PER_UNIT + k);
                            }
                        }
                    }
                }
            }
            if release.is_some() {
                self.sample_truth_at_release(now);
            }
            let mut log = lock(&self.shared.log);
            log.broadcasts += 1;
            if let Some(seq) = release {
                if log.releases.len() < MAX_RELEASE_LOG {
                    log.releases.push(ReleaseEvent {
                        t_s: now,
                        seq,
                        started,
                        broadcast: true,
                    });
                }
            }
            return Ok(());
        }
        let idx = usize::from(unit).wrapping_sub(1);
        let reachable =
            idx < self.procs.len() && !self.silent[idx] && self.down_until[idx].is_none();
        if !reachable {
            lock(&self.shared.log).unanswered += 1;
            return Ok(());
        }
        let handled = self.procs[idx].handle(frame, now, &mut resp);
        let effects = self.procs[idx].last_effects;
        if let Some(seq) = effects.release {
            let started = effects
                .started
                .iter()
                .enumerate()
                .filter(|(_, s)| **s)
                .map(|(k, _)| idx * AXES_PER_UNIT + k)
                .collect();
            let mut log = lock(&self.shared.log);
            if log.releases.len() < MAX_RELEASE_LOG {
                log.releases.push(ReleaseEvent {
                    t_s: now,
                    seq,
                    started,
                    broadcast: false,
                });
            }
        }
        if handled != Handled::Reply {
            return Ok(());
        }
        // A status read: keep the truth it reported against.
        if frame[1] == 0x04 && u16::from_be_bytes([frame[2], frame[3]]) == input::STATUS_BASE {
            let axes = self.procs[idx].axes();
            let serve = StatusServe {
                t_s: now,
                unit,
                encoders: [axes[0].encoder(), axes[1].encoder()],
                true_lengths_m: [axes[0].true_length_m(), axes[1].true_length_m()],
            };
            let mut log = lock(&self.shared.log);
            if log.status_reads.len() < MAX_STATUS_LOG {
                log.status_reads.push(serve);
            }
        }
        if self.faults.drop_reply_rate > 0.0
            && self.rng.random::<f64>() < self.faults.drop_reply_rate
        {
            lock(&self.shared.log).replies_dropped += 1;
            return Ok(());
        }
        let mut delay = 0.0;
        if self.faults.late_reply_rate > 0.0
            && self.rng.random::<f64>() < self.faults.late_reply_rate
        {
            delay = self.faults.late_reply_delay_s;
            lock(&self.shared.log).replies_late += 1;
        }
        if self.faults.crc_error_rate > 0.0 && self.rng.random::<f64>() < self.faults.crc_error_rate
        {
            let i = self.rng.random_range(0..resp.len());
            let flip = self.rng.random_range(1..=255u8);
            resp[i] ^= flip;
            lock(&self.shared.log).replies_corrupted += 1;
        }
        let start = f64::max(end_s + self.timing.t35_s, wall) + self.turnaround_s + delay;
        let reply_end = start + self.timing.wire_s(resp.len());
        if delay > 0.0 {
            // Keep the axes and the watchdog running while the reply is held back.
            while self.now_s() < reply_end - self.tick_s {
                std::thread::sleep(Duration::from_secs_f64(self.tick_s));
                let t = self.now_s();
                self.advance_to(t);
            }
        }
        self.sleep_until(reply_end);
        port.write_all(&resp)
            .map_err(|e| EmulatorError::Io(e.to_string()))?;
        lock(&self.shared.log).replies += 1;
        Ok(())
    }

    fn apply_control(&mut self, wall: f64, port: &mut dyn SerialPort) -> Result<(), EmulatorError> {
        let now = self.emulated(wall);
        let mut cmds: Vec<FaultCommand> = std::mem::take(&mut *lock(&self.shared.control));
        while let Some(e) = self.events.last() {
            if e.at_s > now {
                break;
            }
            let e = self.events.pop().expect("checked non-empty");
            match e.command.parse::<FaultCommand>() {
                Ok(c) => cmds.push(c),
                Err(err) => tracing::error!("fault event at {} s: {err}", e.at_s),
            }
        }
        for (u, d) in self.down_until.iter_mut().enumerate() {
            if let Some(t) = *d {
                if now >= t {
                    *d = None;
                    tracing::info!(unit = u + 1, "processor back up after reboot");
                }
            }
        }
        for c in cmds {
            self.apply(c, now, port)?;
        }
        Ok(())
    }

    fn apply(
        &mut self,
        c: FaultCommand,
        now: f64,
        port: &mut dyn SerialPort,
    ) -> Result<(), EmulatorError> {
        if let Err(e) = c.check_targets(self.procs.len(), self.axes) {
            tracing::error!("fault command {c:?} refused: {e}");
            return Ok(());
        }
        tracing::warn!("fault injected at {now:.3} s: {c:?}");
        lock(&self.shared.log)
            .faults_applied
            .push((now, format!("{c:?}")));
        let axis = |a: usize| bus_protocol::registers::actuator_location(a);
        match c {
            FaultCommand::CrcRate(r) => self.faults.crc_error_rate = r,
            FaultCommand::NoiseRate(r) => self.faults.request_noise_rate = r,
            FaultCommand::DropRate(r) => self.faults.drop_reply_rate = r,
            FaultCommand::Late { rate, delay_s } => {
                self.faults.late_reply_rate = rate;
                self.faults.late_reply_delay_s = delay_s;
            }
            FaultCommand::Silent { unit, on } => self.silent[usize::from(unit) - 1] = on,
            FaultCommand::Stuck { axis: a, on } => {
                let (u, k) = axis(a);
                self.procs[u].axes_mut()[k].set_stuck(on);
            }
            FaultCommand::Alarm { axis: a } => {
                let (u, k) = axis(a);
                self.procs[u].axes_mut()[k].raise_alarm(AlarmCode::DriveFault);
            }
            FaultCommand::Glitch { axis: a, pulses } => {
                let (u, k) = axis(a);
                self.procs[u].axes_mut()[k].glitch(pulses);
            }
            FaultCommand::Reboot { unit, down_s } => {
                let u = usize::from(unit) - 1;
                self.procs[u].reboot();
                self.down_until[u] = Some(now + down_s);
            }
            FaultCommand::Garbage { bytes } => {
                let mut buf = [0u8; 1024];
                self.rng.fill(&mut buf[..bytes]);
                port.write_all(&buf[..bytes])
                    .map_err(|e| EmulatorError::Io(e.to_string()))?;
                lock(&self.shared.log).garbage_bytes += bytes as u64;
            }
            FaultCommand::Clear => {
                self.faults = LineFaults {
                    late_reply_delay_s: self.faults.late_reply_delay_s,
                    ..Default::default()
                };
                self.silent.iter_mut().for_each(|s| *s = false);
                for p in &mut self.procs {
                    for a in p.axes_mut() {
                        a.set_stuck(false);
                    }
                }
            }
            FaultCommand::Status => {}
            FaultCommand::Quit => self.shared.stop.store(true, Ordering::SeqCst),
        }
        Ok(())
    }

    /// Advances the motors and the structure to wall time `wall` (emulated time
    /// `wall x time_scale`).
    fn advance_to(&mut self, wall: f64) {
        let dt = (wall - self.last_advance_s) * self.time_scale;
        if dt <= 0.0 {
            return;
        }
        self.last_advance_s = wall;
        let now = self.emulated(wall);
        let mut stops = 0;
        for p in &mut self.procs {
            let before: usize = p
                .axes()
                .iter()
                .filter(|a| a.status().flags & bus_protocol::registers::axis_flags::WATCHDOG != 0)
                .count();
            p.advance(now, dt);
            let after: usize = p
                .axes()
                .iter()
                .filter(|a| a.status().flags & bus_protocol::registers::axis_flags::WATCHDOG != 0)
                .count();
            stops += after.saturating_sub(before);
        }
        if stops > 0 {
            lock(&self.shared.log).watchdog_stops += stops as u64;
        }
        self.publish_truth(now);
    }

    /// A truth sample now, at a step's start; the periodic samples resume 1.5 periods
    /// later if no other release comes (so they never fall between a release and its
    /// read-back).
    fn sample_truth_at_release(&mut self, now: f64) {
        let Some(period) = self.truth_period_s else {
            return;
        };
        self.next_truth_s = now;
        self.publish_truth(now);
        if self.next_truth_s > now {
            self.next_truth_s = now + 1.5 * period;
        }
    }

    fn publish_truth(&mut self, now: f64) {
        for i in 0..self.axes {
            let (u, a) = bus_protocol::registers::actuator_location(i);
            self.lengths_scratch[i] = self.procs[u].axes()[a].true_length_m();
        }
        let mut structure_update = None;
        let truth_due = self.truth_period_s.is_some() && now >= self.next_truth_s;
        if let Some(plant) = &mut self.structure {
            let dt = now - self.structure_last_s;
            if dt >= self.structure_period_s || (truth_due && dt > 0.0) {
                self.structure_last_s = now;
                let r = plant.advance_to(dt, &self.lengths_scratch);
                structure_update = Some(r.map(|_| {
                    plant
                        .nodes()
                        .iter()
                        .map(|v| [v.x, v.y, v.z])
                        .collect::<Vec<_>>()
                }));
            }
        }
        let mut t = lock(&self.shared.truth);
        t.t_s = now;
        t.lengths_m.clear();
        t.lengths_m.extend_from_slice(&self.lengths_scratch);
        t.encoders.clear();
        t.motion_states.clear();
        t.stop_causes.clear();
        for i in 0..self.axes {
            let (u, a) = bus_protocol::registers::actuator_location(i);
            let axis = &self.procs[u].axes()[a];
            t.encoders.push(axis.encoder());
            let st = axis.status();
            t.motion_states.push(st.motion_state);
            t.stop_causes.push(st.stop_cause);
        }
        if let (true, Some(period), Some(plant)) = (truth_due, self.truth_period_s, &self.structure)
        {
            if !matches!(structure_update, Some(Err(_))) {
                for (o, v) in self.truth_nodes.iter_mut().zip(plant.nodes()) {
                    *o = [v.x, v.y, v.z];
                }
                self.truth_lengths.copy_from_slice(&self.lengths_scratch);
                self.truth_t_s = now;
                self.truth_step += 1;
                self.truth_ready = true;
                // The next sample on the fixed grid of periods (late samples do not drift).
                self.next_truth_s = ((now / period).floor() + 1.0) * period;
            }
        }
        match structure_update {
            Some(Ok(nodes)) => {
                t.nodes_m = nodes;
                t.structure_t_s = now;
            }
            Some(Err(e)) => {
                tracing::error!("structure stopped updating: {e}");
                t.structure_error = Some(e.to_string());
                drop(t);
                self.structure = None;
            }
            None => {}
        }
    }
}
