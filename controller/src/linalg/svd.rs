//! Allocation-free singular value decomposition by one-sided Jacobi (Hestenes).
//!
//! Plane rotations are applied from the right to the working matrix until its columns are
//! mutually orthogonal; the column norms are then the singular values. Working on the
//! matrix itself when it is tall and on its transpose when it is wide keeps the number of
//! columns at k = min(m, n), so a 5×48 Jacobian needs 10 column pairs per sweep. Jacobi is
//! chosen over Golub–Kahan because it is short, needs no workspace beyond the outputs (and
//! k cached column norms) and computes small singular values to high relative accuracy,
//! which is what rank decisions near a singular configuration rest on.
//!
//! Each sweep is row-cyclic over the columns sorted by decreasing norm at its start (a
//! once-per-sweep form of de Rijk's pivoting): fewer sweeps than the plain cyclic order,
//! markedly so on graded or ill-conditioned matrices (5×12 with σ spanning 1e-12..1:
//! 4 instead of 5–6; 48×48: 13 instead of 20). A rotation's angle is a chain of square
//! roots and divisions whose latency, not the arithmetic, bounds a sweep at these sizes,
//! so the pairs are issued by antidiagonals of the (i, j) table: their pairs are disjoint
//! and overlap, and the order gives bit for bit the row-cyclic result.
//!
//! The thin factors satisfy `A = U Σ Vᵀ` with U (m×k) and V (n×k) having orthonormal
//! columns even for rank-deficient or zero A: columns whose direction is undefined
//! (singular value exactly or numerically zero) are completed to an orthonormal set.

use super::{BoundedMatrix, LinalgError, ViewMut};

