//! `vgt`: the rig operator's command.
//!
//! Subcommands are thin wrappers around the controller library; each lives in its own module:
//! [`launch`] (the trio on this host, with [`children`]), [`status`] (a live run's status,
//! reset and emergency stop), [`inject`] (a fault into a launched run's emulator),
//! [`simulate`] (a scenario offline), [`model`], [`reach`] and [`singularity`] (the rig's
//! model, how far it docks, its singularities); [`runlog`] is the run log's metadata.

mod children;
mod inject;
mod launch;
mod model;
mod reach;
mod runlog;
mod simulate;
mod singularity;
mod status;
mod view;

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
        /// Put what this run prints (the map, or the named cells' lines) into this Markdown
        /// file's first ```text block: `vgt reach --write docs/reach.md` regenerates the
        /// shipped map.
        #[arg(long, value_name = "FILE.md")]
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
    /// emulator or, with --bus, the real drives. Every input is checked before anything
    /// starts; a run already live with the same --prefix and --domain is refused. Shows a
    /// progress line while it runs (stderr), prints the run log's path and, at the end, the
    /// run's summary (the supervisor's and the proxy's counts, the log's rows). Ctrl-C stops
    /// it in order: the proxy decelerates every axis to a stop, then the others stop.
    ///
    /// Exit status: 0 docked; 1 the scenario or the supervisor stopped the run with a reason,
    /// or it did not finish in time; 2 bad input or a device that cannot be opened (nothing
    /// was started); 3 a process died (the others were stopped; a dead simulator is first
    /// restarted, up to 3 times a minute); 130 interrupted (Ctrl-C, SIGINT, SIGTERM).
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
        /// Write the run log (CSV, one row per control step with its verdict, the emulator's
        /// true nodes; metadata in its first `#` lines). Created before anything starts.
        #[arg(long, value_name = "FILE.csv")]
        record: Option<PathBuf>,
        /// Run this many times faster than real time (default: 1 on real drives, 3.5 on the
        /// emulator). Refused when the period it gives is shorter than one bus cycle.
        #[arg(long, value_name = "X", allow_negative_numbers = true)]
        time_scale: Option<f64>,
        /// Line speed of the bus in bits/s (default: 115200 on real drives, 1000000 on the
        /// emulator).
        #[arg(long)]
        baud: Option<u32>,
        #[command(flatten)]
        run: startup::RunId,
        /// Give up after this many seconds of wall time (default: the scenario's time limit,
        /// time-scaled, plus a minute).
        #[arg(long, value_name = "SECONDS")]
        timeout_s: Option<f64>,
        /// Run the processes at this nice value, e.g. -10 on a rig host so that they keep
        /// their period on a busy machine (a negative value needs CAP_SYS_NICE); default:
        /// the launcher's.
        #[arg(long, value_name = "N", allow_negative_numbers = true,
              value_parser = clap::value_parser!(i32).range(-20..=19))]
        nice: Option<i32>,
        /// Passed on to the simulator and the supervisor ("Latency benchmarks" in the README).
        #[command(flatten)]
        spin: startup::spin::SpinArgs,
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
    /// Show a live run: its own settings (scenario, rig, bus, time scale, period, start time,
    /// run log, as the launcher publishes them), its processes, the supervisor's mode, step,
    /// counters and latched faults, the last actuator state, the simulator's stage and the
    /// emulator faults in force. No flag must match the run: it reads them from the run.
    /// Exit status: 0 shown; 1 no live process in the run; 2 bad input.
    Status {
        #[command(flatten)]
        run: startup::RunId,
        /// Print one JSON object (one per refresh with --watch).
        #[arg(long)]
        json: bool,
        /// Refresh once a second until Ctrl-C.
        #[arg(long)]
        watch: bool,
    },
    /// Clear the run's latched faults (after an emergency stop) so it can go on. Waits for
    /// the supervisor's status: exit 0 only when the latch cleared (and stayed clear a few
    /// periods); 1 with the reasons still latched (the fault is still there) or no answer.
    Reset {
        #[command(flatten)]
        run: startup::RunId,
    },
    /// Latch an emergency stop at once: every axis stops (the proxy holds), the supervisor
    /// latches `operator_estop` until `vgt reset`. Exit 0 once the supervisor and the proxy
    /// confirm it; 1 otherwise.
    Estop {
        #[command(flatten)]
        run: startup::RunId,
    },
    /// Inject a fault into the rig emulator of a run launched with `vgt launch` (its
    /// launcher owns the emulator's input). Refused when the run drives real hardware.
    /// Exit status: 0 the emulator applied it; 1 it did not (or no launched run); 2 bad input
    /// or a run on real drives.
    Inject(inject::InjectArgs),
    /// Draw a run log (from `simulate --record` or `launch --record`): the truss's shape at
    /// the start, moving and at the end, the time plots and an index.html with the summary,
    /// in --out (default: RUN-report/ beside the log). Exit status 0: written; 1: the files
    /// could not be written; 2: bad input (a missing column or a broken row, named).
    Report {
        /// The run log (CSV).
        #[arg(value_name = "RUN.csv")]
        log: PathBuf,
        /// Directory to write the report into.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Rig description (TOML) of the run; default: the paper's 4-bay rig.
        #[arg(long, value_name = "FILE")]
        rig: Option<PathBuf>,
        /// The run's scenario, for its obstacles (default: the log's `# scenario:` line).
        #[arg(long)]
        scenario: Option<String>,
    },
    /// A terminal dashboard of a live run (or a replay): supervisor mode and reasons, step,
    /// stage, docking errors, actuator lengths and rates, singular values, deadlines,
    /// latency, bus health. A reader only; waits for a run that has not started and says
    /// when it has ended. q, Esc or Ctrl-C quits. Exit status 0: quit; 1: the terminal or the
    /// services failed; 2: bad input.
    Monitor {
        #[command(flatten)]
        run: startup::RunId,
        /// Rig description (TOML) of the run (stroke range, rated speed, thresholds).
        #[arg(long, value_name = "FILE")]
        rig: Option<PathBuf>,
    },
    /// Publish a recorded run log back onto the run services under a prefix of its own
    /// (default "replay"), at the recorded pace times --speed, so `vgt monitor`, the Python
    /// subscriber or any iceoryx2 client can watch it. Services use the period rig period /
    /// speed (`vgt status --time-scale SPEED` matches it). Exit status 0: replayed (or
    /// stopped by SIGINT/SIGTERM); 1: the services failed; 2: bad input (a broken log,
    /// named row and column).
    Replay {
        /// The run log (CSV).
        #[arg(value_name = "RUN.csv")]
        log: PathBuf,
        /// How many times faster than recorded.
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        #[command(flatten)]
        run: startup::RunId,
        /// Rig description (TOML) of the run (its control period numbers the steps).
        #[arg(long, value_name = "FILE")]
        rig: Option<PathBuf>,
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
            nice,
            spin,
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
            nice,
            spin,
        })
        .map_err(Into::into),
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
        Command::Status { run, json, watch } => {
            status::status(&run, json, watch).map_err(Into::into)
        }
        Command::Reset { run } => status::reset(&run).map_err(Into::into),
        Command::Estop { run } => status::estop(&run).map_err(Into::into),
        Command::Inject(args) => inject::run(&args).map_err(Into::into),
        Command::Report {
            log,
            out,
            rig,
            scenario,
        } => view::report(&log, out.as_deref(), rig.as_deref(), scenario.as_deref()),
        Command::Monitor { run, rig } => view::monitor(run.prefix, run.domain, rig.as_deref()),
        Command::Replay {
            log,
            speed,
            run,
            rig,
        } => view::replay(&log, speed, run.prefix, run.domain, rig.as_deref()),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("vgt: {e}");
            ExitCode::from(launch::EXIT_BAD_INPUT)
        }
    }
}
