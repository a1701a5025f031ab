//! The Moore–Penrose inverse and what is built on it: the null-space projector
//! `I − J⁺J`, the Liégeois solution of Eq. 9, and a damped least-squares inverse.
//!
//! Everything is taken from the SVD `J = U Σ Vᵀ`: `J⁺ = V_r Σ_r⁻¹ U_rᵀ` over the r
//! singular values above a truncation tolerance and `J⁺J = V_r V_rᵀ`. The paper's Eq. 9d,
//! `J⁺ = Jᵀ(JJᵀ)⁻¹`, holds only for full row rank and squares the condition number, so it
//! is never formed. Vector solutions apply the factors directly (O((m+n)r)) instead of
//! building the n×m inverse.

use super::error::{expect_dim, expect_finite, IkError};
use crate::linalg::{BoundedMatrix, BoundedVector, Svd, Tolerance};

/// `Σ_{k<r} f(σ_k) (u_kᵀ x) v_k`: a spectral filter applied to a vector.
pub(crate) fn apply_filter<const R: usize, const C: usize>(
    svd: &Svd<R, C>,
    x: &BoundedVector<R>,
    r: usize,
    f: impl Fn(f64) -> f64,
) -> BoundedVector<C> {
    let mut out = BoundedVector::<C>::zeros(svd.cols(), 1);
    let (u, v) = (svd.u().view(), svd.v().view());
    let xv = x.view();
    let mut ov = out.view_mut();
    for (k, &s) in svd.singular_values()[..r].iter().enumerate() {
        let coef = f(s) * u.column(k).dot(&xv.column(0));
        ov.column_mut(0).axpy(coef, &v.column(k), 1.0);
    }
    out
}

/// `Σ_{k<r} f(σ_k) v_k u_kᵀ`: a spectral filter as an n×m matrix.
fn filter_matrix<const R: usize, const C: usize>(
    svd: &Svd<R, C>,
    r: usize,
    f: impl Fn(f64) -> f64,
) -> BoundedMatrix<C, R> {
    let mut out = BoundedMatrix::<C, R>::zeros(svd.cols(), svd.rows());
    let (u, v) = (svd.u().view(), svd.v().view());
    let mut ov = out.view_mut();
    for (k, &s) in svd.singular_values()[..r].iter().enumerate() {
        let g = f(s);
        for i in 0..svd.rows() {
            ov.column_mut(i).axpy(g * u[(i, k)], &v.column(k), 1.0);
        }
    }
    out
}

/// The Moore–Penrose inverse `J⁺` (n×m) with singular values at or below `tol` treated as
/// zero.
pub fn pinv<const R: usize, const C: usize>(
    j: &BoundedMatrix<R, C>,
    tol: Tolerance,
) -> Result<BoundedMatrix<C, R>, IkError> {
    pinv_from_svd(&Svd::new(j)?, tol)
}

/// `J⁺` from an existing SVD of J.
pub fn pinv_from_svd<const R: usize, const C: usize>(
    svd: &Svd<R, C>,
    tol: Tolerance,
) -> Result<BoundedMatrix<C, R>, IkError> {
    let r = svd.rank(tol)?;
    Ok(filter_matrix(svd, r, |s| 1.0 / s))
}

/// `J⁺ x` without forming J⁺.
pub fn apply_pinv<const R: usize, const C: usize>(
    svd: &Svd<R, C>,
    x: &BoundedVector<R>,
    tol: Tolerance,
) -> Result<BoundedVector<C>, IkError> {
    expect_dim("pinv rhs rows", svd.rows(), x.len())?;
    expect_finite("pinv rhs", x)?;
    let r = svd.rank(tol)?;
    Ok(apply_filter(svd, x, r, |s| 1.0 / s))
}

/// The null-space projector `I − J⁺J` (n×n), built as `I − V_r V_rᵀ`: symmetric by
/// construction and idempotent to rounding.
pub fn null_space_projector<const R: usize, const C: usize>(
    j: &BoundedMatrix<R, C>,
    tol: Tolerance,
) -> Result<BoundedMatrix<C, C>, IkError> {
    null_space_projector_from_svd(&Svd::new(j)?, tol)
}

/// `I − J⁺J` from an existing SVD of J.
pub fn null_space_projector_from_svd<const R: usize, const C: usize>(
    svd: &Svd<R, C>,
    tol: Tolerance,
) -> Result<BoundedMatrix<C, C>, IkError> {
    let r = svd.rank(tol)?;
    let n = svd.cols();
    let mut p = BoundedMatrix::<C, C>::identity(n);
    subtract_row_space(&mut p, svd, r);
    Ok(p)
}

/// `p ← p − V_r V_rᵀ`, computed on the lower triangle and mirrored so that a symmetric
/// `p` stays exactly symmetric.
pub(crate) fn subtract_row_space<const R: usize, const C: usize>(
    p: &mut BoundedMatrix<C, C>,
    svd: &Svd<R, C>,
    r: usize,
) {
    let v = svd.v();
    for j in 0..svd.cols() {
        for i in j..svd.cols() {
            let s: f64 = (0..r).map(|k| v[(i, k)] * v[(j, k)]).sum();
            p[(i, j)] -= s;
            if i != j {
                p[(j, i)] -= s;
            }
        }
    }
}

/// `(I − J⁺J) y = y − V_r (V_rᵀ y)` without forming the projector.
pub fn project_null<const R: usize, const C: usize>(
    svd: &Svd<R, C>,
    y: &BoundedVector<C>,
    tol: Tolerance,
) -> Result<BoundedVector<C>, IkError> {
    expect_dim("null-space vector rows", svd.cols(), y.len())?;
    expect_finite("null-space vector", y)?;
    let r = svd.rank(tol)?;
    let mut out = *y;
    let v = svd.v().view();
    let mut ov = out.view_mut();
    for k in 0..r {
        let c = v.column(k).dot(&y.view().column(0));
        ov.column_mut(0).axpy(-c, &v.column(k), 1.0);
    }
    Ok(out)
}

