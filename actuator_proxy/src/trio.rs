//! The actuator proxy in the process trio (README,
//! `docs/ipc.md`): what it executes at each step boundary, and what it reports.
//!
//! At the boundary of step k the proxy executes the command for step k, and only the newest
//! [`Verdict`] whose `header.step` is k and whose kind is approved or scaled (its
//! `rates_mps`). Anything else (no verdict, a verdict for another step, held, emergency
//! stop, the wrong axis count, rates the proxy refuses) makes it hold: every axis
//! decelerates to a stop ([`ActuatorProxy::hold_step`]); the hold is logged once per
//! episode ("holding: no approval for step k"). Then every axis is read back and the step's
//! [`ActuatorState`] is filled (measured lengths, [`AxisStatus`] bits, bus counters, and
//! the step counters: executed, held, missed deadlines, with the loop's overruns and
//! skipped boundaries from [`Trio::set_loop_counters`]).
//!
//! An emergency stop ([`Trio::emergency_stop`]: the `estop` event or a Control
//! EmergencyStop) stops every axis at once and latches until [`Trio::reset`] (a Control
//! Reset), as does a fatal bus or drive fault ([`crate::proxy::Fault::is_fatal`]). What is
//! latched, and why, is in every actuator state ([`Trio::latched`]).
//!
//! Two latches clear by themselves ([`Latch::recovers_by_itself`]), because they say that
//! the line went quiet, not that a drive or the line is faulty: *silence* (processors that
//! gave no reply at all through every retry: a line outage, a stalled host or emulator) and
//! a *drive watchdog stop* (the drives stopped their axes because no command came, e.g.
//! after the proxy itself stalled). Corrupted or malformed replies (a noisy line) and every
//! drive fault stay latched. While latched the proxy reads every processor back each step;
//! once every one answers with nothing wrong but the watchdog's stop (same boot count, no
//! alarm, no limit, no encoder jump), it resets the drives' watchdog flags and goes on
//! ([`ActuatorProxy::reset`]). At most [`RECOVERIES_PER_MINUTE`] times a minute: beyond,
//! the latch stays for an operator's reset.
//!
//! [`Schedule`] puts the boundaries on a fixed grid (`t0 + k x period`): a late step never
//! shifts the following ones; a boundary missed entirely is skipped (counted), so the step
//! number always says which period the state belongs to.
//!
//! Nothing here allocates per step (tested with a counting allocator), except the log
//! lines written when an episode starts or ends.

use crate::proxy::{ActuatorProxy, Fault, StepReport, MAX_AXES};
use bus_protocol::registers::{self, axis_flags};
use bus_protocol::BusError;
use serialport::SerialPort;
use shared_types::{
    ActuatorState, AxisStatus, BusHealth, Header, PayloadId, Reasons, StepCounters, Verdict,
    VerdictKind,
};
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

const _: () = assert!(MAX_AXES <= shared_types::MAX_AXES);

/// Self-recoveries ([`Latch::recovers_by_itself`]) allowed in a minute: a line or a host
/// that goes quiet more often than that is not fit to drive the rig.
pub const RECOVERIES_PER_MINUTE: usize = 10;

/// A latched bus or drive fault: what latched it, as contract [`Reasons`], and whether it
/// may clear by itself.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Latch {
    /// `bus_fault` (a processor unreachable, rebooted, a command not applied) and/or
    /// `axis_fault` (an alarm, a limit, a watchdog stop, an encoder jump, a stall, a
    /// rejected command; plus `following_error` for an overflow or a stall).
    pub reasons: Reasons,
    /// Silence (no reply at all) or a drive watchdog stop, nothing else.
    pub recovers_by_itself: bool,
}

