//! The offline run: the controller and the true free-floating plant in one loop, no IPC,
//! as fast as the CPU allows. The plant executes each step's rates exactly; the controller
//! sees the plant's lengths, as it would see the encoders. The plant is the run's truth:
//! "docked" stands only when the plant is inside the tolerance ([`crate::judge`]).

use crate::audit::Auditor;
use crate::control::{Command, ControlError, Controller, Outcome};
use crate::judge::{Errors, Estimate, Gap, Judge, PlanePose, Truth};
use crate::model::plant::Plant;
use crate::record::Row;
use crate::rig::Rig;
use crate::scenario::Scenario;
use nalgebra::Vector3;

/// What a finished run reports: the controller's estimate and, where the run has one, the
/// truth ([`crate::judge`]), printed the same way for an offline and a launched run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// How the run ended ([`Outcome::Timeout`] until it does), judged by the truth where
    /// there is one ([`Judge::outcome`]).
    pub outcome: Outcome,
    /// Steps the plant executed (the final, finishing step is planned but not executed).
    pub steps: u64,
    /// Simulated time at the finishing step, s.
    pub simulated_s: f64,
    /// The controller's estimate of its errors at the last step (largest over the
    /// scenario's ports).
    pub estimate: Errors,
    /// The truth's errors at the last step; `None` on real drives (no truth).
    pub truth: Option<Errors>,
    /// Largest gap between the model's docking plane and the truth's over the run.
    pub gap: Option<Gap>,
    /// The scenario's stated model-vs-truth bound, measured on the rig emulator
    /// (`final_docking.model_gap_m`): what a run without a truth can say of its model.
    pub gap_bound_m: Option<f64>,
    /// Smallest distance of any actuator from its nearer soft limit over the run, m.
    pub tightest_stroke_margin_m: f64,
    /// Smallest σ_min of the main task's generalized Jacobian (actuator rates) met in
    /// stage 2; infinite when stage 2 never ran.
    pub smallest_sigma: f64,
    /// Largest |rate| commanded, m/s.
    pub fastest_rate_m_per_s: f64,
    /// Largest true travel of an actuator over one step per control period, m/s (the
    /// truth's, where there is one).
    pub fastest_true_m_per_s: Option<f64>,
    /// Largest momentum residual of the plant's node trajectory (relative, P and L).
    pub momentum_residual: f64,
}

impl Summary {
    /// Before the first step: nothing met yet, no outcome yet (a run cut short times out).
    pub fn start(scenario: &Scenario) -> Self {
        Summary {
            outcome: Outcome::Timeout,
            steps: 0,
            simulated_s: 0.0,
            estimate: Errors::UNKNOWN,
            truth: None,
            gap: None,
            gap_bound_m: scenario.final_docking.map(|f| f.model_gap_m),
            tightest_stroke_margin_m: f64::INFINITY,
            smallest_sigma: f64::INFINITY,
            fastest_rate_m_per_s: 0.0,
            fastest_true_m_per_s: None,
            momentum_residual: 0.0,
        }
    }

    /// Takes the judge's figures, and the outcome the controller reported judged by the
    /// truth.
    pub fn judged(&mut self, judge: &Judge, by_estimate: Outcome) {
        self.outcome = judge.outcome(by_estimate);
        self.estimate = judge.estimate;
        self.truth = judge.truth;
        self.gap = judge.gap;
        self.fastest_true_m_per_s = judge.fastest_true_m_per_s;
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
}

/// The controller's estimate of the step it just planned: its errors and its docking
/// plane.
pub fn estimate(controller: &Controller, cmd: &Command) -> Estimate {
    let chain = controller.model().chain();
    let n = chain.bays();
    Estimate {
        errors: Errors {
            position_m: cmd.position_error_m,
            angle_rad: cmd.angle_error_rad,
        },
        docking_plane: controller.scenario().docking_port.map(|_| PlanePose {
            centroid: *chain.plane_origin(n),
            normal: chain.outward_normal(n),
        }),
    }
}

/// The row a step logs (with the judge's truth of the step).
pub fn row<'a>(
    t_s: f64,
    cmd: &'a Command,
    lengths: &'a [f64],
    nodes: &'a [Vector3<f64>],
    scenario: &Scenario,
    judge: &Judge,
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
        truth_t_s: Some(t_s),
        truth: judge.truth,
        model_gap_m: judge.step_gap.map(|g| g.position_m),
    }
}

/// Runs `scenario` to its end. `record(row)` is called for every `every`-th step and the
/// last one.
pub fn simulate(
    rig: &Rig,
    scenario: &Scenario,
    every: usize,
    record: impl FnMut(&Row),
) -> Result<Summary, ControlError> {
    simulate_against(rig, rig, scenario, every, record)
}

/// [`simulate`] with the truth built from another rig file than the controller's model
/// (`plant_rig`: the same bays and stroke, other masses, say): what a model error does to
/// a run, and whether the summary says so.
pub fn simulate_against(
    rig: &Rig,
    plant_rig: &Rig,
    scenario: &Scenario,
    every: usize,
    mut record: impl FnMut(&Row),
) -> Result<Summary, ControlError> {
    let lengths = vec![scenario.start_length_m; rig.actuator_count()];
    let mut plant = Plant::new(&plant_rig.model(), &lengths)?;
    let mut controller = Controller::new(rig, scenario, &lengths)?;
    let mut auditor = Auditor::new(&plant_rig.model().mass);
    let mut judge = Judge::new(rig, scenario);
    let period = rig.control.period_s;
    let mut summary = Summary::start(scenario);
    let mut next = vec![0.0; lengths.len()];
    loop {
        let t = summary.steps as f64 * period;
        let cmd = controller.step(plant.lengths())?;
        account(&mut summary, rig, plant.lengths(), &cmd);
        auditor.push(t, plant.nodes());
        let truth = Truth {
            t_s: t,
            nodes: plant.nodes(),
        };
        judge.push(
            summary.steps,
            Some(&estimate(&controller, &cmd)),
            Some(truth),
        );
        if summary.steps.is_multiple_of(every.max(1) as u64) || cmd.finished.is_some() {
            record(&row(
                t,
                &cmd,
                plant.lengths(),
                plant.nodes(),
                scenario,
                &judge,
            ));
        }
        if let Some(outcome) = cmd.finished {
            summary.judged(&judge, outcome);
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
