//! The actuator proxy: actuator lengths and rates in, motion commands on the bus, encoder
//! counts and statuses back as actuator lengths, every fault detected and reported, a hold
//! (decelerate to a stop) when something is wrong.
//!
//! One step ([`ActuatorProxy::step_lengths`] / [`ActuatorProxy::step_rates`]):
//! 1. check the request (length count, finite, soft range, rated speed): nothing reaches the
//!    bus otherwise;
//! 2. one broadcast frame, the step table (map 1.1), loads a MOVE (target, speed, ramps,
//!    the step's sequence number) on every axis and releases them all at the same instant;
//! 3. read back every processor's status, one frame each, and turn encoder counts into
//!    lengths; a processor that missed the broadcast (its RELEASE_SEQ is not the step's) is
//!    given its command and release on its own, acknowledged, one transaction late, and
//!    read again;
//! 4. check every axis: alarm, overflow, limit, drive watchdog, rejected or unapplied
//!    command (its APPLIED_SEQ), implausible encoder jump, stall; and every processor:
//!    reachable, not rebooted;
//! 5. on any fatal fault: hold (DECEL_STOP to every axis still reachable) until [`ActuatorProxy::reset`].
//!
//! A held step ([`ActuatorProxy::hold_step`]) and an emergency stop work the same way: one
//! broadcast stop, then the read-back checks that every axis applied it and repeats it to a
//! processor that did not.
//!
//! A step does not allocate (checked by a test with a counting allocator).

use crate::config::{CheckSettings, ProxyConfig};
use crate::error::{BusError, StartError, StepError};
use crate::master::BusMaster;
pub use crate::report::{AxisReport, Fault, ProcessorInfo, StepReport};
use bus_protocol::registers::{
    self, axis_flags, proc_flags, AxisCommandBlock, AxisStatusRegs, Command, ExecResult, Identity,
    UnitStatusRegs, AXES_PER_UNIT, BROADCAST_UNIT, MAP_VERSION_MAJOR, MAP_VERSION_MINOR,
    PROCESSOR_ID, SPEED_SCALE,
};
use controller::rig::{Rig, SpeedRule};
use serialport::SerialPort;
use std::os::fd::AsRawFd;
use std::time::Instant;

/// Largest number of axes (3 per bay, 16 bays).
pub const MAX_AXES: usize = controller::MAX_JOINTS;
/// Largest number of control processors.
pub const MAX_UNITS: usize = MAX_AXES / AXES_PER_UNIT;
/// Most faults one step reports.
pub const MAX_FAULTS: usize = 64;

/// What the read-back must find applied on every processor after a broadcast, and so what
/// a processor that missed the broadcast is sent again.
#[derive(Clone, Copy, Debug)]
enum Expect {
    /// Nothing was commanded (read back only).
    Nothing,
    /// The step table with this SEQ went out: every processor must have released it.
    Released(u16),
    /// This stop command with this SEQ went out by broadcast: every axis must have applied it.
    Stopped { command: Command, seq: u16 },
}

/// The actuator proxy.
pub struct ActuatorProxy<P: SerialPort + AsRawFd> {
    master: BusMaster<P>,
    n_axes: usize,
    n_units: usize,
    metres_per_pulse: f64,
    zero_length_m: f64,
    soft_min_m: f64,
    soft_max_m: f64,
    max_speed_pps: f64,
    ramp_pps2: u16,
    period_s: f64,
    /// How fast a step's MOVE runs for its travel (it makes up the ramps of a speed-up).
    speed_rule: SpeedRule,
    /// Each axis's last released MOVE speed, pulses/s; 0 once a stop left it standing.
    move_speed_pps: [f64; MAX_AXES],
    watchdog_ms: u16,
    checks: CheckSettings,
    seq: u16,
    processors: [Option<ProcessorInfo>; MAX_UNITS],
    boot_counts: [u16; MAX_UNITS],
    target_pulses: [i32; MAX_AXES],
    /// The command blocks of the last step table, per processor (to repeat to one that
    /// missed the broadcast).
    step_blocks: [[AxisCommandBlock; AXES_PER_UNIT]; MAX_UNITS],
    /// Commanded lengths, unrounded: rates integrate here so that rates below one pulse per
    /// step are not lost to rounding.
    cmd_length_m: [f64; MAX_AXES],
    last_pos: [i32; MAX_AXES],
    last_read_s: [f64; MAX_AXES],
    stall: [u32; MAX_AXES],
    holding: bool,
    report: StepReport,
    t0: Instant,
    /// Emulated seconds per wall second (1 on a real rig): the drives' clock, used where
    /// the proxy reasons about motion over time (encoder plausibility).
    time_scale: f64,
    /// Drive time of the last release.
    released_at_s: Option<f64>,
}

