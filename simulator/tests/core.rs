//! The simulator's one-step-ahead bookkeeping, without transport: what the proxy executed in
//! step k decides where step k+1 starts, malformed states are refused, a replayed state is
//! skipped, a restarted proxy's steps are taken, a simulator resumed from a checkpoint plans
//! exactly what the first one would have, and a step after the first allocates nothing.

// Index loops compare several arrays axis by axis; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

use controller::control::Controller;
use controller::rig::Rig;
use controller::scenario::Scenario;
use shared_types::{ActuatorState, JointRates, Payload, ScenarioStage};
use simulator::{SimulatorCore, SimulatorError};
#[global_allocator]
static ALLOCATOR: test_support::CountingAllocator = test_support::CountingAllocator;
use test_support::counting_allocator::allocations;

/// The state of `step`: the lengths at its start, and `executed` the rates the proxy
/// released in it (the verdict with sequence 1, when any).
fn state(step: u64, lengths: &[f64], executed: Option<&[f64]>) -> ActuatorState {
    let mut s = ActuatorState::new(step, 0, lengths.len() as u32);
    s.lengths_m[..lengths.len()].copy_from_slice(lengths);
    if let Some(r) = executed {
        s.executed_verdict = 1;
        s.executed_rates_mps[..r.len()].copy_from_slice(r);
    }
    s.validate().expect("a valid state");
    s
}

fn rates(core: &mut SimulatorCore, s: &ActuatorState) -> JointRates {
    core.on_state(s, 0)
        .unwrap()
        .unwrap_or_else(|| panic!("step {} taken as a duplicate", s.header.step))
}

/// A length on the encoder grid near `l`, as the drives read back.
fn on_grid(rig: &Rig, l: f64) -> f64 {
    let (o, p) = (rig.actuator.min_length_m, rig.metres_per_pulse());
    o + ((l - o) / p).round() * p
}

#[test]
fn the_next_step_starts_where_what_the_proxy_executed_ends() {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("dual-docking", &rig).unwrap(); // straight to stage 2
    let t = rig.control.period_s;
    let pulse = rig.metres_per_pulse();
    let mut core = SimulatorCore::new(&rig, &scenario);
    let l0 = vec![on_grid(&rig, 0.51); 12];
    let first = rates(&mut core, &state(0, &l0, None));
    assert_eq!((first.header.step, first.source_step), (1, 0));
    // Nothing ran in step 0: step 1 starts at the measured lengths.
    for i in 0..12 {
        let expect = l0[i] + first.rates_mps[i] * t;
        assert!((first.predicted_lengths_m[i] - expect).abs() < 1e-15);
    }
    // Step 1 runs the rates the proxy executed; its read-back comes a little into the step,
    // the axes a pulse on their way (and the proxy's referral a little short of the start):
    // step 1 started on the targets of step 0, step 2 starts on those of step 1, the
    // commanded lengths on the encoder grid.
    let l1: Vec<f64> = (0..12)
        .map(|i| l0[i] + pulse * first.rates_mps[i].signum() * if i % 2 == 0 { 1.0 } else { -0.4 })
        .collect();
    let second = rates(&mut core, &state(1, &l1, Some(&first.rates_mps[..12])));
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
    let out = rates(&mut c, &state(0, &l0, None));
    let mut far = l0.clone();
    far[3] += 0.002;
    let next = rates(&mut c, &state(1, &far, Some(&out.rates_mps[..12])));
    let expect = far[3] + out.rates_mps[3] * t + next.rates_mps[3] * t;
    assert!((next.predicted_lengths_m[3] - expect).abs() < 1e-12);
    // A held step (nothing executed) runs nothing.
    let mut c = SimulatorCore::new(&rig, &scenario);
    rates(&mut c, &state(1, &l1, None));
    let out = rates(&mut c, &state(2, &l1, None));
    for i in 0..12 {
        let expect = on_grid(&rig, l1[i]) + out.rates_mps[i] * t;
        assert!((out.predicted_lengths_m[i] - expect).abs() < 1e-12);
    }
}

#[test]
fn planning_apart_holds_still_until_the_plan_is_installed_then_plans_what_in_line_would() {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("docking", &rig).unwrap(); // stage 1 is planned
    let l0 = vec![on_grid(&rig, 0.51); 12];
    let mut in_line = SimulatorCore::new(&rig, &scenario);
    let planned = rates(&mut in_line, &state(0, &l0, None));
    assert_eq!(planned.stage(), Ok(ScenarioStage::Approach));

    let mut apart = SimulatorCore::new(&rig, &scenario).plan_apart();
    assert_eq!(
        apart.plan_request(),
        None,
        "nothing to plan from before a state"
    );
    for k in 0..3 {
        let hold = rates(&mut apart, &state(k, &l0, None));
        assert_eq!((hold.header.step, hold.source_step), (k + 1, k));
        assert_eq!(hold.stage(), Ok(ScenarioStage::Idle));
        assert!(hold.rates().iter().all(|&r| r == 0.0));
        assert_eq!(&hold.predicted_lengths_m[..12], &l0[..]);
        hold.validate().expect("a hold is a valid command");
        // The request stays the first state's lengths (where the structure holds).
        assert_eq!(apart.plan_request(), Some(&l0[..]));
    }
    assert!(
        apart.checkpoint(0).is_none(),
        "no checkpoint before a controller"
    );
    let lengths = apart.plan_request().unwrap().to_vec();
    apart.install(Controller::new(&rig, &scenario, &lengths).unwrap());
    assert_eq!(apart.plan_request(), None);
    let first = rates(&mut apart, &state(3, &l0, None));
    assert_eq!((first.header.step, first.source_step), (4, 3));
    assert_eq!(first.stage, planned.stage);
    assert_eq!(first.rates_mps, planned.rates_mps);
    assert_eq!(first.task_error, planned.task_error);
}

