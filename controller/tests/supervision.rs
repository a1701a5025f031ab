//! The supervisor: every pure check provoked one by one (verdict kind, reasons, scale), the
//! state machine (sequence, following error, latch and reset, liveness), the rig file's
//! `[supervisor]` section and no allocation on the checking path. The real `supervisor`
//! process is driven over iceoryx2 in `rt_tests/tests/supervisor_ipc.rs`.

// Lengths, rates and offsets are parallel per-axis arrays: index loops read best.
#![allow(clippy::needless_range_loop)]

use controller::rig::Rig;
use controller::supervision::*;
use shared_types::{
    ActuatorState, AxisStatus, ContractError, Control, ControlCommand, JointRates, Payload,
    Reasons, ScenarioStage, SupervisorMode, SupervisorStatus, Verdict, VerdictKind, MAX_AXES,
};

#[global_allocator]
static ALLOCATOR: test_support::CountingAllocator = test_support::CountingAllocator;
use test_support::counting_allocator::allocations_in;

// ---------------------------------------------------------------------------------------------
// fixtures: the paper's rig (12 axes, soft 0.400..0.620 m, mechanical 0.400..0.651 m,
// rated 1.1 mm/s, following error limit 0.5 mm, its control period)

const N: usize = 12;
const L0: f64 = 0.51;

fn rig() -> &'static Rig {
    static RIG: std::sync::OnceLock<Rig> = std::sync::OnceLock::new();
    RIG.get_or_init(Rig::paper_default)
}

/// The rig's control period, s.
fn t() -> f64 {
    rig().control.period_s
}

fn limits() -> Limits {
    Limits::from_rig(rig())
}

fn rated() -> f64 {
    rig().rated_actuator_speed_m_per_s()
}

/// A valid docking-stage command for step `step` from state `step - 1`: all rates `rate`,
/// predicted lengths `L0 + rate t()`, healthy singular values.
fn command(step: u64, rate: f64) -> JointRates {
    let mut c = JointRates::new(step, 1, N as u32);
    c.header.sequence = step;
    c.source_step = step - 1;
    c.stage = ScenarioStage::Docking.raw();
    c.period_s = t();
    for i in 0..N {
        c.rates_mps[i] = rate;
        c.predicted_lengths_m[i] = L0 + rate * t();
    }
    c.sigma_min_task = 0.3;
    c.sigma_min_jd = 0.8;
    c.manipulability = 2.5;
    assert_eq!(c.validate(), Ok(()));
    c
}

/// A valid actuator state for `step`: every length `L0`, every axis enabled.
fn state(step: u64) -> ActuatorState {
    let mut s = ActuatorState::new(step, 1, N as u32);
    s.header.sequence = step;
    for i in 0..N {
        s.lengths_m[i] = L0;
        s.axis_status[i] = AxisStatus::ENABLED.bits();
    }
    s
}

fn kind_reasons(d: &Decision) -> (VerdictKind, Reasons) {
    (d.kind, d.reasons)
}

// ---------------------------------------------------------------------------------------------
// Decision

#[test]
fn decision_combination_takes_the_worst_kind_all_reasons_and_the_smallest_scale() {
    let a = Decision::scaled(0.5, Reasons::RATE_LIMIT);
    let b = Decision::scaled(0.25, Reasons::SIGMA_TASK_LOW);
    let ab = a.and(b);
    assert_eq!(ab.kind, VerdictKind::Scaled);
    assert_eq!(ab.scale, 0.25);
    assert_eq!(ab.reasons, Reasons::RATE_LIMIT | Reasons::SIGMA_TASK_LOW);
    assert_eq!(ab.cause, ab.reasons);
    assert_eq!(
        Decision::APPROVED.and(Decision::APPROVED),
        Decision::APPROVED
    );
    assert_eq!(Decision::APPROVED.and(a), a);
    let held = a.and(Decision::held(Reasons::STROKE_MAX));
    assert_eq!(
        (held.kind, held.reasons, held.scale),
        (
            VerdictKind::Held,
            Reasons::RATE_LIMIT | Reasons::STROKE_MAX,
            0.0
        )
    );
    assert_eq!(
        held.cause,
        Reasons::STROKE_MAX,
        "the finding that set the kind"
    );
    let stop = Decision::emergency_stop(Reasons::STROKE_MIN).and(held);
    assert_eq!(stop.kind, VerdictKind::EmergencyStop);
    assert_eq!(stop.cause, Reasons::STROKE_MIN);
    assert_eq!(
        Decision::held(Reasons::STALE_COMMAND)
            .and(Decision::held(Reasons::BUS_FAULT))
            .cause,
        Reasons::STALE_COMMAND | Reasons::BUS_FAULT
    );
    assert_eq!(
        stop.reasons,
        Reasons::STROKE_MIN | Reasons::RATE_LIMIT | Reasons::STROKE_MAX
    );
    // A scaled decision is never a silent approval, nor a zero scale.
    assert!(Decision::scaled(1.0, Reasons::RATE_LIMIT).scale < 1.0);
    assert_eq!(
        Decision::scaled(0.0, Reasons::RATE_LIMIT).kind,
        VerdictKind::Held
    );
    assert_eq!(
        Decision::scaled(f64::NAN, Reasons::RATE_LIMIT).kind,
        VerdictKind::Held
    );
    // Held and emergency stop always say why.
    assert!(!Decision::held(Reasons::EMPTY).reasons.is_empty());
}

// ---------------------------------------------------------------------------------------------
// the pure checks, one by one

#[test]
fn contract_nan_is_non_finite_and_other_breaks_are_contract_violations() {
    let mut c = command(2, 0.0);
    assert_eq!(check_contract(&c), Decision::APPROVED);
    c.rates_mps[3] = f64::NAN;
    assert_eq!(
        kind_reasons(&check_contract(&c)),
        (
            VerdictKind::Held,
            Reasons::NON_FINITE | Reasons::CONTRACT_VIOLATION
        )
    );
    let mut c = command(2, 0.0);
    c.sigma_min_jd = f64::INFINITY;
    assert!(check_contract(&c).reasons.contains(Reasons::NON_FINITE));
    let mut c = command(2, 0.0);
    c.stage = 99;
    assert_eq!(
        kind_reasons(&check_contract(&c)),
        (VerdictKind::Held, Reasons::CONTRACT_VIOLATION)
    );
    let mut c = command(2, 0.0);
    c.header.version += 1;
    assert_eq!(
        check_contract(&c).reasons,
        Reasons::CONTRACT_VIOLATION,
        "another contract version"
    );
    assert_eq!(
        contract_reasons(&ContractError::NotFinite {
            field: "lengths_m",
            index: 0
        }),
        Reasons::NON_FINITE | Reasons::CONTRACT_VIOLATION
    );
}

#[test]
fn shape_axis_count_and_period_must_be_the_rigs() {
    let l = limits();
    assert_eq!(check_shape(&command(2, 0.0), &l), Decision::APPROVED);
    let mut c = command(2, 0.0);
    c.axis_count = 9;
    for i in 9..N {
        c.rates_mps[i] = 0.0;
        c.predicted_lengths_m[i] = 0.0;
    }
    assert_eq!(
        kind_reasons(&check_shape(&c, &l)),
        (VerdictKind::Held, Reasons::CONTRACT_VIOLATION)
    );
    let mut c = command(2, 0.0);
    c.period_s = 0.025; // a simulator with another rig or a wall period
    assert_eq!(check_shape(&c, &l).kind, VerdictKind::Held);
}

