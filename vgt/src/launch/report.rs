//! What the launcher tells the operator: a progress line during the run (in place on a
//! terminal, a plain line every few seconds otherwise, on stderr) and the summary at its end
//! (on stdout, printed by one function, [`print_report`]).

use super::watch::{RowCounts, Watch};
use crate::simulate::{fixed, outcome_text, print_summary};
use controller::offline::Summary;
use shared_types::{SupervisorMode, SupervisorStatus};
use std::io::{IsTerminal, Write};
use std::path::Path;
use std::time::{Duration, Instant};

/// The progress line.
pub struct Progress {
    terminal: bool,
    every: Duration,
    last: Option<Instant>,
    shown: bool,
}

impl Progress {
    pub fn new() -> Self {
        let terminal = std::io::stderr().is_terminal();
        Self {
            terminal,
            every: if terminal {
                Duration::from_millis(200)
            } else {
                Duration::from_secs(5)
            },
            last: None,
            shown: false,
        }
    }

    /// Shows the run's state, at most every 0.2 s in place, or every 5 s as a line.
    pub fn update(&mut self, w: &Watch) {
        if self.last.is_some_and(|t| t.elapsed() < self.every) {
            return;
        }
        let Some(step) = w.last_step else { return };
        self.last = Some(Instant::now());
        let (stage, model_error) = w.stage_and_model_error();
        let (error, source) = match w.judge.truth {
            Some(t) if t.position_m.is_finite() => (t.position_m, "true"),
            _ => (model_error, "model"),
        };
        let line = format!(
            "step {step}, {:.1} s simulated, stage {}, docking error {} mm ({source}), worst stroke margin {} mm, supervisor {}",
            w.summary.simulated_s,
            stage.map_or("?", |s| s.as_str()),
            fixed(error * 1e3, 2),
            fixed(w.summary.tightest_stroke_margin_m * 1e3, 2),
            w.status
                .and_then(|s| s.mode().ok())
                .map_or("?", SupervisorMode::as_str)
        );
        let mut err = std::io::stderr().lock();
        let _ = if self.terminal {
            write!(err, "\r\x1b[K{line}")
        } else {
            writeln!(err, "progress: {line}")
        };
        let _ = err.flush();
        self.shown = true;
    }

    /// Ends an in-place line.
    pub fn finish(&mut self) {
        if self.terminal && self.shown {
            let _ = writeln!(std::io::stderr());
            self.shown = false;
        }
    }
}

/// How the run ended, as the summary says it.
#[derive(Clone, Debug, PartialEq)]
pub enum Ending {
    /// The scenario ended (docked or with a reason).
    Scenario,
    /// A process died and could not be restarted: its name and how it ended.
    Died(&'static str, String),
    /// A signal (Ctrl-C, SIGINT, SIGTERM) stopped the run.
    Interrupted,
    /// The scenario did not finish within the limit, s.
    Timeout(f64),
    /// The supervisor ended the run: a latch (its reasons) held it for
    /// `supervisor.latch_timeout_s` without a reset.
    Ended(String),
}

/// Everything the summary reports.
pub struct Report<'a> {
    pub scenario: &'a str,
    pub ending: Ending,
    pub summary: Summary,
    pub wall_s: f64,
    /// The supervisor's final status.
    pub supervisor: Option<SupervisorStatus>,
    /// The proxy's own stop summary, as it printed it.
    pub proxy: Option<String>,
    /// The emulator's own stop summary, as it printed it.
    pub emulator: Option<String>,
    /// The simulator's and the supervisor's stop lines, with their step times.
    pub step_times: [Option<String>; 2],
    pub counts: RowCounts,
    pub record: Option<&'a Path>,
    /// Restarts of the simulator, the supervisor and the actuator proxy (RunInfo's).
    pub restarts: [u32; 3],
}

/// The summary's outcome line: how the run ended.
pub fn ending_text(r: &Report<'_>) -> String {
    match &r.ending {
        Ending::Scenario => outcome_text(r.summary.outcome),
        Ending::Died(name, how) => {
            format!("stopped: {name} exited unexpectedly ({how}); the others were stopped")
        }
        Ending::Interrupted => {
            "interrupted (Ctrl-C, SIGINT or SIGTERM); the run was stopped".into()
        }
        Ending::Timeout(limit) => {
            format!("did not finish within {limit:.0} s; the run was stopped")
        }
        Ending::Ended(reasons) => format!(
            "stopped: latched [{reasons}] for supervisor.latch_timeout_s without a reset; the run was stopped"
        ),
    }
}

/// Prints the run's summary.
pub fn print_report(r: &Report<'_>) {
    print_summary(r.scenario, &ending_text(r), &r.summary, r.wall_s);
    match &r.supervisor {
        Some(s) => {
            println!("  supervisor: {}", crate::status::counters(s));
            println!("  latched faults at the end: {}", crate::status::latches(s));
        }
        None => println!("  supervisor: no status received"),
    }
    println!(
        "  {}",
        r.proxy
            .as_deref()
            .unwrap_or("actuator_proxy: no stop summary (it did not stop cleanly)")
    );
    if let Some(e) = &r.emulator {
        println!("  {e}");
    }
    for line in r.step_times.iter().flatten() {
        println!("  {line}");
    }
    let c = &r.counts;
    println!(
        "  steps seen by the launcher: {}: {} approved, {} scaled, {} held, {} emergency stop, {} without a verdict; simulator restarts {}, supervisor restarts {}, proxy restarts {}",
        c.rows,
        c.by_verdict[1],
        c.by_verdict[2],
        c.by_verdict[3],
        c.by_verdict[4],
        c.by_verdict[0],
        r.restarts[0],
        r.restarts[1],
        r.restarts[2]
    );
    if let Some(p) = r.record {
        println!("  run log: {} ({} rows)", p.display(), c.rows);
    }
}
