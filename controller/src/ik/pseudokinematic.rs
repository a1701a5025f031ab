//! The pseudokinematic solution of §IV.B (Eqs. 21–23): track the docking plane with the
//! fixed-base-like Jacobian J_d while the free endplane's attitude rate Φ̇_0 is prescribed
//! and angular momentum is kept at zero by the remaining redundancy.
//!
//! Model: `ẋ_e = J_0 Φ̇_0 + J_d ḋ` (Eq. 21) and `H_0 Φ̇_0 + H_d ḋ = 0` (Eq. 3, system
//! initially at rest). Eq. 22, `ḋ = ḋ_x + P_d ḋ'_r1` with `ḋ_x = J_d⁺(ẋ_e − J_0Φ̇_0)` and
//! `P_d = I − J_d⁺J_d`, meets Eq. 21 for any ḋ'_r1. Putting it into Eq. 3 gives
//! `J_hd ḋ'_r1 = −(H_d ḋ_x + H_0 Φ̇_0)` with `J_hd = H_d P_d`, whose general solution is
//! `ḋ'_r1 = −J_hd⁺(H_d ḋ_x + H_0 Φ̇_0) + (I − J_hd⁺J_hd) ḋ'_r2`, hence
//!
//! `ḋ = ḋ_x − P_d J_hd⁺(H_d ḋ_x + H_0 Φ̇_0) + P_d (I − J_hd⁺J_hd) ḋ'_r2`,
//!
//! which is the printed Eq. 23: its projector placement is right. The `P_d` in front of
//! `J_hd⁺` is redundant (`P_d [H_d P_d]⁺ = [H_d P_d]⁺`), and the last projector equals
//! `P_d − J_hd⁺J_hd`, the projector onto `N(J_d) ∩ N(H_d)`; Eq. 23 is thus the two-level
//! priority solution with J_d first and H_d second. It is computed literally here.
//!
//! Limit of the paper's conclusion ("H_d is of full rank, so singularities rely only on
//! J_d"): momentum is conserved exactly only if J_hd = H_d P_d has full row rank q, i.e.
//! H_d restricted to N(J_d) is onto — this needs `n − rank(J_d) ≥ q` and is not implied by
//! rank(H_d) = q. The solution reports rank(J_hd) so the caller can check it.

use super::error::{expect_dim, expect_finite, IkError};
use super::pinv::{apply_pinv, null_space_projector_from_svd, project_null};
use super::priority::level_threshold;
use crate::linalg::{ops, BoundedMatrix, BoundedVector, Svd, Tolerance};

/// Inputs of Eqs. 21–23 (m task rows, n joints, p attitude rates, q momentum rows).
#[derive(Clone, Copy, Debug)]
pub struct PseudokinematicProblem<'a, const R: usize, const C: usize> {
    /// J_0 (m×p): free-endplane attitude rate to docking rate.
    pub j_0: &'a BoundedMatrix<R, C>,
    /// J_d (m×n): joint rate to docking rate, the pseudokinematic Jacobian.
    pub j_d: &'a BoundedMatrix<R, C>,
    /// H_0 (q×p): attitude-rate contribution to angular momentum.
    pub h_0: &'a BoundedMatrix<R, C>,
    /// H_d (q×n): joint-rate contribution to angular momentum.
    pub h_d: &'a BoundedMatrix<R, C>,
    /// Prescribed free-endplane attitude rate Φ̇_0 (p).
    pub phi0_dot: &'a BoundedVector<C>,
    /// Desired docking-plane rate ẋ_e (m).
    pub xe_dot: &'a BoundedVector<R>,
    /// Optional secondary motion ḋ'_r2 (n), projected onto N(J_d) ∩ N(H_d).
    pub d_r2: Option<&'a BoundedVector<C>>,
}

