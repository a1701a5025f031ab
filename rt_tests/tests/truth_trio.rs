//! Every shipped scenario launched on the rig emulator and judged by its truth: docked
//! (or its pattern completed) with the emulator's true planes inside half the tolerance,
//! no true actuator faster than rated over any step, and the model within the bound the
//! scenario states; and a run whose emulated structure is heavier than the controller's
//! rig file says is reported as not docked rather than docked; and steps held while the
//! simulator is stopped leave the model with the truth. (The docking scenario itself is
//! `trio.rs`'s.)
//!
//! Each run is a trio of its own, at time scale 2: a loaded host rarely cuts a step short.
//! The test command runs at most three launched trios at once (`.config/nextest.toml`);
//! four at once did cut steps short.

use controller::rig::{Rig, PAPER_RIG_TOML};
use controller::scenario::Scenario;
use rt_tests::launched::{launch, launch_with, Launched};
use std::time::Duration;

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

/// Steps the proxy holds because the simulator missed their deadline leave the drives
/// standing; the first step after them starts from rest, and its MOVE makes up its ramps
/// (`controller::rig::SpeedRule`), so it ends on its targets as the model has it. The
/// docking run, with the simulator stopped for 2.5 periods three times while stage 1 moves
/// at full speed: the model is within 0.05 mm of the truth on the rows after each hold
/// (0.014-0.019 mm here; with MOVEs at the average speed alone 0.083-0.095 mm), and within
/// the scenario's bound over the run.
#[test]
fn steps_held_while_the_simulator_is_stopped_keep_the_model_with_the_truth() {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("docking", &rig).unwrap();
    let run = launch_with("held", "docking", &["--time-scale", "2"], |live| {
        let status = live.status_until(Duration::from_secs(30), |s| {
            s["run"]["pids"]["simulator"].as_i64().unwrap_or(0) != 0
        });
        let simulator = status["run"]["pids"]["simulator"].as_i64().unwrap() as libc::pid_t;
        let wall_period = status["run"]["wall_period_s"]
            .as_f64()
            .expect("the run's wall period");
        for at in [100, 200, 300] {
            live.status_until(Duration::from_secs(300), |s| {
                s["supervisor"]["step"].as_u64().unwrap_or(0) >= at
            });
            // SAFETY: kill(2) on the run's simulator, alive (its run is) and the launcher's
            // child, which the launcher has not reaped.
            assert_eq!(unsafe { libc::kill(simulator, libc::SIGSTOP) }, 0);
            // The fault's length, not a wait for an event.
            std::thread::sleep(Duration::from_secs_f64(2.5 * wall_period));
            assert_eq!(unsafe { libc::kill(simulator, libc::SIGCONT) }, 0);
        }
    });
    assert_eq!(run.code, Some(0), "{}\n{}", run.stdout, run.stderr);
    assert!(
        run.stdout.contains("scenario docking: docked"),
        "{}",
        run.stdout
    );
    // The holds: rows whose executed rates are all zero after rows that moved.
    let n = rig.actuator_count();
    let rates: Vec<Vec<f64>> = (1..=rig.bays)
        .flat_map(|k| (0..3).map(move |j| format!("rate_{k}_{j}_m_per_s")))
        .map(|c| run.log.values(&c).unwrap())
        .collect();
    let still = |i: usize| (0..n).all(|a| rates[a][i] == 0.0);
    let rows = rates[0].len();
    let first = (0..rows).find(|&i| !still(i)).expect("the run moved");
    let resumed: Vec<usize> = (first + 1..rows)
        .filter(|&i| !still(i) && still(i - 1))
        .collect();
    assert!(
        resumed.len() >= 3,
        "{} holds seen: {resumed:?}",
        resumed.len()
    );
    let gaps = run.log.values("model_gap_m").unwrap();
    let after: Vec<(usize, f64)> = resumed
        .iter()
        .map(|&i| {
            let worst = gaps[i..(i + 3).min(rows)]
                .iter()
                .copied()
                .filter(|g| !g.is_nan())
                .fold(0.0f64, f64::max);
            (i, worst)
        })
        .collect();
    eprintln!(
        "rows resuming after a hold, and the largest gap on them and the next two: {after:?}"
    );
    for (i, worst) in after {
        assert!(
            worst <= 0.05e-3,
            "the model {worst} m off the truth after the hold that ended at row {i}"
        );
    }
    let bound = scenario.final_docking.unwrap().model_gap_m;
    assert!(
        run.largest_gap() <= bound,
        "model and truth {} m apart",
        run.largest_gap()
    );
    let truth = run.final_truth(&scenario);
    assert!(
        truth.position_m <= scenario.tolerance.position_m / 2.0,
        "true docking plane {truth:?} from the port"
    );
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
