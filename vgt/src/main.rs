//! `vgt`: the rig operator's command.
//!
//! Subcommands are thin wrappers around the controller library; each lives in its own module:
//! [`launch`] (the trio on this host, with [`children`]), [`status`] (a live run's status and
//! reset), [`simulate`] (a scenario offline), [`model`], [`reach`] and [`singularity`] (the
//! rig's model, how far it docks, its singularities).

mod children;
mod launch;
mod model;
mod reach;
mod simulate;
mod singularity;
mod status;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Free-floating variable geometry truss (VGT) rig controller.
///
/// Runs the paper's docking experiment ("Motion Control of Free-Floating Variable Geometry
/// Truss, Part 2") on a rig host. Without --rig, the paper's 4-bay rig (embedded) is used.
#[derive(Parser, Debug)]
#[command(name = "vgt", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print the rig's model: geometry, masses, stroke and how far the docking plane reaches.
    Model {
        /// Rig description (TOML); default: the paper's 4-bay rig.
        #[arg(long, value_name = "FILE")]
        rig: Option<PathBuf>,
    },
    /// Map how far the rig can dock: the docking scenario run offline against ports ever
    /// farther to the side and more tilted; for a port it does not dock to, whether some
    /// shape inside the stroke could hold the plane there (R) or none can (S).
    Reach {
        /// Rig description (TOML); default: the paper's 4-bay rig.
        #[arg(long, value_name = "FILE")]
        rig: Option<PathBuf>,
        /// Run only these cells: offset in m and tilt in degrees, e.g. 0.30:35,0.10:5.
        #[arg(long, value_name = "OFFSET:TILT,...", value_delimiter = ',', value_parser = parse_cell)]
        cells: Option<Vec<(f64, f64)>>,
        /// Put the map into this Markdown file's first ```text block (docs/reach.md).
        #[arg(long, value_name = "FILE.md", conflicts_with = "cells")]
        write: Option<PathBuf>,
    },
    /// Run a scenario offline (controller and simulated structure in one process) and print
    /// its summary: the controller's estimate and the simulated truth. Exit status 0: docked
    /// (the truth inside the tolerance) or pattern completed; 1: the run stopped with a
    /// reason (singular, unreachable, limit, timeout) or did not dock in the truth; 2: bad
    /// input.
    Simulate {
        /// Shipped scenario name (docking, docking-obstacle, dual-docking, self-motion,
        /// pseudokinematic) or a scenario file.
        #[arg(long, default_value = "docking")]
        scenario: String,
        /// Rig description (TOML); default: the paper's 4-bay rig.
        #[arg(long, value_name = "FILE")]
        rig: Option<PathBuf>,
        /// Simulate the structure (the truth the run is judged by) from this rig file
        /// instead of --rig, e.g. with other masses: shows what a model error does to the
        /// docking. Same bays as --rig.
        #[arg(long, value_name = "FILE")]
        plant_rig: Option<PathBuf>,
        /// Write the run log (CSV, one row per control step) to this file.
        #[arg(long, value_name = "FILE.csv")]
        record: Option<PathBuf>,
        /// Log only every n-th step (and the last).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        every: u64,
    },
    /// Run the docking experiment on this host: the simulator, the supervisor and the
    /// actuator proxy as three processes sharing memory (iceoryx2), against the rig
    /// emulator or, with --bus, the real drives. Prints the run's summary like `simulate`.
    /// Exit status 0: docked; 1: the scenario stopped with a reason or did not finish;
    /// 2: bad input; 3: a process died (the others were stopped).
    Launch {
        /// Shipped scenario name or scenario file.
        #[arg(long, default_value = "docking")]
        scenario: String,
        /// Rig description (TOML); default: the paper's 4-bay rig.
        #[arg(long, value_name = "FILE")]
        rig: Option<PathBuf>,
        /// The rig emulator's structure (the truth the run is judged by) from this rig file
        /// instead of --rig, e.g. with other masses: what a model error does to the docking.
        #[arg(long, value_name = "FILE", conflicts_with = "bus")]
        emulator_rig: Option<PathBuf>,
        /// Serial device of the real motor processor bus (e.g. /dev/ttyUSB0); without it the
        /// rig emulator is started on a pseudo-terminal.
        #[arg(long, value_name = "DEVICE")]
        bus: Option<String>,
        /// Write the run log (CSV, one row per control step, the emulator's true nodes).
        #[arg(long, value_name = "FILE.csv")]
        record: Option<PathBuf>,
        /// Run this many times faster than real time (default: 1 on real drives, 3.5 on the
        /// emulator).
        #[arg(long)]
        time_scale: Option<f64>,
        /// Line speed of the bus in bits/s (default: the rig's on real drives, 1000000 on
        /// the emulator).
        #[arg(long)]
        baud: Option<u32>,
        #[command(flatten)]
        run: startup::RunId,
        /// Give up after this many seconds of wall time (default: the scenario's time limit,
        /// time-scaled, plus a minute).
        #[arg(long)]
        timeout_s: Option<f64>,
    },
    /// Classify a configuration as regular, kinematically or dynamically singular (§IV), and
    /// with --search find where the rig is dynamically singular.
    ///
    /// Kinematically singular: the geometry itself loses a direction of the docking plane's
    /// task, even with the free endplane held. Dynamically singular: only the free-floating
    /// structure loses it; where that happens depends on the masses and inertia. Prints the
    /// singular values of the three Jacobians of the task, in actuator rates: free floating
    /// (J_gen, Eqs. 8-8c), free endplane held (J_fix) and only its attitude held (J_pk, the
    /// J_d of Eq. 21a). With --search, looks for dynamic singularities inside the soft stroke
    /// range and prints their lengths, ready to pass back as --lengths. Exit status 0:
    /// analysed (whether or not anything singular was found); 2: bad input.
    Singularity {
        /// Rig description (TOML); default: the paper's 4-bay rig. The masses of its mass
        /// section are those the free-floating Jacobian uses.
        #[arg(long, value_name = "FILE")]
        rig: Option<PathBuf>,
        /// Analyse a chain of this many bays instead of the rig's (same bay, masses, stroke).
        #[arg(long, value_name = "N")]
        bays: Option<usize>,
        /// Which task: docking (position + normal, 5 rows, the paper's), centroid (position,
        /// 3 rows) or pose (position + full rotation, 6 rows).
        #[arg(long, value_enum, default_value = "docking")]
        task: singularity::TaskArg,
        /// Actuator lengths in metres, bay-major (bay 1 actuators 0,1,2, then bay 2, ...),
        /// comma separated; default: every actuator at mid stroke (straight).
        #[arg(long, value_name = "L1,L2,...", value_delimiter = ',', num_args = 1..)]
        lengths: Option<Vec<f64>>,
        /// Relative rank tolerance: a singular value counts as zero below this × σ_max.
        #[arg(long, default_value = "1e-8")]
        tolerance: f64,
        /// Also search the stroke range for dynamic singularities of the task.
        #[arg(long)]
        search: bool,
        /// Configurations sampled by --search.
        #[arg(long, default_value_t = 4000, value_parser = clap::value_parser!(u64).range(1..))]
        samples: u64,
        /// Best samples refined to a singular point by --search.
        #[arg(long, default_value_t = 24, value_parser = clap::value_parser!(u64).range(1..))]
        starts: u64,
    },
    /// Show a running trio: its processes, the supervisor's mode, step, counters and
    /// latched faults, the last actuator state and the simulator's stage.
    Status {
        #[command(flatten)]
        run: startup::RunId,
        /// Rig description (TOML) of the run; default: the paper's 4-bay rig.
        #[arg(long, value_name = "FILE")]
        rig: Option<PathBuf>,
        /// The run's time scale (it sets the period the services were opened with).
        #[arg(long, default_value_t = 3.5)]
        time_scale: f64,
    },
    /// Clear the supervisor's latched faults (after an emergency stop) so the run can go on.
    Reset {
        #[command(flatten)]
        run: startup::RunId,
        /// Rig description (TOML) of the run; default: the paper's 4-bay rig.
        #[arg(long, value_name = "FILE")]
        rig: Option<PathBuf>,
        /// The run's time scale (it sets the period the services were opened with).
        #[arg(long, default_value_t = 3.5)]
        time_scale: f64,
    },
}

