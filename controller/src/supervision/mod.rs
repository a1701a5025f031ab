//! The safety supervisor's checks: pure, allocation-free functions on the IPC payloads
//! (`shared_types`), and [`Supervisor`], the state between steps (latched faults, counters,
//! what the approved commands predict). The `supervisor` process is a thin iceoryx2 loop
//! around it; nothing here does I/O.
//!
//! # Timing (one step ahead, `docs/model.md`)
//!
//! The actuator proxy publishes `ActuatorState(k)` at the start of step k. The simulator
//! answers with `JointRates(step k+1, source_step k)`: the rates for step k+1 and the lengths
//! they lead to at the end of step k+1. The supervisor judges that command and publishes
//! `Verdict(k+1)` before the step boundary; the proxy executes at that boundary only a verdict
//! for k+1 (approved or scaled), and holds otherwise.
//!
//! # What is checked, and what it leads to
//!
//! Every command (`JointRates`), in [`Supervisor::on_command`]:
//!
//! | check | function | outcome |
//! |---|---|---|
//! | the contract (NaN/inf, counts, enums, ...) | [`check_contract`] | held: `non_finite` + `contract_violation`, or `contract_violation` |
//! | axis count and period against the rig | [`check_shape`] | held: `contract_violation` |
//! | step = last actuator state's step + 1, source_step = that step, one command per step | [`check_sequence`] | held: `stale_command` (too late) or `out_of_sequence` |
//! | σ_min of the task Jacobian and of J_d, manipulability (docking stage only) | [`check_singularity`] | below *slow*: scaled, linearly down to 0 at *stop*; at or below *stop*: held (`sigma_task_low`, `sigma_jd_low`, `manipulability_low`) |
//! | predicted lengths | [`check_stroke`] | beyond the soft range + margin: held; beyond the mechanical range + margin: emergency stop (`stroke_min`, `stroke_max`) |
//! | rates against the rated speed | [`check_rates`] | faster than rated + tolerance: scaled so the fastest axis runs at exactly rated (`rate_limit`) |
//!
//! Several findings combine ([`Decision::and`]): the most severe kind wins, the reasons add
//! up (the verdict carries them all), the smallest scale applies; an emergency stop latches
//! only the findings that caused it ([`Decision::cause`]).
//!
//! Every actuator state (`ActuatorState`), in [`Supervisor::on_state`]:
//!
//! - axis status bits ([`check_axis_status`]): `alarm`, `overflow` or `following_error` on a
//!   used axis latch an emergency stop (`axis_fault`, plus `following_error` for that bit).
//!   An unmeasured axis (`comm_timeout` or `stale`) holds the next command (`bus_fault`); when
//!   it stays unmeasured for `supervisor.comm_timeout_steps` states in a row, an emergency
//!   stop is latched (`axis_fault` + `bus_fault`). A single lost reply is the proxy's to
//!   retry; a drive that stays silent is a fault.
//! - following error ([`check_following`]): the measured lengths of state k against what the
//!   verdict for step k-1 predicted: the judged command's predicted lengths, corrected for the
//!   scale it was executed with ([`expected_lengths`]). Beyond `drive.following_error_limit_m`
//!   on any measured axis: emergency stop (`following_error`). The comparison is made only
//!   when it means something: the verdicts for steps k-1 and k-2 both executed (the
//!   simulator's prediction rests on both), and neither state k nor k-1 reports an axis
//!   `holding` or `stopped_by_estop` (the proxy did not run the plan). Unmeasured axes are
//!   skipped.
//!
//! Liveness ([`Supervisor::on_simulator_silent`], [`Supervisor::on_proxy_silent`]): a missed
//! deadline on `joint_rates` (no command for 2 periods) or on `actuator_state` makes the mode
//! `holding` with `simulator_silent` / `proxy_silent` until the peer speaks again, and is
//! counted. On simulator silence the step that is due gets a held verdict with `no_command`
//! and `simulator_silent` (a command for it that comes later is stale). A peer that never
//! spoke is not late: the mode stays `starting`.
//!
//! An emergency stop is latched: the mode is `emergency_stop`, the faults stay in
//! `latched_faults`, and every verdict is an emergency stop with `latched` and the latched
//! faults, until a `Control` reset ([`Supervisor::on_control`]). An operator's emergency stop
//! (`Control`) latches `operator_estop`. A fault that persists latches again at the next
//! actuator state. A supervisor started into a running trio latches `restarted`
//! ([`Supervisor::restarted`]).
//!
//! The proxy's own latch (a bus or drive fault, an emergency stop: `ActuatorState::latched`)
//! is shown too: it is added to `latched_faults` and in `proxy_latched`, the mode is
//! `holding`, and commands are held with `latched` and its reasons, until the proxy's latch
//! clears (a reset, or by itself after a line outage). While it holds, unmeasured axes do
//! not latch here as well. Any latch that holds the run for `supervisor.latch_timeout_s`
//! ends it ([`Supervisor::latch_expired`]: `latch_timeout` and the latch's reasons).
//!
//! Command authority: what the proxy reports it executed in a step must be a verdict given
//! here for that step, with its rates, or it is an emergency stop (`foreign_publisher`,
//! [`Supervisor::on_published`]). Samples refused because they came from a process that does
//! not hold the role ([`Supervisor::on_foreign`], and the proxy's count in its states) are
//! counted and shown as `foreign_publisher` in the status for a while.

