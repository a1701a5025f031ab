//! The simulator's one-step-ahead bookkeeping, without transport: what step k runs decides
//! where step k+1 starts, out-of-order and malformed states are refused, and a step after
//! the first allocates nothing.

// Index loops compare several arrays axis by axis; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

use controller::rig::Rig;
use controller::scenario::Scenario;
use shared_types::{ActuatorState, Reasons, Verdict, VerdictKind};
use simulator::{SimulatorCore, SimulatorError};
#[global_allocator]
static ALLOCATOR: test_support::CountingAllocator = test_support::CountingAllocator;
use test_support::counting_allocator::allocations;

fn state(step: u64, lengths: &[f64]) -> ActuatorState {
    let mut s = ActuatorState::new(step, 0, lengths.len() as u32);
    s.lengths_m[..lengths.len()].copy_from_slice(lengths);
    s
}

fn approved(step: u64, rates: &[f64]) -> Verdict {
    let mut v = Verdict::new(
        step,
        0,
        rates.len() as u32,
        VerdictKind::Approved,
        Reasons::default(),
    );
    v.rates_mps[..rates.len()].copy_from_slice(rates);
    v
}

/// A length on the encoder grid near `l`, as the drives read back.
fn on_grid(rig: &Rig, l: f64) -> f64 {
    let (o, p) = (rig.actuator.min_length_m, rig.metres_per_pulse());
    o + ((l - o) / p).round() * p
}

#[test]
fn the_next_step_starts_where_the_approved_command_of_this_one_ends() {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("dual-docking", &rig).unwrap(); // straight to stage 2
    let t = rig.control.period_s;
    let pulse = rig.metres_per_pulse();
    let mut core = SimulatorCore::new(&rig, &scenario);
    let l0 = vec![on_grid(&rig, 0.51); 12];
    let first = core.on_state(&state(0, &l0), None, 1).unwrap();
    assert_eq!((first.header.step, first.source_step), (1, 0));
    // Nothing ran in step 0: step 1 starts at the measured lengths.
    for i in 0..12 {
        let expect = l0[i] + first.rates_mps[i] * t;
        assert!((first.predicted_lengths_m[i] - expect).abs() < 1e-15);
    }
    // Step 1 runs the approved rates; its read-back comes a little into the step, the
    // axes a pulse on their way (and the proxy's referral a little short of the start):
    // step 1 started on the targets of step 0, step 2 starts on those of step 1, the
    // commanded lengths on the encoder grid.
    let v = approved(1, &first.rates_mps[..12]);
    let l1: Vec<f64> = (0..12)
        .map(|i| l0[i] + pulse * first.rates_mps[i].signum() * if i % 2 == 0 { 1.0 } else { -0.4 })
        .collect();
    let second = core.on_state(&state(1, &l1), Some(&v), 2).unwrap();
    assert_eq!((second.header.step, second.source_step), (2, 1));
    for i in 0..12 {
        let start_of_2 = on_grid(&rig, l0[i] + first.rates_mps[i] * t);
        let expect = start_of_2 + second.rates_mps[i] * t;
        assert!(
            (second.predicted_lengths_m[i] - expect).abs() < 1e-12,
            "axis {i}"
        );
    }
    // An axis read far from its targets (stopped, say) starts where it was read: the
    // plain prediction, the read-back plus the step's rates.
    let mut c = SimulatorCore::new(&rig, &scenario);
    let out = c.on_state(&state(0, &l0), None, 0).unwrap();
    let v = approved(1, &out.rates_mps[..12]);
    let mut far = l0.clone();
    far[3] += 0.002;
    let next = c.on_state(&state(1, &far), Some(&v), 0).unwrap();
    let expect = far[3] + out.rates_mps[3] * t + next.rates_mps[3] * t;
    assert!((next.predicted_lengths_m[3] - expect).abs() < 1e-12);
    // A verdict for another step, or a held one, runs nothing.
    for v in [approved(9, &second.rates_mps[..12]), {
        let mut h = approved(2, &[0.0; 12]);
        h.kind = VerdictKind::Held.raw();
        h
    }] {
        let mut c = SimulatorCore::new(&rig, &scenario);
        c.on_state(&state(1, &l1), None, 0).unwrap();
        let out = c.on_state(&state(2, &l1), Some(&v), 0).unwrap();
        for i in 0..12 {
            let expect = on_grid(&rig, l1[i]) + out.rates_mps[i] * t;
            assert!((out.predicted_lengths_m[i] - expect).abs() < 1e-12);
        }
    }
}

#[test]
fn stale_and_malformed_states_are_refused() {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("dual-docking", &rig).unwrap();
    let mut core = SimulatorCore::new(&rig, &scenario);
    let l = vec![0.51; 12];
    core.on_state(&state(5, &l), None, 0).unwrap();
    assert!(matches!(
        core.on_state(&state(5, &l), None, 0),
        Err(SimulatorError::OutOfOrder { last: 5, got: 5 })
    ));
    assert!(matches!(
        core.on_state(&state(3, &l), None, 0),
        Err(SimulatorError::OutOfOrder { .. })
    ));
    assert!(matches!(
        core.on_state(&state(6, &l[..9]), None, 0),
        Err(SimulatorError::AxisCount {
            expected: 12,
            got: 9
        })
    ));
}

#[test]
fn a_step_after_the_first_allocates_nothing() {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("docking", &rig).unwrap();
    let mut core = SimulatorCore::new(&rig, &scenario);
    let mut l = vec![0.51; 12];
    let mut verdict = None;
    core.on_state(&state(0, &l), None, 0).unwrap();
    for k in 1..200 {
        let s = state(k, &l);
        let before = allocations();
        let out = core.on_state(&s, verdict.as_ref(), 0).unwrap();
        assert_eq!(allocations(), before, "step {k} allocated");
        if let Some(v) = &verdict {
            let v: &Verdict = v;
            for (x, r) in l.iter_mut().zip(v.rates()) {
                *x += r * rig.control.period_s;
            }
        }
        verdict = Some(approved(k + 1, &out.rates_mps[..12]));
    }
}
