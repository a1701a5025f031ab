//! The rig description: geometry, actuators, masses, motors, drives and control period,
//! read from TOML (every key carries its unit) and validated before anything uses it.
//!
//! The paper's rig (`config/rig.toml`) is embedded, so no file is needed to run.

mod validate;

use serde::Deserialize;
use std::path::Path;

pub use validate::RigError;

/// The embedded default: the paper's 4-bay rig.
pub const PAPER_RIG_TOML: &str = include_str!("../../../config/rig.toml");

/// Servo lags a drive needs after its generator stops to be within a fifth of its running
/// lag of the target (e^−1.6 ≈ 0.2): what [`Rig::minimum_speed_margin`] allows for.
pub const SERVO_SETTLING_LAGS: f64 = 1.6;

/// A validated rig description. Construct it only through [`Rig::from_toml_str`],
/// [`Rig::load`] or [`Rig::paper_default`], which validate.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    /// Number of bays N (1..=16).
    pub bays: usize,
    /// `[geometry]`: the fixed member lengths s_p and L_d.
    pub geometry: Geometry,
    /// `[actuator]`: the active battens' stroke and the ranges kept.
    pub actuator: Actuator,
    /// `[mass]`: the component masses of Table 2.
    pub mass: Mass,
    /// `[motor]`: the servo, encoder, gear and ball screw of Table 3.
    pub motor: Motor,
    /// `[drive]`: the drive chain's ramp, following-error limit and watchdog.
    pub drive: Drive,
    /// `[control]`: the control period.
    pub control: Control,
    /// `[supervisor]`: the supervisor's thresholds.
    pub supervisor: SupervisorLimits,
}

/// Fixed member lengths.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// s_p: battens of the passive planes (fixed), m.
    pub passive_batten_length_m: f64,
    /// L_d: every diagonal (fixed), m.
    pub diagonal_length_m: f64,
}

/// The active battens (ball-screw actuators).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuator {
    /// Length fully retracted, m: encoder count 0 on the bus.
    pub min_length_m: f64,
    /// Travel from `min_length_m` to full extension, m.
    pub stroke_m: f64,
    /// Lower end of the range the controller and the supervisor keep, m (≥ `min_length_m`).
    pub soft_min_length_m: f64,
    /// Upper end of that range, m (≤ `min_length_m + stroke_m`).
    pub soft_max_length_m: f64,
    /// The member's limiter, m: the supervisor stops beyond it (≥ `min_length_m +
    /// stroke_m`).
    pub mechanical_max_length_m: f64,
}

/// Component masses (Table 2) at node level.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mass {
    /// Every batten, a uniform rod (ball screw, ball unit and pipe unit), kg.
    pub batten_kg: f64,
    /// Motor with encoder at an active batten's midpoint (driven), kg.
    pub active_actuator_unit_kg: f64,
    /// Motor without encoder at a passive batten's midpoint (never driven), kg.
    pub passive_actuator_unit_kg: f64,
    /// Every diagonal, a uniform rod, kg.
    pub diagonal_kg: f64,
    /// Every hinge, a point mass at its node, kg.
    pub hinge_kg: f64,
}

/// The DC servo, encoder, gear and ball screw (Table 3).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    /// Rated power, W (Table 3; recorded, not used by the code).
    pub rated_power_w: f64,
    /// Rated torque, N·m (Table 3's 3.0 kg·cm; recorded, not used by the code).
    pub rated_torque_n_m: f64,
    /// Rated current, A (Table 3; recorded, not used by the code).
    pub rated_current_a: f64,
    /// Rated motor speed, rad/s (55 rpm): with the gear and screw, the fastest actuator
    /// rate ([`Rig::rated_actuator_speed_m_per_s`]).
    pub rated_speed_rad_per_s: f64,
    /// Encoder pulses per motor revolution.
    pub encoder_pulses_per_rev: u32,
    /// Screw turns per motor turn (the gear "step-up 1:3" read as 3).
    pub screw_turns_per_motor_turn: f64,
    /// Ball-screw lead: actuator travel per screw turn, m.
    pub screw_pitch_m: f64,
}

/// Drive-chain settings (PMC-2(98)H, HS-330-05).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drive {
    /// Ramp the drives start with and decelerate to a stop with, m/s².
    pub acceleration_m_per_s2: f64,
    /// Overflow: commanded minus encoder position beyond this faults the axis, m.
    pub following_error_limit_m: f64,
    /// An axis decelerates to a stop when no valid command came for this long, s.
    pub watchdog_s: f64,
    /// Time constant of the drive's following: the servo follows the pulse generator as a
    /// first-order lag of this much, s (the rig emulator's drives follow so).
    pub servo_lag_s: f64,
    /// Share of the rated speed the controller keeps in reserve: it commands at most
    /// `(1 − speed_margin)` × rated ([`Rig::commanded_speed_limit_m_per_s`]), so that one
    /// step's travel, ramped up from rest and down to rest again at
    /// `acceleration_m_per_s2`, with the servo's lag settled, is done inside the step. The
    /// drives then stand at their targets when the next step starts: the lengths read
    /// back are the step's start, the next step's start is where the model predicts it,
    /// and the drives never have a lag to catch up at full speed. At least
    /// [`Rig::minimum_speed_margin`].
    pub speed_margin: f64,
}

