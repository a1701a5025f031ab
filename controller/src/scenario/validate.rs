//! Validation of a scenario: every rule names the key it checks.

use super::{FinalDocking, Kind, Scenario};
use crate::keys::{self, positive, InvalidKey};
use crate::rig::Rig;

/// `approach.swim_loops_max` at most: more would take hours.
const MAX_SWIM_LOOPS: u32 = 64;

/// Why a scenario is refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// Neither a file nor a shipped scenario of that name.
    #[error("no scenario file {name} and no shipped scenario of that name (shipped: {shipped})")]
    Unknown {
        /// The name or path as given.
        name: String,
        /// The shipped scenarios' names, comma-separated.
        shipped: String,
    },
    /// The file exists but could not be read.
    #[error("cannot read scenario file {path}: {reason}")]
    Read {
        /// The path as given.
        path: String,
        /// The I/O error's text.
        reason: String,
    },
    /// Not TOML, or a key missing, unknown or of the wrong type (the parser's text).
    #[error("scenario is not valid TOML for a scenario: {0}")]
    Parse(String),
    /// A value that breaks a rule (also a section the scenario's kind requires, missing).
    #[error("scenario key `{key}`: {reason}")]
    Invalid {
        /// The key, dotted (`ik.gain_per_s`).
        key: &'static str,
        /// What the value breaks.
        reason: String,
    },
}

impl From<InvalidKey> for ScenarioError {
    fn from(e: InvalidKey) -> Self {
        ScenarioError::Invalid {
            key: e.key,
            reason: e.reason,
        }
    }
}

fn invalid(key: &'static str, reason: impl Into<String>) -> ScenarioError {
    keys::invalid(key, reason).into()
}

fn finite3(key: &'static str, v: &[f64; 3]) -> Result<(), ScenarioError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be three finite numbers, got {v:?}"),
        ))
    }
}

fn direction(key: &'static str, v: &[f64; 3]) -> Result<(), ScenarioError> {
    finite3(key, v)?;
    if v.iter().map(|x| x * x).sum::<f64>() < 1e-12 {
        return Err(invalid(key, "must not be the zero vector"));
    }
    Ok(())
}

fn required<T>(key: &'static str, kind: Kind, v: &Option<T>) -> Result<(), ScenarioError> {
    match v {
        Some(_) => Ok(()),
        None => Err(invalid(key, format!("required by kind {kind:?}"))),
    }
}

/// `value` (named `key`) must not exceed `bound` (named `bound_key`).
fn at_most(
    key: &'static str,
    value: f64,
    bound_key: &str,
    bound: f64,
) -> Result<(), ScenarioError> {
    if value <= bound {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("{value} must not exceed {bound_key} ({bound})"),
        ))
    }
}

impl Scenario {
    /// The final docking treatment's zone, tolerance and speeds against `[tolerance]` and
    /// `[ik]`: the zone holds the docked tolerance, the final tolerance is inside it, and
    /// the final speeds slow down, never up.
    fn validate_final_docking(&self, f: &FinalDocking) -> Result<(), ScenarioError> {
        let (tol, ik) = (&self.tolerance, &self.ik);
        for (key, value) in [
            ("final_docking.capture_position_m", f.capture_position_m),
            ("final_docking.capture_angle_rad", f.capture_angle_rad),
            ("final_docking.position_m", f.position_m),
            ("final_docking.angle_rad", f.angle_rad),
            ("final_docking.max_speed_m_per_s", f.max_speed_m_per_s),
            (
                "final_docking.max_angular_speed_rad_per_s",
                f.max_angular_speed_rad_per_s,
            ),
            ("final_docking.model_gap_m", f.model_gap_m),
        ] {
            positive(key, value)?;
        }
        at_most(
            "final_docking.position_m",
            f.position_m,
            "tolerance.position_m",
            tol.position_m,
        )?;
        at_most(
            "final_docking.angle_rad",
            f.angle_rad,
            "tolerance.angle_rad",
            tol.angle_rad,
        )?;
        at_most(
            "tolerance.position_m",
            tol.position_m,
            "final_docking.capture_position_m",
            f.capture_position_m,
        )?;
        at_most(
            "tolerance.angle_rad",
            tol.angle_rad,
            "final_docking.capture_angle_rad",
            f.capture_angle_rad,
        )?;
        if f.position_m + f.model_gap_m > tol.position_m {
            return Err(invalid(
                "final_docking.model_gap_m",
                format!(
                    "{} plus final_docking.position_m ({}) must fit inside tolerance.position_m \
                     ({}): a model that far off could leave the truth outside the tolerance",
                    f.model_gap_m, f.position_m, tol.position_m
                ),
            ));
        }
        at_most(
            "final_docking.max_speed_m_per_s",
            f.max_speed_m_per_s,
            "ik.max_speed_m_per_s",
            ik.max_speed_m_per_s,
        )?;
        at_most(
            "final_docking.max_angular_speed_rad_per_s",
            f.max_angular_speed_rad_per_s,
            "ik.max_angular_speed_rad_per_s",
            ik.max_angular_speed_rad_per_s,
        )
    }

