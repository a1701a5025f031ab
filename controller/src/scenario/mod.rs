//! Scenarios: what a run must achieve (ports, tolerances, obstacles, patterns), read from
//! TOML and validated like the rig file. The shipped scenarios under `scenarios/` are
//! embedded, so `--scenario docking` needs no file.

mod validate;

use crate::rig::Rig;
use nalgebra::Vector3;
use serde::Deserialize;
use std::path::Path;

pub use validate::ScenarioError;

/// The scenarios shipped under `scenarios/`, embedded: (name, TOML).
pub const SHIPPED: [(&str, &str); 5] = [
    ("docking", include_str!("../../../scenarios/docking.toml")),
    (
        "docking-obstacle",
        include_str!("../../../scenarios/docking-obstacle.toml"),
    ),
    (
        "dual-docking",
        include_str!("../../../scenarios/dual-docking.toml"),
    ),
    (
        "self-motion",
        include_str!("../../../scenarios/self-motion.toml"),
    ),
    (
        "pseudokinematic",
        include_str!("../../../scenarios/pseudokinematic.toml"),
    ),
];

/// Which of the paper's control schemes a scenario runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// §V: dock the docking plane (stage 1 without inverse kinematics, stage 2 with).
    Docking,
    /// §III.C.1: docking while passive planes keep clear of obstacles (first order) and the
    /// free endplane is held (second order, Eq. 18).
    DockingObstacle,
    /// §III.C.2: both endplanes dock at once.
    DualDocking,
    /// §III.C.3, Eq. 20: both endplanes held while a passive plane follows a pattern.
    SelfMotion,
    /// §IV.B, Eqs. 21-23: docking with the free endplane's rotation prescribed.
    Pseudokinematic,
}

/// A validated scenario.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A short name for logs and summaries (not empty).
    pub name: String,
    /// One sentence on what the run does (optional in the file).
    #[serde(default)]
    pub description: String,
    /// Which control scheme runs, and so which of the optional sections are required.
    pub kind: Kind,
    /// Every actuator's length at the start (the straight configuration), m; inside the
    /// rig's soft range.
    pub start_length_m: f64,
    /// The run stops with outcome "timeout" after this much simulated time, s.
    pub time_limit_s: f64,
    /// `[tolerance]`: when a plane counts as docked (judged by the truth where there is
    /// one: the plant offline, the emulator's ground truth on the trio).
    pub tolerance: Tolerance,
    /// `[final_docking]`: the final docking treatment inside a capture zone (every kind with
    /// a port).
    pub final_docking: Option<FinalDocking>,
    /// `[ik]`: stage 2's task rates, damping, stroke avoidance and stop rules.
    pub ik: IkSettings,
    /// The docking plane's port (all kinds but self-motion).
    pub docking_port: Option<PortSpec>,
    /// The free endplane's port (dual-docking).
    pub free_endplane_port: Option<PortSpec>,
    /// Stage 1 (docking kinds): a joint-space approach planned without inverse kinematics.
    pub approach: Option<Approach>,
    /// `[[obstacle]]`: spheres the passive planes' centroids keep clear of (docking-obstacle;
    /// at most [`MAX_OBSTACLES`](crate::capacity::MAX_OBSTACLES)).
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<Obstacle>,
    /// Docking-obstacle: hold the free endplane still as the second-order task (Eq. 18).
    #[serde(default)]
    pub hold_free_endplane: bool,
    /// Self-motion: the passive plane's velocity pattern.
    pub pattern: Option<PlanePattern>,
    /// Pseudokinematic: the free endplane's prescribed angular velocity.
    pub free_endplane_rotation: Option<RotationPattern>,
}

/// A port: where a plane's centroid goes and which way its outward normal points.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PortSpec {
    /// The port's centre, inertial, m: where the plane's centroid goes.
    pub centre_m: [f64; 3],
    /// Approach axis (need not be unit): the docked plane's outward normal.
    pub axis: [f64; 3],
}

impl PortSpec {
    /// The port as the model uses it.
    pub fn port(&self) -> crate::model::port::Port {
        crate::model::port::Port::new(Vector3::from(self.centre_m), &Vector3::from(self.axis))
    }
}

/// When a plane counts as docked.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerance {
    /// Largest centroid-to-port-centre distance that counts as docked, m.
    pub position_m: f64,
    /// Largest angle between the outward normal and the port's axis that counts as
    /// docked, rad.
    pub angle_rad: f64,
}