impl Latch {
    /// The latch the fatal faults of `report` set.
    pub fn of(report: &StepReport) -> Latch {
        let mut reasons = Reasons::EMPTY;
        let mut quiet = true;
        let fatal = || report.faults.iter().filter(|f| f.is_fatal());
        // A watchdog stop drops the MOVE loaded on its axis: that command is not applied.
        let watchdog_stopped =
            |axis: usize| fatal().any(|f| *f == Fault::DriveWatchdog { actuator: axis });
        for f in fatal() {
            reasons |= fault_reasons(f);
            quiet &= match *f {
                Fault::UnitUnreachable {
                    error: BusError::Timeout { .. },
                    ..
                }
                | Fault::DriveWatchdog { .. } => true,
                Fault::CommandNotApplied { actuator, .. } => watchdog_stopped(actuator),
                _ => false,
            };
        }
        Latch {
            reasons: if reasons.is_empty() {
                Reasons::BUS_FAULT
            } else {
                reasons
            },
            recovers_by_itself: quiet,
        }
    }
}

/// The contract's reasons for a proxy fault.
pub fn fault_reasons(f: &Fault) -> Reasons {
    match f {
        Fault::UnitUnreachable { .. }
        | Fault::UnitRebooted { .. }
        | Fault::CommandNotApplied { .. }
        | Fault::BusRecovered { .. }
        | Fault::BroadcastRepeated { .. } => Reasons::BUS_FAULT,
        Fault::FollowingError { .. } | Fault::Stalled { .. } => {
            Reasons::AXIS_FAULT | Reasons::FOLLOWING_ERROR
        }
        Fault::AxisAlarm { .. }
        | Fault::Limit { .. }
        | Fault::DriveWatchdog { .. }
        | Fault::CommandRejected { .. }
        | Fault::EncoderJump { .. } => Reasons::AXIS_FAULT,
    }
}

/// Only the drives' watchdog stop is wrong in `report` (or nothing).
fn only_watchdog(report: &StepReport) -> bool {
    report
        .faults
        .iter()
        .filter(|f| f.is_fatal())
        .all(|f| matches!(f, Fault::DriveWatchdog { .. }))
}

/// Why a step was not executed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HoldReason {
    /// No verdict arrived yet.
    NoVerdict,
    /// The newest verdict is for another step.
    WrongStep { verdict_step: u64 },
    /// The newest verdict for this step is held or an emergency stop.
    NotApproved { kind: VerdictKind },
    /// The verdict is for another number of axes.
    AxisCount { got: u32 },
    /// The proxy refused the approved rates (too fast, non-finite, out of the soft range).
    Refused { actuator: usize },
    /// An emergency stop is latched (until a reset).
    EmergencyStopLatched,
    /// A fatal bus or drive fault is latched (until a reset).
    FaultLatched,
}

impl std::fmt::Display for HoldReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            HoldReason::NoVerdict => f.write_str("no verdict arrived"),
            HoldReason::WrongStep { verdict_step } => {
                write!(f, "the newest verdict is for step {verdict_step}")
            }
            HoldReason::NotApproved { kind } => write!(f, "the verdict is {kind}"),
            HoldReason::AxisCount { got } => write!(f, "the verdict has {got} axes"),
            HoldReason::Refused { actuator } => {
                write!(f, "the approved rate of actuator {actuator} was refused")
            }
            HoldReason::EmergencyStopLatched => f.write_str("emergency stop latched"),
            HoldReason::FaultLatched => f.write_str("a fault is latched"),
        }
    }
}

/// Counters since the start.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TrioCounters {
    /// Steps run (executed or held).
    pub steps: u64,
    /// Steps whose approved command was released on the bus.
    pub executed: u64,
    /// Steps held.
    pub held: u64,
    /// Hold episodes (a run of held steps).
    pub hold_episodes: u64,
    /// Steps after the first that held because no verdict for them had arrived by their
    /// boundary (no verdict, or the newest one for another step): the decision path missed
    /// its deadline.
    pub missed_deadlines: u64,
    /// Approved commands the proxy refused.
    pub refused: u64,
    /// Verdicts offered.
    pub verdicts: u64,
    /// Emergency stops.
    pub emergency_stops: u64,
    /// Resets that cleared a latch.
    pub resets: u64,
    /// Latches that cleared by themselves (a line outage, a watchdog stop).
    pub recoveries: u64,
    /// Verdicts refused because they did not come from the supervisor the proxy is bound to.
    pub foreign_verdicts: u64,
}

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrioStep {
    /// The step number.
    pub step: u64,
    /// The approved command was released on the bus.
    pub executed: bool,
    /// Why not, when not.
    pub hold: Option<HoldReason>,
    /// The bus cycle's duration, wall clock.
    pub bus_cycle_s: f64,
}

