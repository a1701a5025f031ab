//! The model's hot path: the forward chain with all nodes (closed form from d, and by Newton
//! from measured lengths) and the docking plane's generalized Jacobian, for N = 4, 8, 16.

use controller::linalg::BoundedMatrix;
use controller::model::chain::ChainPose;
use controller::model::jacobian::FreeFloating;
use controller::model::port::{Port, Reference};
use controller::rig::Rig;
use controller::MAX_JOINTS;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::{Matrix3, Vector3};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for bays in [4, 8, 16] {
        let mut rig = Rig::paper_default();
        rig.bays = bays;
        let model = rig.model();
        let lengths: Vec<f64> = (0..3 * bays)
            .map(|i| 0.45 + 0.01 * (i % 7) as f64)
            .collect();
        let warm = model.straight(0.51).unwrap();
        let chain = model
            .chain_from_lengths(&Matrix3::identity(), &Vector3::zeros(), &lengths, &warm)
            .unwrap();
        let d: Vec<Vector3<f64>> = chain.governing_vectors().collect();
        let port = Port::new(Vector3::new(0.2, 0.1, 2.0), &Vector3::z());

        c.bench_with_input(
            BenchmarkId::new("forward_chain_from_d", bays),
            &d,
            |b, d| {
                b.iter(|| {
                    ChainPose::from_governing_vectors(
                        &model.geometry,
                        &Matrix3::identity(),
                        &Vector3::zeros(),
                        black_box(d),
                    )
                })
            },
        );
        // Newton warm-started from the configuration one step earlier (the control loop's case).
        let moved: Vec<f64> = lengths.iter().map(|l| l + 1.1e-4).collect();
        c.bench_with_input(
            BenchmarkId::new("forward_chain_from_lengths", bays),
            &moved,
            |b, l| {
                b.iter(|| {
                    model.chain_from_lengths(
                        &Matrix3::identity(),
                        &Vector3::zeros(),
                        black_box(l),
                        &chain,
                    )
                })
            },
        );
        c.bench_with_input(
            BenchmarkId::new("docking_generalized_jacobian", bays),
            &chain,
            |b, chain| {
                b.iter(|| {
                    let free = FreeFloating::new(&model.mass, black_box(chain)).unwrap();
                    let mut j = BoundedMatrix::<5, MAX_JOINTS>::zeros(5, 3 * bays);
                    let state =
                        port.task_jacobian(chain, &free, bays, Reference::FreeFloating, &mut j, 0);
                    (j, state)
                })
            },
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