mod checks;
mod supervisor;

pub use checks::{
    approved_rates, build_verdict, check_axis_status, check_contract, check_following,
    check_measure, check_rates, check_sequence, check_shape, check_singularity, check_stroke,
    contract_reasons, expected_lengths, AxisCheck, Decided, FollowingCheck,
};
pub use supervisor::{Effects, Supervisor};

use crate::rig::Rig;
use shared_types::{Reasons, VerdictKind};

/// A singularity measure's two thresholds: below `slow` the rates are scaled down, at or below
/// `stop` the command is held.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Threshold {
    /// Scaling starts below this.
    pub slow: f64,
    /// Held at or below this (`stop < slow`).
    pub stop: f64,
}

/// Everything the checks compare against, taken from the rig.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// The rig's actuators; every payload must have this many axes.
    pub axis_count: usize,
    /// The rig's control period, s (simulated time; `JointRates::period_s` must equal it).
    pub period_s: f64,
    /// Soft stroke range, m.
    pub soft_min_m: f64,
    /// Soft stroke range, m.
    pub soft_max_m: f64,
    /// The member's mechanical range: fully retracted, m.
    pub mechanical_min_m: f64,
    /// The member's mechanical range: its limiter, m.
    pub mechanical_max_m: f64,
    /// How far a predicted length may pass a limit before the supervisor acts, m.
    pub stroke_margin_m: f64,
    /// The rated actuator speed, m/s.
    pub rated_speed_m_per_s: f64,
    /// Rates up to rated + this pass unscaled, m/s.
    pub rate_tolerance_m_per_s: f64,
    /// Largest measured-vs-predicted length difference, m.
    pub following_error_limit_m: f64,
    /// σ_min of the task Jacobian.
    pub sigma_task: Threshold,
    /// σ_min of J_d.
    pub sigma_jd: Threshold,
    /// Manipulability of the task Jacobian.
    pub manipulability: Threshold,
    /// Actuator states in a row with an unmeasured axis that latch an emergency stop.
    pub comm_timeout_steps: u32,
    /// How long a latch may hold the run before it ends it, s of rig time
    /// ([`Supervisor::latch_expired`]).
    pub latch_timeout_s: f64,
}

impl Limits {
    /// The limits of a (validated) rig.
    pub fn from_rig(rig: &Rig) -> Self {
        let a = &rig.actuator;
        let s = &rig.supervisor;
        Self {
            axis_count: rig.actuator_count(),
            period_s: rig.control.period_s,
            soft_min_m: a.soft_min_length_m,
            soft_max_m: a.soft_max_length_m,
            mechanical_min_m: a.min_length_m,
            mechanical_max_m: a.mechanical_max_length_m,
            stroke_margin_m: s.stroke_margin_m,
            rated_speed_m_per_s: rig.rated_actuator_speed_m_per_s(),
            rate_tolerance_m_per_s: s.rate_tolerance_m_per_s,
            following_error_limit_m: rig.drive.following_error_limit_m,
            sigma_task: Threshold {
                slow: s.sigma_task_slow,
                stop: s.sigma_task_stop,
            },
            sigma_jd: Threshold {
                slow: s.sigma_jd_slow,
                stop: s.sigma_jd_stop,
            },
            manipulability: Threshold {
                slow: s.manipulability_slow,
                stop: s.manipulability_stop,
            },
            comm_timeout_steps: s.comm_timeout_steps,
            latch_timeout_s: s.latch_timeout_s,
        }
    }
}

