//! One step ahead: while the actuators execute step k, plan step k+1.
//!
//! The lengths at the start of step k+1 are predicted from the lengths read back during
//! step k and what the proxy says it executed in step k (its actuator state carries the
//! released rates: never a verdict, which another process could have written and the proxy
//! may not have run), the read-back referred to the step's start ([`StepAhead`]); the
//! controller plans step k+1 from them. The payload's `task_error` is the model's docking
//! plane at the start of step k (the state it was planned from), so it can be compared with
//! the truth of that instant. After every step [`SimulatorCore`] gives its checkpoint
//! ([`SimulatorCore::checkpoint`]), from which a simulator started after this one died goes
//! on ([`SimulatorCore::resume`]). Nothing here allocates after construction.

use controller::control::ahead::{Ahead, StepAhead};
use controller::control::resume::Snapshot;
use controller::control::{ControlError, Controller, Outcome, Stage};
use controller::rig::Rig;
use controller::scenario::Scenario;
use controller::MAX_JOINTS;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use shared_types::{ActuatorState, JointRates, RunOutcome, ScenarioStage, SimulatorCheckpoint};

/// Why a step could not be planned.
#[derive(Debug, thiserror::Error)]
pub enum SimulatorError {
    #[error("controller: {0}")]
    Control(#[from] ControlError),
    #[error("actuator state has {got} axes, the rig {expected}")]
    AxisCount { expected: usize, got: usize },
    #[error("the checkpoint is of another scenario or rig (scenario id {got:#x}, this one {expected:#x}, {axes} axes)")]
    OtherRun { expected: u64, got: u64, axes: u32 },
}

/// The simulator's state between steps.
#[derive(Debug)]
pub struct SimulatorCore {
    rig: Rig,
    scenario: Scenario,
    scenario_id: u64,
    controller: Option<Controller>,
    ahead: StepAhead,
    last_step: Option<u64>,
    last_stage: ScenarioStage,
    outcome: Option<Outcome>,
    /// Planning apart ([`SimulatorCore::plan_apart`]): the lengths the first plan is to be
    /// made from, once the first state came, until [`SimulatorCore::install`].
    apart: Option<Option<[f64; MAX_JOINTS]>>,
}

impl SimulatorCore {
    /// A simulator for `scenario` on `rig`; the controller starts at the first state.
    pub fn new(rig: &Rig, scenario: &Scenario) -> Self {
        Self {
            rig: rig.clone(),
            scenario: scenario.clone(),
            scenario_id: scenario_id(scenario),
            controller: None,
            ahead: StepAhead::new(rig),
            last_step: None,
            last_stage: ScenarioStage::Idle,
            outcome: None,
            apart: None,
        }
    }

    /// The first plan is made apart from the steps: the controller's construction plans
    /// stage 1 (tens of milliseconds, longer than a time-scaled period), so instead of
    /// making the first step's command late, [`SimulatorCore::on_state`] answers every state
    /// with a hold (zero rates, stage idle: the structure stays where it is) until the
    /// caller made the controller from [`SimulatorCore::plan_request`]'s lengths (e.g. on
    /// another thread) and [`SimulatorCore::install`]ed it. Without this the first state
    /// plans in line.
    pub fn plan_apart(mut self) -> Self {
        if self.controller.is_none() {
            self.apart = Some(None);
        }
        self
    }

    /// Planning apart: the lengths to make the controller from (those at the start of the
    /// step after the first state; the structure holds still there), once the first state
    /// came and until a controller is installed.
    pub fn plan_request(&self) -> Option<&[f64]> {
        let n = self.rig.actuator_count();
        match (&self.controller, &self.apart) {
            (None, Some(Some(l))) => Some(&l[..n]),
            _ => None,
        }
    }

    /// Planning apart: the controller made from [`SimulatorCore::plan_request`]'s lengths;
    /// the next state is planned from by it.
    pub fn install(&mut self, controller: Controller) {
        self.controller = Some(controller);
    }

