//! The payloads: fixed-size, `#[repr(C)]`, no pointers, no implicit padding.
//!
//! Conventions shared by every payload:
//! - SI units, carried in the field names (`_m`, `_mps`, `_s`, `_ns`);
//! - arrays are sized for [`MAX_AXES`] / [`MAX_NODES`]; a count field says how many entries are
//!   used; the unused entries must be zero (so a stale value can never be mistaken for data);
//! - enums and bit sets are raw `u32`, decoded with checked conversions;
//! - `_reserved*` fields are explicit padding and must be zero;
//! - native endianness (little-endian on every supported host), natural alignment.

use core::fmt::Debug;

use iceoryx2_bb_derive_macros::{PlainOldDataWithoutPadding, ZeroCopySend, Zeroable};
use iceoryx2_bb_elementary_traits::plain_old_data_without_padding::PlainOldDataWithoutPadding;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zeroable::Zeroable;

use crate::{
    AxisStatus, ContractError, ControlCommand, Header, PayloadId, Reasons, RunOutcome,
    ScenarioStage, ServiceId, SupervisorMode, VerdictKind, AXES_PER_BAY, MAX_AXES, MAX_BAYS,
    MAX_NODES, NODES_PER_PLANE,
};

/// Number of task-space error components in [`JointRates::task_error`]: the docking plane
/// centroid's position error (x, y, z in m, port frame) and the normal's angle errors
/// (φ, θ in rad, `docs/model.md`, Eq. 24).
pub const TASK_DIM: usize = 5;

/// What every payload type provides.
pub trait Payload:
    Copy + Debug + ZeroCopySend + Zeroable + PlainOldDataWithoutPadding + 'static
{
    /// The id in its header.
    const ID: PayloadId;
    /// The publish-subscribe service that carries it.
    const SERVICE: ServiceId;
    /// The iceoryx2 type name (the `#[type_name]` of its `ZeroCopySend` derive); another
    /// language's mirror must announce exactly this name.
    const TYPE_NAME: &'static str;

    /// The header.
    fn header(&self) -> &Header;
    /// The header, mutable.
    fn header_mut(&mut self) -> &mut Header;
    /// Checks every contract rule; a payload read from shared memory must pass before use.
    fn validate(&self) -> Result<(), ContractError>;
}

// ---------------------------------------------------------------------------------------------
// validation helpers

fn check_count(
    field: &'static str,
    value: u32,
    min: u32,
    max: u32,
    multiple_of: u32,
) -> Result<usize, ContractError> {
    if value < min || value > max || !value.is_multiple_of(multiple_of) {
        return Err(ContractError::CountOutOfRange {
            field,
            value,
            min,
            max,
        });
    }
    Ok(value as usize)
}

/// Used entries (`..count`) finite and accepted by `ok`; unused entries exactly zero.
fn check_f64s(
    field: &'static str,
    values: &[f64],
    count: usize,
    ok: impl Fn(f64) -> bool,
) -> Result<(), ContractError> {
    for (i, &v) in values.iter().enumerate() {
        let index = i as u32;
        if !v.is_finite() {
            return Err(ContractError::NotFinite { field, index });
        }
        if i < count {
            if !ok(v) {
                return Err(ContractError::OutOfRange { field, index });
            }
        } else if v != 0.0 {
            return Err(ContractError::UnusedNotZero { field, index });
        }
    }
    Ok(())
}

fn check_scalar(
    field: &'static str,
    value: f64,
    ok: impl Fn(f64) -> bool,
) -> Result<(), ContractError> {
    if !value.is_finite() {
        return Err(ContractError::NotFinite { field, index: 0 });
    }
    if !ok(value) {
        return Err(ContractError::OutOfRange { field, index: 0 });
    }
    Ok(())
}

fn check_reserved(field: &'static str, value: u32) -> Result<(), ContractError> {
    if value != 0 {
        return Err(ContractError::ReservedNotZero { field });
    }
    Ok(())
}

fn any(_: f64) -> bool {
    true
}

fn positive(v: f64) -> bool {
    v > 0.0
}

fn non_negative(v: f64) -> bool {
    v >= 0.0
}

fn check_axis_count(value: u32) -> Result<usize, ContractError> {
    check_count(
        "axis_count",
        value,
        AXES_PER_BAY as u32,
        MAX_AXES as u32,
        AXES_PER_BAY as u32,
    )
}

fn clamp_count(count: u32, max: usize) -> usize {
    (count as usize).min(max)
}

macro_rules! impl_payload {
    ($ty:ident, $id:ident, $name:literal) => {
        impl Payload for $ty {
            const ID: PayloadId = PayloadId::$id;
            const SERVICE: ServiceId = ServiceId::$id;
            const TYPE_NAME: &'static str = $name;

            fn header(&self) -> &Header {
                &self.header
            }

            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }

            fn validate(&self) -> Result<(), ContractError> {
                self.header.validate(PayloadId::$id)?;
                self.validate_body()
            }
        }
    };
}

