//! The run as the launcher sees it from the streams: one log row per actuator state (with
//! the supervisor's verdict for that step and the emulator's true nodes), completed by the
//! simulator's estimate of that step's start (it comes with the command planned from the
//! state) and judged against the truth ([`controller::judge`]); the summary's figures, and
//! what the progress line shows.

use controller::audit::Auditor;
use controller::control::ahead::LeadFloor;
use controller::control::Outcome;
use controller::judge::{Errors, Estimate, Judge, PlanePose, Truth};
use controller::offline::Summary;
use controller::record::{Row, VERDICT_NONE};
use controller::rig::Rig;
use controller::scenario::Scenario;
use nalgebra::Vector3;
use shared_types::{
    ActuatorState, GroundTruth, JointRates, ScenarioStage, SupervisorStatus, Verdict,
};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Verdicts and commands are kept for the last few steps, by step modulo this.
const SLOTS: usize = 64;
/// Truth samples kept for pairing with the states: more than come in the few periods a
/// launcher busy elsewhere lets pass.
const RECENT_TRUTHS: usize = 16;
/// A step whose estimate has not come within this many steps is logged without it.
const ESTIMATE_WAIT: usize = 4;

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
    /// The newest truth samples, oldest first: a step's row takes the one its release
    /// sampled, however many came since.
    recent_truths: VecDeque<GroundTruth>,
    /// The newest actuator state's stamp (monotonic ns).
    last_state_stamp_ns: Option<u64>,
    /// The last truth paired with a state: its emulated time and nodes, as sampled.
    last_truth: Option<(f64, Vec<Vector3<f64>>)>,
    /// The usual lead of the releases, as the simulator's one step ahead keeps it.
    leads: LeadFloor,
    rates: [Option<JointRates>; SLOTS],
    verdicts: [Option<Verdict>; SLOTS],
    last_rates: Option<JointRates>,
    /// Scratch for a truth's nodes.
    nodes: Vec<Vector3<f64>>,
    /// Steps seen in their actuator state whose estimate has not come yet: the simulator
    /// reports its model of a step's start with the command it plans from that state.
    pending: VecDeque<StepRow>,
    /// The step the simulator finished from, and when the launcher saw it: the run is over
    /// once the estimate of the step after it (the drives at rest) came, or a few periods
    /// later.
    finishing: Option<(u64, Instant)>,
    last_judged: Option<u64>,
    wall_period: Duration,
    /// The estimate judged against the emulator's truth.
    pub judge: Judge,
    /// The supervisor's newest status.
    pub status: Option<SupervisorStatus>,
    /// The summary's figures so far.
    pub summary: Summary,
    /// How the scenario ended by the controller's estimate, once it did ([`Watch::summary`]
    /// judges it by the truth).
    pub finished: Option<Outcome>,
    /// The newest actuator state's step.
    pub last_step: Option<u64>,
    /// Steps the run had made before the proxy last restarted (a restarted proxy counts
    /// from 0 again; the log's time goes on).
    step_offset: u64,
    /// Rows written so far.
    pub counts: RowCounts,
}

/// One log row's owned values: a step's actuator state, verdict and truth, then its
/// estimate.
pub struct StepRow {
    step: u64,
    t_s: f64,
    lengths: Vec<f64>,
    rates: Vec<f64>,
    nodes: Vec<Vector3<f64>>,
    truth_t_s: Option<f64>,
    stage: u8,
    estimate: Errors,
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
    /// The row, with the judge's truth of the step from `w` (a row is written right after
    /// its step was judged).
    pub fn as_row<'a>(&'a self, w: &'a Watch) -> Row<'a> {
        Row {
            t_s: self.t_s,
            stage: self.stage,
            lengths_m: &self.lengths,
            rates_m_per_s: &self.rates,
            nodes_m: &self.nodes,
            port: w.scenario.docking_port.map(|p| {
                let port = p.port();
                (port.centre, port.axis())
            }),
            pos_err_m: self.estimate.position_m,
            angle_err_rad: self.estimate.angle_rad,
            sigma_min: self.sigma_min,
            sigma_min_fixed: self.sigma_min_fixed,
            manipulability: self.manipulability,
            speed_scale: 1.0,
            locked_joints: 0,
            clearance_m: f64::INFINITY,
            verdict: self.verdict,
            reasons: self.reasons,
            truth_t_s: self.truth_t_s,
            truth: self.truth_t_s.and(w.judge.truth),
            model_gap_m: w.judge.step_gap.map(|g| g.position_m),
        }
    }
}

