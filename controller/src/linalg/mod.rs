//! Bounded dense linear algebra: matrices whose size is chosen at run time inside a
//! compile-time capacity, so the control step never touches the heap.

mod bounded;
mod cholesky;
mod error;
pub mod ops;
mod svd;

pub use bounded::{BoundedMatrix, BoundedVector, View, ViewMut};
pub use cholesky::Cholesky;
pub use error::LinalgError;
pub use svd::{Svd, Tolerance};

use crate::MAX_JOINTS;

pub use crate::capacity::MAX_TASK_ROWS;

/// A task Jacobian: up to `MAX_TASK_ROWS` rows over up to `MAX_JOINTS` joint rates.
pub type TaskMatrix = BoundedMatrix<MAX_TASK_ROWS, MAX_JOINTS>;
/// A square matrix on joint space (null-space projectors).
pub type JointMatrix = BoundedMatrix<MAX_JOINTS, MAX_JOINTS>;
/// A task-space vector.
pub type TaskVector = BoundedVector<MAX_TASK_ROWS>;
/// A joint-space vector.
pub type JointVector = BoundedVector<MAX_JOINTS>;