#[test]
fn sequence_next_step_from_the_latest_state_only() {
    let held = |r| (VerdictKind::Held, r);
    let stale = held(Reasons::STALE_COMMAND);
    let out = held(Reasons::OUT_OF_SEQUENCE);
    let check = |step, source, last_state, last_decided| {
        kind_reasons(&check_sequence(step, source, last_state, last_decided))
    };
    // Step k+1 from state k: approved.
    assert_eq!(
        check(8, 7, Some(7), None),
        (VerdictKind::Approved, Reasons::EMPTY)
    );
    let decided = |step, by_command| Some(Decided { step, by_command });
    assert_eq!(
        check(8, 7, Some(7), decided(7, true)),
        (VerdictKind::Approved, Reasons::EMPTY)
    );
    // No actuator state yet.
    assert_eq!(check(1, 0, None, None), out);
    // For the step already running, or a past one: too late.
    assert_eq!(check(7, 6, Some(7), None), stale);
    assert_eq!(check(3, 2, Some(7), None), stale);
    // For the right step but computed from an older state.
    assert_eq!(check(8, 6, Some(7), None), stale);
    // For a later step, or from a state the supervisor has not seen.
    assert_eq!(check(9, 7, Some(7), None), out);
    assert_eq!(check(8, 8, Some(7), None), out);
    // A second command for a judged step; a command after a no_command verdict.
    assert_eq!(check(8, 7, Some(7), decided(8, true)), out);
    assert_eq!(check(8, 7, Some(7), decided(8, false)), stale);
}

#[test]
fn singularity_measures_scale_linearly_below_slow_and_hold_at_stop() {
    let l = limits();
    let t = l.sigma_task;
    let r = Reasons::SIGMA_TASK_LOW;
    assert_eq!(check_measure(t.slow, t, r), Decision::APPROVED);
    assert_eq!(check_measure(1.0, t, r), Decision::APPROVED);
    let mid = (t.slow + t.stop) / 2.0;
    let d = check_measure(mid, t, r);
    assert_eq!((d.kind, d.reasons), (VerdictKind::Scaled, r));
    assert!((d.scale - 0.5).abs() < 1e-12, "{}", d.scale);
    let near_stop = t.stop + 0.01 * (t.slow - t.stop);
    assert!((check_measure(near_stop, t, r).scale - 0.01).abs() < 1e-9);
    assert_eq!(
        kind_reasons(&check_measure(t.stop, t, r)),
        (VerdictKind::Held, r)
    );
    assert_eq!(
        kind_reasons(&check_measure(0.0, t, r)),
        (VerdictKind::Held, r)
    );
    assert_eq!(check_measure(f64::NAN, t, r).kind, VerdictKind::Held);

    // Each measure of a command, with its own reason; the smallest scale wins.
    let mut c = command(2, 0.0);
    assert_eq!(check_singularity(&c, &l), Decision::APPROVED);
    c.sigma_min_task = (t.slow + t.stop) / 2.0;
    c.sigma_min_jd = l.sigma_jd.stop + 0.25 * (l.sigma_jd.slow - l.sigma_jd.stop);
    let d = check_singularity(&c, &l);
    assert_eq!(d.kind, VerdictKind::Scaled);
    assert_eq!(d.reasons, Reasons::SIGMA_TASK_LOW | Reasons::SIGMA_JD_LOW);
    assert!((d.scale - 0.25).abs() < 1e-9);
    let mut c = command(2, 0.0);
    c.manipulability = l.manipulability.stop / 2.0;
    assert_eq!(
        kind_reasons(&check_singularity(&c, &l)),
        (VerdictKind::Held, Reasons::MANIPULABILITY_LOW)
    );
    let mut c = command(2, 0.0);
    c.sigma_min_jd = 0.0;
    assert_eq!(
        kind_reasons(&check_singularity(&c, &l)),
        (VerdictKind::Held, Reasons::SIGMA_JD_LOW)
    );
    // Stage 1 has no task Jacobian: the simulator reports sigma = f64::MAX, manipulability 0.
    let mut c = command(2, 0.0);
    c.stage = ScenarioStage::Approach.raw();
    c.sigma_min_task = f64::MAX;
    c.sigma_min_jd = f64::MAX;
    c.manipulability = 0.0;
    assert_eq!(check_singularity(&c, &l), Decision::APPROVED);
    c.stage = ScenarioStage::Docking.raw();
    assert_eq!(check_singularity(&c, &l).kind, VerdictKind::Held);
}

#[test]
fn stroke_soft_range_with_margin_holds_and_the_mechanical_range_stops() {
    let l = limits();
    let m = l.stroke_margin_m;
    let at = |i: usize, v: f64| {
        let mut p = [L0; N];
        p[i] = v;
        check_stroke(&p, &l)
    };
    assert_eq!(check_stroke(&[L0; N], &l), Decision::APPROVED);
    // On the limits, and within the margin beyond them: approved.
    assert_eq!(at(0, l.soft_max_m), Decision::APPROVED);
    assert_eq!(at(0, l.soft_max_m + 0.9 * m), Decision::APPROVED);
    assert_eq!(at(0, l.soft_min_m - 0.9 * m), Decision::APPROVED);
    // Beyond the soft range + margin, inside the mechanical range: held.
    assert_eq!(
        kind_reasons(&at(4, l.soft_max_m + 1.1 * m)),
        (VerdictKind::Held, Reasons::STROKE_MAX)
    );
    assert_eq!(
        kind_reasons(&at(11, l.mechanical_max_m)),
        (VerdictKind::Held, Reasons::STROKE_MAX)
    );
    // Beyond the mechanical range + margin: emergency stop.
    assert_eq!(
        kind_reasons(&at(4, l.mechanical_max_m + 1.1 * m)),
        (VerdictKind::EmergencyStop, Reasons::STROKE_MAX)
    );
    // The paper's soft minimum is the member's fully retracted length: below it (+ margin)
    // is beyond the mechanical range.
    assert_eq!(
        kind_reasons(&at(2, l.soft_min_m - 1.1 * m)),
        (VerdictKind::EmergencyStop, Reasons::STROKE_MIN)
    );
    // With a soft minimum above the mechanical one, the band between holds.
    let mut inner = l;
    inner.soft_min_m = 0.45;
    let mut p = [L0; N];
    p[2] = 0.44;
    assert_eq!(
        kind_reasons(&check_stroke(&p, &inner)),
        (VerdictKind::Held, Reasons::STROKE_MIN)
    );
    // Both sides at once; NaN.
    let mut p = [L0; N];
    p[0] = 0.3;
    p[1] = l.soft_max_m + 0.01;
    assert_eq!(
        kind_reasons(&check_stroke(&p, &l)),
        (
            VerdictKind::EmergencyStop,
            Reasons::STROKE_MIN | Reasons::STROKE_MAX
        )
    );
    p[0] = f64::NAN;
    assert!(check_stroke(&p, &l).reasons.contains(Reasons::NON_FINITE));
}