impl<P: SerialPort + AsRawFd> ActuatorProxy<P> {
    /// Identifies every processor the rig needs (unit ids 1..=N), checks its identity and
    /// map version, writes its watchdog and reads every axis's position. Refuses to run when
    /// one is missing or incompatible.
    pub fn connect(port: P, rig: &Rig, cfg: &ProxyConfig) -> Result<Self, StartError> {
        let n_axes = rig.actuator_count();
        if n_axes == 0 || n_axes > MAX_AXES {
            return Err(StartError::AxisCount {
                max: MAX_AXES,
                got: n_axes,
            });
        }
        let n_units = registers::units_for(n_axes);
        let mpp = rig.metres_per_pulse();
        let watchdog_s = cfg.master.watchdog_s.unwrap_or(rig.drive.watchdog_s);
        let master = BusMaster::new(port, cfg.bus.timing(), cfg.master);
        let mut p = Self {
            master,
            n_axes,
            n_units,
            metres_per_pulse: mpp,
            zero_length_m: rig.actuator.min_length_m,
            soft_min_m: rig.actuator.soft_min_length_m,
            soft_max_m: rig.actuator.soft_max_length_m,
            max_speed_pps: rig.rated_actuator_speed_m_per_s() / mpp,
            ramp_pps2: (rig.drive.acceleration_m_per_s2 / mpp)
                .round()
                .clamp(1.0, 65_535.0) as u16,
            period_s: rig.control.period_s,
            speed_rule: rig.speed_rule(),
            move_speed_pps: [0.0; MAX_AXES],
            watchdog_ms: (watchdog_s * 1000.0).round().clamp(0.0, 65_535.0) as u16,
            checks: cfg.checks,
            seq: 0,
            processors: [None; MAX_UNITS],
            boot_counts: [0; MAX_UNITS],
            target_pulses: [0; MAX_AXES],
            step_blocks: [[AxisCommandBlock::default(); AXES_PER_UNIT]; MAX_UNITS],
            cmd_length_m: [0.0; MAX_AXES],
            last_pos: [0; MAX_AXES],
            last_read_s: [0.0; MAX_AXES],
            stall: [0; MAX_AXES],
            holding: false,
            report: StepReport::new(n_axes),
            t0: Instant::now(),
            time_scale: 1.0,
            released_at_s: None,
        };
        for u in 0..n_units {
            let unit = registers::unit_id(u);
            let first_axis = u * AXES_PER_UNIT;
            let missing = |cause| StartError::ProcessorMissing {
                unit,
                first_axis,
                second_axis: first_axis + 1,
                cause,
            };
            // A start on a noisy line (a burst of garbage, a run of bad replies): each
            // start-up transaction is tried again a few times beyond its own retries.
            let id = at_start(unit, || p.master.identify(unit)).map_err(missing)?;
            check_identity(unit, &id)?;
            let watchdog_ms = p.watchdog_ms;
            at_start(unit, || p.master.configure(unit, watchdog_ms)).map_err(missing)?;
            let st = at_start(unit, || p.master.read_status(unit)).map_err(missing)?;
            p.boot_counts[u] = st.boot_count;
            p.processors[u] = Some(ProcessorInfo {
                unit,
                identity: id,
                boot_count: st.boot_count,
            });
            let t = p.clock_s();
            for k in 0..AXES_PER_UNIT {
                let i = first_axis + k;
                if i < n_axes {
                    let pos = st.axes[k].position_pulses;
                    p.target_pulses[i] = pos;
                    p.cmd_length_m[i] = p.length_of(pos);
                    p.last_pos[i] = pos;
                    p.last_read_s[i] = t;
                    p.report.axes[i] = AxisReport {
                        length_m: p.length_of(pos),
                        position_pulses: pos,
                        target_pulses: pos,
                        status: st.axes[k],
                        fresh: true,
                        since_release_s: 0.0,
                        release_late_s: 0.0,
                    };
                }
            }
            tracing::info!(
                unit,
                firmware = id.firmware,
                map = format_args!("{}.{}", id.map_major(), id.map_minor()),
                boot = st.boot_count,
                "control processor identified"
            );
        }
        p.master.clear_events();
        Ok(p)
    }