    /// A simulator that goes on from `checkpoint`, written by an earlier simulator of the
    /// same scenario and rig (refused otherwise).
    pub fn resume(
        rig: &Rig,
        scenario: &Scenario,
        checkpoint: &SimulatorCheckpoint,
    ) -> Result<Self, SimulatorError> {
        let mut core = Self::new(rig, scenario);
        let n = rig.actuator_count();
        if checkpoint.scenario_id != core.scenario_id || checkpoint.axis_count as usize != n {
            return Err(SimulatorError::OtherRun {
                expected: core.scenario_id,
                got: checkpoint.scenario_id,
                axes: checkpoint.axis_count,
            });
        }
        let mut start_lengths = [0.0; MAX_JOINTS];
        let mut lengths = [0.0; MAX_JOINTS];
        start_lengths[..n].copy_from_slice(&checkpoint.start_lengths_m[..n]);
        lengths[..n].copy_from_slice(&checkpoint.model_lengths_m[..n]);
        let [w, x, y, z] = checkpoint.attitude;
        let outcome = checkpoint.outcome().ok().flatten().map(outcome_of);
        let snapshot = Snapshot {
            start_lengths,
            lengths,
            attitude: UnitQuaternion::new_normalize(Quaternion::new(w, x, y, z)),
            centre: Vector3::from(checkpoint.centre_m),
            steps: checkpoint.controller_steps,
            stage: match checkpoint.stage() {
                Ok(ScenarioStage::Approach) => Stage::Approach,
                _ => Stage::InverseKinematics,
            },
            approach_leg: checkpoint.approach_leg,
            progress: (checkpoint.progress_best, checkpoint.progress_at_s),
            singular_steps: checkpoint.singular_steps as usize,
            finished: outcome,
        };
        core.controller = Some(Controller::resume(rig, scenario, &snapshot)?);
        core.last_step = Some(checkpoint.header.step);
        core.last_stage = checkpoint.stage().unwrap_or(ScenarioStage::Approach);
        core.outcome = outcome;
        Ok(core)
    }

    /// Plans step k+1 from the state of step k (the lengths at its start and the rates the
    /// proxy released for it). `None` for a state of the step just planned from (replayed:
    /// nothing to do); a state for an earlier step than the last (a restarted proxy counts
    /// from 0 again) is planned from like any other.
    pub fn on_state(
        &mut self,
        state: &ActuatorState,
        stamp_ns: u64,
    ) -> Result<Option<JointRates>, SimulatorError> {
        let n = self.rig.actuator_count();
        let measured = state.lengths();
        if measured.len() != n {
            return Err(SimulatorError::AxisCount {
                expected: n,
                got: measured.len(),
            });
        }
        let k = state.header.step;
        if self.last_step == Some(k) {
            return Ok(None);
        }
        self.last_step = Some(k);
        let period = self.rig.control.period_s;
        // What runs during step k is what the proxy says it released for it (its state
        // carries the executed rates; none when it held), never a verdict another process
        // could have written; the read-back is referred to the step's start ([`StepAhead`]).
        let executing = (state.executed_verdict != 0).then(|| &state.executed_rates()[..n]);
        let ahead = self
            .ahead
            .step(measured, executing, state.release_lead_s)
            .ok_or(SimulatorError::AxisCount {
                expected: n,
                got: measured.len(),
            })?;
        let predicted = ahead.next;
        let controller = match (&mut self.controller, &mut self.apart) {
            (Some(c), _) => c,
            (None, Some(request)) => {
                request.get_or_insert(predicted);
                return Ok(Some(self.hold(k, stamp_ns, &predicted[..n])));
            }
            (None, None) => {
                self.controller
                    .insert(Controller::new(&self.rig, &self.scenario, &predicted[..n])?)
            }
        };
        let cmd = controller.step(&predicted[..n])?;
        self.outcome = cmd.finished;
        let mut out = command(k, stamp_ns, n, period);
        let stage = match (cmd.finished, cmd.stage) {
            (Some(o), _) if o.is_success() => ScenarioStage::Docked,
            (Some(_), _) => ScenarioStage::Aborted,
            (None, Stage::Approach) => ScenarioStage::Approach,
            (None, Stage::InverseKinematics) => ScenarioStage::Docking,
        };
        self.last_stage = stage;
        out.stage = stage.raw();
        out.rates_mps[..n].copy_from_slice(&cmd.rates[..n]);
        for (p, (l, r)) in out
            .predicted_lengths_m
            .iter_mut()
            .zip(predicted.iter().zip(&cmd.rates))
            .take(n)
        {
            *p = l + r * period;
        }
        out.task_error = task_error(controller, &self.scenario, &ahead);
        // Stage 1 has no Jacobian: report it as unconstrained rather than as infinite.
        let finite_or = |x: f64, v: f64| if x.is_finite() { x } else { v };
        out.sigma_min_task = finite_or(cmd.sigma_min, f64::MAX);
        out.sigma_min_jd = finite_or(cmd.sigma_min_fixed, f64::MAX);
        out.manipulability = finite_or(cmd.manipulability, 0.0);
        Ok(Some(out))
    }

