//! One step ahead: while the actuators execute step k, plan step k+1.
//!
//! The lengths at the start of step k+1 are predicted from the lengths read back during
//! step k and what the approved command for step k does over the period, the read-back
//! referred to the step's start ([`StepAhead`]); the controller plans step k+1 from them.
//! The payload's `task_error` is the model's docking plane at the start of step k (the
//! state it was planned from), so it can be compared with the truth of that instant.
//! Nothing here allocates after construction.

use controller::control::ahead::{Ahead, StepAhead};
use controller::control::{ControlError, Controller, Outcome, Stage};
use controller::rig::Rig;
use controller::scenario::Scenario;
use shared_types::{ActuatorState, AxisStatus, JointRates, ScenarioStage, Verdict, VerdictKind};

/// Why a step could not be planned.
#[derive(Debug, thiserror::Error)]
pub enum SimulatorError {
    #[error("controller: {0}")]
    Control(#[from] ControlError),
    #[error("actuator state has {got} axes, the rig {expected}")]
    AxisCount { expected: usize, got: usize },
    #[error("actuator state for step {got} arrived after step {last}")]
    OutOfOrder { last: u64, got: u64 },
}

/// The simulator's state between steps.
#[derive(Debug)]
pub struct SimulatorCore {
    rig: Rig,
    scenario: Scenario,
    controller: Option<Controller>,
    ahead: StepAhead,
    last_step: Option<u64>,
    outcome: Option<Outcome>,
}

impl SimulatorCore {
    /// A simulator for `scenario` on `rig`; the controller starts at the first state.
    pub fn new(rig: &Rig, scenario: &Scenario) -> Self {
        Self {
            rig: rig.clone(),
            scenario: scenario.clone(),
            controller: None,
            ahead: StepAhead::new(rig),
            last_step: None,
            outcome: None,
        }
    }

    /// Plans step k+1 from the state of step k and the verdict that step k runs under (if
    /// any reached the simulator). Returns the payload to publish.
    pub fn on_state(
        &mut self,
        state: &ActuatorState,
        verdict_for_this_step: Option<&Verdict>,
        stamp_ns: u64,
    ) -> Result<JointRates, SimulatorError> {
        let n = self.rig.actuator_count();
        let measured = state.lengths();
        if measured.len() != n {
            return Err(SimulatorError::AxisCount {
                expected: n,
                got: measured.len(),
            });
        }
        let k = state.header.step;
        if let Some(last) = self.last_step {
            if k <= last {
                return Err(SimulatorError::OutOfOrder { last, got: k });
            }
        }
        self.last_step = Some(k);
        let period = self.rig.control.period_s;
        // What runs during step k: the approved (or scaled) rates of its verdict, else
        // nothing (the proxy holds).
        // The proxy says in the state when it held instead (no approval reached it in time).
        let held = state.axis_status[..n]
            .iter()
            .any(|b| b & AxisStatus::HOLDING.bits() != 0);
        let executing = verdict_for_this_step
            .filter(|v| {
                !held
                    && v.header.step == k
                    && matches!(v.kind(), Ok(VerdictKind::Approved | VerdictKind::Scaled))
            })
            .map(|v| &v.rates()[..n]);
        let ahead = self
            .ahead
            .step(measured, executing)
            .ok_or(SimulatorError::AxisCount {
                expected: n,
                got: measured.len(),
            })?;
        let predicted = ahead.next;
        let controller = match &mut self.controller {
            Some(c) => c,
            None => {
                self.controller
                    .insert(Controller::new(&self.rig, &self.scenario, &predicted[..n])?)
            }
        };
        let cmd = controller.step(&predicted[..n])?;
        self.outcome = cmd.finished;
        let mut out = JointRates::new(k + 1, stamp_ns, n as u32);
        out.source_step = k;
        out.period_s = period;
        out.stage = match (cmd.finished, cmd.stage) {
            (Some(o), _) if o.is_success() => ScenarioStage::Docked,
            (Some(_), _) => ScenarioStage::Aborted,
            (None, Stage::Approach) => ScenarioStage::Approach,
            (None, Stage::InverseKinematics) => ScenarioStage::Docking,
        }
        .raw();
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
        Ok(out)
    }

    /// How the scenario ended, once it has.
    pub fn outcome(&self) -> Option<Outcome> {
        self.outcome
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
