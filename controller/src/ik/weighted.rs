//! The weighted generalised inverse of Eq. 11 and the solution of Eq. 12.
//!
//! The docking rate ẋ_e mixes linear and angular units, so the paper (after Doty et al.)
//! measures task errors in the inner product `ẋᵀ M_x ẋ` (Eq. 10; the printed double sum
//! has `ẋ_ei ẋ_ei` where `ẋ_ei ẋ_ej` is meant). Eq. 11 needs a full-rank decomposition
//! `J = F C`; we take it from the SVD, `F = U_r Σ_r` (m×r), `C = V_rᵀ` (r×n), r = rank,
//! which exists also for rank-deficient J. Then `CCᵀ = I_r` and
//! `J# = Cᵀ(CCᵀ)⁻¹(FᵀM_xF)⁻¹FᵀM_x = V_r Σ_r⁻¹ (U_rᵀM_xU_r)⁻¹ U_rᵀ M_x`; the right-hand
//! form is what is computed (Cholesky of the r×r `U_rᵀM_xU_r`, whose condition is at most
//! that of M_x, instead of `FᵀM_xF`, which would also square that of Σ_r). Any other
//! full-rank decomposition `F G, G⁻¹C` gives the same J#, so the choice is immaterial.
//!
//! J# is the M_x-least-squares, minimum-Euclidean-norm inverse: `J J# J = J`,
//! `J# J J# = J#`, `(M_x J J#)ᵀ = M_x J J#`, `(J# J)ᵀ = J# J`.
//!
//! §III.B.1 claims (i) `J# = J⁺` for full row-rank J and any positive definite M_x, and
//! (ii) `J# ẋ = J⁺ ẋ` for ẋ in range(J) even when J is rank-deficient. Both hold: for
//! r = m, F is invertible and `(FᵀM_xF)⁻¹FᵀM_x = F⁻¹`, so `J# = V Σ⁻¹ Uᵀ = J⁺`; for
//! `ẋ = J ḋ₁`, `J# J ḋ₁ = C⁺C ḋ₁ = V_rV_rᵀ ḋ₁ = J⁺J ḋ₁`. The boundary of the claim: for
//! rank-deficient J and ẋ outside range(J) (an infeasible docking rate, e.g. at a
//! singularity) J#ẋ depends on M_x and differs from J⁺ẋ, so there the unweighted Eq. 9 is
//! not unit-invariant. Also `I − J#J = I − J⁺J` always, so the null-space term of Eq. 12
//! equals that of Eq. 9.

use super::error::{expect_dim, expect_finite, IkError};
use super::pinv::project_null;
use crate::linalg::{BoundedMatrix, BoundedVector, Cholesky, LinalgError, Svd, Tolerance};

/// `U_rᵀ M_x` (r×m) and the Cholesky factor of `U_rᵀ M_x U_r`.
struct WeightedFactor<const R: usize> {
    w: BoundedMatrix<R, R>,
    chol: Cholesky<R>,
    rank: usize,
}

fn factor<const R: usize, const C: usize>(
    svd: &Svd<R, C>,
    m_x: &BoundedMatrix<R, R>,
    tol: Tolerance,
) -> Result<WeightedFactor<R>, IkError> {
    let m = svd.rows();
    expect_dim("M_x rows", m, m_x.rows())?;
    expect_dim("M_x cols", m, m_x.cols())?;
    expect_finite("M_x", m_x)?;
    let sym_tol = 64.0 * f64::EPSILON * m_x.max_abs();
    for i in 0..m {
        for j in 0..i {
            if (m_x[(i, j)] - m_x[(j, i)]).abs() > sym_tol {
                return Err(LinalgError::NotPositiveDefinite {
                    what: "M_x (not symmetric)",
                }
                .into());
            }
        }
    }
    // Positive definiteness of M_x itself, not only on range(J): Eq. 10 must be an inner
    // product on the whole task space.
    Cholesky::new(m_x).map_err(|_| LinalgError::NotPositiveDefinite { what: "M_x" })?;
    let r = svd.rank(tol)?;
    let u = svd.u();
    let w =
        BoundedMatrix::<R, R>::from_fn(r, m, |k, i| (0..m).map(|l| u[(l, k)] * m_x[(l, i)]).sum());
    let mut g = BoundedMatrix::<R, R>::zeros(r, r);
    for a in 0..r {
        for b in 0..=a {
            let s: f64 = (0..m).map(|i| w[(a, i)] * u[(i, b)]).sum();
            g[(a, b)] = s;
            g[(b, a)] = s;
        }
    }
    let chol = Cholesky::new(&g).map_err(|_| LinalgError::NotPositiveDefinite {
        what: "U_r' M_x U_r",
    })?;
    Ok(WeightedFactor { w, chol, rank: r })
}

