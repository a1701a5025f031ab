//! Tests of the bounded SVD and the inverse kinematics solvers against independent
//! (allocating) nalgebra computations and the algebraic identities they must satisfy.

use controller::linalg::{BoundedMatrix, Svd, Tolerance};
use nalgebra::DMatrix;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

type M<const R: usize, const C: usize> = BoundedMatrix<R, C>;

fn random<const R: usize, const C: usize>(rng: &mut StdRng, m: usize, n: usize) -> M<R, C> {
    M::from_fn(m, n, |_, _| rng.random_range(-1.0..1.0))
}

fn to_dmatrix<const R: usize, const C: usize>(a: &M<R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(a.rows(), a.cols(), |i, j| a[(i, j)])
}

/// A random m×n matrix of the given rank (product of random m×r and r×n factors).
fn random_rank<const R: usize, const C: usize>(
    rng: &mut StdRng,
    m: usize,
    n: usize,
    r: usize,
) -> M<R, C> {
    let f = DMatrix::from_fn(m, r, |_, _| rng.random_range(-1.0..1.0));
    let g = DMatrix::from_fn(r, n, |_, _| rng.random_range(-1.0..1.0));
    let p = f * g;
    M::from_fn(m, n, |i, j| p[(i, j)])
}

fn check_svd<const R: usize, const C: usize>(a: &M<R, C>) {
    let svd = Svd::new(a).unwrap();
    let (m, n) = (a.rows(), a.cols());
    let k = m.min(n);
    let u = to_dmatrix(svd.u());
    let v = to_dmatrix(svd.v());
    let s = svd.singular_values();
    assert_eq!(
        (u.nrows(), u.ncols(), v.nrows(), v.ncols(), s.len()),
        (m, k, n, k, k)
    );
    let scale = a.max_abs().max(1e-300);
    let sigma = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(s));
    let rec = &u * sigma * v.transpose();
    let err = (&rec - to_dmatrix(a)).amax() / scale;
    assert!(err < 1e-13, "reconstruction {m}x{n}: {err:e}");
    let eu = (u.transpose() * &u - DMatrix::identity(k, k)).amax();
    let ev = (v.transpose() * &v - DMatrix::identity(k, k)).amax();
    assert!(
        eu < 1e-13 && ev < 1e-13,
        "orthonormality {m}x{n}: {eu:e} {ev:e}"
    );
    assert!(s.windows(2).all(|w| w[0] >= w[1]), "sorted {s:?}");
    let reference = to_dmatrix(a).singular_values();
    let mut r: Vec<f64> = reference.iter().copied().collect();
    r.sort_by(|x, y| y.partial_cmp(x).unwrap());
    for (x, y) in s.iter().zip(&r) {
        assert!(
            (x - y).abs() < 1e-13 * scale.max(r[0]),
            "{m}x{n}: {x} vs {y}"
        );
    }
}

#[test]
fn svd_matches_nalgebra_on_random_matrices() {
    let mut rng = StdRng::seed_from_u64(1);
    for &(m, n) in &[
        (5, 12),
        (6, 24),
        (11, 48),
        (24, 48),
        (24, 24),
        (1, 7),
        (7, 1),
        (3, 3),
    ] {
        for _ in 0..5 {
            check_svd(&random::<24, 48>(&mut rng, m, n));
        }
    }
    // Tall and square matrices at joint capacity.
    for &(m, n) in &[(48, 5), (48, 48), (30, 12)] {
        check_svd(&random::<48, 48>(&mut rng, m, n));
    }
}

#[test]
fn svd_rank_deficient_and_zero() {
    let mut rng = StdRng::seed_from_u64(2);
    for &(m, n, r) in &[
        (5, 12, 3),
        (11, 48, 7),
        (24, 48, 1),
        (12, 5, 2),
        (48, 48, 20),
    ] {
        let a = random_rank::<48, 48>(&mut rng, m, n, r);
        check_svd(&a);
        let svd = Svd::new(&a).unwrap();
        assert_eq!(svd.rank(Tolerance::Default).unwrap(), r);
        assert!(svd.sigma_min() < 1e-13 * svd.sigma_max());
        assert_eq!(svd.condition_number().is_finite(), svd.sigma_min() > 0.0);
    }
    let z = M::<24, 48>::zeros(5, 12);
    check_svd(&z);
    let svd = Svd::new(&z).unwrap();
    assert_eq!(svd.rank(Tolerance::Default).unwrap(), 0);
    assert_eq!(svd.manipulability(), 0.0);
    assert!(svd.condition_number().is_infinite());
    // Repeated singular values and duplicate columns.
    let mut a = M::<24, 48>::zeros(3, 6);
    for j in 0..6 {
        a[(j % 3, j)] = 2.0;
    }
    check_svd(&a);
    let svd = Svd::new(&a).unwrap();
    for s in svd.singular_values() {
        assert!((s - 8f64.sqrt()).abs() < 1e-14);
    }
}

#[test]
fn svd_helpers_and_scaling() {
    let mut rng = StdRng::seed_from_u64(3);
    let a = random::<24, 48>(&mut rng, 5, 12);
    let svd = Svd::new(&a).unwrap();
    let d = to_dmatrix(&a);
    let det = (&d * d.transpose()).determinant();
    assert!((svd.manipulability() - det.sqrt()).abs() < 1e-12 * det.sqrt());
    let s = svd.singular_values();
    assert!((svd.condition_number() - s[0] / s[4]).abs() < 1e-12);
    assert_eq!(svd.rank(Tolerance::Relative(2.0)).unwrap(), 0);
    assert_eq!(svd.rank(Tolerance::Absolute(s[2])).unwrap(), 2);
    assert!(svd.rank(Tolerance::Relative(-1.0)).is_err());
    assert!(svd.rank(Tolerance::Absolute(f64::NAN)).is_err());
    // Extreme magnitudes: the power-of-two scaling keeps squares representable.
    for &f in &[1e-200, 1e200] {
        let b = M::<24, 48>::from_fn(5, 12, |i, j| a[(i, j)] * f);
        let sb = Svd::new(&b).unwrap();
        for (x, y) in sb.singular_values().iter().zip(s) {
            assert!((x / f - y).abs() < 1e-13 * y, "{f}: {x} {y}");
        }
    }
}

#[test]
fn svd_rejects_non_finite() {
    let mut a = M::<24, 48>::zeros(5, 12);
    a[(2, 3)] = f64::NAN;
    assert!(Svd::new(&a).is_err());
    a[(2, 3)] = f64::INFINITY;
    assert!(Svd::new(&a).is_err());
}

#[test]
fn svd_converges_quickly() {
    let mut rng = StdRng::seed_from_u64(4);
    let a = random::<24, 48>(&mut rng, 24, 48);
    let svd = Svd::new(&a).unwrap();
    assert!(svd.sweeps() <= 15, "{} sweeps", svd.sweeps());
}

/// Random matrix with orthonormal columns (n×k, k ≤ n).
fn orthonormal(rng: &mut StdRng, n: usize, k: usize) -> DMatrix<f64> {
    let q = DMatrix::from_fn(n, k, |_, _| rng.random_range(-1.0..1.0))
        .qr()
        .q();
    q.columns(0, k).into_owned()
}

/// Textbook one-sided Jacobi (all three inner products measured for every pair, `hypot`)
/// on the columns of `w`: an independent reference for the singular values. Without the
/// noise floor, so only for matrices of full numerical rank.
fn reference_singular_values(mut w: DMatrix<f64>) -> Vec<f64> {
    let tol = w.nrows() as f64 * f64::EPSILON;
    for _ in 0..100 {
        let mut rotated = false;
        for i in 0..w.ncols() {
            for j in i + 1..w.ncols() {
                let alpha = w.column(i).norm_squared();
                let beta = w.column(j).norm_squared();
                let gamma = w.column(i).dot(&w.column(j));
                if gamma.abs() <= tol * (alpha * beta).sqrt() {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + 1f64.hypot(zeta));
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                for r in 0..w.nrows() {
                    let (x, y) = (w[(r, i)], w[(r, j)]);
                    w[(r, i)] = c * x - s * y;
                    w[(r, j)] = s * x + c * y;
                }
            }
        }
        if !rotated {
            let mut s: Vec<f64> = w.column_iter().map(|c| c.norm()).collect();
            s.sort_by(|x, y| y.total_cmp(x));
            return s;
        }
    }
    panic!("reference Jacobi did not converge");
}

