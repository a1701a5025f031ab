//! `vgt singularity`: is a configuration singular for the docking plane's task, and of which
//! kind (paper §IV); with `--search`, where the rig has dynamic singularities.

use controller::analysis::singularity::{
    analyse_lengths, search, Analysis, AttemptResult, SearchConfig, Task,
};
use controller::ik::singularity::{RankSummary, SingularityClass};
use controller::rig::Rig;
use std::path::Path;
use std::process::ExitCode;

/// The task, as the command line names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TaskArg {
    /// Centroid velocity and the two angles of the normal (5 rows): the paper's docking task.
    Docking,
    /// Centroid velocity only (3 rows).
    Centroid,
    /// Centroid velocity and the full angular velocity (6 rows).
    Pose,
}

impl From<TaskArg> for Task {
    fn from(t: TaskArg) -> Self {
        match t {
            TaskArg::Docking => Task::Docking,
            TaskArg::Centroid => Task::Centroid,
            TaskArg::Pose => Task::Pose,
        }
    }
}

/// What the operator asked for.
pub struct Args<'a> {
    pub rig: Option<&'a Path>,
    pub bays: Option<usize>,
    pub task: TaskArg,
    pub lengths: Option<&'a [f64]>,
    pub tolerance: f64,
    pub search: bool,
    pub samples: usize,
    pub starts: usize,
}

pub fn run(args: &Args) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let mut rig = controller::rig::Rig::load_or_default(args.rig)?;
    if let Some(b) = args.bays {
        if !(1..=controller::MAX_BAYS).contains(&b) {
            return Err(format!("--bays {b}: must be 1..={}", controller::MAX_BAYS).into());
        }
        rig.bays = b;
    }
    if !(args.tolerance > 0.0 && args.tolerance < 1.0) {
        return Err(format!("--tolerance {}: must be in (0, 1)", args.tolerance).into());
    }
    let model = rig.model();
    let task = Task::from(args.task);
    let n = rig.actuator_count();
    let (lo, hi) = (
        rig.actuator.soft_min_length_m,
        rig.actuator.soft_max_length_m,
    );
    let (lengths, label) = match args.lengths {
        Some(l) if l.len() != n => {
            return Err(format!(
                "--lengths: {} values given, the rig has {n} actuators ({} bays × 3, bay-major)",
                l.len(),
                rig.bays
            )
            .into())
        }
        Some(l) => (l.to_vec(), "given"),
        None => (vec![rig.mid_stroke_m(); n], "mid stroke, straight"),
    };
    println!(
        "VGT rig: {} bays, {} task of the docking plane, rank tolerance σ > {:e}·σ_max",
        rig.bays,
        task.as_str(),
        args.tolerance
    );
    println!("  lengths ({label}): {}", join(&lengths));
    if let Some(l) = lengths.iter().find(|l| !(lo..=hi).contains(*l)) {
        println!("  note: {l} m is outside the soft stroke range {lo}..{hi} m");
    }
    let analysis = analyse_lengths(&model, &lengths, task, args.tolerance)?;
    print_analysis(&analysis, "  ");
    if args.search {
        search_and_print(&rig, task, args)?;
    }
    Ok(ExitCode::SUCCESS)
}

fn join(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join(",")
}

fn summary(what: &str, r: &RankSummary, sv: &[f64]) -> String {
    let values: Vec<String> = sv.iter().map(|s| format!("{s:.4e}")).collect();
    format!(
        "{what}: rank {}/{}, σ_min/σ_max {:.3e}, σ = [{}]",
        r.rank,
        r.full_rank,
        r.inverse_condition,
        values.join(", ")
    )
}

fn class_text(c: SingularityClass) -> &'static str {
    match c {
        SingularityClass::Regular => "regular",
        SingularityClass::KinematicallySingular => "KINEMATICALLY SINGULAR",
        SingularityClass::DynamicallySingular => "DYNAMICALLY SINGULAR",
    }
}

