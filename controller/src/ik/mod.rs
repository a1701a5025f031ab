//! Inverse kinematics solvers (Moore-Penrose, weighted, task priority, pseudokinematic),
//! limit handling and singularity classification. All allocation-free: matrices are
//! `BoundedMatrix`, task lists are slices or `heapless` vectors.

mod error;
pub mod limits;
pub mod pinv;
pub mod priority;
pub mod pseudokinematic;
pub mod singularity;
pub mod weighted;

pub use error::IkError;
