//! A run judged by the truth where there is one. The controller decides from its own model
//! (its estimate) when it is docked; a docking mechanism is judged by where the real plane
//! ends up. Offline the truth is the plant, on the trio the rig emulator's ground truth; on
//! real drives there is none, and the run can only be judged by the estimate.
//!
//! Both kinds of run feed a [`Judge`] once per control step with the estimate and the truth
//! at the same instant (the step's start), and it keeps what the summary reports: both
//! final errors, the largest gap between the model's docking plane and the true one, and
//! the fastest true actuator travel over a step. [`Judge::outcome`] turns the controller's
//! "docked" into [`Outcome::NotDocked`] when the truth is outside `[tolerance]`.

use crate::control::Outcome;
use crate::model::chain::node_index;
use crate::model::port::Port;
use crate::rig::Rig;
use crate::scenario::{Kind, Scenario, Tolerance};
use nalgebra::Vector3;

/// A plane's errors against its port (the largest over the scenario's ports).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Errors {
    /// Centroid to port centre, m.
    pub position_m: f64,
    /// Outward normal to the port's axis, rad.
    pub angle_rad: f64,
}

impl Errors {
    /// Not known (yet).
    pub const UNKNOWN: Errors = Errors {
        position_m: f64::NAN,
        angle_rad: f64::NAN,
    };

    /// Both inside `tol` (false when unknown).
    pub fn within(&self, tol: &Tolerance) -> bool {
        self.position_m <= tol.position_m && self.angle_rad <= tol.angle_rad
    }

    /// The larger of each.
    fn worst(self, other: Errors) -> Errors {
        Errors {
            position_m: self.position_m.max(other.position_m),
            angle_rad: self.angle_rad.max(other.angle_rad),
        }
    }
}

/// A passive plane's centroid and outward normal, inertial.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanePose {
    /// Centroid, m.
    pub centroid: Vector3<f64>,
    /// Unit outward normal.
    pub normal: Vector3<f64>,
}

impl PlanePose {
    /// Passive plane `plane` (0..=N) from node positions in chain order (index 3p + j).
    pub fn from_nodes(nodes: &[Vector3<f64>], plane: usize) -> PlanePose {
        let p = 2 * plane;
        let [a, b, c] = [0, 1, 2].map(|j| nodes[node_index(p, j)]);
        let up = (b - a).cross(&(c - a)).normalize();
        PlanePose {
            centroid: (a + b + c) / 3.0,
            // The free endplane's outward normal points down the chain (docs/model.md).
            normal: if plane == 0 { -up } else { up },
        }
    }

    /// Its errors against `port`.
    pub fn errors(&self, port: &Port) -> Errors {
        let s = port.state(&self.centroid, &self.normal);
        Errors {
            position_m: s.position_error_m,
            angle_rad: s.angle_error_rad,
        }
    }

    /// The pose the simulator's `task_error` describes: the centroid's offset in the
    /// port's frame and the normal's angles (φ, θ) of Eq. 24.
    pub fn from_task_error(port: &Port, e: &[f64; 5]) -> PlanePose {
        let offset = Vector3::new(e[0], e[1], e[2]);
        let (phi, theta) = (e[3], e[4]);
        let n = Vector3::new(
            theta.sin(),
            -phi.sin() * theta.cos(),
            phi.cos() * theta.cos(),
        );
        PlanePose {
            centroid: port.centre + port.rotation * offset,
            normal: port.rotation * n,
        }
    }
}

/// The controller's estimate of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Its errors (largest over the ports it knows of).
    pub errors: Errors,
    /// Its docking plane, where the scenario has a docking port.
    pub docking_plane: Option<PlanePose>,
}

/// The truth at a step's start.
#[derive(Clone, Copy, Debug)]
pub struct Truth<'a> {
    /// When the truth was sampled, s on the truth's own clock.
    pub t_s: f64,
    /// Every node, chain order, inertial, m.
    pub nodes: &'a [Vector3<f64>],
}

/// The largest gap between the model's docking plane and the truth's over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Gap {
    /// Between the centroids, m.
    pub position_m: f64,
    /// Between the outward normals, rad.
    pub angle_rad: f64,
}

/// What a run's steps showed of the truth (see the module's doc).
#[derive(Clone, Debug)]
pub struct Judge {
    bays: usize,
    period_s: f64,
    tolerance: Tolerance,
    /// (plane, port): the scenario's ports; self-motion's held planes at their first true
    /// pose.
    goals: Vec<(usize, Port)>,
    hold_from_first: bool,
    docking_port: Option<Port>,
    /// The step, truth time and true lengths of the last truth sample.
    last: Option<(u64, f64, Vec<f64>)>,
    /// The estimate's errors at the last step.
    pub estimate: Errors,
    /// The truth's errors at the last step, when there is a truth.
    pub truth: Option<Errors>,
    /// The largest docking-plane gap, when there is a truth and a docking port.
    pub gap: Option<Gap>,
    /// The docking-plane gap at the last step.
    pub step_gap: Option<Gap>,
    /// The largest true travel of any actuator over one step, per control period, m/s.
    pub fastest_true_m_per_s: Option<f64>,
}