    /// Runs the proxy against drives whose clock runs `time_scale` times faster than the wall
    /// clock (an emulator at a time scale; 1 on a real rig). The control period stays the
    /// rig's (in the drives' time); only the plausibility of encoder motion between two reads
    /// needs to know how much drive time passed.
    pub fn set_time_scale(&mut self, time_scale: f64) {
        if time_scale.is_finite() && time_scale > 0.0 {
            self.time_scale = time_scale;
            let now = self.clock_s();
            self.last_read_s[..self.n_axes].fill(now);
        }
    }

    /// The time scale (see [`Self::set_time_scale`]).
    pub fn time_scale(&self) -> f64 {
        self.time_scale
    }

    /// Drive-clock seconds since the proxy connected.
    fn clock_s(&self) -> f64 {
        self.t0.elapsed().as_secs_f64() * self.time_scale
    }

    /// Drive-clock seconds at which the processors acted on the last frame sent (a
    /// broadcast's start, a read's sample).
    fn acted_s(&self) -> f64 {
        let at = self.master.last_frame_acted_at();
        at.saturating_duration_since(self.t0).as_secs_f64() * self.time_scale
    }

    /// The soft length range `(min, max)` the proxy keeps every target in.
    pub fn soft_range_m(&self) -> (f64, f64) {
        (self.soft_min_m, self.soft_max_m)
    }

    /// Length of one encoder pulse.
    pub fn metres_per_pulse(&self) -> f64 {
        self.metres_per_pulse
    }

    /// The processors found by `connect`.
    pub fn processors(&self) -> impl Iterator<Item = &ProcessorInfo> {
        self.processors[..self.n_units].iter().flatten()
    }

    /// Number of axes.
    pub fn axis_count(&self) -> usize {
        self.n_axes
    }

    /// The last step's report.
    pub fn report(&self) -> &StepReport {
        &self.report
    }

    /// True while holding after a fatal fault.
    pub fn holding(&self) -> bool {
        self.holding
    }

    /// The bus master (statistics, tests).
    pub fn master(&mut self) -> &mut BusMaster<P> {
        &mut self.master
    }

    /// The control period used to convert steps into speeds.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Length of an encoder count.
    pub fn length_of(&self, pulses: i32) -> f64 {
        self.zero_length_m + f64::from(pulses) * self.metres_per_pulse
    }

    /// Encoder count of a length (nearest pulse).
    pub fn pulses_of(&self, length_m: f64) -> i32 {
        ((length_m - self.zero_length_m) / self.metres_per_pulse).round() as i32
    }

    fn check_lengths(&self, lengths_m: &[f64]) -> Result<(), StepError> {
        if lengths_m.len() != self.n_axes {
            return Err(StepError::WrongLength {
                expected: self.n_axes,
                got: lengths_m.len(),
            });
        }
        for (i, l) in lengths_m.iter().enumerate() {
            if !l.is_finite() {
                return Err(StepError::NonFinite { actuator: i });
            }
            if *l < self.soft_min_m - 1e-12 || *l > self.soft_max_m + 1e-12 {
                return Err(StepError::OutOfRange {
                    actuator: i,
                    length_m: *l,
                    min_m: self.soft_min_m,
                    max_m: self.soft_max_m,
                });
            }
        }
        Ok(())
    }

    /// Executes one step toward the given lengths (reached at the end of the period).
    pub fn step_lengths(&mut self, lengths_m: &[f64]) -> Result<&StepReport, StepError> {
        self.check_lengths(lengths_m)?;
        if self.holding {
            return Err(StepError::Holding);
        }
        let mut targets = [0i32; MAX_AXES];
        for (i, l) in lengths_m.iter().enumerate() {
            targets[i] = self.pulses_of(*l);
        }
        self.run_step(&targets)?;
        if self.report.released {
            self.cmd_length_m[..self.n_axes].copy_from_slice(lengths_m);
        }
        Ok(&self.report)
    }