/// Singular values spanning 1e-12..1 with mixed (not graded) columns: rotations move
/// almost all of a column's norm away, where the cached norms are measured again rather
/// than updated (the update would cancel). The values must still come out to the
/// absolute accuracy the data carry (forming U Σ Vᵀ perturbs them by a few ε), every gap
/// must be resolved by the rank, and the factors must be as accurate as for any matrix.
#[test]
fn svd_ill_conditioned_spectrum() {
    let mut rng = StdRng::seed_from_u64(5);
    for &(m, n) in &[
        (5, 12),
        (6, 12),
        (5, 48),
        (11, 12),
        (12, 5),
        (24, 48),
        (48, 48),
    ] {
        for _ in 0..5 {
            let k = m.min(n);
            let exact: Vec<f64> = (0..k)
                .map(|i| 10f64.powf(-12.0 * i as f64 / (k - 1) as f64))
                .collect();
            let d = orthonormal(&mut rng, m, k)
                * DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&exact))
                * orthonormal(&mut rng, n, k).transpose();
            let a = M::<48, 48>::from_fn(m, n, |i, j| d[(i, j)]);
            check_svd(&a);
            let svd = Svd::new(&a).unwrap();
            for (i, (s, e)) in svd.singular_values().iter().zip(&exact).enumerate() {
                assert!((s - e).abs() < 1e-14, "{m}x{n} σ_{i}: {s:e} vs {e:e}");
            }
            assert_eq!(svd.rank(Tolerance::Default).unwrap(), k);
            for i in 0..k - 1 {
                let between = (exact[i] * exact[i + 1]).sqrt();
                assert_eq!(svd.rank(Tolerance::Absolute(between)).unwrap(), i + 1);
            }
        }
    }
}

/// Graded matrices (rows of a wide A, columns of a tall one, scaled down to 1e-12): their
/// singular values are determined to high relative accuracy by the data, and one-sided
/// Jacobi delivers it. The cached column norms must not cost any of it: every value,
/// down to ~1e-12, agrees with the textbook algorithm to a few ε relative.
#[test]
fn svd_graded_keeps_relative_accuracy() {
    let mut rng = StdRng::seed_from_u64(6);
    for &(m, n) in &[(5, 12), (6, 12), (5, 48), (11, 12), (12, 5), (30, 12)] {
        for _ in 0..5 {
            let k = m.min(n);
            let grade = |i: usize| 10f64.powf(-12.0 * i as f64 / (k - 1) as f64);
            let b = DMatrix::from_fn(m, n, |_, _| rng.random_range(-1.0..1.0));
            let d = if m < n {
                DMatrix::from_fn(m, n, |i, j| b[(i, j)] * grade(i))
            } else {
                DMatrix::from_fn(m, n, |i, j| b[(i, j)] * grade(j))
            };
            let a = M::<48, 48>::from_fn(m, n, |i, j| d[(i, j)]);
            check_svd(&a);
            let svd = Svd::new(&a).unwrap();
            let reference = reference_singular_values(if m < n { d.transpose() } else { d });
            assert!(reference[k - 1] < 1e-11, "{reference:?}");
            for (s, r) in svd.singular_values().iter().zip(&reference) {
                assert!((s / r - 1.0).abs() < 1e-13, "{m}x{n}: {s:e} vs {r:e}");
            }
        }
    }
}

/// `compute_values` gives the values `compute` does (the rotations of the working matrix
/// do not depend on the accumulated ones), everything derived from them, and no stale
/// vectors; the storage still serves a full decomposition afterwards.
#[test]
fn svd_values_only_matches_full() {
    let mut rng = StdRng::seed_from_u64(7);
    let mut values = Svd::new(&M::<24, 48>::zeros(0, 0)).unwrap();
    let mut matrices: Vec<M<24, 48>> = Vec::new();
    for &(m, n) in &[
        (5, 12),
        (6, 12),
        (5, 24),
        (5, 48),
        (11, 12),
        (24, 48),
        (24, 5),
        (1, 7),
    ] {
        for _ in 0..5 {
            matrices.push(random(&mut rng, m, n));
        }
    }
    for &(m, n, r) in &[(5, 12, 3), (6, 12, 5), (11, 48, 7), (12, 5, 2)] {
        matrices.push(random_rank(&mut rng, m, n, r));
    }
    let mut noisy: M<24, 48> = random(&mut rng, 6, 12);
    for j in 0..12 {
        noisy[(5, j)] = rng.random_range(-1.0..1.0) * 1e-17;
    }
    matrices.push(noisy);
    matrices.push(M::zeros(5, 12));
    for a in &matrices {
        let full = Svd::new(a).unwrap();
        values.compute_values(a).unwrap();
        let (s, f) = (values.singular_values(), full.singular_values());
        assert_eq!(s.len(), f.len());
        for (x, y) in s.iter().zip(f) {
            assert!(
                (x - y).abs() <= 1e-14 * y,
                "{}x{}: {x:e} vs {y:e}",
                a.rows(),
                a.cols()
            );
        }
        assert_eq!((values.u().rows(), values.u().cols()), (0, 0));
        assert_eq!((values.v().rows(), values.v().cols()), (0, 0));
        assert_eq!((values.rows(), values.cols()), (a.rows(), a.cols()));
        assert_eq!(values.sweeps(), full.sweeps());
        for tol in [Tolerance::Default, Tolerance::Relative(1e-3)] {
            assert_eq!(values.rank(tol).unwrap(), full.rank(tol).unwrap());
        }
        let close = |x: f64, y: f64| x == y || (x - y).abs() <= 1e-13 * y.abs();
        assert!(close(values.sigma_min(), full.sigma_min()));
        assert!(close(values.sigma_max(), full.sigma_max()));
        assert!(close(values.manipulability(), full.manipulability()));
        assert!(close(values.condition_number(), full.condition_number()));
    }
    // The same storage decomposes fully again, and a bad input is refused.
    let a = &matrices[0];
    values.compute(a).unwrap();
    let d = to_dmatrix(a);
    let u = to_dmatrix(values.u());
    let v = to_dmatrix(values.v());
    let sigma = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(
        values.singular_values(),
    ));
    assert!((u * sigma * v.transpose() - d).amax() < 1e-13);
    let mut bad = *a;
    bad[(0, 0)] = f64::NAN;
    assert!(values.compute_values(&bad).is_err());
}

// ---------------------------------------------------------------------------------------
// Shared helpers for the solver tests.

use controller::ik::limits::{
    check_predicted_lengths, scale_to_rated_speed, stroke_limit_rate, to_joint_rates, LengthCheck,
    StrokeAvoidance, StrokeRange,
};
use controller::ik::pinv::{
    apply_damped_pinv, damped_pinv, null_space_projector, pinv, solve_eq9, DampingConfig,
};
use controller::ik::priority::{
    self_motion, solve_priority, PriorityConfig, ProjectorForm, Task, TaskList,
};
use controller::ik::pseudokinematic::{solve_pseudokinematic, PseudokinematicProblem};
use controller::ik::singularity::{classify_singularity, SingularityClass};
use controller::ik::weighted::{solve_eq12, weighted_pinv};
use controller::ik::IkError;
use controller::linalg::{BoundedVector, JointVector, TaskMatrix, TaskVector};
use nalgebra::DVector;

fn from_dmatrix<const R: usize, const C: usize>(a: &DMatrix<f64>) -> M<R, C> {
    M::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

fn vec_of<const R: usize>(v: &DVector<f64>) -> BoundedVector<R> {
    BoundedVector::from_slice(v.as_slice())
}

fn dvec<const R: usize>(v: &BoundedVector<R>) -> DVector<f64> {
    DVector::from_column_slice(v.as_slice())
}

fn rand_dvec(rng: &mut StdRng, n: usize) -> DVector<f64> {
    DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0))
}

fn random_spd(rng: &mut StdRng, m: usize) -> DMatrix<f64> {
    let a = DMatrix::from_fn(m, m, |_, _| rng.random_range(-1.0..1.0));
    // Widely spread eigenvalues, like mixed length/angle units.
    let d = DMatrix::from_fn(m, m, |i, j| {
        if i == j {
            10f64.powi(i as i32 % 4 - 1)
        } else {
            0.0
        }
    });
    let q = a.qr().q();
    &q * d * q.transpose()
}