fn print_analysis(a: &Analysis, indent: &str) {
    println!(
        "{indent}class: {} (against the fixed-base J_d); {} (against the pseudokinematic J_d)",
        class_text(a.report.class),
        class_text(a.pseudokinematic_report.class)
    );
    println!(
        "{indent}{}",
        summary(
            "J_gen free floating (Eqs. 8-8c)     ",
            &a.report.generalized,
            &a.generalized_sv
        )
    );
    println!(
        "{indent}{}",
        summary(
            "J_fix free endplane held            ",
            &a.report.pseudokinematic,
            &a.fixed_base_sv
        )
    );
    println!(
        "{indent}{}",
        summary(
            "J_pk  its attitude held (Eq. 21a)   ",
            &a.pseudokinematic_report.pseudokinematic,
            &a.pseudokinematic_sv
        )
    );
    let (gen, fix, pk) = (
        a.report.generalized.is_deficient(),
        a.report.pseudokinematic.is_deficient(),
        a.pseudokinematic_report.pseudokinematic.is_deficient(),
    );
    let meaning = match (gen, fix, pk) {
        (false, false, false) => {
            "every task rate is reachable: floating, with the free endplane held, and with \
             only its attitude held"
        }
        (true, false, false) => {
            "dynamic: only the floating structure loses a task direction, which the geometry \
             alone does not predict (J_fix and J_pk keep it); where such points lie depends on \
             the masses and inertia (§IV.A). Prescribing the free endplane's rotation (the \
             pseudokinematic scheme, §IV.B) is not blocked here"
        }
        (_, true, _) => {
            "kinematic: the geometry itself loses a task direction with the free endplane \
             held; no choice of masses removes it"
        }
        (_, false, true) => {
            "pseudokinematic: with the free endplane's attitude held (its position following \
             the fixed centre of mass) a task direction is lost; this depends on the mass \
             distribution but not on the inertia"
        }
    };
    println!("{indent}meaning: {meaning}");
}

fn search_and_print(rig: &Rig, task: Task, args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let cfg = SearchConfig {
        samples: args.samples,
        starts: args.starts,
        singular_tolerance: args.tolerance,
        ..SearchConfig::dynamic(rig, task)
    };
    println!(
        "search: dynamic singularities of the {} task inside {}..{} m (≥ {} mm from the limits), \
         J_fix and J_pk kept above {:e}·σ_max; {} samples, {} refined",
        task.as_str(),
        cfg.soft_min_m,
        cfg.soft_max_m,
        cfg.min_clearance_m * 1e3,
        cfg.regular_floor,
        cfg.samples,
        cfg.starts
    );
    let started = std::time::Instant::now();
    let out = search(&rig.model(), &cfg)?;
    let converged = out
        .attempts
        .iter()
        .filter(|a| a.result != AttemptResult::NotConverged)
        .count();
    println!(
        "  {} samples, {} refinements ({} reached a singular point), {:.1} s",
        out.samples_evaluated,
        out.attempts.len(),
        converged,
        started.elapsed().as_secs_f64()
    );
    if out.found.is_empty() {
        println!("  none found inside the stroke range");
        if let Some((c, l)) = &out.box_minimum {
            println!(
                "  smallest σ_min/σ_max of J_gen met inside it: {c:.3e} at --lengths {}",
                join(l)
            );
        }
        if let Some((l, clearance)) = out.nearest_outside() {
            println!(
                "  nearest dynamic singularity reached outside it ({:.1} mm beyond a limit): --lengths {}",
                -clearance * 1e3,
                join(l)
            );
        }
        return Ok(());
    }
    println!(
        "  {} distinct point(s) found; the most clearly dynamic first:",
        out.found.len()
    );
    for (i, f) in out.found.iter().take(3).enumerate() {
        println!(
            "  [{}] {:.1} mm from the nearest limit, J_fix and J_pk ≥ {:.3e}·σ_max; --lengths {}",
            i + 1,
            f.clearance_m * 1e3,
            f.separation(),
            join(&f.analysis.lengths)
        );
        print_analysis(&f.analysis, "      ");
    }
    Ok(())
}
