//! Errors of the bounded linear algebra. Every variant is `Copy` and carries only static
//! text and sizes, so building one never allocates (the control step may hit them).

/// Why a bounded linear algebra routine refused or failed.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum LinalgError {
    /// An input held NaN or an infinity.
    #[error("non-finite entry in {what}")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// Operand sizes do not fit together.
    #[error("dimension mismatch in {what}: expected {expected:?}, found {found:?}")]
    DimensionMismatch {
        /// Which operation.
        what: &'static str,
        /// The (rows, cols) the operation needs.
        expected: (usize, usize),
        /// The (rows, cols) it got.
        found: (usize, usize),
    },
    /// The result would not fit the output's fixed capacity.
    #[error("{what}: result {needed:?} exceeds output capacity {capacity:?}")]
    CapacityExceeded {
        /// Which operation.
        what: &'static str,
        /// The (rows, cols) of the result.
        needed: (usize, usize),
        /// The (rows, cols) capacity of the output.
        capacity: (usize, usize),
    },
    /// A tolerance or parameter was negative or not finite.
    #[error("invalid parameter {what}")]
    InvalidParameter {
        /// Which parameter.
        what: &'static str,
    },
    /// A matrix that must be symmetric positive definite is not.
    #[error("{what} is not symmetric positive definite")]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
    },
    /// The Jacobi sweeps did not reach orthogonality (not seen on finite input; kept so a
    /// pathological case reports instead of looping).
    #[error("Jacobi SVD did not converge in {sweeps} sweeps")]
    NoConvergence {
        /// Sweeps performed.
        sweeps: usize,
    },
}