/// Reference Moore–Penrose inverse from nalgebra's (allocating) SVD. nalgebra 0.35's SVD
/// can be inaccurate on rank-deficient input (seen here on a 12×5 rank-2 matrix,
/// reconstruction error 6e-2; cf. dimforge/nalgebra#1172), so the reference checks its
/// own reconstruction and is used only on full-rank matrices.
fn ref_pinv(a: &DMatrix<f64>) -> DMatrix<f64> {
    let svd = a.clone().svd(true, true);
    let rec = (svd.clone().recompose().unwrap() - a).amax();
    assert!(
        rec < 1e-12 * a.amax().max(1.0),
        "reference SVD inaccurate: {rec:e}"
    );
    let eps = a.nrows().max(a.ncols()) as f64 * f64::EPSILON * a.norm();
    svd.pseudo_inverse(eps).unwrap()
}

/// A random rank-r matrix `F G` (F m×r, G r×n) and its exact pseudo-inverse from the
/// full-rank factorisation, `G⁺F⁺ = Gᵀ(GGᵀ)⁻¹(FᵀF)⁻¹Fᵀ` — independent of any SVD.
fn random_factored(rng: &mut StdRng, m: usize, n: usize, r: usize) -> (M<24, 48>, DMatrix<f64>) {
    let f = DMatrix::from_fn(m, r, |_, _| rng.random_range(-1.0..1.0));
    let g = DMatrix::from_fn(r, n, |_, _| rng.random_range(-1.0..1.0));
    let gp = g.transpose() * (&g * g.transpose()).try_inverse().unwrap();
    let fp = (f.transpose() * &f).try_inverse().unwrap() * f.transpose();
    (from_dmatrix(&(&f * &g)), gp * fp)
}

fn assert_close(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64, what: &str) {
    assert_eq!(a.shape(), b.shape(), "{what}: shape");
    let e = (a - b).amax();
    assert!(e <= tol, "{what}: max error {e:e} > {tol:e}");
}

fn assert_vclose(a: &DVector<f64>, b: &DVector<f64>, tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    let e = (a - b).amax();
    assert!(e <= tol, "{what}: max error {e:e} > {tol:e}");
}

fn check_penrose(a: &DMatrix<f64>, x: &DMatrix<f64>, tol: f64, what: &str) {
    assert_close(&(a * x * a), a, tol, &format!("{what}: A X A = A"));
    assert_close(&(x * a * x), x, tol, &format!("{what}: X A X = X"));
    let ax = a * x;
    let xa = x * a;
    assert_close(&ax.transpose(), &ax, tol, &format!("{what}: (AX)ᵀ = AX"));
    assert_close(&xa.transpose(), &xa, tol, &format!("{what}: (XA)ᵀ = XA"));
}

const SHAPES: &[(usize, usize, usize)] = &[
    // (m, n, rank): full row rank, rank-deficient, tall.
    (5, 12, 5),
    (6, 24, 6),
    (11, 48, 11),
    (24, 48, 24),
    (5, 12, 3),
    (11, 48, 6),
    (24, 48, 13),
    (12, 5, 5),
    (12, 5, 2),
];

// ---------------------------------------------------------------------------------------
// Moore–Penrose inverse, projector, Eq. 9.

#[test]
fn pinv_satisfies_penrose_and_matches_nalgebra() {
    let mut rng = StdRng::seed_from_u64(10);
    for &(m, n, r) in SHAPES {
        let (a, reference) = random_factored(&mut rng, m, n, r);
        let x = to_dmatrix(&pinv(&a, Tolerance::Default).unwrap());
        let ad = to_dmatrix(&a);
        check_penrose(&ad, &x, 1e-11, &format!("pinv {m}x{n} rank {r}"));
        assert_close(&x, &reference, 1e-9, "pinv vs full-rank factorisation");
        if r == m.min(n) {
            assert_close(&x, &ref_pinv(&ad), 1e-9, "pinv vs nalgebra");
        }
    }
}

#[test]
fn projector_is_orthogonal_onto_null_space() {
    let mut rng = StdRng::seed_from_u64(11);
    for &(m, n, r) in SHAPES {
        let (a, reference) = random_factored(&mut rng, m, n, r);
        let p = to_dmatrix(&null_space_projector(&a, Tolerance::Default).unwrap());
        let ad = to_dmatrix(&a);
        assert_close(&(&p * &p), &p, 1e-13, "P² = P");
        assert_eq!(p, p.transpose(), "P symmetric (exactly)");
        assert_close(&(&ad * &p), &DMatrix::zeros(m, n), 1e-13, "J P = 0");
        assert!((p.trace() - (n - r) as f64).abs() < 1e-12, "rank P = n − r");
        let explicit = DMatrix::identity(n, n) - reference * &ad;
        assert_close(&p, &explicit, 1e-10, "P = I − J⁺J");
    }
}

#[test]
fn eq9_tracks_task_and_adds_only_null_motion() {
    let mut rng = StdRng::seed_from_u64(12);
    let a: TaskMatrix = random(&mut rng, 5, 12);
    let x = rand_dvec(&mut rng, 5);
    let d_r = rand_dvec(&mut rng, 12);
    let d0 = dvec(&solve_eq9(&a, &vec_of(&x), None, Tolerance::Default).unwrap());
    let d1 = dvec(&solve_eq9(&a, &vec_of(&x), Some(&vec_of(&d_r)), Tolerance::Default).unwrap());
    let ad = to_dmatrix(&a);
    assert_vclose(&(&ad * &d0), &x, 1e-13, "J ḋ = ẋ");
    assert_vclose(&(&ad * &d1), &x, 1e-13, "J ḋ = ẋ with ḋ_r");
    let p = DMatrix::identity(12, 12) - ref_pinv(&ad) * &ad;
    assert_vclose(
        &(&d1 - &d0),
        &(p * &d_r),
        1e-12,
        "added term is (I − J⁺J) ḋ_r",
    );
    assert!(d1.norm() > d0.norm(), "minimum norm without ḋ_r");
}

#[test]
fn damped_inverse_is_pinv_away_and_bounded_near_singularity() {
    let mut rng = StdRng::seed_from_u64(13);
    let u = DMatrix::<f64>::from_fn(5, 5, |_, _| rng.random_range(-1.0..1.0))
        .qr()
        .q();
    let v = DMatrix::<f64>::from_fn(12, 5, |_, _| rng.random_range(-1.0..1.0))
        .qr()
        .q();
    let with_sigma = |s_min: f64| {
        let s = DMatrix::from_diagonal(&DVector::from_vec(vec![3.0, 2.0, 1.0, 0.5, s_min]));
        from_dmatrix::<24, 48>(&(&u * s * v.transpose()))
    };
    let cfg = DampingConfig::new(0.1, 0.05).unwrap();
    // Far from singular: exactly the pseudo-inverse, no damping.
    let far = with_sigma(0.2);
    let dp = damped_pinv(&far, &cfg).unwrap();
    assert_eq!(dp.lambda_sq, 0.0);
    assert_close(
        &to_dmatrix(&dp.inverse),
        &to_dmatrix(&pinv(&far, Tolerance::Default).unwrap()),
        1e-14,
        "damped = pinv far from singular",
    );
    // Near singular: damping on, norm bounded by max(√2/ε, 1/(√2 λ_max)).
    let bound = (2f64.sqrt() / cfg.epsilon).max(1.0 / (2f64.sqrt() * cfg.lambda_max));
    for &s in &[0.099, 0.05, 1e-3, 1e-6, 1e-12] {
        let near = with_sigma(s);
        let dp = damped_pinv(&near, &cfg).unwrap();
        let expect = (1.0 - (s / 0.1f64).powi(2)) * 0.05 * 0.05;
        assert!((dp.lambda_sq - expect).abs() < 1e-15, "λ² at σ_min = {s}");
        // Of the Penrose conditions a damped inverse keeps the two symmetry ones only.
        let (jd, xd) = (to_dmatrix(&near), to_dmatrix(&dp.inverse));
        let (jx, xj) = (&jd * &xd, &xd * &jd);
        assert_close(&jx.transpose(), &jx, 1e-12, "(J J^λ)ᵀ = J J^λ");
        assert_close(&xj.transpose(), &xj, 1e-12, "(J^λ J)ᵀ = J^λ J");
        if s < 0.05 {
            assert!((&jx * &jd - &jd).amax() > 1e-4, "J J^λ J ≠ J when damped");
        }
        let norm = to_dmatrix(&dp.inverse).singular_values().max();
        assert!(
            norm <= bound * (1.0 + 1e-12),
            "‖J^λ‖ = {norm} > {bound} at {s}"
        );
        let raw = to_dmatrix(&pinv(&near, Tolerance::Default).unwrap())
            .singular_values()
            .max();
        // (σ_min is exact to ~ε·σ_max only, hence the loose relative check at 1e-12.)
        assert!((raw * s - 1.0).abs() < 1e-2, "undamped norm is 1/σ_min");
        // Vector form agrees with the matrix form.
        let x = rand_dvec(&mut rng, 5);
        let (dx, l2) = apply_damped_pinv(&Svd::new(&near).unwrap(), &vec_of(&x), &cfg).unwrap();
        assert_eq!(l2, dp.lambda_sq);
        assert_vclose(&dvec(&dx), &(to_dmatrix(&dp.inverse) * &x), 1e-12, "J^λ x");
    }
    assert!(DampingConfig::new(0.0, 0.1).is_err());
    assert!(DampingConfig::new(0.1, f64::NAN).is_err());
}

