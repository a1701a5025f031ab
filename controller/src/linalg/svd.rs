//! Allocation-free singular value decomposition by one-sided Jacobi (Hestenes).
//!
//! Plane rotations are applied from the right to the working matrix until its columns are
//! mutually orthogonal; the column norms are then the singular values. Working on the
//! matrix itself when it is tall and on its transpose when it is wide keeps the number of
//! columns at k = min(m, n), so a 5×48 Jacobian needs 10 column pairs per sweep. Jacobi is
//! chosen over Golub–Kahan because it is short, needs no workspace beyond the outputs and
//! computes small singular values to high relative accuracy, which is what rank decisions
//! near a singular configuration rest on.
//!
//! The thin factors satisfy `A = U Σ Vᵀ` with U (m×k) and V (n×k) having orthonormal
//! columns even for rank-deficient or zero A: columns whose direction is undefined
//! (singular value exactly or numerically zero) are completed to an orthonormal set.

use super::{BoundedMatrix, LinalgError, ViewMut};

/// Sweeps allowed before giving up; quadratic convergence needs about 6–10.
const MAX_SWEEPS: usize = 60;

/// How small a singular value must be to count as zero (rank, pseudo-inverse truncation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Tolerance {
    /// `max(m, n) · ε · σ_max`, the usual floating-point rank tolerance.
    Default,
    /// `r · σ_max` for the given `r ≥ 0`.
    Relative(f64),
    /// The given absolute threshold (in the units of the matrix).
    Absolute(f64),
}

/// Thin SVD `A = U Σ Vᵀ` of an `m × n` bounded matrix; `k = min(m, n)`.
/// U is stored `m × k` in `R × C` capacity and V `n × k` in `C × R` (k ≤ min(R, C)).
#[derive(Clone, Debug)]
pub struct Svd<const R: usize, const C: usize> {
    u: BoundedMatrix<R, C>,
    v: BoundedMatrix<C, R>,
    sigma: [f64; C],
    rows: usize,
    cols: usize,
    sweeps: usize,
}

impl<const R: usize, const C: usize> Svd<R, C> {
    /// Decomposes `a`. Fails on non-finite entries (never panics on data).
    pub fn new(a: &BoundedMatrix<R, C>) -> Result<Self, LinalgError> {
        let mut svd = Self::empty();
        svd.compute(a)?;
        Ok(svd)
    }

    /// The decomposition of the 0×0 matrix: storage for [`Svd::compute`] to fill.
    pub fn empty() -> Self {
        Self {
            u: BoundedMatrix::zeros(0, 0),
            v: BoundedMatrix::zeros(0, 0),
            sigma: [0.0; C],
            rows: 0,
            cols: 0,
            sweeps: 0,
        }
    }

    /// Decomposes `a` into this (reused) storage.
    pub fn compute(&mut self, a: &BoundedMatrix<R, C>) -> Result<(), LinalgError> {
        if !a.is_finite() {
            return Err(LinalgError::NonFinite { what: "svd input" });
        }
        let (m, n) = (a.rows(), a.cols());
        let k = m.min(n);
        self.rows = m;
        self.cols = n;
        self.sigma = [0.0; C];
        // Scaling by a power of two is exact and keeps the squared norms far from
        // overflow and underflow whatever the units of the entries.
        let amax = a.max_abs();
        let scale = if amax > 0.0 {
            2f64.powi(-(amax.log2().floor() as i32).clamp(-1000, 1000))
        } else {
            1.0
        };
        if m >= n {
            // Columns of A are orthogonalised in U; the rotations accumulate in V.
            self.u.resize(m, n);
            for j in 0..n {
                for i in 0..m {
                    self.u[(i, j)] = a[(i, j)] * scale;
                }
            }
            set_identity(&mut self.v, n);
            self.sweeps = orthogonalize(&mut self.u, &mut self.v)?;
            finish(&mut self.u, &mut self.v, &mut self.sigma[..k]);
        } else {
            // Wide: orthogonalise the columns of Aᵀ (Aᵀ = V Σ Uᵀ), rotations go to U.
            self.v.resize(n, m);
            for j in 0..m {
                for i in 0..n {
                    self.v[(i, j)] = a[(j, i)] * scale;
                }
            }
            set_identity(&mut self.u, m);
            self.sweeps = orthogonalize(&mut self.v, &mut self.u)?;
            finish(&mut self.v, &mut self.u, &mut self.sigma[..k]);
        }
        for s in &mut self.sigma[..k] {
            *s /= scale;
        }
        Ok(())
    }

