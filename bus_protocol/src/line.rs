//! The serial line: settings (baud, parity, stop bits), Modbus RTU timing (character time,
//! the 1.5 and 3.5 character silences), opening a port and creating a pseudo-terminal pair.

use crate::error::LineError;
use serde::Deserialize;
use std::time::Duration;

/// Parity of every character.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Parity {
    /// With two stop bits: the default framing (see [`LineSettings`]).
    #[default]
    None,
    /// Modbus's own default (8E1), for real ports that need it.
    Even,
    Odd,
}

/// Line settings: configuration, checked by [`LineSettings::validate`].
///
/// The default framing is 8N2: eight data bits, no parity, two stop bits. Like Modbus's
/// 8E1 it makes an 11-bit character (the Modbus specification allows either), it works on
/// every RS-485 adapter, and it also works on a Linux pseudo-terminal, where a parity flag
/// does not survive the kernel's pty driver (pyserial then fails to reconfigure the port).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LineSettings {
    /// Bits per second.
    pub baud: u32,
    /// Parity (default none).
    pub parity: Parity,
    /// 1 or 2 (default 2; Modbus asks for 2 when there is no parity, so that a character
    /// is 11 bits).
    pub stop_bits: u8,
    /// Override of the 3.5-character inter-frame silence, seconds. Unset: the Modbus rule
    /// (3.5 characters, but 1.75 ms above 19200 baud).
    pub inter_frame_silence_s: Option<f64>,
}

impl Default for LineSettings {
    fn default() -> Self {
        Self {
            baud: 115_200,
            parity: Parity::None,
            stop_bits: 2,
            inter_frame_silence_s: None,
        }
    }
}

/// The command line's overrides of the configured line, the same for the bus master and the
/// emulator (feature `cli`).
#[cfg(feature = "cli")]
#[derive(clap::Args, Debug, Clone, Default, PartialEq, Eq)]
pub struct LineArgs {
    /// Line speed in bits/s (overrides bus.baud).
    #[arg(long)]
    pub baud: Option<u32>,
    /// Parity: none, even or odd (overrides bus.parity).
    #[arg(long, value_parser = ["none", "even", "odd"])]
    pub parity: Option<String>,
    /// Stop bits: 1 or 2 (overrides bus.stop_bits; the default framing is 8N2).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub stop_bits: Option<u8>,
}

#[cfg(feature = "cli")]
impl LineArgs {
    /// Applies the overrides on top of `line`; clap has checked the parity's spelling.
    pub fn apply(&self, line: &mut LineSettings) {
        if let Some(b) = self.baud {
            line.baud = b;
        }
        if let Some(p) = self.parity.as_deref() {
            line.parity = match p {
                "none" => Parity::None,
                "odd" => Parity::Odd,
                _ => Parity::Even,
            };
        }
        if let Some(sb) = self.stop_bits {
            line.stop_bits = sb;
        }
    }
}

impl LineSettings {
    /// Checks the settings; the error names the offending key.
    pub fn validate(&self, section: &str) -> Result<(), LineError> {
        if !(300..=4_000_000).contains(&self.baud) {
            return Err(LineError::Setting {
                key: format!("{section}.baud"),
                reason: format!("{} is outside 300..=4000000 bits/s", self.baud),
            });
        }
        if !(1..=2).contains(&self.stop_bits) {
            return Err(LineError::Setting {
                key: format!("{section}.stop_bits"),
                reason: format!("{} is not 1 or 2", self.stop_bits),
            });
        }
        if let Some(s) = self.inter_frame_silence_s {
            if !(s.is_finite() && s > 0.0 && s < 1.0) {
                return Err(LineError::Setting {
                    key: format!("{section}.inter_frame_silence_s"),
                    reason: format!("{s} is not a duration in (0, 1) s"),
                });
            }
        }
        Ok(())
    }

    /// Bits on the wire per character: start, 8 data bits, parity, stop bits.
    pub fn bits_per_char(&self) -> u32 {
        1 + 8 + u32::from(self.parity != Parity::None) + u32::from(self.stop_bits)
    }

    /// The line's timing.
    pub fn timing(&self) -> LineTiming {
        let char_s = f64::from(self.bits_per_char()) / f64::from(self.baud);
        let (t15, t35) = if self.baud > 19_200 {
            (750e-6, 1.75e-3)
        } else {
            (1.5 * char_s, 3.5 * char_s)
        };
        LineTiming {
            char_s,
            t15_s: t15,
            t35_s: self.inter_frame_silence_s.unwrap_or(t35),
        }
    }

    fn serialport_parity(&self) -> serialport::Parity {
        match self.parity {
            Parity::None => serialport::Parity::None,
            Parity::Even => serialport::Parity::Even,
            Parity::Odd => serialport::Parity::Odd,
        }
    }

    fn serialport_stop_bits(&self) -> serialport::StopBits {
        if self.stop_bits == 2 {
            serialport::StopBits::Two
        } else {
            serialport::StopBits::One
        }
    }

