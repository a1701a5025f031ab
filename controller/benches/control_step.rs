//! One whole control step of stage 2 (forward chain from the measured lengths, generalized
//! Jacobian, two-order task-priority solve with stroke and speed limits) for N = 4, 8, 16,
//! next to its parts: the chain and Jacobian alone, and the model update alone (timed over
//! two steps, there and back). `control_step` is the whole of `Controller::step` (the model
//! update and the J_d singularity monitor included); `control_step_unmonitored` the same
//! without the monitor, which is not part of the control law.

use controller::control::Controller;
use controller::linalg::TaskMatrix;
use controller::model::jacobian::FreeFloating;
use controller::model::port::Reference;
use controller::model::tracker::Tracker;
use controller::rig::Rig;
use controller::scenario::Scenario;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for bays in [4, 8, 16] {
        let mut rig = Rig::paper_default();
        rig.bays = bays;
        // Docking with the free endplane held: a two-order solve (docking, then the hold).
        let mut scenario = Scenario::load("docking-obstacle", &rig).unwrap();
        scenario.approach = None;
        // The bench repeats one step from the same lengths: no stall or time limit may end
        // the run under it (a finished controller skips the solve).
        scenario.ik.stall_window_s = 1e12;
        scenario.time_limit_s = 1e15;
        scenario.obstacles[0].centre_m = [5.0, 5.0, 5.0];
        let lengths: Vec<f64> = (0..3 * bays)
            .map(|i| 0.48 + 0.01 * (i % 5) as f64)
            .collect();
        let mut controller = Controller::new(&rig, &scenario, &lengths).unwrap();
        // Every step moves each actuator by one step's travel at rated speed, half of them
        // out and half in, and the next step back: the shape, the Jacobians and their
        // decompositions change between steps as much as they do in a run.
        let travel = rig.rated_actuator_speed_m_per_s() * rig.control.period_s;
        let there: Vec<f64> = lengths
            .iter()
            .enumerate()
            .map(|(i, l)| l + if i % 2 == 0 { travel } else { -travel })
            .collect();
        controller.step(&lengths).unwrap();
        let mut unmonitored = controller.clone();
        c.bench_with_input(BenchmarkId::new("control_step", bays), &bays, |b, _| {
            let mut out = false;
            b.iter(|| {
                out = !out;
                let l = if out { &there } else { &lengths };
                let cmd = controller.step(black_box(l)).unwrap();
                assert!(cmd.finished.is_none() && cmd.sigma_min_fixed.is_finite());
                cmd
            })
        });
        c.bench_with_input(
            BenchmarkId::new("control_step_unmonitored", bays),
            &bays,
            |b, _| {
                let mut out = false;
                b.iter(|| {
                    out = !out;
                    let l = if out { &there } else { &lengths };
                    let cmd = unmonitored.step_unmonitored(black_box(l)).unwrap();
                    assert!(cmd.finished.is_none());
                    cmd
                })
            },
        );
        let model = rig.model();
        let mut tracker = Tracker::new(&model, &lengths).unwrap();
        c.bench_with_input(
            BenchmarkId::new("model_update_only", bays),
            &bays,
            |b, _| {
                b.iter(|| {
                    // The controller's model follows one step of motion and back.
                    tracker.advance_to(0.25, black_box(&there)).unwrap();
                    tracker.advance_to(0.25, &lengths).unwrap();
                })
            },
        );
        let warm = model.straight(0.5).unwrap();
        let port = scenario.docking_port.unwrap().port();
        c.bench_with_input(
            BenchmarkId::new("chain_and_jacobian_only", bays),
            &bays,
            |b, _| {
                b.iter(|| {
                    let chain = model
                        .chain_from_lengths(
                            &nalgebra::Matrix3::identity(),
                            &nalgebra::Vector3::zeros(),
                            black_box(&lengths),
                            &warm,
                        )
                        .unwrap();
                    let free = FreeFloating::new(&model.mass, &chain).unwrap();
                    let mut j = TaskMatrix::zeros(5, 3 * bays);
                    port.task_jacobian(&chain, &free, bays, Reference::FreeFloating, &mut j, 0);
                    free.columns_to_actuator_rates(&mut j);
                    j
                })
            },
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
