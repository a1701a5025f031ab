//! `vgt`: the rig operator's command.
//!
//! Subcommands are thin wrappers around the controller library; each lives in its own module.

mod model;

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
