//! The free-floating VGT control library: the model, the inverse kinematics and the control
//! law of "Motion Control of Free-Floating Variable Geometry Truss, Part 2: Inverse
//! Kinematics", and the checks that guard them.
//!
//! # Example
//!
//! The paper's rig at mid stroke and the generalized Jacobian of its docking task
//! (Eqs. 4-8c): five task rates (the docking plane's centroid velocity and the rates of the
//! two angles (φ, θ) of its outward normal, Eq. 24) over twelve actuator rates.
//!
//! ```
//! use controller::linalg::TaskMatrix;
//! use controller::model::jacobian::FreeFloating;
//! use controller::model::port::Reference;
//! use controller::rig::Rig;
//! use controller::scenario::Scenario;
//!
//! // The paper's 4-bay rig (config/rig.toml, embedded), straight with every actuator at
//! // mid stroke (0.510 m), the free endplane at the inertial origin.
//! let rig = Rig::paper_default();
//! let model = rig.model();
//! let chain = model.straight(rig.mid_stroke_m())?;
//!
//! // Mass properties and the free endplane's reaction for this configuration: what keeps
//! // the linear and angular momentum at zero (Eqs. 3-4).
//! let free = FreeFloating::new(&model.mass, &chain)?;
//!
//! // The docking task of the docking plane (passive plane N) toward the shipped docking
//! // scenario's port, in governing-vector rates, then converted to actuator rates l̇.
//! let port = Scenario::load("docking", &rig)?
//!     .docking_port
//!     .expect("the docking scenario has a port")
//!     .port();
//! let mut j = TaskMatrix::zeros(5, rig.actuator_count());
//! port.task_jacobian(&chain, &free, rig.bays, Reference::FreeFloating, &mut j, 0);
//! free.columns_to_actuator_rates(&mut j);
//!
//! assert_eq!((j.rows(), j.cols()), (5, 12));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! `controller/examples/` goes further: `generalized_jacobian` (this Jacobian's singular
//! values against the fixed-base one's), `ik_step` (one inverse-kinematics step) and
//! `offline_docking` (a whole docking run through [`offline`]).
//!
//! # The library
//!
//! Pure: no I/O, no IPC, no command line, no logging backend (only `tracing`'s macros); the
//! processes (`simulator`, `supervisor`, `actuator_proxy`, `rig_emulator`) and the operator's
//! `vgt` command are thin loops around it. The control step works on fixed-capacity nalgebra
//! storage ([`capacity`]) and does not allocate (tested with a counting allocator).
//!
//! Read in this order: [`rig`] and [`scenario`] (the files), [`model`] (the structure, its
//! momentum and Jacobians), [`linalg`] and [`ik`] (the solvers), [`control`] (the control law
//! of a step), [`supervision`] (the supervisor's checks), [`record`] and [`audit`] (the run
//! log and its momentum audit), [`judge`] (a run judged by the truth where there is one),
//! [`offline`] (controller and plant in one loop). [`analysis`]
//! holds the offline studies that allocate by design (singularity search, reach map).

#![deny(missing_docs)]

pub mod analysis;
pub mod audit;
pub mod capacity;
pub mod control;
pub mod ik;
pub mod judge;
pub mod keys;
pub mod linalg;
pub mod model;
pub mod offline;
pub mod record;
pub mod rig;
pub mod scenario;
pub mod supervision;

pub use capacity::{MAX_BAYS, MAX_JOINTS, MAX_NODES, MAX_PLANES};