/// The trio side of the proxy: verdicts in, bus steps, actuator states out.
pub struct Trio {
    n: usize,
    period_s: f64,
    soft_min_m: f64,
    soft_max_m: f64,
    half_pulse_m: f64,
    latest: Option<Verdict>,
    estop: bool,
    /// Why the emergency stop: `operator_estop` (a Control request) or `latched` (the
    /// `estop` event, whoever triggered it).
    estop_reasons: Reasons,
    latch: Option<Latch>,
    /// When the last self-recoveries happened (oldest first).
    recovered_at: [Option<Instant>; RECOVERIES_PER_MINUTE],
    episode: Option<u64>,
    counters: TrioCounters,
    state: ActuatorState,
    /// The rates released this step (zero when held), the sequence number of their verdict
    /// (0 when held), and the rates released in the step before.
    running: [f64; MAX_AXES],
    running_verdict: u64,
    previous: [f64; MAX_AXES],
    /// Drive time from this step's boundary to the moment each axis started it, and the
    /// same of the step before (0 when it was not released).
    lead: [f64; MAX_AXES],
    previous_lead: [f64; MAX_AXES],
    /// The loop's counters published with the states: overruns, skipped boundaries.
    overruns: u64,
    skipped: u64,
    max_bus_cycle_s: f64,
}

impl Trio {
    /// The trio side of `proxy`, stepping `period_s` (the rig's control period, in the
    /// drives' time) per step.
    pub fn new<P: SerialPort + AsRawFd>(proxy: &ActuatorProxy<P>, period_s: f64) -> Self {
        let n = proxy.axis_count();
        let (lo, hi) = proxy.soft_range_m();
        let mut state = ActuatorState::new(0, 0, n as u32);
        for (o, a) in state.lengths_m.iter_mut().zip(proxy.report().axes()) {
            *o = a.length_m;
        }
        Self {
            n,
            period_s,
            soft_min_m: lo,
            soft_max_m: hi,
            half_pulse_m: proxy.metres_per_pulse() / 2.0,
            latest: None,
            estop: false,
            estop_reasons: Reasons::EMPTY,
            latch: None,
            recovered_at: [None; RECOVERIES_PER_MINUTE],
            episode: None,
            counters: TrioCounters::default(),
            state,
            running: [0.0; MAX_AXES],
            previous: [0.0; MAX_AXES],
            lead: [0.0; MAX_AXES],
            previous_lead: [0.0; MAX_AXES],
            overruns: 0,
            skipped: 0,
            max_bus_cycle_s: 0.0,
            running_verdict: 0,
        }
    }

    /// A verdict arrived: the newest one is kept.
    pub fn offer_verdict(&mut self, v: &Verdict) {
        self.latest = Some(*v);
        self.counters.verdicts += 1;
    }

    /// A verdict sample was refused (not from the bound supervisor): counted in every state.
    pub fn refuse_verdict(&mut self) {
        self.counters.foreign_verdicts += 1;
    }

    /// The newest verdict.
    pub fn latest_verdict(&self) -> Option<&Verdict> {
        self.latest.as_ref()
    }

    /// What step `k` may execute: the approved rates, or why it holds (latches excluded).
    pub fn decide(&self, k: u64) -> Result<&[f64], HoldReason> {
        let Some(v) = &self.latest else {
            return Err(HoldReason::NoVerdict);
        };
        if v.header.step != k {
            return Err(HoldReason::WrongStep {
                verdict_step: v.header.step,
            });
        }
        match v.kind() {
            Ok(VerdictKind::Approved | VerdictKind::Scaled) => {}
            Ok(kind) => return Err(HoldReason::NotApproved { kind }),
            // Validated on receipt; a bad kind cannot get here, but never execute one.
            Err(_) => {
                return Err(HoldReason::NotApproved {
                    kind: VerdictKind::Held,
                })
            }
        }
        if v.axis_count as usize != self.n {
            return Err(HoldReason::AxisCount { got: v.axis_count });
        }
        Ok(&v.rates_mps[..self.n])
    }

