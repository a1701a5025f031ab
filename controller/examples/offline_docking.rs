//! A whole docking run offline: the shipped `docking` scenario (paper §V.D-E) on the paper's
//! rig, the controller and the true free-floating plant in one loop (`controller::offline`),
//! no processes, no IPC.
//!
//! Stage 1 moves the actuators in joint space, without inverse kinematics, to a
//! configuration planned on the free-floating model; stage 2 docks under inverse kinematics
//! with the generalized Jacobian of the docking task (Eqs. 4-8c, 24-25) and the
//! Moore-Penrose / task-priority solution (Eqs. 9, 16-18). The plant integrates the free
//! endplane's reaction (Eq. 4) exactly, and an auditor rebuilds the momentum from the node
//! trajectories alone (it must stay zero: Eq. 3 with const = 0).
//!
//! Run with `cargo run -p controller --example offline_docking`.

use controller::offline::simulate;
use controller::rig::Rig;
use controller::scenario::Scenario;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("docking", &rig)?;
    println!("scenario `{}`: {}", scenario.name, scenario.description);

    // `record` sees every `every`-th planned step (and the last): count them per stage. The
    // last one finds the plane docked and commands nothing, so the plant executes one less.
    let (mut approach_rows, mut ik_rows) = (0u64, 0u64);
    let every = 1;
    let summary = simulate(&rig, &scenario, every, |row| {
        // The log's stage codes are the IPC contract's (`record::STAGE_*`).
        if row.stage == controller::record::STAGE_APPROACH {
            approach_rows += 1;
        } else {
            ik_rows += 1;
        }
    })?;

    // The paper's docking runs both stages: CI runs this example, so a miscount fails it.
    assert!(
        approach_rows > 0 && ik_rows > 0,
        "both stages run: {approach_rows} approach, {ik_rows} inverse-kinematics steps"
    );
    let period_s = rig.control.period_s;
    println!(
        "outcome: {} after {} steps of {period_s} s ({:.2} s simulated)",
        summary.outcome.as_str(),
        summary.steps,
        summary.simulated_s
    );
    println!("  steps planned in stage 1 (approach, no IK): {approach_rows}");
    println!("  steps planned in stage 2 (inverse kinematics): {ik_rows}, the last one finishing");
    let truth = summary.truth.expect("the offline run's plant is its truth");
    println!(
        "final error: estimate {:.3} mm, {:.4} deg; truth (the plant) {:.3} mm, {:.4} deg \
         (tolerance {} mm, {:.2} deg)",
        summary.estimate.position_m * 1e3,
        summary.estimate.angle_rad.to_degrees(),
        truth.position_m * 1e3,
        truth.angle_rad.to_degrees(),
        scenario.tolerance.position_m * 1e3,
        scenario.tolerance.angle_rad.to_degrees()
    );
    println!(
        "fastest rate {:.3} mm/s (rated {:.3} mm/s), tightest stroke margin {:.1} mm",
        summary.fastest_rate_m_per_s * 1e3,
        rig.rated_actuator_speed_m_per_s() * 1e3,
        summary.tightest_stroke_margin_m * 1e3
    );
    println!(
        "smallest sigma_min of the docking task in stage 2: {:.3}; momentum residual {:.1e}",
        summary.smallest_sigma, summary.momentum_residual
    );
    Ok(())
}