/// One reach-map cell, `OFFSET_M:TILT_DEG`.
fn parse_cell(text: &str) -> Result<(f64, f64), String> {
    let (d, t) = text
        .split_once(':')
        .ok_or_else(|| format!("`{text}`: a cell is OFFSET_M:TILT_DEG, e.g. 0.30:35"))?;
    let number = |s: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && *x >= 0.0)
            .ok_or_else(|| format!("`{text}`: `{s}` is not a number >= 0"))
    };
    Ok((number(d)?, number(t)?))
}

fn main() -> ExitCode {
    startup::init_logging();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model { rig } => model::run(rig.as_deref()),
        Command::Reach { rig, cells, write } => {
            reach::run(rig.as_deref(), cells.as_deref(), write.as_deref())
        }
        Command::Simulate {
            scenario,
            rig,
            plant_rig,
            record,
            every,
        } => simulate::run(
            &scenario,
            rig.as_deref(),
            plant_rig.as_deref(),
            record.as_deref(),
            every as usize,
        ),
        Command::Launch {
            scenario,
            rig,
            emulator_rig,
            bus,
            record,
            time_scale,
            baud,
            run,
            timeout_s,
        } => launch::run(&launch::LaunchArgs {
            scenario,
            rig,
            emulator_rig,
            bus,
            record,
            time_scale,
            prefix: run.prefix,
            domain: run.domain,
            baud,
            timeout_s,
        }),
        Command::Singularity {
            rig,
            bays,
            task,
            lengths,
            tolerance,
            search,
            samples,
            starts,
        } => singularity::run(&singularity::Args {
            rig: rig.as_deref(),
            bays,
            task,
            lengths: lengths.as_deref(),
            tolerance,
            search,
            samples: samples as usize,
            starts: starts as usize,
        }),
        Command::Status {
            run,
            rig,
            time_scale,
        } => status::status(
            run.prefix.as_deref(),
            run.domain.as_deref(),
            rig.as_deref(),
            time_scale,
        ),
        Command::Reset {
            run,
            rig,
            time_scale,
        } => status::reset(
            run.prefix.as_deref(),
            run.domain.as_deref(),
            rig.as_deref(),
            time_scale,
        ),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("vgt: {e}");
            ExitCode::from(2)
        }
    }
}
