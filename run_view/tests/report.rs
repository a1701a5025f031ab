//! The report of a real docking run: every file is there, every SVG is well-formed XML with
//! the drawing in it, the page links only files that exist; a broken log leaves nothing.

mod common;

use common::{add_columns, context, docking_log, set_cell, TempDir};
use run_view::report;
use std::collections::BTreeSet;
use std::path::Path;

fn svg_elements(path: &Path) -> (usize, usize, String) {
    let text = std::fs::read_to_string(path).expect("figure exists");
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{} is not well-formed XML: {e}", path.display()));
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg", "{}", path.display());
    let drawn = root
        .descendants()
        .filter(|n| {
            matches!(
                n.tag_name().name(),
                "polyline" | "line" | "path" | "polygon" | "circle"
            )
        })
        .count();
    let texts: String = root
        .descendants()
        .filter(|n| n.tag_name().name() == "text")
        .filter_map(|n| n.text())
        .collect::<Vec<_>>()
        .join(" | ");
    let all = root.descendants().count();
    (all, drawn, texts)
}

/// Every `src="..."` and `href="..."` of the page that is not an anchor.
fn references(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    for key in ["src=\"", "href=\""] {
        let mut rest = html;
        while let Some(i) = rest.find(key) {
            rest = &rest[i + key.len()..];
            let end = rest.find('"').expect("closed attribute");
            let v = &rest[..end];
            if !v.starts_with('#') {
                out.push(v.to_string());
            }
        }
    }
    out
}

#[test]
fn the_report_of_a_docking_run_has_every_figure_and_a_page_linking_only_them() {
    let dir = TempDir::new("report");
    let log_path = dir.0.join("dock.csv");
    std::fs::write(&log_path, docking_log("docking", 1)).unwrap();
    let out = dir.0.join("dock-report");
    let r = report::run(&log_path, &out, &context("docking")).expect("report written");
    let files: BTreeSet<String> = r.figures.iter().map(|f| f.file.clone()).collect();
    for want in [
        "shape_1_start.svg",
        "shape_2_moving.svg",
        "shape_3_moving.svg",
        "shape_4_end.svg",
        "errors.svg",
        "lengths.svg",
        "rates.svg",
        "sigma.svg",
        "attitude.svg",
        "momentum.svg",
        "verdicts.svg",
    ] {
        assert!(files.contains(want), "{want} missing from {files:?}");
    }
    let on_disk: BTreeSet<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let mut expected = files.clone();
    expected.insert("index.html".into());
    assert_eq!(on_disk, expected, "exactly the figures and the page");
    // No staging directory left beside the report.
    let leftovers: Vec<_> = std::fs::read_dir(&dir.0)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    for f in &files {
        let (all, drawn, texts) = svg_elements(&out.join(f));
        assert!(all > 50 && drawn > 10, "{f}: {all} elements, {drawn} drawn");
        assert!(!texts.contains("NaN"), "{f} prints NaN: {texts}");
        if f.starts_with("shape_") {
            // 4 bays: 12 actuators, 15 passive battens, 48 diagonals in each of 4 views.
            assert!(drawn >= 4 * (12 + 15 + 48), "{f}: {drawn}");
            for label in [
                "front (x-z)",
                "side (y-z)",
                "top (x-y)",
                "isometric",
                "1 m",
                "port",
                "free endplane",
                "docking plane",
            ] {
                assert!(texts.contains(label), "{f} lacks {label:?}: {texts}");
            }
        }
    }
    let (_, _, verdict_text) = svg_elements(&out.join("verdicts.svg"));
    assert!(verdict_text.contains("not recorded"), "{verdict_text}");
    let (_, _, momentum_text) = svg_elements(&out.join("momentum.svg"));
    assert!(!momentum_text.contains("not audited"), "{momentum_text}");

    let html = std::fs::read_to_string(r.index()).unwrap();
    let refs = references(&html);
    assert_eq!(
        refs.iter().cloned().collect::<BTreeSet<_>>(),
        files,
        "the page shows every figure and references nothing else"
    );
    for link in &refs {
        assert!(
            !link.contains(':') && !link.starts_with('/'),
            "not a relative file: {link}"
        );
        assert!(out.join(link).is_file(), "{link} does not exist");
    }
    for row in [
        "final position error",
        "tightest stroke margin",
        "largest momentum residual",
        "not recorded in this log",
    ] {
        assert!(html.contains(row), "summary lacks {row:?}");
    }
    assert!(r.summary.final_position_error_m < 1e-3);
    // The offline log's truth (the plant) is read and summarised beside the estimate.
    for row in [
        "final error in the truth",
        "largest model-vs-truth gap (docking plane)",
    ] {
        assert!(html.contains(row), "summary lacks {row:?}");
    }
    let (p, a) = r.summary.final_truth.expect("the plant's truth");
    assert!(
        p < 0.5e-3 && a < 0.05f64.to_radians(),
        "true final error {p} m, {a} rad"
    );
    assert!(
        r.summary.largest_model_gap_m.is_some_and(|g| g < 1e-3),
        "{:?}",
        r.summary.largest_model_gap_m
    );
    assert!(
        r.summary.momentum_residual.is_some_and(|m| m < 1e-3),
        "{:?}",
        r.summary.momentum_residual
    );
}