// ---------------------------------------------------------------------------------------
// Weighted generalised inverse (Eqs. 11, 12).

#[test]
fn weighted_inverse_generalised_identities() {
    let mut rng = StdRng::seed_from_u64(20);
    for &(m, n, r) in SHAPES {
        let a: M<24, 48> = random_rank(&mut rng, m, n, r);
        let w = random_spd(&mut rng, m);
        let x = to_dmatrix(
            &weighted_pinv(&a, &from_dmatrix::<24, 24>(&w), Tolerance::Default).unwrap(),
        );
        let ad = to_dmatrix(&a);
        let what = format!("J# {m}x{n} rank {r}");
        assert_close(
            &(&ad * &x * &ad),
            &ad,
            1e-10,
            &format!("{what}: J J# J = J"),
        );
        assert_close(&(&x * &ad * &x), &x, 1e-9, &format!("{what}: J# J J# = J#"));
        let mjx = &w * &ad * &x;
        assert_close(
            &mjx.transpose(),
            &mjx,
            1e-9,
            &format!("{what}: (M J J#)ᵀ = M J J#"),
        );
        let xj = &x * &ad;
        assert_close(
            &xj.transpose(),
            &xj,
            1e-10,
            &format!("{what}: (J# J)ᵀ = J# J"),
        );
        // M-least squares: normal equations Jᵀ M (J d − x) = 0 for any x.
        let b = rand_dvec(&mut rng, m);
        let d = &x * &b;
        let g = ad.transpose() * &w * (&ad * &d - &b);
        assert!(
            g.amax() < 1e-9,
            "{what}: Jᵀ M (J J# x − x) = {:e}",
            g.amax()
        );
    }
}

#[test]
fn weighted_equals_moore_penrose_for_full_row_rank() {
    let mut rng = StdRng::seed_from_u64(21);
    for &(m, n) in &[(5, 12), (6, 24), (11, 48), (24, 48)] {
        let a: M<24, 48> = random(&mut rng, m, n);
        let p = to_dmatrix(&pinv(&a, Tolerance::Default).unwrap());
        for _ in 0..3 {
            let w = random_spd(&mut rng, m);
            let x = to_dmatrix(&weighted_pinv(&a, &from_dmatrix(&w), Tolerance::Default).unwrap());
            assert_close(&x, &p, 1e-10, "J# = J⁺ (full row rank)");
        }
    }
}

#[test]
fn weighted_claim_holds_in_range_and_fails_outside_when_rank_deficient() {
    let mut rng = StdRng::seed_from_u64(22);
    let (m, n) = (6, 12);
    let a: M<24, 48> = random_rank(&mut rng, m, n, 4);
    let ad = to_dmatrix(&a);
    let p = to_dmatrix(&pinv(&a, Tolerance::Default).unwrap());
    let w = random_spd(&mut rng, m);
    let x = to_dmatrix(&weighted_pinv(&a, &from_dmatrix(&w), Tolerance::Default).unwrap());
    // In range(J): J# ẋ = J⁺ ẋ whatever M_x.
    let in_range = &ad * rand_dvec(&mut rng, n);
    assert_vclose(
        &(&x * &in_range),
        &(&p * &in_range),
        1e-10,
        "J#ẋ = J⁺ẋ in range",
    );
    // Outside range(J): they differ (the claim's boundary), and J# ≠ J⁺ as matrices.
    let out_of_range = rand_dvec(&mut rng, m);
    let diff = (&x * &out_of_range - &p * &out_of_range).norm();
    assert!(
        diff > 1e-3,
        "J#ẋ should differ from J⁺ẋ outside range: {diff:e}"
    );
    assert!((&x - &p).amax() > 1e-3);
    // Eq. 12 on vectors agrees with the matrix form and adds the same null motion as Eq. 9.
    let d_r = rand_dvec(&mut rng, n);
    let d12 = dvec(
        &solve_eq12(
            &a,
            &from_dmatrix(&w),
            &vec_of(&out_of_range),
            Some(&vec_of(&d_r)),
            Tolerance::Default,
        )
        .unwrap(),
    );
    let proj = DMatrix::identity(n, n) - &x * &ad;
    assert_vclose(&d12, &(&x * &out_of_range + proj * &d_r), 1e-10, "Eq. 12");
}

#[test]
fn weighted_rejects_bad_weights() {
    let mut rng = StdRng::seed_from_u64(23);
    let a: M<24, 48> = random(&mut rng, 5, 12);
    let mut w = from_dmatrix::<24, 24>(&random_spd(&mut rng, 5));
    w[(0, 1)] += 0.1; // asymmetric
    assert!(weighted_pinv(&a, &w, Tolerance::Default).is_err());
    let neg = from_dmatrix::<24, 24>(&(-random_spd(&mut rng, 5)));
    assert!(weighted_pinv(&a, &neg, Tolerance::Default).is_err());
    let wrong = M::<24, 24>::identity(4);
    assert!(matches!(
        weighted_pinv(&a, &wrong, Tolerance::Default),
        Err(IkError::DimensionMismatch { .. })
    ));
    let mut nan = M::<24, 24>::identity(5);
    nan[(2, 2)] = f64::NAN;
    assert!(weighted_pinv(&a, &nan, Tolerance::Default).is_err());
}

// ---------------------------------------------------------------------------------------
// Task priority (Eqs. 16–18, 20).

struct Level {
    j: TaskMatrix,
    c: TaskVector,
}

fn level(rng: &mut StdRng, m: usize, n: usize) -> Level {
    Level {
        j: random(rng, m, n),
        c: vec_of(&rand_dvec(rng, m)),
    }
}

fn solve(
    levels: &[&Level],
    d_r: Option<&JointVector>,
    form: ProjectorForm,
) -> controller::ik::priority::PrioritySolution<48> {
    let mut tasks: TaskList<'_, 24, 48> = TaskList::new();
    for l in levels {
        tasks.push(Task::new(&l.j, &l.c)).unwrap();
    }
    let cfg = PriorityConfig {
        form,
        ..PriorityConfig::default()
    };
    solve_priority(&tasks, d_r, &cfg).unwrap()
}

#[test]
fn priority_meets_feasible_tasks_exactly() {
    let mut rng = StdRng::seed_from_u64(30);
    let n = 12;
    let (e, c1, c2) = (
        level(&mut rng, 5, n),
        level(&mut rng, 3, n),
        level(&mut rng, 2, n),
    );
    let d_r = vec_of::<48>(&rand_dvec(&mut rng, n));
    for form in [ProjectorForm::Sum, ProjectorForm::Product] {
        let s = solve(&[&e, &c1, &c2], Some(&d_r), form);
        let d = dvec(&s.rates);
        for (l, what) in [(&e, "main"), (&c1, "first"), (&c2, "second")] {
            assert_vclose(&(to_dmatrix(&l.j) * &d), &dvec(&l.c), 1e-12, what);
        }
        assert_eq!(&s.level_ranks[..3], &[5, 3, 2]);
        // The final projector annihilates every level and is a projector of rank 12 − 10.
        let p = to_dmatrix(&s.projector);
        for l in [&e, &c1, &c2] {
            assert!((to_dmatrix(&l.j) * &p).amax() < 1e-12, "J_ci P = 0");
        }
        assert_close(&(&p * &p), &p, 1e-12, "P² = P");
        assert_close(&p.transpose(), &p, 1e-12, "P symmetric");
        assert!((p.trace() - 2.0).abs() < 1e-10);
    }
}

