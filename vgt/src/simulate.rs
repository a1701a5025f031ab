//! `vgt simulate`: a scenario run offline, controller and plant in one process.

use controller::offline::{simulate, Summary};
use controller::record::Recorder;
use controller::scenario::Scenario;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::process::ExitCode;

pub fn run(
    scenario: &str,
    rig_path: Option<&Path>,
    record: Option<&Path>,
    every: usize,
) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let rig = controller::rig::Rig::load_or_default(rig_path)?;
    let scenario = Scenario::load(scenario, &rig)?;
    let mut recorder = match record {
        Some(path) => {
            let file =
                File::create(path).map_err(|e| format!("cannot create {}: {e}", path.display()))?;
            Some(Recorder::new(BufWriter::new(file), rig.bays)?)
        }
        None => None,
    };
    let mut write_error = None;
    let started = std::time::Instant::now();
    let summary = simulate(&rig, &scenario, every, |row| {
        if let Some(r) = recorder.as_mut() {
            if let Err(e) = r.write(row) {
                write_error.get_or_insert(e);
            }
        }
    })?;
    if let Some(e) = write_error {
        return Err(format!("writing the log: {e}").into());
    }
    if let Some(r) = recorder {
        r.finish()?;
    }
    print_summary(&scenario.name, &summary, started.elapsed().as_secs_f64());
    Ok(if summary.outcome.is_success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The run's summary as an operator reads it (also used by `vgt launch`).
pub fn print_summary(name: &str, s: &Summary, wall_s: f64) {
    println!("scenario {name}: {}", s.outcome.as_str());
    println!(
        "  steps {} ({:.1} s simulated, {:.2} s wall)",
        s.steps, s.simulated_s, wall_s
    );
    println!(
        "  final error: position {:.3} mm, angle {:.4} deg",
        s.position_error_m * 1e3,
        s.angle_error_rad.to_degrees()
    );
    println!(
        "  tightest stroke margin {:.2} mm",
        s.tightest_stroke_margin_m * 1e3
    );
    println!(
        "  fastest actuator {:.3} mm/s",
        s.fastest_rate_m_per_s * 1e3
    );
    println!("  smallest singular value met {:.4e}", s.smallest_sigma);
    println!(
        "  largest momentum residual {:.3e} (relative)",
        s.momentum_residual
    );
}
