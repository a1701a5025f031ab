//! What the proxy reports after each step: the faults it detected ([`Fault`]: which are
//! fatal and make it hold), every axis's read-back ([`AxisReport`]), the step as a whole
//! ([`StepReport`]) and what `connect` found on the bus ([`ProcessorInfo`]). Fixed capacity:
//! filling a report does not allocate.

use crate::master::BusStats;
use crate::proxy::{MAX_AXES, MAX_FAULTS};
use bus_protocol::registers::{axis_flags, AxisStatusRegs, ExecResult, Identity};
use bus_protocol::BusError;
use std::time::Instant;

/// A fault the proxy detected. `is_fatal` ones make it hold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// A processor did not answer (or answered garbage) after all retries.
    UnitUnreachable { unit: u8, error: BusError },
    /// A transaction failed once but succeeded on a retry (reported, not fatal).
    BusRecovered { unit: u8, error: BusError },
    /// A processor missed a broadcast (line noise): the step table (its MOVEs and their
    /// release) or a stop. It was sent the same on its own, acknowledged, one transaction
    /// late (reported, not fatal).
    BroadcastRepeated { unit: u8 },
    /// A processor's boot counter changed or it lost its configuration: its state and
    /// position reference are lost.
    UnitRebooted { unit: u8, boot_count: u16 },
    /// A drive alarm is latched.
    AxisAlarm { actuator: usize, code: u16 },
    /// The following error exceeded its limit (overflow).
    FollowingError { actuator: usize },
    /// The member sits on a mechanical limit.
    Limit { actuator: usize },
    /// The drive's watchdog stopped the axis (the bus was quiet too long).
    DriveWatchdog { actuator: usize },
    /// The drive refused the step's command.
    CommandRejected { actuator: usize, result: u16 },
    /// The axis did not apply the step's command.
    CommandNotApplied {
        actuator: usize,
        expected_seq: u16,
        applied_seq: u16,
    },
    /// The encoder moved further than the motor can between two reads.
    EncoderJump {
        actuator: usize,
        jump_pulses: i32,
        allowed_pulses: i32,
    },
    /// Commanded to move for several steps, the encoder did not change.
    Stalled { actuator: usize },
}

impl Fault {
    /// True when the proxy must hold.
    pub fn is_fatal(&self) -> bool {
        !matches!(
            self,
            Fault::BusRecovered { .. } | Fault::BroadcastRepeated { .. }
        )
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Fault::UnitUnreachable { unit, error } => {
                write!(f, "processor {unit} unreachable: {error}")
            }
            Fault::BusRecovered { unit, error } => {
                write!(f, "processor {unit}: recovered on retry after: {error}")
            }
            Fault::BroadcastRepeated { unit } => write!(
                f,
                "processor {unit} missed the broadcast; sent it on its own, one transaction late"
            ),
            Fault::UnitRebooted { unit, boot_count } => write!(
                f,
                "processor {unit} rebooted (boot count {boot_count}): its state and position reference are lost"
            ),
            Fault::AxisAlarm { actuator, code } => {
                write!(f, "actuator {actuator}: drive alarm (code {code})")
            }
            Fault::FollowingError { actuator } => {
                write!(f, "actuator {actuator}: following error beyond its limit (overflow)")
            }
            Fault::Limit { actuator } => write!(f, "actuator {actuator}: on a mechanical limit"),
            Fault::DriveWatchdog { actuator } => {
                write!(f, "actuator {actuator}: stopped by the drive watchdog")
            }
            Fault::CommandRejected { actuator, result } => write!(
                f,
                "actuator {actuator}: command rejected ({})",
                ExecResult::from_code(result).map_or("unknown result", result_name)
            ),
            Fault::CommandNotApplied {
                actuator,
                expected_seq,
                applied_seq,
            } => write!(
                f,
                "actuator {actuator}: command {expected_seq} not applied (last applied {applied_seq})"
            ),
            Fault::EncoderJump {
                actuator,
                jump_pulses,
                allowed_pulses,
            } => write!(
                f,
                "actuator {actuator}: encoder jumped {jump_pulses} pulses (at most {allowed_pulses} possible)"
            ),
            Fault::Stalled { actuator } => {
                write!(f, "actuator {actuator}: commanded to move but not moving")
            }
        }
    }
}

fn result_name(r: ExecResult) -> &'static str {
    match r {
        ExecResult::RejectedAlarm => "alarm latched",
        ExecResult::RejectedParameter => "parameter out of range",
        ExecResult::RejectedCommand => "unknown command",
        ExecResult::RejectedStale => "stale sequence number",
        ExecResult::RejectedMoving => "axis moving",
        ExecResult::RejectedNotConfigured => "processor not configured since boot",
        _ => "not a rejection",
    }
}

/// One axis after a step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AxisReport {
    /// Length from the encoder (valid when `fresh`).
    pub length_m: f64,
    /// Encoder count.
    pub position_pulses: i32,
    /// Target of the step, pulses.
    pub target_pulses: i32,
    /// The drive's status registers.
    pub status: AxisStatusRegs,
    /// Read back in this step.
    pub fresh: bool,
    /// Drive time from this step's release to this read, s (0 when nothing was released):
    /// the processor's own count (its release age) where it has one.
    pub since_release_s: f64,
    /// How much later than the proxy's clock says its processor started the release, drive
    /// time, s (its release age against the proxy's count; 0 without one): a line, adapter
    /// or processor that held the frame up.
    pub release_late_s: f64,
}

impl AxisReport {
    /// Stopped at its target, in position.
    pub fn settled(&self) -> bool {
        self.fresh
            && self.status.flag(axis_flags::IN_POSITION)
            && !self.status.flag(axis_flags::MOVING)
            && self.position_pulses == self.target_pulses
    }
}

/// The outcome of one step.
#[derive(Clone, Debug)]
pub struct StepReport {
    /// The step's sequence number.
    pub seq: u16,
    /// Seconds since the proxy connected, at the step's start.
    pub t_s: f64,
    /// Time the bus cycle took.
    pub bus_cycle_s: f64,
    /// Axes in use.
    pub axis_count: usize,
    pub axes: [AxisReport; MAX_AXES],
    pub faults: heapless::Vec<Fault, MAX_FAULTS>,
    /// Faults that did not fit.
    pub faults_dropped: u32,
    /// The proxy holds (after this step's or an earlier fatal fault).
    pub holding: bool,
    /// The targets were released on the bus in this step.
    pub released: bool,
    /// When the processors started the release (wall clock; a processor that missed the
    /// broadcast started later, see [`AxisReport::since_release_s`]).
    pub released_at: Option<Instant>,
    /// Bus counters since connection.
    pub stats: BusStats,
}

impl StepReport {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            seq: 0,
            t_s: 0.0,
            bus_cycle_s: 0.0,
            axis_count: n,
            axes: [AxisReport::default(); MAX_AXES],
            faults: heapless::Vec::new(),
            faults_dropped: 0,
            holding: false,
            released: false,
            released_at: None,
            stats: BusStats::default(),
        }
    }

    /// The axes in use.
    pub fn axes(&self) -> &[AxisReport] {
        &self.axes[..self.axis_count]
    }

    /// True when a fault in this step makes the proxy hold.
    pub fn has_fatal(&self) -> bool {
        self.faults.iter().any(Fault::is_fatal)
    }

    /// Every axis stopped at its target.
    pub fn all_settled(&self) -> bool {
        self.axes().iter().all(AxisReport::settled)
    }
}

/// What `connect` found on the bus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProcessorInfo {
    pub unit: u8,
    pub identity: Identity,
    pub boot_count: u16,
}
