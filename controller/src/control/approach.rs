//! Stage 1 of the docking experiment (paper §V.D.2): bring the plane(s) near the port(s)
//! without inverse kinematics.
//!
//! Every bay k takes a bend-and-stretch pattern, `l_kj = l_0 + e − b cos(α − β_j)` (β_j
//! the direction of actuator j in its bay), with one (α, b) for the bays below the top one
//! and another for the top bay: two bends decouple the plane's offset from its tilt. It
//! is reached along a straight line in joint
//! space at constant rates, exactly as stage 1 then executes it. Because a free-floating
//! structure's pose depends on the path, each candidate (α, b, e) is judged by running that
//! path on the free-floating model: a coarse grid, then a pattern search. Planned once
//! before the run; not part of the control step.

use crate::model::plant::Plant;
use crate::model::port::Port;
use crate::scenario::Obstacle;
use crate::MAX_JOINTS;
use nalgebra::Vector3;

/// Planning runs the model with coarser sub-steps: it only has to land near the port.
const PLANNING_SUBSTEP_M: f64 = 0.01;
/// Obstacle clearance is checked at this many points along a candidate path.
const PATH_CHECKS: usize = 8;

/// Where stage 1 should bring a plane: `standoff` before `port` along its axis.
#[derive(Clone, Copy, Debug)]
pub struct ApproachGoal {
    /// The passive plane to bring near the port (N: the docking plane; 0: the free
    /// endplane, dual docking).
    pub plane: usize,
    /// The port it approaches.
    pub port: Port,
    /// Stage 1 aims at the point this far before the port's centre along its axis, m.
    pub standoff_m: f64,
}

/// The joint-space target of stage 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproachPlan {
    /// The target actuator lengths, bay-major, m (the first `joints` are used).
    pub lengths: [f64; MAX_JOINTS],
    /// Number of actuators, 3N.
    pub joints: usize,
    /// The cost it reached (see `cost`): below ~1 the plane(s) end within ~10 cm and 6°.
    pub cost: f64,
    /// The swimming loops stage 1 makes first, from the start lengths, when the approach
    /// alone does not land ([`super::swim`]); the approach is then planned from where they
    /// leave the structure.
    pub swim: Option<super::swim::Swim>,
}

/// Limits a candidate must respect.
#[derive(Clone, Copy, Debug)]
pub struct ApproachLimits<'a> {
    /// Lower end of the soft stroke range, m.
    pub soft_min_m: f64,
    /// Upper end of the soft stroke range, m.
    pub soft_max_m: f64,
    /// How far inside the soft range every target length must stay, m (the scenario's
    /// `ik.stroke_margin_m`, so stage 2 starts clear of its stroke avoidance).
    pub margin_m: f64,
    /// Obstacles every passive plane's centroid must keep clear of along the path.
    pub obstacles: &'a [Obstacle],
}

/// Pattern parameters (α_low, b_low, α_top, b_top, e): bays 1..=m bend by (α_low, b_low),
/// the bays above by (α_top, b_top), every actuator stretched by e.
type Pattern = [f64; 5];

/// Lengths of a pattern whose lower part is bays 1..=`split` (the rest the upper part).
fn pattern_lengths(start: &[f64], split: usize, p: &Pattern, out: &mut [f64]) {
    let [alpha_low, bend_low, alpha_high, bend_high, stretch] = *p;
    for (i, (o, l0)) in out.iter_mut().zip(start).enumerate() {
        let beta = core::f64::consts::TAU * ((i % 3) as f64 + 1.0) / 3.0;
        let (alpha, bend) = if i / 3 < split {
            (alpha_low, bend_low)
        } else {
            (alpha_high, bend_high)
        };
        *o = l0 + stretch - bend * (alpha - beta).cos();
    }
}

/// Centroid distance (per 0.1 m) plus normal angle (per 0.1 rad), summed over the goals.
fn cost(plant: &Plant, goals: &[ApproachGoal]) -> f64 {
    goals
        .iter()
        .map(|g| {
            let chain = plant.chain();
            let aim = g.port.centre - g.standoff_m * g.port.axis();
            let state = g
                .port
                .state(chain.plane_origin(g.plane), &chain.outward_normal(g.plane));
            (chain.plane_origin(g.plane) - aim).norm() / 0.1 + state.angle_error_rad / 0.1
        })
        .sum()
}