impl Watch {
    pub fn new(rig: &Rig, scenario: &Scenario, wall_period: Duration) -> Self {
        Self {
            rig: rig.clone(),
            scenario: scenario.clone(),
            auditor: Auditor::new(&rig.model().mass),
            recent_truths: VecDeque::with_capacity(RECENT_TRUTHS),
            last_state_stamp_ns: None,
            leads: LeadFloor::default(),
            last_truth: None,
            rates: [None; SLOTS],
            verdicts: [None; SLOTS],
            last_rates: None,
            // Not measured until the emulator's first truth (never on real drives).
            nodes: vec![Vector3::repeat(f64::NAN); 3 * (2 * rig.bays + 1)],
            pending: VecDeque::new(),
            finishing: None,
            last_judged: None,
            wall_period,
            judge: Judge::new(rig, scenario),
            status: None,
            summary: Summary::start(scenario),
            finished: None,
            last_step: None,
            step_offset: 0,
            counts: RowCounts::default(),
        }
    }

    /// The scenario ended (by the estimate) and the truth of its drives at rest is in (or
    /// will not come).
    pub fn done(&self) -> bool {
        self.finished.is_some()
            && self.finishing.is_some_and(|(step, seen)| {
                self.last_judged > Some(step) || seen.elapsed() > 4 * self.wall_period
            })
    }

    /// The scenario ended by the estimate, from step `step`'s state: the command's stage
    /// says docked or aborted (`exact` false: the first word stands until the simulator's
    /// `outcome:` line names it, `exact` true).
    pub fn finish(&mut self, outcome: Outcome, step: u64, exact: bool) {
        if exact || self.finished.is_none() {
            self.finished = Some(outcome);
        }
        self.finishing = self.finishing.or(Some((step, Instant::now())));
    }

    /// A command: the simulator's estimate of the start of the step it was planned from
    /// judges that step, whose row is then complete (with those of earlier steps whose
    /// estimate never came). Returns the rows to write, in order.
    pub fn rates(&mut self, r: &JointRates) -> Vec<StepRow> {
        self.summary.smallest_sigma = self.summary.smallest_sigma.min(unbounded(r.sigma_min_task));
        match r.stage() {
            Ok(ScenarioStage::Docked) => self.finish(Outcome::Docked, r.source_step, false),
            Ok(ScenarioStage::Aborted) => self.finish(Outcome::Unreachable, r.source_step, false),
            _ => {}
        }
        self.rates[(r.header.step % SLOTS as u64) as usize] = Some(*r);
        self.last_rates = Some(*r);
        let mut done = Vec::new();
        while let Some(mut row) = self.pending.pop_front() {
            if row.step > r.source_step {
                self.pending.push_front(row);
                break;
            }
            let own = row.step == r.source_step;
            let mut estimate = None;
            if own {
                estimate = self.estimate(r);
                row.estimate = estimate.map_or(Errors::UNKNOWN, |e| e.errors);
            }
            self.judge_row(&row, estimate.as_ref());
            done.push(row);
        }
        done
    }

    /// The simulator's estimate in a command: its docking plane at the start of the step
    /// the command was planned from (none without a docking port).
    fn estimate(&self, r: &JointRates) -> Option<Estimate> {
        // The holds while stage 1 is planned carry no estimate.
        if r.stage() == Ok(ScenarioStage::Idle) {
            return None;
        }
        let port = self.scenario.docking_port?.port();
        let plane = PlanePose::from_task_error(&port, &r.task_error);
        Some(Estimate {
            errors: plane.errors(&port),
            docking_plane: Some(plane),
        })
    }

    fn judge_row(&mut self, row: &StepRow, estimate: Option<&Estimate>) {
        let truth = row.truth_t_s.map(|t_s| Truth {
            t_s,
            nodes: &row.nodes,
        });
        self.judge.push(row.step, estimate, truth);
        self.last_judged = Some(row.step);
    }

    pub fn verdict(&mut self, v: &Verdict) {
        self.verdicts[(v.header.step % SLOTS as u64) as usize] = Some(*v);
    }