/// What a check (or several, combined) decided about a command.
///
/// Invariants (those of a valid `Verdict`): approved ⇒ scale 1 and no reasons; scaled ⇒
/// 0 < scale < 1 and some reason; held / emergency stop ⇒ scale 0 and some reason.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// The verdict's kind.
    pub kind: VerdictKind,
    /// Why (empty only when approved): every finding's reasons.
    pub reasons: Reasons,
    /// The factor for the commanded rates.
    pub scale: f64,
    /// The reasons of the findings that set the kind (those an emergency stop latches).
    pub cause: Reasons,
}

/// Largest scale a scaled decision may have (a scaled verdict needs scale < 1).
const MAX_SCALE: f64 = 1.0 - f64::EPSILON;

impl Decision {
    /// Execute as commanded.
    pub const APPROVED: Self = Self {
        kind: VerdictKind::Approved,
        reasons: Reasons::EMPTY,
        scale: 1.0,
        cause: Reasons::EMPTY,
    };

    /// Do not execute (the axes decelerate to a stop). Empty `reasons` are replaced by
    /// `contract_violation` (a held decision must say why).
    pub const fn held(reasons: Reasons) -> Self {
        Self {
            kind: VerdictKind::Held,
            reasons: non_empty(reasons),
            scale: 0.0,
            cause: non_empty(reasons),
        }
    }

    /// Emergency stop (latched by the [`Supervisor`]).
    pub const fn emergency_stop(reasons: Reasons) -> Self {
        Self {
            kind: VerdictKind::EmergencyStop,
            reasons: non_empty(reasons),
            scale: 0.0,
            cause: non_empty(reasons),
        }
    }

    /// Execute scaled by `scale`: clamped below 1 (a scaled decision is never a silent
    /// approval); a scale that is not > 0 (or NaN) holds instead.
    pub fn scaled(scale: f64, reasons: Reasons) -> Self {
        if scale > 0.0 {
            Self {
                kind: VerdictKind::Scaled,
                reasons: non_empty(reasons),
                scale: scale.min(MAX_SCALE),
                cause: non_empty(reasons),
            }
        } else {
            Self::held(reasons)
        }
    }

    /// Approved or scaled: the proxy moves.
    pub const fn executes(&self) -> bool {
        matches!(self.kind, VerdictKind::Approved | VerdictKind::Scaled)
    }

    /// Both findings: the more severe kind, all reasons, the smaller scale; the cause is that
    /// of the more severe finding (both causes when they are of the same kind).
    #[must_use]
    pub fn and(self, other: Self) -> Self {
        let (a, b) = (severity(self.kind), severity(other.kind));
        let (kind, cause) = if b > a {
            (other.kind, other.cause)
        } else if a > b {
            (self.kind, self.cause)
        } else {
            (self.kind, self.cause | other.cause)
        };
        let reasons = self.reasons | other.reasons;
        match kind {
            VerdictKind::Approved => Self::APPROVED,
            VerdictKind::Scaled => Self {
                cause,
                ..Self::scaled(self.scale.min(other.scale), reasons)
            },
            VerdictKind::Held => Self {
                cause,
                ..Self::held(reasons)
            },
            VerdictKind::EmergencyStop => Self {
                cause,
                ..Self::emergency_stop(reasons)
            },
        }
    }
}

const fn non_empty(reasons: Reasons) -> Reasons {
    if reasons.is_empty() {
        Reasons::CONTRACT_VIOLATION
    } else {
        reasons
    }
}

/// Approved < scaled < held < emergency stop.
const fn severity(kind: VerdictKind) -> u8 {
    match kind {
        VerdictKind::Approved => 0,
        VerdictKind::Scaled => 1,
        VerdictKind::Held => 2,
        VerdictKind::EmergencyStop => 3,
    }
}