    /// Runs step `k`, whose boundary was at `boundary`, on the bus and fills its actuator
    /// state ([`Self::state`]), stamped with `stamp_ns()` taken once the axes were read back.
    pub fn step<P: SerialPort + AsRawFd>(
        &mut self,
        proxy: &mut ActuatorProxy<P>,
        k: u64,
        boundary: Instant,
        stamp_ns: impl FnOnce() -> u64,
    ) -> TrioStep {
        let n = self.n;
        let was_latched = proxy.holding();
        let decision = if self.estop {
            Err(HoldReason::EmergencyStopLatched)
        } else if proxy.holding() {
            Err(HoldReason::FaultLatched)
        } else {
            self.decide(k).map(|r| {
                let mut rates = [0.0; MAX_AXES];
                rates[..n].copy_from_slice(r);
                rates
            })
        };
        let mut hold = decision.err();
        let mut executed = false;
        self.previous = self.running;
        self.previous_lead = self.lead;
        self.running = [0.0; MAX_AXES];
        self.running_verdict = 0;
        if let Ok(rates) = &decision {
            match proxy.step_rates(&rates[..n], self.period_s) {
                Ok(r) => {
                    executed = r.released;
                    if executed {
                        self.running = *rates;
                        // decide() approved the newest verdict, so there is one.
                        self.running_verdict = self.latest.map_or(0, |v| v.header.sequence).max(1);
                    }
                }
                Err(e) => {
                    self.counters.refused += 1;
                    let actuator = match e {
                        crate::error::StepError::TooFast { actuator, .. }
                        | crate::error::StepError::NonFinite { actuator }
                        | crate::error::StepError::OutOfRange { actuator, .. } => actuator,
                        _ => 0,
                    };
                    tracing::error!(step = k, "approved command refused: {e}");
                    hold = Some(HoldReason::Refused { actuator });
                }
            }
        }
        if hold.is_some() {
            proxy.hold_step();
        } else if !executed {
            // The step table could not be written (the port failed): the proxy latched the
            // fault and decelerated the axes.
            hold = Some(HoldReason::FaultLatched);
        }
        if proxy.holding() && !self.estop {
            if !was_latched || self.latch.is_none() {
                let latch = Latch::of(proxy.report());
                tracing::error!(
                    step = k,
                    reasons = %latch.reasons,
                    recovers_by_itself = latch.recovers_by_itself,
                    "bus or drive fault latched: every axis decelerated; held until a reset"
                );
                self.latch = Some(latch);
            } else {
                self.try_recover(proxy, k);
            }
        }
        self.counters.steps += 1;
        match hold {
            Some(reason) => {
                self.counters.held += 1;
                if k > 0 && matches!(reason, HoldReason::NoVerdict | HoldReason::WrongStep { .. }) {
                    self.counters.missed_deadlines += 1;
                }
                if self.episode.is_none() {
                    self.episode = Some(k);
                    self.counters.hold_episodes += 1;
                    if reason == HoldReason::NoVerdict && self.counters.verdicts == 0 {
                        // Start-up, as expected: the simulator plans step k + 1 from the
                        // state of step k, so the first steps can have no verdict.
                        tracing::info!(step = k, "holding: no approval for step {k} ({reason})");
                    } else {
                        tracing::warn!(step = k, "holding: no approval for step {k} ({reason})");
                    }
                }
            }
            None => {
                self.counters.executed += 1;
                if let Some(since) = self.episode.take() {
                    tracing::info!(
                        step = k,
                        held = k - since,
                        "executing approved commands again from step {k}"
                    );
                }
            }
        }
        let report = proxy.report();
        let bus_cycle_s = report.bus_cycle_s;
        // Drive time from the boundary to the release (the wake-up and the line), and on to
        // when the processors say they started it.
        let sent_s = report.released_at.map_or(0.0, |r| {
            r.saturating_duration_since(boundary).as_secs_f64() * proxy.time_scale()
        });
        let mut lead_s: f64 = 0.0;
        for (l, a) in self.lead.iter_mut().zip(report.axes()) {
            *l = if executed {
                (sent_s + a.release_late_s).max(0.0)
            } else {
                0.0
            };
            lead_s = lead_s.max(*l);
        }
        self.fill_state(report, k, stamp_ns(), executed, lead_s);
        TrioStep {
            step: k,
            executed,
            hold,
            bus_cycle_s,
        }
    }

