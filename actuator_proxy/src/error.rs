//! The proxy's errors, one enum per operation: [`StartError`] when it connects to the bus
//! (it may carry text: it happens once), [`StepError`] when a step is refused or fails. A
//! step's error is `Copy` (no heap): the step must not allocate, even when it fails.

pub use bus_protocol::{BusError, ConfigError, LineError};
use thiserror::Error;

/// Why the proxy refuses to start: the line, its configuration or a control processor.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum StartError {
    #[error(transparent)]
    Line(#[from] LineError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("the rig has {got} actuators; the proxy drives 1 to {max}")]
    AxisCount { max: usize, got: usize },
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
}

/// Why the proxy refuses or fails to execute a step (or a reset).
#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum StepError {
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