#[test]
fn rates_above_rated_are_scaled_so_the_fastest_runs_at_exactly_rated() {
    let l = limits();
    let v = rated();
    assert_eq!(l.rated_speed_m_per_s, v);
    // At rated, and a rounding hair above it (the controller's own 1.1e-3 + 3e-19): approved.
    assert_eq!(check_rates(&[v; N], &l), Decision::APPROVED);
    assert_eq!(
        check_rates(&[0.0011000000000000003, -v, 0.0], &l),
        Decision::APPROVED
    );
    // Twice rated on one axis: scale 1/2, that axis exactly rated.
    let mut r = [0.3 * v; N];
    r[3] = 2.0 * v;
    r[7] = -1.5 * v;
    let d = check_rates(&r, &l);
    assert_eq!(
        (d.kind, d.reasons, d.scale),
        (VerdictKind::Scaled, Reasons::RATE_LIMIT, 0.5)
    );
    let a = approved_rates(&r, &d, &l);
    assert_eq!(a[3], v, "the fastest axis runs at exactly rated");
    assert_eq!(a[7], -0.75 * v);
    assert_eq!(a[0], 0.15 * v);
    assert!(a[N..].iter().all(|&x| x == 0.0));
    // Awkward numbers: still exactly rated, in the commanded direction, and none faster.
    for (fast, others) in [(-0.0017, 0.00123), (0.0031415, -0.0031414), (1.0, 0.5)] {
        let mut r = [others; N];
        r[5] = fast;
        let d = check_rates(&r, &l);
        assert_eq!(d.kind, VerdictKind::Scaled, "{fast}");
        let a = approved_rates(&r, &d, &l);
        assert_eq!(a[5], v.copysign(fast), "{fast}");
        assert!(a.iter().all(|x| x.abs() <= v), "{fast}: {a:?}");
        for i in 0..N {
            assert!((a[i] - r[i] * d.scale).abs() <= 1e-18, "{fast} axis {i}");
        }
    }
    // Non-finite rates hold.
    assert_eq!(
        kind_reasons(&check_rates(&[0.0, f64::INFINITY], &l)),
        (VerdictKind::Held, Reasons::NON_FINITE)
    );
}

#[test]
fn approved_rates_follow_the_decision() {
    let l = limits();
    let v = rated();
    let mut r = [0.5 * v; N];
    r[0] = 2.0 * v;
    // A singularity scale smaller than the rate scale: everything scaled by it, the fastest
    // axis below rated.
    let d = check_rates(&r, &l).and(Decision::scaled(0.25, Reasons::SIGMA_TASK_LOW));
    assert_eq!(d.scale, 0.25);
    assert_eq!(d.reasons, Reasons::RATE_LIMIT | Reasons::SIGMA_TASK_LOW);
    let a = approved_rates(&r, &d, &l);
    assert_eq!(a[0], 0.5 * v);
    assert_eq!(a[1], 0.125 * v);
    // Approved: unchanged; held and emergency stop: zero.
    let r = [0.3 * v; N];
    assert_eq!(approved_rates(&r, &Decision::APPROVED, &l)[..N], r);
    let held = Decision::held(Reasons::STROKE_MAX);
    assert!(approved_rates(&r, &held, &l).iter().all(|&x| x == 0.0));
    let stop = Decision::emergency_stop(Reasons::LATCHED);
    assert!(approved_rates(&r, &stop, &l).iter().all(|&x| x == 0.0));
}

#[test]
fn expected_lengths_are_the_prediction_corrected_for_the_scale() {
    let mut c = command(5, 0.001);
    c.predicted_lengths_m[0] = 0.55;
    let e = expected_lengths(&c, &c.rates_mps[..N]);
    assert_eq!(e[..N], c.predicted_lengths_m[..N]);
    let half: Vec<f64> = c.rates().iter().map(|r| r / 2.0).collect();
    let e = expected_lengths(&c, &half);
    assert!((e[0] - (0.55 - 0.0005 * t())).abs() < 1e-15);
    assert!((e[1] - (L0 + 0.0005 * t())).abs() < 1e-15);
    assert!(e[N..].iter().all(|&x| x == 0.0));
}

#[test]
fn axis_fault_bits_stop_and_unmeasured_axes_hold_then_stop() {
    let l = limits();
    assert_eq!(l.comm_timeout_steps, 3);
    let ok = AxisStatus::ENABLED | AxisStatus::MOVING;
    let with = |i: usize, bits: AxisStatus| {
        let mut s = [ok.bits(); N];
        s[i] |= bits.bits();
        s
    };
    let a = check_axis_status(&[ok.bits(); N], 0, &l);
    assert_eq!(
        (a.decision, a.unmeasured_run, a.holding, a.axis),
        (Decision::APPROVED, 0, false, None)
    );
    for bit in [AxisStatus::ALARM, AxisStatus::OVERFLOW] {
        let a = check_axis_status(&with(7, bit), 0, &l);
        assert_eq!(
            kind_reasons(&a.decision),
            (VerdictKind::EmergencyStop, Reasons::AXIS_FAULT),
            "{bit}"
        );
        assert_eq!(a.axis, Some(7));
    }
    let a = check_axis_status(&with(1, AxisStatus::FOLLOWING_ERROR), 0, &l);
    assert_eq!(
        kind_reasons(&a.decision),
        (
            VerdictKind::EmergencyStop,
            Reasons::AXIS_FAULT | Reasons::FOLLOWING_ERROR
        )
    );
    // Unmeasured: held for comm_timeout_steps - 1 states in a row, then an emergency stop.
    for bit in [AxisStatus::COMM_TIMEOUT, AxisStatus::STALE] {
        let s = with(4, bit);
        let mut run = 0;
        for n in 1..=3 {
            let a = check_axis_status(&s, run, &l);
            run = a.unmeasured_run;
            assert_eq!(run, n);
            let expected = if n < 3 {
                (VerdictKind::Held, Reasons::BUS_FAULT)
            } else {
                (
                    VerdictKind::EmergencyStop,
                    Reasons::AXIS_FAULT | Reasons::BUS_FAULT,
                )
            };
            assert_eq!(kind_reasons(&a.decision), expected, "{bit} #{n}");
        }
        // Measured again: the run starts over.
        assert_eq!(
            check_axis_status(&[ok.bits(); N], run, &l).unmeasured_run,
            0
        );
    }
    // Holding and stopped-by-estop are not faults, but say the plan did not run.
    for bit in [AxisStatus::HOLDING, AxisStatus::STOPPED_BY_ESTOP] {
        let a = check_axis_status(&with(0, bit), 0, &l);
        assert_eq!((a.decision, a.holding), (Decision::APPROVED, true));
    }
    // Limits and in-position bits are information only.
    let a = check_axis_status(
        &with(0, AxisStatus::AT_MAX | AxisStatus::IN_POSITION),
        0,
        &l,
    );
    assert_eq!(a.decision, Decision::APPROVED);
}

#[test]
fn following_error_beyond_the_limit_stops_and_unmeasured_axes_are_skipped() {
    let limit = limits().following_error_limit_m;
    assert_eq!(limit, 0.0005);
    let expected = [L0; N];
    let status = [AxisStatus::ENABLED.bits(); N];
    let f = check_following(&[L0; N], &expected, &status, limit);
    assert_eq!((f.decision, f.error_m), (Decision::APPROVED, 0.0));
    let mut m = [L0; N];
    m[3] = L0 + 0.9 * limit;
    m[8] = L0 - 0.5 * limit;
    let f = check_following(&m, &expected, &status, limit);
    assert_eq!(f.decision, Decision::APPROVED);
    assert_eq!(f.axis, Some(3));
    m[8] = L0 - 1.5 * limit;
    let f = check_following(&m, &expected, &status, limit);
    assert_eq!(
        kind_reasons(&f.decision),
        (VerdictKind::EmergencyStop, Reasons::FOLLOWING_ERROR)
    );
    assert_eq!(f.axis, Some(8));
    assert!((f.error_m - 1.5 * limit).abs() < 1e-12);
    // The same length on an axis whose value is not a measurement is skipped.
    let mut s = status;
    s[8] |= AxisStatus::STALE.bits();
    assert_eq!(
        check_following(&m, &expected, &s, limit).decision,
        Decision::APPROVED
    );
    s[8] = AxisStatus::COMM_TIMEOUT.bits();
    assert_eq!(
        check_following(&m, &expected, &s, limit).decision,
        Decision::APPROVED
    );
    // NaN is never within the limit.
    let mut m = [L0; N];
    m[0] = f64::NAN;
    let f = check_following(&m, &expected, &status, limit);
    assert_eq!(f.decision.kind, VerdictKind::EmergencyStop);
    assert_eq!(f.axis, Some(0));
}

