//! The product end to end: `vgt launch` starts the rig emulator and the process trio, docks,
//! and the recorded log is judged independently: docked within half the tolerance by the
//! emulator's true nodes, every length inside the stroke range, every rate at or under the
//! rated speed and every true actuator over every step too, momentum conserved by the
//! true node trajectories, and the simulator's model within 0.1 mm of the emulator's
//! truth at every step. Then a Python program with iceoryx2's own bindings decodes a
//! running trio's samples.

use controller::audit::audit;
use controller::rig::Rig;
use controller::scenario::Scenario;
use rt_tests::launched::launch;
use rt_tests::process::ChildGuard;
use rt_tests::python;
use rt_tests::trio::{launch_vgt, status_until_running};
use rt_tests::workspace::binary;
use std::process::Command;
use std::time::Duration;

#[test]
fn launch_docks_and_its_log_passes_the_checks() {
    // Time scale 2 (not the launcher's 3.5): the drives' watchdog and the one-step-ahead
    // plan get twice the wall time per step, so a loaded host rarely cuts a step short.
    let run = launch("dock", "docking", &["--time-scale", "2"]);
    let stdout = &run.stdout;
    // The summary in the test's output (--nocapture): its figures are the run's record.
    eprintln!("{stdout}");
    assert!(
        run.code == Some(0),
        "vgt launch failed: exit {:?}\n{stdout}\n{}",
        run.code,
        run.stderr
    );
    assert!(stdout.contains("scenario docking: docked"), "{stdout}");

    let rig = Rig::paper_default();
    let scenario = Scenario::load("docking", &rig).unwrap();
    let log = &run.log;
    assert!(log.rows.len() > 100, "only {} rows", log.rows.len());
    let (lo, hi) = (
        rig.actuator.soft_min_length_m,
        rig.actuator.soft_max_length_m,
    );
    let rated = rig.rated_actuator_speed_m_per_s();
    for k in 1..=rig.bays {
        for j in 0..3 {
            for l in log.values(&format!("len_{k}_{j}_m")).unwrap() {
                assert!(
                    (lo - 2e-5..=hi + 2e-5).contains(&l),
                    "length {l} outside the stroke range"
                );
            }
            for r in log.values(&format!("rate_{k}_{j}_m_per_s")).unwrap() {
                assert!(r.abs() <= rated * (1.0 + 1e-9), "rate {r} over rated");
            }
        }
    }
    // The simulator's and the supervisor's own step times, one a command, in the summary.
    for who in ["simulator", "supervisor"] {
        let line = stdout
            .lines()
            .find(|l| {
                l.trim()
                    .starts_with(&format!("{who}: stopped; step times: compute p50"))
            })
            .unwrap_or_else(|| panic!("no step times of the {who}: {stdout}"));
        // Each answer's publish notified its listeners, and that is counted apart.
        assert!(line.contains("; of which notify p50 "), "{line}");
        let steps: usize = line
            .rsplit(';')
            .next()
            .and_then(|t| t.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("{line}"));
        assert!(
            steps + 5 >= log.rows.len() && steps <= log.rows.len() + 5,
            "{who}: {steps} steps timed, {} rows",
            log.rows.len()
        );
    }
    // Stage 1 is planned apart while the structure holds still: step 1's command (planned
    // from step 0's state) came in time, a hold in stage idle that the supervisor approved,
    // instead of a plan later than the period.
    let row1 = |c: &str| log.values(c).unwrap()[1];
    assert_eq!(row1("stage"), f64::from(controller::record::STAGE_IDLE));
    assert_eq!(row1("verdict"), 1.0, "step 1 had no approved command");
    assert!((1..=rig.bays).all(|k| (0..3).all(|j| row1(&format!("rate_{k}_{j}_m_per_s")) == 0.0)));
    assert!(log
        .values("stage")
        .unwrap()
        .contains(&f64::from(controller::record::STAGE_APPROACH)));
    // Docked, by the emulator's true nodes, with margin: inside half the tolerance.
    let truth = run.final_truth(&scenario);
    assert!(
        truth.position_m <= 0.5e-3 && truth.angle_rad <= 0.05f64.to_radians(),
        "true docking plane {truth:?} from the port"
    );
    // Rated speed in the truth: no actuator's true travel over a control step (from the
    // node columns) exceeds the rated speed times the period, 1 % allowed for the encoder.
    let (fastest, judged) = run.fastest_true_step(&rig);
    assert!(judged > 100, "only {judged} steps judged");
    assert!(
        fastest <= 1.01 * rated,
        "true actuator {fastest} m/s over a step"
    );
    let reported = run.summary_number("fastest actuator");
    assert!(
        (reported * 1e-3 - fastest).abs() < 2e-6,
        "the summary's fastest actuator {reported} mm/s is not the truth's {fastest} m/s"
    );
    // Momentum, from the true node trajectories alone.
    let nodes = log.nodes().unwrap();
    let times = log.values("truth_t_s").unwrap();
    let moving: Vec<usize> = (1..nodes.len())
        .filter(|&i| nodes[i] != nodes[i - 1])
        .collect();
    assert!(moving.len() > 50, "the structure barely moved");
    // The rows sample the truth once per control step while the drives ramp inside it, so
    // the midpoint rule is only good to ~1e-5 here (offline, with constant rates per step,
    // the same audit reaches 1e-8); a structure that ignored its reaction would be at ~1.
    let a = audit(&rig.model().mass, &times, &nodes);
    assert!(
        a.p_residual < 1e-4 && a.l_residual < 1e-4,
        "momentum audit {a:?}"
    );
    // The simulator's model and the emulator's truth agree at every step's start to what
    // the scenario states for runs without a truth (0.1 mm): printed, and in the log.
    let gap_mm = run.summary_number("model vs truth: docking plane");
    let bound = scenario.final_docking.unwrap().model_gap_m;
    assert!(gap_mm * 1e-3 <= bound, "model and truth {gap_mm} mm apart");
    assert!(
        (run.largest_gap() - gap_mm * 1e-3).abs() < 1e-7,
        "log {} m, summary {gap_mm} mm",
        run.largest_gap()
    );
    // At the end, the drives at rest, estimate and truth are within a few micrometres (at
    // the last row with an estimate: the rows of the orderly stop after it have none).
    let (estimate, truth) = (
        run.at_last_estimate("pos_err_m"),
        run.at_last_estimate("true_pos_err_m"),
    );
    assert!(
        (estimate - truth).abs() < 0.02e-3,
        "estimate {estimate} m, truth {truth} m"
    );
}