#[test]
fn lower_tasks_never_change_higher_ones() {
    let mut rng = StdRng::seed_from_u64(31);
    for &n in &[12, 24, 48] {
        // Levels that over-constrain the chain: 5 + 6 + 6 + 24 rows, lower ones conflicting.
        let e = level(&mut rng, 5, n);
        let c1 = level(&mut rng, 6, n);
        let c2 = level(&mut rng, 6, n);
        let c3 = level(&mut rng, 24, n);
        let s1 = dvec(&solve(&[&e], None, ProjectorForm::Sum).rates);
        let s2 = dvec(&solve(&[&e, &c1], None, ProjectorForm::Sum).rates);
        let s3 = dvec(&solve(&[&e, &c1, &c2], None, ProjectorForm::Sum).rates);
        let s4 = dvec(&solve(&[&e, &c1, &c2, &c3], None, ProjectorForm::Sum).rates);
        let je = to_dmatrix(&e.j);
        let xe = je.clone() * &s1;
        for s in [&s2, &s3, &s4] {
            assert_vclose(&(&je * s), &xe, 1e-12, "J_e ḋ unchanged by lower levels");
        }
        let j1 = to_dmatrix(&c1.j);
        assert_vclose(
            &(&j1 * &s3),
            &(&j1 * &s2),
            1e-11,
            "J_c1 ḋ unchanged by level 2",
        );
        assert_vclose(
            &(&j1 * &s4),
            &(&j1 * &s2),
            1e-11,
            "J_c1 ḋ unchanged by level 3",
        );
        let j2 = to_dmatrix(&c2.j);
        assert_vclose(
            &(&j2 * &s4),
            &(&j2 * &s3),
            1e-10,
            "J_c2 ḋ unchanged by level 3",
        );
        if n >= 17 {
            // Room for 5 + 6 + 6 rows: the second constraint is met.
            assert_vclose(&(&j2 * &s3), &dvec(&c2.c), 1e-11, "level 2 met");
        } else {
            assert!(
                (&j2 * &s3 - dvec(&c2.c)).norm() > 1e-3,
                "level 2 cannot be met on 12"
            );
        }
    }
}

/// The printed equations, evaluated literally with nalgebra's allocating pseudo-inverse.
#[test]
fn recursion_matches_printed_eq16_and_eq18() {
    let mut rng = StdRng::seed_from_u64(32);
    let n = 16;
    let (e, c1, c2) = (
        level(&mut rng, 5, n),
        level(&mut rng, 4, n),
        level(&mut rng, 3, n),
    );
    let d_r = rand_dvec(&mut rng, n);
    let (je, j1c, j2c) = (to_dmatrix(&e.j), to_dmatrix(&c1.j), to_dmatrix(&c2.j));
    let (xe, c1d, c2d) = (dvec(&e.c), dvec(&c1.c), dvec(&c2.c));
    let id = DMatrix::<f64>::identity(n, n);
    let je_p = ref_pinv(&je);
    let p0 = &id - &je_p * &je;
    let j1 = &j1c * &p0; // Eq. 16a
    let x1 = &c1d - &j1c * &je_p * &xe;
    let j1_p = ref_pinv(&j1);
    let eq16 = &je_p * &xe + &j1_p * &x1 + &p0 * (&id - &j1_p * &j1) * &d_r;
    let eq17 = &je_p * &xe + &j1_p * &x1 + (&id - &je_p * &je - &j1_p * &j1) * &d_r;
    let two = [&e, &c1];
    for form in [ProjectorForm::Product, ProjectorForm::Sum] {
        let s = dvec(&solve(&two, Some(&vec_of(&d_r)), form).rates);
        assert_vclose(&s, &eq16, 1e-11, "Eq. 16");
        assert_vclose(&s, &eq17, 1e-11, "Eq. 17");
    }
    // Eq. 18/18a, the second order.
    let p1 = &id - &je_p * &je - &j1_p * &j1;
    let j2 = &j2c * &p1;
    let x2 = &c2d - &j2c * (&je_p * &xe + &j1_p * &x1);
    let j2_p = ref_pinv(&j2);
    let eq18 = &je_p * &xe + &j1_p * &x1 + &j2_p * &x2 + (&p1 - &j2_p * &j2) * &d_r;
    let three = [&e, &c1, &c2];
    let sp = solve(&three, Some(&vec_of(&d_r)), ProjectorForm::Product);
    let ss = solve(&three, Some(&vec_of(&d_r)), ProjectorForm::Sum);
    assert_vclose(&dvec(&ss.rates), &eq18, 1e-10, "Eq. 18");
    assert_vclose(
        &dvec(&sp.rates),
        &dvec(&ss.rates),
        1e-12,
        "Eq. 16 form = Eq. 17/18 form",
    );
    assert_close(
        &to_dmatrix(&sp.projector),
        &to_dmatrix(&ss.projector),
        1e-12,
        "projectors agree",
    );
}

#[test]
fn blocked_lower_task_adds_nothing() {
    let mut rng = StdRng::seed_from_u64(33);
    let n = 12;
    let e = level(&mut rng, 5, n);
    // A constraint whose rows lie in the main task's row space: no freedom is left for it.
    let mix = DMatrix::<f64>::from_fn(3, 5, |_, _| rng.random_range(-1.0..1.0));
    let blocked = Level {
        j: from_dmatrix(&(mix * to_dmatrix(&e.j))),
        c: vec_of(&rand_dvec(&mut rng, 3)),
    };
    let s1 = solve(&[&e], None, ProjectorForm::Sum);
    let s2 = solve(&[&e, &blocked], None, ProjectorForm::Sum);
    assert_eq!(
        s2.level_ranks[1], 0,
        "rounding residue must not count as rank"
    );
    assert_vclose(
        &dvec(&s2.rates),
        &dvec(&s1.rates),
        1e-12,
        "blocked level adds nothing",
    );
}

#[test]
fn damping_a_lower_level_keeps_higher_levels() {
    let mut rng = StdRng::seed_from_u64(34);
    let n = 12;
    let e = level(&mut rng, 5, n);
    let c1 = level(&mut rng, 6, n);
    let cfg = DampingConfig::new(10.0, 0.5).unwrap(); // always active
    let tasks = [Task::new(&e.j, &e.c), Task::new(&c1.j, &c1.c).damped(cfg)];
    let s = solve_priority(&tasks, None, &PriorityConfig::default()).unwrap();
    assert!(s.lambda_sq[1] > 0.0 && s.lambda_sq[0] == 0.0);
    assert_vclose(
        &(to_dmatrix(&e.j) * dvec(&s.rates)),
        &dvec(&e.c),
        1e-12,
        "main task exact",
    );
    let undamped = dvec(&solve(&[&e, &c1], None, ProjectorForm::Sum).rates);
    assert!(
        dvec(&s.rates).norm() < undamped.norm(),
        "damping shortens the step"
    );
}

#[test]
fn self_motion_keeps_both_endplanes_still() {
    let mut rng = StdRng::seed_from_u64(35);
    let n = 24;
    let (e, c1, c2) = (
        level(&mut rng, 5, n),
        level(&mut rng, 5, n),
        level(&mut rng, 6, n),
    );
    let s = self_motion(&e.j, &c1.j, &c2.j, &c2.c, None, &PriorityConfig::default()).unwrap();
    let d = dvec(&s.rates);
    assert!((to_dmatrix(&e.j) * &d).amax() < 1e-12, "J_e ḋ = 0");
    assert!((to_dmatrix(&c1.j) * &d).amax() < 1e-12, "J_c1 ḋ = 0");
    assert_vclose(
        &(to_dmatrix(&c2.j) * &d),
        &dvec(&c2.c),
        1e-11,
        "ċ_2 met (room: 24 − 10 ≥ 6)",
    );
    // The corrected Eq. 20 evaluated literally.
    let (je, j1c, j2c) = (to_dmatrix(&e.j), to_dmatrix(&c1.j), to_dmatrix(&c2.j));
    let id = DMatrix::<f64>::identity(n, n);
    let je_p = ref_pinv(&je);
    let j1 = &j1c * (&id - &je_p * &je);
    let p1 = &id - &je_p * &je - ref_pinv(&j1) * &j1;
    let eq20 = ref_pinv(&(&j2c * p1)) * dvec(&c2.c);
    assert_vclose(&d, &eq20, 1e-11, "[J_c2 (I − J_e⁺J_e − J_1⁺J_1)]⁺ ċ_2");
}