#[test]
fn built_verdicts_always_satisfy_the_contract() {
    let l = limits();
    let r = [0.3 * rated(); MAX_AXES];
    for d in [
        Decision::APPROVED,
        Decision::scaled(0.5, Reasons::RATE_LIMIT),
        Decision::held(Reasons::STROKE_MAX),
        Decision::emergency_stop(Reasons::FOLLOWING_ERROR | Reasons::LATCHED),
    ] {
        let v = build_verdict(9, 5, l.axis_count, 77, &d, &r);
        assert_eq!(v.validate(), Ok(()), "{d:?}");
        assert_eq!(v.kind(), Ok(d.kind));
        assert_eq!(v.reasons(), Ok(d.reasons));
        assert_eq!(
            (v.header.step, v.command_sequence, v.scale),
            (9, 77, d.scale)
        );
        if d.executes() {
            assert_eq!(v.rates(), &r[..N]);
            assert!(v.rates_mps[N..].iter().all(|&x| x == 0.0));
        } else {
            assert!(v.rates_mps.iter().all(|&x| x == 0.0));
        }
    }
    // A decision that would break the contract becomes a held verdict.
    let bad = Decision {
        kind: VerdictKind::Scaled,
        reasons: Reasons::RATE_LIMIT,
        scale: 1.0,
        cause: Reasons::RATE_LIMIT,
    };
    let v = build_verdict(9, 5, l.axis_count, 77, &bad, &r);
    assert_eq!(v.validate(), Ok(()));
    assert_eq!(v.kind(), Ok(VerdictKind::Held));
    assert_eq!(v.reasons(), Ok(Reasons::CONTRACT_VIOLATION));
}

// ---------------------------------------------------------------------------------------------
// the state machine

/// A supervisor driven through the timing contract with a perfect plant: the lengths follow
/// the executed verdicts exactly, and the commands predict them as the simulator does
/// (measured + executing · t() + commanded · t()).
struct Run {
    sup: Supervisor,
    step: u64,
    lengths: [f64; N],
    executing: [f64; N],
}

impl Run {
    /// Started: state 1 seen.
    fn new() -> Self {
        let mut run = Self {
            sup: Supervisor::new(limits()),
            step: 1,
            lengths: [L0; N],
            executing: [0.0; N],
        };
        let e = run.sup.on_state(&run.state());
        assert_eq!(e.verdict, None);
        run
    }

    fn state(&self) -> ActuatorState {
        let mut s = state(self.step);
        s.lengths_m[..N].copy_from_slice(&self.lengths);
        s
    }

    /// The command for the next step at `rates`.
    fn command(&self, rates: [f64; N]) -> JointRates {
        let mut c = command(self.step + 1, 0.0);
        for i in 0..N {
            c.rates_mps[i] = rates[i];
            c.predicted_lengths_m[i] = self.lengths[i] + (self.executing[i] + rates[i]) * t();
        }
        c
    }

    /// Judges `c`, checks the verdict and the status against the contract.
    fn judge(&mut self, c: &JointRates) -> (Verdict, Effects) {
        let e = self.sup.on_command(c, 10);
        let v = e.verdict.expect("a verdict for every command");
        assert_eq!(v.validate(), Ok(()));
        assert_eq!(v.header.step, c.header.step);
        assert_eq!(self.sup.status(11).validate(), Ok(()));
        (v, e)
    }

    /// The step boundary: the plant runs the verdict for the next step, then the proxy
    /// publishes the state of that step (with `offset` added to the lengths).
    fn boundary(&mut self, v: &Verdict, offset: [f64; N]) -> Effects {
        for i in 0..N {
            self.lengths[i] += self.executing[i] * t();
        }
        self.step += 1;
        self.executing.copy_from_slice(&v.rates_mps[..N]);
        let mut s = self.state();
        for i in 0..N {
            s.lengths_m[i] += offset[i];
        }
        let e = self.sup.on_state(&s);
        assert_eq!(self.sup.status(12).validate(), Ok(()));
        e
    }

    /// One full step at `rates`.
    fn step(&mut self, rates: [f64; N]) -> (Verdict, Effects) {
        let c = self.command(rates);
        let (v, e) = self.judge(&c);
        self.boundary(&v, [0.0; N]);
        (v, e)
    }

    fn status(&self) -> SupervisorStatus {
        let s = self.sup.status(13);
        assert_eq!(s.validate(), Ok(()));
        s
    }
}

fn reasons(v: &Verdict) -> Reasons {
    v.reasons().unwrap()
}

#[test]
fn supervisor_starts_approves_and_counts() {
    let mut sup = Supervisor::new(limits());
    assert_eq!(sup.mode(), SupervisorMode::Starting);
    assert_eq!(sup.status(1).validate(), Ok(()));
    // A command before any actuator state: held, out of sequence.
    let v = sup.on_command(&command(1, 0.0), 2).verdict.unwrap();
    assert_eq!(v.kind(), Ok(VerdictKind::Held));
    assert_eq!(reasons(&v), Reasons::OUT_OF_SEQUENCE);
    assert_eq!(sup.mode(), SupervisorMode::Starting);

    let mut run = Run::new();
    assert_eq!(run.sup.mode(), SupervisorMode::Starting);
    let rates = [0.5 * rated(); N];
    let (v, e) = run.step(rates);
    assert_eq!((v.kind(), v.scale), (Ok(VerdictKind::Approved), 1.0));
    assert_eq!(v.rates(), &rates);
    assert_eq!(v.command_sequence, 2);
    assert!(!e.estop);
    assert_eq!(run.sup.mode(), SupervisorMode::Running);
    for _ in 0..5 {
        assert_eq!(run.step(rates).0.kind(), Ok(VerdictKind::Approved));
    }
    let s = run.status();
    assert_eq!(s.mode(), Ok(SupervisorMode::Running));
    assert_eq!(s.header.step, 7);
    assert_eq!(
        (s.commands_checked, s.approved, s.scaled, s.held),
        (6, 6, 0, 0)
    );
    assert_eq!(s.latched_faults, 0);
    assert_eq!(s.last_reasons, 0);
}

#[test]
fn supervisor_scales_a_fast_command_to_exactly_rated_and_the_plan_still_follows() {
    let mut run = Run::new();
    let v0 = rated();
    run.step([0.5 * v0; N]);
    let mut fast = [0.5 * v0; N];
    fast[2] = 3.0 * v0;
    let (v, _) = run.step(fast);
    assert_eq!(v.kind(), Ok(VerdictKind::Scaled));
    assert_eq!(reasons(&v), Reasons::RATE_LIMIT);
    assert!((v.scale - 1.0 / 3.0).abs() < 1e-15);
    assert_eq!(v.rates_mps[2], v0);
    assert!(v.rates().iter().all(|r| r.abs() <= v0));
    // The next states meet the scaled plan: no following error.
    for _ in 0..4 {
        assert_eq!(run.step([0.5 * v0; N]).0.kind(), Ok(VerdictKind::Approved));
    }
    assert_eq!(run.sup.latched(), Reasons::EMPTY);
    assert_eq!(run.status().scaled, 1);
}