/// Warm starts in a row before [`Svd::compute_warm`] starts from the identity again: each
/// carries the last factor's orthogonality error (a few ε) forward.
const WARM_RUNS: u32 = 64;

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
    /// Decompositions since the last one started from the identity.
    warm_runs: u32,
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
            warm_runs: 0,
        }
    }

    /// Decomposes `a` into this (reused) storage.
    pub fn compute(&mut self, a: &BoundedMatrix<R, C>) -> Result<(), LinalgError> {
        self.decompose(a, Start::Identity)
    }

    /// Decomposes `a`, starting the rotations from this storage's last singular vectors
    /// when `a` has the last matrix's shape (else as [`Self::compute`]). Jacobi converges
    /// from any orthogonal start to the same decomposition (to rounding; the vectors of a
    /// repeated singular value may come out as another basis of their space, and each
    /// vector's sign may flip), and from the vectors of a matrix that differs by little, in
    /// fewer sweeps: a control loop decomposing a slowly changing Jacobian every step
    /// calls this. After 64 warm starts in a row (`WARM_RUNS`) one starts cold again, so the
    /// rounding of the accumulated factor cannot build up over the steps.
    pub fn compute_warm(&mut self, a: &BoundedMatrix<R, C>) -> Result<(), LinalgError> {
        let (m, n) = (a.rows(), a.cols());
        let k = m.min(n);
        let acc = if m >= n {
            (self.v.rows(), self.v.cols())
        } else {
            (self.u.rows(), self.u.cols())
        };
        let warm = k > 0
            && self.rows == m
            && self.cols == n
            && acc == (k, k)
            && self.warm_runs < WARM_RUNS;
        self.warm_runs = if warm { self.warm_runs + 1 } else { 0 };
        self.decompose(a, if warm { Start::Last } else { Start::Identity })
    }

    /// Computes only the singular values of `a` (for σ_min, the rank or the
    /// manipulability), into this storage. Skipping the accumulation of the rotations and
    /// the normalising and completing of the vectors saves 4–20 % of [`Self::compute`]'s
    /// time at control sizes (least for 5×48, whose accumulated U is only 5×5; most for
    /// the 11-row stack). The values are exactly those `compute` gives, as the rotations
    /// of the working matrix do not depend on the accumulated ones.
    ///
    /// After it succeeds [`Self::u`] and [`Self::v`] are empty (0×0), not stale factors of
    /// an earlier matrix: a caller that needs them must use [`Self::compute`]. Everything
    /// derived from the values alone (`singular_values`, `sigma_min`, `sigma_max`, `rank`,
    /// `condition_number`, `manipulability`, `sweeps`) is valid.
    pub fn compute_values(&mut self, a: &BoundedMatrix<R, C>) -> Result<(), LinalgError> {
        self.decompose(a, Start::ValuesOnly)
    }

    fn decompose(&mut self, a: &BoundedMatrix<R, C>, start: Start) -> Result<(), LinalgError> {
        let result = self.try_decompose(a, start);
        if result.is_err() {
            // Nothing half-done may serve as a warm start or be read as a result.
            self.rows = 0;
            self.cols = 0;
            self.u.resize(0, 0);
            self.v.resize(0, 0);
        }
        result
    }

    fn try_decompose(&mut self, a: &BoundedMatrix<R, C>, start: Start) -> Result<(), LinalgError> {
        let Some(amax) = max_abs_if_finite(a) else {
            return Err(LinalgError::NonFinite { what: "svd input" });
        };
        let (m, n) = (a.rows(), a.cols());
        let k = m.min(n);
        self.rows = m;
        self.cols = n;
        self.sigma = [0.0; C];
        // Scaling by a power of two is exact and keeps the squared norms far from
        // overflow and underflow whatever the units of the entries.
        let scale = if amax > 0.0 {
            2f64.powi(-(amax.log2().floor() as i32).clamp(-1000, 1000))
        } else {
            1.0
        };
        let mut norms = [CachedNorm::default(); C];
        if m >= n {
            // Columns of A are orthogonalised in U; the rotations accumulate in V.
            self.u.resize(m, n);
            for j in 0..n {
                for i in 0..m {
                    let x = if start == Start::Last {
                        (0..n).map(|l| a[(i, l)] * self.v[(l, j)]).sum::<f64>()
                    } else {
                        a[(i, j)]
                    };
                    self.u[(i, j)] = x * scale;
                }
            }
            let (w, acc) = (&mut self.u, &mut self.v);
            self.sweeps = jacobi(w, acc, start, &mut self.sigma[..k], &mut norms[..k])?;
        } else {
            // Wide: orthogonalise the columns of Aᵀ (Aᵀ = V Σ Uᵀ), rotations go to U.
            self.v.resize(n, m);
            for j in 0..m {
                for i in 0..n {
                    let x = if start == Start::Last {
                        // (Aᵀ U)_ij: column i of A against column j of U, both contiguous.
                        a.view().column(i).dot(&self.u.view().column(j))
                    } else {
                        a[(j, i)]
                    };
                    self.v[(i, j)] = x * scale;
                }
            }
            let (w, acc) = (&mut self.v, &mut self.u);
            self.sweeps = jacobi(w, acc, start, &mut self.sigma[..k], &mut norms[..k])?;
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

/// The largest |entry| of `a`, or `None` if an entry is not finite, in one pass over the
/// contiguous columns (nalgebra's element iterators and `f64::max`'s NaN handling made
/// the two checks cost several percent of a decomposition). Non-negative floats order as
/// their bit patterns, and every NaN or infinity is above the largest finite one.
fn max_abs_if_finite<const R: usize, const C: usize>(a: &BoundedMatrix<R, C>) -> Option<f64> {
    const ABS: u64 = !(1 << 63);
    let v = a.view();
    let mut bits = 0;
    for j in 0..a.cols() {
        for &x in v.column(j).as_slice() {
            bits = bits.max(x.to_bits() & ABS);
        }
    }
    (bits < f64::INFINITY.to_bits()).then(|| f64::from_bits(bits))
}

/// Where the accumulated rotations start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Start {
    /// From the identity.
    Identity,
    /// From the last decomposition's accumulated factor (the working matrix is A times it).
    Last,
    /// Not accumulated at all: singular values only.
    ValuesOnly,
}

fn set_identity<const R: usize, const C: usize>(m: &mut BoundedMatrix<R, C>, n: usize) {
    m.resize(n, n);
    let mut v = m.view_mut();
    v.fill(0.0);
    v.fill_diagonal(1.0);
}

/// Orthogonalises the columns of `w` and leaves the sorted norms in `sigma`. With
/// `vectors`, the rotations accumulate in `acc` and `w`'s columns are normalised (and
/// completed); without, both matrices are left empty (also on failure) so that the working
/// matrix or stale factors cannot be mistaken for singular vectors.
fn jacobi<const R1: usize, const C1: usize, const R2: usize, const C2: usize>(
    w: &mut BoundedMatrix<R1, C1>,
    acc: &mut BoundedMatrix<R2, C2>,
    start: Start,
    sigma: &mut [f64],
    norms: &mut [CachedNorm],
) -> Result<usize, LinalgError> {
    if start != Start::ValuesOnly {
        if start == Start::Identity {
            set_identity(acc, w.cols());
        }
        let sweeps = orthogonalize(&mut w.view_mut(), Some(&mut acc.view_mut()), norms)?;
        finish(&mut w.view_mut(), Some(&mut acc.view_mut()), norms, sigma);
        Ok(sweeps)
    } else {
        acc.resize(0, 0);
        let sweeps = orthogonalize::<R1, R2>(&mut w.view_mut(), None, norms);
        if sweeps.is_ok() {
            finish::<R1, R2>(&mut w.view_mut(), None, norms, sigma);
        }
        w.resize(0, 0);
        sweeps
    }
}

/// A squared column norm cached between measurements (`value`), and the largest value
/// it has had since it was last measured (`peak`).
///
/// Measuring α = ‖x‖², β = ‖y‖² for every pair made two of each pair's three dot
/// products; a rotation changes them by exactly ∓tγ, so they are carried along instead.
#[derive(Clone, Copy, Debug, Default)]
struct CachedNorm {
    value: f64,
    peak: f64,
}

/// A cached squared norm is measured again once it falls below this fraction of its
/// peak. Each update `α − tγ` errs by a few ε of the peak, so the cached value stays
/// within ~k·ε/`NORM_DROP` of the truth (relative). Where a column loses most of its norm
/// (down to rounding noise, for lost rank) the update would be pure cancellation and
/// could even go negative; measuring it keeps the angles and the noise-floor skips of the
/// rest of the sweep right. Convergence and accuracy do not hang on it (every sweep
/// starts from measured norms and the last one decides on them), but it is cheap and
/// now and then saves a sweep on ill-conditioned input.
const NORM_DROP: f64 = 1.0 / 16.0;

/// Pairs whose rotations are computed together: enough for the antidiagonals at control
/// sizes (at most ⌊k/2⌋ pairs; longer ones are taken in chunks, which still overlap).
const BATCH: usize = 4;

/// One-sided Jacobi on the columns of `w`, accumulating the rotations in `acc`. Returns
/// the number of sweeps and leaves the exact squared column norms in `norms` and the
/// columns sorted by them (descending).
fn orthogonalize<const R1: usize, const R2: usize>(
    w: &mut ViewMut<'_, R1>,
    mut acc: Option<&mut ViewMut<'_, R2>>,
    norms: &mut [CachedNorm],
) -> Result<usize, LinalgError> {
    let k = w.ncols();
    // A pair counts as orthogonal when its cosine is below this (Demmel–Veselić use m·ε).
    let tol = (w.nrows().max(1) as f64) * f64::EPSILON;
    measure_norms(w, norms);
    // A column below ε‖A‖_F is rounding noise (the lost rank of a projected Jacobian, a
    // locked actuator's leftovers): its cosine with any other column is noise too and can
    // stay above `tol` for ever, so pairs with such a column are not rotated, and `finish`
    // replaces its direction. ε‖A‖_F is below every rank tolerance (max(m,n)·ε·σ_max).
    let negligible = noise_floor(norms).powi(2);
    for sweep in 1..=MAX_SWEEPS {
        sort_columns(w, acc.as_deref_mut(), norms);
        let mut rotated = false;
        for level in 1..(2 * k).saturating_sub(2) {
            let mut batch = [Pair::default(); BATCH];
            let mut queued = 0;
            for (i, j) in antidiagonal(k, level) {
                let (alpha, beta) = (norms[i].value, norms[j].value);
                if alpha.min(beta) <= negligible {
                    continue;
                }
                let (x, y) = column_pair(w, i, j);
                let gamma = dot(x, y);
                // |cos| ≤ tol, squared: α, β > negligible keeps the product normal.
                if gamma == 0.0 || gamma * gamma <= tol * tol * alpha * beta {
                    continue;
                }
                rotated = true;
                batch[queued] = Pair {
                    i,
                    j,
                    alpha,
                    beta,
                    gamma,
                };
                queued += 1;
                if queued == BATCH {
                    rotate_pairs(w, acc.as_deref_mut(), norms, &batch);
                    queued = 0;
                }
            }
            rotate_pairs(w, acc.as_deref_mut(), norms, &batch[..queued]);
        }
        if !rotated {
            return Ok(sweep);
        }
        // The cached norms only steer the rotation angles and the skips within a sweep:
        // measuring them afresh for each keeps their rounding from accumulating, and the
        // final sweep (the one that rotates nothing, so never updates them) decides
        // convergence on exact norms, as if they were measured for every pair.
        measure_norms(w, norms);
    }
    Err(LinalgError::NoConvergence { sweeps: MAX_SWEEPS })
}

/// The pairs (i, j), i < j < k, with i + j = `level` (1 ≤ level ≤ 2k − 3).
///
/// Taking the levels in turn is the row-cyclic order (0,1), (0,2), …, (1,2), … rearranged:
/// every pair sharing a column with (i, j) is on an earlier antidiagonal exactly when it
/// comes earlier in row-cyclic order, and the pairs of one antidiagonal are disjoint
/// (i < level/2 < j), so the result is bit for bit the row-cyclic one while the rotations
/// of a level can overlap.
#[inline(always)]
fn antidiagonal(k: usize, level: usize) -> impl Iterator<Item = (usize, usize)> {
    (level.saturating_sub(k - 1)..=(level - 1) / 2).map(move |i| (i, level - i))
}

/// A pair of columns `i < j` due for a rotation: their squared norms and inner product.
#[derive(Clone, Copy, Debug, Default)]
struct Pair {
    i: usize,
    j: usize,
    alpha: f64,
    beta: f64,
    gamma: f64,
}

/// Rotates disjoint pairs. All the angles are computed before any column is touched so
/// that their latency chains run side by side instead of one after another.
fn rotate_pairs<const R1: usize, const R2: usize>(
    w: &mut ViewMut<'_, R1>,
    mut acc: Option<&mut ViewMut<'_, R2>>,
    norms: &mut [CachedNorm],
    pairs: &[Pair],
) {
    let mut rotations = [(0.0, 0.0, 0.0); BATCH];
    for (r, p) in rotations.iter_mut().zip(pairs) {
        *r = rotation(p.alpha, p.beta, p.gamma);
    }
    for (&(c, s, tg), p) in rotations.iter().zip(pairs) {
        let (x, y) = column_pair(w, p.i, p.j);
        rotate(x, y, c, s);
        if let Some(acc) = acc.as_deref_mut() {
            let (x, y) = column_pair(acc, p.i, p.j);
            rotate(x, y, c, s);
        }
        // The rotation zeroes γ and keeps α + β: ‖x′‖² = α − tγ, ‖y′‖² = β + tγ.
        for (l, updated) in [(p.i, p.alpha - tg), (p.j, p.beta + tg)] {
            let n = &mut norms[l];
            if updated < NORM_DROP * n.peak {
                let col = w.column(l);
                let col = col.as_slice();
                n.value = dot(col, col);
                n.peak = n.value;
            } else {
                n.value = updated;
                n.peak = n.peak.max(updated);
            }
        }
    }
}

/// The rotation `(c, s)` that zeroes the inner product γ ≠ 0 of two columns with squared
/// norms α, β, and the norm it moves between them, tγ.
///
/// t = tan θ is the smaller root of t² + 2ζt − 1 = 0, ζ = (β − α)/(2γ); |t| ≤ 1 keeps the
/// angle ≤ π/4, which convergence needs. The textbook t = sgn ζ/(|ζ| + √(1 + ζ²)) (with
/// `hypot`, slow, or a guard against ζ² overflowing), c = 1/√(1 + t²) chains three
/// divisions and two roots, and that latency was most of a sweep; multiplied through by
/// 2|γ| (d = β − α, h = 2γ·sgn d, r = √(d² + h²), u = |d| + r) it is t = h/u, c = u/q,
/// s = h/q with q = √(u² + h²): two roots, then independent divisions. At the scale
/// `decompose` brings the entries to (the largest in [1, 2)) nothing can overflow, nor
/// underflow harmfully: h² = 4γ² > 4·tol²·αβ with α, β above the noise floor ε²‖A‖²_F,
/// far above the smallest normal; d² may vanish, harmlessly. All the terms are sums of
/// non-negative ones, so nothing cancels.
fn rotation(alpha: f64, beta: f64, gamma: f64) -> (f64, f64, f64) {
    let d = beta - alpha;
    let h = 2.0 * gamma * d.signum();
    let r = (d * d + h * h).sqrt();
    let u = d.abs() + r;
    let q = (u * u + h * h).sqrt();
    (u / q, h / q, h * gamma / u)
}

/// Sorts the columns of `w` (and `acc` alike) by decreasing cached norm.
fn sort_columns<const R1: usize, const R2: usize>(
    w: &mut ViewMut<'_, R1>,
    mut acc: Option<&mut ViewMut<'_, R2>>,
    norms: &mut [CachedNorm],
) {
    let k = norms.len();
    for i in 0..k {
        let best = (i..k).fold(i, |b, j| {
            if norms[j].value > norms[b].value {
                j
            } else {
                b
            }
        });
        if best != i {
            norms.swap(i, best);
            w.swap_columns(i, best);
            if let Some(acc) = acc.as_deref_mut() {
                acc.swap_columns(i, best);
            }
        }
    }
}

/// Columns `i` and `j ≠ i` of `m` as slices (a column is contiguous in column-major
/// storage).
fn column_pair<'a, const R: usize>(
    m: &'a mut ViewMut<'_, R>,
    i: usize,
    j: usize,
) -> (&'a mut [f64], &'a mut [f64]) {
    let (x, y) = m.columns_range_pair_mut(i, j);
    (x.data.into_slice_mut(), y.data.into_slice_mut())
}

