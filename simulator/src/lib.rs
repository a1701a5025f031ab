//! The paper's simulator (§V.C, Fig. 8) without its transport: [`SimulatorCore`] turns the
//! actuator state of step k into the joint rates of step k+1, one step ahead of execution.
//! The process (`main.rs`) is a thin iceoryx2 loop around it.

mod core;

pub use crate::core::{Planned, SimulatorCore, SimulatorError};
