//! The paper's simulator as a library: each control step takes the actuator lengths at the
//! start of the step it plans, updates its model of the free-floating structure (the free
//! endplane's attitude follows from momentum conservation) and returns the actuator rates
//! for that step.
//!
//! - [`ahead`]: the one step ahead, the read-back referred to the step's start.
//! - [`approach`]: stage 1, planned without inverse kinematics.
//! - [`tasks`]: the task levels each scenario stacks.
//! - [`solve`]: stage 2, the task-priority solve with stroke and speed limits.
//!
//! After construction, [`Controller::step`] allocates nothing.

pub mod ahead;
pub mod approach;
pub mod resume;
pub mod solve;
pub mod swim;
pub mod tasks;

use crate::model::plant::Plant;
use crate::model::port::Port;
use crate::model::tracker::Tracker;
use crate::model::ModelError;
use crate::rig::Rig;
use crate::scenario::{Kind, Scenario};
use crate::MAX_JOINTS;
use approach::{ApproachGoal, ApproachLimits, ApproachPlan};
use solve::{Holds, Workspace};
use tasks::Pace;

pub use crate::capacity::MAX_OBSTACLES;
/// The run stops as singular after this many consecutive steps below `ik.singular_sigma`.
const SINGULAR_STEPS: usize = 10;
/// The commanded speed limit grows over this many steps from the start of a run: the
/// drives start from rest, and the first move of a drive cannot finish a whole step's
/// travel inside the step (its ramp and its servo lag take `l̇ (τ + l̇/2a)` of it), so the
/// first steps ask for less.
const SOFT_START_STEPS: u64 = 4;

/// Which stage a step belongs to (the log's `stage` column).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Stage {
    /// Stage 1: joint-space approach, no inverse kinematics.
    Approach = 1,
    /// Stage 2: inverse kinematics.
    InverseKinematics = 2,
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Every port reached within tolerance (by the controller's estimate, and by the truth
    /// where a run has one, see [`crate::judge`]).
    Docked,
    /// The controller's estimate docked, but the truth is outside `[tolerance]`: the model
    /// was wrong by more than the final docking treatment's margin.
    NotDocked,
    /// The self-motion pattern ran its full duration with the endplanes held.
    PatternCompleted,
    /// The task Jacobian stayed singular.
    Singular,
    /// The error stopped shrinking: the port is outside what the structure can reach.
    Unreachable,
    /// The error stopped shrinking with actuators held at their stroke limits.
    Limit,
    /// The scenario's time limit passed.
    Timeout,
}

impl Outcome {
    /// True for the outcomes that mean the scenario did what it should.
    pub fn is_success(self) -> bool {
        matches!(self, Outcome::Docked | Outcome::PatternCompleted)
    }

    /// The outcome named by [`Outcome::as_str`].
    pub fn parse(word: &str) -> Option<Outcome> {
        [
            Outcome::Docked,
            Outcome::NotDocked,
            Outcome::PatternCompleted,
            Outcome::Singular,
            Outcome::Unreachable,
            Outcome::Limit,
            Outcome::Timeout,
        ]
        .into_iter()
        .find(|o| o.as_str() == word.trim())
    }

    /// One word for logs and summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Docked => "docked",
            Outcome::NotDocked => "not-docked",
            Outcome::PatternCompleted => "pattern-completed",
            Outcome::Singular => "singular",
            Outcome::Unreachable => "unreachable",
            Outcome::Limit => "limit",
            Outcome::Timeout => "timeout",
        }
    }
}

