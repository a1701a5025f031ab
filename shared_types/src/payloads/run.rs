//! The run's own payloads: [`RunInfo`] (what a launched run is: its settings, processes and
//! the emulator faults in force, published by `vgt launch`) and [`FaultRequest`] (a fault for
//! the rig emulator, from `vgt inject` to the launcher, which owns the emulator's input).
//!
//! Text fields are `[u8; N]`: UTF-8, then zero bytes to the end (an empty text is all zero).

use super::*;
use crate::{BusKind, FaultKind, FaultOutcome, RunState};

/// Largest unit id a [`FaultRequest`] may name: two axes per control processor.
pub const MAX_UNITS: u32 = (MAX_AXES / 2) as u32;

/// The text of a text field: its bytes up to the first zero, which must be UTF-8 and be
/// followed by zeros only.
pub fn text_of<'a>(field: &'static str, bytes: &'a [u8]) -> Result<&'a str, ContractError> {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    if bytes[end..].iter().any(|&b| b != 0) {
        return Err(ContractError::BadText { field });
    }
    core::str::from_utf8(&bytes[..end]).map_err(|_| ContractError::BadText { field })
}

/// Writes `text` into a text field (zero padded); a text longer than the field is cut at a
/// character boundary. Returns false when it was cut.
pub fn write_text(field: &mut [u8], text: &str) -> bool {
    field.fill(0);
    let mut end = text.len().min(field.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    field[..end].copy_from_slice(&text.as_bytes()[..end]);
    end == text.len()
}

fn fraction(v: f64) -> bool {
    (0.0..=1.0).contains(&v)
}

/// A whole number (within ±2^53, where `as` is exact; no `f64::fract` in `no_std`).
fn integral(v: f64) -> bool {
    v.abs() < 9.0e15 && (v as i64) as f64 == v
}

// ---------------------------------------------------------------------------------------------
// RunInfo

/// The run judged by the truth where there is one (part of [`RunInfo`]; the launcher's
/// `controller::judge`): the controller's estimate of its docking errors, the truth's (the
/// rig emulator's ground truth), the gap between the model's docking plane and the true
/// one, the fastest true actuator travel over a control step, and the outcome once the run
/// ended. A figure is meaningful only when its bit is set in `known` (else it is zero).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding,
)]
#[type_name("vgt::RunJudgement")]
#[repr(C)]
pub struct RunJudgement {
    /// Which figures are known: [`RunJudgement::ESTIMATE`], [`RunJudgement::TRUTH`],
    /// [`RunJudgement::GAP`], [`RunJudgement::TRUE_SPEED`], [`RunJudgement::GAP_BOUND`].
    pub known: u32,
    /// Explicit padding, zero.
    pub _reserved: u32,
    /// The estimate's docking errors at the newest judged step (largest over the
    /// scenario's ports): centroid to port centre, m, and normal to the port's axis, rad.
    pub estimate_position_m: f64,
    /// See `estimate_position_m`.
    pub estimate_angle_rad: f64,
    /// The truth's errors at the same step, m and rad.
    pub truth_position_m: f64,
    /// See `truth_position_m`.
    pub truth_angle_rad: f64,
    /// The largest gap between the model's docking plane and the truth's so far: between
    /// the centroids, m, and the normals, rad.
    pub gap_position_m: f64,
    /// See `gap_position_m`.
    pub gap_angle_rad: f64,
    /// The same gap at the newest judged step, m.
    pub step_gap_m: f64,
    /// The largest true travel of an actuator over one step, per control period, m/s.
    pub fastest_true_m_per_s: f64,
    /// The scenario's stated model-vs-truth bound (measured on the rig emulator), m: what a
    /// run without a truth can say of its model.
    pub gap_bound_m: f64,
    /// How the run ended, judged by the truth where there is one (text: the controller's
    /// outcome word, e.g. `docked`, `not-docked`); empty while it goes on.
    pub outcome: [u8; 32],
}

