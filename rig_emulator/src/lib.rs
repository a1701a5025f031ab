//! The rig emulator: the test double of the real VGT rig, on a serial line (a real port or a
//! pseudo-terminal). It speaks the wire format of the `bus_protocol` crate as the six
//! PMC-2(98)H control processors do, moves their twelve axes, lets faults be injected, and
//! integrates the free-floating structure they move (the ground truth of the node positions).
//!
//! - [`motor`]: one axis (generator, servo, encoder, limits, alarms);
//! - [`slave`]: one control processor (register file, watchdog);
//! - [`faults`]: injectable faults and their command language;
//! - [`emulator`]: the processors on one line with honest timing, and the structure's truth;
//! - [`config`]: the emulator's TOML configuration.

pub mod config;
pub mod emulator;
pub mod faults;
pub mod motor;
pub mod slave;
