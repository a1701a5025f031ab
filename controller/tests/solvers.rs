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
