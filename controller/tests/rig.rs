//! The rig file: the embedded default, and a clear error naming the key for every bad input.

use controller::rig::{Rig, RigError, PAPER_RIG_TOML};

fn edited(from: &str, to: &str) -> String {
    assert!(PAPER_RIG_TOML.contains(from), "fixture: {from}");
    PAPER_RIG_TOML.replacen(from, to, 1)
}

fn refused(text: &str) -> String {
    match Rig::from_toml_str(text) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted:\n{text}"),
    }
}

#[test]
fn the_embedded_paper_rig_is_valid_and_weighs_23_13_kg() {
    let rig = Rig::paper_default();
    assert_eq!(rig.bays, 4);
    assert!((rig.model().mass.total_kg() - 23.13).abs() < 1e-12);
    assert_eq!(
        Rig::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/rig.toml"
        )))
        .unwrap(),
        rig
    );
}

#[test]
fn unknown_and_missing_keys_are_named() {
    let e = refused(&edited(
        "stroke_m = 0.220",
        "stroke_m = 0.220\nstroke_mm = 220",
    ));
    assert!(e.contains("stroke_mm"), "{e}");
    let e = refused(&edited("hinge_kg = 0.050", ""));
    assert!(e.contains("hinge_kg"), "{e}");
    assert!(matches!(
        Rig::from_toml_str("bays = ["),
        Err(RigError::Parse(_))
    ));
}

#[test]
fn bad_values_are_named_with_the_reason() {
    let cases = [
        ("bays = 4", "bays = 0", "bays"),
        ("bays = 4", "bays = 17", "bays"),
        (
            "diagonal_length_m = 0.400",
            "diagonal_length_m = -0.4",
            "geometry.diagonal_length_m",
        ),
        (
            "passive_batten_length_m = 0.400",
            "passive_batten_length_m = 0.0",
            "geometry.passive_batten_length_m",
        ),
        ("batten_kg = 0.530", "batten_kg = nan", "mass.batten_kg"),
        ("hinge_kg = 0.050", "hinge_kg = -0.05", "mass.hinge_kg"),
        ("period_s = 0.25", "period_s = inf", "control.period_s"),
        (
            "encoder_pulses_per_rev = 100",
            "encoder_pulses_per_rev = 0",
            "motor.encoder_pulses_per_rev",
        ),
        // Stroke range outside the member's limits.
        (
            "soft_max_length_m = 0.620",
            "soft_max_length_m = 0.630",
            "actuator.soft_max_length_m",
        ),
        (
            "soft_min_length_m = 0.400",
            "soft_min_length_m = 0.390",
            "actuator.soft_min_length_m",
        ),
        ("stroke_m = 0.220", "stroke_m = 0.260", "actuator.stroke_m"),
        (
            "servo_lag_s = 0.02",
            "servo_lag_s = 0.0",
            "drive.servo_lag_s",
        ),
        // A margin that leaves a step's travel no time for its ramps and the servo's lag,
        // and one that leaves no speed at all.
        (
            "speed_margin = 0.35",
            "speed_margin = 0.2",
            "drive.speed_margin",
        ),
        (
            "speed_margin = 0.35",
            "speed_margin = 1.0",
            "drive.speed_margin",
        ),
        // Slower ramps need a larger margin than the file states.
        (
            "acceleration_m_per_s2 = 0.02",
            "acceleration_m_per_s2 = 0.01",
            "drive.speed_margin",
        ),
        // Diagonals that cannot even span half a batten.
        (
            "diagonal_length_m = 0.400",
            "diagonal_length_m = 0.19",
            "geometry.diagonal_length_m",
        ),
    ];
    for (from, to, key) in cases {
        let e = refused(&edited(from, to));
        assert!(e.contains(&format!("`{key}`")), "{to}: {e}");
    }
}

#[test]
fn a_geometry_whose_diagonals_cannot_close_inside_the_stroke_is_refused() {
    // 0.3 m diagonals close the mid-stroke bay but not the long end of the stroke.
    let e = refused(&edited(
        "diagonal_length_m = 0.400",
        "diagonal_length_m = 0.300",
    ));
    assert!(e.contains("cannot close"), "{e}");
}

#[test]
fn a_bay_singularity_inside_the_stroke_is_refused() {
    // With s_p = L_d = 0.4 m the straight bay is singular at l = 0.2 m (the active nodes
    // stand right above the edge midpoints, where the node circle's tangent is normal to d).
    let text = PAPER_RIG_TOML
        .replacen("min_length_m = 0.400", "min_length_m = 0.200", 1)
        .replacen("soft_min_length_m = 0.400", "soft_min_length_m = 0.200", 1)
        .replacen("soft_max_length_m = 0.620", "soft_max_length_m = 0.380", 1);
    let e = refused(&text);
    assert!(e.contains("singular"), "{e}");
    assert!(e.contains("soft_min_length_m"), "{e}");
}