/// Eq. 9: `ḋ = J⁺ẋ + (I − J⁺J) ḋ_r`; `ḋ_r = None` gives the minimum-norm solution.
pub fn solve_eq9<const R: usize, const C: usize>(
    j: &BoundedMatrix<R, C>,
    x_dot: &BoundedVector<R>,
    d_r: Option<&BoundedVector<C>>,
    tol: Tolerance,
) -> Result<BoundedVector<C>, IkError> {
    let svd = Svd::new(j)?;
    let mut d = apply_pinv(&svd, x_dot, tol)?;
    if let Some(d_r) = d_r {
        let h = project_null(&svd, d_r, tol)?;
        d.axpy(1.0, &h);
    }
    Ok(d)
}

/// Parameters of the singularity-robust (damped least-squares) inverse.
///
/// Damping follows Maciejewski & Klein / Nakamura: `λ² = (1 − (σ_min/ε)²) λ_max²` when
/// `σ_min < ε`, else 0 (σ_min: the smallest singular value above the truncation
/// tolerance, see [`DampingConfig::lambda_sq`]), so away from singularities the inverse is exactly `J⁺`, and the
/// damping grows smoothly as the smallest singular value enters the band `[0, ε)`.
/// The result `J^λ = Σ σ_k/(σ_k² + λ²) v_k u_kᵀ` then has `‖J^λ‖₂ ≤ max(√2/ε,
/// 1/(√2 λ_max))` for any J (for σ_min ≤ ε/√2 each gain is ≤ 1/(2λ) ≤ 1/(√2 λ_max);
/// otherwise every σ_k in the band exceeds ε/√2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DampingConfig {
    /// Width ε of the singular region, in the units of J's singular values (> 0).
    pub epsilon: f64,
    /// Damping λ_max reached at σ_min = 0 (≥ 0).
    pub lambda_max: f64,
    /// Truncation of singular values treated as exactly zero.
    pub tolerance: Tolerance,
}

impl DampingConfig {
    /// A validated configuration with the default truncation tolerance.
    pub fn new(epsilon: f64, lambda_max: f64) -> Result<Self, IkError> {
        let c = Self {
            epsilon,
            lambda_max,
            tolerance: Tolerance::Default,
        };
        c.validate()?;
        Ok(c)
    }

    pub(crate) fn validate(&self) -> Result<(), IkError> {
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return Err(IkError::InvalidParameter {
                what: "damping epsilon",
            });
        }
        if !(self.lambda_max.is_finite() && self.lambda_max >= 0.0) {
            return Err(IkError::InvalidParameter {
                what: "damping lambda_max",
            });
        }
        Ok(())
    }

    /// λ² for a smallest (retained) singular value `sigma_min`.
    pub fn lambda_sq_for(&self, sigma_min: f64) -> f64 {
        if sigma_min < self.epsilon {
            let q = sigma_min / self.epsilon;
            (1.0 - q * q) * self.lambda_max * self.lambda_max
        } else {
            0.0
        }
    }

    /// λ² for the matrix of this SVD (0 away from singularities). σ_min is the smallest
    /// singular value kept by `tolerance`: exactly-zero directions (structural rank
    /// deficiency) are truncated anyway and must not switch the damping on for good, while
    /// a σ that shrinks towards the threshold is already damped to σ/λ_max² ≈ 0 when it
    /// drops out, so the switch is continuous to rounding.
    pub fn lambda_sq<const R: usize, const C: usize>(
        &self,
        svd: &Svd<R, C>,
    ) -> Result<f64, IkError> {
        self.validate()?;
        let r = svd.rank(self.tolerance)?;
        Ok(match r {
            0 => 0.0,
            _ => self.lambda_sq_for(svd.singular_values()[r - 1]),
        })
    }
}

/// A damped inverse and the λ² it used.
#[derive(Clone, Debug)]
pub struct DampedPinv<const C: usize, const R: usize> {
    /// `J^λ` (n×m).
    pub inverse: BoundedMatrix<C, R>,
    /// λ² (0 means `inverse` is the truncated Moore–Penrose inverse).
    pub lambda_sq: f64,
}

/// The damped least-squares inverse `J^λ = Σ σ_k/(σ_k² + λ²) v_k u_kᵀ`.
pub fn damped_pinv<const R: usize, const C: usize>(
    j: &BoundedMatrix<R, C>,
    cfg: &DampingConfig,
) -> Result<DampedPinv<C, R>, IkError> {
    let svd = Svd::new(j)?;
    let lambda_sq = cfg.lambda_sq(&svd)?;
    let r = svd.rank(cfg.tolerance)?;
    let inverse = filter_matrix(&svd, r, |s| s / (s * s + lambda_sq));
    Ok(DampedPinv { inverse, lambda_sq })
}

/// `J^λ x` without forming J^λ; also returns λ².
pub fn apply_damped_pinv<const R: usize, const C: usize>(
    svd: &Svd<R, C>,
    x: &BoundedVector<R>,
    cfg: &DampingConfig,
) -> Result<(BoundedVector<C>, f64), IkError> {
    expect_dim("damped pinv rhs rows", svd.rows(), x.len())?;
    expect_finite("damped pinv rhs", x)?;
    let lambda_sq = cfg.lambda_sq(svd)?;
    let r = svd.rank(cfg.tolerance)?;
    Ok((
        apply_filter(svd, x, r, |s| s / (s * s + lambda_sq)),
        lambda_sq,
    ))
}
