//! Errors of the line, of one bus transaction and of a configuration file. [`BusError`] is
//! `Copy` (no heap): the proxy's step must not allocate, even when it fails.

use thiserror::Error;

/// Opening or configuring the serial line.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LineError {
    /// A line setting is out of range or unknown.
    #[error("line setting `{key}`: {reason}")]
    Setting {
        /// The key, e.g. `bus.baud`.
        key: String,
        /// Why it was refused.
        reason: String,
    },
    /// The serial device cannot be opened.
    #[error("cannot open serial device {device}: {reason}")]
    Open {
        /// The device path.
        device: String,
        /// The operating system's reason.
        reason: String,
    },
    /// The opened device refused its settings.
    #[error("cannot configure the serial line: {0}")]
    Configure(String),
    /// No pseudo-terminal pair could be made.
    #[error("cannot create a pseudo-terminal pair: {0}")]
    Pty(String),
}

/// Reading or validating a TOML configuration file.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("cannot read {path}: {reason}")]
    Read {
        /// The file.
        path: String,
        /// The operating system's reason.
        reason: String,
    },
    /// The file is not valid TOML for its schema (unknown keys included).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message, naming line and key.
        message: String,
    },
    /// A value is out of range.
    #[error("{path}: `{key}`: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// The key, e.g. `master.retries`.
        key: String,
        /// Why it was refused.
        reason: String,
    },
    /// The rig description the configuration is checked against is broken.
    #[error("rig description: {0}")]
    Rig(String),
}

/// One failed Modbus transaction (after its retries).
#[derive(Debug, Error, Clone, Copy, PartialEq, Eq)]
pub enum BusError {
    /// No reply within the response timeout.
    #[error("unit {unit}: no reply within the response timeout")]
    Timeout {
        /// The addressed unit.
        unit: u8,
    },
    /// A reply whose CRC did not match.
    #[error("unit {unit}: reply rejected, bad CRC")]
    Crc {
        /// The addressed unit.
        unit: u8,
    },
    /// A reply from the wrong unit, with the wrong function, length or echo.
    #[error("unit {unit}: malformed reply (wrong unit, function, length or echo)")]
    Malformed {
        /// The addressed unit.
        unit: u8,
    },
    /// The unit answered with a Modbus exception.
    #[error("unit {unit}: Modbus exception code {code}")]
    Exception {
        /// The addressed unit.
        unit: u8,
        /// The exception code.
        code: u8,
    },
    /// The serial line failed.
    #[error("serial line I/O error: {kind:?}")]
    Io {
        /// What kind of failure.
        kind: std::io::ErrorKind,
    },
    /// The request does not fit a frame (an internal limit).
    #[error("request cannot be encoded (internal limit)")]
    Encode,
}

impl BusError {
    /// The unit the failed transaction addressed (0 for line-level errors).
    pub fn unit(&self) -> u8 {
        match *self {
            BusError::Timeout { unit }
            | BusError::Crc { unit }
            | BusError::Malformed { unit }
            | BusError::Exception { unit, .. } => unit,
            BusError::Io { .. } | BusError::Encode => 0,
        }
    }
}
