//! TOML configuration of the emulator and the proxy. Unknown keys are refused, every value
//! is checked, and every error names its key. Every key carries its unit.

use crate::error::ConfigError;
use crate::faults::FaultConfig;
use crate::line::LineSettings;
use controller::rig::Rig;
use serde::Deserialize;
use std::path::Path;

/// The emulator's own settings (`[emulator]`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EmulatorSettings {
    /// Time a processor needs between a request's end (plus the 3.5-character silence) and
    /// its reply's first byte.
    pub turnaround_s: f64,
    /// Servo lag time constant of every axis.
    pub servo_time_constant_s: f64,
    /// Length of every actuator at start (snapped to the encoder grid).
    pub initial_length_m: f64,
    /// Per-actuator start lengths (chain order); overrides `initial_length_m`.
    pub initial_lengths_m: Option<Vec<f64>>,
    /// The retracted end stop sits this far below the actuator's minimum length.
    pub lower_end_stop_margin_m: f64,
    /// Integrate the free-floating structure (ground truth of the node positions).
    pub structure: bool,
    /// Period of the structure's updates.
    pub structure_update_s: f64,
    /// Longest sleep of the line loop when the line is idle.
    pub tick_s: f64,
}

impl Default for EmulatorSettings {
    fn default() -> Self {
        Self {
            turnaround_s: 0.0005,
            servo_time_constant_s: 0.02,
            initial_length_m: 0.51,
            initial_lengths_m: None,
            lower_end_stop_margin_m: 2.4e-5,
            structure: true,
            structure_update_s: 0.02,
            tick_s: 0.002,
        }
    }
}

/// The rig emulator's configuration file.
#[derive(Clone, Debug, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct EmulatorConfig {
    pub bus: LineSettings,
    pub emulator: EmulatorSettings,
    pub faults: FaultConfig,
}

fn invalid(path: &str, key: &str, reason: String) -> ConfigError {
    ConfigError::Invalid {
        path: path.to_string(),
        key: key.to_string(),
        reason,
    }
}

fn in_range(path: &str, key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(invalid(path, key, format!("{v} is outside [{lo}, {hi}]")))
    }
}

fn read(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

fn parse<T: for<'de> Deserialize<'de>>(text: &str, path: &str) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: path.to_string(),
        message: e.to_string().trim_end().to_string(),
    })
}

impl EmulatorConfig {
    /// Parses and validates; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str, rig: &Rig) -> Result<Self, ConfigError> {
        let c: EmulatorConfig = parse(text, origin)?;
        c.validate(origin, rig)?;
        Ok(c)
    }

    /// Reads, parses and validates a file.
    pub fn load(path: &Path, rig: &Rig) -> Result<Self, ConfigError> {
        Self::from_toml_str(&read(path)?, &path.display().to_string(), rig)
    }

    /// Start length of actuator `i`.
    pub fn initial_length(&self, i: usize) -> f64 {
        match &self.emulator.initial_lengths_m {
            Some(v) => v.get(i).copied().unwrap_or(self.emulator.initial_length_m),
            None => self.emulator.initial_length_m,
        }
    }

    /// Checks every value; errors name the key.
    pub fn validate(&self, origin: &str, rig: &Rig) -> Result<(), ConfigError> {
        self.bus.validate("bus").map_err(|e| match e {
            crate::error::LineError::Setting { key, reason } => invalid(origin, &key, reason),
            other => invalid(origin, "bus", other.to_string()),
        })?;
        let e = &self.emulator;
        in_range(origin, "emulator.turnaround_s", e.turnaround_s, 0.0, 0.1)?;
        in_range(
            origin,
            "emulator.servo_time_constant_s",
            e.servo_time_constant_s,
            1e-4,
            1.0,
        )?;
        in_range(
            origin,
            "emulator.lower_end_stop_margin_m",
            e.lower_end_stop_margin_m,
            0.0,
            0.01,
        )?;
        in_range(
            origin,
            "emulator.structure_update_s",
            e.structure_update_s,
            1e-3,
            1.0,
        )?;
        in_range(origin, "emulator.tick_s", e.tick_s, 1e-4, 0.05)?;
        let lo = rig.actuator.min_length_m;
        let hi = rig.actuator.mechanical_max_length_m;
        in_range(
            origin,
            "emulator.initial_length_m",
            e.initial_length_m,
            lo,
            hi,
        )?;
        if let Some(v) = &e.initial_lengths_m {
            if v.len() != rig.actuator_count() {
                return Err(invalid(
                    origin,
                    "emulator.initial_lengths_m",
                    format!("{} values for {} actuators", v.len(), rig.actuator_count()),
                ));
            }
            for (i, l) in v.iter().enumerate() {
                in_range(
                    origin,
                    &format!("emulator.initial_lengths_m[{i}]"),
                    *l,
                    lo,
                    hi,
                )?;
            }
        }
        let units = crate::registers::units_for(rig.actuator_count());
        self.faults
            .validate(units, rig.actuator_count())
            .map_err(|(k, r)| invalid(origin, &k, r))?;
        Ok(())
    }
}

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
        self.bus.validate("bus").map_err(|e| match e {
            crate::error::LineError::Setting { key, reason } => invalid(origin, &key, reason),
            other => invalid(origin, "bus", other.to_string()),
        })?;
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
        let rig = Rig::paper_default();
        EmulatorConfig::default().validate("x", &rig).unwrap();
        ProxyConfig::default().validate("x").unwrap();
        let c = EmulatorConfig::from_toml_str("", "empty", &rig).unwrap();
        assert_eq!(c, EmulatorConfig::default());
    }

    #[test]
    fn unknown_keys_are_refused() {
        let e = ProxyConfig::from_toml_str("[master]\nretry = 3\n", "p.toml").unwrap_err();
        let s = e.to_string();
        assert!(s.contains("p.toml") && s.contains("retry"), "{s}");
    }

    #[test]
    fn bad_values_name_the_key() {
        let rig = Rig::paper_default();
        let e =
            EmulatorConfig::from_toml_str("[emulator]\ninitial_length_m = 0.9\n", "e.toml", &rig)
                .unwrap_err();
        assert!(e.to_string().contains("emulator.initial_length_m"), "{e}");
        let e = ProxyConfig::from_toml_str("[bus]\nbaud = 12\n", "p.toml").unwrap_err();
        assert!(e.to_string().contains("bus.baud"), "{e}");
        let e = EmulatorConfig::from_toml_str("[faults]\ncrc_error_rate = 1.5\n", "e.toml", &rig)
            .unwrap_err();
        assert!(e.to_string().contains("faults.crc_error_rate"), "{e}");
        let e = ProxyConfig::from_toml_str("[bus]\nparity = \"mark\"\n", "p.toml").unwrap_err();
        assert!(e.to_string().contains("parity"), "{e}");
    }
}