/// Why a step could not be computed at all.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// The model could not follow the lengths (outside a bay's workspace, Newton failed,
    /// wrong count).
    #[error("model: {0}")]
    Model(#[from] ModelError),
    /// A solver refused its input.
    #[error("inverse kinematics: {0}")]
    Ik(#[from] crate::ik::IkError),
    /// A level's rows would exceed [`MAX_TASK_ROWS`](crate::capacity::MAX_TASK_ROWS).
    #[error("the scenario's task stack exceeds the solver's capacity")]
    TooManyTaskRows,
    /// Stage 1's search found no candidate inside the soft range less the margin (and
    /// clear of the obstacles).
    #[error("stage 1 found no approach inside the stroke limits (and clear of obstacles)")]
    NoApproach,
    /// The scenario lacks what its kind needs: a port (also returned for a self-motion
    /// scenario without its `pattern`).
    #[error("scenario kind needs a port it does not have")]
    MissingPort,
}

/// What one step commands, and the numbers behind it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Actuator rates for the step, m/s (bay-major), `joints` of them.
    pub rates: [f64; MAX_JOINTS],
    /// Number of actuators, 3N: the used length of `rates`.
    pub joints: usize,
    /// The stage this step belongs to.
    pub stage: Stage,
    /// Largest position error over the scenario's ports (or held planes), m.
    pub position_error_m: f64,
    /// Largest angle error, rad.
    pub angle_error_rad: f64,
    /// Smallest singular value of the main task's generalized Jacobian (actuator rates).
    pub sigma_min: f64,
    /// Smallest singular value of the main task's fixed-base Jacobian (free endplane held).
    pub sigma_min_fixed: f64,
    /// Manipulability of the main task's generalized Jacobian.
    pub manipulability: f64,
    /// Factor the rates were scaled by to respect the rated speed (1 = not scaled).
    pub speed_scale: f64,
    /// Number of actuators held at a stroke limit this step.
    pub locked_joints: usize,
    /// Smallest obstacle clearance (centroid to surface), m; infinite without obstacles.
    pub clearance_m: f64,
    /// Set when the run is over; the rates are then zero.
    pub finished: Option<Outcome>,
}

/// Rig limits the controller respects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Lower end of the soft stroke range, m (`actuator.soft_min_length_m`).
    pub soft_min_m: f64,
    /// Upper end of the soft stroke range, m (`actuator.soft_max_length_m`).
    pub soft_max_m: f64,
    /// The fastest actuator rate the controller commands, m/s: the rated speed less the
    /// drive's speed margin ([`Rig::commanded_speed_limit_m_per_s`]).
    pub max_speed_m_per_s: f64,
    /// Control period: every rate is constant for this long, s (`control.period_s`).
    pub period_s: f64,
    /// What the encoders resolve (one pulse), m: measured lengths are no closer than this.
    pub length_resolution_m: f64,
}

impl Limits {
    /// The rig's limits.
    pub fn of(rig: &Rig) -> Self {
        Self {
            soft_min_m: rig.actuator.soft_min_length_m,
            soft_max_m: rig.actuator.soft_max_length_m,
            max_speed_m_per_s: rig.commanded_speed_limit_m_per_s(),
            period_s: rig.control.period_s,
            length_resolution_m: rig.metres_per_pulse(),
        }
    }
}

/// The simulator's control law for one scenario.
#[derive(Clone, Debug)]
pub struct Controller {
    scenario: Scenario,
    limits: Limits,
    /// The lengths it started from (a resumed controller is rebuilt from them).
    start_lengths: [f64; MAX_JOINTS],
    model: Tracker,
    steps: u64,
    stage: Stage,
    plan: Option<ApproachPlan>,
    /// Stage 1's leg under way: the swimming loops' corners first (four a loop), then the
    /// approach to the plan's lengths.
    approach_leg: u32,
    held: Holds,
    /// On the heap: a few hundred kB of capacity-sized matrices, allocated once here.
    workspace: Box<Workspace>,
    /// Error metric's best value and when it was last improved by 1%.
    progress: (f64, f64),
    singular_steps: usize,
    /// Inside the final docking treatment's capture zone (latched: the treatment, once
    /// begun, runs to the end).
    captured: bool,
    finished: Option<Outcome>,
}