impl RunJudgement {
    /// `known`: the estimate's errors.
    pub const ESTIMATE: u32 = 1;
    /// `known`: the truth's errors.
    pub const TRUTH: u32 = 2;
    /// `known`: the model-vs-truth gaps.
    pub const GAP: u32 = 4;
    /// `known`: the fastest true actuator speed.
    pub const TRUE_SPEED: u32 = 8;
    /// `known`: the scenario's stated gap bound.
    pub const GAP_BOUND: u32 = 16;
    const ALL: u32 = 31;

    /// Nothing known yet.
    pub const EMPTY: RunJudgement = RunJudgement {
        known: 0,
        _reserved: 0,
        estimate_position_m: 0.0,
        estimate_angle_rad: 0.0,
        truth_position_m: 0.0,
        truth_angle_rad: 0.0,
        gap_position_m: 0.0,
        gap_angle_rad: 0.0,
        step_gap_m: 0.0,
        fastest_true_m_per_s: 0.0,
        gap_bound_m: 0.0,
        outcome: [0; 32],
    };

    /// Whether the figures of `bit` are known.
    pub const fn has(&self, bit: u32) -> bool {
        self.known & bit != 0
    }

    /// The outcome word (empty while the run goes on).
    pub fn outcome(&self) -> Result<&str, ContractError> {
        text_of("judgement.outcome", &self.outcome)
    }

    fn validate(&self) -> Result<(), ContractError> {
        if self.known & !Self::ALL != 0 {
            return Err(ContractError::UnknownBits {
                field: "judgement.known",
                bits: self.known & !Self::ALL,
            });
        }
        check_reserved("judgement._reserved", self._reserved)?;
        for (field, v) in [
            ("judgement.estimate_position_m", self.estimate_position_m),
            ("judgement.estimate_angle_rad", self.estimate_angle_rad),
            ("judgement.truth_position_m", self.truth_position_m),
            ("judgement.truth_angle_rad", self.truth_angle_rad),
            ("judgement.gap_position_m", self.gap_position_m),
            ("judgement.gap_angle_rad", self.gap_angle_rad),
            ("judgement.step_gap_m", self.step_gap_m),
            ("judgement.fastest_true_m_per_s", self.fastest_true_m_per_s),
            ("judgement.gap_bound_m", self.gap_bound_m),
        ] {
            check_scalar(field, v, non_negative)?;
        }
        self.outcome()?;
        Ok(())
    }
}

/// The rig emulator's faults in force, as the launcher applied them (part of [`RunInfo`]).
/// One-shot faults (alarm, glitch, reboot, garbage) leave no state here; they are counted in
/// [`RunInfo::faults_injected`].
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding,
)]
#[type_name("vgt::EmulatorFaults")]
#[repr(C)]
pub struct EmulatorFaults {
    /// Fraction of replies sent with a corrupted byte, 0..=1.
    pub crc_rate: f64,
    /// Fraction of requests hit by a flipped bit, 0..=1.
    pub noise_rate: f64,
    /// Fraction of requests executed but not answered, 0..=1.
    pub drop_rate: f64,
    /// Fraction of requests answered late, 0..=1.
    pub late_rate: f64,
    /// How late, s (0..=60).
    pub late_delay_s: f64,
    /// Axes that do not move: bit i = axis i.
    pub stuck_axes: u64,
    /// Processors that hear nothing: bit u - 1 = unit u.
    pub silent_units: u32,
    /// Explicit padding, zero.
    pub _reserved: u32,
}

impl EmulatorFaults {
    /// No fault in force.
    pub const fn is_clear(&self) -> bool {
        self.crc_rate == 0.0
            && self.noise_rate == 0.0
            && self.drop_rate == 0.0
            && self.late_rate == 0.0
            && self.stuck_axes == 0
            && self.silent_units == 0
    }

    fn validate(&self) -> Result<(), ContractError> {
        check_scalar("faults.crc_rate", self.crc_rate, fraction)?;
        check_scalar("faults.noise_rate", self.noise_rate, fraction)?;
        check_scalar("faults.drop_rate", self.drop_rate, fraction)?;
        check_scalar("faults.late_rate", self.late_rate, fraction)?;
        check_scalar("faults.late_delay_s", self.late_delay_s, |v| {
            (0.0..=60.0).contains(&v)
        })?;
        check_reserved("faults._reserved", self._reserved)
    }
}

