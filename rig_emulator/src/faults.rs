//! Injectable faults of the rig emulator: their configuration (`[faults]` in the emulator's
//! TOML file) and a one-line command language used at run time (the emulator's standard
//! input, a control file, or [`crate::emulator::EmulatorHandle::inject`]).
//!
//! Commands (one per line; units are Modbus unit ids 1..=N, axes are actuator indices
//! 0..=3N-1 in chain order):
//!
//! | command | effect |
//! | --- | --- |
//! | `crc RATE` | corrupt one byte of this fraction of replies (the CRC no longer matches) |
//! | `noise RATE` | flip one bit of this fraction of received requests (line noise) |
//! | `drop RATE` | execute but do not answer this fraction of requests |
//! | `late RATE [DELAY_S]` | answer this fraction of requests DELAY_S (default 0.2 s) late |
//! | `silent UNIT on\|off` | the processor hears and answers nothing (its watchdog still runs) |
//! | `stuck AXIS on\|off` | the axis does not move (the drive will overflow) |
//! | `alarm AXIS` | the axis's drive raises an alarm now |
//! | `glitch AXIS PULSES` | the axis's encoder counter jumps by PULSES |
//! | `reboot UNIT [DOWN_S]` | the processor loses power for DOWN_S (default 0.3 s) and restarts with its state lost |
//! | `garbage N` | N random bytes appear on the line now |
//! | `clear` | every fault off |
//! | `status` | print the emulator's truth (lengths, encoders) |
//! | `quit` | stop the emulator |

use serde::Deserialize;
use std::fmt;
use std::str::FromStr;

/// Fault settings at start (the emulator's `[faults]` section).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Fraction of replies sent with a corrupted byte.
    pub crc_error_rate: f64,
    /// Fraction of received requests hit by a flipped bit.
    pub request_noise_rate: f64,
    /// Fraction of requests executed but not answered.
    pub drop_reply_rate: f64,
    /// Fraction of requests answered late.
    pub late_reply_rate: f64,
    /// How late, seconds.
    pub late_reply_delay_s: f64,
    /// Processors that never answer.
    pub silent_units: Vec<u8>,
    /// Axes that do not move.
    pub stuck_axes: Vec<usize>,
    /// Seed of the fault dice (runs are repeatable).
    pub seed: u64,
    /// One-shot faults at given emulator times.
    pub events: Vec<FaultEvent>,
}

impl Default for FaultConfig {
    fn default() -> Self {
        Self {
            crc_error_rate: 0.0,
            request_noise_rate: 0.0,
            drop_reply_rate: 0.0,
            late_reply_rate: 0.0,
            late_reply_delay_s: 0.2,
            silent_units: Vec::new(),
            stuck_axes: Vec::new(),
            seed: 1,
            events: Vec::new(),
        }
    }
}

/// A fault command to run at `at_s` seconds after the emulator started.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultEvent {
    pub at_s: f64,
    /// A command of the language above, e.g. `"reboot 3"`.
    pub command: String,
}

impl FaultConfig {
    /// Checks the values against the rig's size; errors name the key.
    pub fn validate(&self, units: usize, axes: usize) -> Result<(), (String, String)> {
        let rate = |k: &str, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err((
                    format!("faults.{k}"),
                    format!("{v} is not a fraction in [0, 1]"),
                ))
            }
        };
        rate("crc_error_rate", self.crc_error_rate)?;
        rate("request_noise_rate", self.request_noise_rate)?;
        rate("drop_reply_rate", self.drop_reply_rate)?;
        rate("late_reply_rate", self.late_reply_rate)?;
        if !(self.late_reply_delay_s.is_finite() && (0.0..=10.0).contains(&self.late_reply_delay_s))
        {
            return Err((
                "faults.late_reply_delay_s".into(),
                format!("{} is not in [0, 10] s", self.late_reply_delay_s),
            ));
        }
        for u in &self.silent_units {
            if *u == 0 || usize::from(*u) > units {
                return Err((
                    "faults.silent_units".into(),
                    format!("unit {u} is not one of 1..={units}"),
                ));
            }
        }
        for a in &self.stuck_axes {
            if *a >= axes {
                return Err((
                    "faults.stuck_axes".into(),
                    format!("axis {a} is not one of 0..={}", axes - 1),
                ));
            }
        }
        for (i, e) in self.events.iter().enumerate() {
            if !(e.at_s.is_finite() && e.at_s >= 0.0) {
                return Err((
                    format!("faults.events[{i}].at_s"),
                    format!("{} is not a time >= 0 s", e.at_s),
                ));
            }
            let c: FaultCommand = e.command.parse().map_err(|m: ParseFaultError| {
                (format!("faults.events[{i}].command"), m.to_string())
            })?;
            c.check_targets(units, axes)
                .map_err(|m| (format!("faults.events[{i}].command"), m))?;
        }
        Ok(())
    }
}

