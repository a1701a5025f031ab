//! Error types. Errors on the bus's hot path are `Copy` (no heap): the proxy's step must not
//! allocate, even when it fails.

use thiserror::Error;

/// Opening or configuring the serial line.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LineError {
    #[error("line setting `{key}`: {reason}")]
    Setting { key: String, reason: String },
    #[error("cannot open serial device {device}: {reason}")]
    Open { device: String, reason: String },
    #[error("cannot configure the serial line: {0}")]
    Configure(String),
    #[error("cannot create a pseudo-terminal pair: {0}")]
    Pty(String),
}

/// Reading or validating a TOML configuration file.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    #[error("cannot read {path}: {reason}")]
    Read { path: String, reason: String },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: `{key}`: {reason}")]
    Invalid {
        path: String,
        key: String,
        reason: String,
    },
    #[error("rig description: {0}")]
    Rig(String),
}

/// One failed Modbus transaction (after its retries).
#[derive(Debug, Error, Clone, Copy, PartialEq, Eq)]
pub enum BusError {
    #[error("unit {unit}: no reply within the response timeout")]
    Timeout { unit: u8 },
    #[error("unit {unit}: reply rejected, bad CRC")]
    Crc { unit: u8 },
    #[error("unit {unit}: malformed reply (wrong unit, function, length or echo)")]
    Malformed { unit: u8 },
    #[error("unit {unit}: Modbus exception code {code}")]
    Exception { unit: u8, code: u8 },
    #[error("serial line I/O error: {kind:?}")]
    Io { kind: std::io::ErrorKind },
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

/// Why the proxy refuses to start or to execute a step.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ProxyError {
    #[error(transparent)]
    Line(#[from] LineError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(
        "control processor {unit} (axes {first_axis} and {second_axis}) does not answer: {cause}. \
         Check its power, its unit-id switch and the bus wiring"
    )]
    ProcessorMissing {
        unit: u8,
        first_axis: usize,
        second_axis: usize,
        cause: BusError,
    },
    #[error("control processor {unit} is incompatible: {reason}")]
    ProcessorIncompatible { unit: u8, reason: String },
    #[error("bus failure: {0}")]
    Bus(#[from] BusError),
    #[error("expected {expected} actuator values, got {got}")]
    WrongLength { expected: usize, got: usize },
    #[error("actuator {actuator}: value is not finite")]
    NonFinite { actuator: usize },
    #[error(
        "actuator {actuator}: target {length_m:.6} m is outside the soft range \
         [{min_m:.6}, {max_m:.6}] m"
    )]
    OutOfRange {
        actuator: usize,
        length_m: f64,
        min_m: f64,
        max_m: f64,
    },
    #[error(
        "actuator {actuator}: speed {speed_m_per_s:.6} m/s exceeds the rated {max_m_per_s:.6} m/s"
    )]
    TooFast {
        actuator: usize,
        speed_m_per_s: f64,
        max_m_per_s: f64,
    },
    #[error("the proxy holds after a fault; reset it before moving again")]
    Holding,
}
