//! Allocation-free Cholesky factorisation `A = L Lᵀ` of a small symmetric positive
//! definite bounded matrix, for the weight-matrix solves of the weighted inverse.
//! nalgebra's `Cholesky` on `Dyn` storage allocates its own copy, hence this one.

use super::{BoundedMatrix, LinalgError};

/// The lower-triangular factor L of `A = L Lᵀ`.
#[derive(Clone, Debug)]
pub struct Cholesky<const N: usize> {
    l: BoundedMatrix<N, N>,
}

impl<const N: usize> Cholesky<N> {
    /// Factors the square matrix `a`, reading only its lower triangle. Fails when `a` is
    /// not square, not finite, or a pivot is not positive (not positive definite).
    pub fn new(a: &BoundedMatrix<N, N>) -> Result<Self, LinalgError> {
        let n = a.rows();
        if a.cols() != n {
            return Err(LinalgError::DimensionMismatch {
                what: "cholesky: square matrix",
                expected: (n, n),
                found: (a.rows(), a.cols()),
            });
        }
        if !a.is_finite() {
            return Err(LinalgError::NonFinite {
                what: "cholesky input",
            });
        }
        let mut l = BoundedMatrix::<N, N>::zeros(n, n);
        for j in 0..n {
            let d = a[(j, j)] - (0..j).map(|k| l[(j, k)] * l[(j, k)]).sum::<f64>();
            // A NaN pivot (overflow of inf − inf) is as bad as a non-positive one.
            if d.is_nan() || d <= 0.0 {
                return Err(LinalgError::NotPositiveDefinite {
                    what: "cholesky input",
                });
            }
            let d = d.sqrt();
            l[(j, j)] = d;
            for i in j + 1..n {
                let s = a[(i, j)] - (0..j).map(|k| l[(i, k)] * l[(j, k)]).sum::<f64>();
                l[(i, j)] = s / d;
            }
        }
        Ok(Self { l })
    }

    /// The factor L (lower triangular).
    pub fn l(&self) -> &BoundedMatrix<N, N> {
        &self.l
    }

    /// Overwrites `b` (n × any) with `A⁻¹ b`, by forward then backward substitution.
    pub fn solve_in_place<const R: usize, const C: usize>(
        &self,
        b: &mut BoundedMatrix<R, C>,
    ) -> Result<(), LinalgError> {
        let n = self.l.rows();
        if b.rows() != n {
            return Err(LinalgError::DimensionMismatch {
                what: "cholesky solve: rhs rows",
                expected: (n, b.cols()),
                found: (b.rows(), b.cols()),
            });
        }
        let l = &self.l;
        for c in 0..b.cols() {
            for i in 0..n {
                let s = b[(i, c)] - (0..i).map(|k| l[(i, k)] * b[(k, c)]).sum::<f64>();
                b[(i, c)] = s / l[(i, i)];
            }
            for i in (0..n).rev() {
                let s = b[(i, c)] - (i + 1..n).map(|k| l[(k, i)] * b[(k, c)]).sum::<f64>();
                b[(i, c)] = s / l[(i, i)];
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_spd_and_rejects_indefinite() {
        let n = 6;
        let a = BoundedMatrix::<24, 24>::from_fn(n, n, |i, j| {
            if i == j {
                4.0 + i as f64
            } else {
                1.0 / (1.0 + (i + j) as f64)
            }
        });
        let chol = Cholesky::new(&a).unwrap();
        let mut x = BoundedMatrix::<24, 2>::from_fn(n, 2, |i, j| (i + 3 * j) as f64);
        let b = x;
        chol.solve_in_place(&mut x).unwrap();
        for c in 0..2 {
            for i in 0..n {
                let ax: f64 = (0..n).map(|k| a[(i, k)] * x[(k, c)]).sum();
                assert!((ax - b[(i, c)]).abs() < 1e-13);
            }
        }
        let mut bad = a;
        bad[(3, 3)] = -1.0;
        assert!(Cholesky::new(&bad).is_err());
        bad[(3, 3)] = f64::NAN;
        assert!(matches!(
            Cholesky::new(&bad),
            Err(LinalgError::NonFinite { .. })
        ));
    }
}