// ---------------------------------------------------------------------------------------------
// ActuatorState

/// Serial bus health counters (since the proxy started), part of [`ActuatorState`].
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding,
)]
#[type_name("vgt::BusHealth")]
#[repr(C)]
pub struct BusHealth {
    /// Request frames sent to the control processors.
    pub frames_sent: u64,
    /// Valid reply frames received.
    pub frames_received: u64,
    /// Replies dropped for a bad CRC/checksum.
    pub crc_errors: u64,
    /// Requests that got no reply in time.
    pub timeouts: u64,
    /// Requests sent again after an error.
    pub retries: u64,
    /// The longest request-to-reply time seen, ns.
    pub max_round_trip_ns: u64,
}

/// The actuator proxy's step counters (since it joined the run, this step included), part of
/// [`ActuatorState`]: the process that executes the commands says how many it executed, held
/// and missed.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding,
)]
#[type_name("vgt::StepCounters")]
#[repr(C)]
pub struct StepCounters {
    /// Steps run (executed + held).
    pub steps: u64,
    /// Steps whose approved command was executed on the bus.
    pub executed: u64,
    /// Steps held (no approval for the step, a latch, a refused command).
    pub held: u64,
    /// Hold episodes (runs of held steps), at most `held`.
    pub hold_episodes: u64,
    /// Missed deadlines: steps after the first that held because no verdict for them had
    /// arrived by their boundary (at most `held`).
    pub missed_deadlines: u64,
    /// Steps that ended after the next step's boundary (the proxy's own deadline).
    pub overruns: u64,
    /// Boundaries passed entirely without a step (the host stalled).
    pub skipped: u64,
    /// The longest bus cycle so far, ns.
    pub max_bus_cycle_ns: u64,
    /// This step's bus cycle, ns (at most `max_bus_cycle_ns`).
    pub bus_cycle_ns: u64,
}

/// The summary line's words: `steps 700: executed 698, held 2 (1 episodes), missed deadlines
/// 1, overruns 0, skipped 0, longest bus cycle 43.7 ms`.
impl core::fmt::Display for StepCounters {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "steps {}: executed {}, held {} ({} episodes), missed deadlines {}, overruns {}, skipped {}, longest bus cycle {:.1} ms",
            self.steps,
            self.executed,
            self.held,
            self.hold_episodes,
            self.missed_deadlines,
            self.overruns,
            self.skipped,
            self.max_bus_cycle_ns as f64 / 1e6
        )
    }
}

impl StepCounters {
    fn validate(&self) -> Result<(), ContractError> {
        if self.executed.checked_add(self.held) != Some(self.steps) {
            return Err(ContractError::Inconsistent {
                what: "executed + held steps is not the step count",
            });
        }
        if self.hold_episodes > self.held
            || self.missed_deadlines > self.held
            || self.bus_cycle_ns > self.max_bus_cycle_ns
        {
            return Err(ContractError::Inconsistent {
                what: "more hold episodes or missed deadlines than held steps, or a bus cycle above the longest",
            });
        }
        Ok(())
    }
}

/// The measured actuator state, published by the actuator proxy once per step, with what it
/// executed in that step and what it has latched.
///
/// `header.step` is the step being executed when the lengths were read.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding)]
#[type_name("vgt::ActuatorState")]
#[repr(C)]
pub struct ActuatorState {
    /// Header (`payload` = [`PayloadId::ActuatorState`]).
    pub header: Header,
    /// Driven axes in use: 3 per bay, `3..=48`, a multiple of 3.
    pub axis_count: u32,
    /// What the proxy has latched ([`Reasons`] bits, raw): `bus_fault` / `axis_fault` (plus
    /// `following_error`) for a bus or drive fault, `operator_estop` for an emergency stop;
    /// empty when nothing is. Cleared by a reset (or, for a line outage or a drive watchdog
    /// stop, by itself).
    pub latched: u32,
    /// `header.sequence` of the supervisor's verdict executed in this step; 0 when the axes
    /// held.
    pub executed_verdict: u64,
    /// Verdict samples the proxy refused since it started because they did not come from
    /// the supervisor it is bound to.
    pub foreign_verdicts: u64,
    /// Measured actuator (active batten) lengths in m, axis order `3 (k-1) + j` for actuator
    /// j of bay k (`docs/model.md`); positive.
    pub lengths_m: [f64; MAX_AXES],
    /// The rates the proxy released in this step, m/s (the executed verdict's); all zero
    /// when it held. The simulator predicts from these, not from any verdict.
    pub executed_rates_mps: [f64; MAX_AXES],
    /// Per-axis [`AxisStatus`] bits (raw).
    pub axis_status: [u32; MAX_AXES],
    /// Bus health counters.
    pub bus: BusHealth,
    /// The proxy's step counters.
    pub counters: StepCounters,
    /// Drive time from the step's boundary (the instant `lengths_m` are of) to the
    /// release of its motion, s, ≥ 0; 0 when nothing was released (contract 3, appended).
    /// The rig emulator samples its truth at the release: this is how far back to refer it.
    pub release_lead_s: f64,
}