#[test]
fn supervisor_holds_a_stroke_violation_and_resumes_by_itself() {
    let mut run = Run::new();
    run.step([0.0; N]);
    let mut c = run.command([0.0; N]);
    c.predicted_lengths_m[6] = limits().soft_max_m + 0.001;
    let (v, e) = run.judge(&c);
    assert_eq!(v.kind(), Ok(VerdictKind::Held));
    assert_eq!(reasons(&v), Reasons::STROKE_MAX);
    assert!(v.rates_mps.iter().all(|&r| r == 0.0));
    assert!(!e.estop);
    run.boundary(&v, [0.0; N]);
    assert_eq!(run.sup.mode(), SupervisorMode::Holding);
    assert_eq!(run.status().last_reasons, Reasons::STROKE_MAX.bits());
    assert_eq!(run.step([0.0; N]).0.kind(), Ok(VerdictKind::Approved));
    assert_eq!(run.sup.mode(), SupervisorMode::Running);
    assert_eq!(run.status().held, 1);
}

#[test]
fn supervisor_a_plan_beyond_the_mechanical_range_latches_an_emergency_stop() {
    let mut run = Run::new();
    run.step([0.0; N]);
    let mut c = run.command([0.0; N]);
    c.predicted_lengths_m[11] = limits().mechanical_max_m + 0.001;
    let (v, e) = run.judge(&c);
    assert!(e.estop, "trigger the estop event");
    assert_eq!(
        (v.kind(), reasons(&v)),
        (Ok(VerdictKind::EmergencyStop), Reasons::STROKE_MAX)
    );
    assert!(v.rates_mps.iter().all(|&r| r == 0.0));
    assert_eq!(run.sup.latched(), Reasons::STROKE_MAX);
    run.boundary(&v, [0.0; N]);
    let (v, e) = run.step([0.0; N]);
    assert!(!e.estop);
    assert_eq!(
        (v.kind(), reasons(&v)),
        (
            Ok(VerdictKind::EmergencyStop),
            Reasons::STROKE_MAX | Reasons::LATCHED
        )
    );
    let s = run.status();
    assert_eq!(
        (s.mode(), s.emergency_stops, s.held),
        (Ok(SupervisorMode::EmergencyStop), 1, 0)
    );
}

#[test]
fn supervisor_scales_near_a_singularity_and_holds_at_it() {
    let l = limits();
    let mut run = Run::new();
    let mut c = run.command([0.5 * rated(); N]);
    c.sigma_min_task = (l.sigma_task.slow + l.sigma_task.stop) / 2.0;
    let (v, _) = run.judge(&c);
    assert_eq!(v.kind(), Ok(VerdictKind::Scaled));
    assert_eq!(reasons(&v), Reasons::SIGMA_TASK_LOW);
    assert!((v.rates_mps[0] - 0.25 * rated()).abs() < 1e-15);
    run.boundary(&v, [0.0; N]);
    let mut c = run.command([0.5 * rated(); N]);
    c.manipulability = l.manipulability.stop;
    let (v, _) = run.judge(&c);
    assert_eq!(v.kind(), Ok(VerdictKind::Held));
    assert_eq!(reasons(&v), Reasons::MANIPULABILITY_LOW);
}

#[test]
fn supervisor_rejects_stale_duplicate_and_broken_commands() {
    let mut run = Run::new();
    run.step([0.0; N]);
    // A command for the step already running.
    let mut c = run.command([0.0; N]);
    c.header.step -= 1;
    c.source_step -= 1;
    let (v, _) = run.judge(&c);
    assert_eq!(
        (v.kind(), reasons(&v)),
        (Ok(VerdictKind::Held), Reasons::STALE_COMMAND)
    );
    // The right one, then a duplicate for the same step.
    let c = run.command([0.0; N]);
    assert_eq!(run.judge(&c).0.kind(), Ok(VerdictKind::Approved));
    let (v, _) = run.judge(&c);
    assert_eq!(reasons(&v), Reasons::OUT_OF_SEQUENCE);
    // A NaN that reached the supervisor unvalidated.
    let mut bad = run.command([0.0; N]);
    bad.header.step += 1;
    bad.source_step += 1;
    run.sup.on_state(&state(run.step + 1));
    run.step += 1;
    bad.rates_mps[0] = f64::NAN;
    let (v, _) = run.judge(&bad);
    assert_eq!(
        (v.kind(), reasons(&v)),
        (
            Ok(VerdictKind::Held),
            Reasons::NON_FINITE | Reasons::CONTRACT_VIOLATION
        )
    );
    assert!(v.rates_mps.iter().all(|&r| r == 0.0));
    // One the subscriber dropped: the due step is held with the reason.
    let due = run.step + 1;
    run.sup.on_state(&state(run.step));
    let e = run.sup.on_command_rejected(
        ContractError::NotFinite {
            field: "rates_mps",
            index: 0,
        },
        20,
    );
    let v = e.verdict.unwrap();
    assert_eq!(v.validate(), Ok(()));
    assert_eq!((v.header.step, v.command_sequence), (due, 0));
    assert_eq!(
        reasons(&v),
        Reasons::NON_FINITE | Reasons::CONTRACT_VIOLATION
    );
    let e = run.sup.on_command_rejected(
        ContractError::BadEnum {
            name: "ScenarioStage",
            value: 0,
        },
        21,
    );
    assert_eq!(reasons(&e.verdict.unwrap()), Reasons::CONTRACT_VIOLATION);
    let s = run.status();
    assert_eq!(s.contract_violations, 3);
    assert_eq!(s.latched_faults, 0);
}

#[test]
fn supervisor_holds_commands_after_a_broken_or_foreign_actuator_state() {
    let mut run = Run::new();
    run.step([0.0; N]);
    let mut bad = run.state();
    bad.header.step += 1;
    bad.lengths_m[0] = f64::NAN;
    run.sup.on_state(&bad);
    assert_eq!(run.status().contract_violations, 1);
    // The command computed from it: from a state the supervisor never accepted.
    let mut c = run.command([0.0; N]);
    c.header.step += 1;
    c.source_step += 1;
    let (v, _) = run.judge(&c);
    assert_eq!(v.kind(), Ok(VerdictKind::Held));
    assert_eq!(
        reasons(&v),
        Reasons::OUT_OF_SEQUENCE | Reasons::CONTRACT_VIOLATION
    );
    // A valid state of another rig (9 axes).
    let mut foreign = ActuatorState::new(run.step + 1, 1, 9);
    for i in 0..9 {
        foreign.lengths_m[i] = L0;
    }
    run.sup.on_state(&foreign);
    assert_eq!(run.status().contract_violations, 2);
}

