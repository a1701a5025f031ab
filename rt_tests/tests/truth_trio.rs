//! Every shipped scenario launched on the rig emulator and judged by its truth: docked
//! (or its pattern completed) with the emulator's true planes inside half the tolerance,
//! no true actuator faster than rated over any step, and the model within the bound the
//! scenario states; and a run whose emulated structure is heavier than the controller's
//! rig file says is reported as not docked rather than docked. (The docking scenario
//! itself is `trio.rs`'s.)
//!
//! Each run is a trio of its own, at time scale 2: a loaded host rarely cuts a step short.
//! The test command runs at most three launched trios at once (`.config/nextest.toml`);
//! four at once did cut steps short.

use controller::rig::{Rig, PAPER_RIG_TOML};
use controller::scenario::Scenario;
use rt_tests::launched::{launch, Launched};

fn run(test: &str, scenario: &str, extra: &[&str]) -> Launched {
    let mut args = vec!["--time-scale", "2"];
    args.extend_from_slice(extra);
    launch(test, scenario, &args)
}

/// The checks of a launched scenario that should succeed.
fn judged(name: &str, word: &str) {
    let rig = Rig::paper_default();
    let scenario = Scenario::load(name, &rig).unwrap();
    let run = run(name, name, &[]);
    assert!(
        run.code == Some(0),
        "{name}: exit {:?}\n{}\n{}",
        run.code,
        run.stdout,
        run.stderr
    );
    assert!(
        run.stdout.contains(&format!("scenario {name}: {word}")),
        "{}",
        run.stdout
    );
    let truth = run.final_truth(&scenario);
    assert!(
        truth.position_m <= scenario.tolerance.position_m / 2.0
            && truth.angle_rad <= scenario.tolerance.angle_rad / 2.0,
        "{name}: the true planes end {truth:?} from their ports"
    );
    // The judge's own truth columns say the same (for self-motion: the held endplanes
    // against where they started).
    let last = |c: &str| *run.log.values(c).unwrap().last().unwrap();
    assert!(
        last("true_pos_err_m") <= scenario.tolerance.position_m / 2.0
            && last("true_angle_err_rad") <= scenario.tolerance.angle_rad / 2.0,
        "{name}: the log's truth ends {} m, {} rad off",
        last("true_pos_err_m"),
        last("true_angle_err_rad")
    );
    let (fastest, judged) = run.fastest_true_step(&rig);
    assert!(judged > 100, "{name}: only {judged} steps judged");
    assert!(
        fastest <= 1.01 * rig.rated_actuator_speed_m_per_s(),
        "{name}: a true actuator ran {fastest} m/s over a step"
    );
    if let Some(f) = scenario.final_docking {
        assert!(
            run.largest_gap() <= f.model_gap_m,
            "{name}: model and truth {} m apart, the scenario states {} m",
            run.largest_gap(),
            f.model_gap_m
        );
    }
}

#[test]
fn docking_past_an_obstacle_docks_in_the_truth() {
    judged("docking-obstacle", "docked");
}

#[test]
fn dual_docking_docks_both_endplanes_in_the_truth() {
    judged("dual-docking", "docked");
}

#[test]
fn pseudokinematic_docking_docks_in_the_truth() {
    judged("pseudokinematic", "docked");
}

#[test]
fn self_motion_holds_both_endplanes_in_the_truth() {
    judged("self-motion", "pattern-completed");
}

#[test]
fn a_model_error_is_reported_as_not_docked() {
    // The emulated structure (the truth) heavier at its hinges and motors than the rig file
    // the controller models: its estimate docks, the true plane does not.
    let heavy = test_support::rigs::written(&test_support::rigs::heavier_structure(PAPER_RIG_TOML));
    let run = run(
        "model-error",
        "docking",
        &["--emulator-rig", heavy.to_str().unwrap()],
    );
    assert_eq!(run.code, Some(1), "{}\n{}", run.stdout, run.stderr);
    assert!(
        run.stdout.contains("scenario docking: not docked"),
        "{}",
        run.stdout
    );
    let scenario = Scenario::load("docking", &Rig::paper_default()).unwrap();
    let truth = run.final_truth(&scenario);
    assert!(
        truth.position_m > scenario.tolerance.position_m,
        "the heavier structure still ended {truth:?} from the port"
    );
    // The log carries both: the estimate well inside [tolerance] over every docked row
    // (the last, at rest, may have none), the truth outside it (at the last estimate, and
    // at the end).
    let stages = run.log.values("stage").unwrap();
    let estimates = run.log.values("pos_err_m").unwrap();
    let docked: Vec<f64> = stages
        .iter()
        .zip(&estimates)
        .filter(|(&s, e)| s == f64::from(controller::record::STAGE_DOCKED) && !e.is_nan())
        .map(|(_, &e)| e)
        .collect();
    assert!(!docked.is_empty(), "no row of the docking step");
    let worst = docked.iter().fold(0.0f64, |m, &e| m.max(e));
    assert!(worst <= scenario.tolerance.position_m / 2.0, "{worst}");
    assert!(run.at_last_estimate("true_pos_err_m") > scenario.tolerance.position_m);
    let last = |c: &str| *run.log.values(c).unwrap().last().unwrap();
    assert!(last("true_pos_err_m") > scenario.tolerance.position_m);
}