/// The goals' misses as a vector (per goal: the centroid's offset from the aim point per
/// 0.1 m, the normal's angles φ, θ per 0.1 rad), for the joint-space refinement.
fn residuals(plant: &Plant, goals: &[ApproachGoal], out: &mut Vec<f64>) {
    out.clear();
    let chain = plant.chain();
    for g in goals {
        let aim = g.port.centre - g.standoff_m * g.port.axis();
        let miss = (chain.plane_origin(g.plane) - aim) / 0.1;
        let (phi, theta) = g.port.normal_angles(&chain.outward_normal(g.plane));
        out.extend_from_slice(&[miss.x, miss.y, miss.z, phi / 0.1, theta / 0.1]);
    }
}

fn clear_of_obstacles(plant: &Plant, obstacles: &[Obstacle]) -> bool {
    obstacles.iter().all(|o| {
        let c = Vector3::from(o.centre_m);
        (0..=plant.chain().bays())
            .all(|i| (plant.chain().plane_origin(i) - c).norm() - o.radius_m >= o.clearance_m)
    })
}

/// Runs the straight joint-space path to `target` on a copy of the model; None when it
/// leaves the limits or the workspace.
fn evaluate(
    start: &Plant,
    target: &[f64],
    goals: &[ApproachGoal],
    limits: &ApproachLimits,
) -> Option<f64> {
    run_path(start, target, limits).map(|plant| cost(&plant, goals))
}

/// The model at the end of the joint-space path through `legs` (one leg's lengths after
/// the other, 3N each, each leg a straight line); None when a leg's end leaves the limits,
/// or the path the workspace or the obstacles' clearance.
fn run_path(start: &Plant, legs: &[f64], limits: &ApproachLimits) -> Option<Plant> {
    let (lo, hi) = (
        limits.soft_min_m + limits.margin_m,
        limits.soft_max_m - limits.margin_m,
    );
    if legs.iter().any(|l| !(lo..=hi).contains(l)) {
        return None;
    }
    let n = start.lengths().len();
    let mut plant = start.clone();
    plant.set_substep_length(PLANNING_SUBSTEP_M);
    let mut point = vec![0.0; n];
    for leg in legs.chunks(n) {
        let from: Vec<f64> = plant.lengths().to_vec();
        for k in 1..=PATH_CHECKS {
            let s = k as f64 / PATH_CHECKS as f64;
            for (p, (a, b)) in point.iter_mut().zip(from.iter().zip(leg)) {
                *p = a + s * (b - a);
            }
            plant.advance_to(1.0, &point).ok()?;
            if !clear_of_obstacles(&plant, limits.obstacles) {
                return None;
            }
        }
    }
    Some(plant)
}

/// Searches the pattern space, then the whole joint space from the best pattern; None when
/// no candidate stays inside the limits.
///
/// The patterns: one bend for the whole chain (an even-order curve, what the Moore-Penrose
/// solution makes), then, in the best uniform bend's direction, a lower part bent one way
/// and an upper part bent on or back, split after every bay: the S-shapes, odd-order
/// curves, which the paper (§VI) found to reach farther, and the two-level bends. The
/// best pattern's five parameters are then searched around, and its lengths refined in all
/// 3N of them (damped Gauss-Newton on the goals' misses).
pub fn plan(
    start: &Plant,
    goals: &[ApproachGoal],
    limits: &ApproachLimits,
) -> Option<ApproachPlan> {
    let l0 = start.lengths().to_vec();
    let n = l0.len();
    let bays = n / 3;
    let span = limits.soft_max_m - limits.soft_min_m;
    let mut target = vec![0.0; n];
    let mut best: Option<(usize, Pattern, f64)> = None;
    let mut consider = |split: usize, p: Pattern, best: &mut Option<(usize, Pattern, f64)>| {
        pattern_lengths(&l0, split, &p, &mut target);
        if let Some(c) = evaluate(start, &target, goals, limits) {
            if best.is_none_or(|(_, _, b)| c < b) {
                *best = Some((split, p, c));
            }
        }
    };
    consider(bays, [0.0; 5], &mut best);
    for ia in 0..12 {
        for ib in 1..=4 {
            for ie in -2..=2 {
                let alpha = core::f64::consts::TAU * ia as f64 / 12.0;
                let bend = span * 0.12 * ib as f64;
                consider(
                    bays,
                    [alpha, bend, alpha, bend, span * 0.1 * ie as f64],
                    &mut best,
                );
            }
        }
    }
    // In the best uniform bend's direction: more bend below, the upper bays bending on or
    // back, split after each bay (bending back is the S-shape).
    if let Some((_, u, _)) = best {
        for split in 1..bays {
            for ib in 1..=6 {
                for top in [u[0], u[0] + core::f64::consts::PI] {
                    for it in 0..=4 {
                        for ie in -2..=2 {
                            let p = [
                                u[0],
                                span * 0.08 * ib as f64,
                                top,
                                span * 0.12 * it as f64,
                                span * 0.1 * ie as f64,
                            ];
                            consider(split, p, &mut best);
                        }
                    }
                }
            }
        }
    }
    // Pattern search around the best of them, all five free.
    let turn = core::f64::consts::TAU / 24.0;
    let mut step = [turn, span * 0.06, turn, span * 0.06, span * 0.05];
    for _ in 0..6 {
        let mut improved = true;
        while improved {
            improved = false;
            let (split, centre, c0) = best?;
            for axis in 0..5 {
                for sign in [-1.0, 1.0] {
                    let mut p = centre;
                    p[axis] += sign * step[axis];
                    consider(split, p, &mut best);
                }
            }
            improved |= best.is_some_and(|(_, _, c)| c < c0 - 1e-9);
        }
        for s in &mut step {
            *s /= 2.0;
        }
    }
    let (split, p, c) = best?;
    let mut lengths = [0.0; MAX_JOINTS];
    pattern_lengths(&l0, split, &p, &mut lengths[..n]);
    let c = refine(start, goals, limits, &mut lengths[..n]).unwrap_or(c);
    Some(ApproachPlan {
        lengths,
        joints: n,
        cost: c,
        swim: None,
    })
}