#[test]
fn supervisor_following_error_latches_an_emergency_stop_until_reset() {
    let mut run = Run::new();
    let v0 = rated();
    for _ in 0..3 {
        run.step([0.8 * v0; N]);
    }
    // Within the limit: nothing.
    let c = run.command([0.8 * v0; N]);
    let (v, _) = run.judge(&c);
    let mut off = [0.0; N];
    off[4] = 0.9 * limits().following_error_limit_m;
    assert!(!run.boundary(&v, off).estop);
    assert_eq!(run.sup.latched(), Reasons::EMPTY);
    // Beyond it: latched at once (the estop event), before the next command.
    let c = run.command([0.8 * v0; N]);
    let (v, _) = run.judge(&c);
    let mut off = [0.0; N];
    off[9] = -0.0012;
    let e = run.boundary(&v, off);
    assert!(e.estop, "trigger the estop event");
    assert_eq!(e.verdict, None);
    assert_eq!(run.sup.latched(), Reasons::FOLLOWING_ERROR);
    let s = run.status();
    assert_eq!(s.mode(), Ok(SupervisorMode::EmergencyStop));
    assert_eq!(s.emergency_stops, 1);
    // Every command now: emergency stop, latched, whatever it says.
    for _ in 0..3 {
        let (v, e) = run.step([0.1 * v0; N]);
        assert_eq!(v.kind(), Ok(VerdictKind::EmergencyStop));
        assert_eq!(reasons(&v), Reasons::FOLLOWING_ERROR | Reasons::LATCHED);
        assert!(v.rates_mps.iter().all(|&r| r == 0.0));
        assert!(!e.estop, "the event fires once per latch");
    }
    assert_eq!(run.status().emergency_stops, 1);
    // Reset: cleared, holding until a command passes, then running.
    let reset = Control::new(run.step, 1, ControlCommand::Reset, 42);
    let e = run.sup.on_control(&reset);
    assert!(e.reset);
    let s = run.status();
    assert_eq!(
        (s.latched_faults, s.resets, s.mode()),
        (0, 1, Ok(SupervisorMode::Holding))
    );
    let (v, _) = run.step([0.1 * v0; N]);
    assert_eq!(v.kind(), Ok(VerdictKind::Approved));
    assert_eq!(run.sup.mode(), SupervisorMode::Running);
    // A reset with nothing latched is ignored.
    assert!(!run.sup.on_control(&reset).reset);
    assert_eq!(run.status().resets, 1);
}

#[test]
fn supervisor_following_error_is_judged_against_the_scaled_plan() {
    let mut run = Run::new();
    let v0 = rated();
    run.step([0.5 * v0; N]);
    // The command asks for 100x rated on one axis, the proxy runs the scaled verdict: the
    // check compares the next state with the scaled plan (the unscaled prediction would be
    // 11 mm off).
    let mut fast = [0.5 * v0; N];
    fast[0] = 100.0 * v0;
    let (v, _) = run.step(fast);
    assert_eq!(v.kind(), Ok(VerdictKind::Scaled));
    for _ in 0..3 {
        let (v, e) = run.step([0.5 * v0; N]);
        assert_eq!(v.kind(), Ok(VerdictKind::Approved));
        assert!(!e.estop);
    }
    assert_eq!(run.sup.latched(), Reasons::EMPTY);
}

#[test]
fn supervisor_skips_the_following_check_when_the_plan_did_not_run() {
    let mut run = Run::new();
    let v0 = rated();
    for _ in 0..3 {
        run.step([v0; N]);
    }
    // (a) The proxy missed the boundary and held instead of running verdict 5: it says so
    // with the holding bit; the lengths are far from the plan, but that is no following
    // error.
    let c = run.command([v0; N]);
    assert_eq!(run.judge(&c).0.kind(), Ok(VerdictKind::Approved));
    for i in 0..N {
        run.lengths[i] += run.executing[i] * t();
    }
    run.step += 1;
    run.executing = [0.0; N];
    let mut s = run.state();
    s.lengths_m[0] += 0.002;
    s.axis_status[0] |= AxisStatus::HOLDING.bits();
    assert!(!run.sup.on_state(&s).estop);
    // (b) The next state has a plan (verdict 5 was approved), but the state before it says
    // the proxy held: not compared.
    let mut c = run.command([v0; N]);
    c.predicted_lengths_m[0] = limits().soft_max_m + 0.01;
    let (v, _) = run.judge(&c);
    assert_eq!(
        (v.kind(), reasons(&v)),
        (Ok(VerdictKind::Held), Reasons::STROKE_MAX)
    );
    let mut off = [0.0; N];
    off[1] = 0.003;
    assert!(!run.boundary(&v, off).estop);
    // (c) After a held verdict there is no plan to compare with.
    let (v, _) = run.judge(&run.command([v0; N]));
    assert_eq!(v.kind(), Ok(VerdictKind::Approved));
    assert!(!run.boundary(&v, off).estop);
    assert_eq!(run.sup.latched(), Reasons::EMPTY);
    // ... and with a plan again, the same offset trips (verdicts 7 and 8 both executed).
    run.step([v0; N]);
    let (v, _) = run.judge(&run.command([v0; N]));
    assert!(run.boundary(&v, off).estop);
    assert_eq!(run.sup.latched(), Reasons::FOLLOWING_ERROR);
}

#[test]
fn supervisor_axis_faults_latch_and_relatch_while_they_persist() {
    let mut run = Run::new();
    run.step([0.0; N]);
    let mut s = run.state();
    s.header.step += 1;
    run.step += 1;
    s.axis_status[10] |= AxisStatus::ALARM.bits();
    let e = run.sup.on_state(&s);
    assert!(e.estop);
    assert_eq!(run.sup.latched(), Reasons::AXIS_FAULT);
    let (v, _) = run.judge(&run.command([0.0; N]));
    assert_eq!(reasons(&v), Reasons::AXIS_FAULT | Reasons::LATCHED);
    // A new emergency-stop finding while latched is latched too (no second event).
    let mut c = run.command([0.0; N]);
    c.predicted_lengths_m[0] = 0.7;
    let (v, e) = run.judge(&c);
    assert!(!e.estop);
    assert_eq!(
        reasons(&v),
        Reasons::AXIS_FAULT | Reasons::STROKE_MAX | Reasons::LATCHED
    );
    assert_eq!(run.sup.latched(), Reasons::AXIS_FAULT | Reasons::STROKE_MAX);
    assert_eq!(run.status().emergency_stops, 1);
    // Reset while the alarm is still reported: latched again at the next state.
    run.sup
        .on_control(&Control::new(0, 1, ControlCommand::Reset, 1));
    assert_eq!(run.sup.latched(), Reasons::EMPTY);
    s.header.step += 1;
    run.step += 1;
    assert!(run.sup.on_state(&s).estop);
    assert_eq!(run.status().emergency_stops, 2);
}

#[test]
fn supervisor_unmeasured_axis_holds_then_latches() {
    let mut run = Run::new();
    run.step([0.0; N]);
    for n in 1..=3 {
        let c = run.command([0.0; N]);
        let (v, _) = run.judge(&c);
        if n == 1 {
            assert_eq!(v.kind(), Ok(VerdictKind::Approved));
        } else {
            assert_eq!(
                (v.kind(), reasons(&v)),
                (Ok(VerdictKind::Held), Reasons::BUS_FAULT),
                "#{n}"
            );
        }
        run.step += 1;
        let mut s = run.state();
        s.axis_status[3] |= AxisStatus::COMM_TIMEOUT.bits();
        let e = run.sup.on_state(&s);
        assert_eq!(e.estop, n == 3, "#{n}");
    }
    assert_eq!(run.sup.latched(), Reasons::AXIS_FAULT | Reasons::BUS_FAULT);
}