#[test]
fn python_decodes_a_running_trio() {
    python::check_bindings().expect("iceoryx2 Python bindings installed");
    let _turn = rt_tests::operate::one_at_a_time();
    let (child, prefix, domain) = launch_vgt("python", &["--timeout-s", "60"]);
    let period_ns: u64 = child
        .expect_line(Duration::from_secs(30), |l| l.starts_with("launched"))
        .ok()
        .and_then(|l| l.split("period ").nth(1)?.split(' ').next()?.parse().ok())
        .expect("the launcher reports its period");
    let out = python::command("subscribe.py")
        .args([
            "--prefix",
            &prefix,
            "--domain",
            &domain,
            "--period-ns",
            &period_ns.to_string(),
            "--count",
            "20",
            "--timeout-s",
            "30",
        ])
        .output()
        .expect("python runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "subscribe.py failed\n{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rig = Rig::paper_default();
    let (mut states, mut verdicts) = (0, 0);
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        if v["type"] != "sample" {
            assert_ne!(v["type"], "invalid", "{line}");
            continue;
        }
        let p = &v["payload"];
        match v["service"].as_str().unwrap() {
            "actuator_state" => {
                states += 1;
                assert_eq!(
                    p["axis_count"].as_u64().unwrap() as usize,
                    rig.actuator_count()
                );
                for l in p["lengths_m"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .take(rig.actuator_count())
                {
                    let l = l.as_f64().unwrap();
                    assert!((0.39..0.63).contains(&l), "decoded length {l}");
                }
            }
            "verdict" => {
                verdicts += 1;
                let kind = p["kind"].as_u64().unwrap();
                assert!((1..=4).contains(&kind), "verdict kind {kind}");
            }
            other => panic!("unexpected service {other}"),
        }
    }
    assert!(
        states >= 20 && verdicts >= 20,
        "{states} states, {verdicts} verdicts"
    );
    drop(child);
}

/// Processes of this run (by their command line's `--prefix P`), for killing them hard.
fn pids_of_run(prefix: &str) -> Vec<(i32, String)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmdline
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        if args
            .windows(2)
            .any(|w| w[0] == "--prefix" && w[1] == prefix)
        {
            let name = args[0].rsplit('/').next().unwrap_or("").to_string();
            out.push((pid, name));
        }
    }
    out
}

#[test]
fn status_shows_the_live_trio_and_a_crash_leaves_nothing_that_blocks_the_next_start() {
    let _turn = rt_tests::operate::one_at_a_time();
    let (child, prefix, domain) = launch_vgt("status", &["--timeout-s", "60"]);
    child
        .expect_line(Duration::from_secs(30), |l| l.starts_with("launched"))
        .unwrap();
    // The trio is up once its supervisor runs; ask until it says so (or give up).
    let (status, _) = status_until_running(&prefix, &domain);
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(
        status.status.success(),
        "{text}\n{}\nlauncher: {}",
        String::from_utf8_lossy(&status.stderr),
        child.stderr()
    );
    for process in ["simulator", "supervisor", "actuator_proxy", "launcher"] {
        assert!(
            text.contains(&format!("process {process} (pid")),
            "{process} missing:\n{text}"
        );
    }
    assert!(text.contains("supervisor: mode running"), "{text}");
    assert!(text.contains("actuators: step"), "{text}");

    // Crash the whole run: kill -9 the launcher and every process of the run.
    let victims = pids_of_run(&prefix);
    assert!(victims.len() >= 5, "{victims:?}");
    for (pid, _) in &victims {
        unsafe { libc_kill(*pid) };
    }
    drop(child);
    std::thread::sleep(Duration::from_millis(500));
    // Nothing of the run is alive, but its shared memory is still there (kill -9 gave no
    // process a chance to clean up). The next start with the same names must run anyway: it
    // removes the dead nodes' resources (iceoryx2 may already do so when a node is created).
    assert!(
        pids_of_run(&prefix).is_empty(),
        "{:?}",
        pids_of_run(&prefix)
    );
    let mut again = Command::new(binary("vgt"));
    again.args([
        "launch",
        "--prefix",
        &prefix,
        "--domain",
        &domain,
        "--timeout-s",
        "60",
    ]);
    let next = ChildGuard::spawn("vgt launch again", &mut again).unwrap();
    next.expect_line(Duration::from_secs(30), |l| l.starts_with("launched"))
        .unwrap();
    let (_, running) = status_until_running(&prefix, &domain);
    assert!(running, "the second run did not come up: {}", next.stderr());
}

unsafe fn libc_kill(pid: i32) {
    unsafe {
        libc::kill(pid, libc::SIGKILL);
    }
}
