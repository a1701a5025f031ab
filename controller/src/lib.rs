//! The free-floating VGT control library.
//!
//! Pure, allocation-free functions on fixed-capacity nalgebra types: the structural model
//! (`model`), the bounded linear algebra it rests on (`linalg`), the inverse kinematics
//! solvers (`ik`) and the rig description (`rig`). Nothing here does I/O; the processes
//! are thin loops around it.

pub mod audit;
pub mod control;
pub mod ik;
pub mod keys;
pub mod linalg;
pub mod model;
pub mod offline;
pub mod record;
pub mod rig;
pub mod scenario;
pub mod singularity_search;
pub mod supervision;

/// Largest number of bays a chain may have (chosen at run time, 1..=MAX_BAYS).
pub const MAX_BAYS: usize = 16;
/// Largest number of joint (governing-vector or actuator) coordinates: 3 per bay.
pub const MAX_JOINTS: usize = 3 * MAX_BAYS;
/// Largest number of planes in chain order, p = 0..=2N.
pub const MAX_PLANES: usize = 2 * MAX_BAYS + 1;
/// Largest number of nodes (hinges): 3 per plane.
pub const MAX_NODES: usize = 3 * MAX_PLANES;
