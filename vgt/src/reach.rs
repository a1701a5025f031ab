//! `vgt reach`: how far the rig can dock inside its stroke range. Runs the docking scenario
//! offline against ports ever farther to the side and ever more tilted
//! (`controller::analysis::reach`), prints which ones it docks to and, for those it does
//! not, whether any shape inside the stroke has the port's invariants (a limit of the
//! docking strategy) or none has (a limit of the structure). `--write` puts the map into a
//! Markdown file's first `text` block (`docs/reach.md`).

use controller::analysis::reach::{run_cell, Cell, OFFSETS_M, TILTS_DEG};
use controller::scenario::Scenario;
use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;

/// Which cells to run: all of the map, or the named (offset m, tilt degrees) ones.
pub fn run(
    rig_path: Option<&Path>,
    cells: Option<&[(f64, f64)]>,
    write: Option<&Path>,
) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let rig = controller::rig::Rig::load_or_default(rig_path)?;
    let base = Scenario::load("docking", &rig)?;
    let tol = base.tolerance;
    let text = match cells {
        Some(named) => {
            let mut out = String::new();
            for &(d, t) in named {
                let cell = run_cell(&rig, &base, d, t)?;
                let _ = writeln!(
                    out,
                    "cell {d:.2} m {t}°: {}; tightest stroke margin {:.2} mm, fastest true actuator {:.3} mm/s",
                    describe(&cell, tol.position_m, tol.angle_rad),
                    cell.summary.tightest_stroke_margin_m * 1e3,
                    cell.summary.fastest_true_m_per_s.unwrap_or(f64::NAN) * 1e3
                );
            }
            out
        }
        None => map(&rig, &base)?,
    };
    print!("{text}");
    if let Some(path) = write {
        let doc = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let start = doc
            .find("```text\n")
            .ok_or_else(|| format!("{} has no ```text block", path.display()))?
            + "```text\n".len();
        let end = start
            + doc[start..]
                .find("```")
                .ok_or_else(|| format!("{}: the ```text block does not end", path.display()))?;
        let updated = format!("{}{text}{}", &doc[..start], &doc[end..]);
        std::fs::write(path, updated)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}

/// A cell in a word or two: the time to dock, or why not and what the structure allows.
fn describe(cell: &Cell, position_m: f64, angle_rad: f64) -> String {
    if cell.docked() {
        return format!("{:.0} s", cell.summary.simulated_s);
    }
    if cell.summary.outcome.is_success() {
        // Docked, but not inside the stroke range and the commanded speed all the way.
        return format!("{:.0} s!", cell.summary.simulated_s);
    }
    let why = cell.summary.outcome.as_str();
    match &cell.structure {
        Some(s) if s.within(position_m, angle_rad) => format!("{why} R"),
        Some(_) | None => format!("{why} S"),
    }
}

/// A map worker's stack, bytes.
const STACK_BYTES: usize = 8 << 20;

/// Every cell of the map, row after row, run on as many threads as the host has cores
/// (the cells are independent offline runs).
fn run_all(
    rig: &controller::rig::Rig,
    base: &Scenario,
) -> Result<Vec<Cell>, controller::control::ControlError> {
    let all: Vec<(f64, f64)> = OFFSETS_M
        .iter()
        .flat_map(|&d| TILTS_DEG.iter().map(move |&t| (d, t)))
        .collect();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done = std::sync::Mutex::new(Vec::with_capacity(all.len()));
    std::thread::scope(|s| {
        for _ in 0..threads {
            // The main thread's stack: a controller and its rehearsals keep their
            // fixed-capacity matrices there.
            let worker = std::thread::Builder::new().stack_size(STACK_BYTES);
            let _ = worker.spawn_scoped(s, || loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&(d, t)) = all.get(i) else { break };
                let cell = run_cell(rig, base, d, t);
                done.lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push((i, cell));
            });
        }
    });
    let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, c)| c).collect()
}

/// The whole map as text.
fn map(rig: &controller::rig::Rig, base: &Scenario) -> Result<String, Box<dyn std::error::Error>> {
    let tol = base.tolerance;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "docking from the straight mid-stroke start; port offset sideways (x), axis tilted toward +x"
    );
    let _ = write!(out, "{:>10}", "offset m");
    for t in TILTS_DEG {
        let _ = write!(out, "{:>9}", format!("{t}°"));
    }
    let _ = writeln!(out);
    let cells = run_all(rig, base)?;
    let (mut docked, mut strategy, mut structure) = (0, 0, 0);
    for (d, row) in OFFSETS_M.iter().zip(cells.chunks(TILTS_DEG.len())) {
        let _ = write!(out, "{d:>10.2}");
        for cell in row {
            let word = describe(cell, tol.position_m, tol.angle_rad);
            match (cell.docked(), word.chars().last()) {
                (true, _) => docked += 1,
                (false, Some('R')) => strategy += 1,
                (false, Some('S')) => structure += 1,
                _ => {}
            }
            let _ = write!(out, "{word:>9}");
        }
        let _ = writeln!(out);
    }
    let _ = writeln!(
        out,
        "(cells: simulated time to dock within tolerance, or why not; R: some shape inside the \
         stroke has the port's invariants, S: none has; s!: docked outside the stroke or speed)"
    );
    let _ = writeln!(
        out,
        "{docked} of {} docked, {strategy} R, {structure} S",
        OFFSETS_M.len() * TILTS_DEG.len()
    );
    Ok(out)
}
