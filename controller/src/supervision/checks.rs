//! The pure checks: plain values and payload structs in, a [`Decision`] (and what it rests on)
//! out. No allocation, no I/O, no panics on any input (NaN included).

use shared_types::{
    AxisStatus, ContractError, JointRates, Payload, Reasons, ScenarioStage, Verdict, VerdictKind,
    MAX_AXES,
};

use super::{Decision, Limits, Threshold, MAX_SCALE};

/// Relative tolerance on `JointRates::period_s` against the rig's period.
const PERIOD_TOLERANCE: f64 = 1e-9;

/// The reasons for a payload that broke the contract: `non_finite` + `contract_violation`
/// for a NaN or infinite value, `contract_violation` otherwise.
pub const fn contract_reasons(error: &ContractError) -> Reasons {
    match error {
        ContractError::NotFinite { .. } => Reasons::NON_FINITE.union(Reasons::CONTRACT_VIOLATION),
        _ => Reasons::CONTRACT_VIOLATION,
    }
}

/// The contract's own validation (`Payload::validate`): approved when valid, held with
/// [`contract_reasons`] otherwise.
pub fn check_contract<T: Payload>(payload: &T) -> Decision {
    match payload.validate() {
        Ok(()) => Decision::APPROVED,
        Err(e) => Decision::held(contract_reasons(&e)),
    }
}

/// The command fits this rig: as many axes, the same period (`contract_violation` otherwise).
pub fn check_shape(rates: &JointRates, limits: &Limits) -> Decision {
    let axes_ok = rates.axis_count as usize == limits.axis_count;
    let period_ok = (rates.period_s - limits.period_s).abs()
        <= PERIOD_TOLERANCE * limits.period_s.abs().max(f64::MIN_POSITIVE);
    if axes_ok && period_ok {
        Decision::APPROVED
    } else {
        Decision::held(Reasons::CONTRACT_VIOLATION)
    }
}

/// The last step a verdict was published for, and whether a command was judged for it (or
/// it was a `no_command` verdict).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Decided {
    /// The verdict's step.
    pub step: u64,
    /// A command was judged (false: a `no_command` verdict).
    pub by_command: bool,
}

/// The command is for the next step and computed from the latest actuator state:
/// `step` = `last_state_step` + 1 and `source_step` = `last_state_step`.
///
/// - no actuator state yet, or a command for a later step, or from a state not seen yet:
///   `out_of_sequence`;
/// - a command for a step already running or past, or computed from an older state:
///   `stale_command`;
/// - a second command for a step already judged: `out_of_sequence`; a command for a step that
///   already got a `no_command` verdict: `stale_command` (it came too late).
pub fn check_sequence(
    step: u64,
    source_step: u64,
    last_state_step: Option<u64>,
    last_decided: Option<Decided>,
) -> Decision {
    let Some(current) = last_state_step else {
        return Decision::held(Reasons::OUT_OF_SEQUENCE);
    };
    let due = current.saturating_add(1);
    if step <= current || source_step < current {
        return Decision::held(Reasons::STALE_COMMAND);
    }
    if step > due || source_step > current {
        return Decision::held(Reasons::OUT_OF_SEQUENCE);
    }
    match last_decided {
        Some(d) if d.step >= step && d.by_command => Decision::held(Reasons::OUT_OF_SEQUENCE),
        Some(d) if d.step >= step => Decision::held(Reasons::STALE_COMMAND),
        _ => Decision::APPROVED,
    }
}

/// One singularity measure: at or above `slow` approved; between `stop` and `slow` scaled by
/// `(value - stop) / (slow - stop)`; at or below `stop` (or NaN) held; each with `reason`.
pub fn check_measure(value: f64, threshold: Threshold, reason: Reasons) -> Decision {
    if value >= threshold.slow {
        Decision::APPROVED
    } else if value > threshold.stop {
        Decision::scaled(
            (value - threshold.stop) / (threshold.slow - threshold.stop),
            reason,
        )
    } else {
        Decision::held(reason)
    }
}

/// σ_min of the task Jacobian, σ_min of J_d and the manipulability against their thresholds,
/// in the docking stage (stage 2, inverse kinematics) only: the other stages have no task
/// Jacobian (the simulator then reports σ = f64::MAX and manipulability 0) or command no
/// motion. An unknown stage holds (`contract_violation`).
pub fn check_singularity(rates: &JointRates, limits: &Limits) -> Decision {
    match rates.stage() {
        Ok(ScenarioStage::Docking) => check_measure(
            rates.sigma_min_task,
            limits.sigma_task,
            Reasons::SIGMA_TASK_LOW,
        )
        .and(check_measure(
            rates.sigma_min_jd,
            limits.sigma_jd,
            Reasons::SIGMA_JD_LOW,
        ))
        .and(check_measure(
            rates.manipulability,
            limits.manipulability,
            Reasons::MANIPULABILITY_LOW,
        )),
        Ok(_) => Decision::APPROVED,
        Err(_) => Decision::held(Reasons::CONTRACT_VIOLATION),
    }
}