#[test]
fn priority_rejects_bad_input() {
    let mut rng = StdRng::seed_from_u64(36);
    let e = level(&mut rng, 5, 12);
    let other = level(&mut rng, 3, 10);
    let cfg = PriorityConfig::default();
    assert!(solve_priority::<24, 48>(&[], None, &cfg).is_err());
    let mixed = [Task::new(&e.j, &e.c), Task::new(&other.j, &other.c)];
    assert!(matches!(
        solve_priority(&mixed, None, &cfg),
        Err(IkError::DimensionMismatch { .. })
    ));
    let mut nan = e.c;
    nan[(1, 0)] = f64::NAN;
    assert!(matches!(
        solve_priority(&[Task::new(&e.j, &nan)], None, &cfg),
        Err(IkError::NonFinite { .. })
    ));
    let mut nan_j = e.j;
    nan_j[(0, 0)] = f64::INFINITY;
    assert!(solve_priority(&[Task::new(&nan_j, &e.c)], None, &cfg).is_err());
    let many = [Task::new(&e.j, &e.c); 9];
    assert!(solve_priority(&many, None, &cfg).is_err());
}

// ---------------------------------------------------------------------------------------
// Pseudokinematic solution (Eqs. 21–23).

struct Pk {
    j0: TaskMatrix,
    jd: TaskMatrix,
    h0: TaskMatrix,
    hd: TaskMatrix,
    phi: JointVector,
    xe: TaskVector,
}

fn pk(rng: &mut StdRng, n: usize) -> Pk {
    Pk {
        j0: random(rng, 5, 3),
        jd: random(rng, 5, n),
        h0: random(rng, 3, 3),
        hd: random(rng, 3, n),
        phi: vec_of(&rand_dvec(rng, 3)),
        xe: vec_of(&rand_dvec(rng, 5)),
    }
}

#[test]
fn pseudokinematic_tracks_and_conserves_momentum() {
    let mut rng = StdRng::seed_from_u64(40);
    for &n in &[12, 24, 48] {
        let p = pk(&mut rng, n);
        let d_r2 = vec_of::<48>(&rand_dvec(&mut rng, n));
        let pb = PseudokinematicProblem {
            j_0: &p.j0,
            j_d: &p.jd,
            h_0: &p.h0,
            h_d: &p.hd,
            phi0_dot: &p.phi,
            xe_dot: &p.xe,
            d_r2: Some(&d_r2),
        };
        let s = solve_pseudokinematic(&pb, Tolerance::Default).unwrap();
        let d = dvec(&s.rates);
        let (j0, jd, h0, hd) = (
            to_dmatrix(&p.j0),
            to_dmatrix(&p.jd),
            to_dmatrix(&p.h0),
            to_dmatrix(&p.hd),
        );
        let phi = dvec(&p.phi);
        assert_vclose(
            &(&jd * &d),
            &(dvec(&p.xe) - &j0 * &phi),
            1e-12,
            "J_d ḋ = ẋ_e − J_0Φ̇_0",
        );
        assert!(
            (&hd * &d + &h0 * &phi).amax() < 1e-12,
            "H_d ḋ + H_0 Φ̇_0 = 0"
        );
        assert_eq!((s.rank_j_d, s.rank_j_hd), (5, 3));
        // Same as the two-level priority solve (J_d first, H_d second).
        let rhs = vec_of::<24>(&(dvec(&p.xe) - &j0 * &phi));
        let mom = vec_of::<24>(&(-(&h0 * &phi)));
        let tasks = [Task::new(&p.jd, &rhs), Task::new(&p.hd, &mom)];
        let pr = solve_priority(&tasks, Some(&d_r2), &PriorityConfig::default()).unwrap();
        assert_vclose(&d, &dvec(&pr.rates), 1e-11, "Eq. 23 = two-level priority");
        // ḋ_r2 only moves inside N(J_d) ∩ N(H_d).
        let no_r2 = PseudokinematicProblem { d_r2: None, ..pb };
        let d0 = dvec(
            &solve_pseudokinematic(&no_r2, Tolerance::Default)
                .unwrap()
                .rates,
        );
        assert!((&jd * (&d - &d0)).amax() < 1e-12 && (&hd * (&d - &d0)).amax() < 1e-12);
    }
}

#[test]
fn pseudokinematic_without_room_reports_momentum_rank() {
    // n = 7: N(J_d) has dimension 2 < 3 momentum rows, although H_d has full rank.
    let mut rng = StdRng::seed_from_u64(41);
    let p = pk(&mut rng, 7);
    let pb = PseudokinematicProblem {
        j_0: &p.j0,
        j_d: &p.jd,
        h_0: &p.h0,
        h_d: &p.hd,
        phi0_dot: &p.phi,
        xe_dot: &p.xe,
        d_r2: None,
    };
    let s = solve_pseudokinematic(&pb, Tolerance::Default).unwrap();
    assert_eq!((s.rank_j_d, s.rank_j_hd), (5, 2));
    let d = dvec(&s.rates);
    let residual = to_dmatrix(&p.hd) * &d + to_dmatrix(&p.h0) * dvec(&p.phi);
    assert!(
        residual.norm() > 1e-6,
        "momentum cannot be conserved exactly"
    );
    // Tracking still has priority.
    let track = to_dmatrix(&p.jd) * &d + to_dmatrix(&p.j0) * dvec(&p.phi);
    assert_vclose(&track, &dvec(&p.xe), 1e-12, "docking rate met");
    let mut bad = p.phi;
    bad[(0, 0)] = f64::NAN;
    assert!(solve_pseudokinematic(
        &PseudokinematicProblem {
            phi0_dot: &bad,
            ..pb
        },
        Tolerance::Default
    )
    .is_err());
    let short = BoundedVector::<48>::zeros(2, 1);
    assert!(matches!(
        solve_pseudokinematic(
            &PseudokinematicProblem {
                phi0_dot: &short,
                ..pb
            },
            Tolerance::Default
        ),
        Err(IkError::DimensionMismatch { .. })
    ));
}

// ---------------------------------------------------------------------------------------
// Limits.

#[test]
fn speed_scaling_keeps_direction_and_caps_at_rated() {
    let mut rng = StdRng::seed_from_u64(50);
    for _ in 0..20 {
        let r0 = rand_dvec(&mut rng, 12) * rng.random_range(0.1..10.0);
        let mut r = vec_of::<48>(&r0);
        let rated = 0.9;
        let s = scale_to_rated_speed(&mut r, rated).unwrap();
        let peak = r0.amax();
        if peak <= rated {
            assert_eq!(s, 1.0);
            assert_eq!(dvec(&r), r0);
        } else {
            assert!((s - rated / peak).abs() < 1e-15);
            assert!(r.max_abs() <= rated && (r.max_abs() - rated).abs() < 1e-15);
            assert_vclose(&dvec(&r), &(&r0 * s), 1e-15, "same direction");
        }
    }
    let mut r = vec_of::<48>(&DVector::from_vec(vec![1.0, f64::NAN]));
    assert!(scale_to_rated_speed(&mut r, 1.0).is_err());
    let mut ok = vec_of::<48>(&DVector::from_vec(vec![1.0]));
    assert!(scale_to_rated_speed(&mut ok, 0.0).is_err());
}

