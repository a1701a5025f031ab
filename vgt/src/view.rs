//! `vgt report`, `vgt monitor`, `vgt replay`: thin calls into the `run_view` crate, given what
//! the run log does not carry (the rig's limits, the scenario's obstacles, the momentum audit).

use controller::audit::Auditor;
use controller::rig::Rig;
use controller::scenario::Scenario;
use nalgebra::Vector3;
use run_view::{RigLimits, RunContext, Sphere};
use std::path::Path;
use std::process::ExitCode;

/// The rig's limits as run_view wants them.
pub fn limits(rig: &Rig) -> RigLimits {
    let s = &rig.supervisor;
    RigLimits {
        min_length_m: rig.actuator.min_length_m,
        soft_min_length_m: rig.actuator.soft_min_length_m,
        soft_max_length_m: rig.actuator.soft_max_length_m,
        mechanical_max_length_m: rig.actuator.mechanical_max_length_m,
        rated_speed_m_per_s: rig.rated_actuator_speed_m_per_s(),
        sigma_task_slow: s.sigma_task_slow,
        sigma_task_stop: s.sigma_task_stop,
        sigma_jd_slow: s.sigma_jd_slow,
        sigma_jd_stop: s.sigma_jd_stop,
        manipulability_slow: s.manipulability_slow,
        manipulability_stop: s.manipulability_stop,
        period_s: rig.control.period_s,
    }
}

/// The context of a run: the rig, the scenario's obstacles, the momentum audit
/// (`controller::audit`, one interval at a time).
fn context(rig: &Rig, scenario: Option<&Scenario>) -> RunContext {
    let mass = rig.model().mass;
    RunContext {
        limits: limits(rig),
        obstacles: scenario
            .map(|s| {
                s.obstacles
                    .iter()
                    .map(|o| Sphere {
                        centre_m: o.centre_m,
                        radius_m: o.radius_m,
                    })
                    .collect()
            })
            .unwrap_or_default(),
        momentum: Some(Box::new(move |t: &[f64], nodes: &[Vec<[f64; 3]>]| {
            let pts: Vec<Vec<Vector3<f64>>> = nodes
                .iter()
                .map(|r| r.iter().map(|p| Vector3::new(p[0], p[1], p[2])).collect())
                .collect();
            (1..t.len().min(pts.len()))
                .map(|i| {
                    let mut a = Auditor::new(&mass);
                    a.push(t[i - 1], &pts[i - 1]);
                    a.push(t[i], &pts[i]);
                    let r = a.result();
                    if r.intervals == 0 {
                        f64::NAN
                    } else {
                        r.p_residual.max(r.l_residual)
                    }
                })
                .collect()
        })),
    }
}

/// The scenario named by --scenario, else by the log's `# scenario:` line (if it loads).
fn scenario(log: &Path, name: Option<&str>, rig: &Rig) -> Result<Option<Scenario>, String> {
    if let Some(n) = name {
        return Scenario::load(n, rig).map(Some).map_err(|e| e.to_string());
    }
    let meta = run_view::log::read_metadata(log).map_err(|e| e.to_string())?;
    let named = meta
        .iter()
        .find(|(k, _)| k.eq_ignore_ascii_case("scenario"))
        .map(|(_, v)| v.clone());
    Ok(named.and_then(|n| match Scenario::load(&n, rig) {
        Ok(s) => Some(s),
        Err(e) => {
            tracing::warn!("the log's scenario {n:?} does not load ({e}): no obstacle drawn");
            None
        }
    }))
}

/// `vgt report`.
pub fn report(
    log: &Path,
    out: Option<&Path>,
    rig: Option<&Path>,
    scenario_name: Option<&str>,
) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let rig = controller::rig::Rig::load_or_default(rig)?;
    let scenario = scenario(log, scenario_name, &rig)?;
    let out = out.map_or_else(|| run_view::report::default_out(log), Path::to_path_buf);
    match run_view::report::run(log, &out, &context(&rig, scenario.as_ref())) {
        Ok(r) => {
            println!(
                "report of {} written: {} ({} figures)",
                log.display(),
                r.index().display(),
                r.figures.len()
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            eprintln!("vgt report: {e}");
            Ok(ExitCode::from(if e.is_bad_input() { 2 } else { 1 }))
        }
    }
}

/// `vgt monitor`.
pub fn monitor(
    prefix: Option<String>,
    domain: Option<String>,
    rig: Option<&Path>,
) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let rig = controller::rig::Rig::load_or_default(rig)?;
    // A bad prefix or domain is the monitor's to report, with its exit code.
    let last_run_file = shared_types::transport::IpcConfig::from_args(
        prefix.as_deref(),
        domain.as_deref(),
        std::time::Duration::from_secs(1),
    )
    .ok()
    .map(|c| crate::launch::lock::last_run_file(&c));
    let opts = run_view::monitor::MonitorOptions {
        prefix,
        domain,
        limits: limits(&rig),
        refresh: std::time::Duration::from_millis(100),
        last_run_file,
    };
    match run_view::monitor::run(&opts) {
        Ok(()) => Ok(ExitCode::SUCCESS),
        Err(e) => {
            eprintln!("vgt monitor: {e}");
            Ok(ExitCode::from(if e.is_bad_input() { 2 } else { 1 }))
        }
    }
}

/// `vgt replay`.
pub fn replay(
    log: &Path,
    speed: f64,
    prefix: Option<String>,
    domain: Option<String>,
    rig: Option<&Path>,
) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let rig = controller::rig::Rig::load_or_default(rig)?;
    let opts = run_view::replay::ReplayOptions {
        speed,
        prefix,
        domain,
        limits: limits(&rig),
    };
    match run_view::replay::run(log, &opts, &mut std::io::stdout().lock()) {
        Ok(_) => Ok(ExitCode::SUCCESS),
        Err(e) => {
            eprintln!("vgt replay: {e}");
            Ok(ExitCode::from(if e.is_bad_input() { 2 } else { 1 }))
        }
    }
}
