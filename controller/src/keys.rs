//! Checks of single configuration values, shared by the rig and scenario files: each
//! failure names its key, and each file's error type takes it in through `From`.

/// A configuration value that breaks its rule.
#[derive(Clone, Debug, PartialEq)]
pub struct InvalidKey {
    /// The key as written in the file, dotted (`actuator.stroke_m`).
    pub key: &'static str,
    /// What the value breaks (includes the value).
    pub reason: String,
}

/// `key` with `reason`.
pub fn invalid(key: &'static str, reason: impl Into<String>) -> InvalidKey {
    InvalidKey {
        key,
        reason: reason.into(),
    }
}

/// A finite number > 0.
pub fn positive(key: &'static str, value: f64) -> Result<(), InvalidKey> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be a finite number > 0, got {value}"),
        ))
    }
}

/// A finite number >= 0.
pub fn non_negative(key: &'static str, value: f64) -> Result<(), InvalidKey> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be a finite number >= 0, got {value}"),
        ))
    }
}