    pub fn truth(&mut self, t: &GroundTruth) {
        for (n, p) in self.nodes.iter_mut().zip(t.nodes()) {
            *n = Vector3::new(p[0], p[1], p[2]);
        }
        self.auditor.push(t.time_s, &self.nodes);
        if self.recent_truths.len() == RECENT_TRUTHS {
            self.recent_truths.pop_front();
        }
        self.recent_truths.push_back(*t);
    }

    /// Refers the truth `t` (in `self.nodes`), sampled at its step's release `late_s` of
    /// drive time later than the usual lead ([`LeadFloor`]), back to the instant the
    /// model's start of the step is for, and returns that instant (emulated time). The
    /// model's start is where the step before's MOVE, released one usual lead after its
    /// boundary, ends a period later (its targets): one usual lead after this step's
    /// boundary. The emulator samples the truth at the release, so normally that instant;
    /// but a proxy that woke late under load releases late, and model and truth would be
    /// compared at different instants. Between the last two releases' truths the drives ran
    /// the step before's command, a MOVE that ends on its target one period after its
    /// release, and then stood until the next one (or were still on it, after a late
    /// release): the nodes go back along that motion, by the share of it that came after
    /// that instant. (Referred to the boundary itself, the truth trailed the model by the
    /// usual lead's motion: 0.035 mm at the docking scenario's stage-1 speed.)
    fn at_model_start(&mut self, t: &GroundTruth, late_s: f64) -> f64 {
        let raw = self.nodes.clone();
        let mut at = t.time_s;
        if let Some((before_s, before)) = self.last_truth.as_ref() {
            let span = t.time_s - before_s;
            if late_s > 0.0 && span > late_s {
                let period = self.rig.control.period_s;
                let done = (span - late_s).min(period) / span.min(period);
                for (n, b) in self.nodes.iter_mut().zip(before) {
                    *n = b + done * (*n - b);
                }
                at -= late_s;
            }
        }
        self.last_truth = Some((t.time_s, raw));
        at
    }

    /// The truth sampled at the release of the step whose state is stamped `stamp_ns`:
    /// the emulator publishes it before it answers the read-back, and the proxy stamps the
    /// state after it, so it is the newest truth stamped before the state and after the
    /// state before (None when it did not come: a row without truth, rather than another
    /// step's). A state without a stamp takes the newest truth.
    fn truth_of_state(&self, stamp_ns: u64) -> Option<&GroundTruth> {
        if stamp_ns == 0 {
            return self.recent_truths.back();
        }
        self.recent_truths
            .iter()
            .rev()
            .find(|t| t.header.stamp_ns <= stamp_ns)
            .filter(|t| {
                self.last_state_stamp_ns
                    .is_none_or(|before| t.header.stamp_ns > before)
            })
    }

    /// A slot's value if it is for step `k`.
    fn of_step<T: shared_types::Payload>(slots: &[Option<T>; SLOTS], k: u64) -> Option<T> {
        slots[(k % SLOTS as u64) as usize].filter(|v| v.header().step == k)
    }

