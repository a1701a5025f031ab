//! `vgt simulate`: a scenario run offline, controller and plant in one process.

use controller::control::Outcome;
use controller::judge::Errors;
use controller::offline::{simulate_against, Summary};
use controller::record::Recorder;
use controller::scenario::Scenario;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::process::ExitCode;

pub fn run(
    scenario: &str,
    rig_path: Option<&Path>,
    plant_rig_path: Option<&Path>,
    record: Option<&Path>,
    every: usize,
) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let rig = controller::rig::Rig::load_or_default(rig_path)?;
    let plant_rig = match plant_rig_path {
        Some(p) => controller::rig::Rig::load(p)?,
        None => rig.clone(),
    };
    if plant_rig.bays != rig.bays {
        return Err("--plant-rig: the structure must have as many bays as --rig".into());
    }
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
    let summary = simulate_against(&rig, &plant_rig, &scenario, every, |row| {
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

/// The run's summary as an operator reads it (also used by `vgt launch`): the controller's
/// estimate and the truth side by side, "docked" only when the truth is inside the
/// tolerance.
pub fn print_summary(name: &str, s: &Summary, wall_s: f64) {
    match s.outcome {
        Outcome::NotDocked => println!(
            "scenario {name}: not docked (the controller's estimate docked, the truth is \
             outside the tolerance)"
        ),
        o => println!("scenario {name}: {}", o.as_str()),
    }
    println!(
        "  steps {} ({:.1} s simulated, {:.2} s wall)",
        s.steps, s.simulated_s, wall_s
    );
    let errors = |e: &Errors| {
        format!(
            "position {:.3} mm, angle {:.4} deg",
            e.position_m * 1e3,
            e.angle_rad.to_degrees()
        )
    };
    println!("  final error, estimate: {}", errors(&s.estimate));
    match (&s.truth, s.gap_bound_m) {
        (Some(t), _) => println!("  final error, truth:    {}", errors(t)),
        (None, Some(b)) => println!(
            "  final error, truth:    none (real drives); the model's gap to the truth \
             measured on the rig emulator for this scenario: {:.3} mm",
            b * 1e3
        ),
        (None, None) => println!("  final error, truth:    none (real drives)"),
    }
    if let Some(g) = s.gap {
        println!(
            "  model vs truth: docking plane {:.4} mm apart at most ({:.4} deg)",
            g.position_m * 1e3,
            g.angle_rad.to_degrees()
        );
    }
    println!(
        "  tightest stroke margin {:.2} mm",
        s.tightest_stroke_margin_m * 1e3
    );
    match s.fastest_true_m_per_s {
        Some(v) => println!(
            "  fastest actuator {:.3} mm/s in the truth (per control step; {:.3} mm/s commanded)",
            v * 1e3,
            s.fastest_rate_m_per_s * 1e3
        ),
        None => println!(
            "  fastest actuator {:.3} mm/s commanded",
            s.fastest_rate_m_per_s * 1e3
        ),
    }
    println!("  smallest singular value met {:.4e}", s.smallest_sigma);
    println!(
        "  largest momentum residual {:.3e} (relative)",
        s.momentum_residual
    );
}