impl Controller {
    /// A controller for `scenario` on `rig`, starting from `lengths` with the structure at
    /// rest (free endplane at the identity). Plans stage 1 here, before the first step.
    pub fn new(rig: &Rig, scenario: &Scenario, lengths: &[f64]) -> Result<Self, ControlError> {
        let model = Tracker::new(&rig.model(), lengths)?;
        let limits = Limits::of(rig);
        let chain = model.chain();
        let n = rig.bays;
        let at_start = |plane: usize| {
            Some((
                plane,
                Port::new(*chain.plane_origin(plane), &chain.outward_normal(plane)),
            ))
        };
        let held = match scenario.kind {
            Kind::DockingObstacle if scenario.hold_free_endplane => Holds {
                still: Some(0),
                ports: [None, None],
            },
            Kind::SelfMotion => Holds {
                still: None,
                ports: [at_start(n), at_start(0)],
            },
            _ => Holds {
                still: None,
                ports: [None, None],
            },
        };
        let mut stage = Stage::InverseKinematics;
        let mut plan = None;
        if let Some(a) = &scenario.approach {
            let goals = goals(scenario, n, a.standoff_m)?;
            let approach_limits = ApproachLimits {
                soft_min_m: limits.soft_min_m,
                soft_max_m: limits.soft_max_m,
                margin_m: scenario.ik.stroke_margin_m,
                obstacles: &scenario.obstacles,
            };
            let start = Plant::new(&rig.model(), lengths)?;
            let p = swim::plan_with_swim(
                rig,
                scenario,
                &start,
                &goals,
                &approach_limits,
                a.swim_loops_max,
            )
            .ok_or(ControlError::NoApproach)?;
            tracing::info!(
                cost = p.cost,
                swim_loops = p.swim.map_or(0, |s| s.loops),
                "stage 1 planned"
            );
            plan = Some(p);
            stage = Stage::Approach;
        }
        let mut start_lengths = [0.0; MAX_JOINTS];
        let n_joints = lengths.len().min(MAX_JOINTS);
        start_lengths[..n_joints].copy_from_slice(&lengths[..n_joints]);
        Ok(Self {
            scenario: scenario.clone(),
            limits,
            start_lengths,
            model,
            steps: 0,
            stage,
            plan,
            approach_leg: 0,
            held,
            workspace: Box::default(),
            progress: (f64::INFINITY, 0.0),
            singular_steps: 0,
            captured: false,
            finished: None,
        })
    }

    /// Plans one step from the actuator lengths at its start (measured, or predicted one
    /// step ahead by the caller), with the J_d singularity monitor
    /// (`Command::sigma_min_fixed`).
    pub fn step(&mut self, lengths: &[f64]) -> Result<Command, ControlError> {
        self.advance(lengths, true)
    }

    /// The control law alone, as [`Controller::step`] without the J_d monitor
    /// (`sigma_min_fixed` stays infinite): what the speed target names, timed by
    /// the `control_step` bench next to the whole step.
    pub fn step_unmonitored(&mut self, lengths: &[f64]) -> Result<Command, ControlError> {
        self.advance(lengths, false)
    }

    fn advance(&mut self, lengths: &[f64], monitor: bool) -> Result<Command, ControlError> {
        if self.steps > 0 {
            self.model.advance_to(self.limits.period_s, lengths)?;
        }
        let t = self.steps as f64 * self.limits.period_s;
        self.steps += 1;
        let n = self.model.lengths().len();
        let mut cmd = solve::assess(&self.scenario, self.model.chain(), &self.held, t);
        cmd.joints = n;
        cmd.stage = self.stage;
        if let Some(o) = self.finished.or(cmd.finished) {
            self.finished = Some(o);
            cmd.finished = Some(o);
            return Ok(cmd);
        }
        if t >= self.scenario.time_limit_s {
            return Ok(self.finish(cmd, Outcome::Timeout));
        }
        if self.stage == Stage::Approach {
            if self.approach_step(&mut cmd) {
                return Ok(cmd);
            }
            self.stage = Stage::InverseKinematics;
            cmd.stage = Stage::InverseKinematics;
        }
        let chain = self.model.chain();
        let free = self.model.free_floating();
        let pace = match &self.scenario.final_docking {
            Some(f) => {
                self.captured |= cmd.position_error_m <= f.capture_position_m
                    && cmd.angle_error_rad <= f.capture_angle_rad;
                if self.captured {
                    Pace::final_docking(&self.scenario.ik, f)
                } else {
                    Pace::of(&self.scenario.ik)
                }
            }
            None => Pace::of(&self.scenario.ik),
        };
        solve::inverse_kinematics(
            &self.scenario,
            &Limits {
                max_speed_m_per_s: self.speed_limit(),
                ..self.limits
            },
            chain,
            free,
            self.model.lengths(),
            &self.held,
            &pace,
            t,
            &mut cmd,
            &mut self.workspace,
        )?;
        if monitor {
            cmd.sigma_min_fixed = solve::fixed_base_sigma_min(
                &self.scenario,
                chain,
                free,
                &self.held,
                &mut self.workspace,
            )?;
        }
        self.watch(t, cmd)
    }

