//! The run as the launcher sees it from the streams: one log row per actuator state (with
//! the supervisor's verdict for that step and the emulator's true nodes), the summary's
//! figures, and what the progress line shows.

use controller::audit::Auditor;
use controller::control::Outcome;
use controller::offline::Summary;
use controller::record::{Row, VERDICT_NONE};
use controller::rig::Rig;
use controller::scenario::Scenario;
use nalgebra::Vector3;
use shared_types::{
    ActuatorState, GroundTruth, JointRates, ScenarioStage, SupervisorStatus, Verdict,
};

/// Verdicts and commands are kept for the last few steps, by step modulo this.
const SLOTS: usize = 64;

/// Rows written, by their verdict (index: the contract's code, 0 none).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RowCounts {
    /// Rows in all.
    pub rows: u64,
    /// Rows by verdict code: none, approved, scaled, held, emergency stop.
    pub by_verdict: [u64; 5],
}

/// The launcher's view of the run.
pub struct Watch {
    rig: Rig,
    scenario: Scenario,
    auditor: Auditor,
    truth: Option<GroundTruth>,
    rates: [Option<JointRates>; SLOTS],
    verdicts: [Option<Verdict>; SLOTS],
    last_rates: Option<JointRates>,
    nodes: Vec<Vector3<f64>>,
    lengths: Vec<f64>,
    rates_now: Vec<f64>,
    /// The supervisor's newest status.
    pub status: Option<SupervisorStatus>,
    /// The summary's figures so far.
    pub summary: Summary,
    /// How the scenario ended, once it did.
    pub finished: Option<Outcome>,
    /// Largest distance of the simulator's docking plane from the emulator's.
    pub model_truth_gap_m: f64,
    /// The newest actuator state's step.
    pub last_step: Option<u64>,
    /// Steps the run had made before the proxy last restarted (a restarted proxy counts
    /// from 0 again; the log's time goes on).
    step_offset: u64,
    /// Rows written so far.
    pub counts: RowCounts,
}

/// One log row's owned values.
pub struct StepRow {
    t_s: f64,
    stage: u8,
    pos_err_m: f64,
    angle_err_rad: f64,
    sigma_min: f64,
    sigma_min_fixed: f64,
    manipulability: f64,
    verdict: u8,
    reasons: u32,
}

/// `f64::MAX` stands for "no value" in the contract (stage 1 has no Jacobian): infinite.
fn unbounded(v: f64) -> f64 {
    if v == f64::MAX {
        f64::INFINITY
    } else {
        v
    }
}

impl StepRow {
    /// The row, borrowing the arrays from `w`.
    pub fn as_row<'a>(&self, w: &'a Watch) -> Row<'a> {
        Row {
            t_s: self.t_s,
            stage: self.stage,
            lengths_m: &w.lengths,
            rates_m_per_s: &w.rates_now,
            nodes_m: &w.nodes,
            port: w.scenario.docking_port.map(|p| {
                let port = p.port();
                (port.centre, port.axis())
            }),
            pos_err_m: self.pos_err_m,
            angle_err_rad: self.angle_err_rad,
            sigma_min: self.sigma_min,
            sigma_min_fixed: self.sigma_min_fixed,
            manipulability: self.manipulability,
            speed_scale: 1.0,
            locked_joints: 0,
            clearance_m: f64::INFINITY,
            verdict: self.verdict,
            reasons: self.reasons,
        }
    }
}

impl Watch {
    pub fn new(rig: &Rig, scenario: &Scenario) -> Self {
        Self {
            rig: rig.clone(),
            scenario: scenario.clone(),
            auditor: Auditor::new(&rig.model().mass),
            truth: None,
            rates: [None; SLOTS],
            verdicts: [None; SLOTS],
            last_rates: None,
            // Not measured until the emulator's first truth (never on real drives).
            nodes: vec![Vector3::repeat(f64::NAN); 3 * (2 * rig.bays + 1)],
            lengths: vec![0.0; rig.actuator_count()],
            rates_now: vec![0.0; rig.actuator_count()],
            status: None,
            summary: Summary::start(),
            finished: None,
            model_truth_gap_m: 0.0,
            last_step: None,
            step_offset: 0,
            counts: RowCounts::default(),
        }
    }

    pub fn rates(&mut self, r: &JointRates) {
        self.summary.smallest_sigma = self.summary.smallest_sigma.min(unbounded(r.sigma_min_task));
        match r.stage() {
            Ok(ScenarioStage::Docked) => self.finished = self.finished.or(Some(Outcome::Docked)),
            Ok(ScenarioStage::Aborted) => {
                self.finished = self.finished.or(Some(Outcome::Unreachable))
            }
            _ => {}
        }
        self.rates[(r.header.step % SLOTS as u64) as usize] = Some(*r);
        self.last_rates = Some(*r);
    }