/// Control timing.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Control {
    /// One control step, s: every actuator rate is constant for this long.
    pub period_s: f64,
}

/// The supervisor's thresholds (`controller::supervision`): singularity measures, the stroke
/// margin, the rate tolerance and how long an axis may go unmeasured. The following error
/// limit is [`Drive::following_error_limit_m`], the rated speed
/// [`Rig::rated_actuator_speed_m_per_s`].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisorLimits {
    /// σ_min of the task Jacobian below this: rates scaled down (linearly to 0 at the stop).
    pub sigma_task_slow: f64,
    /// σ_min of the task Jacobian at or below this: held.
    pub sigma_task_stop: f64,
    /// σ_min of "J_d" below this: rates scaled down. The supervisor's J_d is the fixed-base
    /// docking Jacobian (free endplane held, `Command::sigma_min_fixed`, payload
    /// `sigma_min_jd`), not Eq. 21a's J_d.
    pub sigma_jd_slow: f64,
    /// σ_min of "J_d" (as for `sigma_jd_slow`) at or below this: held.
    pub sigma_jd_stop: f64,
    /// Manipulability below this: rates scaled down.
    pub manipulability_slow: f64,
    /// Manipulability at or below this: held.
    pub manipulability_stop: f64,
    /// How far a predicted length may pass the soft range (held beyond) or the mechanical
    /// range (emergency stop beyond), m.
    pub stroke_margin_m: f64,
    /// Rates up to the rated speed plus this pass unscaled, m/s.
    pub rate_tolerance_m_per_s: f64,
    /// Consecutive actuator states with an unmeasured axis that latch an emergency stop.
    pub comm_timeout_steps: u32,
    /// How long a latch (the supervisor's or the proxy's) may hold the run without a reset
    /// before the run ends with its reason, s of rig time.
    pub latch_timeout_s: f64,
}

impl Rig {
    /// Parses and validates a rig description.
    pub fn from_toml_str(text: &str) -> Result<Rig, RigError> {
        let rig: Rig = toml::from_str(text).map_err(|e| RigError::Parse(e.to_string()))?;
        rig.validate()?;
        Ok(rig)
    }

