//! The dashboard drawn into a test terminal from payloads rebuilt from a real log (no IPC),
//! and the replay's payloads: every one valid, consistent with the row it came from.

mod common;

use common::{add_columns, docking_log};
use ratatui::backend::TestBackend;
use ratatui::Terminal;
use run_view::log::RunLog;
use run_view::monitor::{render, Dashboard, RunState};
use run_view::replay::{parse_reasons, Rebuild};
use run_view::RigLimits;
use shared_types::{Payload, Reasons, ScenarioStage, SupervisorMode, VerdictKind};

fn screen(d: &Dashboard) -> String {
    let mut t = Terminal::new(TestBackend::new(150, 48)).unwrap();
    t.draw(|f| render(f, d)).unwrap();
    let buf = t.backend().buffer().clone();
    let mut s = String::new();
    for y in 0..buf.area.height {
        for x in 0..buf.area.width {
            s.push_str(buf[(x, y)].symbol());
        }
        s.push('\n');
    }
    s
}

#[test]
fn every_replayed_row_is_a_valid_set_of_payloads() {
    let text = docking_log("docking", 1);
    let log = RunLog::parse(&format!("# outcome: docked\n{text}")).unwrap();
    let mut r = Rebuild::new(&log, 0.25);
    for row in 0..log.rows() {
        let s = r
            .row(row, 1_000 + row as u64)
            .unwrap_or_else(|e| panic!("row {row}: {e}"));
        s.state.validate().unwrap();
        s.rates.validate().unwrap();
        s.verdict.validate().unwrap();
        s.status.validate().unwrap();
        s.truth.validate().unwrap();
        assert_eq!(s.state.header.step, row as u64, "one row per 0.25 s step");
        assert_eq!(s.rates.header.step, row as u64 + 1);
        assert_eq!(s.state.lengths(), &log.lengths_m[row][..]);
        assert_eq!(s.rates.rates(), &log.rates_m_per_s[row][..]);
        assert_eq!(s.verdict.kind().unwrap(), VerdictKind::Approved);
        assert_eq!(s.truth.nodes(), &log.nodes_m[row][..]);
        assert_eq!(s.rates.task_error[0], log.pos_err_m[row]);
        assert_eq!(s.status.commands_checked, row as u64 + 1);
    }
    let last = r.row(log.rows() - 1, 0).unwrap();
    assert_eq!(
        last.rates.stage().unwrap(),
        ScenarioStage::Docked,
        "the metadata says docked"
    );
}

#[test]
fn recorded_verdicts_become_the_supervisors_mode_and_counts() {
    let text = add_columns(
        &docking_log("docking", 40),
        "verdict,reasons",
        |row| match row {
            2 => "held,sigma_task_low".into(),
            3 => "estop,".into(),
            4 => "scaled,rate_limit".into(),
            _ => "approved,".into(),
        },
    );
    let log = RunLog::parse(&text).unwrap();
    let mut r = Rebuild::new(&log, 0.25);
    let rows: Vec<_> = (0..5).map(|i| r.row(i, 7).unwrap()).collect();
    assert_eq!(rows[1].verdict.kind().unwrap(), VerdictKind::Held);
    assert_eq!(rows[1].verdict.reasons().unwrap(), Reasons::SIGMA_TASK_LOW);
    assert!(rows[1].verdict.rates().iter().all(|&v| v == 0.0));
    assert_eq!(rows[1].status.mode().unwrap(), SupervisorMode::Holding);
    assert_eq!(rows[2].verdict.kind().unwrap(), VerdictKind::EmergencyStop);
    assert_eq!(
        rows[2].status.mode().unwrap(),
        SupervisorMode::EmergencyStop
    );
    assert!(
        !rows[2].status.latched_faults().unwrap().is_empty(),
        "a stop must say why"
    );
    assert_eq!(rows[3].verdict.kind().unwrap(), VerdictKind::Scaled);
    assert!(rows[3].verdict.scale > 0.0 && rows[3].verdict.scale < 1.0);
    assert_eq!(rows[4].status.mode().unwrap(), SupervisorMode::Running);
    let s = rows[4].status;
    assert_eq!(
        (s.approved, s.scaled, s.held, s.emergency_stops),
        (2, 1, 1, 1)
    );
    assert_eq!(
        parse_reasons("stroke_min|bus_fault"),
        Some(Reasons::STROKE_MIN | Reasons::BUS_FAULT)
    );
    assert_eq!(
        parse_reasons("9"),
        Some(Reasons::SIGMA_TASK_LOW | Reasons::STROKE_MIN)
    );
    assert_eq!(parse_reasons("no_such_reason"), None);
}

#[test]
fn the_dashboard_shows_mode_step_errors_and_actuators_and_says_when_the_run_ends() {
    let log = RunLog::parse(&docking_log("docking", 1)).unwrap();
    let mut rebuild = Rebuild::new(&log, 0.25);
    let mut d = Dashboard::new("it-monitor", RigLimits::PAPER);
    let waiting = screen(&d);
    assert!(waiting.contains("waiting"), "{waiting}");
    assert!(waiting.contains("mode -"), "{waiting}");
    d.on_nodes(vec!["replay".into()], vec![]);
    // Into stage 2 (the contract's code 3), a few steps past its start.
    let last = log
        .stage
        .iter()
        .position(|&s| s == 3)
        .expect("the docking run reaches stage 2")
        + 10;
    for row in 0..=last {
        let s = rebuild.row(row, 1_000_000 * row as u64).unwrap();
        d.on_state(&s.state);
        d.on_rates(&s.rates);
        d.on_verdict(&s.verdict);
        d.on_status(&s.status);
    }
    let live = screen(&d);
    let step = format!("step {}", last + 1);
    for want in [
        "live: replay",
        "mode running",
        &step,
        "stage docking",
        "b4a2",
        "σ_min task",
        "missed deadlines: simulator 0",
        "frames sent 0",
    ] {
        assert!(live.contains(want), "{want:?} not on screen:\n{live}");
    }
    let pos_mm = log.pos_err_m[last] * 1e3;
    assert!(
        live.contains(&format!("position error {pos_mm:.3} mm")),
        "{live}"
    );
    let l = log.lengths_m[last][11];
    assert!(live.contains(&format!("b4a2 {l:.4} m")), "{live}");
    d.on_nodes(vec![], vec![]);
    assert_eq!(d.run, RunState::Ended);
    let ended = screen(&d);
    assert!(
        ended.contains(&format!("run ended at step {}", last + 1)),
        "{ended}"
    );
}
