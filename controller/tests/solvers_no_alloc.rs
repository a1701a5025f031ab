//! The solvers used by the control step must never touch the heap. A counting global
//! allocator (its own test binary, since the global allocator is per binary) records
//! allocations made by the current thread while a closure runs.

use controller::ik::limits::{
    check_predicted_lengths, scale_to_rated_speed, stroke_limit_rate, to_joint_rates,
    StrokeAvoidance, StrokeRange,
};
use controller::ik::pinv::{
    apply_damped_pinv, apply_pinv, damped_pinv, null_space_projector, pinv, project_null,
    solve_eq9, DampingConfig,
};
use controller::ik::priority::{
    self_motion, solve_priority, PriorityConfig, ProjectorForm, Task, TaskList,
};
use controller::ik::pseudokinematic::{solve_pseudokinematic, PseudokinematicProblem};
use controller::ik::singularity::classify_singularity;
use controller::ik::weighted::{solve_eq12, weighted_pinv};
use controller::linalg::{
    ops, BoundedMatrix, JointMatrix, JointVector, Svd, TaskMatrix, TaskVector, Tolerance,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

#[global_allocator]
static ALLOCATOR: test_support::CountingAllocator = test_support::CountingAllocator;
use test_support::counting_allocator::allocations_in;

fn random<const R: usize, const C: usize>(
    rng: &mut StdRng,
    m: usize,
    n: usize,
) -> BoundedMatrix<R, C> {
    BoundedMatrix::from_fn(m, n, |_, _| rng.random_range(-1.0..1.0))
}

#[test]
fn the_counter_sees_allocations() {
    assert!(allocations_in(|| vec![1.0f64; 100]) > 0);
    // And nalgebra's gemm on Dyn views with all dimensions > 5 does allocate (the
    // matrixmultiply packing buffer) — the reason `linalg::ops` exists.
    let mut rng = StdRng::seed_from_u64(0);
    let a: JointMatrix = random(&mut rng, 12, 12);
    let b: JointMatrix = random(&mut rng, 12, 12);
    let mut c = JointMatrix::zeros(12, 12);
    assert!(allocations_in(|| c.view_mut().gemm(1.0, &a.view(), &b.view(), 0.0)) > 0);
    assert_eq!(allocations_in(|| ops::mul_into(&mut c, &a, &b).unwrap()), 0);
}

/// One problem size: main task 5 rows, first constraint 6 rows, second 3 rows, n joints.
fn check_size(n: usize, seed: u64) {
    let mut rng = StdRng::seed_from_u64(seed);
    let j_e: TaskMatrix = random(&mut rng, 5, n);
    let j_c1: TaskMatrix = random(&mut rng, 6, n);
    let j_c2: TaskMatrix = random(&mut rng, 3, n);
    let stacked: TaskMatrix = random(&mut rng, 11, n);
    let x_e: TaskVector = random(&mut rng, 5, 1);
    let c1: TaskVector = random(&mut rng, 6, 1);
    let c2: TaskVector = random(&mut rng, 3, 1);
    let x11: TaskVector = random(&mut rng, 11, 1);
    let d_r: JointVector = random(&mut rng, n, 1);
    let m_x =
        BoundedMatrix::<24, 24>::from_fn(5, 5, |i, j| if i == j { 1.0 + i as f64 } else { 0.1 });
    let damping = DampingConfig::new(0.1, 0.05).unwrap();
    let tol = Tolerance::Default;
    let what = |s: &str| format!("{s} (n = {n})");

    let mut reused = Svd::new(&stacked).unwrap();
    let cases: [(&str, usize); 13] = [
        ("svd 5xn", allocations_in(|| Svd::new(&j_e).unwrap())),
        ("svd 11xn", allocations_in(|| Svd::new(&stacked).unwrap())),
        (
            "svd values",
            allocations_in(|| {
                reused.compute_values(&j_e).unwrap();
                reused.compute_values(&stacked).unwrap();
                reused.sigma_min()
            }),
        ),
        ("pinv", allocations_in(|| pinv(&stacked, tol).unwrap())),
        (
            "null projector",
            allocations_in(|| null_space_projector(&stacked, tol).unwrap()),
        ),
        (
            "eq9",
            allocations_in(|| solve_eq9(&stacked, &x11, Some(&d_r), tol).unwrap()),
        ),
        (
            "damped",
            allocations_in(|| damped_pinv(&stacked, &damping).unwrap()),
        ),
        (
            "weighted",
            allocations_in(|| weighted_pinv(&j_e, &m_x, tol).unwrap()),
        ),
        (
            "eq12",
            allocations_in(|| solve_eq12(&j_e, &m_x, &x_e, Some(&d_r), tol).unwrap()),
        ),
        (
            "vector forms",
            allocations_in(|| {
                let svd = Svd::new(&stacked).unwrap();
                (
                    apply_pinv(&svd, &x11, tol).unwrap(),
                    project_null(&svd, &d_r, tol).unwrap(),
                    apply_damped_pinv(&svd, &x11, &damping).unwrap(),
                )
            }),
        ),
        (
            "priority 2 and 3 levels",
            allocations_in(|| {
                let mut tasks: TaskList<'_, 24, 48> = TaskList::new();
                tasks.push(Task::new(&j_e, &x_e)).unwrap();
                tasks.push(Task::new(&j_c1, &c1).damped(damping)).unwrap();
                let cfg = PriorityConfig::default();
                let two = solve_priority(&tasks, Some(&d_r), &cfg).unwrap();
                tasks.push(Task::new(&j_c2, &c2)).unwrap();
                let product = PriorityConfig {
                    form: ProjectorForm::Product,
                    ..cfg
                };
                let three = solve_priority(&tasks, Some(&d_r), &product).unwrap();
                let still = self_motion(&j_e, &j_c1, &j_c2, &c2, None, &cfg).unwrap();
                (two.rates, three.rates, still.rates)
            }),
        ),
        (
            "pseudokinematic",
            allocations_in(|| {
                let j_0: TaskMatrix = BoundedMatrix::from_fn(5, 3, |i, j| (i + 2 * j) as f64 * 0.1);
                let h_0: TaskMatrix =
                    BoundedMatrix::from_fn(3, 3, |i, j| if i == j { 2.0 } else { 0.1 });
                let h_d: TaskMatrix =
                    BoundedMatrix::from_fn(3, n, |i, j| ((i * 7 + j * 3) % 5) as f64 - 2.0);
                let phi: JointVector = BoundedMatrix::from_fn(3, 1, |i, _| 0.01 * i as f64);
                let pb = PseudokinematicProblem {
                    j_0: &j_0,
                    j_d: &j_e,
                    h_0: &h_0,
                    h_d: &h_d,
                    phi0_dot: &phi,
                    xe_dot: &x_e,
                    d_r2: Some(&d_r),
                };
                solve_pseudokinematic(&pb, tol).unwrap()
            }),
        ),
        (
            "limits and singularity",
            allocations_in(|| {
                let ranges = [StrokeRange { lo: 0.41, hi: 0.64 }; 48];
                let lengths: JointVector =
                    BoundedMatrix::from_fn(n, 1, |i, _| 0.4 + 0.005 * i as f64);
                let params = StrokeAvoidance {
                    margin: 0.03,
                    gain: 0.002,
                };
                let push = stroke_limit_rate(&lengths, &ranges[..n], &params).unwrap();
                let l_jac: JointMatrix = BoundedMatrix::identity(n);
                let mut rates = to_joint_rates(&l_jac, &push).unwrap();
                let s = scale_to_rated_speed(&mut rates, 1e-3).unwrap();
                let check = check_predicted_lengths(&lengths, &rates, 0.1, &ranges[..n]).unwrap();
                let report = classify_singularity(&stacked, &j_e, 1e-8).unwrap();
                (s, check, report)
            }),
        ),
    ];
    for (name, count) in cases {
        assert_eq!(count, 0, "{}", what(name));
    }
    // Error paths do not allocate either.
    let mut bad = x_e;
    bad[(0, 0)] = f64::NAN;
    let errs = allocations_in(|| {
        let tasks = [Task::new(&j_e, &bad)];
        (
            solve_priority(&tasks, None, &PriorityConfig::default()).is_err(),
            solve_eq9(&j_e, &bad, None, tol).is_err(),
        )
    });
    assert_eq!(errs, 0, "{}", what("error paths"));
}

#[test]
fn solvers_do_not_allocate_5x12() {
    check_size(12, 1);
}

#[test]
fn solvers_do_not_allocate_11x48() {
    check_size(48, 2);
}
