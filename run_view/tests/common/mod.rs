//! A real run log for the tests: the docking scenario run offline through the controller
//! library, recorded as `vgt simulate --record` records it.

#![allow(dead_code)]

use controller::offline::simulate;
use controller::record::Recorder;
use controller::rig::Rig;
use controller::scenario::Scenario;
use nalgebra::Vector3;
use run_view::{RunContext, Sphere};

/// The docking run's log text, every `every`-th step, without the optional `verdict` and
/// `reasons` columns (an offline run has no supervisor): each test adds what it needs.
pub fn docking_log(scenario: &str, every: usize) -> String {
    let rig = Rig::paper_default();
    let scenario = Scenario::load(scenario, &rig).expect("shipped scenario");
    let mut rec = Recorder::new(Vec::new(), rig.bays).expect("header");
    simulate(&rig, &scenario, every, |row| {
        rec.write(row).expect("in memory")
    })
    .expect("the offline run");
    let text = String::from_utf8(rec.finish().expect("in memory")).expect("utf-8");
    drop_column(&drop_column(&text, "verdict"), "reasons")
}

/// The paper's rig with the momentum audit of `controller::audit` and the obstacles of
/// `scenario`.
pub fn context(scenario: &str) -> RunContext {
    let rig = Rig::paper_default();
    let sc = Scenario::load(scenario, &rig).expect("shipped scenario");
    let mass = rig.model().mass;
    let mut ctx = RunContext::paper();
    ctx.obstacles = sc
        .obstacles
        .iter()
        .map(|o| Sphere {
            centre_m: o.centre_m,
            radius_m: o.radius_m,
        })
        .collect();
    ctx.momentum = Some(Box::new(move |t: &[f64], nodes: &[Vec<[f64; 3]>]| {
        let pts: Vec<Vec<Vector3<f64>>> = nodes
            .iter()
            .map(|r| r.iter().map(|p| Vector3::new(p[0], p[1], p[2])).collect())
            .collect();
        (1..t.len())
            .map(|i| {
                let mut a = controller::audit::Auditor::new(&mass);
                a.push(t[i - 1], &pts[i - 1]);
                a.push(t[i], &pts[i]);
                let r = a.result();
                r.p_residual.max(r.l_residual)
            })
            .collect()
    }));
    ctx
}

/// Replaces cell `column` of data row `row` (from 1) with `text`.
pub fn set_cell(log: &str, row: usize, column: &str, text: &str) -> String {
    let mut lines: Vec<String> = log.lines().map(str::to_string).collect();
    let header = lines
        .iter()
        .position(|l| !l.starts_with('#'))
        .expect("header");
    let col = lines[header]
        .split(',')
        .position(|c| c == column)
        .expect("column exists");
    let line = &mut lines[header + row];
    let mut cells: Vec<String> = line.split(',').map(str::to_string).collect();
    cells[col] = text.to_string();
    *line = cells.join(",");
    lines.join("\n") + "\n"
}

/// Removes `column` from the header and every row.
pub fn drop_column(log: &str, column: &str) -> String {
    let header = log.lines().next().expect("header");
    let col = header
        .split(',')
        .position(|c| c == column)
        .expect("column exists");
    log.lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| *i != col)
                .map(|(_, c)| c)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

/// Appends columns `names` to the header and `values(row)` (from 1) to every row.
pub fn add_columns(log: &str, names: &str, values: impl Fn(usize) -> String) -> String {
    log.lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                format!("{l},{names}")
            } else {
                format!("{l},{}", values(i))
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

/// A fresh temporary directory, removed on drop.
pub struct TempDir(pub std::path::PathBuf);

impl TempDir {
    pub fn new(name: &str) -> Self {
        static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("run-view-{name}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