/// Result of Eq. 23.
#[derive(Clone, Debug)]
pub struct PseudokinematicSolution<const C: usize> {
    /// ḋ.
    pub rates: BoundedVector<C>,
    /// ḋ_x = J_d⁺(ẋ_e − J_0Φ̇_0), the minimum-norm tracking part.
    pub tracking: BoundedVector<C>,
    /// rank(J_d): below m the docking rate is not met exactly (pseudokinematic singular).
    pub rank_j_d: usize,
    /// rank(J_hd): below q the momentum constraint is not met exactly.
    pub rank_j_hd: usize,
}

/// Eq. 23. `tol` truncates J_d relative to itself and J_hd relative to ‖H_d‖_F (J_hd is
/// a projected matrix, see `priority`).
pub fn solve_pseudokinematic<const R: usize, const C: usize>(
    pb: &PseudokinematicProblem<'_, R, C>,
    tol: Tolerance,
) -> Result<PseudokinematicSolution<C>, IkError> {
    let (m, n) = (pb.j_d.rows(), pb.j_d.cols());
    let (q, p) = (pb.h_0.rows(), pb.h_0.cols());
    expect_dim("J_0 rows", m, pb.j_0.rows())?;
    expect_dim("J_0 cols", p, pb.j_0.cols())?;
    expect_dim("H_d rows", q, pb.h_d.rows())?;
    expect_dim("H_d cols", n, pb.h_d.cols())?;
    expect_dim("phi0_dot rows", p, pb.phi0_dot.len())?;
    expect_dim("xe_dot rows", m, pb.xe_dot.len())?;
    expect_finite("phi0_dot", pb.phi0_dot)?;
    expect_finite("xe_dot", pb.xe_dot)?;
    expect_finite("J_0", pb.j_0)?;
    expect_finite("H_0", pb.h_0)?;
    expect_finite("H_d", pb.h_d)?;
    if let Some(d) = pb.d_r2 {
        expect_dim("d_r2 rows", n, d.len())?;
    }

    // ḋ_x = J_d⁺ (ẋ_e − J_0 Φ̇_0)
    let mut rhs = *pb.xe_dot;
    ops::gemv_into(&mut rhs, -1.0, pb.j_0, pb.phi0_dot, 1.0)?;
    let svd_d = Svd::new(pb.j_d)?;
    let tracking = apply_pinv(&svd_d, &rhs, tol)?;
    let p_d = null_space_projector_from_svd(&svd_d, tol)?;

    // J_hd = H_d P_d and the momentum residual b = H_d ḋ_x + H_0 Φ̇_0 it must cancel.
    let mut j_hd = BoundedMatrix::<R, C>::zeros(0, 0);
    ops::mul_into(&mut j_hd, pb.h_d, &p_d)?;
    let svd_hd = Svd::new(&j_hd)?;
    let tol_hd = Tolerance::Absolute(level_threshold(pb.h_d, tol)?);
    let mut b = BoundedVector::<R>::zeros(q, 1);
    ops::mul_into(&mut b, pb.h_0, pb.phi0_dot)?;
    ops::gemv_into(&mut b, 1.0, pb.h_d, &tracking, 1.0)?;
    let y = apply_pinv(&svd_hd, &b, tol_hd)?;

    // ḋ = ḋ_x − P_d y + P_d (I − J_hd⁺J_hd) ḋ_r2
    let mut rates = tracking;
    let mut tmp = BoundedVector::<C>::zeros(n, 1);
    ops::mul_into(&mut tmp, &p_d, &y)?;
    rates.axpy(-1.0, &tmp);
    if let Some(d_r2) = pb.d_r2 {
        let z = project_null(&svd_hd, d_r2, tol_hd)?;
        ops::mul_into(&mut tmp, &p_d, &z)?;
        rates.axpy(1.0, &tmp);
    }
    Ok(PseudokinematicSolution {
        rates,
        tracking,
        rank_j_d: svd_d.rank(tol)?,
        rank_j_hd: svd_hd.rank(tol_hd)?,
    })
}