    pub(super) fn validate(&self, rig: &Rig) -> Result<(), ScenarioError> {
        let bays = rig.bays;
        if self.name.trim().is_empty() {
            return Err(invalid("name", "must not be empty"));
        }
        let (lo, hi) = (
            rig.actuator.soft_min_length_m,
            rig.actuator.soft_max_length_m,
        );
        if !(lo..=hi).contains(&self.start_length_m) {
            return Err(invalid(
                "start_length_m",
                format!(
                    "{} m is outside the rig's soft stroke range {lo}..{hi} m",
                    self.start_length_m
                ),
            ));
        }
        positive("time_limit_s", self.time_limit_s)?;
        positive("tolerance.position_m", self.tolerance.position_m)?;
        positive("tolerance.angle_rad", self.tolerance.angle_rad)?;
        let ik = &self.ik;
        positive("ik.gain_per_s", ik.gain_per_s)?;
        positive("ik.max_speed_m_per_s", ik.max_speed_m_per_s)?;
        positive(
            "ik.max_angular_speed_rad_per_s",
            ik.max_angular_speed_rad_per_s,
        )?;
        positive("ik.stroke_margin_m", ik.stroke_margin_m)?;
        positive("ik.stroke_gain_m_per_s", ik.stroke_gain_m_per_s)?;
        positive("ik.damping_sigma", ik.damping_sigma)?;
        positive("ik.damping_lambda", ik.damping_lambda)?;
        positive("ik.lower_level_lambda", ik.lower_level_lambda)?;
        positive("ik.singular_sigma", ik.singular_sigma)?;
        positive("ik.stall_window_s", ik.stall_window_s)?;
        if ik.singular_sigma >= ik.damping_sigma {
            return Err(invalid(
                "ik.singular_sigma",
                "must be below ik.damping_sigma (damping acts before the run is stopped)",
            ));
        }
        if let Some(f) = &self.final_docking {
            self.validate_final_docking(f)?;
        }
        for (key, port) in [
            ("docking_port", &self.docking_port),
            ("free_endplane_port", &self.free_endplane_port),
        ] {
            if let Some(p) = port {
                finite3(key, &p.centre_m)?;
                direction(key, &p.axis)?;
            }
        }
        if let Some(a) = &self.approach {
            if !(a.standoff_m.is_finite() && a.standoff_m >= 0.0) {
                return Err(invalid(
                    "approach.standoff_m",
                    "must be a finite number >= 0",
                ));
            }
            if a.swim_loops_max > MAX_SWIM_LOOPS {
                return Err(invalid(
                    "approach.swim_loops_max",
                    "must be at most 64 (each loop takes minutes)",
                ));
            }
        }
        for o in &self.obstacles {
            finite3("obstacle.centre_m", &o.centre_m)?;
            positive("obstacle.radius_m", o.radius_m)?;
            positive("obstacle.clearance_m", o.clearance_m)?;
            positive("obstacle.influence_m", o.influence_m)?;
            if o.influence_m <= o.clearance_m {
                return Err(invalid(
                    "obstacle.influence_m",
                    "must exceed obstacle.clearance_m",
                ));
            }
        }
        if let Some(p) = &self.pattern {
            if p.plane == 0 || p.plane >= bays {
                return Err(invalid(
                    "pattern.plane",
                    format!(
                        "must be an inner passive plane 1..={}, got {}",
                        bays - 1,
                        p.plane
                    ),
                ));
            }
            direction("pattern.axis", &p.axis)?;
            positive("pattern.amplitude_m_per_s", p.amplitude_m_per_s)?;
            positive("pattern.period_s", p.period_s)?;
            positive("pattern.duration_s", p.duration_s)?;
        }
        if let Some(r) = &self.free_endplane_rotation {
            direction("free_endplane_rotation.axis", &r.axis)?;
            positive(
                "free_endplane_rotation.amplitude_rad_per_s",
                r.amplitude_rad_per_s,
            )?;
            positive("free_endplane_rotation.period_s", r.period_s)?;
        }
        if self.kind != Kind::SelfMotion {
            required("final_docking", self.kind, &self.final_docking)?;
        }
        match self.kind {
            Kind::Docking | Kind::Pseudokinematic => {
                required("docking_port", self.kind, &self.docking_port)?
            }
            Kind::DockingObstacle => {
                required("docking_port", self.kind, &self.docking_port)?;
                if self.obstacles.is_empty() {
                    return Err(invalid(
                        "obstacle",
                        "kind docking-obstacle needs at least one [[obstacle]]",
                    ));
                }
            }
            Kind::DualDocking => {
                required("docking_port", self.kind, &self.docking_port)?;
                required("free_endplane_port", self.kind, &self.free_endplane_port)?;
            }
            Kind::SelfMotion => required("pattern", self.kind, &self.pattern)?,
        }
        if self.kind == Kind::Pseudokinematic {
            required(
                "free_endplane_rotation",
                self.kind,
                &self.free_endplane_rotation,
            )?;
        }
        if self.obstacles.len() > crate::capacity::MAX_OBSTACLES {
            return Err(invalid(
                "obstacle",
                format!("at most {} obstacles", crate::capacity::MAX_OBSTACLES),
            ));
        }
        Ok(())
    }
}