    /// While a latch that may clear by itself holds: once this step's read-back shows
    /// nothing wrong but the watchdog's stop, the drives are reset and the latch cleared
    /// (at most [`RECOVERIES_PER_MINUTE`] a minute).
    fn try_recover<P: SerialPort + AsRawFd>(&mut self, proxy: &mut ActuatorProxy<P>, k: u64) {
        let Some(latch) = self.latch.filter(|l| l.recovers_by_itself) else {
            return;
        };
        if !only_watchdog(proxy.report()) {
            return;
        }
        let now = Instant::now();
        let minute = Duration::from_secs(60);
        if self.recovered_at[0].is_some_and(|t| now.duration_since(t) < minute) {
            tracing::error!(
                step = k,
                "{RECOVERIES_PER_MINUTE} self-recoveries within a minute: the latch stays until a reset"
            );
            self.latch = Some(Latch {
                recovers_by_itself: false,
                ..latch
            });
            return;
        }
        match proxy.reset() {
            Ok(_) => {
                self.recovered_at.rotate_left(1);
                self.recovered_at[RECOVERIES_PER_MINUTE - 1] = Some(now);
                self.latch = None;
                self.counters.recoveries += 1;
                tracing::warn!(
                    step = k,
                    reasons = %latch.reasons,
                    "every processor answers again, nothing wrong but a watchdog stop: latch cleared by itself"
                );
            }
            Err(e) => tracing::debug!(step = k, "not recovered yet: {e}"),
        }
    }

    /// What is latched: the bus or drive fault's reasons ([`Latch`]), plus the emergency
    /// stop's; empty when nothing is.
    pub fn latched(&self) -> Reasons {
        let mut r = self.latch.map_or(Reasons::EMPTY, |l| l.reasons);
        if self.estop {
            r |= self.estop_reasons;
        }
        r
    }

    /// Emergency stop: every axis stops at once (STOP_NOW), latched until [`Self::reset`].
    /// `reasons` say why (`operator_estop` for an operator's request, `latched` for the
    /// `estop` event, whose origin the proxy does not know).
    pub fn emergency_stop<P: SerialPort + AsRawFd>(
        &mut self,
        proxy: &mut ActuatorProxy<P>,
        origin: &str,
        reasons: Reasons,
    ) {
        self.estop_reasons |= reasons;
        if !self.estop {
            self.counters.emergency_stops += 1;
            tracing::error!(
                "emergency stop ({origin}): every axis stopped at once; held until a reset"
            );
        }
        self.estop = true;
        proxy.stop_now();
    }

    /// A reset: clears a latched emergency stop or fault (the drives' alarms are reset and
    /// the processors re-read, see [`ActuatorProxy::reset`]). Returns false when the proxy
    /// could not reset (it stays latched).
    pub fn reset<P: SerialPort + AsRawFd>(&mut self, proxy: &mut ActuatorProxy<P>) -> bool {
        if !self.estop && !proxy.holding() {
            tracing::info!("reset: nothing latched");
            return true;
        }
        match proxy.reset() {
            Ok(_) => {
                self.estop = false;
                self.estop_reasons = Reasons::EMPTY;
                self.latch = None;
                self.counters.resets += 1;
                tracing::warn!("reset: latch cleared; approved commands run again");
                true
            }
            Err(e) => {
                tracing::error!("reset failed, still holding: {e}");
                false
            }
        }
    }

    /// True while an emergency stop is latched.
    pub fn emergency_stopped(&self) -> bool {
        self.estop
    }

