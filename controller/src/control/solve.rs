//! Stage 2: the scenario's task levels solved by task priority (Eqs. 9, 16-18) or by the
//! pseudokinematic solution (Eq. 23), in actuator rates, then fitted to the rig:
//! - stroke-limit avoidance as the null-space term ḋ_r,
//! - actuators whose next length would leave the soft range are held (their column removed)
//!   and the levels solved again,
//! - the whole step scaled so that no actuator exceeds its rated speed (direction kept).

use super::tasks::{self, Level, Pace};
use super::{Command, ControlError, Limits, Outcome, Stage};
use crate::ik::limits::{scale_to_rated_speed, stroke_limit_rate, StrokeAvoidance, StrokeRange};
use crate::ik::pinv::DampingConfig;
use crate::ik::priority::{PriorityConfig, PrioritySolver, Task};
use crate::ik::pseudokinematic::{solve_pseudokinematic, PseudokinematicProblem};
use crate::linalg::{JointVector, Svd, TaskMatrix, TaskVector, Tolerance, MAX_TASK_ROWS};
use crate::model::chain::ChainPose;
use crate::model::jacobian::FreeFloating;
use crate::model::port::{Port, Reference};
use crate::scenario::{Kind, Scenario};
use crate::MAX_JOINTS;
use nalgebra::Vector3;

/// Passes of holding actuators at their limits and solving again.
const CLAMP_PASSES: usize = 4;

/// Everything stage 2 writes while it solves, kept by the controller from step to step:
/// the task matrices have the 16-bay capacity, and building them afresh every step would
/// cost more memory traffic than the arithmetic on a 4-bay chain.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    levels: [Level; 3],
    /// The levels' Jacobians with the held actuators' columns removed.
    held: [TaskMatrix; 3],
    solver: PrioritySolver<MAX_TASK_ROWS, MAX_JOINTS>,
    /// The J_d monitor's fixed-base Jacobian and its (warm-started) decomposition.
    fixed: TaskMatrix,
    fixed_svd: Svd<MAX_TASK_ROWS, MAX_JOINTS>,
    /// The main task's singular values where no priority solve gives them (Eq. 23).
    svd: Svd<MAX_TASK_ROWS, MAX_JOINTS>,
}

/// What the controller must hold: a plane kept still (the free endplane in
/// docking-obstacle), or planes' centroids and normals as ports at their start poses
/// (self-motion).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Holds {
    /// The passive plane kept still (its twist zero, lowest level), if any.
    pub still: Option<usize>,
    /// (passive plane, port at its start pose) held by the docking task: the docking plane
    /// first, then the free endplane (self-motion).
    pub ports: [Option<(usize, Port)>; 2],
}

fn blank(joints: usize, stage: Stage) -> Command {
    Command {
        rates: [0.0; MAX_JOINTS],
        joints,
        stage,
        position_error_m: 0.0,
        angle_error_rad: 0.0,
        sigma_min: f64::INFINITY,
        sigma_min_fixed: f64::INFINITY,
        manipulability: 0.0,
        speed_scale: 1.0,
        locked_joints: 0,
        clearance_m: f64::INFINITY,
        finished: None,
    }
}

