//! The generalized Jacobian of the docking task on the paper's rig, and why the free
//! floating matters.
//!
//! The paper's 4-bay rig (`Rig::paper_default`) stands straight with every actuator at mid
//! stroke. For the shipped `docking` scenario's port, the docking plane (passive plane N)
//! has a five-DOF control vector: its centroid (3) and the two angles (φ, θ) of its outward
//! normal in the port's frame (Eq. 24). Its Jacobian comes in two versions:
//!
//! - **generalized** (`Reference::FreeFloating`, Eqs. 4-8c): the free endplane is not
//!   fixed, so every actuator motion also moves and turns the free endplane so that the
//!   linear and angular momentum stay zero (Eq. 4, the reaction `Φ̇_0 = −H_0⁻¹ H_d ḋ`);
//! - **fixed-base** (`Reference::FixedBase`): the free endplane held still, the kinematic
//!   Jacobian of the same truss bolted to a platform.
//!
//! Both are built in governing-vector rates ḋ and converted to actuator rates l̇ (bay k's
//! columns times `(∂l_k/∂d_k)⁻¹`), as the controller uses them. The example prints the
//! generalized Jacobian, the singular values of both, and what one actuator's motion does
//! with and without the reaction.
//!
//! Run with `cargo run -p controller --example generalized_jacobian`.

use controller::linalg::{Svd, TaskMatrix};
use controller::model::jacobian::FreeFloating;
use controller::model::port::Reference;
use controller::rig::Rig;
use controller::scenario::Scenario;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let rig = Rig::paper_default();
    let model = rig.model();
    let n = rig.bays;
    let joints = rig.actuator_count();

    // The straight chain at mid stroke (0.510 m), free endplane at the inertial origin.
    let chain = model.straight(rig.mid_stroke_m())?;
    // Mass properties and the free endplane's reaction for this configuration (Eqs. 3-4).
    let free = FreeFloating::new(&model.mass, &chain)?;
    let port = Scenario::load("docking", &rig)?
        .docking_port
        .ok_or("the docking scenario has a port")?
        .port();
    println!(
        "paper's rig: {n} bays, {joints} actuators at {:.3} m, {:.2} kg; docking plane at z = {:.4} m",
        rig.mid_stroke_m(),
        free.mass.total_kg,
        chain.plane_origin(n).z
    );

    // The 5 × 3N docking-task Jacobians of plane N (Eqs. 8-8c), then in actuator rates.
    let jacobian = |reference| {
        let mut j = TaskMatrix::zeros(5, joints);
        port.task_jacobian(&chain, &free, n, reference, &mut j, 0);
        free.columns_to_actuator_rates(&mut j);
        j
    };
    let j_gen = jacobian(Reference::FreeFloating);
    let j_fix = jacobian(Reference::FixedBase);

    println!("\ngeneralized Jacobian J (rows x, y, z [m/m], φ, θ [rad/m]; columns l̇ bay-major):");
    for i in 0..5 {
        // Entries that round to zero print as 0.00, whatever their sign.
        let entry = |v: f64| if v.abs() < 0.005 { 0.0 } else { v };
        let row: Vec<String> = (0..joints)
            .map(|c| format!("{:6.2}", entry(j_gen[(i, c)])))
            .collect();
        println!("  {}", row.join(" "));
    }

    let (s_gen, s_fix) = (Svd::new(&j_gen)?, Svd::new(&j_fix)?);
    let show = |s: &[f64]| {
        s.iter()
            .map(|v| format!("{v:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!("\nsingular values (actuator rates):");
    println!(
        "  generalized  [{}]  condition {:.2}",
        show(s_gen.singular_values()),
        s_gen.condition_number()
    );
    println!(
        "  fixed-base   [{}]  condition {:.2}",
        show(s_fix.singular_values()),
        s_fix.condition_number()
    );
    println!(
        "  |J_gen − J_fix|_F / |J_fix|_F = {:.3}",
        (j_gen.view() - j_fix.view()).norm() / j_fix.view().norm()
    );

    // Bay 1's actuator 0 extending at 1 mm/s, all others still.
    let mut rates = vec![0.0; joints];
    rates[0] = 1e-3;
    // ẋ = J l̇ (the task rates this motion produces).
    let apply = |j: &TaskMatrix| -> Vec<f64> {
        (0..5)
            .map(|i| (0..joints).map(|c| j[(i, c)] * rates[c]).sum())
            .collect()
    };
    let (x_gen, x_fix) = (apply(&j_gen), apply(&j_fix));
    let w0 = free.endplane_angular_velocity(&rates);
    println!("\nactuator (bay 1, 0) at 1 mm/s:");
    println!(
        "  free endplane turns at ({:.2e}, {:.2e}, {:.2e}) rad/s (fixed base: 0)",
        w0.x, w0.y, w0.z
    );
    println!(
        "  docking-plane centroid moves at ({:+.3}, {:+.3}, {:+.3}) mm/s free-floating, \
         ({:+.3}, {:+.3}, {:+.3}) mm/s on a fixed base",
        x_gen[0] * 1e3,
        x_gen[1] * 1e3,
        x_gen[2] * 1e3,
        x_fix[0] * 1e3,
        x_fix[1] * 1e3,
        x_fix[2] * 1e3
    );
    Ok(())
}