    /// Executes one step of the approved actuator rates over `dt_s`: each target is the
    /// previous target plus rate x dt.
    pub fn step_rates(
        &mut self,
        rates_m_per_s: &[f64],
        dt_s: f64,
    ) -> Result<&StepReport, StepError> {
        if rates_m_per_s.len() != self.n_axes {
            return Err(StepError::WrongLength {
                expected: self.n_axes,
                got: rates_m_per_s.len(),
            });
        }
        let max = self.max_speed_pps * self.metres_per_pulse;
        let mut lengths = [0.0f64; MAX_AXES];
        for (i, r) in rates_m_per_s.iter().enumerate() {
            if !r.is_finite() || !dt_s.is_finite() || dt_s <= 0.0 {
                return Err(StepError::NonFinite { actuator: i });
            }
            if r.abs() > max * (1.0 + 1e-9) {
                return Err(StepError::TooFast {
                    actuator: i,
                    speed_m_per_s: r.abs(),
                    max_m_per_s: max,
                });
            }
            lengths[i] = self.cmd_length_m[i] + r * dt_s;
        }
        let n = self.n_axes;
        self.step_lengths(&lengths[..n])
    }

    fn next_seq(&mut self) -> u16 {
        self.seq = self.seq.wrapping_add(1);
        if self.seq == 0 {
            self.seq = 1;
        }
        self.seq
    }

    fn begin_report(&mut self, seq: u16) -> Instant {
        let start = Instant::now();
        self.master.clear_events();
        self.report.seq = seq;
        self.report.t_s = (start - self.t0).as_secs_f64() * self.time_scale;
        self.report.faults.clear();
        self.report.faults_dropped = 0;
        self.report.released = false;
        self.report.released_at = None;
        for a in self.report.axes[..self.n_axes].iter_mut() {
            a.fresh = false;
        }
        start
    }

    fn fault(&mut self, f: Fault) {
        if self.report.faults.push(f).is_err() {
            self.report.faults_dropped = self.report.faults_dropped.saturating_add(1);
        }
    }

    /// The MOVE speed for axis `i` to `target` (register value, pulses/s): the step's
    /// travel, or the axis's distance from the target when it is farther behind, in one
    /// period, as [`SpeedRule`] has it for an axis whose last MOVE ran as fast as it did.
    fn speed_for(&self, i: usize, target: i32) -> (u16, f64) {
        let step = f64::from(target - self.target_pulses[i]).abs();
        let behind = f64::from(target - self.last_pos[i]).abs();
        let mpp = self.metres_per_pulse;
        let pps = (self
            .speed_rule
            .speed_m_per_s(step.max(behind) * mpp, self.move_speed_pps[i] * mpp)
            / mpp)
            .clamp(1.0, self.max_speed_pps);
        ((pps * SPEED_SCALE).floor().clamp(1.0, 65_535.0) as u16, pps)
    }

    fn run_step(&mut self, targets: &[i32; MAX_AXES]) -> Result<&StepReport, StepError> {
        let seq = self.next_seq();
        let start = self.begin_report(seq);
        // 1. One broadcast loads and releases every axis (the step table).
        let mut speeds = [0.0; MAX_AXES];
        for u in 0..self.n_units {
            for k in 0..AXES_PER_UNIT {
                let i = u * AXES_PER_UNIT + k;
                self.step_blocks[u][k] = if i < self.n_axes {
                    let (speed, pps) = self.speed_for(i, targets[i]);
                    speeds[i] = pps;
                    AxisCommandBlock {
                        command: Command::Move.code(),
                        seq,
                        target_pulses: targets[i],
                        speed,
                        accel: self.ramp_pps2,
                        decel: self.ramp_pps2,
                    }
                } else {
                    AxisCommandBlock::default()
                };
            }
        }
        let n_units = self.n_units;
        let sent = self
            .master
            .write_step_table(BROADCAST_UNIT, seq, &self.step_blocks[..n_units]);
        match sent {
            Ok(()) => {
                self.report.released = true;
                self.report.released_at = Some(self.master.last_frame_acted_at());
                self.released_at_s = Some(self.acted_s());
                self.target_pulses[..self.n_axes].copy_from_slice(&targets[..self.n_axes]);
                self.move_speed_pps = speeds;
            }
            Err(e) => self.fault(Fault::UnitUnreachable {
                unit: BROADCAST_UNIT,
                error: e,
            }),
        }
        for i in 0..self.n_axes {
            self.report.axes[i].target_pulses = self.target_pulses[i];
        }
        // 2. Read back and check (and repeat the step to a processor that missed it).
        let expect = if self.report.released {
            Expect::Released(seq)
        } else {
            Expect::Nothing
        };
        self.read_all(expect);
        self.finish(start);
        Ok(&self.report)
    }