impl_payload!(ActuatorState, ActuatorState, "vgt::ActuatorState");

impl ActuatorState {
    /// A zeroed state for `axis_count` axes with a current-version header.
    pub const fn new(step: u64, stamp_ns: u64, axis_count: u32) -> Self {
        Self {
            header: Header::new(PayloadId::ActuatorState, step, stamp_ns),
            axis_count,
            latched: 0,
            executed_verdict: 0,
            foreign_verdicts: 0,
            lengths_m: [0.0; MAX_AXES],
            executed_rates_mps: [0.0; MAX_AXES],
            axis_status: [0; MAX_AXES],
            bus: BusHealth {
                frames_sent: 0,
                frames_received: 0,
                crc_errors: 0,
                timeouts: 0,
                retries: 0,
                max_round_trip_ns: 0,
            },
            counters: StepCounters {
                steps: 0,
                executed: 0,
                held: 0,
                hold_episodes: 0,
                missed_deadlines: 0,
                overruns: 0,
                skipped: 0,
                max_bus_cycle_ns: 0,
                bus_cycle_ns: 0,
            },
            release_lead_s: 0.0,
        }
    }

    /// The used lengths (clamped to the array even if `axis_count` is bad).
    pub fn lengths(&self) -> &[f64] {
        &self.lengths_m[..clamp_count(self.axis_count, MAX_AXES)]
    }

    /// The used executed rates (clamped).
    pub fn executed_rates(&self) -> &[f64] {
        &self.executed_rates_mps[..clamp_count(self.axis_count, MAX_AXES)]
    }

    /// What the proxy has latched, checked.
    pub const fn latched(&self) -> Result<Reasons, ContractError> {
        Reasons::from_raw(self.latched)
    }

    /// The status of axis `i`, checked.
    pub fn status(&self, i: usize) -> Result<AxisStatus, ContractError> {
        match self.axis_status.get(i) {
            Some(&raw) => AxisStatus::from_raw(raw),
            None => Err(ContractError::CountOutOfRange {
                field: "axis_status",
                value: i as u32,
                min: 0,
                max: MAX_AXES as u32 - 1,
            }),
        }
    }

    fn validate_body(&self) -> Result<(), ContractError> {
        let n = check_axis_count(self.axis_count)?;
        self.latched()?;
        check_f64s("lengths_m", &self.lengths_m, n, positive)?;
        check_f64s("executed_rates_mps", &self.executed_rates_mps, n, any)?;
        if self.executed_verdict == 0 && self.executed_rates_mps.iter().any(|&r| r != 0.0) {
            return Err(ContractError::Inconsistent {
                what: "executed rates without an executed verdict",
            });
        }
        for (i, &raw) in self.axis_status.iter().enumerate() {
            AxisStatus::from_raw(raw)?;
            if i >= n && raw != 0 {
                return Err(ContractError::UnusedNotZero {
                    field: "axis_status",
                    index: i as u32,
                });
            }
        }
        check_scalar("release_lead_s", self.release_lead_s, non_negative)?;
        self.counters.validate()
    }
}

// ---------------------------------------------------------------------------------------------
// JointRates

/// The next step's joint rates, published by the simulator one step ahead of execution.
///
/// `header.step` is the step the rates are for (k + 1 while step k executes).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding)]
#[type_name("vgt::JointRates")]
#[repr(C)]
pub struct JointRates {
    /// Header (`payload` = [`PayloadId::JointRates`]).
    pub header: Header,
    /// Driven axes in use: `3..=48`, a multiple of 3.
    pub axis_count: u32,
    /// The scenario's [`ScenarioStage`] (raw).
    pub stage: u32,
    /// The [`ActuatorState`] step the rates were computed from (at most `header.step`).
    pub source_step: u64,
    /// The duration of the step the rates are for, s (> 0).
    pub period_s: f64,
    /// Commanded actuator rates, m/s.
    pub rates_mps: [f64; MAX_AXES],
    /// The lengths the rates lead to at the end of the step, m (positive).
    pub predicted_lengths_m: [f64; MAX_AXES],
    /// Task-space error: docking plane centroid position error x, y, z (m) and normal angle
    /// errors φ, θ (rad), in the docking port's frame.
    pub task_error: [f64; TASK_DIM],
    /// Smallest singular value of the task Jacobian (≥ 0).
    pub sigma_min_task: f64,
    /// Smallest singular value of the task's fixed-base Jacobian (free endplane held), whose
    /// rank loss is a kinematic singularity (≥ 0).
    pub sigma_min_jd: f64,
    /// Manipulability `sqrt(det(J Jᵀ))` of the task Jacobian (≥ 0).
    pub manipulability: f64,
}

