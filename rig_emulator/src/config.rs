//! The rig emulator's TOML configuration (`[bus]`, `[emulator]`, `[faults]`). Unknown keys
//! are refused, every value is checked, and every error names its key. Every key carries its
//! unit.

use crate::faults::FaultConfig;
use bus_protocol::config_file::{check_line, in_range, invalid, parse, read};
use bus_protocol::line::LineSettings;
use bus_protocol::ConfigError;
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
    /// Servo lag time constant of every axis; unset: the rig's `drive.servo_lag_s`.
    pub servo_time_constant_s: Option<f64>,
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
            servo_time_constant_s: None,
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
        check_line(origin, &self.bus)?;
        let e = &self.emulator;
        in_range(origin, "emulator.turnaround_s", e.turnaround_s, 0.0, 0.1)?;
        if let Some(tau) = e.servo_time_constant_s {
            in_range(origin, "emulator.servo_time_constant_s", tau, 1e-4, 1.0)?;
        }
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
        let units = bus_protocol::registers::units_for(rig.actuator_count());
        self.faults
            .validate(units, rig.actuator_count())
            .map_err(|(k, r)| invalid(origin, &k, r))?;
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
        let c = EmulatorConfig::from_toml_str("", "empty", &rig).unwrap();
        assert_eq!(c, EmulatorConfig::default());
    }

    #[test]
    fn bad_values_name_the_key() {
        let rig = Rig::paper_default();
        let e =
            EmulatorConfig::from_toml_str("[emulator]\ninitial_length_m = 0.9\n", "e.toml", &rig)
                .unwrap_err();
        assert!(e.to_string().contains("emulator.initial_length_m"), "{e}");
        let e = EmulatorConfig::from_toml_str("[faults]\ncrc_error_rate = 1.5\n", "e.toml", &rig)
            .unwrap_err();
        assert!(e.to_string().contains("faults.crc_error_rate"), "{e}");
    }
}