    /// Reads every processor's status without commanding anything (checks included).
    pub fn read_back(&mut self) -> &StepReport {
        let seq = self.seq;
        let start = self.begin_report(seq);
        self.read_all(Expect::Nothing);
        self.finish(start);
        &self.report
    }

    fn finish(&mut self, start: Instant) {
        for k in 0..self.master.events().len() {
            let e = self.master.events()[k];
            if e.recovered {
                self.fault(Fault::BusRecovered {
                    unit: e.unit,
                    error: e.error,
                });
            }
        }
        if self.report.has_fatal() && !self.holding {
            self.hold_inner();
            tracing::warn!("holding: every reachable axis decelerates to a stop");
        }
        self.report.holding = self.holding;
        self.report.stats = *self.master.stats();
        self.report.bus_cycle_s = start.elapsed().as_secs_f64();
        if self.report.has_fatal() {
            for f in self.report.faults.iter().filter(|f| f.is_fatal()) {
                tracing::error!(seq = self.report.seq, "{f}");
            }
        }
    }

    fn read_all(&mut self, expect: Expect) {
        let applied = match expect {
            Expect::Released(seq) => Some(seq),
            _ => None,
        };
        let mut broadcast_late: f64 = 0.0;
        // Processors whose release was repeated to them on its own (bit u).
        let mut repeated = 0u64;
        for u in 0..self.n_units {
            let unit = registers::unit_id(u);
            // The encoders were read at some moment between asking and getting the reply:
            // the next plausibility check counts the motion from the asking on (a reply held
            // up on a stalled host must not look like a jump).
            let asked = self.clock_s();
            let mut st = match self.master.read_status(unit) {
                Ok(s) => s,
                Err(e) => {
                    self.fault(Fault::UnitUnreachable { unit, error: e });
                    continue;
                }
            };
            let mut released_at_s = self.released_at_s;
            if self.missed_broadcast(u, &st, expect) {
                self.fault(Fault::BroadcastRepeated { unit });
                let again = match self.repeat_broadcast(u, expect) {
                    Ok(()) => {
                        // Its axes started on the repeated release, not the broadcast.
                        released_at_s = Some(self.acted_s());
                        self.master.read_status(unit)
                    }
                    Err(e) => Err(e),
                };
                match again {
                    Ok(s) => st = s,
                    Err(e) => {
                        self.fault(Fault::UnitUnreachable { unit, error: e });
                        continue;
                    }
                }
            }
            if st.boot_count != self.boot_counts[u] || st.proc_flags & proc_flags::CONFIGURED == 0 {
                self.fault(Fault::UnitRebooted {
                    unit,
                    boot_count: st.boot_count,
                });
            }
            let now = self.acted_s();
            let (since, late) = match (applied, released_at_s) {
                (Some(_), Some(t)) => {
                    let sent = (now - t).max(0.0);
                    // The processor's count, if it has one, of the release it acted on (its
                    // RELEASE_SEQ is the step's by now).
                    match st.release_age_s().filter(|a| *a <= sent + self.period_s) {
                        Some(age) => (age, sent - age),
                        None => (sent, 0.0),
                    }
                }
                _ => (0.0, 0.0),
            };
            for k in 0..AXES_PER_UNIT {
                let i = u * AXES_PER_UNIT + k;
                if i >= self.n_axes {
                    continue;
                }
                self.check_axis(i, &st.axes[k], applied, now);
                self.last_read_s[i] = asked;
                self.report.axes[i].since_release_s = since;
                self.report.axes[i].release_late_s = late;
            }
            if released_at_s == self.released_at_s {
                broadcast_late = broadcast_late.max(late);
            } else {
                repeated |= 1 << u;
            }
        }
        // One broadcast started every processor that took it at the same instant, but each
        // read only bounds how late that was from below (a read held up behind the release
        // finds it young): the largest bound is every one's.
        for (i, a) in self.report.axes[..self.n_axes].iter_mut().enumerate() {
            if repeated & (1 << (i / AXES_PER_UNIT)) == 0 {
                a.release_late_s = a.release_late_s.max(broadcast_late);
            }
        }
    }