/// The weighted generalised inverse J# of Eq. 11 (n×m) for a symmetric positive definite
/// task weight `m_x` (m×m).
pub fn weighted_pinv<const R: usize, const C: usize>(
    j: &BoundedMatrix<R, C>,
    m_x: &BoundedMatrix<R, R>,
    tol: Tolerance,
) -> Result<BoundedMatrix<C, R>, IkError> {
    weighted_pinv_from_svd(&Svd::new(j)?, m_x, tol)
}

/// J# from an existing SVD of J.
pub fn weighted_pinv_from_svd<const R: usize, const C: usize>(
    svd: &Svd<R, C>,
    m_x: &BoundedMatrix<R, R>,
    tol: Tolerance,
) -> Result<BoundedMatrix<C, R>, IkError> {
    let f = factor(svd, m_x, tol)?;
    // X = (U_rᵀM_xU_r)⁻¹ U_rᵀ M_x, then J# = V_r Σ_r⁻¹ X.
    let mut x = f.w;
    f.chol.solve_in_place(&mut x)?;
    let mut out = BoundedMatrix::<C, R>::zeros(svd.cols(), svd.rows());
    let v = svd.v().view();
    let mut ov = out.view_mut();
    for (k, &s) in svd.singular_values()[..f.rank].iter().enumerate() {
        for i in 0..svd.rows() {
            ov.column_mut(i).axpy(x[(k, i)] / s, &v.column(k), 1.0);
        }
    }
    Ok(out)
}

/// Eq. 12: `ḋ = J# ẋ + (I − J#J) ḋ_r`, computed on vectors without forming J#.
pub fn solve_eq12<const R: usize, const C: usize>(
    j: &BoundedMatrix<R, C>,
    m_x: &BoundedMatrix<R, R>,
    x_dot: &BoundedVector<R>,
    d_r: Option<&BoundedVector<C>>,
    tol: Tolerance,
) -> Result<BoundedVector<C>, IkError> {
    let svd = Svd::new(j)?;
    expect_dim("x_dot rows", svd.rows(), x_dot.len())?;
    expect_finite("x_dot", x_dot)?;
    let f = factor(&svd, m_x, tol)?;
    // z = (U_rᵀM_xU_r)⁻¹ U_rᵀ M_x ẋ, then ḋ = V_r Σ_r⁻¹ z.
    let mut z = BoundedVector::<R>::from_fn(f.rank, 1, |k, _| {
        (0..svd.rows()).map(|i| f.w[(k, i)] * x_dot[(i, 0)]).sum()
    });
    f.chol.solve_in_place(&mut z)?;
    let mut d = BoundedVector::<C>::zeros(svd.cols(), 1);
    let v = svd.v().view();
    for (k, &s) in svd.singular_values()[..f.rank].iter().enumerate() {
        d.view_mut()
            .column_mut(0)
            .axpy(z[(k, 0)] / s, &v.column(k), 1.0);
    }
    if let Some(d_r) = d_r {
        // I − J#J = I − V_rV_rᵀ (module doc).
        d.axpy(1.0, &project_null(&svd, d_r, tol)?);
    }
    Ok(d)
}
