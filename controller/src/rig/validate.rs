//! Validation of a rig description: every rule names the key it checks.

use super::{Rig, SERVO_SETTLING_LAGS};
use crate::keys::{self, non_negative, positive, InvalidKey};
use crate::model::bay::BayGeometry;
use crate::model::ModelError;
use crate::MAX_BAYS;
use nalgebra::Vector3;

/// Grid points per actuator over the soft stroke range when checking a bay's workspace.
const WORKSPACE_GRID: usize = 7;
/// Smallest acceptable σ_min/σ_max of ∂l/∂d inside the stroke range.
const MIN_BAY_CONDITIONING: f64 = 1e-3;

/// Why a rig description is refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RigError {
    /// The file could not be read.
    #[error("cannot read rig file {path}: {reason}")]
    Read {
        /// The path as given.
        path: String,
        /// The I/O error's text.
        reason: String,
    },
    /// Not TOML, or a key missing, unknown or of the wrong type (the parser's text).
    #[error("rig file is not valid TOML for a rig: {0}")]
    Parse(String),
    /// A value that breaks a rule.
    #[error("rig key `{key}`: {reason}")]
    Invalid {
        /// The key, dotted (`actuator.stroke_m`).
        key: &'static str,
        /// What the value breaks.
        reason: String,
    },
}

impl From<InvalidKey> for RigError {
    fn from(e: InvalidKey) -> Self {
        RigError::Invalid {
            key: e.key,
            reason: e.reason,
        }
    }
}

fn invalid(key: &'static str, reason: impl Into<String>) -> RigError {
    keys::invalid(key, reason).into()
}

const SOFT_RANGE: &str = "actuator.soft_min_length_m..actuator.soft_max_length_m";

fn singular(at_lengths: &str) -> RigError {
    invalid(
        SOFT_RANGE,
        format!("a bay meets its own singularity (dl/dd loses rank) at lengths {at_lengths} inside the soft range"),
    )
}

impl Rig {
    /// Checks every rule; the first broken one is returned.
    pub(super) fn validate(&self) -> Result<(), RigError> {
        if !(1..=MAX_BAYS).contains(&self.bays) {
            return Err(invalid(
                "bays",
                format!("must be 1..={MAX_BAYS}, got {}", self.bays),
            ));
        }
        let g = &self.geometry;
        positive(
            "geometry.passive_batten_length_m",
            g.passive_batten_length_m,
        )?;
        positive("geometry.diagonal_length_m", g.diagonal_length_m)?;
        let a = &self.actuator;
        positive("actuator.min_length_m", a.min_length_m)?;
        positive("actuator.stroke_m", a.stroke_m)?;
        positive("actuator.soft_min_length_m", a.soft_min_length_m)?;
        positive("actuator.soft_max_length_m", a.soft_max_length_m)?;
        positive(
            "actuator.mechanical_max_length_m",
            a.mechanical_max_length_m,
        )?;
        let m = &self.mass;
        positive("mass.batten_kg", m.batten_kg)?;
        non_negative("mass.active_actuator_unit_kg", m.active_actuator_unit_kg)?;
        non_negative("mass.passive_actuator_unit_kg", m.passive_actuator_unit_kg)?;
        non_negative("mass.diagonal_kg", m.diagonal_kg)?;
        non_negative("mass.hinge_kg", m.hinge_kg)?;
        let mo = &self.motor;
        non_negative("motor.rated_power_w", mo.rated_power_w)?;
        non_negative("motor.rated_torque_n_m", mo.rated_torque_n_m)?;
        non_negative("motor.rated_current_a", mo.rated_current_a)?;
        positive("motor.rated_speed_rad_per_s", mo.rated_speed_rad_per_s)?;
        if mo.encoder_pulses_per_rev == 0 {
            return Err(invalid("motor.encoder_pulses_per_rev", "must be > 0"));
        }
        positive(
            "motor.screw_turns_per_motor_turn",
            mo.screw_turns_per_motor_turn,
        )?;
        positive("motor.screw_pitch_m", mo.screw_pitch_m)?;
        positive(
            "drive.acceleration_m_per_s2",
            self.drive.acceleration_m_per_s2,
        )?;
        positive(
            "drive.following_error_limit_m",
            self.drive.following_error_limit_m,
        )?;
        positive("drive.watchdog_s", self.drive.watchdog_s)?;
        positive("drive.servo_lag_s", self.drive.servo_lag_s)?;
        positive("control.period_s", self.control.period_s)?;
        let margin = self.drive.speed_margin;
        let least = self.minimum_speed_margin();
        if !(margin.is_finite() && (least..1.0).contains(&margin)) {
            return Err(invalid(
                "drive.speed_margin",
                format!(
                    "{margin} must be at least {least:.3} (rated speed / acceleration plus \
                     {SERVO_SETTLING_LAGS} servo lags, over the control period) and below 1"
                ),
            ));
        }
        self.validate_stroke()?;
        self.validate_supervisor()?;
        self.validate_workspace()
    }

