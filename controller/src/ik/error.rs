//! Errors of the inverse kinematics solvers. `Copy`, static text only: building one in
//! the control step never allocates.

use crate::linalg::LinalgError;

/// Why an inverse kinematics computation refused its input.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum IkError {
    /// A linear algebra step failed (non-finite matrix, bad tolerance, no convergence…).
    #[error(transparent)]
    Linalg(#[from] LinalgError),
    /// A vector or matrix has the wrong size for the problem.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// Which operand.
        what: &'static str,
        /// The size the problem needs.
        expected: usize,
        /// The size given.
        found: usize,
    },
    /// A vector held NaN or an infinity.
    #[error("non-finite entry in {what}")]
    NonFinite {
        /// Which operand.
        what: &'static str,
    },
    /// A configuration parameter is out of its domain.
    #[error("invalid parameter {what}")]
    InvalidParameter {
        /// Which parameter.
        what: &'static str,
    },
}

/// Fails unless `found == expected`.
pub(crate) fn expect_dim(what: &'static str, expected: usize, found: usize) -> Result<(), IkError> {
    if expected == found {
        Ok(())
    } else {
        Err(IkError::DimensionMismatch {
            what,
            expected,
            found,
        })
    }
}

/// Fails when a matrix or vector holds a non-finite entry.
pub(crate) fn expect_finite<const R: usize, const C: usize>(
    what: &'static str,
    m: &crate::linalg::BoundedMatrix<R, C>,
) -> Result<(), IkError> {
    if m.is_finite() {
        Ok(())
    } else {
        Err(IkError::NonFinite { what })
    }
}
