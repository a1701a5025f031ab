//! A scenario launched with `vgt launch` against the rig emulator, its log recorded, and
//! the checks every launched run is judged by from the log alone: where the emulator's
//! true docking plane ended, and how fast the true actuators (from the node columns) moved
//! over each control step.

use crate::operate;
use controller::judge::{actuator_lengths, Errors, PlanePose};
use controller::record::Log;
use controller::rig::Rig;
use controller::scenario::Scenario;
use std::time::Duration;

/// How long a launched shipped scenario may take, wall time, on a loaded host: the
/// launcher's own limit (the scenario's time limit over the time scale, plus a minute)
/// ends it well before.
const LAUNCH_LIMIT: Duration = Duration::from_secs(1800);

/// A finished `vgt launch`: its exit, what it printed, its log.
pub struct Launched {
    /// The launcher's exit code (`None`: killed by a signal).
    pub code: Option<i32>,
    /// Everything it printed on standard output.
    pub stdout: String,
    /// Its standard error (the processes' logs).
    pub stderr: String,
    /// The recorded run log.
    pub log: Log,
}

/// Launches `scenario` (with `extra` arguments) in a run of its own (one at a time in the
/// test binary under `cargo test`), waits for the launcher to end and reads its log.
pub fn launch(test: &str, scenario: &str, extra: &[&str]) -> Launched {
    launch_with(test, scenario, extra, |_| {})
}

/// [`launch`], with `during` run against the live run (its processes up) before the
/// launcher is waited for: e.g. a fault to inject.
pub fn launch_with(
    test: &str,
    scenario: &str,
    extra: &[&str],
    during: impl FnOnce(&operate::Launched),
) -> Launched {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let record = dir.path().join(format!("{test}.csv"));
    let mut args = vec![
        "--scenario",
        scenario,
        "--record",
        record.to_str().expect("temp path"),
    ];
    args.extend_from_slice(extra);
    // One launched run at a time in a test binary (operate::one_at_a_time): the truth's
    // checks are tight, and a run starved by its neighbours is not the one under test.
    let _turn = operate::one_at_a_time();
    let mut run = operate::Launched::start(test, &args, &[]);
    during(&run);
    let (code, stdout) = run.finish(LAUNCH_LIMIT);
    let stderr = run.launcher.stderr();
    let text = std::fs::read_to_string(&record)
        .unwrap_or_else(|e| panic!("{scenario}: no log ({e})\n{stdout}\n{stderr}"));
    Launched {
        code,
        stdout,
        stderr,
        log: Log::parse(&text).expect("the log parses"),
    }
}

impl Launched {
    /// The number a summary line starting with `prefix` (after trimming) gives first.
    pub fn summary_number(&self, prefix: &str) -> f64 {
        self.stdout
            .lines()
            .find(|l| l.trim_start().starts_with(prefix))
            .and_then(|l| {
                l[l.find(prefix).unwrap() + prefix.len()..]
                    .split_whitespace()
                    .find_map(|w| w.parse().ok())
            })
            .unwrap_or_else(|| panic!("no `{prefix}` line in\n{}", self.stdout))
    }

    /// The truth's errors at the last row against the scenario's ports (the docking plane
    /// and, for dual docking, the free endplane), from the node columns.
    pub fn final_truth(&self, scenario: &Scenario) -> Errors {
        let nodes = self.log.nodes().unwrap();
        let last = nodes.last().expect("rows");
        let bays = self.log.bays();
        let mut worst = Errors {
            position_m: 0.0,
            angle_rad: 0.0,
        };
        let ports = [
            (bays, scenario.docking_port),
            (0, scenario.free_endplane_port),
        ];
        for (plane, port) in ports {
            if let Some(p) = port {
                let e = PlanePose::from_nodes(last, plane).errors(&p.port());
                worst.position_m = worst.position_m.max(e.position_m);
                worst.angle_rad = worst.angle_rad.max(e.angle_rad);
            }
        }
        worst
    }

    /// The largest true travel of an actuator over one control step, m/s, per the time
    /// between its two truths (a period at least): the actuator lengths from the node
    /// columns of consecutive steps whose truth was sampled anew (`truth_t_s` rising), and
    /// the steps judged.
    pub fn fastest_true_step(&self, rig: &Rig) -> (f64, usize) {
        let period = rig.control.period_s;
        let t = self.log.values("t_s").unwrap();
        let truth_t = self.log.values("truth_t_s").unwrap();
        let nodes = self.log.nodes().unwrap();
        let lengths: Vec<Vec<f64>> = nodes
            .iter()
            .map(|n| actuator_lengths(n, rig.bays))
            .collect();
        let (mut fastest, mut judged) = (0.0f64, 0);
        for i in 1..t.len() {
            let consecutive = (t[i] - t[i - 1] - period).abs() < 1e-9;
            if !consecutive || truth_t[i] <= truth_t[i - 1] {
                continue;
            }
            let travel = lengths[i]
                .iter()
                .zip(&lengths[i - 1])
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            // Over the time between the two truths, a period at least (as the run's judge).
            fastest = fastest.max(travel / (truth_t[i] - truth_t[i - 1]).max(period));
            judged += 1;
        }
        (fastest, judged)
    }

    /// `column`'s value at the last row with an estimate (`pos_err_m` finite): the rows of
    /// the orderly stop after the scenario ended have none. Panics when that row is not
    /// within the log's last few rows.
    pub fn at_last_estimate(&self, column: &str) -> f64 {
        let estimates = self.log.values("pos_err_m").unwrap();
        let last = estimates
            .iter()
            .rposition(|e| e.is_finite())
            .expect("rows with an estimate");
        assert!(
            last + 10 > estimates.len(),
            "the estimate ended {} rows before the log",
            estimates.len() - last
        );
        self.log.values(column).unwrap()[last]
    }

    /// The largest `model_gap_m` of the log, m.
    pub fn largest_gap(&self) -> f64 {
        self.log
            .values("model_gap_m")
            .unwrap()
            .into_iter()
            .filter(|g| g.is_finite())
            .fold(0.0, f64::max)
    }
}
