//! One inverse-kinematics step of the docking task, by hand.
//!
//! The paper's rig stands straight at mid stroke; the shipped `docking` scenario's port is
//! 0.30 m to the side and tilted 35°. The commanded docking-task velocity ẋ (centroid
//! velocity and (φ̇, θ̇), Eqs. 24-25) heads straight for the port, as stage 2 of the run
//! commands it (`control::tasks::port_rates`). Then:
//!
//! 1. the **Moore-Penrose** solution of Eq. 9, `l̇ = J⁺ẋ` (minimum norm, no null-space
//!    term), with J the generalized Jacobian of the docking task (Eqs. 4-8c) in actuator
//!    rates;
//! 2. the **two-order task-priority** solution (Eqs. 16-17): the docking task first, the
//!    free endplane's twist held at zero second (Eq. 15, `J_0 l̇ = 0`), solved in the docking
//!    task's null space `I − J⁺J`.
//!
//! Each is checked against the defining identity `J l̇ = ẋ` (the residual is rounding), and
//! the second level's effect is shown on the free endplane's motion. The controller then
//! scales a step to the rated actuator speed (1.1 mm/s) and holds actuators at their
//! stroke limits; that part is left out here.
//!
//! Run with `cargo run -p controller --example ik_step`.

use controller::control::tasks::{port_rates, Pace};
use controller::ik::pinv::solve_eq9;
use controller::ik::priority::{solve_priority, PriorityConfig, Task};
use controller::linalg::{JointVector, TaskMatrix, TaskVector, Tolerance};
use controller::model::jacobian::FreeFloating;
use controller::model::port::Reference;
use controller::rig::Rig;
use controller::scenario::Scenario;

/// `J l̇` for the used corner of `j`.
fn apply(j: &TaskMatrix, rates: &JointVector) -> Vec<f64> {
    (0..j.rows())
        .map(|i| (0..j.cols()).map(|c| j[(i, c)] * rates[(c, 0)]).sum())
        .collect()
}

/// Largest |a_i − b_i|.
fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max)
}

/// Euclidean norm.
fn norm(a: &[f64]) -> f64 {
    a.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn mm_per_s(rates: &JointVector) -> String {
    rates
        .as_slice()
        .iter()
        .map(|r| format!("{:+.2}", r * 1e3))
        .collect::<Vec<_>>()
        .join(" ")
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("docking", &rig)?;
    let model = rig.model();
    let (n, joints) = (rig.bays, rig.actuator_count());
    let chain = model.straight(rig.mid_stroke_m())?;
    let free = FreeFloating::new(&model.mass, &chain)?;
    let port = scenario
        .docking_port
        .ok_or("the docking scenario has a port")?
        .port();

    // Main task: the 5-row docking task of plane N, generalized, in actuator rates.
    let mut j = TaskMatrix::zeros(5, joints);
    let state = port.task_jacobian(&chain, &free, n, Reference::FreeFloating, &mut j, 0);
    free.columns_to_actuator_rates(&mut j);
    let x_dot = TaskVector::from_slice(&port_rates(&state, &port, &Pace::of(&scenario.ik)));
    println!(
        "docking plane {:.1} mm from the port, {:.2}° off its axis",
        state.position_error_m * 1e3,
        state.angle_error_rad.to_degrees()
    );
    let x = x_dot.as_slice();
    println!(
        "commanded ẋ: centroid ({:+.3}, {:+.3}, {:+.3}) mm/s, (φ̇, θ̇) = ({:+.3}, {:+.3}) mrad/s",
        x[0] * 1e3,
        x[1] * 1e3,
        x[2] * 1e3,
        x[3] * 1e3,
        x[4] * 1e3
    );

    // 1. Eq. 9 without the null-space term: the minimum-norm l̇ = J⁺ẋ.
    let l_mp = solve_eq9(&j, &x_dot, None, Tolerance::Default)?;
    println!(
        "\nMoore-Penrose l̇ = J⁺ẋ [mm/s, bay-major]:\n  {}",
        mm_per_s(&l_mp)
    );
    println!(
        "  |l̇| = {:.3} mm/s; residual max|J l̇ − ẋ| = {:.1e}",
        l_mp.norm() * 1e3,
        max_diff(&apply(&j, &l_mp), x)
    );

    // 2. Second level: the free endplane's twist (centroid velocity, angular velocity),
    //    generalized (Eq. 15), in actuator rates, commanded to zero.
    let mut j0 = TaskMatrix::zeros(6, joints);
    free.point(&chain, 0, chain.plane_origin(0))
        .write_rows(&mut j0, 0);
    free.reaction_angular.write_rows(&mut j0, 3);
    free.columns_to_actuator_rates(&mut j0);
    let still = TaskVector::zeros(6, 1);
    let levels = [Task::new(&j, &x_dot), Task::new(&j0, &still)];
    let solution = solve_priority(&levels, None, &PriorityConfig::default())?;
    // The second level has rank 5, not 6: on the straight chain no actuator motion spins
    // the free endplane about the chain's axis, so that component is zero anyway.
    let l_tp = &solution.rates;
    println!(
        "\ntask priority (docking, then free endplane still) l̇ [mm/s]:\n  {}",
        mm_per_s(l_tp)
    );
    println!(
        "  |l̇| = {:.3} mm/s; residual max|J l̇ − ẋ| = {:.1e}; level ranks {:?}",
        l_tp.norm() * 1e3,
        max_diff(&apply(&j, l_tp), x),
        &solution.level_ranks[..solution.levels]
    );
    println!(
        "  free endplane twist |J_0 l̇| [m/s and rad/s]: {:.3e} (Moore-Penrose) -> {:.1e} (task priority)",
        norm(&apply(&j0, &l_mp)),
        norm(&apply(&j0, l_tp))
    );

    let rated = rig.rated_actuator_speed_m_per_s();
    let fastest = l_mp.as_slice().iter().fold(0.0f64, |m, r| m.max(r.abs()));
    println!(
        "\nthe controller would scale the Moore-Penrose step by {:.3} to the rated {:.1} mm/s",
        (rated / fastest).min(1.0),
        rated * 1e3
    );
    Ok(())
}