/// Gauss-Newton iterations of the refinement at most.
const REFINE_ITERATIONS: usize = 25;
/// Finite-difference step of the refinement's Jacobian, m.
const REFINE_PROBE_M: f64 = 1e-4;

/// Refines a path's legs (`lengths`: each leg's end, 3N after 3N) in the whole joint
/// space: damped Gauss-Newton (Levenberg-Marquardt) on the goals' misses at the path's
/// end, the lengths kept inside the soft range less the margin (a step that would leave
/// it, the workspace or an obstacle's clearance is refused and the damping raised).
/// Returns the cost reached, None when nothing improved.
fn refine(
    start: &Plant,
    goals: &[ApproachGoal],
    limits: &ApproachLimits,
    lengths: &mut [f64],
) -> Option<f64> {
    let n = lengths.len();
    let (lo, hi) = (
        limits.soft_min_m + limits.margin_m,
        limits.soft_max_m - limits.margin_m,
    );
    let mut r = Vec::new();
    let mut probe = Vec::new();
    let mut end = run_path(start, lengths, limits)?;
    residuals(&end, goals, &mut r);
    let m = r.len();
    let first = cost(&end, goals);
    let mut current = first;
    let mut lambda = 1e-2;
    let mut trial = lengths.to_vec();
    for _ in 0..REFINE_ITERATIONS {
        // J by forward differences, inward from the bounds.
        let mut j = nalgebra::DMatrix::<f64>::zeros(m, n);
        for c in 0..n {
            trial.copy_from_slice(lengths);
            let h = if trial[c] + REFINE_PROBE_M <= hi {
                REFINE_PROBE_M
            } else {
                -REFINE_PROBE_M
            };
            trial[c] += h;
            let Some(p) = run_path(start, &trial, limits) else {
                continue;
            };
            residuals(&p, goals, &mut probe);
            for row in 0..m {
                j[(row, c)] = (probe[row] - r[row]) / h;
            }
        }
        let jt = j.transpose();
        let jtj = &jt * &j;
        let g = &jt * nalgebra::DVector::from_column_slice(&r);
        let mut accepted = false;
        while lambda < 1e6 {
            let mut a = jtj.clone();
            for d in 0..n {
                a[(d, d)] += lambda * (1.0 + jtj[(d, d)]);
            }
            let Some(dx) = a.cholesky().map(|ch| ch.solve(&g)) else {
                lambda *= 10.0;
                continue;
            };
            for (t, (l, d)) in trial.iter_mut().zip(lengths.iter().zip(dx.iter())) {
                *t = (l - d).clamp(lo, hi);
            }
            if let Some(p) = run_path(start, &trial, limits) {
                let c = cost(&p, goals);
                if c < current {
                    lengths.copy_from_slice(&trial);
                    current = c;
                    end = p;
                    residuals(&end, goals, &mut r);
                    lambda = (lambda / 3.0).max(1e-6);
                    accepted = true;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !accepted || current < 1e-4 {
            break;
        }
    }
    (current < first).then_some(current)
}
