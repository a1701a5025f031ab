//! Whether the structure itself can put a plane on a port, whatever the path: the reach
//! map's check that separates the docking strategy's limits from the structure's.
//!
//! A free-floating structure keeps its centre of mass c where it started, and its shape
//! decides everything else up to a rotation about c; which rotation depends on the path, and
//! closed loops in the shape space turn it further (the structure "swims"), so any rotation
//! can be reached, given time. A shape therefore puts passive plane i on a port
//! (centre p, axis a) exactly when some rotation about c takes the plane's centroid r_i to p
//! and its outward normal n_i to a: when the two pairs have the same invariants,
//! `|r_i − c| = |p − c|` and `∠(r_i − c, n_i) = ∠(p − c, a)`. [`structure_reach`] samples the
//! soft stroke range for shapes whose invariants come closest to the port's and refines the
//! best ones (damped Gauss-Newton on the two misses): a miss of zero says the port is within
//! the structure's reach, and a port that is not docked is then a limit of the strategy.

use crate::model::chain::ChainPose;
use crate::model::momentum::MassProperties;
use crate::model::port::Port;
use crate::model::VgtModel;
use nalgebra::Vector3;

/// What the sampling found.
#[derive(Clone, Debug, PartialEq)]
pub struct StructureReach {
    /// The smallest miss found: the distance from c, m, and the angle, rad.
    pub distance_miss_m: f64,
    /// See `distance_miss_m`.
    pub angle_miss_rad: f64,
    /// The shape that reached it (bay-major lengths, m).
    pub lengths: Vec<f64>,
}

impl StructureReach {
    /// True when the misses are within `position_m` and `angle_rad`.
    pub fn within(&self, position_m: f64, angle_rad: f64) -> bool {
        self.distance_miss_m <= position_m && self.angle_miss_rad <= angle_rad
    }
}

/// Sampling settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReachSearch {
    /// Shapes sampled over the range (a fixed pseudo-random sequence).
    pub samples: usize,
    /// Best samples refined.
    pub refined: usize,
    /// Lower and upper end of every actuator's range, m.
    pub range_m: (f64, f64),
}

/// The invariants of plane `plane` of a shape: (|r − c|, ∠(r − c, n)).
fn invariants(model: &VgtModel, chain: &ChainPose, plane: usize) -> (f64, f64) {
    let c = MassProperties::new(&model.mass, chain.nodes()).centre;
    let r = chain.plane_origin(plane) - c;
    (r.norm(), r.angle(&chain.outward_normal(plane)))
}

/// The misses of `lengths` (per 0.1 m and 0.1 rad), or None outside the workspace.
fn misses(model: &VgtModel, lengths: &[f64], plane: usize, want: (f64, f64)) -> Option<[f64; 2]> {
    let chain = model.body_from_lengths(lengths).ok()?;
    let (d, a) = invariants(model, &chain, plane);
    Some([(d - want.0) / 0.1, (a - want.1) / 0.1])
}

/// The shape (inside the range) whose plane `plane` comes closest to `port`, with the
/// centre of mass at `centre` (where the run's start puts it); None when no sampled shape
/// was inside the bays' workspace.
pub fn structure_reach(
    model: &VgtModel,
    plane: usize,
    port: &Port,
    centre: &Vector3<f64>,
    search: &ReachSearch,
) -> Option<StructureReach> {
    let n = 3 * model.bays();
    let u = port.centre - centre;
    let want = (u.norm(), u.angle(&port.axis()));
    let (lo, hi) = search.range_m;
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut found: Vec<(f64, Vec<f64>)> = Vec::new();
    for _ in 0..search.samples {
        let l: Vec<f64> = (0..n).map(|_| lo + (hi - lo) * uniform()).collect();
        if let Some(m) = misses(model, &l, plane, want) {
            found.push((m[0].hypot(m[1]), l));
        }
    }
    found.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best: Option<(f64, Vec<f64>)> = None;
    for (_, mut l) in found.into_iter().take(search.refined.max(1)) {
        let m = refine(model, &mut l, plane, want, (lo, hi));
        if best.as_ref().is_none_or(|(b, _)| m < *b) {
            best = Some((m, l));
        }
    }
    let (_, lengths) = best?;
    let m = misses(model, &lengths, plane, want)?;
    Some(StructureReach {
        distance_miss_m: (m[0] * 0.1).abs(),
        angle_miss_rad: (m[1] * 0.1).abs(),
        lengths,
    })
}