    /// True when processor `u` (which has not rebooted: that is a fault of its own) shows
    /// that it did not execute the broadcast `expect`.
    fn missed_broadcast(&self, u: usize, st: &UnitStatusRegs, expect: Expect) -> bool {
        if st.boot_count != self.boot_counts[u] {
            return false;
        }
        match expect {
            Expect::Nothing => false,
            Expect::Released(seq) => st.release_seq != seq,
            Expect::Stopped { seq, .. } => (0..AXES_PER_UNIT)
                .any(|k| u * AXES_PER_UNIT + k < self.n_axes && st.axes[k].applied_seq != seq),
        }
    }

    /// Sends processor `u` alone, acknowledged, what it missed of the broadcast `expect`.
    fn repeat_broadcast(&mut self, u: usize, expect: Expect) -> Result<(), BusError> {
        let unit = registers::unit_id(u);
        match expect {
            Expect::Nothing => Ok(()),
            Expect::Released(seq) => {
                let blocks = self.step_blocks[u];
                self.master.load(unit, &blocks)?;
                self.master
                    .write_register(unit, registers::holding::RELEASE, seq)
            }
            Expect::Stopped { command, seq } => {
                let blocks = [self.stop_block(command, seq); AXES_PER_UNIT];
                self.master.load(unit, &blocks)
            }
        }
    }

    fn check_axis(&mut self, i: usize, s: &AxisStatusRegs, applied: Option<u16>, now: f64) {
        let pos = s.position_pulses;
        if s.flag(axis_flags::ALARM) {
            if s.flag(axis_flags::OVERFLOW) {
                self.fault(Fault::FollowingError { actuator: i });
            } else {
                self.fault(Fault::AxisAlarm {
                    actuator: i,
                    code: s.alarm_code,
                });
            }
        } else if s.flag(axis_flags::OVERFLOW) {
            self.fault(Fault::FollowingError { actuator: i });
        }
        if s.flag(axis_flags::LIMIT) {
            self.fault(Fault::Limit { actuator: i });
        }
        if s.flag(axis_flags::WATCHDOG) {
            self.fault(Fault::DriveWatchdog { actuator: i });
        }
        if let Some(seq) = applied {
            let rejected = matches!(
                ExecResult::from_code(s.result),
                Some(
                    ExecResult::RejectedAlarm
                        | ExecResult::RejectedParameter
                        | ExecResult::RejectedCommand
                        | ExecResult::RejectedStale
                        | ExecResult::RejectedMoving
                        | ExecResult::RejectedNotConfigured
                )
            );
            if rejected {
                self.fault(Fault::CommandRejected {
                    actuator: i,
                    result: s.result,
                });
            } else if s.applied_seq != seq {
                self.fault(Fault::CommandNotApplied {
                    actuator: i,
                    expected_seq: seq,
                    applied_seq: s.applied_seq,
                });
            }
        }
        // Plausibility: the motor cannot go faster than rated.
        let dt = (now - self.last_read_s[i]).max(0.0);
        let allowed = (self.max_speed_pps * dt * 1.2).ceil() as i64
            + i64::from(self.checks.encoder_jump_margin_pulses);
        let jump = i64::from(pos) - i64::from(self.last_pos[i]);
        if jump.abs() > allowed {
            self.fault(Fault::EncoderJump {
                actuator: i,
                jump_pulses: jump.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
                allowed_pulses: allowed.min(i64::from(i32::MAX)) as i32,
            });
        }
        // Stall: commanded away from where it stands, encoder frozen.
        let wants = (i64::from(self.target_pulses[i]) - i64::from(pos)).abs() >= 3;
        if applied.is_some() && wants && jump == 0 && !s.flag(axis_flags::ALARM) {
            self.stall[i] += 1;
            if self.stall[i] >= self.checks.stall_steps {
                self.fault(Fault::Stalled { actuator: i });
            }
        } else {
            self.stall[i] = 0;
        }
        self.last_pos[i] = pos;
        self.last_read_s[i] = now;
        self.report.axes[i] = AxisReport {
            length_m: self.length_of(pos),
            position_pulses: pos,
            target_pulses: self.target_pulses[i],
            status: *s,
            fresh: true,
            since_release_s: 0.0,
            release_late_s: 0.0,
        };
    }

