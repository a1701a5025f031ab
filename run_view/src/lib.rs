//! Looking at a VGT run instead of reading it.
//!
//! - [`log`]: the run log (the CSV of `controller::record`, with optional `#` metadata lines
//!   and optional extra columns) read back into typed columns; a broken log is a [`LogError`]
//!   naming its row and column.
//! - [`report`]: the log drawn: the truss's shape at four moments in four views, the time
//!   plots, and an `index.html` with them and the run's summary (SVG through `plotters`).
//! - [`monitor`]: a terminal dashboard (ratatui) reading a live run's services (iceoryx2).
//! - [`replay`]: a log published back onto a run prefix at the recorded pace or faster.
//!
//! `log` and `report` use no IPC: a report is made from the file alone. What the log does not
//! carry (the rig's limits, the scenario's obstacles, the momentum audit, which need the
//! controller library) comes in a [`RunContext`], filled in by the `vgt` command. This crate
//! does not depend on the controller library, because the `vgt` command that lives there
//! depends on it.

#![deny(missing_docs)]

pub mod log;
pub mod monitor;
pub mod replay;
pub mod report;

pub use log::{LogError, RunLog};

/// The rig's numbers a view compares the run against (from the rig file; the log does not
/// carry them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigLimits {
    /// The actuator's fully retracted length, m.
    pub min_length_m: f64,
    /// The bottom of the soft stroke range the controller keeps to, m.
    pub soft_min_length_m: f64,
    /// The top of the soft stroke range, m.
    pub soft_max_length_m: f64,
    /// The member's limiter, m.
    pub mechanical_max_length_m: f64,
    /// The actuator speed at the motor's rated speed, m/s.
    pub rated_speed_m_per_s: f64,
    /// The supervisor scales below this σ_min of the task Jacobian.
    pub sigma_task_slow: f64,
    /// The supervisor holds at or below this σ_min of the task Jacobian.
    pub sigma_task_stop: f64,
    /// The supervisor scales below this σ_min of J_d (free endplane held).
    pub sigma_jd_slow: f64,
    /// The supervisor holds at or below this σ_min of J_d.
    pub sigma_jd_stop: f64,
    /// The supervisor scales below this manipulability.
    pub manipulability_slow: f64,
    /// The supervisor holds at or below this manipulability.
    pub manipulability_stop: f64,
    /// The control period, s (simulated time).
    pub period_s: f64,
}

impl RigLimits {
    /// The paper's rig (`config/rig.toml`), for tests and as a fallback.
    pub const PAPER: RigLimits = RigLimits {
        min_length_m: 0.400,
        soft_min_length_m: 0.400,
        soft_max_length_m: 0.620,
        mechanical_max_length_m: 0.651,
        rated_speed_m_per_s: 0.0011,
        sigma_task_slow: 0.02,
        sigma_task_stop: 0.004,
        sigma_jd_slow: 0.02,
        sigma_jd_stop: 0.004,
        manipulability_slow: 0.02,
        manipulability_stop: 0.002,
        period_s: 0.25,
    };
}

/// An obstacle sphere of the run's scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Centre in the inertial frame, m.
    pub centre_m: [f64; 3],
    /// Radius, m.
    pub radius_m: f64,
}

/// The momentum audit of a node trajectory: for every interval between two samples, the
/// relative residual of the free-floating structure's momentum (P and L), as
/// `controller::audit` judges it. `times[i]`, `nodes[i]` is sample i; the result has one
/// value per interval (`times.len() - 1`), NaN where nothing moved.
pub type MomentumAudit = dyn Fn(&[f64], &[Vec<[f64; 3]>]) -> Vec<f64>;

/// What a view needs beyond the log.
pub struct RunContext {
    /// The rig's limits.
    pub limits: RigLimits,
    /// The scenario's obstacle spheres (drawn in the shape figures).
    pub obstacles: Vec<Sphere>,
    /// The momentum audit, if the caller has the mass model.
    pub momentum: Option<Box<MomentumAudit>>,
}

impl RunContext {
    /// The paper's rig, no obstacle, no momentum audit.
    pub fn paper() -> Self {
        RunContext {
            limits: RigLimits::PAPER,
            obstacles: Vec::new(),
            momentum: None,
        }
    }
}

impl std::fmt::Debug for RunContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunContext")
            .field("limits", &self.limits)
            .field("obstacles", &self.obstacles)
            .field("momentum", &self.momentum.as_ref().map(|_| "audit"))
            .finish()
    }
}