/// The predicted lengths (end of the commanded step) against the stroke: more than
/// `stroke_margin_m` beyond the soft range: held; more than that beyond the mechanical range
/// (`mechanical_min_m..mechanical_max_m`): emergency stop; `stroke_min` / `stroke_max` say
/// which side. A NaN or infinite length holds (`non_finite`).
pub fn check_stroke(predicted: &[f64], limits: &Limits) -> Decision {
    let m = limits.stroke_margin_m;
    let mut d = Decision::APPROVED;
    for &l in predicted {
        if !l.is_finite() {
            d = d.and(Decision::held(Reasons::NON_FINITE));
        } else if l < limits.mechanical_min_m - m {
            d = d.and(Decision::emergency_stop(Reasons::STROKE_MIN));
        } else if l < limits.soft_min_m - m {
            d = d.and(Decision::held(Reasons::STROKE_MIN));
        } else if l > limits.mechanical_max_m + m {
            d = d.and(Decision::emergency_stop(Reasons::STROKE_MAX));
        } else if l > limits.soft_max_m + m {
            d = d.and(Decision::held(Reasons::STROKE_MAX));
        }
    }
    d
}

/// The largest |rate| and its axis (the first one on ties); `None` if any is not finite.
fn fastest(rates: &[f64]) -> Option<(usize, f64)> {
    let mut best = (0, 0.0f64);
    for (i, &r) in rates.iter().enumerate() {
        if !r.is_finite() {
            return None;
        }
        if r.abs() > best.1 {
            best = (i, r.abs());
        }
    }
    Some(best)
}

/// The scale that brings the fastest of `rates` to exactly the rated speed, when it is faster
/// than rated + tolerance.
fn rate_scale(rates: &[f64], limits: &Limits) -> Option<f64> {
    match fastest(rates) {
        Some((_, max)) if max > limits.rated_speed_m_per_s + limits.rate_tolerance_m_per_s => {
            Some(limits.rated_speed_m_per_s / max)
        }
        _ => None,
    }
}

/// The rates against the rated speed: faster than rated + `rate_tolerance_m_per_s` is scaled
/// (`rate_limit`) by rated / fastest, so that [`approved_rates`] runs the fastest axis at
/// exactly the rated speed. A NaN or infinite rate holds (`non_finite`).
pub fn check_rates(rates: &[f64], limits: &Limits) -> Decision {
    if fastest(rates).is_none() {
        return Decision::held(Reasons::NON_FINITE);
    }
    match rate_scale(rates, limits) {
        Some(scale) => Decision::scaled(scale, Reasons::RATE_LIMIT),
        None => Decision::APPROVED,
    }
}

/// The rates the proxy may execute under `decision`: the commanded ones times its scale,
/// none faster than rated (the fastest at exactly rated when the rate limit set the scale),
/// zero beyond `rates` and when the decision does not execute.
pub fn approved_rates(rates: &[f64], decision: &Decision, limits: &Limits) -> [f64; MAX_AXES] {
    let mut out = [0.0; MAX_AXES];
    if !decision.executes() || fastest(rates).is_none() {
        return out;
    }
    let n = rates.len().min(MAX_AXES);
    let rated = limits.rated_speed_m_per_s;
    let mut fastest_axis = None;
    if let (Some(scale), Some((axis, _))) = (rate_scale(&rates[..n], limits), fastest(&rates[..n]))
    {
        // The combined scale is the smallest of the findings': the rate limit set it when it
        // is not below the rate scale (as stored, clamped below 1).
        let rate_bound = decision.reasons.contains(Reasons::RATE_LIMIT)
            && decision.scale >= scale.min(MAX_SCALE);
        if rate_bound {
            fastest_axis = Some(axis);
        }
    }
    for (i, (o, &r)) in out.iter_mut().zip(&rates[..n]).enumerate() {
        let v = r * decision.scale;
        *o = if fastest_axis == Some(i) || v.abs() > rated {
            rated.copysign(r)
        } else {
            v
        };
    }
    out
}

/// The lengths expected at the end of the step `command` is for, when executed at `approved`
/// rates: its predicted lengths corrected by what the scaling took away,
/// `predicted + (approved - commanded) · period`.
pub fn expected_lengths(command: &JointRates, approved: &[f64]) -> [f64; MAX_AXES] {
    let mut out = [0.0; MAX_AXES];
    let n = (command.axis_count as usize).min(MAX_AXES);
    for (i, o) in out.iter_mut().enumerate().take(n) {
        let a = approved.get(i).copied().unwrap_or(0.0);
        *o = command.predicted_lengths_m[i] + (a - command.rates_mps[i]) * command.period_s;
    }
    out
}

/// What the axis status bits of one actuator state say.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisCheck {
    /// Emergency stop (`axis_fault`, ...), held (`bus_fault`) or approved.
    pub decision: Decision,
    /// Consecutive states with an unmeasured axis, this one included (0: all measured).
    pub unmeasured_run: u32,
    /// Some axis reports `holding` or `stopped_by_estop`: the proxy is not running the plan.
    pub holding: bool,
    /// The first axis with a fault or unmeasured bit.
    pub axis: Option<usize>,
}

