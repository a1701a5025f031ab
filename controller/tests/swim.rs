//! Swimming before stage 1 (`control::swim`): a loop closes on its start shape with the
//! structure turned toward its bend, momentum conserved along the nodes' trajectories; the
//! controller swims only where the approach alone does not dock, docks where it did not,
//! and executes the loops it planned.

use controller::analysis::reach::cell_port;
use controller::audit::Auditor;
use controller::control::swim::Swim;
use controller::control::{Controller, Outcome, Stage};
use controller::model::plant::Plant;
use controller::offline;
use controller::rig::Rig;
use controller::scenario::Scenario;
use nalgebra::Vector3;

/// A loop on the paper's rig toward `alpha`, about the size stage 1 gives it (bend and
/// stretch sharing the room the soft range leaves around mid-stroke).
fn paper_loop(alpha: f64) -> Swim {
    Swim {
        loops: 1,
        alpha,
        bend_m: 0.05,
        stretch_m: 0.05,
    }
}

/// Swims `swim` once from the straight start, in 1 s sub-steps at the commanded speed,
/// auditing momentum from the nodes; returns the plant and the largest residual.
fn swim_once(swim: &Swim) -> (Plant, f64) {
    let rig = Rig::paper_default();
    let model = rig.model();
    let start = vec![0.51; 12];
    let mut plant = Plant::new(&model, &start).unwrap();
    let mut audit = Auditor::new(&model.mass);
    audit.push(0.0, plant.nodes());
    let v = rig.commanded_speed_limit_m_per_s();
    let mut corner = start.clone();
    let mut t = 0.0;
    for k in 0..4 {
        swim.corner(&start, k, &mut corner);
        let (lo, hi) = (
            rig.actuator.soft_min_length_m,
            rig.actuator.soft_max_length_m,
        );
        assert!(corner.iter().all(|l| (lo..=hi).contains(l)), "{corner:?}");
        let from = plant.lengths().to_vec();
        let far = corner
            .iter()
            .zip(&from)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        let seconds = (far / v).ceil() as usize;
        for s in 1..=seconds {
            let f = s as f64 / seconds as f64;
            let at: Vec<f64> = from
                .iter()
                .zip(&corner)
                .map(|(a, b)| a + f * (b - a))
                .collect();
            plant.advance_to(far / v / seconds as f64, &at).unwrap();
            t += 1.0;
            audit.push(t, plant.nodes());
        }
    }
    let a = audit.result();
    (plant, a.p_residual.max(a.l_residual))
}

#[test]
fn a_loop_closes_on_its_start_shape_turned_toward_its_bend() {
    let (plant, residual) = swim_once(&paper_loop(0.0));
    assert!(plant.lengths().iter().all(|l| (l - 0.51).abs() < 1e-12));
    assert!(residual < 1e-6, "momentum residual {residual}");
    // Turned about +y: the chain's axis tilts toward +x, the bend's direction.
    let (axis, angle) = plant.attitude().axis_angle().unwrap();
    assert!(axis.y > 0.99, "about {axis:?}");
    assert!(
        (0.25f64.to_radians()..1.0f64.to_radians()).contains(&angle),
        "turned {} deg",
        angle.to_degrees()
    );
    let tilted = plant.attitude() * Vector3::z();
    assert!(tilted.x > 0.0, "{tilted:?}");
    // Toward the other side, the other way (not by quite as much: a bay's triangle is not
    // symmetric about the bend's axis).
    let (back, _) = swim_once(&paper_loop(std::f64::consts::PI));
    let (axis, other) = back.attitude().axis_angle().unwrap();
    assert!(
        axis.y < -0.99 && (0.5 * angle..2.0 * angle).contains(&other),
        "{axis:?} {other}"
    );
}