    /// True while in a hold episode.
    pub fn holding(&self) -> bool {
        self.episode.is_some()
    }

    /// The last step's actuator state (`header.sequence` is left to the publisher).
    pub fn state(&self) -> &ActuatorState {
        &self.state
    }

    /// Counters.
    pub fn counters(&self) -> &TrioCounters {
        &self.counters
    }

    /// The loop's counters so far (steps that ended after the next boundary, boundaries
    /// skipped), written into the last step's state for publishing.
    pub fn set_loop_counters(&mut self, overruns: u64, skipped: u64) {
        self.overruns = overruns;
        self.skipped = skipped;
        self.state.counters.overruns = overruns;
        self.state.counters.skipped = skipped;
    }

    fn fill_state(
        &mut self,
        report: &StepReport,
        k: u64,
        stamp_ns: u64,
        executed: bool,
        lead_s: f64,
    ) {
        self.state.header = Header::new(PayloadId::ActuatorState, k, stamp_ns);
        self.state.axis_count = self.n as u32;
        self.state.latched = self.latched().bits();
        self.state.foreign_verdicts = self.counters.foreign_verdicts;
        self.state.executed_verdict = self.running_verdict;
        self.state.executed_rates_mps = self.running;
        self.state.release_lead_s = if lead_s.is_finite() {
            lead_s.max(0.0)
        } else {
            0.0
        };
        for (i, a) in report.axes().iter().enumerate() {
            let mut s = AxisStatus::EMPTY;
            let valid = a.length_m.is_finite() && a.length_m > 0.0;
            if a.fresh && valid {
                // The bus reads an axis some way into the step it just released; the state
                // is that of the step's start, its boundary (the simulator plans one step
                // ahead from it), so the reading is referred back along the command being
                // executed to its release (the processor's own count), and from there along
                // the previous step's command to the boundary, for as long as that command
                // still ran after it (a MOVE stops on its target one period after its own
                // release; a later release finds the axis standing): how late the proxy
                // woke or the line delivered does not move the state. What the axis did
                // differently from the commands stays in it.
                let before_release = self.lead[i].min(self.previous_lead[i]).min(self.period_s);
                let travelled = self.running[i] * a.since_release_s.min(self.period_s)
                    + self.previous[i] * before_release;
                self.state.lengths_m[i] = a.length_m - travelled;
                let f = a.status.flags;
                let has = |bit| f & bit != 0;
                if !has(axis_flags::ALARM) {
                    s |= AxisStatus::ENABLED;
                }
                if has(axis_flags::MOVING) {
                    s |= AxisStatus::MOVING;
                }
                if has(axis_flags::IN_POSITION) {
                    s |= AxisStatus::IN_POSITION;
                }
                if has(axis_flags::OVERFLOW) {
                    s |= AxisStatus::OVERFLOW | AxisStatus::FOLLOWING_ERROR;
                }
                if has(axis_flags::ALARM) {
                    s |= AxisStatus::ALARM;
                }
                if has(axis_flags::LIMIT) {
                    let mid = 0.5 * (self.soft_min_m + self.soft_max_m);
                    s |= if a.length_m > mid {
                        AxisStatus::AT_MAX
                    } else {
                        AxisStatus::AT_MIN
                    };
                }
            } else {
                // The last known length stays (the contract wants a positive one).
                s |= AxisStatus::STALE;
            }
            let l = self.state.lengths_m[i];
            if l <= self.soft_min_m + self.half_pulse_m {
                s |= AxisStatus::AT_MIN;
            }
            if l >= self.soft_max_m - self.half_pulse_m {
                s |= AxisStatus::AT_MAX;
            }
            if !executed {
                s |= AxisStatus::HOLDING;
            }
            if self.estop {
                s |= AxisStatus::STOPPED_BY_ESTOP;
            }
            let (u, _) = registers::actuator_location(i);
            let unit = registers::unit_id(u);
            for fault in &report.faults {
                match *fault {
                    Fault::UnitUnreachable { unit: f, .. } if f == unit => {
                        s |= AxisStatus::COMM_TIMEOUT;
                    }
                    Fault::Stalled { actuator } | Fault::FollowingError { actuator }
                        if actuator == i =>
                    {
                        s |= AxisStatus::FOLLOWING_ERROR;
                    }
                    _ => {}
                }
            }
            self.state.axis_status[i] = s.bits();
        }
        let b = &report.stats;
        self.state.bus = BusHealth {
            frames_sent: b.frames_sent,
            frames_received: b.frames_received,
            crc_errors: b.crc_errors,
            timeouts: b.timeouts,
            retries: b.retries,
            max_round_trip_ns: b.max_round_trip_ns,
        };
        self.max_bus_cycle_s = self.max_bus_cycle_s.max(report.bus_cycle_s);
        let c = &self.counters;
        self.state.counters = StepCounters {
            steps: c.steps,
            executed: c.executed,
            held: c.held,
            hold_episodes: c.hold_episodes,
            missed_deadlines: c.missed_deadlines,
            overruns: self.overruns,
            skipped: self.skipped,
            max_bus_cycle_ns: (self.max_bus_cycle_s * 1e9) as u64,
            bus_cycle_ns: (report.bus_cycle_s * 1e9) as u64,
        };
    }
}