/// What a launched run is: published by `vgt launch` once per control period (history 1, so
/// a tool joining late gets it at once), read by `vgt status` and `vgt inject`.
///
/// `header.step` is the newest actuator-state step the launcher saw.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding)]
#[type_name("vgt::RunInfo")]
#[repr(C)]
pub struct RunInfo {
    /// Header (`payload` = [`PayloadId::RunInfo`]).
    pub header: Header,
    /// The launcher's process id.
    pub launcher_pid: u32,
    /// The [`RunState`] (raw).
    pub state: u32,
    /// Driven axes of the rig: `3..=48`, a multiple of 3.
    pub axis_count: u32,
    /// The [`BusKind`] (raw): the emulator or a real device.
    pub bus_kind: u32,
    /// Line speed of the bus, bits/s (300..=4000000).
    pub baud: u32,
    /// Times the launcher restarted a dead simulator.
    pub simulator_restarts: u32,
    /// The time scale: rig seconds per wall second, > 0.
    pub time_scale: f64,
    /// The rig's control period, s (rig time), > 0.
    pub period_s: f64,
    /// The wall-clock control period, ns (`period_s / time_scale`), > 0: the deadlines of
    /// the run's periodic services are 2 of them.
    pub wall_period_ns: u64,
    /// When the run was launched: `CLOCK_REALTIME`, ns since the Unix epoch.
    pub started_unix_ns: u64,
    /// Process ids of the simulator, the supervisor, the actuator proxy and the rig emulator,
    /// in that order (0: not running, or no emulator).
    pub pids: [u32; 4],
    /// Fault requests the launcher handled (applied or not).
    pub faults_injected: u64,
    /// The last fault request's `header.stamp_ns` (a requester finds its answer by it).
    pub last_fault_stamp_ns: u64,
    /// The last fault request's `origin_pid`.
    pub last_fault_origin_pid: u32,
    /// The [`FaultOutcome`] (raw) of the last fault request; 0 before the first.
    pub last_fault_outcome: u32,
    /// The emulator's faults in force.
    pub faults: EmulatorFaults,
    /// The scenario's name (text).
    pub scenario: [u8; 64],
    /// The rig file as given, made absolute (text); empty: the embedded paper rig.
    pub rig: [u8; 256],
    /// SHA-256 of the rig file's bytes (of the embedded text for the embedded rig).
    pub rig_sha256: [u8; 32],
    /// The serial device of the bus (text): the emulator's pseudo-terminal or the real one.
    pub bus: [u8; 128],
    /// The run log's path (text); empty: none.
    pub record: [u8; 256],
    /// The launcher's software version (text).
    pub software: [u8; 32],
    /// The run judged by the truth where there is one.
    pub judgement: RunJudgement,
    /// Times the launcher restarted a dead supervisor.
    pub supervisor_restarts: u32,
    /// Times the launcher restarted a dead actuator proxy.
    pub proxy_restarts: u32,
}

impl_payload!(RunInfo, RunInfo, "vgt::RunInfo");

impl RunInfo {
    /// A run info in state `starting` with a current-version header and every other field
    /// zero or empty (the time scale, period and baud must still be set to be valid).
    pub const fn new(step: u64, stamp_ns: u64) -> Self {
        Self {
            header: Header::new(PayloadId::RunInfo, step, stamp_ns),
            launcher_pid: 0,
            state: RunState::Starting.raw(),
            axis_count: 0,
            bus_kind: BusKind::Emulator.raw(),
            baud: 0,
            simulator_restarts: 0,
            time_scale: 0.0,
            period_s: 0.0,
            wall_period_ns: 0,
            started_unix_ns: 0,
            pids: [0; 4],
            faults_injected: 0,
            last_fault_stamp_ns: 0,
            last_fault_origin_pid: 0,
            last_fault_outcome: 0,
            faults: EmulatorFaults {
                crc_rate: 0.0,
                noise_rate: 0.0,
                drop_rate: 0.0,
                late_rate: 0.0,
                late_delay_s: 0.0,
                stuck_axes: 0,
                silent_units: 0,
                _reserved: 0,
            },
            scenario: [0; 64],
            rig: [0; 256],
            rig_sha256: [0; 32],
            bus: [0; 128],
            record: [0; 256],
            software: [0; 32],
            judgement: RunJudgement::EMPTY,
            supervisor_restarts: 0,
            proxy_restarts: 0,
        }
    }

