//! The offline run: the controller and the true free-floating plant in one loop, no IPC,
//! as fast as the CPU allows. The plant executes each step's rates exactly; the controller
//! sees the plant's lengths, as it would see the encoders.

use crate::audit::Auditor;
use crate::control::{Command, ControlError, Controller, Outcome};
use crate::model::plant::Plant;
use crate::record::Row;
use crate::rig::Rig;
use crate::scenario::Scenario;
use nalgebra::Vector3;

/// What a finished run reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// How the run ended ([`Outcome::Timeout`] until it does).
    pub outcome: Outcome,
    /// Steps the plant executed (the final, finishing step is planned but not executed).
    pub steps: u64,
    /// Simulated time at the finishing step, s.
    pub simulated_s: f64,
    /// Position error at the last step, m (largest over the scenario's ports).
    pub position_error_m: f64,
    /// Angle error at the last step, rad (largest over the scenario's ports).
    pub angle_error_rad: f64,
    /// Smallest distance of any actuator from its nearer soft limit over the run, m.
    pub tightest_stroke_margin_m: f64,
    /// Smallest σ_min of the main task's generalized Jacobian (actuator rates) met in
    /// stage 2; infinite when stage 2 never ran.
    pub smallest_sigma: f64,
    /// Largest |rate| commanded, m/s.
    pub fastest_rate_m_per_s: f64,
    /// Largest momentum residual of the plant's node trajectory (relative, P and L).
    pub momentum_residual: f64,
}

impl Summary {
    /// Before the first step: nothing met yet, no outcome yet (a run cut short times out).
    pub fn start() -> Self {
        Summary {
            outcome: Outcome::Timeout,
            steps: 0,
            simulated_s: 0.0,
            position_error_m: f64::NAN,
            angle_error_rad: f64::NAN,
            tightest_stroke_margin_m: f64::INFINITY,
            smallest_sigma: f64::INFINITY,
            fastest_rate_m_per_s: 0.0,
            momentum_residual: 0.0,
        }
    }
}

/// Folds one step into the run's summary figures.
pub fn account(summary: &mut Summary, rig: &Rig, lengths: &[f64], cmd: &Command) {
    let (lo, hi) = (
        rig.actuator.soft_min_length_m,
        rig.actuator.soft_max_length_m,
    );
    for l in lengths {
        summary.tightest_stroke_margin_m =
            summary.tightest_stroke_margin_m.min((l - lo).min(hi - l));
    }
    for r in &cmd.rates[..cmd.joints] {
        summary.fastest_rate_m_per_s = summary.fastest_rate_m_per_s.max(r.abs());
    }
    summary.smallest_sigma = summary.smallest_sigma.min(cmd.sigma_min);
    summary.position_error_m = cmd.position_error_m;
    summary.angle_error_rad = cmd.angle_error_rad;
}

/// The row a step logs.
pub fn row<'a>(
    t_s: f64,
    cmd: &'a Command,
    lengths: &'a [f64],
    nodes: &'a [Vector3<f64>],
    scenario: &Scenario,
) -> Row<'a> {
    Row {
        t_s,
        stage: crate::record::stage_code(cmd.stage, cmd.finished),
        lengths_m: lengths,
        rates_m_per_s: &cmd.rates[..cmd.joints],
        nodes_m: nodes,
        port: scenario.docking_port.map(|p| {
            let port = p.port();
            (port.centre, port.axis())
        }),
        pos_err_m: cmd.position_error_m,
        angle_err_rad: cmd.angle_error_rad,
        sigma_min: cmd.sigma_min,
        sigma_min_fixed: cmd.sigma_min_fixed,
        manipulability: cmd.manipulability,
        speed_scale: cmd.speed_scale,
        locked_joints: cmd.locked_joints,
        clearance_m: cmd.clearance_m,
        // The offline run has no supervisor.
        verdict: crate::record::VERDICT_NONE,
        reasons: 0,
    }
}

/// Runs `scenario` to its end. `record(row)` is called for every `every`-th step and the
/// last one.
pub fn simulate(
    rig: &Rig,
    scenario: &Scenario,
    every: usize,
    mut record: impl FnMut(&Row),
) -> Result<Summary, ControlError> {
    let lengths = vec![scenario.start_length_m; rig.actuator_count()];
    let mut plant = Plant::new(&rig.model(), &lengths)?;
    let mut controller = Controller::new(rig, scenario, &lengths)?;
    let mut auditor = Auditor::new(&rig.model().mass);
    let period = rig.control.period_s;
    let mut summary = Summary::start();
    let mut next = vec![0.0; lengths.len()];
    loop {
        let t = summary.steps as f64 * period;
        let cmd = controller.step(plant.lengths())?;
        account(&mut summary, rig, plant.lengths(), &cmd);
        auditor.push(t, plant.nodes());
        if summary.steps.is_multiple_of(every.max(1) as u64) || cmd.finished.is_some() {
            record(&row(t, &cmd, plant.lengths(), plant.nodes(), scenario));
        }
        if let Some(outcome) = cmd.finished {
            summary.outcome = outcome;
            summary.simulated_s = t;
            break;
        }
        for (n, (l, r)) in next.iter_mut().zip(plant.lengths().iter().zip(&cmd.rates)) {
            *n = l + r * period;
        }
        plant.advance_to(period, &next)?;
        summary.steps += 1;
    }
    let a = auditor.result();
    summary.momentum_residual = a.p_residual.max(a.l_residual);
    Ok(summary)
}