/// Errors of the scenario's goals now, and whether they are met.
pub fn assess(scenario: &Scenario, chain: &ChainPose, holds: &Holds, t: f64) -> Command {
    let n = chain.bays();
    let mut cmd = blank(3 * n, Stage::InverseKinematics);
    let mut worst = |plane: usize, port: &Port| {
        let s = port.state(chain.plane_origin(plane), &chain.outward_normal(plane));
        cmd.position_error_m = cmd.position_error_m.max(s.position_error_m);
        cmd.angle_error_rad = cmd.angle_error_rad.max(s.angle_error_rad);
    };
    if let Some(p) = &scenario.docking_port {
        worst(n, &p.port());
    }
    if let Some(p) = &scenario.free_endplane_port {
        worst(0, &p.port());
    }
    for (plane, port) in holds.ports.iter().flatten() {
        worst(*plane, port);
    }
    for o in &scenario.obstacles {
        let c = Vector3::from(o.centre_m);
        for i in 0..=n {
            cmd.clearance_m = cmd
                .clearance_m
                .min((chain.plane_origin(i) - c).norm() - o.radius_m);
        }
    }
    // Docked by the estimate: inside the final docking treatment's tolerance where the
    // scenario has one, else inside [tolerance].
    let (pos_tol, angle_tol) = scenario.final_docking.map_or(
        (scenario.tolerance.position_m, scenario.tolerance.angle_rad),
        |f| (f.position_m, f.angle_rad),
    );
    let within = cmd.position_error_m <= pos_tol && cmd.angle_error_rad <= angle_tol;
    cmd.finished = match (scenario.kind, &scenario.pattern) {
        (Kind::SelfMotion, Some(p)) if t >= p.duration_s => Some(Outcome::PatternCompleted),
        (Kind::SelfMotion, _) => None,
        _ if within => Some(Outcome::Docked),
        _ => None,
    };
    cmd
}

/// Builds the levels of this scenario (in ḋ), returns how many.
fn build_levels(
    scenario: &Scenario,
    chain: &ChainPose,
    free: &FreeFloating,
    holds: &Holds,
    pace: &Pace,
    t: f64,
    levels: &mut [Level; 3],
) -> Result<heapless::Vec<usize, 3>, ControlError> {
    let n = chain.bays();
    for level in levels.iter_mut() {
        level.clear(3 * n);
    }
    let all = |count: usize| (0..count).collect();
    let ik = &scenario.ik;
    let rows = ControlError::TooManyTaskRows;
    let docking = scenario.docking_port.map(|p| p.port());
    match scenario.kind {
        Kind::Docking | Kind::Pseudokinematic => {
            let port = docking.ok_or(ControlError::MissingPort)?;
            tasks::push_docking(&mut levels[0], chain, free, n, &port, pace).ok_or(rows)?;
            Ok(all(1))
        }
        Kind::DockingObstacle => {
            let port = docking.ok_or(ControlError::MissingPort)?;
            tasks::push_docking(&mut levels[0], chain, free, n, &port, pace).ok_or(rows)?;
            tasks::push_obstacles(&mut levels[1], chain, free, &scenario.obstacles, ik)
                .ok_or(rows)?;
            if let Some(plane) = holds.still {
                tasks::push_hold(&mut levels[2], chain, free, plane).ok_or(rows)?;
            }
            // Levels without rows (no plane near an obstacle, no hold) drop out.
            Ok((0..3).filter(|&i| i == 0 || levels[i].rows() > 0).collect())
        }
        Kind::DualDocking => {
            let port = docking.ok_or(ControlError::MissingPort)?;
            let other = scenario
                .free_endplane_port
                .ok_or(ControlError::MissingPort)?
                .port();
            tasks::push_docking(&mut levels[0], chain, free, n, &port, pace).ok_or(rows)?;
            tasks::push_docking(&mut levels[1], chain, free, 0, &other, pace).ok_or(rows)?;
            Ok(all(2))
        }
        Kind::SelfMotion => {
            let pattern = scenario.pattern.as_ref().ok_or(ControlError::MissingPort)?;
            for (level, (plane, port)) in levels.iter_mut().zip(holds.ports.iter().flatten()) {
                // Holding still: stage 2's pace (the final treatment is for ports).
                tasks::push_docking(level, chain, free, *plane, port, &Pace::of(ik)).ok_or(rows)?;
            }
            let speed =
                pattern.amplitude_m_per_s * (core::f64::consts::TAU * t / pattern.period_s).sin();
            let axis = Vector3::from(pattern.axis);
            tasks::push_plane_component(&mut levels[2], chain, free, pattern.plane, &axis, speed)
                .ok_or(rows)?;
            Ok(all(3))
        }
    }
}