/// Damped Gauss-Newton on the two misses over the lengths inside the range; returns the
/// miss reached (norm, scaled).
fn refine(
    model: &VgtModel,
    l: &mut [f64],
    plane: usize,
    want: (f64, f64),
    (lo, hi): (f64, f64),
) -> f64 {
    let n = l.len();
    let Some(mut r) = misses(model, l, plane, want) else {
        return f64::INFINITY;
    };
    let h = 1e-5;
    let mut trial = l.to_vec();
    for _ in 0..40 {
        let norm = r[0].hypot(r[1]);
        if norm < 1e-9 {
            break;
        }
        // The minimum-norm step of the 2 × n system J dx = −r (damped).
        let mut j = vec![[0.0; 2]; n];
        for c in 0..n {
            trial.copy_from_slice(l);
            trial[c] += if trial[c] + h <= hi { h } else { -h };
            let step = trial[c] - l[c];
            if let Some(p) = misses(model, &trial, plane, want) {
                j[c] = [(p[0] - r[0]) / step, (p[1] - r[1]) / step];
            }
        }
        let mut jjt = [[0.0; 2]; 2];
        for col in &j {
            for a in 0..2 {
                for b in 0..2 {
                    jjt[a][b] += col[a] * col[b];
                }
            }
        }
        let mut improved = false;
        let mut lambda = 1e-6;
        while lambda < 1e3 {
            let a = [
                [jjt[0][0] + lambda, jjt[0][1]],
                [jjt[1][0], jjt[1][1] + lambda],
            ];
            let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
            let y = [
                (a[1][1] * r[0] - a[0][1] * r[1]) / det,
                (a[0][0] * r[1] - a[1][0] * r[0]) / det,
            ];
            for (c, t) in trial.iter_mut().enumerate() {
                *t = (l[c] - (j[c][0] * y[0] + j[c][1] * y[1])).clamp(lo, hi);
            }
            if let Some(p) = misses(model, &trial, plane, want) {
                if p[0].hypot(p[1]) < norm {
                    l.copy_from_slice(&trial);
                    r = p;
                    improved = true;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    r[0].hypot(r[1])
}

/// The reach map's port offsets sideways (along x) from the straight start's docking
/// plane, m.
pub const OFFSETS_M: [f64; 7] = [0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40];
/// The reach map's port axes, tilted from +z toward +x, degrees.
pub const TILTS_DEG: [f64; 8] = [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0];

/// The port of a reach-map cell: `offset_m` to the side of the straight start's docking
/// plane (at `height_m` up the chain), its axis tilted `tilt_deg` toward +x, its height
/// where a uniformly bent chain of the same tilt would put the plane.
pub fn cell_port(height_m: f64, offset_m: f64, tilt_deg: f64) -> crate::scenario::PortSpec {
    let tilt = tilt_deg.to_radians();
    let drop = offset_m * (tilt / 2.0).tan();
    crate::scenario::PortSpec {
        centre_m: [offset_m, 0.0, height_m - drop],
        axis: [tilt.sin(), 0.0, tilt.cos()],
    }
}

/// One cell of the map: the docking scenario run offline against its port.
#[derive(Clone, Debug)]
pub struct Cell {
    /// The port's offset, m, and tilt, degrees.
    pub offset_m: f64,
    /// See `offset_m`.
    pub tilt_deg: f64,
    /// The offline run's summary (judged by its plant).
    pub summary: crate::offline::Summary,
    /// For a cell not docked: whether some shape inside the soft stroke range has the
    /// port's invariants ([`structure_reach`]).
    pub structure: Option<StructureReach>,
    /// Every actuator stayed inside the soft stroke range and at or under the commanded
    /// speed (in the truth) all the way.
    pub within_limits: bool,
}

impl Cell {
    /// Docked, and inside the stroke range and the commanded speed all the way.
    pub fn docked(&self) -> bool {
        self.summary.outcome.is_success() && self.within_limits
    }
}

/// Swimming loops a reach-map cell's stage 1 may make (`approach.swim_loops_max`).
pub const SWIM_LOOPS: u32 = 20;
/// A reach-map cell's time limit per swimming loop allowed, s (a loop takes some 290 s).
const SWIM_LOOP_ALLOWANCE_S: f64 = 300.0;

/// Runs the cell (`offset_m`, `tilt_deg`) of `base` (the docking scenario) on `rig`, its
/// stage 1 free to swim [`SWIM_LOOPS`] loops first (and its time limit longer by as many
/// loops' time); for a cell that does not dock, samples the structure's reach.
pub fn run_cell(
    rig: &crate::rig::Rig,
    base: &crate::scenario::Scenario,
    offset_m: f64,
    tilt_deg: f64,
) -> Result<Cell, crate::control::ControlError> {
    let model = rig.model();
    let start = model.straight(base.start_length_m)?;
    let mut s = base.clone();
    s.docking_port = Some(cell_port(
        start.plane_origin(rig.bays).z,
        offset_m,
        tilt_deg,
    ));
    if let Some(a) = &mut s.approach {
        a.swim_loops_max = SWIM_LOOPS;
        s.time_limit_s += f64::from(SWIM_LOOPS) * SWIM_LOOP_ALLOWANCE_S;
    }
    let summary = crate::offline::simulate(rig, &s, usize::MAX, |_| {})?;
    let within_limits = summary.tightest_stroke_margin_m >= 0.0
        && summary
            .fastest_true_m_per_s
            .is_some_and(|v| v <= rig.commanded_speed_limit_m_per_s() * (1.0 + 1e-9));
    let structure = if summary.outcome.is_success() {
        None
    } else {
        let centre = MassProperties::new(&model.mass, start.nodes()).centre;
        let range = (
            rig.actuator.soft_min_length_m,
            rig.actuator.soft_max_length_m,
        );
        structure_reach(
            &model,
            rig.bays,
            &s.docking_port.expect("set above").port(),
            &centre,
            &ReachSearch {
                samples: 400,
                refined: 4,
                range_m: range,
            },
        )
    };
    Ok(Cell {
        offset_m,
        tilt_deg,
        summary,
        structure,
        within_limits,
    })
}
