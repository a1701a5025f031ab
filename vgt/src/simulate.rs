//! `vgt simulate`: a scenario run offline, controller and plant in one process.

use crate::runlog::{self, RigSource};
use controller::offline::{simulate, Summary};
use controller::scenario::Scenario;
use std::path::Path;
use std::process::ExitCode;

pub fn run(
    scenario_arg: &str,
    rig_path: Option<&Path>,
    record: Option<&Path>,
    every: usize,
) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let rig = controller::rig::Rig::load_or_default(rig_path)?;
    let scenario = Scenario::load(scenario_arg, &rig)?;
    let mut recorder = match record {
        Some(path) => {
            let source = RigSource::of(rig_path)?;
            let meta = runlog::Meta {
                writer: "vgt simulate",
                scenario: &scenario.name,
                scenario_source: scenario_arg,
                rig: &source,
                period_s: rig.control.period_s,
                time_scale: None,
                launch: None,
                started_unix_ns: runlog::unix_now_ns(),
            };
            Some(runlog::create(path, rig.bays, &meta)?)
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
    print_summary(
        &scenario.name,
        summary.outcome.as_str(),
        &summary,
        started.elapsed().as_secs_f64(),
    );
    Ok(if summary.outcome.is_success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The run's summary as an operator reads it (also used by `vgt launch`, which says how the
/// run ended itself). A figure nothing measured is printed `n/a`, never NaN.
pub fn print_summary(name: &str, outcome: &str, s: &Summary, wall_s: f64) {
    println!("scenario {name}: {outcome}");
    println!(
        "  steps {} ({:.1} s simulated, {:.2} s wall)",
        s.steps, s.simulated_s, wall_s
    );
    println!(
        "  final error: position {} mm, angle {} deg",
        fixed(s.position_error_m * 1e3, 3),
        fixed(s.angle_error_rad.to_degrees(), 4)
    );
    println!(
        "  tightest stroke margin {} mm",
        fixed(s.tightest_stroke_margin_m * 1e3, 2)
    );
    println!(
        "  fastest actuator {} mm/s",
        fixed(s.fastest_rate_m_per_s * 1e3, 3)
    );
    println!(
        "  smallest singular value met {}",
        finite(s.smallest_sigma).map_or("n/a".into(), |v| format!("{v:.4e}"))
    );
    println!(
        "  largest momentum residual {} (relative)",
        finite(s.momentum_residual).map_or("n/a".into(), |v| format!("{v:.3e}"))
    );
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// `v` with `decimals` decimals, or `n/a` when it is not a number (nothing measured it).
pub fn fixed(v: f64, decimals: usize) -> String {
    finite(v).map_or("n/a".into(), |v| format!("{v:.decimals$}"))
}