    /// A new actuator state, with the step's verdict and the newest truth (the emulator
    /// samples it when the step's motion is released, before the state is read back): kept
    /// until its estimate comes. A step that already waits too long is given up (its row
    /// returned, without an estimate).
    pub fn state(&mut self, s: &ActuatorState) -> Option<StepRow> {
        let k = s.header.step;
        if let Some(last) = self.last_step.filter(|last| k < *last) {
            // A restarted proxy: its steps start again; the run's time does not.
            self.step_offset += last + 1;
        }
        self.last_step = Some(k);
        let t_s = (k + self.step_offset) as f64 * self.rig.control.period_s;
        // Released steps' leads make the usual one, as in the simulator's one step ahead.
        let late_s = if s.executed_verdict != 0 {
            s.release_lead_s - self.leads.push(s.release_lead_s)
        } else {
            0.0
        };
        let truth_t_s = self.truth_of_state(s.header.stamp_ns).copied().map(|t| {
            for (n, p) in self.nodes.iter_mut().zip(t.nodes()) {
                *n = Vector3::new(p[0], p[1], p[2]);
            }
            self.at_model_start(&t, late_s)
        });
        if truth_t_s.is_none() {
            self.nodes.fill(Vector3::repeat(f64::NAN));
        }
        self.last_state_stamp_ns = Some(s.header.stamp_ns);
        let n = self.rig.actuator_count();
        let lengths = s.lengths()[..n].to_vec();
        let (lo, hi) = (
            self.rig.actuator.soft_min_length_m,
            self.rig.actuator.soft_max_length_m,
        );
        for l in &lengths {
            self.summary.tightest_stroke_margin_m = self
                .summary
                .tightest_stroke_margin_m
                .min((l - lo).min(hi - l));
        }
        let verdict = Self::of_step(&self.verdicts, k);
        // The rates the proxy says it released in this step (zero when it held): what ran,
        // whatever verdicts were published (command authority, docs/ipc.md).
        let rates = s.executed_rates()[..n].to_vec();
        for r in &rates {
            self.summary.fastest_rate_m_per_s = self.summary.fastest_rate_m_per_s.max(r.abs());
        }
        self.summary.steps = k + self.step_offset;
        self.summary.simulated_s = t_s;
        let code = verdict.map_or(VERDICT_NONE, |v| v.kind as u8);
        // The step's stage and Jacobian figures are those its command was planned with (from
        // the predicted start of this step), as the offline run's row has them from the
        // step's own start; a step with no command of its own (held) keeps the stage of the
        // last one (and no Jacobian figures).
        let command = Self::of_step(&self.rates, k);
        let stage = command
            .or(self.last_rates.filter(|r| r.header.step < k))
            .map_or(controller::record::STAGE_IDLE, |r| r.stage as u8);
        self.counts.rows += 1;
        self.counts.by_verdict[usize::from(code).min(4)] += 1;
        self.pending.push_back(StepRow {
            step: k,
            t_s,
            lengths,
            rates,
            nodes: self.nodes.clone(),
            truth_t_s,
            stage,
            estimate: Errors::UNKNOWN,
            sigma_min: command.map_or(f64::NAN, |r| unbounded(r.sigma_min_task)),
            sigma_min_fixed: command.map_or(f64::NAN, |r| unbounded(r.sigma_min_jd)),
            manipulability: command.map_or(f64::NAN, |r| r.manipulability),
            verdict: code,
            reasons: verdict.map_or(0, |v| v.reasons),
        });
        if self.pending.len() > ESTIMATE_WAIT {
            let row = self.pending.pop_front()?;
            self.judge_row(&row, None);
            return Some(row);
        }
        None
    }

    /// The rows still waiting for their estimate, at the end of the run.
    pub fn flush(&mut self) -> Vec<StepRow> {
        let rows: Vec<StepRow> = self.pending.drain(..).collect();
        for row in &rows {
            self.judge_row(row, None);
        }
        rows
    }