impl Judge {
    /// A judge of `scenario` on `rig`.
    pub fn new(rig: &Rig, scenario: &Scenario) -> Self {
        let n = rig.bays;
        let mut goals = Vec::new();
        if let Some(p) = &scenario.docking_port {
            goals.push((n, p.port()));
        }
        if let Some(p) = &scenario.free_endplane_port {
            goals.push((0, p.port()));
        }
        Judge {
            bays: n,
            period_s: rig.control.period_s,
            tolerance: scenario.tolerance,
            goals,
            hold_from_first: scenario.kind == Kind::SelfMotion,
            docking_port: scenario.docking_port.map(|p| p.port()),
            last: None,
            estimate: Errors::UNKNOWN,
            truth: None,
            gap: None,
            step_gap: None,
            fastest_true_m_per_s: None,
        }
    }

    /// Step `step`: the estimate at its start and, where there is one, the truth at the
    /// same instant (sampled anew for this step: a truth seen before is not this step's).
    /// A step without an estimate (the model's command did not arrive) still counts for the
    /// true speeds.
    pub fn push(&mut self, step: u64, estimate: Option<&Estimate>, truth: Option<Truth<'_>>) {
        if let Some(e) = estimate {
            self.estimate = e.errors;
        }
        self.step_gap = None;
        let Some(t) = truth else { return };
        // The truth of an earlier step again (none was sampled for this one: a step that
        // was held, not released) is not this step's.
        if self
            .last
            .as_ref()
            .is_some_and(|(_, last_t, _)| *last_t == t.t_s)
        {
            return;
        }
        let n = self.bays;
        if self.hold_from_first && self.goals.is_empty() {
            // Self-motion holds both endplanes where they start.
            for plane in [n, 0] {
                let p = PlanePose::from_nodes(t.nodes, plane);
                self.goals.push((plane, Port::new(p.centroid, &p.normal)));
            }
        }
        let errors = self.goals.iter().fold(
            Errors {
                position_m: 0.0,
                angle_rad: 0.0,
            },
            |e, (plane, port)| e.worst(PlanePose::from_nodes(t.nodes, *plane).errors(port)),
        );
        self.truth = Some(errors);
        let model = estimate.and_then(|e| e.docking_plane);
        if let (Some(model), Some(_)) = (model, self.docking_port) {
            let real = PlanePose::from_nodes(t.nodes, n);
            let now = Gap {
                position_m: (model.centroid - real.centroid).norm(),
                angle_rad: model.normal.angle(&real.normal),
            };
            let g = self.gap.get_or_insert_with(Gap::default);
            g.position_m = g.position_m.max(now.position_m);
            g.angle_rad = g.angle_rad.max(now.angle_rad);
            self.step_gap = Some(now);
        }
        // The travel over one step: between the truths of two consecutive steps, each
        // sampled anew (a step whose truth did not come spans more than one step), over the
        // time between them, a period at least. (A launched run's truths are of the model's
        // start, one usual release lead after each boundary: when that lead grows, two of
        // them are more than a period apart.)
        let lengths = actuator_lengths(t.nodes, n);
        if let Some((last_step, last_t_s, last)) = &self.last {
            if *last_step + 1 == step {
                let travel = lengths
                    .iter()
                    .zip(last)
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                // f64::max takes the period when a time is NaN.
                let span = (t.t_s - last_t_s).max(self.period_s);
                let f = self.fastest_true_m_per_s.get_or_insert(0.0);
                *f = f.max(travel / span);
            }
        }
        self.last = Some((step, t.t_s, lengths));
    }

    /// How the run ended, judged by the truth where there is one: the controller's
    /// "docked" stands only when the truth is inside `[tolerance]`.
    pub fn outcome(&self, by_estimate: Outcome) -> Outcome {
        match (by_estimate, &self.truth) {
            (Outcome::Docked, Some(t)) if !t.within(&self.tolerance) => Outcome::NotDocked,
            (o, _) => o,
        }
    }
}

/// The true actuator lengths from the nodes: actuator j of bay k joins nodes j and
/// (j+1) mod 3 of active plane 2k−1 (docs/model.md), bay-major.
pub fn actuator_lengths(nodes: &[Vector3<f64>], bays: usize) -> Vec<f64> {
    (1..=bays)
        .flat_map(|k| {
            (0..3).map(move |j| {
                (nodes[node_index(2 * k - 1, j)] - nodes[node_index(2 * k - 1, (j + 1) % 3)]).norm()
            })
        })
        .collect()
}