    fn stop_block(&self, command: Command, seq: u16) -> AxisCommandBlock {
        AxisCommandBlock {
            command: command.code(),
            seq,
            target_pulses: 0,
            speed: 0,
            accel: self.ramp_pps2,
            decel: self.ramp_pps2,
        }
    }

    /// Every stop (and an alarm reset) leaves the axes standing: the next MOVE starts
    /// from rest.
    fn stop_blocks(&mut self, command: Command) -> [AxisCommandBlock; AXES_PER_UNIT] {
        self.move_speed_pps = [0.0; MAX_AXES];
        let seq = self.next_seq();
        [self.stop_block(command, seq); AXES_PER_UNIT]
    }

    /// `command` (a stop) to every processor by one broadcast; what the read-back must then
    /// find applied.
    fn broadcast_stop(&mut self, command: Command) -> Expect {
        let blocks = self.stop_blocks(command);
        // A broadcast has no answer; the read-back tells who missed it.
        let _ = self.master.load(BROADCAST_UNIT, &blocks);
        Expect::Stopped {
            command,
            seq: blocks[0].seq,
        }
    }

    /// DECEL_STOP to every processor that listens, at once (broadcast); then to each one, to
    /// know who took it. Returns the number of processors that did not acknowledge.
    fn decelerate_all(&mut self) -> usize {
        let blocks = self.stop_blocks(Command::DecelStop);
        let _ = self.master.load(BROADCAST_UNIT, &blocks);
        let mut missed = 0;
        for u in 0..self.n_units {
            let unit = registers::unit_id(u);
            if let Err(e) = self.master.load(unit, &blocks) {
                missed += 1;
                tracing::debug!(unit, "DECEL_STOP not acknowledged: {e}");
            }
        }
        missed
    }

    fn hold_inner(&mut self) {
        self.holding = true;
        let missed = self.decelerate_all();
        if missed > 0 {
            tracing::error!(
                missed,
                "hold: DECEL_STOP not acknowledged by every processor"
            );
        }
    }

    /// One control step without a command to execute, not latched: every axis decelerates
    /// to a stop (DECEL_STOP by broadcast; the read-back of every processor checks that each
    /// axis applied it, and repeats it to a processor that did not), and the commanded lengths follow the measured ones, so the next executed step
    /// starts from where the axes stand (not from a target they never reached). Used when no
    /// approval came for the step; the next [`Self::step_rates`] moves again. A fatal fault
    /// found on the way still latches the hold like any step's. While latched it only reads
    /// back.
    pub fn hold_step(&mut self) -> &StepReport {
        if self.holding {
            return self.read_back();
        }
        let seq = self.seq;
        let start = self.begin_report(seq);
        let stop = self.broadcast_stop(Command::DecelStop);
        self.read_all(stop);
        for i in 0..self.n_axes {
            let a = &mut self.report.axes[i];
            if a.fresh {
                self.target_pulses[i] = a.position_pulses;
                self.cmd_length_m[i] =
                    self.zero_length_m + f64::from(a.position_pulses) * self.metres_per_pulse;
                self.stall[i] = 0;
                a.target_pulses = a.position_pulses;
            }
        }
        self.finish(start);
        &self.report
    }

    /// Decelerates every reachable axis to a stop and holds until [`Self::reset`].
    pub fn hold(&mut self) -> &StepReport {
        let seq = self.seq;
        let start = self.begin_report(seq);
        self.hold_inner();
        // Asked for (an orderly stop, or after an error already reported): not a warning.
        tracing::info!("holding: every reachable axis decelerates to a stop");
        self.read_all(Expect::Nothing);
        self.report.holding = true;
        self.report.stats = *self.master.stats();
        self.report.bus_cycle_s = start.elapsed().as_secs_f64();
        &self.report
    }

