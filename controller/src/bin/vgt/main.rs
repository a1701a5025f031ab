//! `vgt`: the rig operator's command.
//!
//! Subcommands are thin wrappers around the controller library; each lives in its own module.

mod model;
mod simulate;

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
    /// Run a scenario offline (controller and simulated structure in one process) and print
    /// its summary. Exit status 0: docked (or pattern completed); 1: the run stopped with a
    /// reason (singular, unreachable, limit, timeout); 2: bad input.
    Simulate {
        /// Shipped scenario name (docking, docking-obstacle, dual-docking, self-motion,
        /// pseudokinematic) or a scenario file.
        #[arg(long, default_value = "docking")]
        scenario: String,
        /// Rig description (TOML); default: the paper's 4-bay rig.
        #[arg(long, value_name = "FILE")]
        rig: Option<PathBuf>,
        /// Write the run log (CSV, one row per control step) to this file.
        #[arg(long, value_name = "FILE.csv")]
        record: Option<PathBuf>,
        /// Log only every n-th step (and the last).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        every: u64,
    },
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model { rig } => model::run(rig.as_deref()),
        Command::Simulate {
            scenario,
            rig,
            record,
            every,
        } => simulate::run(&scenario, rig.as_deref(), record.as_deref(), every as usize),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("vgt: {e}");
            ExitCode::from(2)
        }
    }
}

/// Loads the rig file, or the embedded default.
pub fn load_rig(
    path: Option<&std::path::Path>,
) -> Result<controller::rig::Rig, controller::rig::RigError> {
    match path {
        Some(p) => controller::rig::Rig::load(p),
        None => Ok(controller::rig::Rig::paper_default()),
    }
}
