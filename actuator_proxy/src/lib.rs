//! The actuator proxy: the bus master of the VGT rig's six PMC-2(98)H control processors
//! (two axes each) over Modbus RTU, and its step in the process trio. The wire format it
//! shares with the rig emulator is the `bus_protocol` crate; the register map is documented
//! in `docs/bus.md`.
//!
//! - [`master`]: one transaction at a time on the line (identify, load, release, read back,
//!   retries);
//! - [`proxy`]: lengths and rates to pulses, every axis read back and checked, a hold when
//!   something is wrong; [`report`]: what a step found (faults, axes);
//! - [`trio`]: the proxy in the process trio (verdicts in, actuator states out, holds,
//!   emergency stop, the fixed step schedule);
//! - [`config`], [`profile`]: the TOML configuration and length profiles;
//! - [`error`]: one error enum per operation (start, step).

pub mod config;
pub mod error;
pub mod master;
pub mod profile;
pub mod proxy;
pub mod report;
pub mod trio;
