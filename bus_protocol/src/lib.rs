//! The motor processor bus's wire format: what the actuator proxy (the bus master) and the
//! rig emulator (six PMC-2(98)H control processors) must agree on, written once.
//!
//! ```
//! use bus_protocol::line::LineSettings;
//! use bus_protocol::registers::units_for;
//!
//! // The paper's rig: 12 actuators on 6 control processors, 8N2 at 115200 baud by default.
//! assert_eq!(units_for(12), 6);
//! let line = LineSettings::default();
//! line.validate("bus").unwrap();
//! ```
//!
//! - [`registers`]: the register map (addresses, codes, flags, block encodings), the single
//!   source in code of `docs/bus.md`;
//! - [`rtu`]: Modbus RTU frame delimiting and CRC checks on top of `rmodbus`;
//! - [`line`](mod@line): line settings and their timing (character time, 3.5-character
//!   silence), and the OS glue fenced off here: serial ports and pseudo-terminal pairs;
//! - [`config_file`]: reading and checking the TOML files of the proxy and the emulator;
//! - [`error`]: the errors of the line, of one transaction and of a configuration file.

pub mod config_file;
pub mod error;
pub mod line;
pub mod registers;
pub mod rtu;

pub use error::{BusError, ConfigError, LineError};