#[test]
fn supervisor_simulator_and_proxy_silence() {
    // Before the simulator's first command, silence is not counted.
    let mut sup = Supervisor::new(limits());
    assert_eq!(sup.on_simulator_silent(1).verdict, None);
    assert_eq!(sup.on_proxy_silent().verdict, None);
    assert_eq!(sup.status(1).missed_deadlines(), 0);

    let mut run = Run::new();
    run.step([0.0; N]);
    assert_eq!(run.sup.mode(), SupervisorMode::Running);
    // The simulator misses the deadline: the due step gets a no_command hold.
    let due = run.step + 1;
    let e = run.sup.on_simulator_silent(30);
    let v = e.verdict.expect("a no_command verdict");
    assert_eq!(v.validate(), Ok(()));
    assert_eq!((v.header.step, v.command_sequence), (due, 0));
    assert_eq!(v.kind(), Ok(VerdictKind::Held));
    assert_eq!(reasons(&v), Reasons::NO_COMMAND | Reasons::SIMULATOR_SILENT);
    let s = run.status();
    assert_eq!(s.mode(), Ok(SupervisorMode::Holding));
    assert_eq!(s.missed_deadlines_simulator, 1);
    assert!(s
        .last_reasons()
        .unwrap()
        .contains(Reasons::SIMULATOR_SILENT));
    // Still silent, same step: counted, no second verdict.
    assert_eq!(run.sup.on_simulator_silent(31).verdict, None);
    assert_eq!(run.status().missed_deadlines_simulator, 2);
    // Its command for that step comes late: stale.
    let c = run.command([0.0; N]);
    let (v, _) = run.judge(&c);
    assert_eq!(reasons(&v), Reasons::STALE_COMMAND);
    run.boundary(&v, [0.0; N]);
    // Back: running.
    assert_eq!(run.step([0.0; N]).0.kind(), Ok(VerdictKind::Approved));
    assert_eq!(run.sup.mode(), SupervisorMode::Running);

    // The proxy misses its deadline: holding; a command meanwhile is held.
    run.sup.on_proxy_silent();
    let s = run.status();
    assert_eq!(s.mode(), Ok(SupervisorMode::Holding));
    assert_eq!(s.missed_deadlines_proxy, 1);
    assert!(s.last_reasons().unwrap().contains(Reasons::PROXY_SILENT));
    let (v, _) = run.judge(&run.command([0.0; N]));
    assert_eq!(reasons(&v), Reasons::PROXY_SILENT);
    run.boundary(&v, [0.0; N]);
    assert_eq!(run.step([0.0; N]).0.kind(), Ok(VerdictKind::Approved));
    assert_eq!(run.sup.mode(), SupervisorMode::Running);
}

#[test]
fn supervisor_operator_estop_shutdown_and_broken_requests() {
    let mut run = Run::new();
    run.step([0.0; N]);
    let e = run
        .sup
        .on_control(&Control::new(0, 1, ControlCommand::EmergencyStop, 7));
    assert!(e.estop);
    assert_eq!(run.sup.latched(), Reasons::OPERATOR_ESTOP);
    let (v, _) = run.judge(&run.command([0.0; N]));
    assert_eq!(reasons(&v), Reasons::OPERATOR_ESTOP | Reasons::LATCHED);
    // While latched, the simulator's silence gives emergency-stop verdicts too.
    run.boundary(&v, [0.0; N]);
    let v = run.sup.on_simulator_silent(3).verdict.unwrap();
    assert_eq!(v.kind(), Ok(VerdictKind::EmergencyStop));
    assert!(reasons(&v).contains(Reasons::LATCHED | Reasons::NO_COMMAND));
    // A broken request is counted and ignored.
    let mut bad = Control::new(0, 1, ControlCommand::Reset, 7);
    bad.command = 9;
    assert!(!run.sup.on_control(&bad).reset);
    assert_eq!(run.sup.latched(), Reasons::OPERATOR_ESTOP);
    assert_eq!(run.status().contract_violations, 1);
    let e = run
        .sup
        .on_control(&Control::new(0, 1, ControlCommand::Shutdown, 7));
    assert!(e.shutdown);
    assert_eq!(run.sup.mode(), SupervisorMode::Stopping);
    assert_eq!(run.status().validate(), Ok(()));
}

#[test]
fn supervisor_rebases_on_a_restarted_proxy() {
    let mut run = Run::new();
    for _ in 0..4 {
        run.step([0.0; N]);
    }
    // The proxy restarts at step 1: the next command (step 2 from state 1) is accepted.
    run.step = 1;
    run.sup.on_state(&run.state());
    let (v, _) = run.judge(&run.command([0.0; N]));
    assert_eq!(v.kind(), Ok(VerdictKind::Approved));
}

#[test]
fn the_checking_path_does_not_allocate() {
    let mut run = Run::new();
    let v0 = rated();
    run.step([0.5 * v0; N]);
    let mut fast = [0.5 * v0; N];
    fast[1] = 2.0 * v0;
    let c = run.command(fast);
    let s = state(run.step + 1);
    let mut sup = run.sup.clone();
    let n = allocations_in(|| {
        let v = sup.on_command(&c, 1).verdict.unwrap();
        let _ = std::hint::black_box(v);
        sup.on_state(&s);
        let _ = std::hint::black_box(sup.status(2));
        let _ = sup.on_simulator_silent(3);
        let _ = sup.on_proxy_silent();
        let _ = sup.on_command_rejected(
            ContractError::NotFinite {
                field: "rates_mps",
                index: 0,
            },
            4,
        );
        let _ = sup.on_control(&Control::new(0, 1, ControlCommand::EmergencyStop, 1));
        let _ = sup.on_control(&Control::new(0, 1, ControlCommand::Reset, 1));
        let _ = std::hint::black_box(check_rates(&c.rates_mps[..N], sup.limits()));
    });
    assert_eq!(n, 0, "allocations on the checking path");
}

/// The real control law, one step ahead as the simulator runs it (measured + the executing
/// verdict's rates predict the next step's start), a perfect plant that runs every verdict:
/// every step of every shipped scenario passes, unscaled or scaled for the rate only.
#[test]
fn the_shipped_scenarios_pass_the_supervisor_step_by_step() {
    use controller::control::{Controller, Stage};
    use controller::scenario::{Scenario, SHIPPED};
    let rig = rig();
    let period = t();
    for (name, _) in SHIPPED {
        let scenario = Scenario::load(name, rig).unwrap();
        let mut sup = Supervisor::new(limits());
        let mut lengths = [scenario.start_length_m; N];
        let mut executing = [0.0; N];
        let mut k = 1;
        let mut controller: Option<Controller> = None;
        let (mut approved, mut scaled) = (0, 0);
        let mut state_k = state(k);
        state_k.lengths_m[..N].copy_from_slice(&lengths);
        sup.on_state(&state_k);
        let max_steps = (scenario.time_limit_s / period) as u64 + 10;
        let outcome = loop {
            let mut start = [0.0; N];
            for i in 0..N {
                start[i] = lengths[i] + executing[i] * period;
            }
            let c = match &mut controller {
                Some(c) => c,
                None => controller.insert(Controller::new(rig, &scenario, &start).unwrap()),
            };
            let cmd = c.step(&start).unwrap();
            let mut jr = JointRates::new(k + 1, 1, N as u32);
            jr.header.sequence = k;
            jr.source_step = k;
            jr.period_s = period;
            jr.stage = match (cmd.finished, cmd.stage) {
                (Some(o), _) if o.is_success() => ScenarioStage::Docked,
                (Some(_), _) => ScenarioStage::Aborted,
                (None, Stage::Approach) => ScenarioStage::Approach,
                (None, Stage::InverseKinematics) => ScenarioStage::Docking,
            }
            .raw();
            for i in 0..N {
                jr.rates_mps[i] = cmd.rates[i];
                jr.predicted_lengths_m[i] = start[i] + cmd.rates[i] * period;
            }
            let finite_or = |x: f64, v: f64| if x.is_finite() { x } else { v };
            jr.sigma_min_task = finite_or(cmd.sigma_min, f64::MAX);
            jr.sigma_min_jd = finite_or(cmd.sigma_min_fixed, f64::MAX);
            jr.manipulability = finite_or(cmd.manipulability, 0.0);
            let v = sup.on_command(&jr, 1).verdict.unwrap();
            match v.kind().unwrap() {
                VerdictKind::Approved => approved += 1,
                VerdictKind::Scaled => {
                    assert_eq!(reasons(&v), Reasons::RATE_LIMIT, "{name} step {}", k + 1);
                    scaled += 1;
                }
                other => panic!("{name} step {}: {other} {}", k + 1, reasons(&v)),
            }
            // The boundary: the plant ran the executing verdict; the next one takes over.
            for i in 0..N {
                lengths[i] += executing[i] * period;
            }
            k += 1;
            executing.copy_from_slice(&v.rates_mps[..N]);
            let mut s = state(k);
            s.lengths_m[..N].copy_from_slice(&lengths);
            let e = sup.on_state(&s);
            assert!(!e.estop, "{name} step {k}: {}", sup.latched());
            if let Some(o) = cmd.finished {
                break o;
            }
            assert!(k < max_steps, "{name}: no end after {k} steps");
        };
        assert_eq!(sup.latched(), Reasons::EMPTY);
        eprintln!(
            "{name}: {} after {k} steps, {approved} approved, {scaled} scaled (rate)",
            outcome.as_str()
        );
    }
}