/// The J_d singularity monitor (§IV): σ_min of the main task's fixed-base Jacobian (free
/// endplane held), in actuator rates; infinite for a scenario without a port-bound main
/// task. Nothing in the control law depends on it.
pub fn fixed_base_sigma_min(
    scenario: &Scenario,
    chain: &ChainPose,
    free: &FreeFloating,
    holds: &Holds,
    ws: &mut Workspace,
) -> Result<f64, ControlError> {
    let (plane, port) = match (scenario.docking_port, holds.ports[0]) {
        (Some(p), _) => (chain.bays(), p.port()),
        (None, Some(h)) => h,
        (None, None) => return Ok(f64::INFINITY),
    };
    ws.fixed.reset(5, 3 * chain.bays());
    port.task_jacobian(chain, free, plane, Reference::FixedBase, &mut ws.fixed, 0);
    free.columns_to_actuator_rates(&mut ws.fixed);
    ws.fixed_svd
        .compute_warm(&ws.fixed)
        .map_err(crate::ik::IkError::from)?;
    Ok(ws.fixed_svd.sigma_min())
}

/// Stage 2: fills `cmd.rates` and the measures behind them.
#[allow(clippy::too_many_arguments)]
pub fn inverse_kinematics(
    scenario: &Scenario,
    limits: &Limits,
    chain: &ChainPose,
    free: &FreeFloating,
    lengths: &[f64],
    holds: &Holds,
    pace: &Pace,
    t: f64,
    cmd: &mut Command,
    ws: &mut Workspace,
) -> Result<(), ControlError> {
    let joints = lengths.len();
    let ik = &scenario.ik;
    let order = build_levels(scenario, chain, free, holds, pace, t, &mut ws.levels)?;
    for &i in &order {
        free.columns_to_actuator_rates(&mut ws.levels[i].jacobian);
    }

    let ranges = [StrokeRange {
        lo: limits.soft_min_m,
        hi: limits.soft_max_m,
    }; MAX_JOINTS];
    let l = JointVector::from_slice(lengths);
    let push = stroke_limit_rate(
        &l,
        &ranges[..joints],
        &StrokeAvoidance {
            margin: ik.stroke_margin_m,
            gain: ik.stroke_gain_m_per_s,
        },
    )?;
    let damping = [
        DampingConfig::new(ik.damping_sigma, ik.damping_lambda)?,
        DampingConfig::new(ik.damping_sigma, ik.lower_level_lambda)?,
    ];
    let mut locked = [false; MAX_JOINTS];
    let mut rates = JointVector::zeros(joints, 1);
    let mut main_scale = 1.0;
    for pass in 0..CLAMP_PASSES {
        let inc = solve_once(
            scenario, chain, free, &order, &push, &locked, damping, t, ws,
        )?;
        if pass == 0 {
            // The main task's singular values with every actuator free.
            let sigma = if scenario.kind == Kind::Pseudokinematic {
                ws.svd
                    .compute_values(&ws.levels[0].jacobian)
                    .map_err(crate::ik::IkError::from)?;
                ws.svd.singular_values()
            } else {
                ws.solver.solution().main_singular_values()
            };
            cmd.sigma_min = sigma.last().copied().unwrap_or(0.0);
            cmd.manipulability = sigma.iter().product();
        }
        (rates, main_scale) = fit_to_speed(&inc, limits.max_speed_m_per_s)?;
        let mut newly = false;
        for i in 0..joints {
            let next = lengths[i] + limits.period_s * rates[(i, 0)];
            let leaving = (next > limits.soft_max_m && rates[(i, 0)] > 0.0)
                || (next < limits.soft_min_m && rates[(i, 0)] < 0.0);
            if leaving && !locked[i] {
                locked[i] = true;
                newly = true;
            }
        }
        if !newly {
            break;
        }
    }
    // Whatever still leaves the range after the passes is stopped at the boundary.
    for i in 0..joints {
        let next = lengths[i] + limits.period_s * rates[(i, 0)];
        if next > limits.soft_max_m || next < limits.soft_min_m {
            let edge = next.clamp(limits.soft_min_m, limits.soft_max_m);
            rates[(i, 0)] = (edge - lengths[i]) / limits.period_s;
            locked[i] = true;
        }
    }
    cmd.locked_joints = locked[..joints].iter().filter(|&&x| x).count();
    cmd.speed_scale = main_scale;
    cmd.rates[..joints].copy_from_slice(rates.as_slice());
    Ok(())
}