/// Step boundaries on a fixed grid: boundary k at `t0 + k x period`.
#[derive(Clone, Copy, Debug)]
pub struct Schedule {
    t0: Instant,
    period: Duration,
    next: u64,
}

/// How to spend the time until the next boundary ([`Schedule::wait_plan`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wait {
    /// Handle events on the WaitSet for at most this long (whole milliseconds).
    Events(Duration),
    /// Sleep this long (to the boundary), then handle what came without blocking.
    Sleep(Duration),
}

/// A step that is due.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Due {
    /// Its number (the latest boundary passed).
    pub step: u64,
    /// Boundaries passed without a step since the last one.
    pub skipped: u64,
    /// How late it starts.
    pub late: Duration,
}

impl Schedule {
    /// Boundary 0 at `t0`.
    pub fn new(t0: Instant, period: Duration) -> Self {
        Self {
            t0,
            period,
            next: 0,
        }
    }

    /// The instant of boundary `k`.
    pub fn boundary(&self, k: u64) -> Instant {
        let ns = self.period.as_nanos().saturating_mul(u128::from(k));
        self.t0 + Duration::from_nanos(u64::try_from(ns).unwrap_or(u64::MAX))
    }

    /// The next step to run.
    pub fn next_step(&self) -> u64 {
        self.next
    }

    /// Time left until the next boundary (zero when it passed).
    pub fn until_next(&self, now: Instant) -> Duration {
        self.boundary(self.next).saturating_duration_since(now)
    }

    /// How to wait from `now` to the next boundary. iceoryx2's WaitSet waits on epoll,
    /// whose timeout counts whole milliseconds rounded up: waited on right up to a
    /// boundary, it wakes up to a millisecond late (measured: 0.5 ms late on average at
    /// every boundary, `rt_tests/benches/latency_suite.rs`). So the WaitSet is waited on
    /// for whole milliseconds while at least two are left, and the rest is slept
    /// (nanosleep: microseconds late).
    pub fn wait_plan(&self, now: Instant) -> Wait {
        let left = self.until_next(now);
        let whole_ms = u64::try_from(left.as_millis()).unwrap_or(u64::MAX);
        if whole_ms >= 2 {
            Wait::Events(Duration::from_millis(whole_ms - 1))
        } else {
            Wait::Sleep(left)
        }
    }

    /// The timeout of the next WaitSet wait from `now` per [`Self::wait_plan`]: whole
    /// milliseconds, or zero after sleeping the last stretch to the boundary here (the wait
    /// then only handles what came meanwhile).
    pub fn waitset_timeout(&self, now: Instant) -> Duration {
        match self.wait_plan(now) {
            Wait::Events(t) => t,
            Wait::Sleep(t) => {
                std::thread::sleep(t);
                Duration::ZERO
            }
        }
    }