    /// Stage 1: straight to each leg's end at the commanded speed limit, the swimming
    /// loops' corners first, then the planned lengths. False once there.
    fn approach_step(&mut self, cmd: &mut Command) -> bool {
        let Some(plan) = self.plan else {
            return false;
        };
        let n = plan.joints;
        let (v, dt) = (self.speed_limit(), self.limits.period_s);
        let corners = plan.swim.map_or(0, |s| 4 * s.loops);
        let mut target = [0.0; MAX_JOINTS];
        loop {
            let Some(swim) = plan.swim.filter(|_| self.approach_leg < corners) else {
                target[..n].copy_from_slice(&plan.lengths[..n]);
                break;
            };
            swim.corner(
                &self.start_lengths[..n],
                self.approach_leg as usize,
                &mut target[..n],
            );
            let far = far_from(&target[..n], self.model.lengths());
            // A corner is passed within one step's travel of it, like the plan's end.
            if far > (v * dt).max(2.0 * self.limits.length_resolution_m) {
                break;
            }
            self.approach_leg += 1;
        }
        let l = self.model.lengths();
        let far = far_from(&target[..n], l);
        // Within one step's travel the plan is reached: stage 2's feedback takes it from
        // there (measured lengths come in encoder pulses, and chasing the last of them in
        // joint space would only dither).
        if far <= (v * dt).max(2.0 * self.limits.length_resolution_m) {
            return false;
        }
        let speed = (far / dt).min(v);
        for (r, (a, b)) in cmd.rates.iter_mut().zip(target[..n].iter().zip(l)) {
            *r = (a - b) / far * speed;
        }
        cmd.speed_scale = 1.0;
        true
    }

    /// The commanded speed limit of this step: the rig's, after the soft start.
    fn speed_limit(&self) -> f64 {
        let ramp = (self.steps as f64 / SOFT_START_STEPS as f64).min(1.0);
        self.limits.max_speed_m_per_s * ramp
    }

    /// Stall and singularity watch over stage 2.
    fn watch(&mut self, t: f64, cmd: Command) -> Result<Command, ControlError> {
        if cmd.sigma_min < self.scenario.ik.singular_sigma {
            self.singular_steps += 1;
            if self.singular_steps >= SINGULAR_STEPS {
                return Ok(self.finish(cmd, Outcome::Singular));
            }
        } else {
            self.singular_steps = 0;
        }
        if self.scenario.kind == Kind::SelfMotion {
            // Nothing to approach: the holds are the goal, and the pattern runs its time.
            return Ok(cmd);
        }
        let metric = cmd.position_error_m + cmd.angle_error_rad;
        if metric < 0.99 * self.progress.0 {
            self.progress = (metric, t);
        } else if t - self.progress.1 > self.scenario.ik.stall_window_s {
            let o = if cmd.locked_joints > 0 {
                Outcome::Limit
            } else {
                Outcome::Unreachable
            };
            return Ok(self.finish(cmd, o));
        }
        Ok(cmd)
    }

    fn finish(&mut self, mut cmd: Command, outcome: Outcome) -> Command {
        cmd.rates = [0.0; MAX_JOINTS];
        cmd.finished = Some(outcome);
        self.finished = Some(outcome);
        cmd
    }

    /// The controller's model of the structure (its own estimate, fed by the lengths).
    pub fn model(&self) -> &Tracker {
        &self.model
    }

    /// The scenario this controller runs.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The stage-1 plan, when the scenario has one.
    pub fn plan(&self) -> Option<&ApproachPlan> {
        self.plan.as_ref()
    }
}

/// The largest length difference between `a` and `b`, m.
fn far_from(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

/// The port goals of a scenario: (plane, port) for the docking plane and, for dual
/// docking, the free endplane.
pub fn goals(
    scenario: &Scenario,
    bays: usize,
    standoff_m: f64,
) -> Result<heapless::Vec<ApproachGoal, 2>, ControlError> {
    let mut out = heapless::Vec::new();
    let port: Port = scenario
        .docking_port
        .ok_or(ControlError::MissingPort)?
        .port();
    let _ = out.push(ApproachGoal {
        plane: bays,
        port,
        standoff_m,
    });
    if let Some(p) = &scenario.free_endplane_port {
        let _ = out.push(ApproachGoal {
            plane: 0,
            port: p.port(),
            standoff_m,
        });
    }
    Ok(out)
}