    /// Stops every axis at once (STOP_NOW by broadcast, checked on every processor's
    /// read-back and repeated to one that missed it) and holds.
    pub fn stop_now(&mut self) -> &StepReport {
        self.holding = true;
        let start = self.begin_report(self.seq);
        let stop = self.broadcast_stop(Command::StopNow);
        self.read_all(stop);
        self.finish(start);
        &self.report
    }

    /// Operator reset after a hold: resets latched alarms on every axis, re-reads every
    /// processor (a rebooted one is re-configured and its boot count accepted), takes the
    /// current positions as targets. Fails while a processor is unreachable.
    pub fn reset(&mut self) -> Result<&StepReport, StepError> {
        let blocks = self.stop_blocks(Command::ResetAlarm);
        for u in 0..self.n_units {
            let unit = registers::unit_id(u);
            self.master.load(unit, &blocks)?;
            self.master.configure(unit, self.watchdog_ms)?;
            let st = self.master.read_status(unit)?;
            self.boot_counts[u] = st.boot_count;
            let now = self.clock_s();
            for k in 0..AXES_PER_UNIT {
                let i = u * AXES_PER_UNIT + k;
                if i < self.n_axes {
                    self.target_pulses[i] = st.axes[k].position_pulses;
                    self.cmd_length_m[i] = self.length_of(st.axes[k].position_pulses);
                    self.last_pos[i] = st.axes[k].position_pulses;
                    self.last_read_s[i] = now;
                    self.stall[i] = 0;
                }
            }
        }
        self.holding = false;
        Ok(self.read_back())
    }
}

/// A processor speaks a compatible map when its major version is ours and its minor version
/// is at least ours (minor versions only add registers; the step needs 1.1's step table and
/// 1.2's release age).
fn map_compatible(major: u8, minor: u8) -> bool {
    major == MAP_VERSION_MAJOR && minor >= MAP_VERSION_MINOR
}

fn check_identity(unit: u8, id: &Identity) -> Result<(), StartError> {
    if id.processor_id != PROCESSOR_ID {
        return Err(StartError::ProcessorIncompatible {
            unit,
            reason: format!(
                "identity {:#06x} is not a PMC-2(98)H ({PROCESSOR_ID:#06x})",
                id.processor_id
            ),
        });
    }
    if !map_compatible(id.map_major(), id.map_minor()) {
        return Err(StartError::ProcessorIncompatible {
            unit,
            reason: format!(
                "register map {}.{} is not compatible with {MAP_VERSION_MAJOR}.{MAP_VERSION_MINOR}",
                id.map_major(),
                id.map_minor()
            ),
        });
    }
    if usize::from(id.axis_count) != AXES_PER_UNIT {
        return Err(StartError::ProcessorIncompatible {
            unit,
            reason: format!(
                "it reports {} axes, the map needs {AXES_PER_UNIT}",
                id.axis_count
            ),
        });
    }
    if id.unit_id != u16::from(unit) {
        return Err(StartError::ProcessorIncompatible {
            unit,
            reason: format!("it reports unit id {}", id.unit_id),
        });
    }
    Ok(())
}

/// Start-up transactions are tried this many times (each with the bus master's own retries).
const START_ATTEMPTS: u32 = 3;

/// `transaction` tried up to [`START_ATTEMPTS`] times; the last error if none succeeds.
fn at_start<T>(
    unit: u8,
    mut transaction: impl FnMut() -> Result<T, BusError>,
) -> Result<T, BusError> {
    let mut attempt = 1;
    loop {
        match transaction() {
            Ok(v) => return Ok(v),
            Err(e) if attempt >= START_ATTEMPTS => return Err(e),
            Err(e) => {
                tracing::warn!(
                    unit,
                    attempt,
                    "processor {unit} at start-up: {e}; trying again"
                );
                attempt += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::map_compatible;

    #[test]
    fn the_step_needs_map_1_2_or_a_later_minor() {
        assert!(map_compatible(1, 2));
        assert!(map_compatible(1, 7));
        assert!(!map_compatible(1, 1), "1.1 has no release age");
        assert!(!map_compatible(1, 0), "1.0 has no step table");
        assert!(!map_compatible(2, 1));
        assert!(!map_compatible(0, 1));
    }
}