    fn validate_stroke(&self) -> Result<(), RigError> {
        let a = &self.actuator;
        let full = a.min_length_m + a.stroke_m;
        if full > a.mechanical_max_length_m {
            return Err(invalid(
                "actuator.stroke_m",
                format!(
                    "min length + stroke = {full} m exceeds the mechanical maximum {} m",
                    a.mechanical_max_length_m
                ),
            ));
        }
        if a.soft_min_length_m < a.min_length_m {
            return Err(invalid(
                "actuator.soft_min_length_m",
                format!(
                    "{} m is below the member's min length {} m",
                    a.soft_min_length_m, a.min_length_m
                ),
            ));
        }
        if a.soft_max_length_m > full {
            return Err(invalid(
                "actuator.soft_max_length_m",
                format!(
                    "{} m is beyond min length + stroke = {full} m",
                    a.soft_max_length_m
                ),
            ));
        }
        if a.soft_min_length_m >= a.soft_max_length_m {
            return Err(invalid(
                "actuator.soft_max_length_m",
                format!("must exceed soft_min_length_m = {} m", a.soft_min_length_m),
            ));
        }
        Ok(())
    }

    fn validate_supervisor(&self) -> Result<(), RigError> {
        let s = &self.supervisor;
        let pairs = [
            (
                "supervisor.sigma_task_slow",
                s.sigma_task_slow,
                "supervisor.sigma_task_stop",
                s.sigma_task_stop,
            ),
            (
                "supervisor.sigma_jd_slow",
                s.sigma_jd_slow,
                "supervisor.sigma_jd_stop",
                s.sigma_jd_stop,
            ),
            (
                "supervisor.manipulability_slow",
                s.manipulability_slow,
                "supervisor.manipulability_stop",
                s.manipulability_stop,
            ),
        ];
        for (slow_key, slow, stop_key, stop) in pairs {
            positive(slow_key, slow)?;
            positive(stop_key, stop)?;
            if stop >= slow {
                return Err(invalid(
                    stop_key,
                    format!("{stop} must be below {slow_key} = {slow}"),
                ));
            }
        }
        non_negative("supervisor.stroke_margin_m", s.stroke_margin_m)?;
        let a = &self.actuator;
        let half_soft = (a.soft_max_length_m - a.soft_min_length_m) / 2.0;
        if s.stroke_margin_m >= half_soft {
            return Err(invalid(
                "supervisor.stroke_margin_m",
                format!(
                    "{} m must be below half the soft range, {half_soft} m",
                    s.stroke_margin_m
                ),
            ));
        }
        non_negative(
            "supervisor.rate_tolerance_m_per_s",
            s.rate_tolerance_m_per_s,
        )?;
        let rated = self.rated_actuator_speed_m_per_s();
        if s.rate_tolerance_m_per_s >= rated {
            return Err(invalid(
                "supervisor.rate_tolerance_m_per_s",
                format!(
                    "{} m/s must be below the rated actuator speed {rated} m/s",
                    s.rate_tolerance_m_per_s
                ),
            ));
        }
        if s.comm_timeout_steps == 0 {
            return Err(invalid("supervisor.comm_timeout_steps", "must be >= 1"));
        }
        // At least a few periods: a latch must be seen (and reset) before it ends the run.
        let shortest = 4.0 * self.control.period_s;
        if !(s.latch_timeout_s.is_finite() && s.latch_timeout_s >= shortest) {
            return Err(invalid(
                "supervisor.latch_timeout_s",
                format!(
                    "{} is not a duration >= 4 control periods ({shortest} s)",
                    s.latch_timeout_s
                ),
            ));
        }
        Ok(())
    }

    /// Every combination of lengths on a grid over the soft range must close the diagonals
    /// and keep ∂l/∂d well conditioned.
    fn validate_workspace(&self) -> Result<(), RigError> {
        let g = &self.geometry;
        let bay = BayGeometry::new(g.passive_batten_length_m, g.diagonal_length_m)
            .map_err(|e| invalid("geometry.diagonal_length_m", e.to_string()))?;
        let (lo, hi) = (
            self.actuator.soft_min_length_m,
            self.actuator.soft_max_length_m,
        );
        let at = |i: usize| lo + (hi - lo) * i as f64 / (WORKSPACE_GRID - 1) as f64;
        let straight = bay
            .straight((lo + hi) / 2.0, 1)
            .map_err(|e| invalid("geometry.diagonal_length_m", format!("mid-stroke bay: {e}")))?;
        for i in 0..WORKSPACE_GRID {
            for j in 0..WORKSPACE_GRID {
                for k in 0..WORKSPACE_GRID {
                    let l = Vector3::new(at(i), at(j), at(k));
                    let at_lengths = format!("[{:.4}, {:.4}, {:.4}] m", l.x, l.y, l.z);
                    let pose = bay.solve_lengths(&l, &straight.d, 1).map_err(|e| match e {
                        ModelError::BaySingular { .. } => singular(&at_lengths),
                        e => invalid(
                            SOFT_RANGE,
                            format!("the diagonals cannot close at lengths {at_lengths} inside the soft range ({e})"),
                        ),
                    })?;
                    let sv = pose.length_jacobian.singular_values();
                    if sv.min() < MIN_BAY_CONDITIONING * sv.max() {
                        return Err(singular(&at_lengths));
                    }
                }
            }
        }
        Ok(())
    }
}