#[test]
fn limit_push_points_away_from_nearer_limit() {
    let mut rng = StdRng::seed_from_u64(51);
    let n = 40;
    // Table 1: 400..651 mm members; soft range a little inside.
    let range = StrokeRange { lo: 0.41, hi: 0.64 };
    let ranges = [range; 40];
    let params = StrokeAvoidance {
        margin: 0.03,
        gain: 0.002,
    };
    let lengths = DVector::from_fn(n, |_, _| rng.random_range(0.39..0.66));
    let push = stroke_limit_rate(&vec_of::<48>(&lengths), &ranges, &params).unwrap();
    for (l, p) in lengths.iter().zip(push.as_slice()) {
        let (to_lo, to_hi) = (l - range.lo, range.hi - l);
        if to_lo.min(to_hi) >= params.margin {
            assert_eq!(*p, 0.0, "inactive away from the limits at {l}");
        } else if to_lo < to_hi {
            assert!(*p > 0.0, "pushes up near lo at {l}");
        } else {
            assert!(*p < 0.0, "pushes down near hi at {l}");
        }
    }
    // Equal to the gain at a soft limit; −dB/dl by finite differences.
    let at = |l: f64| {
        stroke_limit_rate(
            &vec_of::<48>(&DVector::from_vec(vec![l])),
            &ranges[..1],
            &params,
        )
        .unwrap()[(0, 0)]
    };
    assert!((at(range.lo) - params.gain).abs() < 1e-15);
    assert!((at(range.hi) + params.gain).abs() < 1e-15);
    let barrier = |l: f64| {
        let s_lo = ((range.lo + params.margin - l) / params.margin).max(0.0);
        let s_hi = ((l - range.hi + params.margin) / params.margin).max(0.0);
        params.gain * params.margin / 3.0 * (s_lo.powi(3) + s_hi.powi(3))
    };
    for &l in &[0.40, 0.415, 0.43, 0.5, 0.625, 0.65] {
        let h = 1e-6;
        let fd = -(barrier(l + h) - barrier(l - h)) / (2.0 * h);
        assert!(
            (fd - at(l)).abs() < 1e-9,
            "gradient at {l}: {fd} vs {}",
            at(l)
        );
    }
    // Narrow range (overlapping margins): still away from the nearer limit.
    let narrow = [StrokeRange { lo: 0.5, hi: 0.54 }];
    let p = |l: f64| {
        stroke_limit_rate(&vec_of::<48>(&DVector::from_vec(vec![l])), &narrow, &params).unwrap()
            [(0, 0)]
    };
    assert!(p(0.51) > 0.0 && p(0.53) < 0.0 && p(0.52).abs() < 1e-15);
    assert!(stroke_limit_rate(&vec_of::<48>(&lengths), &ranges[..3], &params).is_err());
    let bad = StrokeAvoidance {
        margin: 0.0,
        gain: 1.0,
    };
    assert!(stroke_limit_rate(&vec_of::<48>(&lengths), &ranges, &bad).is_err());
}

#[test]
fn predicted_length_check_finds_worst_violation() {
    let range = StrokeRange { lo: 0.4, hi: 0.65 };
    let ranges = [range; 3];
    let l = vec_of::<48>(&DVector::from_vec(vec![0.5, 0.6, 0.45]));
    let v = vec_of::<48>(&DVector::from_vec(vec![0.01, 0.04, -0.1]));
    assert_eq!(
        check_predicted_lengths(&l, &v, 0.1, &ranges).unwrap(),
        LengthCheck::InRange
    );
    match check_predicted_lengths(&l, &v, 1.0, &ranges).unwrap() {
        LengthCheck::OutOfRange {
            index, predicted, ..
        } => {
            assert_eq!(index, 2, "0.45 − 0.1 leaves by 0.05, 0.6 + 0.04 stays");
            assert!((predicted - 0.35).abs() < 1e-15);
        }
        LengthCheck::InRange => panic!("violation missed"),
    }
    assert!(check_predicted_lengths(&l, &v, -1.0, &ranges).is_err());
    assert!(check_predicted_lengths(&l, &v, 0.1, &ranges[..2]).is_err());
}

#[test]
fn actuator_push_maps_by_chain_rule() {
    let mut rng = StdRng::seed_from_u64(52);
    let l: M<48, 48> = random(&mut rng, 12, 12);
    let r = rand_dvec(&mut rng, 12);
    let d = to_joint_rates(&l, &vec_of::<48>(&r)).unwrap();
    assert_vclose(&dvec(&d), &(to_dmatrix(&l).transpose() * &r), 1e-14, "Lᵀ r");
}

// ---------------------------------------------------------------------------------------
// Singularity classification.

#[test]
fn classifies_constructed_configurations() {
    let mut rng = StdRng::seed_from_u64(60);
    let full: TaskMatrix = random(&mut rng, 5, 12);
    let deficient: TaskMatrix = random_rank(&mut rng, 5, 12, 4);
    let tol = 1e-8;
    let r = classify_singularity(&full, &full, tol).unwrap();
    assert_eq!(r.class, SingularityClass::Regular);
    assert_eq!((r.generalized.rank, r.pseudokinematic.rank), (5, 5));
    let r = classify_singularity(&deficient, &full, tol).unwrap();
    assert_eq!(r.class, SingularityClass::DynamicallySingular);
    assert!(r.generalized.inverse_condition < tol && r.pseudokinematic.inverse_condition > tol);
    assert_eq!(r.generalized.rank, 4);
    for j_gen in [&full, &deficient] {
        let r = classify_singularity(j_gen, &deficient, tol).unwrap();
        assert_eq!(r.class, SingularityClass::KinematicallySingular);
    }
    // Near-singular but above the tolerance is regular; the tolerance decides.
    let u = DMatrix::<f64>::from_fn(5, 5, |_, _| rng.random_range(-1.0..1.0))
        .qr()
        .q();
    let v = DMatrix::<f64>::from_fn(12, 5, |_, _| rng.random_range(-1.0..1.0))
        .qr()
        .q();
    let s = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 1.0, 1.0, 1.0, 1e-6]));
    let near: TaskMatrix = from_dmatrix(&(&u * s * v.transpose()));
    let r = classify_singularity(&near, &full, 1e-8).unwrap();
    assert_eq!(r.class, SingularityClass::Regular);
    assert!((r.generalized.sigma_min - 1e-6).abs() < 1e-15);
    let r = classify_singularity(&near, &full, 1e-4).unwrap();
    assert_eq!(r.class, SingularityClass::DynamicallySingular);
    let zero = TaskMatrix::zeros(5, 12);
    assert_eq!(
        classify_singularity(&full, &zero, tol).unwrap().class,
        SingularityClass::KinematicallySingular
    );
    assert!(classify_singularity(&full, &full, -1.0).is_err());
    let mut nan = full;
    nan[(0, 0)] = f64::NAN;
    assert!(classify_singularity(&nan, &full, tol).is_err());
}

/// A projected Jacobian whose lost rank shows up as rounding noise (rows ~1e-17 of the
/// rest): Jacobi must still converge, and the noise must not count as rank.
#[test]
fn svd_converges_with_noise_rows() {
    let mut rng = StdRng::seed_from_u64(99);
    for trial in 0..200 {
        let mut a: M<24, 48> = random(&mut rng, 6, 12);
        let noisy = 1 + trial % 5;
        for i in 6 - noisy..6 {
            for j in 0..12 {
                a[(i, j)] = rng.random_range(-1.0..1.0) * 1e-17 * (1.0 + (trial % 7) as f64);
            }
        }
        let svd = Svd::new(&a).expect("converges");
        assert_eq!(svd.rank(Tolerance::Default).unwrap(), 6 - noisy);
        check_svd(&a);
    }
}