    /// Rows m of the decomposed matrix.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Columns n of the decomposed matrix.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Jacobi sweeps the decomposition took (the last one rotates nothing).
    pub fn sweeps(&self) -> usize {
        self.sweeps
    }

    /// The k = min(m, n) singular values, sorted descending.
    pub fn singular_values(&self) -> &[f64] {
        &self.sigma[..self.rows.min(self.cols)]
    }

    /// Left singular vectors, `m × k`, orthonormal columns.
    pub fn u(&self) -> &BoundedMatrix<R, C> {
        &self.u
    }

    /// Right singular vectors, `n × k`, orthonormal columns.
    pub fn v(&self) -> &BoundedMatrix<C, R> {
        &self.v
    }

    /// Largest singular value (0 for an empty matrix).
    pub fn sigma_max(&self) -> f64 {
        self.singular_values().first().copied().unwrap_or(0.0)
    }

    /// Smallest of the k singular values (0 for an empty matrix).
    pub fn sigma_min(&self) -> f64 {
        self.singular_values().last().copied().unwrap_or(0.0)
    }

    /// The absolute threshold a tolerance stands for on this matrix.
    pub fn threshold(&self, tol: Tolerance) -> Result<f64, LinalgError> {
        let t = match tol {
            Tolerance::Default => self.rows.max(self.cols) as f64 * f64::EPSILON * self.sigma_max(),
            Tolerance::Relative(r) if r.is_finite() && r >= 0.0 => r * self.sigma_max(),
            Tolerance::Absolute(a) if a.is_finite() && a >= 0.0 => a,
            _ => return Err(LinalgError::InvalidParameter { what: "tolerance" }),
        };
        Ok(t)
    }

    /// Number of singular values above the tolerance's threshold.
    pub fn rank(&self, tol: Tolerance) -> Result<usize, LinalgError> {
        let t = self.threshold(tol)?;
        // Sorted descending, so the count is a prefix length.
        Ok(self
            .singular_values()
            .iter()
            .take_while(|&&s| s > t)
            .count())
    }

    /// σ_max / σ_min; infinite when σ_min is zero or the matrix is empty.
    pub fn condition_number(&self) -> f64 {
        let s_min = self.sigma_min();
        if s_min > 0.0 {
            self.sigma_max() / s_min
        } else {
            f64::INFINITY
        }
    }

    /// Yoshikawa manipulability, the product of the k singular values: `sqrt(det(A Aᵀ))`
    /// for m ≤ n (`sqrt(det(AᵀA))` for m ≥ n); zero when rank-deficient, 1 when empty.
    pub fn manipulability(&self) -> f64 {
        self.singular_values().iter().product()
    }
}

impl<const R: usize, const C: usize> Default for Svd<R, C> {
    fn default() -> Self {
        Self::empty()
    }
}

fn set_identity<const R: usize, const C: usize>(m: &mut BoundedMatrix<R, C>, n: usize) {
    m.resize(n, n);
    let mut v = m.view_mut();
    v.fill(0.0);
    v.fill_diagonal(1.0);
}