/// The docking scenario against the reach map's cell (`offset_m`, `tilt_deg`), free to
/// swim `loops` loops (with a time limit that leaves them room).
fn cell(offset_m: f64, tilt_deg: f64, loops: u32) -> (Rig, Scenario) {
    let rig = Rig::paper_default();
    let mut s = Scenario::load("docking", &rig).unwrap();
    let height = rig.model().straight(0.51).unwrap().plane_origin(4).z;
    s.docking_port = Some(cell_port(height, offset_m, tilt_deg));
    s.approach.as_mut().unwrap().swim_loops_max = loops;
    s.time_limit_s = 3000.0;
    (rig, s)
}

#[test]
fn stage_one_swims_only_where_the_approach_alone_does_not_dock() {
    // Near, little tilt: the approach alone docks, so no loop, whatever is allowed.
    let (rig, near) = cell(0.10, 5.0, 8);
    let c = Controller::new(&rig, &near, &[0.51; 12]).unwrap();
    assert_eq!(c.plan().unwrap().swim, None);
    // 0.30 m at 30°: without loops the run stops at the stroke limits...
    let (rig, far) = cell(0.30, 30.0, 0);
    let plain = offline::simulate(&rig, &far, usize::MAX, |_| {}).unwrap();
    assert_eq!(plain.outcome, Outcome::Limit, "{plain:?}");
    // ...with them it swims, then docks in the truth, inside the stroke and the speed.
    let (rig, far) = cell(0.30, 30.0, 8);
    let c = Controller::new(&rig, &far, &[0.51; 12]).unwrap();
    let swim = c.plan().unwrap().swim.expect("a swim");
    assert!((1..=8).contains(&swim.loops), "{swim:?}");
    let mut rows = 0usize;
    let mut at_start = 0usize;
    let mut away = false;
    let s = offline::simulate(&rig, &far, 1, |row| {
        rows += 1;
        // Every loop passes back through the start shape, in stage 1.
        let off = row
            .lengths_m
            .iter()
            .fold(0.0f64, |m, l| m.max((l - 0.51).abs()));
        if off > 0.01 {
            away = true;
        } else if away
            && off < 2e-4
            && row.stage == controller::record::stage_code(Stage::Approach, None)
        {
            at_start += 1;
            away = false;
        }
    })
    .unwrap();
    assert_eq!(s.outcome, Outcome::Docked, "{s:?}");
    assert!(s.truth.unwrap().within(&far.tolerance), "{s:?}");
    assert_eq!(at_start, swim.loops as usize, "loops executed");
    assert!(s.tightest_stroke_margin_m >= 0.0, "{s:?}");
    assert!(s.fastest_true_m_per_s.unwrap() <= rig.commanded_speed_limit_m_per_s() * (1.0 + 1e-9));
    assert!(s.momentum_residual < 1e-6, "{s:?}");
    assert!(
        rows > 0 && s.simulated_s > 250.0 * swim.loops as f64,
        "{s:?}"
    );
}

#[test]
fn the_swim_key_is_checked_and_named() {
    let rig = Rig::paper_default();
    let shipped = include_str!("../../scenarios/docking.toml");
    let with = |line: &str| {
        shipped.replacen(
            "standoff_m = 0.02",
            &format!("standoff_m = 0.02\n{line}"),
            1,
        )
    };
    // Absent: no swimming, as every shipped scenario.
    let s = Scenario::from_toml_str(shipped, &rig).unwrap();
    assert_eq!(s.approach.unwrap().swim_loops_max, 0);
    let s = Scenario::from_toml_str(&with("swim_loops_max = 12"), &rig).unwrap();
    assert_eq!(s.approach.unwrap().swim_loops_max, 12);
    for bad in [
        "swim_loops_max = 65",
        "swim_loops_max = -1",
        "swim_loops_max = 2.5",
    ] {
        let e = Scenario::from_toml_str(&with(bad), &rig)
            .unwrap_err()
            .to_string();
        assert!(e.contains("swim_loops_max"), "{bad}: {e}");
    }
}
