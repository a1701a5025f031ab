//! The launcher's inputs, checked before anything starts (no process, no bus, no shared
//! memory touched): the time scale against the bus cycle the line allows, and a real bus
//! device that opens. Every refusal names the flag or device and says why.

use bus_protocol::line::{self, LineSettings};
use bus_protocol::registers::{step_traffic, units_for};
use std::time::Duration;

/// The line speed, checked, as the proxy and the emulator will run it (8N2).
pub fn line(baud: u32) -> Result<LineSettings, String> {
    let line = LineSettings {
        baud,
        ..LineSettings::default()
    };
    line.validate("--baud")
        .map_err(|e| format!("--baud {baud}: {e}"))?;
    Ok(line)
}

/// The wall period of `rig_period_s` at `scale`, refused when the scale is not a finite
/// positive number or the period is shorter than one bus cycle of `axes` axes on `line` can
/// ever be: then no step could be executed in its period (every step would overrun).
pub fn wall_period(
    rig_period_s: f64,
    scale: f64,
    line: &LineSettings,
    axes: usize,
) -> Result<Duration, String> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(format!("--time-scale {scale}: must be a finite number > 0"));
    }
    let traffic = step_traffic(units_for(axes));
    let cycle_s = line.timing().shortest_cycle_s(traffic);
    let wall_s = rig_period_s / scale;
    if wall_s < cycle_s {
        return Err(format!(
            "--time-scale {scale}: the wall period {:.1} ms (the rig's {} s / {scale}) is shorter than the shortest bus cycle {:.1} ms at {} baud ({} bytes and {} frames per step, docs/bus.md); use --time-scale {:.2} or less",
            wall_s * 1e3,
            rig_period_s,
            cycle_s * 1e3,
            line.baud,
            traffic.bytes,
            traffic.frames,
            (rig_period_s / cycle_s * 100.0).floor() / 100.0
        ));
    }
    startup::wall_period(rig_period_s, scale).map_err(|e| e.to_string())
}

/// Opens and closes the real bus `device` with `line`: a device that does not open is
/// refused before any process starts.
pub fn device(device: &str, line: &LineSettings) -> Result<(), String> {
    line::open(device, line)
        .map(drop)
        .map_err(|e| format!("--bus {device}: cannot open the bus: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_period_shorter_than_the_bus_cycle_is_refused_with_both_figures() {
        let l = line(1_000_000).unwrap();
        // 0.25 s / 20 = 12.5 ms against the step's shortest cycle at 1 Mbaud.
        let cycle_s = l.timing().shortest_cycle_s(step_traffic(units_for(12)));
        assert!(cycle_s > 0.0125, "{cycle_s}");
        let e = wall_period(0.25, 20.0, &l, 12).unwrap_err();
        let cycle = format!("{:.1} ms", cycle_s * 1e3);
        assert!(e.contains("12.5 ms") && e.contains(&cycle), "{e}");
        let advice = format!(
            "--time-scale {:.2} or less",
            (0.25 / cycle_s * 100.0).floor() / 100.0
        );
        assert!(e.contains(&advice), "{e}");
        assert_eq!(
            wall_period(0.25, 3.5, &l, 12).unwrap(),
            Duration::from_nanos(71_428_571)
        );
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = wall_period(0.25, bad, &l, 12).unwrap_err();
            assert!(e.contains("finite number > 0"), "{e}");
        }
        assert!(line(12).unwrap_err().contains("--baud"));
    }
}