/// The status bits of the used axes (`status`, one per axis): `alarm`, `overflow` or
/// `following_error` latch an emergency stop (`axis_fault`, plus `following_error` for that
/// bit); `comm_timeout` or `stale` hold (`bus_fault`), and latch an emergency stop
/// (`axis_fault` + `bus_fault`) when some axis has been unmeasured for
/// `comm_timeout_steps` states in a row (`unmeasured_before` counts the states before this
/// one).
pub fn check_axis_status(status: &[u32], unmeasured_before: u32, limits: &Limits) -> AxisCheck {
    let fault = AxisStatus::ALARM | AxisStatus::OVERFLOW | AxisStatus::FOLLOWING_ERROR;
    let unmeasured = AxisStatus::COMM_TIMEOUT | AxisStatus::STALE;
    let holding = AxisStatus::HOLDING | AxisStatus::STOPPED_BY_ESTOP;
    let mut d = Decision::APPROVED;
    let mut any_unmeasured = false;
    let mut any_holding = false;
    let mut axis = None;
    for (i, &raw) in status.iter().enumerate() {
        let bits = raw & AxisStatus::DEFINED;
        let has = |set: AxisStatus| bits & set.bits() != 0;
        if has(fault) {
            let mut r = Reasons::AXIS_FAULT;
            if has(AxisStatus::FOLLOWING_ERROR) {
                r |= Reasons::FOLLOWING_ERROR;
            }
            d = d.and(Decision::emergency_stop(r));
            axis = axis.or(Some(i));
        }
        if has(unmeasured) {
            any_unmeasured = true;
            axis = axis.or(Some(i));
        }
        any_holding |= has(holding);
    }
    let unmeasured_run = if any_unmeasured {
        unmeasured_before.saturating_add(1)
    } else {
        0
    };
    if any_unmeasured {
        d = d.and(if unmeasured_run >= limits.comm_timeout_steps {
            Decision::emergency_stop(Reasons::AXIS_FAULT | Reasons::BUS_FAULT)
        } else {
            Decision::held(Reasons::BUS_FAULT)
        });
    }
    AxisCheck {
        decision: d,
        unmeasured_run,
        holding: any_holding,
        axis,
    }
}

/// The largest following error of one actuator state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FollowingCheck {
    /// Emergency stop (`following_error`) beyond the limit, else approved.
    pub decision: Decision,
    /// The axis with the largest |measured - expected| (NaN counts as the largest).
    pub axis: Option<usize>,
    /// That difference, m (NaN if a value was not finite).
    pub error_m: f64,
}

/// Measured against expected lengths, axis by axis (axes whose status says `comm_timeout` or
/// `stale` are skipped: their value is not a measurement): beyond `limit_m` (or not finite)
/// on any axis is an emergency stop with `following_error`.
pub fn check_following(
    measured: &[f64],
    expected: &[f64],
    status: &[u32],
    limit_m: f64,
) -> FollowingCheck {
    let unmeasured = (AxisStatus::COMM_TIMEOUT | AxisStatus::STALE).bits();
    let mut worst = FollowingCheck {
        decision: Decision::APPROVED,
        axis: None,
        error_m: 0.0,
    };
    for (i, (&m, &e)) in measured.iter().zip(expected).enumerate() {
        if status.get(i).is_some_and(|&s| s & unmeasured != 0) {
            continue;
        }
        let err = (m - e).abs();
        let worse = err.is_nan() || err > worst.error_m;
        if worse && !worst.error_m.is_nan() {
            worst.axis = Some(i);
            worst.error_m = err;
        }
        if err.is_nan() || err > limit_m {
            worst.decision = Decision::emergency_stop(Reasons::FOLLOWING_ERROR);
        }
    }
    worst
}

/// A verdict for `step` of `axis_count` axes under `decision` with `rates` (zeroed unless the
/// decision executes). Always valid: should the inputs make it break the contract, a held
/// verdict with `contract_violation` is returned instead.
pub fn build_verdict(
    step: u64,
    stamp_ns: u64,
    axis_count: usize,
    command_sequence: u64,
    decision: &Decision,
    rates: &[f64; MAX_AXES],
) -> Verdict {
    let axes = axis_count.min(MAX_AXES) as u32;
    let mut v = Verdict::new(step, stamp_ns, axes, decision.kind, decision.reasons);
    v.command_sequence = command_sequence;
    v.scale = decision.scale;
    if decision.executes() {
        let n = axes as usize;
        v.rates_mps[..n].copy_from_slice(&rates[..n]);
    }
    if v.validate().is_err() {
        let mut held = Verdict::new(
            step,
            stamp_ns,
            axes,
            VerdictKind::Held,
            Reasons::CONTRACT_VIOLATION,
        );
        held.command_sequence = command_sequence;
        return held;
    }
    v
}