/// One run-time fault command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FaultCommand {
    CrcRate(f64),
    NoiseRate(f64),
    DropRate(f64),
    Late { rate: f64, delay_s: f64 },
    Silent { unit: u8, on: bool },
    Stuck { axis: usize, on: bool },
    Alarm { axis: usize },
    Glitch { axis: usize, pulses: i32 },
    Reboot { unit: u8, down_s: f64 },
    Garbage { bytes: usize },
    Clear,
    Status,
    Quit,
}

/// A command line that does not parse.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseFaultError(pub String);

impl fmt::Display for ParseFaultError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ParseFaultError {}

fn num<T: FromStr>(word: Option<&str>, what: &str, cmd: &str) -> Result<T, ParseFaultError> {
    let w = word.ok_or_else(|| ParseFaultError(format!("`{cmd}` needs {what}")))?;
    w.parse()
        .map_err(|_| ParseFaultError(format!("`{cmd}`: `{w}` is not a valid {what}")))
}

fn fraction(word: Option<&str>, cmd: &str) -> Result<f64, ParseFaultError> {
    let v: f64 = num(word, "rate (a fraction 0..1)", cmd)?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(ParseFaultError(format!(
            "`{cmd}`: rate {v} is not in [0, 1]"
        )))
    }
}

fn on_off(word: Option<&str>, cmd: &str) -> Result<bool, ParseFaultError> {
    match word {
        Some("on") => Ok(true),
        Some("off") => Ok(false),
        _ => Err(ParseFaultError(format!("`{cmd}` needs `on` or `off`"))),
    }
}

fn seconds(word: Option<&str>, default: f64, cmd: &str) -> Result<f64, ParseFaultError> {
    match word {
        None => Ok(default),
        Some(_) => {
            let v: f64 = num(word, "duration in seconds", cmd)?;
            if v.is_finite() && (0.0..=60.0).contains(&v) {
                Ok(v)
            } else {
                Err(ParseFaultError(format!("`{cmd}`: {v} s is not in [0, 60]")))
            }
        }
    }
}

impl FromStr for FaultCommand {
    type Err = ParseFaultError;

    fn from_str(line: &str) -> Result<Self, Self::Err> {
        let mut w = line.split_whitespace();
        let Some(cmd) = w.next() else {
            return Err(ParseFaultError("empty command".into()));
        };
        let c = match cmd {
            "crc" => FaultCommand::CrcRate(fraction(w.next(), cmd)?),
            "noise" => FaultCommand::NoiseRate(fraction(w.next(), cmd)?),
            "drop" => FaultCommand::DropRate(fraction(w.next(), cmd)?),
            "late" => FaultCommand::Late {
                rate: fraction(w.next(), cmd)?,
                delay_s: seconds(w.next(), 0.2, cmd)?,
            },
            "silent" => FaultCommand::Silent {
                unit: num(w.next(), "unit id", cmd)?,
                on: on_off(w.next(), cmd)?,
            },
            "stuck" => FaultCommand::Stuck {
                axis: num(w.next(), "axis index", cmd)?,
                on: on_off(w.next(), cmd)?,
            },
            "alarm" => FaultCommand::Alarm {
                axis: num(w.next(), "axis index", cmd)?,
            },
            "glitch" => FaultCommand::Glitch {
                axis: num(w.next(), "axis index", cmd)?,
                pulses: num(w.next(), "pulse count", cmd)?,
            },
            "reboot" => FaultCommand::Reboot {
                unit: num(w.next(), "unit id", cmd)?,
                down_s: seconds(w.next(), 0.3, cmd)?,
            },
            "garbage" => {
                let n: usize = num(w.next(), "byte count", cmd)?;
                if n == 0 || n > 1024 {
                    return Err(ParseFaultError(format!(
                        "`garbage`: {n} is not in 1..=1024"
                    )));
                }
                FaultCommand::Garbage { bytes: n }
            }
            "clear" => FaultCommand::Clear,
            "status" => FaultCommand::Status,
            "quit" | "exit" => FaultCommand::Quit,
            other => {
                return Err(ParseFaultError(format!(
                    "unknown command `{other}` (one of: crc, noise, drop, late, silent, stuck, \
                     alarm, glitch, reboot, garbage, clear, status, quit)"
                )))
            }
        };
        if let Some(extra) = w.next() {
            return Err(ParseFaultError(format!("`{cmd}`: unexpected `{extra}`")));
        }
        Ok(c)
    }
}

/// The command as a line of the language (parses back to the same command).
impl fmt::Display for FaultCommand {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let on_off = |on: bool| if on { "on" } else { "off" };
        match *self {
            FaultCommand::CrcRate(r) => write!(f, "crc {r}"),
            FaultCommand::NoiseRate(r) => write!(f, "noise {r}"),
            FaultCommand::DropRate(r) => write!(f, "drop {r}"),
            FaultCommand::Late { rate, delay_s } => write!(f, "late {rate} {delay_s}"),
            FaultCommand::Silent { unit, on } => write!(f, "silent {unit} {}", on_off(on)),
            FaultCommand::Stuck { axis, on } => write!(f, "stuck {axis} {}", on_off(on)),
            FaultCommand::Alarm { axis } => write!(f, "alarm {axis}"),
            FaultCommand::Glitch { axis, pulses } => write!(f, "glitch {axis} {pulses}"),
            FaultCommand::Reboot { unit, down_s } => write!(f, "reboot {unit} {down_s}"),
            FaultCommand::Garbage { bytes } => write!(f, "garbage {bytes}"),
            FaultCommand::Clear => f.write_str("clear"),
            FaultCommand::Status => f.write_str("status"),
            FaultCommand::Quit => f.write_str("quit"),
        }
    }
}

