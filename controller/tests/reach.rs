//! The reach map's pieces: named cells dock inside the stroke and the commanded speed (or
//! say why not), the structure check separates a port some in-stroke shape could hold from
//! one none can, and the rotation that separates the two in practice is measured: a
//! free-floating truss turns about a horizontal axis only by a fraction of a degree per
//! bending loop, about its own axis quickly (the loops that change the halves' inertia as
//! well, which stage 1 swims, turn it some ten times more: `controller/tests/swim.rs`).

use controller::analysis::reach::{run_cell, structure_reach, ReachSearch};
use controller::model::momentum::MassProperties;
use controller::model::plant::Plant;
use controller::model::port::Port;
use controller::rig::Rig;
use controller::scenario::Scenario;
use nalgebra::Vector3;

#[test]
fn named_cells_dock_inside_the_stroke_and_the_speed_or_say_why_not() {
    let rig = Rig::paper_default();
    let base = Scenario::load("docking", &rig).unwrap();
    let limit = rig.commanded_speed_limit_m_per_s();
    // The last two only after swimming (one loop, two).
    for (offset, tilt) in [
        (0.10, 5.0),
        (0.20, 40.0),
        (0.30, 35.0),
        (0.30, 30.0),
        (0.25, 20.0),
    ] {
        let cell = run_cell(&rig, &base, offset, tilt).unwrap();
        let s = &cell.summary;
        assert!(cell.docked(), "{offset} m {tilt}°: {:?}", s.outcome);
        assert!(
            s.tightest_stroke_margin_m >= 0.0,
            "{offset} m {tilt}°: {s:?}"
        );
        assert!(
            s.fastest_true_m_per_s.unwrap() <= limit * (1.0 + 1e-9),
            "{s:?}"
        );
        let truth = s.truth.unwrap();
        assert!(
            truth.within(&base.tolerance),
            "{offset} m {tilt}°: {truth:?}"
        );
        assert!(cell.structure.is_none());
    }
    // Far to the side with little tilt: not docked even after the swimming loops allowed,
    // within the stroke all the same, and a limit of the strategy (shapes that could hold
    // the plane there exist).
    let cell = run_cell(&rig, &base, 0.40, 5.0).unwrap();
    assert!(!cell.docked());
    assert!(cell.summary.tightest_stroke_margin_m >= 0.0);
    let s = cell.structure.unwrap();
    assert!(s.within(1e-6, 1e-6), "{s:?}");
    let (lo, hi) = (
        rig.actuator.soft_min_length_m,
        rig.actuator.soft_max_length_m,
    );
    assert!(s.lengths.iter().all(|l| (lo..=hi).contains(l)));
}

#[test]
fn the_structure_check_tells_a_port_some_shape_holds_from_one_none_can() {
    let rig = Rig::paper_default();
    let model = rig.model();
    let start = model.straight(0.51).unwrap();
    let centre = MassProperties::new(&model.mass, start.nodes()).centre;
    let search = ReachSearch {
        samples: 200,
        refined: 3,
        range_m: (
            rig.actuator.soft_min_length_m,
            rig.actuator.soft_max_length_m,
        ),
    };
    // Where the start puts the plane: held by a shape (the start's, or another; the angle
    // there is zero, where the miss is not smooth and the refinement slows down).
    let here = Port::new(*start.plane_origin(4), &start.outward_normal(4));
    let r = structure_reach(&model, 4, &here, &centre, &search).unwrap();
    assert!(r.within(1e-9, 1e-5), "{r:?}");
    // Three metres from the centre of mass: farther than the chain reaches.
    let far = Port::new(centre + Vector3::new(0.0, 0.0, 3.0), &Vector3::z());
    let r = structure_reach(&model, 4, &far, &centre, &search).unwrap();
    assert!(!r.within(1e-3, 1e-3), "{r:?}");
    assert!(r.distance_miss_m > 1.0, "{r:?}");
    // At the right distance, but the normal turned 90° from the direction to the centre:
    // no bend inside the stroke tilts the end plane that far.
    let d = (start.plane_origin(4) - centre).norm();
    let side = Port::new(centre + Vector3::new(0.0, 0.0, d), &Vector3::x());
    let r = structure_reach(&model, 4, &side, &centre, &search).unwrap();
    assert!(r.angle_miss_rad > 0.1, "{r:?}");
}

/// Lengths of a bend of `b` toward `alpha` in the bays below `split`, `upper` above it.
fn bend(split: usize, lower: f64, upper: f64, alpha: f64) -> Vec<f64> {
    (0..12)
        .map(|i| {
            let beta = std::f64::consts::TAU * ((i % 3) as f64 + 1.0) / 3.0;
            let b = if i / 3 < split { lower } else { upper };
            0.51 - b * (alpha - beta).cos()
        })
        .collect()
}

#[test]
fn the_truss_turns_about_a_horizontal_axis_only_by_swimming_slowly() {
    let model = Rig::paper_default().model();
    let start = vec![0.51; 12];
    // Bend the lower half toward x, then the upper, unbend the lower, then the upper: a
    // closed loop in the shape space, 0.07 m of bend.
    let mut p = Plant::new(&model, &start).unwrap();
    for corner in [
        bend(2, 0.07, 0.0, 0.0),
        bend(2, 0.07, 0.07, 0.0),
        bend(2, 0.0, 0.07, 0.0),
    ] {
        p.advance_to(100.0, &corner).unwrap();
    }
    p.advance_to(100.0, &start).unwrap();
    let (axis, angle) = p.attitude().axis_angle().unwrap();
    assert!(axis.y.abs() > 0.99, "about {axis:?}");
    assert!(
        (0.01f64.to_radians()..0.2f64.to_radians()).contains(&angle),
        "one loop turned {} deg",
        angle.to_degrees()
    );
    // The same bend whose direction goes once round: a large turn about the chain's axis.
    let mut p = Plant::new(&model, &start).unwrap();
    for k in 0..=24 {
        let alpha = std::f64::consts::TAU * k as f64 / 24.0;
        p.advance_to(10.0, &bend(4, 0.07, 0.07, alpha)).unwrap();
    }
    p.advance_to(10.0, &start).unwrap();
    let (axis, angle) = p.attitude().axis_angle().unwrap();
    assert!(
        axis.z.abs() > 0.99 && angle > 90f64.to_radians(),
        "{axis:?} {angle}"
    );
}