fn measure_norms<const R: usize>(w: &ViewMut<'_, R>, norms: &mut [CachedNorm]) {
    for (j, n) in norms.iter_mut().enumerate() {
        let col = w.column(j);
        let col = col.as_slice();
        n.value = dot(col, col);
        n.peak = n.value;
    }
}

/// Dot product with four partial sums: a single running sum is one long chain of
/// dependent additions, on the critical path of every pair.
#[inline(always)]
fn dot(x: &[f64], y: &[f64]) -> f64 {
    let (xs, ys) = (x.chunks_exact(4), y.chunks_exact(4));
    let tail: f64 = xs
        .remainder()
        .iter()
        .zip(ys.remainder())
        .map(|(a, b)| a * b)
        .sum();
    let mut acc = [0.0; 4];
    for (a, b) in xs.zip(ys) {
        for l in 0..4 {
            acc[l] += a[l] * b[l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[inline(always)]
fn rotate(x: &mut [f64], y: &mut [f64], c: f64, s: f64) {
    for (x, y) in x.iter_mut().zip(y.iter_mut()) {
        let (a, b) = (*x, *y);
        *x = c * a - s * b;
        *y = s * a + c * b;
    }
}

/// Column norm below which a column is rounding noise: ε‖w‖_F, from the exact squared
/// column norms of `w`.
fn noise_floor(norms: &[CachedNorm]) -> f64 {
    f64::EPSILON * norms.iter().map(|n| n.value).sum::<f64>().sqrt()
}

/// Stores the column norms of `w` (already sorted, descending, by `orthogonalize`) in
/// `sigma` and, when there is an `acc` (the vectors are wanted), normalises the columns of
/// `w`, completing the undefined ones. `norms` holds the exact squared column norms.
fn finish<const R1: usize, const R2: usize>(
    w: &mut ViewMut<'_, R1>,
    acc: Option<&mut ViewMut<'_, R2>>,
    norms: &[CachedNorm],
    sigma: &mut [f64],
) {
    let k = sigma.len();
    for (s, n) in sigma.iter_mut().zip(norms) {
        *s = n.value.sqrt();
    }
    debug_assert!(sigma.windows(2).all(|p| p[0] >= p[1]), "unsorted {sigma:?}");
    if acc.is_none() {
        return;
    }
    // Below this the column is rounding noise whose direction is not orthogonal to the
    // others (`orthogonalize` leaves it alone) or exactly zero: σ is kept, the direction
    // completed, and the error is ≤ σ < ε‖A‖_F.
    let floor = noise_floor(norms);
    let defined = sigma.iter().take_while(|&&s| s > floor && s > 0.0).count();
    for (j, &s) in sigma[..defined].iter().enumerate() {
        w.column_mut(j).scale_mut(1.0 / s);
    }
    for j in defined..k {
        complete_column(w, j);
    }
}

/// Replaces column `j` by a unit vector orthogonal to columns `0..j`, which are
/// orthonormal. The unit basis vector with the largest residual is the best-conditioned
/// start: its residual norm² is `1 − Σ_l w[i,l]²`, at least (len − j)/len > 0.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn antidiagonals_are_the_row_cyclic_order_rearranged() {
        for k in 1..=48 {
            let mut level_of = vec![vec![0; k]; k];
            for level in 1..(2 * k).saturating_sub(2) {
                let mut seen = vec![false; k];
                for (i, j) in antidiagonal(k, level) {
                    assert!(i < j && j < k, "k {k}: ({i}, {j})");
                    assert!(!seen[i] && !seen[j], "k {k}: level {level} not disjoint");
                    seen[i] = true;
                    seen[j] = true;
                    assert_eq!(level_of[i][j], 0, "k {k}: ({i}, {j}) twice");
                    level_of[i][j] = level;
                }
            }
            let cyclic: Vec<(usize, usize)> = (0..k)
                .flat_map(|i| (i + 1..k).map(move |j| (i, j)))
                .collect();
            for (a, &(i, j)) in cyclic.iter().enumerate() {
                assert!(level_of[i][j] > 0, "k {k}: ({i}, {j}) missing");
                for &(p, q) in &cyclic[a + 1..] {
                    if p == i || p == j || q == i || q == j {
                        assert!(
                            level_of[i][j] < level_of[p][q],
                            "k {k}: ({i},{j}) ({p},{q})"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn rotation_zeroes_the_inner_product_and_moves_t_gamma() {
        let cases: [([f64; 3], [f64; 3]); 6] = [
            ([1.0, 0.5, -0.25], [0.3, -1.2, 0.7]),
            // Equal norms (d = 0): a quarter turn either way.
            ([1.0, 1.0, 0.0], [1.0, -1.0, 1e-3]),
            ([1.0, 0.0, 0.0], [1.0, 1.0, 0.0]),
            // Nearly orthogonal and very unequal: a tiny angle, |ζ| ~ 1e20.
            ([1.0, 0.0, 0.0], [1e-20, 1e-10, 0.0]),
            ([1e-12, 1e-12, 0.0], [1.0, -2.0, 3.0]),
            ([-3.0, 2.0, 1.0], [-3.0, 2.0, 1.000001]),
        ];
        for (x, y) in cases {
            let d = |a: &[f64; 3], b: &[f64; 3]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
            let (alpha, beta, gamma) = (d(&x, &x), d(&y, &y), d(&x, &y));
            let (c, s, tg) = rotation(alpha, beta, gamma);
            assert!(((c * c + s * s) - 1.0).abs() < 4.0 * f64::EPSILON);
            assert!(
                c >= std::f64::consts::FRAC_1_SQRT_2 * (1.0 - 1e-15),
                "angle above π/4"
            );
            let (mut xr, mut yr) = (x, y);
            rotate(&mut xr, &mut yr, c, s);
            let scale = (alpha * beta).sqrt();
            assert!(
                d(&xr, &yr).abs() < 8.0 * f64::EPSILON * scale,
                "{x:?} {y:?}"
            );
            let e = 8.0 * f64::EPSILON * (alpha + beta);
            assert!((d(&xr, &xr) - (alpha - tg)).abs() < e, "{x:?} {y:?}");
            assert!((d(&yr, &yr) - (beta + tg)).abs() < e, "{x:?} {y:?}");
        }
    }

    #[test]
    fn max_abs_if_finite_sees_every_non_finite_entry() {
        let a = BoundedMatrix::<4, 4>::from_fn(3, 2, |i, j| {
            [-2.5, 1.0, -0.0, 5e-324, 2.0, -1.0][i + 3 * j]
        });
        assert_eq!(max_abs_if_finite(&a), Some(2.5));
        assert_eq!(
            max_abs_if_finite(&BoundedMatrix::<4, 4>::zeros(2, 3)),
            Some(0.0)
        );
        assert_eq!(
            max_abs_if_finite(&BoundedMatrix::<4, 4>::zeros(0, 0)),
            Some(0.0)
        );
        for bad in [f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut b = a;
            b[(2, 1)] = bad;
            assert_eq!(max_abs_if_finite(&b), None, "{bad}");
        }
    }
}
