//! The actuator proxy's TOML configuration (`[bus]`, `[master]`, `[checks]`). Unknown keys
//! are refused, every value is checked, and every error names its key. Every key carries its
//! unit.

use bus_protocol::config_file::{check_line, in_range, invalid, parse, read};
use bus_protocol::line::LineSettings;
use bus_protocol::ConfigError;
use serde::Deserialize;
use std::path::Path;

/// The bus master's settings (`[master]`).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MasterSettings {
    /// Extra time allowed for a reply beyond its wire time, the request's wire time and the
    /// 3.5-character silence (the processor's turnaround and the host's scheduling).
    pub response_timeout_s: f64,
    /// Retries of a transaction after a timeout, a bad CRC or a malformed reply.
    pub retries: u8,
    /// Pause after a broadcast, beyond the 3.5-character silence, so every processor has
    /// executed it before the next frame.
    pub broadcast_turnaround_s: f64,
    /// Communication watchdog written to every processor; unset: the rig's `drive.watchdog_s`.
    pub watchdog_s: Option<f64>,
}

impl Default for MasterSettings {
    fn default() -> Self {
        Self {
            response_timeout_s: 0.02,
            retries: 2,
            broadcast_turnaround_s: 0.0005,
            watchdog_s: None,
        }
    }
}

/// The proxy's plausibility checks (`[checks]`).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CheckSettings {
    /// An encoder may move at most rated speed x elapsed time plus this many pulses between
    /// two reads; more is an encoder fault.
    pub encoder_jump_margin_pulses: u32,
    /// Consecutive steps an axis may be commanded to move (at least 3 pulses in total) while
    /// its encoder does not change, before it is reported stalled.
    pub stall_steps: u32,
}

impl Default for CheckSettings {
    fn default() -> Self {
        Self {
            encoder_jump_margin_pulses: 4,
            stall_steps: 3,
        }
    }
}

/// The actuator proxy's configuration file.
#[derive(Clone, Debug, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ProxyConfig {
    pub bus: LineSettings,
    pub master: MasterSettings,
    pub checks: CheckSettings,
}

impl ProxyConfig {
    /// Parses and validates; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let c: ProxyConfig = parse(text, origin)?;
        c.validate(origin)?;
        Ok(c)
    }

    /// Reads, parses and validates a file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::from_toml_str(&read(path)?, &path.display().to_string())
    }

    /// Checks every value; errors name the key.
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        check_line(origin, &self.bus)?;
        let m = &self.master;
        in_range(
            origin,
            "master.response_timeout_s",
            m.response_timeout_s,
            1e-4,
            5.0,
        )?;
        if m.retries > 10 {
            return Err(invalid(
                origin,
                "master.retries",
                format!("{} is more than 10", m.retries),
            ));
        }
        in_range(
            origin,
            "master.broadcast_turnaround_s",
            m.broadcast_turnaround_s,
            0.0,
            0.5,
        )?;
        if let Some(w) = m.watchdog_s {
            in_range(origin, "master.watchdog_s", w, 0.0, 65.0)?;
        }
        if self.checks.stall_steps == 0 {
            return Err(invalid(
                origin,
                "checks.stall_steps",
                "must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        ProxyConfig::default().validate("x").unwrap();
    }

    #[test]
    fn unknown_keys_are_refused() {
        let e = ProxyConfig::from_toml_str("[master]\nretry = 3\n", "p.toml").unwrap_err();
        let s = e.to_string();
        assert!(s.contains("p.toml") && s.contains("retry"), "{s}");
    }

    #[test]
    fn bad_values_name_the_key() {
        let e = ProxyConfig::from_toml_str("[bus]\nbaud = 12\n", "p.toml").unwrap_err();
        assert!(e.to_string().contains("bus.baud"), "{e}");
        let e = ProxyConfig::from_toml_str("[bus]\nparity = \"mark\"\n", "p.toml").unwrap_err();
        assert!(e.to_string().contains("parity"), "{e}");
    }
}