    /// The run's state, checked.
    pub const fn state(&self) -> Result<RunState, ContractError> {
        RunState::from_raw(self.state)
    }

    /// The bus kind, checked.
    pub const fn bus_kind(&self) -> Result<BusKind, ContractError> {
        BusKind::from_raw(self.bus_kind)
    }

    /// The last fault request's outcome, checked (`None` before the first).
    pub const fn last_fault_outcome(&self) -> Result<Option<FaultOutcome>, ContractError> {
        if self.last_fault_outcome == 0 {
            return Ok(None);
        }
        match FaultOutcome::from_raw(self.last_fault_outcome) {
            Ok(o) => Ok(Some(o)),
            Err(e) => Err(e),
        }
    }

    /// The scenario's name.
    pub fn scenario(&self) -> Result<&str, ContractError> {
        text_of("scenario", &self.scenario)
    }

    /// The rig file (empty: the embedded paper rig).
    pub fn rig(&self) -> Result<&str, ContractError> {
        text_of("rig", &self.rig)
    }

    /// The bus device.
    pub fn bus(&self) -> Result<&str, ContractError> {
        text_of("bus", &self.bus)
    }

    /// The run log's path (empty: none).
    pub fn record(&self) -> Result<&str, ContractError> {
        text_of("record", &self.record)
    }

    /// The launcher's software version.
    pub fn software(&self) -> Result<&str, ContractError> {
        text_of("software", &self.software)
    }