#[test]
fn supervisor_shows_the_proxys_latch_holds_meanwhile_and_adds_no_latch_of_its_own() {
    let mut run = Run::new();
    run.step([0.0; N]);
    // The proxy latched a bus fault: shown (in latched_faults and proxy_latched), mode
    // holding, commands held with `latched` and its reasons; its unmeasured axes do not
    // latch here too however long it lasts.
    for _ in 0..5 {
        run.step += 1;
        let mut s = run.state();
        s.latched = Reasons::BUS_FAULT.bits();
        s.axis_status[..N].fill((AxisStatus::STALE | AxisStatus::HOLDING).bits());
        let e = run.sup.on_state(&s);
        assert!(!e.estop);
        let (v, _) = run.judge(&run.command([0.0; N]));
        assert_eq!(
            (v.kind(), reasons(&v)),
            (Ok(VerdictKind::Held), Reasons::LATCHED | Reasons::BUS_FAULT)
        );
    }
    let s = run.status();
    assert_eq!(s.mode(), Ok(SupervisorMode::Holding));
    assert_eq!(s.proxy_latched, Reasons::BUS_FAULT.bits());
    assert_eq!(s.latched_faults, Reasons::BUS_FAULT.bits());
    assert_eq!(run.sup.latched(), Reasons::EMPTY);
    // A reset of the proxy's latch alone is taken (counted: `vgt reset` sees it was); the
    // proxy clears its latch on the same request.
    let e = run
        .sup
        .on_control(&Control::new(run.step, 1, ControlCommand::Reset, 1));
    assert!(e.reset);
    assert_eq!(run.status().resets, 1);
    // Its latch clears (a reset, or by itself): running again at the next command.
    run.step += 1;
    run.sup.on_state(&run.state());
    let (v, _) = run.judge(&run.command([0.0; N]));
    assert_eq!(v.kind(), Ok(VerdictKind::Approved));
    assert_eq!(run.status().latched_faults, 0);
}

#[test]
fn supervisor_ends_a_run_held_by_a_latch_for_its_timeout() {
    let mut run = Run::new();
    let timeout = 1_000;
    assert_eq!(run.sup.latch_expired(0, timeout), None);
    run.step += 1;
    let mut s = run.state();
    s.latched = Reasons::BUS_FAULT.bits();
    run.sup.on_state(&s);
    // The clock starts at the first look with a latch.
    assert_eq!(run.sup.latch_expired(5_000, timeout), None);
    assert_eq!(run.sup.latch_expired(5_999, timeout), None);
    assert_eq!(
        run.sup.latch_expired(6_000, timeout),
        Some(Reasons::BUS_FAULT | Reasons::LATCH_TIMEOUT)
    );
    // Cleared meanwhile: the clock stops and starts afresh with the next latch.
    run.step += 1;
    run.sup.on_state(&run.state());
    assert_eq!(run.sup.latch_expired(7_000, timeout), None);
    run.sup
        .on_control(&Control::new(0, 0, ControlCommand::EmergencyStop, 1));
    assert_eq!(run.sup.latch_expired(8_000, timeout), None);
    assert_eq!(
        run.sup.latch_expired(9_000, timeout),
        Some(Reasons::OPERATOR_ESTOP | Reasons::LATCH_TIMEOUT)
    );
    run.sup
        .end(Reasons::OPERATOR_ESTOP | Reasons::LATCH_TIMEOUT);
    let s = run.status();
    assert_eq!(s.mode(), Ok(SupervisorMode::Stopping));
    assert!(s.last_reasons().unwrap().contains(Reasons::LATCH_TIMEOUT));
}

#[test]
fn supervisor_stops_when_the_proxy_ran_a_verdict_it_did_not_give() {
    // The proxy reports running the verdict it was given (sequence 41), edited by `edit`:
    // whether that latched an emergency stop.
    let stops = |edit: fn(&mut ActuatorState)| {
        let mut run = Run::new();
        let (v, _) = run.judge(&run.command([0.5 * rated(); N]));
        run.sup.on_published(&v, 41);
        run.step += 1;
        let mut s = run.state();
        s.executed_verdict = 41;
        s.executed_rates_mps[..N].copy_from_slice(&v.rates_mps[..N]);
        edit(&mut s);
        let estop = run.sup.on_state(&s).estop;
        assert_eq!(estop, run.sup.latched() == Reasons::FOREIGN_PUBLISHER);
        estop
    };
    // Its own verdict, reported back exactly: fine.
    assert!(!stops(|_| {}));
    // Another sequence, or the same with other rates: an emergency stop that says so.
    assert!(stops(|s| s.executed_verdict = 7));
    assert!(stops(|s| s.executed_rates_mps[0] += 1.6e-3));
}

#[test]
fn supervisor_counts_and_shows_foreign_samples_and_comes_up_latched_after_a_restart() {
    let mut run = Run::new();
    run.sup.on_foreign();
    run.step += 1;
    let mut s = run.state();
    s.foreign_verdicts = 3;
    run.sup.on_state(&s);
    let st = run.status();
    assert_eq!((st.foreign_samples, st.proxy_foreign_verdicts), (1, 3));
    assert!(st
        .last_reasons()
        .unwrap()
        .contains(Reasons::FOREIGN_PUBLISHER));
    // Shown for a while, then no longer.
    run.step += 30;
    let mut s = run.state();
    s.foreign_verdicts = 3;
    run.sup.on_state(&s);
    assert!(!run
        .status()
        .last_reasons()
        .unwrap()
        .contains(Reasons::FOREIGN_PUBLISHER));

    let mut sup = Supervisor::new(limits());
    sup.restarted();
    assert_eq!(sup.mode(), SupervisorMode::EmergencyStop);
    assert_eq!(sup.latched(), Reasons::RESTARTED);
    sup.on_control(&Control::new(0, 0, ControlCommand::Reset, 1));
    assert_eq!(sup.latched(), Reasons::EMPTY);
}