    pub fn verdict(&mut self, v: &Verdict) {
        self.verdicts[(v.header.step % SLOTS as u64) as usize] = Some(*v);
    }

    pub fn truth(&mut self, t: &GroundTruth) {
        for (n, p) in self.nodes.iter_mut().zip(t.nodes()) {
            *n = Vector3::new(p[0], p[1], p[2]);
        }
        self.auditor.push(t.time_s, &self.nodes);
        self.truth = Some(*t);
    }

    /// A slot's value if it is for step `k`.
    fn of_step<T: shared_types::Payload>(slots: &[Option<T>; SLOTS], k: u64) -> Option<T> {
        slots[(k % SLOTS as u64) as usize].filter(|v| v.header().step == k)
    }

    /// A new actuator state: the step's row, with the newest truth.
    pub fn state(&mut self, s: &ActuatorState) -> StepRow {
        let k = s.header.step;
        if let Some(last) = self.last_step.filter(|last| k < *last) {
            // A restarted proxy: its steps start again; the run's time does not.
            self.step_offset += last + 1;
        }
        self.last_step = Some(k);
        let t_s = (k + self.step_offset) as f64 * self.rig.control.period_s;
        let n = self.lengths.len();
        self.lengths.copy_from_slice(&s.lengths()[..n]);
        let (lo, hi) = (
            self.rig.actuator.soft_min_length_m,
            self.rig.actuator.soft_max_length_m,
        );
        for l in &self.lengths {
            self.summary.tightest_stroke_margin_m = self
                .summary
                .tightest_stroke_margin_m
                .min((l - lo).min(hi - l));
        }
        let verdict = Self::of_step(&self.verdicts, k);
        // The rates the proxy says it released in this step (zero when it held): what ran,
        // whatever verdicts were published (command authority, docs/ipc.md).
        for (r, e) in self.rates_now.iter_mut().zip(s.executed_rates()) {
            *r = *e;
            self.summary.fastest_rate_m_per_s = self.summary.fastest_rate_m_per_s.max(r.abs());
        }
        self.summary.steps = k + self.step_offset;
        self.summary.simulated_s = t_s;
        let rates = Self::of_step(&self.rates, k).or(self.last_rates);
        let model = rates.map(|r| {
            let e = r.task_error;
            (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
        });
        let (pos, ang) = match self.truth_errors() {
            Some((pos, ang)) => {
                if let Some(m) = model {
                    self.model_truth_gap_m = self.model_truth_gap_m.max((m - pos).abs());
                }
                (pos, ang)
            }
            None => (f64::NAN, f64::NAN),
        };
        self.summary.position_error_m = pos;
        self.summary.angle_error_rad = ang;
        let code = verdict.map_or(VERDICT_NONE, |v| v.kind as u8);
        self.counts.rows += 1;
        self.counts.by_verdict[usize::from(code).min(4)] += 1;
        StepRow {
            t_s,
            stage: rates.map_or(controller::record::STAGE_IDLE, |r| r.stage as u8),
            pos_err_m: pos,
            angle_err_rad: ang,
            sigma_min: rates.map_or(f64::INFINITY, |r| unbounded(r.sigma_min_task)),
            sigma_min_fixed: rates.map_or(f64::INFINITY, |r| unbounded(r.sigma_min_jd)),
            manipulability: rates.map_or(f64::NAN, |r| r.manipulability),
            verdict: code,
            reasons: verdict.map_or(0, |v| v.reasons),
        }
    }

    /// The docking plane's true errors against its port, from the emulator's nodes.
    fn truth_errors(&self) -> Option<(f64, f64)> {
        let (Some(spec), Some(_)) = (self.scenario.docking_port, self.truth) else {
            return None;
        };
        let p = 2 * self.rig.bays;
        let (a, b, c) = (
            self.nodes[3 * p],
            self.nodes[3 * p + 1],
            self.nodes[3 * p + 2],
        );
        let centroid = (a + b + c) / 3.0;
        let normal = (b - a).cross(&(c - a)).normalize();
        let s = spec.port().state(&centroid, &normal);
        Some((s.position_error_m, s.angle_error_rad))
    }

    /// The newest command's stage and the simulator's docking error, m.
    pub fn stage_and_model_error(&self) -> (Option<ScenarioStage>, f64) {
        match &self.last_rates {
            Some(r) => {
                let e = r.task_error;
                (
                    r.stage().ok(),
                    (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt(),
                )
            }
            None => (None, f64::NAN),
        }
    }

    /// The summary so far (the outcome: timeout until the scenario ended).
    pub fn summary(&mut self) -> Summary {
        let a = self.auditor.result();
        self.summary.momentum_residual = if self.truth.is_some() {
            a.p_residual.max(a.l_residual)
        } else {
            f64::NAN
        };
        self.summary.outcome = self.finished.unwrap_or(Outcome::Timeout);
        self.summary
    }
}
