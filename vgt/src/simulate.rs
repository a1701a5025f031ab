//! `vgt simulate`: a scenario run offline, controller and plant in one process.

use crate::runlog::{self, RigSource};
use controller::control::Outcome;
use controller::judge::Errors;
use controller::offline::{simulate_against, Summary};
use controller::scenario::Scenario;
use std::path::Path;
use std::process::ExitCode;

pub fn run(
    scenario_arg: &str,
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
                truth: runlog::truth(
                    "the offline plant (RK4)",
                    plant_rig_path
                        .map(|p| RigSource::of(Some(p)))
                        .transpose()?
                        .as_ref(),
                ),
            };
            Some(runlog::create(path, rig.bays, &meta)?)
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
    print_summary(
        &scenario.name,
        &outcome_text(summary.outcome),
        &summary,
        started.elapsed().as_secs_f64(),
    );
    Ok(if summary.outcome.is_success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// How a run ended, as the summary's first line says it.
pub fn outcome_text(o: Outcome) -> String {
    match o {
        Outcome::NotDocked => "not docked (the controller's estimate docked, the truth is \
                               outside the tolerance)"
            .into(),
        o => o.as_str().into(),
    }
}

/// The run's summary as an operator reads it (also used by `vgt launch`, which says how the
/// run ended itself): the controller's estimate and the truth side by side, "docked" only
/// when the truth is inside the tolerance. A figure nothing measured is printed `n/a`, never
/// NaN.
pub fn print_summary(name: &str, outcome: &str, s: &Summary, wall_s: f64) {
    println!("scenario {name}: {outcome}");
    println!(
        "  steps {} ({:.1} s simulated, {:.2} s wall)",
        s.steps, s.simulated_s, wall_s
    );
    let errors = |e: &Errors| {
        format!(
            "position {} mm, angle {} deg",
            fixed(e.position_m * 1e3, 3),
            fixed(e.angle_rad.to_degrees(), 4)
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
        "  tightest stroke margin {} mm",
        fixed(s.tightest_stroke_margin_m * 1e3, 2)
    );
    match s.fastest_true_m_per_s {
        Some(v) => println!(
            "  fastest actuator {} mm/s in the truth (per control step; {} mm/s commanded)",
            fixed(v * 1e3, 3),
            fixed(s.fastest_rate_m_per_s * 1e3, 3)
        ),
        None => println!(
            "  fastest actuator {} mm/s commanded",
            fixed(s.fastest_rate_m_per_s * 1e3, 3)
        ),
    }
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