/// A step as the sum of its priority levels' contributions, highest first (the last one
/// the null-space term).
#[derive(Clone, Copy, Debug)]
struct Increments {
    parts: [JointVector; 4],
    count: usize,
}

/// Share of the rated speed the main task's part may take when lower parts want some: the
/// rig is so slow that the main task alone saturates an actuator nearly every step, and a
/// lower part (the hold, the stroke push) could then get no share at all.
const MAIN_SPEED_BUDGET: f64 = 0.8;

/// Fits a step to the rated speed level by level: the main task's part is scaled (its
/// direction kept) to fit the rated speed, or [`MAIN_SPEED_BUDGET`] of it when lower parts
/// are non-zero, and each lower part then gets the largest share in [0, 1] that the rated
/// speed still allows. Lower parts live in the null spaces of the higher ones, so this
/// never disturbs a higher task, and a greedy lower task cannot slow the main task down.
/// Returns the rates and the main part's scale.
fn fit_to_speed(inc: &Increments, rated: f64) -> Result<(JointVector, f64), ControlError> {
    let lower = &inc.parts[1..inc.count];
    let budget = if lower.iter().any(|p| p.max_abs() > 0.0) {
        MAIN_SPEED_BUDGET
    } else {
        1.0
    };
    let mut rates = inc.parts[0];
    let main_scale = scale_to_rated_speed(&mut rates, budget * rated)?;
    for part in lower {
        let mut share = 1.0f64;
        for (r, p) in rates.as_slice().iter().zip(part.as_slice()) {
            if *p > 0.0 {
                share = share.min((rated - r) / p);
            } else if *p < 0.0 {
                share = share.min((-rated - r) / p);
            }
        }
        rates.axpy(share.clamp(0.0, 1.0), part);
    }
    Ok((rates, main_scale))
}

/// One solve of the levels `order` names (highest first) with the locked actuators'
/// columns removed.
#[allow(clippy::too_many_arguments)]
fn solve_once(
    scenario: &Scenario,
    chain: &ChainPose,
    free: &FreeFloating,
    order: &[usize],
    push: &JointVector,
    locked: &[bool; MAX_JOINTS],
    damping: [DampingConfig; 2],
    t: f64,
    ws: &mut Workspace,
) -> Result<Increments, ControlError> {
    let joints = push.len();
    let mut d_r = *push;
    let any_locked = locked[..joints].iter().any(|&x| x);
    if any_locked {
        for (held, &i) in ws.held.iter_mut().zip(order) {
            held.assign(&ws.levels[i].jacobian);
        }
        for i in (0..joints).filter(|&i| locked[i]) {
            d_r[(i, 0)] = 0.0;
            for j in ws.held.iter_mut().take(order.len()) {
                for r in 0..j.rows() {
                    j[(r, i)] = 0.0;
                }
            }
        }
    }
    let main = &ws.levels[order[0]];
    if scenario.kind == Kind::Pseudokinematic {
        return pseudokinematic(scenario, chain, free, &main.rate, &d_r, locked, t);
    }
    let mut list: heapless::Vec<Task<'_, MAX_TASK_ROWS, MAX_JOINTS>, 3> = heapless::Vec::new();
    for (k, &i) in order.iter().enumerate() {
        let level = &ws.levels[i];
        let j = if any_locked {
            &ws.held[k]
        } else {
            &level.jacobian
        };
        // Every level is damped near its singularities. A lower level's projected Jacobian
        // loses rank whenever the higher levels use up its freedom, and there its residual
        // is large (it asks for what the freedom left cannot give), so it takes the
        // stronger damping. Damping a level never disturbs the higher ones.
        let _ = list.push(Task::new(j, &level.rate).damped(damping[usize::from(k > 0)]));
    }
    let sol = ws
        .solver
        .solve(&list, Some(&d_r), &PriorityConfig::default())?;
    let mut count = order.len() + 1;
    let mut parts = [JointVector::zeros(joints, 1); 4];
    parts[..count].copy_from_slice(&sol.increments[..count]);
    if order.len() > 1 && ws.levels[order[1]].fitted_with_main {
        let corrective = parts[1];
        parts[0].axpy(1.0, &corrective);
        parts.copy_within(2..count, 1);
        count -= 1;
    }
    Ok(Increments { parts, count })
}