/// The final docking treatment (paper §VI: a precisely defined trajectory matters only in
/// the final docking). Once every port's error is inside the capture zone, the centroid and
/// the normal are commanded no faster than the final speeds, and the run counts as docked
/// (by the controller's estimate) only when the errors are inside the final tolerance, a
/// fraction of `[tolerance]`: the margin that keeps the truth inside `[tolerance]` when
/// the model is slightly off.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FinalDocking {
    /// The treatment starts once every port's centroid error is at most this, m
    /// (at least `tolerance.position_m`).
    pub capture_position_m: f64,
    /// ... and every normal's angle error at most this, rad (at least
    /// `tolerance.angle_rad`).
    pub capture_angle_rad: f64,
    /// Inside the zone the estimate must reach this centroid error before "docked", m
    /// (at most `tolerance.position_m`).
    pub position_m: f64,
    /// ... and this angle error, rad (at most `tolerance.angle_rad`).
    pub angle_rad: f64,
    /// Largest commanded centroid speed inside the zone, m/s (at most
    /// `ik.max_speed_m_per_s`).
    pub max_speed_m_per_s: f64,
    /// Largest commanded rate of the normal's angles inside the zone, rad/s (at most
    /// `ik.max_angular_speed_rad_per_s`).
    pub max_angular_speed_rad_per_s: f64,
    /// The largest distance between the model's docking-plane centroid and the true one
    /// over a launched run on the rig emulator, m (measured, and checked by the trio's
    /// tests): on real drives, where only the model exists, what the run states of its
    /// model. `position_m` plus this must fit inside `tolerance.position_m`.
    pub model_gap_m: f64,
}

/// Stage 2 (inverse kinematics) settings.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IkSettings {
    /// Errors shrink at this rate once close, 1/s: the time to go is at least 1/gain.
    pub gain_per_s: f64,
    /// Largest commanded speed of a port-bound centroid, m/s.
    pub max_speed_m_per_s: f64,
    /// Largest commanded rate of a normal's angles (φ, θ), rad/s.
    pub max_angular_speed_rad_per_s: f64,
    /// Stroke avoidance acts within this distance of a soft limit, m (stage 1's targets
    /// also keep this far inside).
    pub stroke_margin_m: f64,
    /// Null-space push ḋ_r (Eq. 9, here in actuator rates) away from a soft limit: its size
    /// at the limit, m/s.
    pub stroke_gain_m_per_s: f64,
    /// Damping switches on below this smallest singular value (of the actuator-rate task
    /// Jacobian, m/m and rad/m).
    pub damping_sigma: f64,
    /// Largest damping factor λ of the main task.
    pub damping_lambda: f64,
    /// Largest damping factor λ of the lower-priority levels (they meet their
    /// singularities whenever the higher levels use up their freedom).
    pub lower_level_lambda: f64,
    /// The run stops as singular when the task Jacobian's smallest singular value stays
    /// below this.
    pub singular_sigma: f64,
    /// The run stops as unreachable (or limit) when the error has not shrunk by 1% over
    /// this long, s.
    pub stall_window_s: f64,
}

/// Stage 1: move every bay along one bend-and-stretch pattern in joint space to a
/// configuration chosen by searching the free-floating model, until near the port(s).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Approach {
    /// Stage 1 aims at a point this far before the port along its axis, m.
    pub standoff_m: f64,
    /// Swimming loops stage 1 may make first, to turn the structure toward a port the
    /// approach alone does not reach (`control::swim`); each takes some 290 s on the
    /// paper's rig. 0 (the default): none.
    #[serde(default)]
    pub swim_loops_max: u32,
}

/// A spherical obstacle that every passive plane's centroid must keep clear of.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// The sphere's centre, inertial, m.
    pub centre_m: [f64; 3],
    /// The sphere's radius, m.
    pub radius_m: f64,
    /// Minimum distance between a centroid and the obstacle's surface, m.
    pub clearance_m: f64,
    /// The avoidance task (Eq. 19) switches on within this distance of the surface, m.
    pub influence_m: f64,
}

/// Self-motion: passive plane `plane`'s centroid velocity along `axis` follows
/// `amplitude · sin(2π t / period)` for `duration`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanePattern {
    /// The inner passive plane that moves, 1..=N−1.
    pub plane: usize,
    /// Direction of the commanded velocity component, inertial (need not be unit).
    pub axis: [f64; 3],
    /// Peak commanded speed, m/s.
    pub amplitude_m_per_s: f64,
    /// Period of the sine, s.
    pub period_s: f64,
    /// How long the pattern runs; the run ends with "pattern-completed" after it, s.
    pub duration_s: f64,
}

/// Pseudokinematic: the free endplane's angular velocity is `axis · amplitude ·
/// sin(2π t / period)` (inertial), until docked.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationPattern {
    /// Rotation axis, inertial (need not be unit).
    pub axis: [f64; 3],
    /// Peak angular speed Φ̇_0, rad/s.
    pub amplitude_rad_per_s: f64,
    /// Period of the sine, s.
    pub period_s: f64,
}

impl Scenario {
    /// Parses and validates a scenario for `rig`.
    pub fn from_toml_str(text: &str, rig: &Rig) -> Result<Scenario, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        s.validate(rig)?;
        Ok(s)
    }

    /// Reads a scenario file, or a shipped scenario by name.
    pub fn load(name_or_path: &str, rig: &Rig) -> Result<Scenario, ScenarioError> {
        if let Some((_, text)) = SHIPPED.iter().find(|(n, _)| *n == name_or_path) {
            return Scenario::from_toml_str(text, rig);
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            return Err(ScenarioError::Unknown {
                name: name_or_path.to_string(),
                shipped: SHIPPED
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Read {
            path: name_or_path.to_string(),
            reason: e.to_string(),
        })?;
        Scenario::from_toml_str(&text, rig)
    }
}