#[test]
fn replayed_restarted_and_malformed_states() {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("dual-docking", &rig).unwrap();
    let mut core = SimulatorCore::new(&rig, &scenario);
    let l = vec![0.51; 12];
    rates(&mut core, &state(5, &l, None));
    assert_eq!(core.on_state(&state(5, &l, None), 0).unwrap(), None);
    // A restarted proxy counts from 0 again: planned from, as step 1.
    let again = rates(&mut core, &state(0, &l, None));
    assert_eq!((again.header.step, again.source_step), (1, 0));
    assert_eq!(core.last_step(), Some(0));
    assert!(matches!(
        core.on_state(&state(6, &l[..9], None), 0),
        Err(SimulatorError::AxisCount {
            expected: 12,
            got: 9
        })
    ));
}

/// The resumed simulator's command for step `k` is the first one's.
fn assert_same_command(a: &JointRates, b: &JointRates, k: u64) {
    assert_eq!(a.stage, b.stage, "step {k}");
    for i in 0..12 {
        assert!(
            (a.rates_mps[i] - b.rates_mps[i]).abs() < 1e-12,
            "step {k} axis {i}: {} vs {}",
            a.rates_mps[i],
            b.rates_mps[i]
        );
    }
}

#[test]
fn a_resumed_simulator_plans_what_the_first_would_have() {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("docking", &rig).unwrap();
    let t = rig.control.period_s;
    let mut first = SimulatorCore::new(&rig, &scenario);
    let mut l = vec![0.51; 12];
    let mut executed: Option<Vec<f64>> = None;
    let mut resumed: Option<SimulatorCore> = None;
    for k in 0..120u64 {
        let s = state(k, &l, executed.as_deref());
        let a = rates(&mut first, &s);
        if let Some(r) = resumed.as_mut() {
            let b = rates(r, &s);
            assert_same_command(&a, &b, k);
        }
        if k == 60 {
            // Through the contract, as a restarted process reads it.
            let cp = first.checkpoint(7).expect("a checkpoint");
            cp.validate().unwrap();
            assert_eq!(cp.header.step, 60);
            resumed = Some(SimulatorCore::resume(&rig, &scenario, &cp).unwrap());
            // Another scenario's checkpoint is refused.
            let other = Scenario::load("dual-docking", &rig).unwrap();
            assert!(matches!(
                SimulatorCore::resume(&rig, &other, &cp),
                Err(SimulatorError::OtherRun { .. })
            ));
        }
        if let Some(r) = &executed {
            for (x, v) in l.iter_mut().zip(r) {
                *x += v * t;
            }
        }
        executed = Some(a.rates_mps[..12].to_vec());
    }
    assert!(resumed.is_some());
}

#[test]
fn a_step_after_the_first_allocates_nothing() {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("docking", &rig).unwrap();
    let mut core = SimulatorCore::new(&rig, &scenario);
    let mut l = vec![0.51; 12];
    let mut executed = [0.0; 12];
    rates(&mut core, &state(0, &l, None));
    for k in 1..200 {
        let s = state(k, &l, Some(&executed));
        let before = allocations();
        let out = core.on_state(&s, 0).unwrap();
        let cp = core.checkpoint(0);
        assert_eq!(allocations(), before, "step {k} allocated");
        assert!(cp.is_some());
        let out = out.expect("not a duplicate");
        for (x, r) in l.iter_mut().zip(&executed) {
            *x += r * rig.control.period_s;
        }
        executed.copy_from_slice(&out.rates_mps[..12]);
    }
}

#[test]
fn a_simulator_resumed_in_the_middle_of_a_swim_goes_on_with_the_same_loop() {
    let rig = Rig::paper_default();
    // A port the approach alone does not dock to: stage 1 swims a loop first.
    let mut scenario = Scenario::load("docking", &rig).unwrap();
    let height = rig.model().straight(0.51).unwrap().plane_origin(4).z;
    scenario.docking_port = Some(controller::analysis::reach::cell_port(height, 0.30, 30.0));
    scenario.approach.as_mut().unwrap().swim_loops_max = 4;
    scenario.time_limit_s = 3000.0;
    let t = rig.control.period_s;
    let mut first = SimulatorCore::new(&rig, &scenario);
    let mut l = vec![0.51; 12];
    let mut executed: Option<Vec<f64>> = None;
    let mut resumed: Option<(SimulatorCore, u64)> = None;
    for k in 0..2000u64 {
        let s = state(k, &l, executed.as_deref());
        let a = rates(&mut first, &s);
        if let Some((r, from)) = resumed.as_mut() {
            let b = rates(r, &s);
            assert_same_command(&a, &b, k);
            if k > *from + 300 {
                break;
            }
        } else {
            let cp = first.checkpoint(7).expect("a checkpoint");
            // Past the loop's second corner: a controller restarted at stage 1's first
            // leg would bend the chain back instead of going on.
            if cp.approach_leg == 2 {
                cp.validate().unwrap();
                resumed = Some((SimulatorCore::resume(&rig, &scenario, &cp).unwrap(), k));
            }
        }
        if let Some(r) = &executed {
            for (x, v) in l.iter_mut().zip(r) {
                *x += v * t;
            }
        }
        executed = Some(a.rates_mps[..12].to_vec());
    }
    let (_, from) = resumed.expect("the swim reached its second corner");
    assert_eq!(
        ScenarioStage::from_raw(first.checkpoint(0).unwrap().stage).unwrap(),
        ScenarioStage::Approach,
        "still swimming at step {from} + 300"
    );
}
