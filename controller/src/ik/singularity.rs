//! Classification of a configuration as kinematically (pseudokinematically) singular,
//! dynamically singular or regular (§IV).
//!
//! J_gen is the generalised Jacobian of Eq. 8 (free endplane eliminated through momentum
//! conservation, it depends on masses and inertias); J_d is the Jacobian of Eq. 21a with
//! the free endplane's attitude as a separate input, which depends only on geometry and
//! mass distribution. A drop in rank of J_d is a (pseudo)kinematic singularity; a drop
//! in rank of J_gen alone is a dynamic singularity, which actively controlling Φ_0
//! (`pseudokinematic`) avoids. Rank is decided with a relative tolerance,
//! σ_i > tol·σ_max, against the full rank min(m, n).

use super::error::IkError;
use crate::linalg::{BoundedMatrix, Svd, Tolerance};

/// What kind of configuration it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SingularityClass {
    /// Both Jacobians have full rank.
    Regular,
    /// J_d loses rank (whatever J_gen does).
    KinematicallySingular,
    /// J_gen loses rank while J_d keeps it.
    DynamicallySingular,
}

/// The singular values that decide one Jacobian's rank.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RankSummary {
    /// Largest singular value.
    pub sigma_max: f64,
    /// Smallest of the min(m, n) singular values.
    pub sigma_min: f64,
    /// σ_min / σ_max (0 for a zero matrix): compare with the tolerance.
    pub inverse_condition: f64,
    /// Numerical rank at the tolerance.
    pub rank: usize,
    /// min(m, n), the rank it should have.
    pub full_rank: usize,
}

impl RankSummary {
    fn of<const R: usize, const C: usize>(
        j: &BoundedMatrix<R, C>,
        tol: f64,
    ) -> Result<Self, IkError> {
        let svd = Svd::new(j)?;
        let (s_max, s_min) = (svd.sigma_max(), svd.sigma_min());
        Ok(Self {
            sigma_max: s_max,
            sigma_min: s_min,
            inverse_condition: if s_max > 0.0 { s_min / s_max } else { 0.0 },
            rank: svd.rank(Tolerance::Relative(tol))?,
            full_rank: j.rows().min(j.cols()),
        })
    }

    /// True when the rank is below min(m, n).
    pub fn is_deficient(&self) -> bool {
        self.rank < self.full_rank
    }
}

/// The classification and the evidence for it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SingularityReport {
    /// The class.
    pub class: SingularityClass,
    /// Singular values of J_gen.
    pub generalized: RankSummary,
    /// Singular values of J_d.
    pub pseudokinematic: RankSummary,
    /// The relative tolerance used.
    pub relative_tolerance: f64,
}

/// Classifies a configuration from J_gen and J_d with a relative rank tolerance in [0, 1).
pub fn classify_singularity<const R: usize, const C: usize>(
    j_gen: &BoundedMatrix<R, C>,
    j_d: &BoundedMatrix<R, C>,
    relative_tolerance: f64,
) -> Result<SingularityReport, IkError> {
    if !(relative_tolerance.is_finite() && (0.0..1.0).contains(&relative_tolerance)) {
        return Err(IkError::InvalidParameter {
            what: "relative_tolerance",
        });
    }
    let generalized = RankSummary::of(j_gen, relative_tolerance)?;
    let pseudokinematic = RankSummary::of(j_d, relative_tolerance)?;
    let class = if pseudokinematic.is_deficient() {
        SingularityClass::KinematicallySingular
    } else if generalized.is_deficient() {
        SingularityClass::DynamicallySingular
    } else {
        SingularityClass::Regular
    };
    Ok(SingularityReport {
        class,
        generalized,
        pseudokinematic,
        relative_tolerance,
    })
}