    /// The command of a step while the first plan is made: no motion, stage idle, no
    /// estimate (the task error zero) and no Jacobian (its figures unconstrained, as in
    /// stage 1).
    fn hold(&self, k: u64, stamp_ns: u64, start: &[f64]) -> JointRates {
        let n = start.len();
        let mut out = command(k, stamp_ns, n, self.rig.control.period_s);
        out.predicted_lengths_m[..n].copy_from_slice(start);
        out.sigma_min_task = f64::MAX;
        out.sigma_min_jd = f64::MAX;
        out
    }

    /// The checkpoint after the last planned step (`None` before the first).
    pub fn checkpoint(&self, stamp_ns: u64) -> Option<SimulatorCheckpoint> {
        let c = self.controller.as_ref()?;
        let s = c.snapshot();
        let n = self.rig.actuator_count();
        let mut out = SimulatorCheckpoint::new(self.last_step?, stamp_ns, n as u32);
        out.stage = match self.last_stage {
            ScenarioStage::Idle => ScenarioStage::Approach,
            other => other,
        }
        .raw();
        out.scenario_id = self.scenario_id;
        out.controller_steps = s.steps;
        out.singular_steps = u32::try_from(s.singular_steps).unwrap_or(u32::MAX);
        out.approach_leg = s.approach_leg;
        out.outcome = s.finished.and_then(run_outcome).map_or(0, RunOutcome::raw);
        let q = s.attitude.quaternion();
        out.attitude = [q.w, q.i, q.j, q.k];
        out.centre_m = s.centre.into();
        let finite = |x: f64| if x.is_finite() { x } else { f64::MAX };
        out.progress_best = finite(s.progress.0);
        out.progress_at_s = finite(s.progress.1);
        out.model_lengths_m[..n].copy_from_slice(&s.lengths[..n]);
        out.start_lengths_m[..n].copy_from_slice(&s.start_lengths[..n]);
        Some(out)
    }

    /// How the scenario ended, once it has.
    pub fn outcome(&self) -> Option<Outcome> {
        self.outcome
    }

    /// The last step planned from.
    pub fn last_step(&self) -> Option<u64> {
        self.last_step
    }
}

/// A zero command for step k + 1 of `n` axes lasting `period_s`, planned from step k's
/// state.
fn command(k: u64, stamp_ns: u64, n: usize, period_s: f64) -> JointRates {
    let mut out = JointRates::new(k + 1, stamp_ns, n as u32);
    out.source_step = k;
    out.period_s = period_s;
    out
}

/// A scenario's identity for checkpoints: FNV-1a over its full description.
fn scenario_id(scenario: &Scenario) -> u64 {
    format!("{scenario:?}")
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
}

/// The controller's own ending as the checkpoint states it; `None` for
/// [`Outcome::NotDocked`], which is the truth's judgement of a run (`controller::judge`),
/// never how the controller ends.
fn run_outcome(o: Outcome) -> Option<RunOutcome> {
    Some(match o {
        Outcome::Docked => RunOutcome::Docked,
        Outcome::NotDocked => return None,
        Outcome::PatternCompleted => RunOutcome::PatternCompleted,
        Outcome::Singular => RunOutcome::Singular,
        Outcome::Unreachable => RunOutcome::Unreachable,
        Outcome::Limit => RunOutcome::Limit,
        Outcome::Timeout => RunOutcome::Timeout,
    })
}

fn outcome_of(o: RunOutcome) -> Outcome {
    match o {
        RunOutcome::Docked => Outcome::Docked,
        RunOutcome::PatternCompleted => Outcome::PatternCompleted,
        RunOutcome::Singular => Outcome::Singular,
        RunOutcome::Unreachable => Outcome::Unreachable,
        RunOutcome::Limit => Outcome::Limit,
        RunOutcome::Timeout => Outcome::Timeout,
    }
}

/// The docking plane's error in its port's frame at the start of the running step (the
/// model, a step ahead, taken back to it): centroid offset (x, y, z) and the normal's
/// angles (φ, θ) of Eq. 24; zero for scenarios without a docking port.
fn task_error(controller: &Controller, scenario: &Scenario, ahead: &Ahead) -> [f64; 5] {
    let Some(spec) = scenario.docking_port else {
        return [0.0; 5];
    };
    let port = spec.port();
    let model = controller.model();
    let n = model.chain().bays();
    let Some((centroid, normal)) = model.plane_near(n, &ahead.start[..ahead.joints]) else {
        return [0.0; 5];
    };
    let offset = port.rotation.transpose() * (centroid - port.centre);
    let (phi, theta) = port.normal_angles(&normal);
    [offset.x, offset.y, offset.z, phi, theta]
}