impl_payload!(JointRates, JointRates, "vgt::JointRates");

impl JointRates {
    /// Zero rates for `axis_count` axes with a current-version header, stage idle.
    pub const fn new(step: u64, stamp_ns: u64, axis_count: u32) -> Self {
        Self {
            header: Header::new(PayloadId::JointRates, step, stamp_ns),
            axis_count,
            stage: ScenarioStage::Idle.raw(),
            source_step: 0,
            period_s: 0.0,
            rates_mps: [0.0; MAX_AXES],
            predicted_lengths_m: [0.0; MAX_AXES],
            task_error: [0.0; TASK_DIM],
            sigma_min_task: 0.0,
            sigma_min_jd: 0.0,
            manipulability: 0.0,
        }
    }

    /// The scenario stage, checked.
    pub const fn stage(&self) -> Result<ScenarioStage, ContractError> {
        ScenarioStage::from_raw(self.stage)
    }

    /// The used rates (clamped).
    pub fn rates(&self) -> &[f64] {
        &self.rates_mps[..clamp_count(self.axis_count, MAX_AXES)]
    }

    /// The used predicted lengths (clamped).
    pub fn predicted_lengths(&self) -> &[f64] {
        &self.predicted_lengths_m[..clamp_count(self.axis_count, MAX_AXES)]
    }

