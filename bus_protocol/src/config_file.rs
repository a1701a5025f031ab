//! Reading and checking a TOML configuration file (the proxy's and the emulator's): unknown
//! keys are refused by their schemas, every value is checked, every error names the file and
//! the key.

use crate::error::{ConfigError, LineError};
use crate::line::LineSettings;
use serde::Deserialize;
use std::path::Path;

/// A value refused: the file, the key and why.
pub fn invalid(path: &str, key: &str, reason: String) -> ConfigError {
    ConfigError::Invalid {
        path: path.to_string(),
        key: key.to_string(),
        reason,
    }
}

/// `v` must be finite and inside `[lo, hi]`.
pub fn in_range(path: &str, key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(invalid(path, key, format!("{v} is outside [{lo}, {hi}]")))
    }
}

/// The file's text.
pub fn read(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

/// Parses `text` (from `path`, named in errors) into its schema `T`.
pub fn parse<T: for<'de> Deserialize<'de>>(text: &str, path: &str) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: path.to_string(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// Checks the file's `[bus]` section.
pub fn check_line(path: &str, bus: &LineSettings) -> Result<(), ConfigError> {
    bus.validate("bus").map_err(|e| match e {
        LineError::Setting { key, reason } => invalid(path, &key, reason),
        other => invalid(path, "bus", other.to_string()),
    })
}