    /// The step due at `now`, if a boundary passed: the latest one (earlier ones never run).
    pub fn take(&mut self, now: Instant) -> Option<Due> {
        if now < self.boundary(self.next) {
            return None;
        }
        let elapsed = now.duration_since(self.t0).as_nanos();
        let k = u64::try_from(elapsed / self.period.as_nanos().max(1))
            .unwrap_or(u64::MAX)
            .max(self.next);
        let due = Due {
            step: k,
            skipped: k - self.next,
            late: now.duration_since(self.boundary(k)),
        };
        self.next = k + 1;
        Some(due)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(faults: &[Fault]) -> StepReport {
        let mut r = StepReport::new(12);
        for f in faults {
            r.faults.push(*f).unwrap();
        }
        r
    }

    #[test]
    fn silence_and_watchdog_stops_recover_noise_and_drive_faults_do_not() {
        let timeout = |unit| Fault::UnitUnreachable {
            unit,
            error: BusError::Timeout { unit },
        };
        let crc = Fault::UnitUnreachable {
            unit: 2,
            error: BusError::Crc { unit: 2 },
        };
        let watchdog = Fault::DriveWatchdog { actuator: 3 };
        let dropped = |actuator| Fault::CommandNotApplied {
            actuator,
            expected_seq: 5,
            applied_seq: 4,
        };
        let quiet = |f: &[Fault]| Latch::of(&report(f)).recovers_by_itself;
        assert!(quiet(&[timeout(1), timeout(4)]));
        assert!(quiet(&[watchdog, dropped(3)]));
        assert!(
            !quiet(&[watchdog, dropped(4)]),
            "a command lost without a watchdog stop"
        );
        assert!(!quiet(&[timeout(1), crc]), "a noisy line");
        assert!(!quiet(&[Fault::AxisAlarm {
            actuator: 0,
            code: 1
        }]));
        assert!(!quiet(&[Fault::UnitRebooted {
            unit: 1,
            boot_count: 2
        }]));
        let l = Latch::of(&report(&[crc, Fault::Stalled { actuator: 1 }]));
        assert_eq!(
            l.reasons,
            Reasons::BUS_FAULT | Reasons::AXIS_FAULT | Reasons::FOLLOWING_ERROR
        );
        // Non-fatal reports alone latch nothing of their own.
        let info = Fault::BusRecovered {
            unit: 1,
            error: BusError::Crc { unit: 1 },
        };
        assert!(only_watchdog(&report(&[info, watchdog])));
        assert!(!only_watchdog(&report(&[crc])));
    }

    #[test]
    fn schedule_keeps_a_fixed_grid_and_skips_missed_boundaries() {
        let t0 = Instant::now();
        let p = Duration::from_millis(100);
        let mut s = Schedule::new(t0, p);
        let due = s.take(t0).unwrap();
        assert_eq!((due.step, due.skipped), (0, 0));
        assert!(s.take(t0 + Duration::from_millis(99)).is_none());
        assert_eq!(s.until_next(t0 + Duration::from_millis(40)), p * 6 / 10);
        // Late by 30 ms: step 1, and the next boundary stays at 200 ms.
        let due = s.take(t0 + Duration::from_millis(130)).unwrap();
        assert_eq!((due.step, due.skipped), (1, 0));
        assert_eq!(due.late, Duration::from_millis(30));
        assert_eq!(s.boundary(s.next_step()), t0 + Duration::from_millis(200));
        // Events in whole milliseconds up to the last one, then a precise sleep.
        let at = t0 + Duration::from_micros(135_300);
        assert_eq!(s.wait_plan(at), Wait::Events(Duration::from_millis(63)));
        let at = t0 + Duration::from_micros(198_300);
        assert_eq!(s.wait_plan(at), Wait::Sleep(Duration::from_micros(1_700)));
        assert_eq!(
            s.wait_plan(t0 + Duration::from_millis(250)),
            Wait::Sleep(Duration::ZERO)
        );
        // Boundaries 2 and 3 missed: step 4 runs, two skipped.
        let due = s.take(t0 + Duration::from_millis(410)).unwrap();
        assert_eq!((due.step, due.skipped), (4, 2));
        assert_eq!(s.next_step(), 5);
    }
}
