//! The free-floating VGT control library: the model, the inverse kinematics and the control
//! law of "Motion Control of Free-Floating Variable Geometry Truss, Part 2: Inverse
//! Kinematics", and the checks that guard them.
//!
//! Pure: no I/O, no IPC, no command line, no logging backend (only `tracing`'s macros); the
//! processes (`simulator`, `supervisor`, `actuator_proxy`, `rig_emulator`) and the operator's
//! `vgt` command are thin loops around it. The control step works on fixed-capacity nalgebra
//! storage ([`capacity`]) and does not allocate (tested with a counting allocator).
//!
//! Read in this order: [`rig`] and [`scenario`] (the files), [`model`] (the structure, its
//! momentum and Jacobians), [`linalg`] and [`ik`] (the solvers), [`control`] (the control law
//! of a step), [`supervision`] (the supervisor's checks), [`record`] and [`audit`] (the run
//! log and its momentum audit), [`offline`] (controller and plant in one loop). [`analysis`]
//! holds the offline studies that allocate by design (singularity search, reach map).

pub mod analysis;
pub mod audit;
pub mod capacity;
pub mod control;
pub mod ik;
pub mod keys;
pub mod linalg;
pub mod model;
pub mod offline;
pub mod record;
pub mod rig;
pub mod scenario;
pub mod supervision;

pub use capacity::{MAX_BAYS, MAX_JOINTS, MAX_NODES, MAX_PLANES};