/// The priority solution is the sum of its per-level increments, and each increment lies
/// in the null space of every higher level.
#[test]
fn priority_increments_sum_to_the_rates_and_respect_priority() {
    let mut rng = StdRng::seed_from_u64(100);
    let j0: TaskMatrix = random(&mut rng, 5, 12);
    let j1: TaskMatrix = random(&mut rng, 4, 12);
    let j2: TaskMatrix = random(&mut rng, 6, 12);
    let r0 = TaskVector::from_fn(5, 1, |_, _| rng.random_range(-1.0..1.0));
    let r1 = TaskVector::from_fn(4, 1, |_, _| rng.random_range(-1.0..1.0));
    let r2 = TaskVector::from_fn(6, 1, |_, _| rng.random_range(-1.0..1.0));
    let d_r = JointVector::from_fn(12, 1, |_, _| rng.random_range(-1.0..1.0));
    let tasks = [
        Task::new(&j0, &r0),
        Task::new(&j1, &r1),
        Task::new(&j2, &r2),
    ];
    let sol = solve_priority(&tasks, Some(&d_r), &PriorityConfig::default()).unwrap();
    let mut sum = JointVector::zeros(12, 1);
    for inc in &sol.increments[..4] {
        sum.axpy(1.0, inc);
    }
    for i in 0..12 {
        assert!((sum[(i, 0)] - sol.rates[(i, 0)]).abs() < 1e-12);
    }
    let jacobians = [&j0, &j1, &j2];
    for (level, inc) in sol.increments[..4].iter().enumerate() {
        for higher in &jacobians[..level.min(3)] {
            for r in 0..higher.rows() {
                let v: f64 = (0..12).map(|c| higher[(r, c)] * inc[(c, 0)]).sum();
                assert!(
                    v.abs() < 1e-10,
                    "level {level} increment moves a higher level by {v}"
                );
            }
        }
    }
}

/// A 6×12 hold level with locked actuators' columns zeroed, taken from a run where Jacobi
/// once failed to converge: rank 5 with σ_6 ~ 6e-17.
#[test]
fn svd_converges_on_a_locked_hold_level() {
    let w = [
        0.0,
        0.0,
        0.0,
        0.0,
        -0.1307138987165351,
        -0.3561366181794748,
        -0.14814121090666865,
        0.0,
        0.0,
        -0.24189051396298533,
        -0.18010978673537126,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.03158283949608748,
        0.07847324568537034,
        -0.0552351880849055,
        0.0,
        0.0,
        0.0023029806446303643,
        0.06297468718856992,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.15390901490586972,
        -0.5221282688348611,
        -0.14601097513591738,
        0.0,
        0.0,
        -0.26505041849461897,
        -0.1995664761983027,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.179285308804808,
        0.34303743768607187,
        -0.20896454099797734,
        0.0,
        0.0,
        0.032160405057053046,
        0.36421451645985026,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.4072482427402593,
        1.1557364690572425,
        0.3913914269782981,
        0.0,
        0.0,
        0.6757867124147354,
        0.5611788155051317,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.19070915042944717,
        -0.11408480663337624,
        0.08017077271921175,
        0.0,
        0.0,
        -0.020552912826534375,
        -0.3936579530811287,
        0.0,
    ];
    // `w` is the transposed 12×6 matrix, column-major: entry (i, j) of A (6×12) is w[12 i + j].
    let a: M<24, 48> = M::from_fn(6, 12, |i, j| w[12 * i + j]);
    let svd = Svd::new(&a).expect("converges");
    assert_eq!(svd.rank(Tolerance::Default).unwrap(), 5);
    check_svd(&a);
}

/// Factors, orthonormality and singular values of a decomposition `svd` of `a`.
fn check_factors<const R: usize, const C: usize>(svd: &Svd<R, C>, a: &M<R, C>, what: &str) {
    let k = a.rows().min(a.cols());
    let (u, v) = (to_dmatrix(svd.u()), to_dmatrix(svd.v()));
    let s = svd.singular_values();
    let sigma = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(s));
    let scale = a.max_abs().max(1e-300);
    let err = (&u * sigma * v.transpose() - to_dmatrix(a)).amax() / scale;
    assert!(err < 1e-13, "{what}: reconstruction {err:e}");
    let eu = (u.transpose() * &u - DMatrix::identity(k, k)).amax();
    let ev = (v.transpose() * &v - DMatrix::identity(k, k)).amax();
    assert!(
        eu < 1e-13 && ev < 1e-13,
        "{what}: orthonormality {eu:e} {ev:e}"
    );
    let cold = Svd::new(a).unwrap();
    for (x, y) in s.iter().zip(cold.singular_values()) {
        assert!((x - y).abs() <= 1e-13 * scale, "{what}: σ {x} vs {y}");
    }
}

#[test]
fn svd_warm_start_matches_cold_and_saves_sweeps() {
    let mut rng = StdRng::seed_from_u64(11);
    for &(m, n, rank) in &[(5, 12, 5), (6, 12, 6), (5, 48, 5), (12, 5, 5), (6, 12, 4)] {
        let base: M<24, 48> = random_rank(&mut rng, m, n, rank);
        let drift: M<24, 48> = random(&mut rng, m, n);
        let mut warm = Svd::<24, 48>::default();
        let (mut warm_sweeps, mut cold_sweeps) = (0, 0);
        // Beyond WARM_RUNS steps, so the periodic cold restart is crossed too.
        for step in 0..150 {
            // A matrix moving by ~1e-3 of its size per step, as a Jacobian does.
            let t = step as f64 * 1e-3;
            let a = M::<24, 48>::from_fn(m, n, |i, j| base[(i, j)] + t.sin() * drift[(i, j)]);
            warm.compute_warm(&a).unwrap();
            check_factors(&warm, &a, &format!("{m}x{n} rank {rank} step {step}"));
            if step > 0 && step % 64 != 0 {
                warm_sweeps += warm.sweeps();
                cold_sweeps += Svd::new(&a).unwrap().sweeps();
            }
        }
        assert!(
            warm_sweeps < cold_sweeps,
            "{m}x{n}: warm {warm_sweeps} sweeps vs cold {cold_sweeps}"
        );
    }
}

#[test]
fn svd_warm_start_after_a_failure_or_another_shape() {
    let mut rng = StdRng::seed_from_u64(12);
    let a: M<24, 48> = random(&mut rng, 5, 12);
    let mut svd = Svd::<24, 48>::default();
    svd.compute_warm(&a).unwrap();
    let mut bad = a;
    bad[(2, 3)] = f64::NAN;
    assert!(svd.compute_warm(&bad).is_err());
    assert!(svd.singular_values().is_empty() && svd.u().rows() == 0);
    svd.compute_warm(&a).unwrap();
    check_factors(&svd, &a, "after a failure");
    let other: M<24, 48> = random(&mut rng, 6, 12);
    svd.compute_warm(&other).unwrap();
    check_factors(&svd, &other, "other shape");
    svd.compute_values(&a).unwrap();
    svd.compute_warm(&a).unwrap();
    check_factors(&svd, &a, "after values only");
}

#[test]
fn priority_solver_reused_equals_fresh_solves() {
    use controller::ik::priority::{solve_priority, PriorityConfig, PrioritySolver, Task};
    let mut rng = StdRng::seed_from_u64(13);
    let mut solver = PrioritySolver::<24, 48>::default();
    let (j0, j1): (M<24, 48>, M<24, 48>) = (random(&mut rng, 5, 12), random(&mut rng, 6, 12));
    let c0 = M::<24, 1>::from_fn(5, 1, |_, _| rng.random_range(-1.0..1.0));
    let c1 = M::<24, 1>::from_fn(6, 1, |_, _| rng.random_range(-1.0..1.0));
    let d_r = M::<48, 1>::from_fn(12, 1, |_, _| rng.random_range(-1.0..1.0));
    let cfg = PriorityConfig::default();
    for step in 0..80 {
        let t = step as f64 * 1e-3;
        let a0 = M::<24, 48>::from_fn(5, 12, |i, j| j0[(i, j)] * (1.0 + t * (i + j) as f64));
        let a1 = M::<24, 48>::from_fn(6, 12, |i, j| j1[(i, j)] + t * (i as f64 - j as f64));
        let tasks = [Task::new(&a0, &c0), Task::new(&a1, &c1)];
        let fresh = solve_priority(&tasks, Some(&d_r), &cfg).unwrap();
        let reused = solver.solve(&tasks, Some(&d_r), &cfg).unwrap();
        let diff = (dvec(&fresh.rates) - dvec(&reused.rates)).amax();
        assert!(diff < 1e-12, "step {step}: {diff:e}");
        assert_eq!(fresh.level_ranks, reused.level_ranks);
        let (a, b) = (fresh.main_singular_values(), reused.main_singular_values());
        assert_eq!(a.len(), 5);
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-13 * a[0]);
        }
        let svd = Svd::new(&a0).unwrap();
        for (x, y) in a.iter().zip(svd.singular_values()) {
            assert!((x - y).abs() < 1e-13 * a[0]);
        }
    }
}
