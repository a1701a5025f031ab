//! Deterministic payloads by step: the `ipc_probe` publishes them, the tests recompute them
//! and compare field by field with what arrived (in Rust or decoded by Python).
//!
//! `header.sequence` (set by the publisher) and `header.stamp_ns` (the publisher's monotonic
//! clock) are not part of the fixture; every other field is.

use shared_types::{
    axes_for_bays, ActuatorState, AxisStatus, BusHealth, Reasons, StepCounters, Verdict,
    VerdictKind,
};

/// Axes used by default: the paper's rig, 4 bays.
pub const DEFAULT_AXES: u32 = axes_for_bays(4) as u32;

/// The actuator state the probe publishes for `step`.
pub fn actuator_state(step: u64, axis_count: u32, stamp_ns: u64) -> ActuatorState {
    let mut s = ActuatorState::new(step, stamp_ns, axis_count);
    let n = (axis_count as usize).min(s.lengths_m.len());
    for i in 0..n {
        s.lengths_m[i] = 0.4 + 0.001 * i as f64 + 1e-6 * step as f64 + 0.125;
        let mut bits = AxisStatus::ENABLED;
        if (step + i as u64).is_multiple_of(2) {
            bits |= AxisStatus::MOVING;
        } else {
            bits |= AxisStatus::IN_POSITION;
        }
        if i == 5 && step.is_multiple_of(10) {
            bits |= AxisStatus::ALARM;
        }
        s.axis_status[i] = bits.bits();
        s.executed_rates_mps[i] = 1e-5 * (i as f64 + 1.0) - 1e-7 * step as f64;
    }
    s.executed_verdict = step + 1;
    s.foreign_verdicts = step / 3;
    if step.is_multiple_of(5) {
        s.latched = (Reasons::BUS_FAULT | Reasons::AXIS_FAULT).bits();
    }
    s.bus = BusHealth {
        frames_sent: 12 * step,
        frames_received: 12 * step - step % 3,
        crc_errors: step / 7,
        timeouts: step / 11,
        retries: step / 13,
        max_round_trip_ns: 250_000 + step,
    };
    s.counters = StepCounters {
        steps: step + 1,
        executed: step,
        held: 1,
        hold_episodes: 1,
        missed_deadlines: 0,
        overruns: step / 17,
        skipped: step / 19,
        max_bus_cycle_ns: 33_000_000 + step,
        bus_cycle_ns: 31_000_000 + step % 1_000,
    };
    s
}

/// The verdict kind the probe uses for `step`: all four in turn.
pub fn verdict_kind(step: u64) -> VerdictKind {
    match step % 4 {
        0 => VerdictKind::Approved,
        1 => VerdictKind::Scaled,
        2 => VerdictKind::Held,
        _ => VerdictKind::EmergencyStop,
    }
}

/// The verdict the probe publishes for `step`.
pub fn verdict(step: u64, axis_count: u32, stamp_ns: u64) -> Verdict {
    let kind = verdict_kind(step);
    let reasons = match kind {
        VerdictKind::Approved => Reasons::EMPTY,
        VerdictKind::Scaled => Reasons::RATE_LIMIT,
        VerdictKind::Held => Reasons::NO_COMMAND | Reasons::PROXY_SILENT,
        VerdictKind::EmergencyStop => Reasons::OPERATOR_ESTOP | Reasons::LATCHED,
    };
    let mut v = Verdict::new(step, stamp_ns, axis_count, kind, reasons);
    v.command_sequence = step + 1;
    let scale = match kind {
        VerdictKind::Approved => 1.0,
        VerdictKind::Scaled => 0.5,
        VerdictKind::Held | VerdictKind::EmergencyStop => 0.0,
    };
    v.scale = scale;
    let n = (axis_count as usize).min(v.rates_mps.len());
    if scale > 0.0 {
        for i in 0..n {
            v.rates_mps[i] = scale * ((i as f64 - 5.5) * 1e-5 + step as f64 * 1e-7);
        }
    }
    v
}