/// Cyclic one-sided Jacobi on the columns of `w`, accumulating the rotations in `acc`.
/// Returns the number of sweeps.
fn orthogonalize<const R1: usize, const C1: usize, const R2: usize, const C2: usize>(
    w: &mut BoundedMatrix<R1, C1>,
    acc: &mut BoundedMatrix<R2, C2>,
) -> Result<usize, LinalgError> {
    let k = w.cols();
    // A pair counts as orthogonal when its cosine is below this (Demmel–Veselić use m·ε).
    let tol = (w.rows().max(1) as f64) * f64::EPSILON;
    // A column below ε‖A‖_F is rounding noise (the lost rank of a projected Jacobian, a
    // locked actuator's leftovers): its cosine with any other column is noise too and can
    // stay above `tol` for ever, so pairs with such a column are not rotated, and `finish`
    // replaces its direction. ε‖A‖_F is below every rank tolerance (max(m,n)·ε·σ_max).
    let negligible = noise_floor(w).powi(2);
    let mut wv = w.view_mut();
    let mut av = acc.view_mut();
    for sweep in 1..=MAX_SWEEPS {
        let mut rotated = false;
        for i in 0..k {
            for j in i + 1..k {
                let alpha = wv.column(i).norm_squared();
                let beta = wv.column(j).norm_squared();
                let gamma = wv.column(i).dot(&wv.column(j));
                if gamma == 0.0
                    || alpha.min(beta) <= negligible
                    || gamma.abs() <= tol * alpha.sqrt() * beta.sqrt()
                {
                    continue;
                }
                rotated = true;
                // Smaller root t of t² + 2ζt − 1 = 0 zeroes the pair's inner product;
                // |t| ≤ 1 keeps the rotation angle ≤ π/4 (needed for convergence).
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + 1f64.hypot(zeta));
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                rotate(&mut wv, i, j, c, s);
                rotate(&mut av, i, j, c, s);
            }
        }
        if !rotated {
            return Ok(sweep);
        }
    }
    Err(LinalgError::NoConvergence { sweeps: MAX_SWEEPS })
}

fn rotate<const R: usize>(m: &mut ViewMut<'_, R>, i: usize, j: usize, c: f64, s: f64) {
    for r in 0..m.nrows() {
        let (x, y) = (m[(r, i)], m[(r, j)]);
        m[(r, i)] = c * x - s * y;
        m[(r, j)] = s * x + c * y;
    }
}

/// Column norm below which a column of `w` is rounding noise: ε‖w‖_F.
fn noise_floor<const R: usize, const C: usize>(w: &BoundedMatrix<R, C>) -> f64 {
    f64::EPSILON * w.view().norm()
}

/// Sorts by column norm (descending, permuting `acc` alike), stores the norms in `sigma`
/// and normalises the columns of `w`, completing the undefined ones.
fn finish<const R1: usize, const C1: usize, const R2: usize, const C2: usize>(
    w: &mut BoundedMatrix<R1, C1>,
    acc: &mut BoundedMatrix<R2, C2>,
    sigma: &mut [f64],
) {
    let k = w.cols();
    let noise = noise_floor(w);
    let mut wv = w.view_mut();
    let mut av = acc.view_mut();
    for (j, s) in sigma.iter_mut().enumerate() {
        *s = wv.column(j).norm();
    }
    for i in 0..k {
        let best = (i..k).fold(i, |b, j| if sigma[j] > sigma[b] { j } else { b });
        if best != i {
            sigma.swap(i, best);
            wv.swap_columns(i, best);
            av.swap_columns(i, best);
        }
    }
    // Below this the column is rounding noise whose direction is not orthogonal to the
    // others (`orthogonalize` leaves it alone) or exactly zero: σ is kept, the direction
    // completed, and the error is ≤ σ < ε‖A‖_F.
    let floor = noise;
    let defined = sigma.iter().take_while(|&&s| s > floor && s > 0.0).count();
    for (j, &s) in sigma[..defined].iter().enumerate() {
        wv.column_mut(j).scale_mut(1.0 / s);
    }
    for j in defined..k {
        complete_column(&mut wv, j);
    }
}

/// Replaces column `j` by a unit vector orthogonal to columns `0..j`, which are
/// orthonormal. The unit basis vector with the largest residual is the best-conditioned
/// start: its residual norm² is 1 − Σ_l w[i,l]², at least (len − j)/len > 0.
fn complete_column<const R: usize>(w: &mut ViewMut<'_, R>, j: usize) {
    let len = w.nrows();
    let residual =
        |w: &ViewMut<'_, R>, i: usize| 1.0 - (0..j).map(|l| w[(i, l)] * w[(i, l)]).sum::<f64>();
    let best = (0..len).fold(0, |b, i| {
        if residual(w, i) > residual(w, b) {
            i
        } else {
            b
        }
    });
    w.column_mut(j).fill(0.0);
    w[(best, j)] = 1.0;
    // Two Gram–Schmidt passes: the second removes what rounding left of the first.
    for _ in 0..2 {
        for l in 0..j {
            let d = w.column(l).dot(&w.column(j));
            for r in 0..len {
                let x = w[(r, l)];
                w[(r, j)] -= d * x;
            }
        }
    }
    let norm = w.column(j).norm();
    w.column_mut(j).scale_mut(1.0 / norm);
}