    /// Reads, parses and validates a rig file.
    pub fn load(path: &Path) -> Result<Rig, RigError> {
        let text = std::fs::read_to_string(path).map_err(|e| RigError::Read {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Rig::from_toml_str(&text)
    }

    /// The rig file at `path`, or the paper's rig (embedded) without one: what every
    /// process's `--rig` option means.
    pub fn load_or_default(path: Option<&Path>) -> Result<Rig, RigError> {
        match path {
            Some(p) => Rig::load(p),
            None => Ok(Rig::paper_default()),
        }
    }

    /// The paper's 4-bay rig, embedded in the binary.
    pub fn paper_default() -> Rig {
        // The embedded file is validated by a unit test, so this cannot fail at run time.
        Rig::from_toml_str(PAPER_RIG_TOML).expect("embedded rig file is valid")
    }

    /// Number of actuators: three per bay.
    pub fn actuator_count(&self) -> usize {
        3 * self.bays
    }

    /// Actuator travel per encoder pulse, m (the screw turns `screw_turns_per_motor_turn`
    /// times per motor turn; `docs/model.md` reads the gear "step-up 1:3" that way).
    pub fn metres_per_pulse(&self) -> f64 {
        self.motor.screw_pitch_m * self.motor.screw_turns_per_motor_turn
            / f64::from(self.motor.encoder_pulses_per_rev)
    }

    /// The structural model this rig describes.
    pub fn model(&self) -> crate::model::VgtModel {
        let g = &self.geometry;
        let m = &self.mass;
        let geometry =
            crate::model::bay::BayGeometry::new(g.passive_batten_length_m, g.diagonal_length_m)
                .expect("validated geometry");
        let masses = crate::model::mass::ComponentMasses {
            batten_kg: m.batten_kg,
            active_actuator_unit_kg: m.active_actuator_unit_kg,
            passive_actuator_unit_kg: m.passive_actuator_unit_kg,
            diagonal_kg: m.diagonal_kg,
            hinge_kg: m.hinge_kg,
        };
        crate::model::VgtModel::new(self.bays, geometry, &masses).expect("validated bay count")
    }

    /// Mid-stroke length of the soft range, m: the paper's straight start configuration.
    pub fn mid_stroke_m(&self) -> f64 {
        (self.actuator.soft_min_length_m + self.actuator.soft_max_length_m) / 2.0
    }

    /// Actuator speed at the motor's rated speed, m/s.
    pub fn rated_actuator_speed_m_per_s(&self) -> f64 {
        self.motor.rated_speed_rad_per_s / std::f64::consts::TAU
            * self.motor.screw_turns_per_motor_turn
            * self.motor.screw_pitch_m
    }

    /// The fastest actuator rate the controller commands, m/s: the rated speed less
    /// `drive.speed_margin`.
    pub fn commanded_speed_limit_m_per_s(&self) -> f64 {
        self.rated_actuator_speed_m_per_s() * (1.0 - self.drive.speed_margin)
    }

    /// How fast a step's MOVE runs ([`SpeedRule`]), for these drives and this period.
    pub fn speed_rule(&self) -> SpeedRule {
        SpeedRule {
            period_s: self.control.period_s,
            acceleration_m_per_s2: self.drive.acceleration_m_per_s2,
            servo_lag_s: self.drive.servo_lag_s,
            rated_m_per_s: self.rated_actuator_speed_m_per_s(),
        }
    }

    /// The smallest `drive.speed_margin` that lets a step's travel finish inside the step:
    /// a move at the rated speed v spends v/a more than its travel time on its two ramps,
    /// and the servo needs [`SERVO_SETTLING_LAGS`] of its lags after the generator stops
    /// to be within a fifth of its running lag of the target; both out of one period.
    pub fn minimum_speed_margin(&self) -> f64 {
        (self.rated_actuator_speed_m_per_s() / self.drive.acceleration_m_per_s2
            + SERVO_SETTLING_LAGS * self.drive.servo_lag_s)
            / self.control.period_s
    }
}

/// The speed of a step's MOVE: the actuator proxy's rule, which the model's one step ahead
/// ([`crate::control::ahead`]) relies on: a step's travel is done by the next boundary.
///
/// Travel over a period is the speed the step needs on average; but a drive that must go
/// faster than its last MOVE loses ground while it speeds up: `Δv²/2a` on the ramp up, as
/// much again on the ramp down to its target, and `Δv` times the servo's settling lags
/// (the allowance the rig's speed margin is sized for, [`Rig::minimum_speed_margin`]; from
/// rest `Δv = v`). The MOVE runs fast enough to make up that loss at the average speed: to
/// first order, as the next step's MOVE takes over from this one's ramp down. Without it,
/// the first step after the drives stood (a held step) ended 27 µm short of its targets,
/// and the model's docking plane 0.08–0.14 mm ahead of the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedRule {
    period_s: f64,
    acceleration_m_per_s2: f64,
    servo_lag_s: f64,
    rated_m_per_s: f64,
}

impl SpeedRule {
    /// The speed, m/s, that covers `travel_m` (the larger of the step's and the axis's
    /// distance from its target) in one period, for an axis whose last MOVE ran at
    /// `previous_m_per_s` (0: it stood); at most the rated speed.
    pub fn speed_m_per_s(&self, travel_m: f64, previous_m_per_s: f64) -> f64 {
        let travel = travel_m.abs();
        let gain = (travel / self.period_s - previous_m_per_s.abs()).max(0.0);
        let lost =
            gain * (gain / self.acceleration_m_per_s2 + SERVO_SETTLING_LAGS * self.servo_lag_s);
        ((travel + lost) / self.period_s).min(self.rated_m_per_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_rig_derived_values() {
        let rig = Rig::paper_default();
        assert_eq!(rig.bays, 4);
        assert_eq!(rig.actuator_count(), 12);
        assert!((rig.metres_per_pulse() - 1.2e-5).abs() < 1e-15);
        assert!((rig.rated_actuator_speed_m_per_s() - 1.1e-3).abs() < 1e-12);
    }

    #[test]
    fn a_move_that_speeds_up_makes_up_its_ramps_and_lag() {
        let rig = Rig::paper_default();
        let rule = rig.speed_rule();
        let (t, a, lag) = (
            rig.control.period_s,
            rig.drive.acceleration_m_per_s2,
            rig.drive.servo_lag_s,
        );
        let travel = rig.commanded_speed_limit_m_per_s() * t;
        // Running on at the same speed: the travel over the period.
        let same = rule.speed_m_per_s(travel, travel / t);
        assert!((same - travel / t).abs() < 1e-15, "{same}");
        // From rest: the ramps and the settling at the average speed, made up over the
        // period (rig_emulator/tests/motor.rs drives it).
        let v = rule.speed_m_per_s(travel, 0.0);
        let gain = travel / t;
        assert!((v - (travel + gain * (gain / a + SERVO_SETTLING_LAGS * lag)) / t).abs() < 1e-15);
        // Slowing down needs nothing extra; nothing goes past the rated speed.
        assert_eq!(rule.speed_m_per_s(travel, 2.0 * travel / t), travel / t);
        assert_eq!(
            rule.speed_m_per_s(1.0, 0.0),
            rig.rated_actuator_speed_m_per_s()
        );
    }
}