/// The `[supervisor]` section: the thresholds the supervisor process checks.
#[test]
fn rig_supervisor_section_is_read_and_every_bad_key_is_named() {
    let rig = Rig::paper_default();
    let s = rig.supervisor;
    assert_eq!((s.sigma_task_slow, s.sigma_task_stop), (0.02, 0.004));
    assert_eq!((s.sigma_jd_slow, s.sigma_jd_stop), (0.02, 0.004));
    assert_eq!(
        (s.manipulability_slow, s.manipulability_stop),
        (0.02, 0.002)
    );
    assert_eq!(s.stroke_margin_m, 0.0002);
    assert_eq!(s.rate_tolerance_m_per_s, 1e-9);
    assert_eq!(s.comm_timeout_steps, 3);
    assert_eq!(s.latch_timeout_s, 60.0);
    let l = controller::supervision::Limits::from_rig(&rig);
    assert_eq!(
        (
            l.soft_min_m,
            l.soft_max_m,
            l.mechanical_min_m,
            l.mechanical_max_m
        ),
        (0.4, 0.62, 0.4, 0.651)
    );
    assert_eq!((l.axis_count, l.period_s), (12, rig.control.period_s));

    // Missing and unknown keys.
    let e = refused(&edited("comm_timeout_steps = 3", ""));
    assert!(e.contains("comm_timeout_steps"), "{e}");
    let e = refused(&edited(
        "stroke_margin_m = 0.0002",
        "stroke_margin_m = 0.0002\nstroke_margin_mm = 0.2",
    ));
    assert!(e.contains("stroke_margin_mm"), "{e}");
    let i = PAPER_RIG_TOML.find("[supervisor]").unwrap();
    let e = refused(&PAPER_RIG_TOML[..i]);
    assert!(e.contains("supervisor"), "{e}");

    let cases = [
        (
            "sigma_task_stop = 0.004",
            "sigma_task_stop = 0.02",
            "supervisor.sigma_task_stop",
        ),
        (
            "sigma_jd_stop = 0.004",
            "sigma_jd_stop = 0.03",
            "supervisor.sigma_jd_stop",
        ),
        (
            "manipulability_stop = 0.002",
            "manipulability_stop = -0.002",
            "supervisor.manipulability_stop",
        ),
        (
            "sigma_task_slow = 0.02",
            "sigma_task_slow = nan",
            "supervisor.sigma_task_slow",
        ),
        (
            "manipulability_slow = 0.02",
            "manipulability_slow = 0.0",
            "supervisor.manipulability_slow",
        ),
        (
            "stroke_margin_m = 0.0002",
            "stroke_margin_m = -0.0001",
            "supervisor.stroke_margin_m",
        ),
        (
            "stroke_margin_m = 0.0002",
            "stroke_margin_m = 0.2",
            "supervisor.stroke_margin_m",
        ),
        (
            "rate_tolerance_m_per_s = 1.0e-9",
            "rate_tolerance_m_per_s = 0.002",
            "supervisor.rate_tolerance_m_per_s",
        ),
        (
            "rate_tolerance_m_per_s = 1.0e-9",
            "rate_tolerance_m_per_s = inf",
            "supervisor.rate_tolerance_m_per_s",
        ),
        (
            "comm_timeout_steps = 3",
            "comm_timeout_steps = 0",
            "supervisor.comm_timeout_steps",
        ),
        (
            "latch_timeout_s = 60.0",
            "latch_timeout_s = 0.5",
            "supervisor.latch_timeout_s",
        ),
        (
            "latch_timeout_s = 60.0",
            "latch_timeout_s = nan",
            "supervisor.latch_timeout_s",
        ),
    ];
    for (from, to, key) in cases {
        let e = refused(&edited(from, to));
        assert!(e.contains(&format!("`{key}`")), "{to}: {e}");
    }
}

#[test]
fn the_speed_margin_leaves_a_step_time_for_its_ramps_and_the_servo() {
    let rig = Rig::paper_default();
    // 1.1 mm/s / 0.02 m/s² = 55 ms of ramps plus 1.6 × 20 ms of servo lag, of 250 ms.
    assert!((rig.minimum_speed_margin() - 0.348).abs() < 1e-9);
    assert!(rig.drive.speed_margin >= rig.minimum_speed_margin());
    let limit = rig.commanded_speed_limit_m_per_s();
    assert!((limit - 0.65 * rig.rated_actuator_speed_m_per_s()).abs() < 1e-15);
    // The travel of one step at the limit, ramped from rest to rest at the rated speed,
    // leaves the servo its settling time inside the period.
    let v = rig.rated_actuator_speed_m_per_s();
    let busy = limit * rig.control.period_s / v + v / rig.drive.acceleration_m_per_s2;
    assert!(busy + 1.6 * rig.drive.servo_lag_s <= rig.control.period_s + 1e-12);
}
