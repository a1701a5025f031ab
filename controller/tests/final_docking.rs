//! The final docking treatment (`[final_docking]`, paper §VI): inside the capture zone the
//! plane is brought in no faster than the final speeds, and "docked" waits for the final
//! tolerance, a quarter of `[tolerance]`; its keys are refused with their names when they
//! break a rule.

use controller::control::{Controller, Outcome};
use controller::linalg::TaskMatrix;
use controller::model::jacobian::FreeFloating;
use controller::model::plant::Plant;
use controller::model::port::Reference;
use controller::rig::Rig;
use controller::scenario::{PortSpec, Scenario, ScenarioError, SHIPPED};
use nalgebra::Vector3;

/// The docking scenario straight to stage 2, its port `offset_m` to the side of where the
/// straight start's docking plane is, the port's axis along the plane's normal.
fn near_port(rig: &Rig, offset_m: f64) -> (Scenario, Vec<f64>) {
    let mut s = Scenario::load("docking", rig).unwrap();
    s.approach = None;
    let lengths = vec![s.start_length_m; rig.actuator_count()];
    let plant = Plant::new(&rig.model(), &lengths).unwrap();
    let chain = plant.chain();
    let n = rig.bays;
    let centre = chain.plane_origin(n) + Vector3::new(offset_m, 0.0, 0.0);
    let axis = chain.outward_normal(n);
    s.docking_port = Some(PortSpec {
        centre_m: centre.into(),
        axis: axis.into(),
    });
    (s, lengths)
}

/// The docking plane's centroid speed commanded from `lengths` once the run's soft start
/// is over (the fifth step from the same lengths), m/s, and the outcome.
fn first_step(rig: &Rig, s: &Scenario, lengths: &[f64]) -> (f64, Option<Outcome>) {
    let mut c = Controller::new(rig, s, lengths).unwrap();
    let mut cmd = c.step(lengths).unwrap();
    for _ in 0..4 {
        cmd = c.step(lengths).unwrap();
    }
    let model = rig.model();
    let plant = Plant::new(&model, lengths).unwrap();
    let chain = plant.chain();
    let free = FreeFloating::new(&model.mass, chain).unwrap();
    let mut j = TaskMatrix::zeros(5, lengths.len());
    let port = s.docking_port.unwrap().port();
    port.task_jacobian(chain, &free, rig.bays, Reference::FreeFloating, &mut j, 0);
    free.columns_to_actuator_rates(&mut j);
    let v: Vec<f64> = (0..3)
        .map(|r| (0..lengths.len()).map(|c| j[(r, c)] * cmd.rates[c]).sum())
        .collect();
    (Vector3::new(v[0], v[1], v[2]).norm(), cmd.finished)
}

#[test]
fn inside_the_capture_zone_the_plane_slows_to_the_final_speed() {
    let rig = Rig::paper_default();
    let (mut with, lengths) = near_port(&rig, 0.0045);
    // Slower than the shipped 1 mm/s, so that the rated speed does not cap both runs.
    with.final_docking.as_mut().unwrap().max_speed_m_per_s = 0.0005;
    let f = with.final_docking.unwrap();
    assert!(0.0045 < f.capture_position_m);
    let mut without = with.clone();
    without.final_docking = None;
    let (slow, _) = first_step(&rig, &with, &lengths);
    let (fast, _) = first_step(&rig, &without, &lengths);
    // 4.5 mm to go: stage 2's pace asks for 4.5 mm × gain 0.3/s = 1.35 mm/s (the rated
    // speed less the margin allows about 1 mm/s), the final treatment for at most its
    // 0.5 mm/s.
    assert!(
        slow <= f.max_speed_m_per_s * 1.01,
        "inside the zone the plane moves at {slow} m/s"
    );
    assert!(
        fast > 1.2 * slow,
        "without the treatment {fast} m/s, with it {slow} m/s"
    );
    // Outside the zone the treatment does not act: the same speed as without it.
    let (far, lengths) = near_port(&rig, 0.008);
    let mut far_without = far.clone();
    far_without.final_docking = None;
    let (a, _) = first_step(&rig, &far, &lengths);
    let (b, _) = first_step(&rig, &far_without, &lengths);
    assert!((a - b).abs() <= 1e-9 * b, "outside the zone {a} vs {b} m/s");
}

