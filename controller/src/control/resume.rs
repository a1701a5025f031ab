//! Going on where another controller stopped: [`Controller::snapshot`] takes what a
//! controller needs to continue (its model of the structure, whose free endplane's attitude
//! no sensor measures, and its progress through the scenario) as plain values, and
//! [`Controller::resume`] rebuilds one from them. The simulator keeps a snapshot in shared
//! memory after every step, so a simulator started after one died docks the same run.

use super::{ControlError, Controller, Outcome, Stage};
use crate::model::tracker::Tracker;
use crate::rig::Rig;
use crate::scenario::Scenario;
use crate::MAX_JOINTS;
use nalgebra::{UnitQuaternion, Vector3};

/// A controller's state between two steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Snapshot {
    /// The lengths the scenario started from (stage 1's plan and the held ports follow from
    /// them), bay-major, m; the first 3N are used.
    pub start_lengths: [f64; MAX_JOINTS],
    /// The lengths the model stands at, m.
    pub lengths: [f64; MAX_JOINTS],
    /// The free endplane's attitude estimate (inertial ← body).
    pub attitude: UnitQuaternion<f64>,
    /// The centre of mass, inertial, m.
    pub centre: Vector3<f64>,
    /// Steps planned so far (the controller's clock).
    pub steps: u64,
    /// The stage the next step starts in.
    pub stage: Stage,
    /// Stage 1's leg under way (the swimming loops' corners, then the approach).
    pub approach_leg: u32,
    /// The best error metric so far and when it was reached (s).
    pub progress: (f64, f64),
    /// Consecutive steps below the singular threshold.
    pub singular_steps: usize,
    /// How the run ended, once it has.
    pub finished: Option<Outcome>,
}

impl Controller {
    /// What [`Controller::resume`] needs to go on from here.
    pub fn snapshot(&self) -> Snapshot {
        let mut lengths = [0.0; MAX_JOINTS];
        let l = self.model.lengths();
        lengths[..l.len()].copy_from_slice(l);
        Snapshot {
            start_lengths: self.start_lengths,
            lengths,
            attitude: *self.model.attitude(),
            centre: *self.model.centre_of_mass(),
            steps: self.steps,
            stage: self.stage,
            approach_leg: self.approach_leg,
            progress: self.progress,
            singular_steps: self.singular_steps,
            finished: self.finished,
        }
    }

    /// A controller for `scenario` on `rig` that goes on from `snapshot`: built as the first
    /// one was, from the start lengths (the same plan, the same held ports), then set to the
    /// snapshot's model and progress.
    pub fn resume(
        rig: &Rig,
        scenario: &Scenario,
        snapshot: &Snapshot,
    ) -> Result<Self, ControlError> {
        let n = rig.actuator_count();
        let mut c = Controller::new(rig, scenario, &snapshot.start_lengths[..n])?;
        c.model = Tracker::resume(
            &rig.model(),
            &snapshot.lengths[..n],
            snapshot.attitude,
            snapshot.centre,
        )?;
        c.steps = snapshot.steps;
        c.stage = snapshot.stage;
        c.approach_leg = snapshot.approach_leg;
        c.progress = snapshot.progress;
        c.singular_steps = snapshot.singular_steps;
        c.finished = snapshot.finished;
        Ok(c)
    }
}