impl FaultCommand {
    /// Checks unit ids and axis indices against the rig's size.
    pub fn check_targets(&self, units: usize, axes: usize) -> Result<(), String> {
        let unit_ok = |u: u8| {
            if u == 0 || usize::from(u) > units {
                Err(format!("unit {u} is not one of 1..={units}"))
            } else {
                Ok(())
            }
        };
        let axis_ok = |a: usize| {
            if a >= axes {
                Err(format!(
                    "axis {a} is not one of 0..={}",
                    axes.saturating_sub(1)
                ))
            } else {
                Ok(())
            }
        };
        match *self {
            FaultCommand::Silent { unit, .. } | FaultCommand::Reboot { unit, .. } => unit_ok(unit),
            FaultCommand::Stuck { axis, .. }
            | FaultCommand::Alarm { axis }
            | FaultCommand::Glitch { axis, .. } => axis_ok(axis),
            _ => Ok(()),
        }
    }
}

/// Fault rates in force on the line.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LineFaults {
    pub crc_error_rate: f64,
    pub request_noise_rate: f64,
    pub drop_reply_rate: f64,
    pub late_reply_rate: f64,
    pub late_reply_delay_s: f64,
}

impl LineFaults {
    /// The rates of a configuration.
    pub fn from_config(c: &FaultConfig) -> Self {
        Self {
            crc_error_rate: c.crc_error_rate,
            request_noise_rate: c.request_noise_rate,
            drop_reply_rate: c.drop_reply_rate,
            late_reply_rate: c.late_reply_rate,
            late_reply_delay_s: c.late_reply_delay_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_language() {
        assert_eq!("crc 0.1".parse(), Ok(FaultCommand::CrcRate(0.1)));
        assert_eq!(
            "late 0.5".parse(),
            Ok(FaultCommand::Late {
                rate: 0.5,
                delay_s: 0.2
            })
        );
        assert_eq!(
            " silent 3 on ".parse(),
            Ok(FaultCommand::Silent { unit: 3, on: true })
        );
        assert_eq!(
            "glitch 4 -200".parse(),
            Ok(FaultCommand::Glitch {
                axis: 4,
                pulses: -200
            })
        );
        assert_eq!(
            "reboot 2 1.5".parse(),
            Ok(FaultCommand::Reboot {
                unit: 2,
                down_s: 1.5
            })
        );
    }

    #[test]
    fn every_command_prints_as_a_line_that_parses_back() {
        let all = [
            FaultCommand::CrcRate(0.3),
            FaultCommand::NoiseRate(0.01),
            FaultCommand::DropRate(1.0),
            FaultCommand::Late {
                rate: 0.25,
                delay_s: 0.05,
            },
            FaultCommand::Silent { unit: 3, on: true },
            FaultCommand::Silent { unit: 3, on: false },
            FaultCommand::Stuck { axis: 11, on: true },
            FaultCommand::Alarm { axis: 0 },
            FaultCommand::Glitch {
                axis: 4,
                pulses: -200,
            },
            FaultCommand::Reboot {
                unit: 6,
                down_s: 1.5,
            },
            FaultCommand::Garbage { bytes: 17 },
            FaultCommand::Clear,
            FaultCommand::Status,
            FaultCommand::Quit,
        ];
        for c in all {
            assert_eq!(c.to_string().parse(), Ok(c), "{c}");
        }
    }

    #[test]
    fn errors_are_clear() {
        let e = "crc 2".parse::<FaultCommand>().unwrap_err().0;
        assert!(e.contains("not in [0, 1]"), "{e}");
        let e = "stuck 3".parse::<FaultCommand>().unwrap_err().0;
        assert!(e.contains("on"), "{e}");
        let e = "explode".parse::<FaultCommand>().unwrap_err().0;
        assert!(e.contains("unknown command"), "{e}");
        let e = "alarm 1 2".parse::<FaultCommand>().unwrap_err().0;
        assert!(e.contains("unexpected"), "{e}");
        assert!(FaultCommand::Alarm { axis: 12 }
            .check_targets(6, 12)
            .is_err());
    }

    #[test]
    fn config_validation_names_the_key() {
        let c = FaultConfig {
            silent_units: vec![7],
            ..Default::default()
        };
        assert_eq!(c.validate(6, 12).unwrap_err().0, "faults.silent_units");
        let c = FaultConfig {
            events: vec![FaultEvent {
                at_s: 1.0,
                command: "reboot 9".into(),
            }],
            ..Default::default()
        };
        assert_eq!(c.validate(6, 12).unwrap_err().0, "faults.events[0].command");
    }
}
