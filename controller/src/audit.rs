//! The independent momentum audit: P and L rebuilt from node trajectories alone.
//!
//! Between two samples every node moved on a short smooth arc, so the midpoint rule
//! `x ≈ (x_a + x_b)/2`, `ẋ ≈ (x_b − x_a)/h` gives P and L for that interval with `docs/model.md`'s
//! member formulas. It needs no smoothness across samples, so it also judges logs whose
//! rates change every control step. Residuals are relative to the momentum scale (what the
//! structure would carry if no motion cancelled, see `momentum_scale`).

use crate::model::mass::MassModel;
use crate::model::momentum::{member_momentum, momentum_scale, MassProperties};
use nalgebra::Vector3;

/// Result of an audit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MomentumAudit {
    /// Largest |P| / P-scale over the intervals with motion.
    pub p_residual: f64,
    /// Largest |L_c| / L-scale over the intervals with motion.
    pub l_residual: f64,
    /// Largest distance of the centre of mass from where it started, m.
    pub centre_drift_m: f64,
    /// Intervals judged.
    pub intervals: usize,
}

/// Streams samples (time, nodes) through the audit.
#[derive(Clone, Debug)]
pub struct Auditor {
    model: MassModel,
    last: Option<(f64, Vec<Vector3<f64>>)>,
    start_centre: Option<Vector3<f64>>,
    result: MomentumAudit,
    mid: Vec<Vector3<f64>>,
    vel: Vec<Vector3<f64>>,
}

impl Auditor {
    /// An audit of a structure with this mass model.
    pub fn new(model: &MassModel) -> Self {
        Self {
            model: model.clone(),
            last: None,
            start_centre: None,
            result: MomentumAudit::default(),
            mid: Vec::new(),
            vel: Vec::new(),
        }
    }

    /// Adds the next sample.
    pub fn push(&mut self, t_s: f64, nodes: &[Vector3<f64>]) {
        let centre = MassProperties::new(&self.model, nodes).centre;
        let c0 = *self.start_centre.get_or_insert(centre);
        self.result.centre_drift_m = self.result.centre_drift_m.max((centre - c0).norm());
        if let Some((t0, prev)) = &self.last {
            let h = t_s - t0;
            if h > 0.0 {
                self.mid.clear();
                self.vel.clear();
                for (a, b) in prev.iter().zip(nodes) {
                    self.mid.push((a + b) / 2.0);
                    self.vel.push((b - a) / h);
                }
                let props = MassProperties::new(&self.model, &self.mid);
                let (p, l) = member_momentum(&self.model, &self.mid, &self.vel);
                let (ps, ls) = momentum_scale(&props, &self.mid, &self.vel);
                if ps > 1e-12 {
                    let lc = l - props.centre.cross(&p);
                    self.result.p_residual = self.result.p_residual.max(p.norm() / ps);
                    self.result.l_residual = self.result.l_residual.max(lc.norm() / ls);
                    self.result.intervals += 1;
                }
            }
        }
        match &mut self.last {
            Some((t, v)) => {
                *t = t_s;
                v.clear();
                v.extend_from_slice(nodes);
            }
            None => self.last = Some((t_s, nodes.to_vec())),
        }
    }

    /// The audit so far.
    pub fn result(&self) -> MomentumAudit {
        self.result
    }
}

/// Audits a whole trajectory.
pub fn audit(model: &MassModel, times: &[f64], nodes: &[Vec<Vector3<f64>>]) -> MomentumAudit {
    let mut a = Auditor::new(model);
    for (t, x) in times.iter().zip(nodes) {
        a.push(*t, x);
    }
    a.result()
}
