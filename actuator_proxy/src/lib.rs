//! The motor processor bus of the VGT rig: Modbus RTU over a serial line between the
//! actuator proxy (the bus master) and six PMC-2(98)H control processors with two axes each,
//! or the rig emulator that stands in for them. The register map is documented in
//! `docs/bus.md`; [`registers`] is its single source in code.
//!
//! - [`registers`]: the map (addresses, codes, flags, block encodings).
//! - [`line`]: line settings, Modbus RTU timing, opening ports and pseudo-terminal pairs.
//! - [`rtu`]: frame delimiting and CRC checks on top of `rmodbus`.
//! - [`motor`]: one emulated axis (generator, servo, encoder, limits, alarms).
//! - [`slave`]: one emulated control processor (register file, watchdog).
//! - [`faults`]: injectable faults and their command language.
//! - [`emulator`]: the processors on one line with honest timing, and the structure's truth.
//! - [`master`]: the bus master (identify, load, release, read back, retries).
//! - [`proxy`]: lengths and rates to pulses, fault detection, hold.
//! - [`trio`]: the proxy in the process trio (verdicts in, actuator states out, holds,
//!   emergency stop, the fixed step schedule).
//! - [`config`], [`profile`]: TOML configuration and length profiles.

pub mod config;
pub mod emulator;
pub mod error;
pub mod faults;
pub mod line;
pub mod master;
pub mod motor;
pub mod profile;
pub mod proxy;
pub mod registers;
pub mod rtu;
pub mod slave;
pub mod trio;
