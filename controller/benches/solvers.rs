//! Solver timings at the sizes the control step sees: the SVD itself (with and without
//! the singular vectors) of the wide task Jacobians and the 11-row stack, the
//! Moore–Penrose inverse of a 5-row docking Jacobian over 4, 8 and 16 bays, and a
//! two-order priority solve (5-row main task, 6-row constraint) over 3N joints.

use std::hint::black_box;

use controller::ik::pinv::pinv;
use controller::ik::priority::{solve_priority, PriorityConfig, Task};
use controller::linalg::{BoundedMatrix, JointVector, Svd, TaskMatrix, TaskVector, Tolerance};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn random<const R: usize, const C: usize>(
    rng: &mut StdRng,
    m: usize,
    n: usize,
) -> BoundedMatrix<R, C> {
    BoundedMatrix::from_fn(m, n, |_, _| rng.random_range(-1.0..1.0))
}

/// Decomposes into reused storage, as the priority solver does, so the figures are the
/// algorithm's and not the zeroing of a fresh `Svd`'s capacity.
fn bench_svd(c: &mut Criterion) {
    let mut group = c.benchmark_group("svd");
    let mut rng = StdRng::seed_from_u64(9);
    let mut svd = Svd::new(&TaskMatrix::zeros(0, 0)).unwrap();
    for (m, n) in [(5, 12), (6, 12), (5, 24), (5, 48), (11, 12)] {
        let j: TaskMatrix = random(&mut rng, m, n);
        group.bench_with_input(
            BenchmarkId::from_parameter(format!("{m}x{n}")),
            &j,
            |b, j| b.iter(|| svd.compute(black_box(j)).unwrap()),
        );
    }
    group.finish();
    let mut group = c.benchmark_group("svd_values");
    let mut rng = StdRng::seed_from_u64(10);
    for (m, n) in [(5, 12), (5, 48)] {
        let j: TaskMatrix = random(&mut rng, m, n);
        group.bench_with_input(
            BenchmarkId::from_parameter(format!("{m}x{n}")),
            &j,
            |b, j| b.iter(|| svd.compute_values(black_box(j)).unwrap()),
        );
    }
    group.finish();
}

fn bench_pinv(c: &mut Criterion) {
    let mut group = c.benchmark_group("pinv");
    let mut rng = StdRng::seed_from_u64(7);
    for n in [12, 24, 48] {
        let j: TaskMatrix = random(&mut rng, 5, n);
        group.bench_with_input(BenchmarkId::from_parameter(format!("5x{n}")), &j, |b, j| {
            b.iter(|| pinv(black_box(j), Tolerance::Default).unwrap())
        });
    }
    group.finish();
}

fn bench_priority(c: &mut Criterion) {
    let mut group = c.benchmark_group("priority_2_order");
    let mut rng = StdRng::seed_from_u64(8);
    for bays in [4, 8, 16] {
        let n = 3 * bays;
        let j_e: TaskMatrix = random(&mut rng, 5, n);
        let j_c: TaskMatrix = random(&mut rng, 6, n);
        let x_e: TaskVector = random(&mut rng, 5, 1);
        let c_1: TaskVector = random(&mut rng, 6, 1);
        let d_r: JointVector = random(&mut rng, n, 1);
        let cfg = PriorityConfig::default();
        group.bench_function(BenchmarkId::from_parameter(format!("N{bays}")), |b| {
            b.iter(|| {
                let tasks = [Task::new(&j_e, &x_e), Task::new(&j_c, &c_1)];
                solve_priority(black_box(&tasks), Some(&d_r), &cfg)
                    .unwrap()
                    .rates
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_svd, bench_pinv, bench_priority);
criterion_main!(benches);