    fn validate_body(&self) -> Result<(), ContractError> {
        self.state()?;
        check_axis_count(self.axis_count)?;
        self.bus_kind()?;
        if !(300..=4_000_000).contains(&self.baud) {
            return Err(ContractError::CountOutOfRange {
                field: "baud",
                value: self.baud,
                min: 300,
                max: 4_000_000,
            });
        }
        check_scalar("time_scale", self.time_scale, positive)?;
        check_scalar("period_s", self.period_s, positive)?;
        if self.wall_period_ns == 0 {
            return Err(ContractError::OutOfRange {
                field: "wall_period_ns",
                index: 0,
            });
        }
        self.last_fault_outcome()?;
        self.faults.validate()?;
        self.scenario()?;
        self.rig()?;
        self.bus()?;
        self.record()?;
        self.software()?;
        self.judgement.validate()?;
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// FaultRequest

/// A fault for the rig emulator of a launched run (`vgt inject`): the launcher, which owns
/// the emulator's input, applies it and answers in [`RunInfo`] (`last_fault_*`).
///
/// Each kind uses only some fields (below); the others must be zero.
///
/// | kind | `target` | `on` | `rate` | `seconds` | `amount` |
/// |---|---|---|---|---|---|
/// | crc, noise, drop | | | fraction 0..=1 | | |
/// | late | | | fraction 0..=1 | delay 0..=60 s | |
/// | silent | unit 1..=24 | 0 or 1 | | | |
/// | stuck | axis 0..=47 | 0 or 1 | | | |
/// | alarm | axis 0..=47 | | | | |
/// | glitch | axis 0..=47 | | | | pulses, an integer, \|n\| ≤ 1000000 |
/// | reboot | unit 1..=24 | | | down time 0..=60 s | |
/// | garbage | | | | | bytes, an integer 1..=1024 |
/// | clear | | | | | |
///
/// `header.step` is the step the requester last saw (informative).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding)]
#[type_name("vgt::FaultRequest")]
#[repr(C)]
pub struct FaultRequest {
    /// Header (`payload` = [`PayloadId::FaultRequest`]).
    pub header: Header,
    /// The [`FaultKind`] (raw).
    pub kind: u32,
    /// The requesting process' id.
    pub origin_pid: u32,
    /// The axis index or unit id the fault hits.
    pub target: u32,
    /// 1: the fault on, 0: off (silent, stuck).
    pub on: u32,
    /// A fraction of frames, 0..=1.
    pub rate: f64,
    /// A duration, s.
    pub seconds: f64,
    /// A count: encoder pulses (signed) or bytes.
    pub amount: f64,
}

impl_payload!(FaultRequest, FaultRequest, "vgt::FaultRequest");

impl FaultRequest {
    /// A request of `kind` with every parameter zero and a current-version header.
    pub const fn new(step: u64, stamp_ns: u64, kind: FaultKind, origin_pid: u32) -> Self {
        Self {
            header: Header::new(PayloadId::FaultRequest, step, stamp_ns),
            kind: kind.raw(),
            origin_pid,
            target: 0,
            on: 0,
            rate: 0.0,
            seconds: 0.0,
            amount: 0.0,
        }
    }

    /// The kind, checked.
    pub const fn kind(&self) -> Result<FaultKind, ContractError> {
        FaultKind::from_raw(self.kind)
    }

    fn validate_body(&self) -> Result<(), ContractError> {
        use FaultKind::*;
        let kind = self.kind()?;
        let uses_rate = matches!(kind, Crc | Noise | Drop | Late);
        let uses_seconds = matches!(kind, Late | Reboot);
        let uses_on = matches!(kind, Silent | Stuck);
        check_scalar("rate", self.rate, |v| {
            if uses_rate {
                fraction(v)
            } else {
                v == 0.0
            }
        })?;
        check_scalar("seconds", self.seconds, |v| {
            if uses_seconds {
                (0.0..=60.0).contains(&v)
            } else {
                v == 0.0
            }
        })?;
        check_scalar("amount", self.amount, |v| match kind {
            Glitch => integral(v) && v.abs() <= 1e6,
            Garbage => integral(v) && (1.0..=1024.0).contains(&v),
            _ => v == 0.0,
        })?;
        if self.on > 1 || (!uses_on && self.on != 0) {
            return Err(ContractError::OutOfRange {
                field: "on",
                index: 0,
            });
        }
        let target_ok = match kind {
            Silent | Reboot => (1..=MAX_UNITS).contains(&self.target),
            Stuck | Alarm | Glitch => self.target < MAX_AXES as u32,
            _ => self.target == 0,
        };
        if !target_ok {
            return Err(ContractError::OutOfRange {
                field: "target",
                index: 0,
            });
        }
        Ok(())
    }
}

assert_layout!(EmulatorFaults, size = 56, align = 8, {
    crc_rate @ 0, noise_rate @ 8, drop_rate @ 16, late_rate @ 24, late_delay_s @ 32,
    stuck_axes @ 40, silent_units @ 48, _reserved @ 52,
});
assert_layout!(RunJudgement, size = 112, align = 8, {
    known @ 0, _reserved @ 4, estimate_position_m @ 8, estimate_angle_rad @ 16,
    truth_position_m @ 24, truth_angle_rad @ 32, gap_position_m @ 40, gap_angle_rad @ 48,
    step_gap_m @ 56, fastest_true_m_per_s @ 64, gap_bound_m @ 72, outcome @ 80,
});
assert_layout!(RunInfo, size = 1072, align = 8, {
    header @ 0, launcher_pid @ 32, state @ 36, axis_count @ 40, bus_kind @ 44, baud @ 48,
    simulator_restarts @ 52, time_scale @ 56, period_s @ 64, wall_period_ns @ 72,
    started_unix_ns @ 80, pids @ 88, faults_injected @ 104, last_fault_stamp_ns @ 112,
    last_fault_origin_pid @ 120, last_fault_outcome @ 124, faults @ 128, scenario @ 184,
    rig @ 248, rig_sha256 @ 504, bus @ 536, record @ 664, software @ 920, judgement @ 952,
    supervisor_restarts @ 1064, proxy_restarts @ 1068,
});
assert_layout!(FaultRequest, size = 72, align = 8, {
    header @ 0, kind @ 32, origin_pid @ 36, target @ 40, on @ 44, rate @ 48, seconds @ 56,
    amount @ 64,
});