    /// The newest command's stage and the simulator's docking error, m.
    pub fn stage_and_model_error(&self) -> (Option<ScenarioStage>, f64) {
        match &self.last_rates {
            Some(r) if r.stage() != Ok(ScenarioStage::Idle) => {
                let e = r.task_error;
                (
                    r.stage().ok(),
                    (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt(),
                )
            }
            Some(r) => (r.stage().ok(), f64::NAN),
            None => (None, f64::NAN),
        }
    }

    /// The summary so far, judged by the truth where there is one (the outcome: timeout
    /// until the scenario ended).
    pub fn summary(&mut self) -> Summary {
        let a = self.auditor.result();
        self.summary.momentum_residual = if !self.recent_truths.is_empty() {
            a.p_residual.max(a.l_residual)
        } else {
            f64::NAN
        };
        self.summary
            .judged(&self.judge, self.finished.unwrap_or(Outcome::Timeout));
        self.summary
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::record::{STAGE_APPROACH, STAGE_DOCKED, STAGE_IDLE};

    fn command(step: u64, stage: ScenarioStage, sigma: f64) -> JointRates {
        let mut r = JointRates::new(step, 0, 12);
        r.source_step = step - 1;
        r.stage = stage.raw();
        r.sigma_min_task = sigma;
        r
    }

    /// A row's stage and Jacobian figures are its own command's (planned from the
    /// predicted start of its step), not those of the command planned from its state for
    /// the next step; a held step keeps the stage and has no figures.
    #[test]
    fn a_row_is_staged_by_the_command_of_its_own_step() {
        let rig = Rig::paper_default();
        let scenario = Scenario::load("docking", &rig).unwrap();
        let mut w = Watch::new(&rig, &scenario, Duration::from_millis(70));
        let mut rows = Vec::new();
        w.state(&ActuatorState::new(0, 0, 12));
        rows.extend(w.rates(&command(1, ScenarioStage::Approach, 0.5)));
        w.state(&ActuatorState::new(1, 0, 12));
        rows.extend(w.rates(&command(2, ScenarioStage::Docked, 0.25)));
        // Step 2's command came; step 3 had none (held).
        w.state(&ActuatorState::new(2, 0, 12));
        w.state(&ActuatorState::new(3, 0, 12));
        rows.extend(w.flush());
        let stages: Vec<(u64, u8)> = rows.iter().map(|r| (r.step, r.stage)).collect();
        assert_eq!(
            stages,
            [
                (0, STAGE_IDLE),
                (1, STAGE_APPROACH),
                (2, STAGE_DOCKED),
                (3, STAGE_DOCKED)
            ]
        );
        let sigmas: Vec<f64> = rows.iter().map(|r| r.sigma_min).collect();
        assert!(sigmas[0].is_nan() && sigmas[3].is_nan(), "{sigmas:?}");
        assert_eq!(sigmas[1..3], [0.5, 0.25]);
    }

    /// However late the launcher takes them, a step's row has the truth sampled at its
    /// release (the newest stamped before its state and after the state before), not the
    /// newest there is, referred to the instant the model's start is for (one usual lead
    /// after the boundary) when its release came later; a step with no truth of its own has
    /// none.
    #[test]
    fn a_row_takes_the_truth_of_its_own_release_at_the_models_start() {
        let rig = Rig::paper_default();
        let scenario = Scenario::load("docking", &rig).unwrap();
        let mut w = Watch::new(&rig, &scenario, Duration::from_millis(70));
        let nodes = shared_types::nodes_for_bays(rig.bays) as u32;
        // Boundaries every 0.25 s from 0.25 s, releases 0.01 s after them but step 3's
        // 0.06 s after; each step moves the structure 1 m/s along x for one period from its
        // release (then it stands: 0.76 until 0.81), and step 3's motion is still on at step
        // 4's release (0.96 at 1.01); all in before any state is.
        for (i, (stamp, time_s, x)) in [
            (100u64, 0.26, 0.26),
            (300, 0.51, 0.51),
            (500, 0.81, 0.76),
            (700, 1.01, 0.96),
        ]
        .into_iter()
        .enumerate()
        {
            let mut t = GroundTruth::new(i as u64, stamp, nodes);
            t.time_s = time_s;
            for n in &mut t.nodes_m {
                *n = [x, 0.0, 0.0];
            }
            w.truth(&t);
        }
        let mut rows = Vec::new();
        for (k, stamp, lead) in [
            (1u64, 200u64, 0.01),
            (2, 400, 0.01),
            (3, 600, 0.06),
            (4, 800, 0.01),
            (5, 1000, 0.0),
        ] {
            let mut s = ActuatorState::new(k, stamp, 12);
            s.release_lead_s = lead;
            s.executed_verdict = k;
            // A row waits for its estimate; the oldest are given up as later states come.
            rows.extend(w.state(&s));
        }
        rows.extend(w.flush());
        let truths: Vec<Option<f64>> = rows.iter().map(|r| r.truth_t_s).collect();
        let near = |a: Option<f64>, b: f64| a.is_some_and(|a| (a - b).abs() < 1e-12);
        // The usual lead is 0.01 s: only step 3's truth goes back, by 0.05 s, to where the
        // structure stood since 0.76; step 4's is where step 3's late MOVE had come by 1.01.
        assert!(
            near(truths[0], 0.26) && near(truths[1], 0.51) && near(truths[2], 0.76),
            "{truths:?}"
        );
        assert!(near(truths[3], 1.01), "{truths:?}");
        assert_eq!(truths[4], None);
        let x: Vec<f64> = rows.iter().map(|r| r.nodes[0].x).collect();
        assert!(
            (x[1] - 0.51).abs() < 1e-12
                && (x[2] - 0.76).abs() < 1e-12
                && (x[3] - 0.96).abs() < 1e-12,
            "{x:?}"
        );
        assert!(x[4].is_nan());
    }
}