#[test]
fn verdicts_metadata_and_obstacles_appear_when_the_log_has_them() {
    let dir = TempDir::new("verdicts");
    let text = docking_log("docking-obstacle", 20);
    let text = add_columns(&text, "verdict,reasons", |row| match row % 7 {
        3 => "held,sigma_task_low".into(),
        5 => "emergency_stop,operator_estop".into(),
        _ => "approved,".into(),
    });
    let text = format!("# scenario: docking-obstacle\n# outcome: docked\n{text}");
    let log_path = dir.0.join("obstacle.csv");
    std::fs::write(&log_path, text).unwrap();
    let out = dir.0.join("out");
    let r = report::run(&log_path, &out, &context("docking-obstacle")).expect("written");
    let (_, _, texts) = svg_elements(&out.join("verdicts.svg"));
    assert!(
        texts.contains("held (") && texts.contains("emergency_stop ("),
        "{texts}"
    );
    assert!(!texts.contains("not recorded"), "{texts}");
    assert!(
        out.join("shape_4_docked.svg").is_file(),
        "the metadata says docked"
    );
    let (_, _, shape) = svg_elements(&out.join("shape_1_start.svg"));
    assert!(shape.contains("obstacle"), "{shape}");
    let html = std::fs::read_to_string(r.index()).unwrap();
    assert!(
        html.contains("docking-obstacle") && html.contains("<th>outcome</th>"),
        "metadata table"
    );
    let c = r.summary.verdicts.expect("counted");
    assert!(c[2] > 0 && c[3] > 0 && c[0] > c[2]);
}

#[test]
fn a_broken_log_writes_nothing_and_a_rerun_replaces_an_old_report() {
    let dir = TempDir::new("broken");
    let good = docking_log("docking", 25);
    let log_path = dir.0.join("run.csv");
    let out = dir.0.join("run-report");
    std::fs::write(&log_path, set_cell(&good, 7, "rate_3_1_m_per_s", "fast")).unwrap();
    let e = report::run(&log_path, &out, &context("docking")).unwrap_err();
    assert!(e.is_bad_input());
    assert!(
        e.to_string().contains("row 7") && e.to_string().contains("rate_3_1_m_per_s"),
        "{e}"
    );
    let entries: Vec<_> = std::fs::read_dir(&dir.0)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(entries.len(), 1, "only the log: {entries:?}");

    // A good report, then a broken log again: the good report stays as it was.
    std::fs::write(&log_path, &good).unwrap();
    report::run(&log_path, &out, &context("docking")).expect("written");
    let before = std::fs::read(out.join("index.html")).unwrap();
    std::fs::write(&log_path, set_cell(&good, 2, "t_s", "")).unwrap();
    assert!(report::run(&log_path, &out, &context("docking")).is_err());
    assert_eq!(std::fs::read(out.join("index.html")).unwrap(), before);
    // And a good one again over it: replaced, still exactly one page.
    std::fs::write(&log_path, &good).unwrap();
    report::run(&log_path, &out, &context("docking")).expect("rewritten");
    assert!(out.join("index.html").is_file());
    assert_eq!(report::default_out(&log_path), out);
}

#[test]
fn a_log_of_one_row_still_makes_a_complete_report() {
    let dir = TempDir::new("one-row");
    let text = docking_log("docking", 1);
    let one: String = text.lines().take(2).map(|l| format!("{l}\n")).collect();
    let log_path = dir.0.join("one.csv");
    std::fs::write(&log_path, one).unwrap();
    let out = dir.0.join("out");
    let r = report::run(&log_path, &out, &context("docking")).expect("written");
    for f in &r.figures {
        let (all, _, _) = svg_elements(&out.join(&f.file));
        assert!(all > 10, "{}", f.file);
    }
    assert_eq!(
        r.summary
            .rows
            .iter()
            .find(|(k, _)| k.starts_with("rows"))
            .unwrap()
            .1,
        "1"
    );
}
