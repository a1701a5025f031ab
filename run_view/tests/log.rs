//! Reading run logs: a real one, one with metadata and extra columns, and broken ones whose
//! errors must name the row and the column.

mod common;

use common::{add_columns, docking_log, drop_column, set_cell};
use run_view::log::{LogError, RunLog, Verdict};

#[test]
fn a_recorded_docking_run_reads_back_column_by_column() {
    let text = docking_log("docking", 1);
    let log = RunLog::parse(&text).expect("a real log parses");
    assert_eq!(log.bays, 4);
    // 121 of the model and the controller, 4 of the truth (the plant).
    assert_eq!(log.columns.len(), 125);
    assert_eq!(log.rows(), text.lines().count() - 1);
    assert!(log.rows() > 100, "{} rows", log.rows());
    // The docking scenario starts every actuator at 0.51 m, at rest, at t = 0.
    assert_eq!(log.t_s[0], 0.0);
    assert!(log.lengths_m[0].iter().all(|&l| l == 0.51));
    assert_eq!(log.nodes_m[0].len(), 27);
    let (centre, axis) = log.port.expect("the docking scenario has a port");
    assert!((axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2] - 1.0).abs() < 1e-9);
    assert!(centre[2] > 2.0, "the port is above the truss: {centre:?}");
    // It docks: the last position error is within the scenario's millimetre.
    assert!(*log.pos_err_m.last().unwrap() < 1e-3);
    assert!(log.sigma_min_fixed.is_some() && log.manipulability.is_some());
    assert!(log.verdicts.is_none() && log.metadata.is_empty());
    // The truth's columns: the plant ends inside half the tolerance, the model within a
    // fraction of a millimetre of it all along.
    let truth = log.truth_errors.as_ref().expect("the truth's errors");
    let (p, a) = *truth.last().unwrap();
    assert!(p < 0.5e-3 && a < 0.05f64.to_radians(), "{p} m, {a} rad");
    let gap = log.model_gap_m.as_ref().expect("the model gap");
    assert!(gap.iter().all(|g| (0.0..1e-3).contains(g)), "{gap:?}");
}

#[test]
fn metadata_lines_extra_columns_and_any_column_order_are_read() {
    let text = docking_log("docking", 10);
    let rows = text.lines().count() - 1;
    let with_extra = add_columns(&text, "verdict,reasons,truth_gap_m", |row| match row {
        3 => "held,sigma_task_low|rate_limit,abc".into(),
        5 => "4,operator_estop,1e-4".into(),
        _ => "approved,,0".into(),
    });
    // Move `t_s` to the end: columns are found by name.
    let moved: String = with_extra
        .lines()
        .map(|l| {
            let (first, rest) = l.split_once(',').unwrap();
            format!("{rest},{first}")
        })
        .collect::<Vec<_>>()
        .join("\n");
    let text = format!("# scenario: docking\n# outcome: docked\n# a note without a key\n{moved}\n");
    let log = RunLog::parse(&text).expect("parses");
    assert_eq!(log.rows(), rows);
    assert_eq!(log.meta("scenario"), Some("docking"));
    assert_eq!(log.meta("outcome"), Some("docked"));
    assert_eq!(
        log.metadata[2],
        (String::new(), "a note without a key".into())
    );
    assert_eq!(log.t_s[0], 0.0);
    assert!(log.t_s[1] > 0.0);
    let v = log.verdicts.as_ref().expect("verdict column");
    assert_eq!(v[2], Some(Verdict::Held));
    assert_eq!(v[4], Some(Verdict::EmergencyStop));
    assert_eq!(v[0], Some(Verdict::Approved));
    assert_eq!(
        log.reasons.as_ref().unwrap()[2],
        "sigma_task_low|rate_limit"
    );
}

#[test]
fn a_missing_required_column_is_named() {
    let text = drop_column(&docking_log("docking", 50), "sigma_min");
    match RunLog::parse(&text) {
        Err(e @ LogError::MissingColumn { .. }) => {
            assert!(e.to_string().contains("`sigma_min`"), "{e}");
        }
        other => panic!("expected a missing column, got {other:?}"),
    }
    let text = drop_column(&docking_log("docking", 50), "node_3_2_y_m");
    let e = RunLog::parse(&text).unwrap_err();
    assert!(e.to_string().contains("node_3_2_y_m"), "{e}");
}

#[test]
fn a_missing_optional_column_is_no_error() {
    let text = drop_column(&docking_log("docking", 50), "manipulability");
    let log = RunLog::parse(&text).expect("manipulability is optional");
    assert!(log.manipulability.is_none());
}

#[test]
fn a_short_row_names_its_row_and_the_first_missing_column() {
    let text = docking_log("docking", 50);
    let mut lines: Vec<&str> = text.lines().collect();
    // Row 4 (line 5) cut after 10 cells: the 11th column is the first one missing.
    let cut: String = lines[4].split(',').take(10).collect::<Vec<_>>().join(",");
    lines[4] = &cut;
    let header: Vec<&str> = lines[0].split(',').collect();
    let e = RunLog::parse(&lines.join("\n")).unwrap_err();
    match &e {
        LogError::ShortRow {
            row, line, column, ..
        } => {
            assert_eq!((*row, *line), (4, 5));
            assert_eq!(column, header[10]);
        }
        other => panic!("expected a short row, got {other:?}"),
    }
    assert!(
        e.to_string().contains("row 4") && e.to_string().contains(header[10]),
        "{e}"
    );
}

#[test]
fn a_non_numeric_cell_names_its_row_and_column() {
    let text = set_cell(&docking_log("docking", 50), 3, "len_2_1_m", "12;5");
    let e = RunLog::parse(&text).unwrap_err();
    match &e {
        LogError::NotANumber {
            row, column, text, ..
        } => {
            assert_eq!(*row, 3);
            assert_eq!(column, "len_2_1_m");
            assert_eq!(text, "12;5");
        }
        other => panic!("expected a non-numeric cell, got {other:?}"),
    }
    assert_eq!(
        e.to_string(),
        "row 3 (line 4), column `len_2_1_m`: `12;5` is not a number"
    );
}

#[test]
fn a_non_finite_node_or_a_non_positive_length_is_refused() {
    let log = docking_log("docking", 50);
    let e = RunLog::parse(&set_cell(&log, 2, "node_1_0_z_m", "NaN")).unwrap_err();
    assert!(
        matches!(&e, LogError::OutOfRange { row: 2, column, .. } if column == "node_1_0_z_m"),
        "{e}"
    );
    let e = RunLog::parse(&set_cell(&log, 6, "len_4_2_m", "-0.5")).unwrap_err();
    assert!(
        matches!(&e, LogError::OutOfRange { row: 6, column, .. } if column == "len_4_2_m"),
        "{e}"
    );
    // NaN where the writer means "none" (no port, σ not computed) is fine.
    RunLog::parse(&set_cell(&log, 2, "sigma_min", "NaN")).expect("σ may be NaN");
}

#[test]
fn empty_and_header_only_logs_are_refused() {
    assert!(matches!(RunLog::parse(""), Err(LogError::NoHeader)));
    assert!(matches!(
        RunLog::parse("# only: metadata\n"),
        Err(LogError::NoHeader)
    ));
    let header = docking_log("docking", 100)
        .lines()
        .next()
        .unwrap()
        .to_string();
    assert!(matches!(RunLog::parse(&header), Err(LogError::NoRows)));
}