/// Eqs. 21-23 with the free endplane's angular velocity ω_0 prescribed. Its linear
/// velocity is eliminated first with P = 0 (v_0 = ω_0 × (r_0 − c) − Σμ J_n ḋ / M), which
/// leaves `J_0 = [−[r_N − c]× ; map]` (5×3), J_d = the docking task with only the centre of
/// mass's reaction (5×3N), H_0 = I_c and H_d = the angular momentum rows.
#[allow(clippy::too_many_arguments)]
fn pseudokinematic(
    scenario: &Scenario,
    chain: &ChainPose,
    free: &FreeFloating,
    xe_dot: &TaskVector,
    d_r: &JointVector,
    locked: &[bool; MAX_JOINTS],
    t: f64,
) -> Result<Increments, ControlError> {
    let n = chain.bays();
    let joints = 3 * n;
    let rot = scenario
        .free_endplane_rotation
        .as_ref()
        .ok_or(ControlError::MissingPort)?;
    let port = scenario
        .docking_port
        .ok_or(ControlError::MissingPort)?
        .port();
    let centroid = chain.plane_origin(n);
    let normal = chain.outward_normal(n);
    let state = port.state(centroid, &normal);
    let map = port.normal_rate_map(&state, &normal);

    let mut j_d = TaskMatrix::zeros(5, joints);
    free.point_fixed(chain, n, centroid)
        .plus(&free.reaction_linear)
        .write_rows(&mut j_d, 0);
    free.plane_angular_fixed(n)
        .write_mapped_rows(&map, &mut j_d, 3);
    let mut h_d = TaskMatrix::zeros(3, joints);
    free.angular_momentum.write_rows(&mut h_d, 0);
    for m in [&mut j_d, &mut h_d] {
        free.columns_to_actuator_rates(m);
        for i in (0..joints).filter(|&i| locked[i]) {
            for r in 0..m.rows() {
                m[(r, i)] = 0.0;
            }
        }
    }
    let lever = -(centroid - free.mass.centre).cross_matrix();
    let mut j_0 = TaskMatrix::zeros(5, 3);
    let mut h_0 = TaskMatrix::zeros(3, 3);
    for r in 0..3 {
        for c in 0..3 {
            j_0[(r, c)] = lever[(r, c)];
            h_0[(r, c)] = free.mass.inertia[(r, c)];
        }
    }
    for r in 0..2 {
        for c in 0..3 {
            j_0[(3 + r, c)] = map[(r, c)];
        }
    }
    let axis = Vector3::from(rot.axis).normalize();
    let omega = axis * rot.amplitude_rad_per_s * (core::f64::consts::TAU * t / rot.period_s).sin();
    // Eq. 23 is linear in (ẋ_e, Φ̇_0): solve for the prescribed rotation alone and for the
    // docking alone. Each part conserves momentum by itself, so the speed fit may keep the
    // rotation whole (it is the pattern the scenario prescribes) and slow only the docking.
    let zero_task = TaskVector::zeros(xe_dot.len(), 1);
    let zero_turn = JointVector::zeros(3, 1);
    let turn = JointVector::from_slice(omega.as_slice());
    let mut parts = [JointVector::zeros(joints, 1); 4];
    for (part, (xe, phi0_dot, d_r2)) in parts
        .iter_mut()
        .zip([(&zero_task, &turn, None), (xe_dot, &zero_turn, Some(d_r))])
    {
        let pb = PseudokinematicProblem {
            j_0: &j_0,
            j_d: &j_d,
            h_0: &h_0,
            h_d: &h_d,
            phi0_dot,
            xe_dot: xe,
            d_r2,
        };
        *part = solve_pseudokinematic(&pb, Tolerance::Default)?.rates;
    }
    Ok(Increments { parts, count: 2 })
}