    fn validate_body(&self) -> Result<(), ContractError> {
        let n = check_axis_count(self.axis_count)?;
        self.stage()?;
        if self.source_step > self.header.step {
            return Err(ContractError::Inconsistent {
                what: "source_step is after the step the rates are for",
            });
        }
        check_scalar("period_s", self.period_s, positive)?;
        check_f64s("rates_mps", &self.rates_mps, n, any)?;
        check_f64s(
            "predicted_lengths_m",
            &self.predicted_lengths_m,
            n,
            positive,
        )?;
        check_f64s("task_error", &self.task_error, TASK_DIM, any)?;
        check_scalar("sigma_min_task", self.sigma_min_task, non_negative)?;
        check_scalar("sigma_min_jd", self.sigma_min_jd, non_negative)?;
        check_scalar("manipulability", self.manipulability, non_negative)?;
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Verdict

/// The supervisor's verdict on one step's command, the only thing the proxy executes.
///
/// `header.step` is the step the verdict is for (the judged [`JointRates`]' step).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding)]
#[type_name("vgt::Verdict")]
#[repr(C)]
pub struct Verdict {
    /// Header (`payload` = [`PayloadId::Verdict`]).
    pub header: Header,
    /// The [`VerdictKind`] (raw).
    pub kind: u32,
    /// [`Reasons`] bits (raw): empty for approved, non-empty otherwise.
    pub reasons: u32,
    /// Driven axes in use: `3..=48`, a multiple of 3.
    pub axis_count: u32,
    /// Explicit padding, zero.
    pub _reserved: u32,
    /// `header.sequence` of the judged [`JointRates`] sample (0 if none arrived).
    pub command_sequence: u64,
    /// The factor applied to the commanded rates: 1 approved, (0, 1) scaled, 0 held/e-stop.
    pub scale: f64,
    /// The approved rates, m/s (the commanded ones times `scale`; zero when held or stopped).
    pub rates_mps: [f64; MAX_AXES],
}

impl_payload!(Verdict, Verdict, "vgt::Verdict");

impl Verdict {
    /// A zero-rate verdict of `kind` for `axis_count` axes with a current-version header.
    /// `scale` is 1 for approved, 0 otherwise (set it for a scaled verdict).
    pub const fn new(
        step: u64,
        stamp_ns: u64,
        axis_count: u32,
        kind: VerdictKind,
        reasons: Reasons,
    ) -> Self {
        Self {
            header: Header::new(PayloadId::Verdict, step, stamp_ns),
            kind: kind.raw(),
            reasons: reasons.bits(),
            axis_count,
            _reserved: 0,
            command_sequence: 0,
            scale: match kind {
                VerdictKind::Approved => 1.0,
                _ => 0.0,
            },
            rates_mps: [0.0; MAX_AXES],
        }
    }

    /// The verdict's kind, checked.
    pub const fn kind(&self) -> Result<VerdictKind, ContractError> {
        VerdictKind::from_raw(self.kind)
    }

    /// The reasons, checked.
    pub const fn reasons(&self) -> Result<Reasons, ContractError> {
        Reasons::from_raw(self.reasons)
    }

    /// The used approved rates (clamped).
    pub fn rates(&self) -> &[f64] {
        &self.rates_mps[..clamp_count(self.axis_count, MAX_AXES)]
    }

    fn validate_body(&self) -> Result<(), ContractError> {
        let kind = self.kind()?;
        let reasons = self.reasons()?;
        let n = check_axis_count(self.axis_count)?;
        check_reserved("_reserved", self._reserved)?;
        check_scalar("scale", self.scale, |s| (0.0..=1.0).contains(&s))?;
        check_f64s("rates_mps", &self.rates_mps, n, any)?;
        match kind {
            VerdictKind::Approved => {
                if self.scale != 1.0 {
                    return Err(ContractError::Inconsistent {
                        what: "an approved verdict must have scale 1",
                    });
                }
                if !reasons.is_empty() {
                    return Err(ContractError::Inconsistent {
                        what: "an approved verdict must have no reasons",
                    });
                }
            }
            VerdictKind::Scaled => {
                if !(self.scale > 0.0 && self.scale < 1.0) {
                    return Err(ContractError::Inconsistent {
                        what: "a scaled verdict must have 0 < scale < 1",
                    });
                }
                if reasons.is_empty() {
                    return Err(ContractError::Inconsistent {
                        what: "a scaled verdict must say why",
                    });
                }
            }
            VerdictKind::Held | VerdictKind::EmergencyStop => {
                if self.scale != 0.0 {
                    return Err(ContractError::Inconsistent {
                        what: "a held or emergency-stop verdict must have scale 0",
                    });
                }
                if self.rates_mps.iter().any(|&r| r != 0.0) {
                    return Err(ContractError::Inconsistent {
                        what: "a held or emergency-stop verdict must have zero rates",
                    });
                }
                if reasons.is_empty() {
                    return Err(ContractError::Inconsistent {
                        what: "a held or emergency-stop verdict must say why",
                    });
                }
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// SupervisorStatus

/// The supervisor's mode, latched faults and counters, published once per step (`vgt status`).
///
/// `header.step` is the last step the supervisor gave a verdict for.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding)]
#[type_name("vgt::SupervisorStatus")]
#[repr(C)]
pub struct SupervisorStatus {
    /// Header (`payload` = [`PayloadId::SupervisorStatus`]).
    pub header: Header,
    /// The [`SupervisorMode`] (raw).
    pub mode: u32,
    /// Every latch of the run, [`Reasons`] bits (raw): the supervisor's own (cleared only by
    /// a reset) and the proxy's (`proxy_latched`).
    pub latched_faults: u32,
    /// The last verdict's [`Reasons`] bits (raw).
    pub last_reasons: u32,
    /// The part of `latched_faults` that the actuator proxy latched (as its latest state
    /// says), [`Reasons`] bits (raw); it clears when the proxy's latch does.
    pub proxy_latched: u32,
    /// Commands checked.
    pub commands_checked: u64,
    /// Verdicts approved.
    pub approved: u64,
    /// Verdicts scaled.
    pub scaled: u64,
    /// Verdicts held.
    pub held: u64,
    /// Emergency stops latched.
    pub emergency_stops: u64,
    /// Deadlines the simulator missed (no joint rates in time).
    pub missed_deadlines_simulator: u64,
    /// Deadlines the actuator proxy missed (no actuator state in time).
    pub missed_deadlines_proxy: u64,
    /// Samples rejected by validation (contract violations).
    pub contract_violations: u64,
    /// Resets accepted.
    pub resets: u64,
    /// Samples the supervisor refused because they did not come from the process of the role
    /// (commands not from its simulator, states not from its proxy).
    pub foreign_samples: u64,
    /// Verdicts the proxy refused as foreign, as its latest state says.
    pub proxy_foreign_verdicts: u64,
}

impl_payload!(SupervisorStatus, SupervisorStatus, "vgt::SupervisorStatus");

impl SupervisorStatus {
    /// Zero counters in `mode` with a current-version header.
    pub const fn new(step: u64, stamp_ns: u64, mode: SupervisorMode) -> Self {
        Self {
            header: Header::new(PayloadId::SupervisorStatus, step, stamp_ns),
            mode: mode.raw(),
            latched_faults: 0,
            last_reasons: 0,
            proxy_latched: 0,
            commands_checked: 0,
            approved: 0,
            scaled: 0,
            held: 0,
            emergency_stops: 0,
            missed_deadlines_simulator: 0,
            missed_deadlines_proxy: 0,
            contract_violations: 0,
            resets: 0,
            foreign_samples: 0,
            proxy_foreign_verdicts: 0,
        }
    }

    /// The mode, checked.
    pub const fn mode(&self) -> Result<SupervisorMode, ContractError> {
        SupervisorMode::from_raw(self.mode)
    }

    /// The latched faults, checked.
    pub const fn latched_faults(&self) -> Result<Reasons, ContractError> {
        Reasons::from_raw(self.latched_faults)
    }

    /// The last verdict's reasons, checked.
    pub const fn last_reasons(&self) -> Result<Reasons, ContractError> {
        Reasons::from_raw(self.last_reasons)
    }

    /// The proxy's part of the latched faults, checked.
    pub const fn proxy_latched(&self) -> Result<Reasons, ContractError> {
        Reasons::from_raw(self.proxy_latched)
    }

    /// Missed deadlines of both peers.
    pub const fn missed_deadlines(&self) -> u64 {
        self.missed_deadlines_simulator
            .saturating_add(self.missed_deadlines_proxy)
    }

    fn validate_body(&self) -> Result<(), ContractError> {
        let mode = self.mode()?;
        let latched = self.latched_faults()?;
        self.last_reasons()?;
        if !latched.contains(self.proxy_latched()?) {
            return Err(ContractError::Inconsistent {
                what: "the proxy's latch is not among the latched faults",
            });
        }
        if mode == SupervisorMode::EmergencyStop && latched.is_empty() {
            return Err(ContractError::Inconsistent {
                what: "emergency-stop mode without a latched fault",
            });
        }
        let verdicts = self
            .approved
            .checked_add(self.scaled)
            .and_then(|v| v.checked_add(self.held));
        match verdicts {
            Some(v) if v <= self.commands_checked => Ok(()),
            _ => Err(ContractError::Inconsistent {
                what: "more approved + scaled + held verdicts than commands checked",
            }),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// GroundTruth

/// The emulator's true state of the free-floating structure, published once per emulator step.
///
/// `header.step` is the emulator's step counter.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding)]
#[type_name("vgt::GroundTruth")]
#[repr(C)]
pub struct GroundTruth {
    /// Header (`payload` = [`PayloadId::GroundTruth`]).
    pub header: Header,
    /// Nodes in use: `3 (2 N + 1)` for N = 1..=16 bays, i.e. 9, 15, ..., 99.
    pub node_count: u32,
    /// Explicit padding, zero.
    pub _reserved: u32,
    /// Emulated time since the run's start, s (≥ 0).
    pub time_s: f64,
    /// Node positions in the inertial frame, m: node j of plane p at index `3 p + j`.
    pub nodes_m: [[f64; 3]; MAX_NODES],
}

impl_payload!(GroundTruth, GroundTruth, "vgt::GroundTruth");

impl GroundTruth {
    /// All nodes at the origin for `node_count` nodes with a current-version header.
    pub const fn new(step: u64, stamp_ns: u64, node_count: u32) -> Self {
        Self {
            header: Header::new(PayloadId::GroundTruth, step, stamp_ns),
            node_count,
            _reserved: 0,
            time_s: 0.0,
            nodes_m: [[0.0; 3]; MAX_NODES],
        }
    }

    /// The used node positions (clamped).
    pub fn nodes(&self) -> &[[f64; 3]] {
        &self.nodes_m[..clamp_count(self.node_count, MAX_NODES)]
    }

    /// The number of bays `node_count` stands for, if valid.
    pub const fn bays(&self) -> Option<usize> {
        let n = self.node_count as usize;
        let per_plane = NODES_PER_PLANE;
        if !n.is_multiple_of(per_plane) {
            return None;
        }
        let planes = n / per_plane;
        if planes < 3 || planes.is_multiple_of(2) {
            return None;
        }
        let bays = (planes - 1) / 2;
        if bays > MAX_BAYS {
            None
        } else {
            Some(bays)
        }
    }

    fn validate_body(&self) -> Result<(), ContractError> {
        let n = match self.bays() {
            Some(bays) => crate::nodes_for_bays(bays),
            None => {
                return Err(ContractError::CountOutOfRange {
                    field: "node_count",
                    value: self.node_count,
                    min: crate::nodes_for_bays(1) as u32,
                    max: MAX_NODES as u32,
                });
            }
        };
        check_reserved("_reserved", self._reserved)?;
        check_scalar("time_s", self.time_s, non_negative)?;
        check_f64s("nodes_m", self.nodes_m.as_flattened(), 3 * n, any)
    }
}

// ---------------------------------------------------------------------------------------------
// Control

/// A request to the trio (`vgt reset`, an operator's emergency stop, shutdown).
///
/// `header.step` is the step the requester last saw (informative).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding)]
#[type_name("vgt::Control")]
#[repr(C)]
pub struct Control {
    /// Header (`payload` = [`PayloadId::Control`]).
    pub header: Header,
    /// The [`ControlCommand`] (raw).
    pub command: u32,
    /// The requesting process' id (informative, for logs).
    pub origin_pid: u32,
    /// Why ([`Reasons`] bits, raw): for a shutdown that ends the run on a fault, the fault
    /// (e.g. `latch_timeout` + the latch's reasons); 0 for an operator's request.
    pub reasons: u32,
    /// Explicit padding, zero.
    pub _reserved: u32,
}

impl_payload!(Control, Control, "vgt::Control");

impl Control {
    /// A request with a current-version header.
    pub const fn new(step: u64, stamp_ns: u64, command: ControlCommand, origin_pid: u32) -> Self {
        Self {
            header: Header::new(PayloadId::Control, step, stamp_ns),
            command: command.raw(),
            origin_pid,
            reasons: 0,
            _reserved: 0,
        }
    }

    /// The reasons, checked.
    pub const fn reasons(&self) -> Result<Reasons, ContractError> {
        Reasons::from_raw(self.reasons)
    }

    /// The command, checked.
    pub const fn command(&self) -> Result<ControlCommand, ContractError> {
        ControlCommand::from_raw(self.command)
    }

    fn validate_body(&self) -> Result<(), ContractError> {
        self.command()?;
        self.reasons()?;
        check_reserved("_reserved", self._reserved)
    }
}

// ---------------------------------------------------------------------------------------------
// SimulatorCheckpoint

/// What a restarted simulator needs to go on where the last one stopped: the controller's
/// model of the structure (lengths and the free endplane's attitude estimate, which no
/// sensor measures) and its progress through the scenario. Kept on the blackboard
/// [`ServiceId::SimulatorCheckpoint`], written after every step.
///
/// `header.step` is the actuator state step the model was last advanced from.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding)]
#[type_name("vgt::SimulatorCheckpoint")]
#[repr(C)]
pub struct SimulatorCheckpoint {
    /// Header (`payload` = [`PayloadId::SimulatorCheckpoint`]).
    pub header: Header,
    /// Driven axes in use: `3..=48`, a multiple of 3.
    pub axis_count: u32,
    /// The scenario's [`ScenarioStage`] (raw): approach, docking, docked or aborted.
    pub stage: u32,
    /// Which scenario (a hash of its name and file, `simulator`): a checkpoint of another
    /// scenario is never resumed.
    pub scenario_id: u64,
    /// Control steps the controller has planned (its clock: `steps x period_s`).
    pub controller_steps: u64,
    /// Consecutive stage-2 steps below the scenario's singular threshold.
    pub singular_steps: u32,
    /// How the scenario ended ([`RunOutcome`], raw); 0 while it runs.
    pub outcome: u32,
    /// The free endplane's attitude estimate, a unit quaternion (w, x, y, z).
    pub attitude: [f64; 4],
    /// The structure's centre of mass in the inertial frame, m (fixed since the start).
    pub centre_m: [f64; 3],
    /// The best error metric so far (m + rad); `f64::MAX` before the first.
    pub progress_best: f64,
    /// When it was reached, s of controller time.
    pub progress_at_s: f64,
    /// The lengths the model stands at, m (positive).
    pub model_lengths_m: [f64; MAX_AXES],
    /// The lengths the scenario started from, m (positive): the resumed controller plans
    /// and holds exactly what the first one did from them.
    pub start_lengths_m: [f64; MAX_AXES],
    /// Stage 1's leg under way: its swimming loops' corners (four a loop), then the
    /// approach (contract 3, appended).
    pub approach_leg: u32,
    /// Zero.
    pub _reserved: u32,
}

impl_payload!(
    SimulatorCheckpoint,
    SimulatorCheckpoint,
    "vgt::SimulatorCheckpoint"
);

impl SimulatorCheckpoint {
    /// An empty checkpoint (what the blackboard holds before the first step): version 0, so
    /// it never validates.
    pub const EMPTY: Self = Self {
        header: Header {
            version: 0,
            payload: 0,
            sequence: 0,
            step: 0,
            stamp_ns: 0,
        },
        axis_count: 0,
        stage: 0,
        scenario_id: 0,
        controller_steps: 0,
        singular_steps: 0,
        outcome: 0,
        attitude: [0.0; 4],
        centre_m: [0.0; 3],
        progress_best: 0.0,
        progress_at_s: 0.0,
        model_lengths_m: [0.0; MAX_AXES],
        start_lengths_m: [0.0; MAX_AXES],
        approach_leg: 0,
        _reserved: 0,
    };

    /// A checkpoint of `axis_count` axes at the identity attitude, with a current-version
    /// header.
    pub const fn new(step: u64, stamp_ns: u64, axis_count: u32) -> Self {
        Self {
            header: Header::new(PayloadId::SimulatorCheckpoint, step, stamp_ns),
            axis_count,
            stage: ScenarioStage::Approach.raw(),
            attitude: [1.0, 0.0, 0.0, 0.0],
            progress_best: f64::MAX,
            ..Self::EMPTY
        }
    }

    /// The stage, checked.
    pub const fn stage(&self) -> Result<ScenarioStage, ContractError> {
        ScenarioStage::from_raw(self.stage)
    }

    /// How the scenario ended, checked (`None` while it runs).
    pub const fn outcome(&self) -> Result<Option<RunOutcome>, ContractError> {
        if self.outcome == 0 {
            return Ok(None);
        }
        match RunOutcome::from_raw(self.outcome) {
            Ok(o) => Ok(Some(o)),
            Err(e) => Err(e),
        }
    }

    fn validate_body(&self) -> Result<(), ContractError> {
        let n = check_axis_count(self.axis_count)?;
        self.stage()?;
        self.outcome()?;
        check_f64s("attitude", &self.attitude, 4, any)?;
        let norm = self.attitude.iter().map(|a| a * a).sum::<f64>();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(ContractError::OutOfRange {
                field: "attitude",
                index: 0,
            });
        }
        check_f64s("centre_m", &self.centre_m, 3, any)?;
        check_scalar("progress_best", self.progress_best, non_negative)?;
        check_scalar("progress_at_s", self.progress_at_s, non_negative)?;
        check_f64s("model_lengths_m", &self.model_lengths_m, n, positive)?;
        check_f64s("start_lengths_m", &self.start_lengths_m, n, positive)?;
        check_reserved("_reserved", self._reserved)
    }
}

// ---------------------------------------------------------------------------------------------
// compile-time layout checks (the numbers are the ones in docs/ipc.md)

macro_rules! assert_layout {
    ($ty:ty, size = $size:expr, align = $align:expr, { $($field:ident @ $off:expr),* $(,)? }) => {
        const _: () = assert!(core::mem::size_of::<$ty>() == $size);
        const _: () = assert!(core::mem::align_of::<$ty>() == $align);
        $( const _: () = assert!(core::mem::offset_of!($ty, $field) == $off); )*
    };
}

assert_layout!(Header, size = 32, align = 8, {
    version @ 0, payload @ 4, sequence @ 8, step @ 16, stamp_ns @ 24,
});
assert_layout!(BusHealth, size = 48, align = 8, {
    frames_sent @ 0, frames_received @ 8, crc_errors @ 16, timeouts @ 24, retries @ 32,
    max_round_trip_ns @ 40,
});
assert_layout!(StepCounters, size = 72, align = 8, {
    steps @ 0, executed @ 8, held @ 16, hold_episodes @ 24, missed_deadlines @ 32,
    overruns @ 40, skipped @ 48, max_bus_cycle_ns @ 56, bus_cycle_ns @ 64,
});
assert_layout!(ActuatorState, size = 1144, align = 8, {
    header @ 0, axis_count @ 32, latched @ 36, executed_verdict @ 40, foreign_verdicts @ 48,
    lengths_m @ 56, executed_rates_mps @ 440, axis_status @ 824, bus @ 1016, counters @ 1064,
    release_lead_s @ 1136,
});
assert_layout!(JointRates, size = 888, align = 8, {
    header @ 0, axis_count @ 32, stage @ 36, source_step @ 40, period_s @ 48, rates_mps @ 56,
    predicted_lengths_m @ 440, task_error @ 824, sigma_min_task @ 864, sigma_min_jd @ 872,
    manipulability @ 880,
});
assert_layout!(Verdict, size = 448, align = 8, {
    header @ 0, kind @ 32, reasons @ 36, axis_count @ 40, _reserved @ 44,
    command_sequence @ 48, scale @ 56, rates_mps @ 64,
});
assert_layout!(SupervisorStatus, size = 136, align = 8, {
    header @ 0, mode @ 32, latched_faults @ 36, last_reasons @ 40, proxy_latched @ 44,
    commands_checked @ 48, approved @ 56, scaled @ 64, held @ 72, emergency_stops @ 80,
    missed_deadlines_simulator @ 88, missed_deadlines_proxy @ 96, contract_violations @ 104,
    resets @ 112, foreign_samples @ 120, proxy_foreign_verdicts @ 128,
});
assert_layout!(GroundTruth, size = 2424, align = 8, {
    header @ 0, node_count @ 32, _reserved @ 36, time_s @ 40, nodes_m @ 48,
});
assert_layout!(Control, size = 48, align = 8, {
    header @ 0, command @ 32, origin_pid @ 36, reasons @ 40, _reserved @ 44,
});
assert_layout!(SimulatorCheckpoint, size = 912, align = 8, {
    header @ 0, axis_count @ 32, stage @ 36, scenario_id @ 40, controller_steps @ 48,
    singular_steps @ 56, outcome @ 60, attitude @ 64, centre_m @ 96, progress_best @ 120,
    progress_at_s @ 128, model_lengths_m @ 136, start_lengths_m @ 520, approach_leg @ 904,
    _reserved @ 908,
});

mod run;
pub use run::{
    text_of, write_text, EmulatorFaults, FaultRequest, RunInfo, RunJudgement, MAX_UNITS,
};