    /// Applies the settings to an open port (used on the emulator's pty master side too).
    pub fn apply(&self, port: &mut dyn serialport::SerialPort) -> Result<(), LineError> {
        let map = |e: serialport::Error| LineError::Configure(e.to_string());
        port.set_baud_rate(self.baud).map_err(map)?;
        port.set_parity(self.serialport_parity()).map_err(map)?;
        port.set_stop_bits(self.serialport_stop_bits())
            .map_err(map)?;
        port.set_data_bits(serialport::DataBits::Eight)
            .map_err(map)?;
        port.set_flow_control(serialport::FlowControl::None)
            .map_err(map)?;
        Ok(())
    }
}

/// Modbus RTU timing of a line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineTiming {
    /// Time one character takes on the wire.
    pub char_s: f64,
    /// Longest gap allowed inside a frame.
    pub t15_s: f64,
    /// Shortest silence between frames.
    pub t35_s: f64,
}

impl LineTiming {
    /// Time `bytes` characters take on the wire.
    pub fn wire_s(&self, bytes: usize) -> f64 {
        self.char_s * bytes as f64
    }

    /// [`Self::wire_s`] as a Duration.
    pub fn wire(&self, bytes: usize) -> Duration {
        Duration::from_secs_f64(self.wire_s(bytes))
    }

    /// The inter-frame silence as a Duration.
    pub fn t35(&self) -> Duration {
        Duration::from_secs_f64(self.t35_s)
    }

    /// The shortest time `traffic` can take on this line: its bytes on the wire plus the
    /// 3.5-character silence after every frame (no turnaround, no host delay). A control
    /// period shorter than this cannot fit one bus cycle.
    pub fn shortest_cycle_s(&self, traffic: crate::registers::StepTraffic) -> f64 {
        self.wire_s(traffic.bytes) + traffic.frames as f64 * self.t35_s
    }
}

/// Waits until `fd` has input or `timeout` passed; never allocates (serialport's own read
/// timeout builds a boxed `io::Error`, which the bus master's step must not do).
/// Returns true when input is ready.
pub fn wait_readable(fd: std::os::fd::RawFd, timeout: Duration) -> std::io::Result<bool> {
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
    };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask.
    let r = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
    if r < 0 {
        let e = std::io::Error::last_os_error();
        if e.kind() == std::io::ErrorKind::Interrupted {
            return Ok(false);
        }
        return Err(e);
    }
    if r > 0 && pfd.revents & (libc::POLLERR | libc::POLLNVAL) != 0 {
        return Err(std::io::Error::from(std::io::ErrorKind::BrokenPipe));
    }
    Ok(r > 0 && pfd.revents & (libc::POLLIN | libc::POLLHUP) != 0)
}

/// Opens a serial device (a real port or a pseudo-terminal's slave side) in raw mode with
/// the given settings.
pub fn open(device: &str, line: &LineSettings) -> Result<serialport::TTYPort, LineError> {
    let builder = serialport::new(device, line.baud)
        .parity(line.serialport_parity())
        .stop_bits(line.serialport_stop_bits())
        .data_bits(serialport::DataBits::Eight)
        .flow_control(serialport::FlowControl::None)
        .timeout(Duration::from_millis(100));
    serialport::TTYPort::open(&builder).map_err(|e| LineError::Open {
        device: device.to_string(),
        reason: e.to_string(),
    })
}

/// A pseudo-terminal pair: the emulator keeps `master` (and holds `slave` open so the line
/// never hangs up), a bus master opens `slave_path`.
pub struct PtyPair {
    pub master: serialport::TTYPort,
    pub slave: serialport::TTYPort,
    pub slave_path: String,
}

/// Creates a pseudo-terminal pair in raw mode (posix_openpt, grantpt, unlockpt, cfmakeraw).
pub fn pty_pair(line: &LineSettings) -> Result<PtyPair, LineError> {
    let (master, slave) = serialport::TTYPort::pair().map_err(|e| LineError::Pty(e.to_string()))?;
    // The kernel ignores baud and parity on a pty (timing is emulated), and the line is left
    // in plain raw mode: whoever opens the slave side sets its own settings (setting them
    // here with Linux's termios2 would leave flags that some clients, pyserial among them,
    // cannot read back).
    let _ = line;
    let slave_path = serialport::SerialPort::name(&slave)
        .ok_or_else(|| LineError::Pty("the pseudo-terminal has no slave path".into()))?;
    Ok(PtyPair {
        master,
        slave,
        slave_path,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modbus_silences() {
        let t = LineSettings::default().timing();
        assert_eq!(LineSettings::default().bits_per_char(), 11);
        assert!((t.char_s - 11.0 / 115_200.0).abs() < 1e-12);
        assert_eq!(t.t35_s, 1.75e-3);
        let slow = LineSettings {
            baud: 9600,
            ..Default::default()
        }
        .timing();
        assert!((slow.t35_s - 3.5 * 11.0 / 9600.0).abs() < 1e-12);
    }

    #[test]
    fn bad_settings_name_the_key() {
        let bad = LineSettings {
            stop_bits: 3,
            ..Default::default()
        };
        let e = bad.validate("bus").unwrap_err().to_string();
        assert!(e.contains("bus.stop_bits"), "{e}");
    }
}
