//! `vgt model`: what the rig file describes, as numbers an operator can check.

use controller::model::VgtModel;
use controller::rig::Rig;
use nalgebra::{Matrix3, Vector3};
use std::path::Path;
use std::process::ExitCode;

pub fn run(rig_path: Option<&Path>) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let rig = controller::rig::Rig::load_or_default(rig_path)?;
    let model = rig.model();
    let n = rig.bays;
    println!(
        "VGT rig: {n} bays, {} actuators ({} nodes, {} members)",
        rig.actuator_count(),
        model.mass.node_count(),
        model.mass.members().len()
    );
    println!(
        "  passive batten {:.3} m, diagonal {:.3} m",
        rig.geometry.passive_batten_length_m, rig.geometry.diagonal_length_m
    );
    println!(
        "  actuator soft range {:.3}..{:.3} m (limiter {:.3} m), {:.4} mm per encoder pulse, rated {:.2} mm/s",
        rig.actuator.soft_min_length_m,
        rig.actuator.soft_max_length_m,
        rig.actuator.mechanical_max_length_m,
        rig.metres_per_pulse() * 1e3,
        rig.rated_actuator_speed_m_per_s() * 1e3
    );
    println!("  total mass {:.3} kg", model.mass.total_kg());
    let (lo, hi, mid) = (
        rig.actuator.soft_min_length_m,
        rig.actuator.soft_max_length_m,
        rig.mid_stroke_m(),
    );
    for (label, l) in [
        ("all retracted", lo),
        ("mid stroke", mid),
        ("all extended", hi),
    ] {
        let chain = model.straight(l)?;
        let free = controller::model::jacobian::FreeFloating::new(&model.mass, &chain)?;
        let i = free.mass.inertia.symmetric_eigenvalues();
        println!(
            "  straight, {label} ({l:.3} m): docking plane {:.4} m from the free endplane; principal inertia {:.3} {:.3} {:.3} kg·m²",
            chain.plane_origin(n).norm(),
            i.min(),
            i.median(),
            i.max()
        );
    }
    let bend = bent(&rig, &model)?;
    println!(
        "  reach: bending every bay fully (actuator 0 retracted, 1 and 2 extended) turns the docking normal {:.1}° and moves its centroid {:.4} m sideways",
        bend.0.to_degrees(),
        bend.1
    );
    Ok(ExitCode::SUCCESS)
}

/// Docking-plane tilt and lateral offset when every bay bends the same way to the limit.
fn bent(rig: &Rig, model: &VgtModel) -> Result<(f64, f64), controller::model::ModelError> {
    let (lo, hi) = (
        rig.actuator.soft_min_length_m,
        rig.actuator.soft_max_length_m,
    );
    let lengths: Vec<f64> = (0..rig.actuator_count())
        .map(|i| if i % 3 == 0 { lo } else { hi })
        .collect();
    let warm = model.straight(rig.mid_stroke_m())?;
    let chain =
        model.chain_from_lengths(&Matrix3::identity(), &Vector3::zeros(), &lengths, &warm)?;
    let n = rig.bays;
    let tilt = chain
        .plane_normal(n)
        .dot(&Vector3::z())
        .clamp(-1.0, 1.0)
        .acos();
    let o = chain.plane_origin(n);
    Ok((tilt, o.xy().norm()))
}

trait Median {
    fn median(&self) -> f64;
}

impl Median for Vector3<f64> {
    fn median(&self) -> f64 {
        let mut v = [self.x, self.y, self.z];
        v.sort_by(f64::total_cmp);
        v[1]
    }
}
