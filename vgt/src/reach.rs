//! `vgt reach`: how far the rig can dock inside its stroke range. Runs the docking scenario
//! offline against ports ever farther to the side and ever more tilted, and prints which
//! ones it docks to.

use controller::offline::simulate;
use controller::scenario::Scenario;
use std::path::Path;
use std::process::ExitCode;

pub fn run(rig_path: Option<&Path>) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let rig = controller::rig::Rig::load_or_default(rig_path)?;
    let base = Scenario::load("docking", &rig)?;
    let start = rig.model().straight(base.start_length_m)?;
    let height = start.plane_origin(rig.bays).z;
    let offsets = [0.10, 0.15, 0.20, 0.25, 0.30, 0.35];
    let tilts_deg = [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0];
    println!("docking from the straight mid-stroke start; port offset sideways (x), axis tilted toward +x");
    print!("{:>10}", "offset m");
    for t in tilts_deg {
        print!("{:>9}", format!("{t}°"));
    }
    println!();
    for d in offsets {
        print!("{d:>10.2}");
        for t in tilts_deg {
            let tilt = f64::to_radians(t);
            let mut s = base.clone();
            // The port where a uniformly bent chain of the same tilt would put the plane.
            let drop = d * (tilt / 2.0).tan();
            s.docking_port = Some(controller::scenario::PortSpec {
                centre_m: [d, 0.0, height - drop],
                axis: [tilt.sin(), 0.0, tilt.cos()],
            });
            let cell = match simulate(&rig, &s, usize::MAX, |_| {}) {
                Ok(summary) if summary.outcome.is_success() => {
                    format!("{:.0} s", summary.simulated_s)
                }
                Ok(summary) => summary.outcome.as_str().to_string(),
                Err(_) => "no plan".to_string(),
            };
            print!("{cell:>9}");
        }
        println!();
    }
    println!("(cells: simulated time to dock within tolerance, or why not)");
    Ok(ExitCode::SUCCESS)
}