#[test]
fn docked_waits_for_the_final_tolerance() {
    let rig = Rig::paper_default();
    // 0.5 mm off: inside [tolerance] (1 mm), outside the final tolerance (0.25 mm).
    let (with, lengths) = near_port(&rig, 0.0005);
    let mut without = with.clone();
    without.final_docking = None;
    assert_eq!(
        first_step(&rig, &without, &lengths).1,
        Some(Outcome::Docked)
    );
    assert_eq!(first_step(&rig, &with, &lengths).1, None);
    // 0.2 mm off: inside the final tolerance too.
    let (close, lengths) = near_port(&rig, 0.0002);
    assert_eq!(first_step(&rig, &close, &lengths).1, Some(Outcome::Docked));
}

fn edited(from: &str, to: &str) -> String {
    let docking = SHIPPED[0].1;
    assert!(docking.contains(from), "fixture: {from}");
    docking.replacen(from, to, 1)
}

fn refused(text: &str) -> String {
    match Scenario::from_toml_str(text, &Rig::paper_default()) {
        Err(e @ ScenarioError::Invalid { .. }) | Err(e @ ScenarioError::Parse(_)) => e.to_string(),
        Err(e) => panic!("refused for another reason: {e}"),
        Ok(_) => panic!("accepted:\n{text}"),
    }
}

#[test]
fn final_docking_keys_are_checked_and_named() {
    let cases = [
        (
            "capture_position_m = 0.005",
            "capture_position_m = -0.005",
            "final_docking.capture_position_m",
        ),
        (
            "capture_position_m = 0.005",
            "capture_position_m = 0.0005",
            "final_docking.capture_position_m",
        ),
        (
            "capture_angle_rad = 0.008726646259971648",
            "capture_angle_rad = 0.001",
            "final_docking.capture_angle_rad",
        ),
        (
            "position_m = 0.00025",
            "position_m = 0.0",
            "final_docking.position_m",
        ),
        (
            "position_m = 0.00025",
            "position_m = 0.002",
            "final_docking.position_m",
        ),
        (
            "angle_rad = 0.00043633231299858236",
            "angle_rad = 0.01",
            "final_docking.angle_rad",
        ),
        (
            "angle_rad = 0.00043633231299858236",
            "angle_rad = nan",
            "final_docking.angle_rad",
        ),
        (
            "max_speed_m_per_s = 0.001",
            "max_speed_m_per_s = 0.01",
            "final_docking.max_speed_m_per_s",
        ),
        (
            "max_angular_speed_rad_per_s = 0.001",
            "max_angular_speed_rad_per_s = -1.0",
            "final_docking.max_angular_speed_rad_per_s",
        ),
        (
            "max_speed_m_per_s = 0.001",
            "max_speed_m_per_s = 0.001\nspeed = 1.0",
            "speed",
        ),
    ];
    for (from, to, key) in cases {
        let e = refused(&edited(from, to));
        assert!(e.contains(key), "{to}: {e}");
    }
    // Required by every kind with a port; self-motion has none and needs none.
    let start = SHIPPED[0].1.find("[final_docking]").unwrap();
    let end = SHIPPED[0].1.find("[approach]").unwrap();
    let mut without = SHIPPED[0].1.to_string();
    without.replace_range(start..end, "");
    let e = refused(&without);
    assert!(e.contains("final_docking") && e.contains("required"), "{e}");
    let self_motion = SHIPPED.iter().find(|(n, _)| *n == "self-motion").unwrap().1;
    assert!(!self_motion.contains("[final_docking]"));
    Scenario::from_toml_str(self_motion, &Rig::paper_default()).unwrap();
}
