//! The one start-up every process of a run shares, so that the simulator, the supervisor,
//! the actuator proxy, the rig emulator and `vgt` agree on what a run is and say it the same
//! way.
//!
//! ```no_run
//! use clap::Parser;
//!
//! #[derive(Parser)]
//! struct Cli {
//!     #[command(flatten)]
//!     run: startup::RunArgs,
//! }
//!
//! let cli = Cli::parse();
//! startup::init_logging();
//! // The rig's control period, 0.25 s on the paper's rig.
//! let config = cli.run.ipc_config(0.25)?;
//! let node = startup::open_node(&config, "simulator")?;
//! # Ok::<(), startup::StartupError>(())
//! ```
//!
//! - [`RunArgs`] (and [`RunId`]): the arguments every process takes, `--prefix`, `--domain`
//!   and `--time-scale`, and the wall period and IPC configuration they give;
//! - [`init_logging`]: `tracing` to stderr, filtered by `RUST_LOG` (default `info`), in
//!   colour only on a terminal; iceoryx2's own log goes through the same subscriber;
//! - [`open_node`]: the process's iceoryx2 node, after the stale resources of dead processes
//!   of the same run were removed;
//! - [`say!`] and [`esay!`]: `println!`/`eprintln!` that ignore a closed pipe (a launcher
//!   that died is no reason for a process to panic);
//! - [`Repeats`]: a flood of identical events logged once, then as a count once a second;
//!   [`RefusalLog`] does it for refused and rejected samples;
//! - [`spin`]: the spin option (`--spin-us`) of the simulator and the supervisor;
//! - [`step_time`]: their step-time counters, reported when they stop.
#![deny(missing_docs)]

pub mod spin;
pub mod step_time;

use shared_types::transport::iceoryx2::prelude::{set_log_level, LogLevel};
use shared_types::transport::{CleanupScope, IpcConfig, IpcNode, Origin, TransportError};
use shared_types::ContractError;
use std::io::IsTerminal;
use std::time::{Duration, Instant};
use tracing::level_filters::LevelFilter;

/// `println!` that ignores a closed or broken stdout (the reader went away): a process must
/// not panic, nor stop what it is doing, because nobody reads its output any more.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, $($arg)*);
        let _ = out.flush();
    }};
}

/// [`say!`] on stderr (`eprintln!` that ignores a closed pipe).
#[macro_export]
macro_rules! esay {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

/// Identical events logged once, then counted: [`Repeats::note`] says when to log (the
/// first of a kind at once, the same again at most once a second, with how many there were).
/// Nothing allocates.
#[derive(Debug, Clone, Copy)]
pub struct Repeats<K> {
    last: Option<K>,
    count: u64,
    logged_at: Option<Instant>,
}

impl<K> Default for Repeats<K> {
    fn default() -> Self {
        Self {
            last: None,
            count: 0,
            logged_at: None,
        }
    }
}

impl<K: PartialEq + Copy> Repeats<K> {
    /// How often the same event is logged at most.
    pub const EVERY: Duration = Duration::from_secs(1);

    /// One event of kind `key` at `now`: `Some(n)` when it is to be logged now, `n` the
    /// events of this kind since the last log line (this one included: 1 for a new kind),
    /// `None` when it is only counted.
    pub fn note(&mut self, key: K, now: Instant) -> Option<u64> {
        let same = self.last == Some(key);
        self.count = if same { self.count + 1 } else { 1 };
        let due = self
            .logged_at
            .is_none_or(|t| now.saturating_duration_since(t) >= Self::EVERY);
        if same && !due {
            return None;
        }
        self.last = Some(key);
        self.logged_at = Some(now);
        let n = self.count;
        self.count = 0;
        Some(n)
    }
}

/// Received samples that were refused (from a process that does not hold the role) or
/// rejected (broken): each origin, and each kind of break, logged once and then as a count
/// at most once a second (a flood of bad samples must not flood the log).
#[derive(Debug, Default)]
pub struct RefusalLog {
    foreign: Repeats<Origin>,
    broken: Repeats<ContractError>,
}

impl RefusalLog {
    /// Logs `e`, an error receiving `what` (e.g. "verdict"); returns what it was.
    pub fn log(&mut self, what: &str, e: &TransportError) -> Refused {
        let now = Instant::now();
        if let Some(r) = e.foreign() {
            if let Some(n) = self.foreign.note(r.origin, now) {
                tracing::error!(repeated = n, "{e}");
            }
            Refused::Foreign
        } else if let Some(c) = e.contract_violation() {
            if let Some(n) = self.broken.note(c, now) {
                tracing::warn!(repeated = n, "{what} rejected: {e}");
            }
            Refused::Broken(c)
        } else {
            tracing::error!("{what}: {e}");
            Refused::Other
        }
    }
}

/// What [`RefusalLog::log`] saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// A sample from another publisher than the role's.
    Foreign,
    /// A sample that broke the contract.
    Broken(ContractError),
    /// Another transport error.
    Other,
}

/// The shortest wall-clock control period a run may have, s: below it the event deadlines
/// (two periods) are shorter than the scheduling noise of a loaded host.
pub const MIN_WALL_PERIOD_S: f64 = 1e-3;

/// Why a process cannot start.
#[derive(Debug, thiserror::Error)]
pub enum StartupError {
    /// The time scale is not a finite positive number, or gives too short a period.
    #[error("--time-scale {value}: {reason}")]
    TimeScale {
        /// The value given.
        value: f64,
        /// Why it was refused.
        reason: String,
    },
    /// The prefix, the domain or the node was refused.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// Which run on this host: several can share it, each under its own prefix (or domain).
#[derive(clap::Args, Debug, Clone, Default, PartialEq, Eq)]
pub struct RunId {
    /// Service-name prefix of the run ("{prefix}/joint_rates", ...); default: the
    /// environment variable VGT_IPC_PREFIX, else "vgt".
    #[arg(long, value_name = "P")]
    pub prefix: Option<String>,
    /// iceoryx2 domain of the run (keeps it out of sight of every other one); default: the
    /// environment variable VGT_IPC_DOMAIN, else iceoryx2's default domain.
    #[arg(long, value_name = "D")]
    pub domain: Option<String>,
}

impl RunId {
    /// The run's IPC configuration for the wall-clock period `period` (it sets the event
    /// deadlines, which every process of the run must share).
    pub fn ipc_config(&self, period: Duration) -> Result<IpcConfig, StartupError> {
        Ok(IpcConfig::from_args(
            self.prefix.as_deref(),
            self.domain.as_deref(),
            period,
        )?)
    }
}

/// The arguments every process of a run takes.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct RunArgs {
    /// Which run.
    #[command(flatten)]
    pub id: RunId,
    /// Run this many times faster than the rig's real time: the wall period is the rig's
    /// control.period_s divided by X (the peers' deadlines are two wall periods). Every
    /// process of a run, and the drives or the emulator, must use the same. 1 on a real rig.
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    pub time_scale: f64,
}

impl RunArgs {
    /// The wall-clock control period for a rig period of `rig_period_s`.
    pub fn wall_period(&self, rig_period_s: f64) -> Result<Duration, StartupError> {
        wall_period(rig_period_s, self.time_scale)
    }

    /// The run's IPC configuration for a rig period of `rig_period_s`.
    pub fn ipc_config(&self, rig_period_s: f64) -> Result<IpcConfig, StartupError> {
        self.id.ipc_config(self.wall_period(rig_period_s)?)
    }
}

/// The wall-clock control period: the rig's period divided by the time scale, refused when
/// the scale is not finite and positive or the period is shorter than [`MIN_WALL_PERIOD_S`].
pub fn wall_period(rig_period_s: f64, time_scale: f64) -> Result<Duration, StartupError> {
    let refuse = |reason: String| StartupError::TimeScale {
        value: time_scale,
        reason,
    };
    if !(time_scale.is_finite() && time_scale > 0.0) {
        return Err(refuse("must be a finite number > 0".into()));
    }
    let wall = rig_period_s / time_scale;
    if wall.is_nan() || wall < MIN_WALL_PERIOD_S {
        return Err(refuse(format!(
            "makes the wall period {wall} s, below {MIN_WALL_PERIOD_S} s"
        )));
    }
    Duration::try_from_secs_f64(wall).map_err(|e| refuse(e.to_string()))
}

/// Logging for the whole process: `tracing` to stderr, filtered by `RUST_LOG` (default
/// `info`), coloured only when stderr is a terminal. iceoryx2 logs through `tracing` too (its
/// `tracing` feature), at the most verbose level the filter lets through, so `RUST_LOG`
/// governs both (iceoryx2's events have the target `iceoryx2_bb_loggers`). Calling it again
/// is harmless.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .try_init();
    // iceoryx2 checks its own level before it formats anything: let through exactly what
    // the subscriber would keep.
    set_log_level(match LevelFilter::current() {
        LevelFilter::TRACE => LogLevel::Trace,
        LevelFilter::DEBUG => LogLevel::Debug,
        LevelFilter::INFO => LogLevel::Info,
        LevelFilter::WARN => LogLevel::Warn,
        LevelFilter::ERROR => LogLevel::Error,
        _ => LogLevel::Fatal,
    });
}

/// The process's node `{prefix}/{role}` in the run of `config`, after removing the stale
/// resources that dead processes of the same run left behind (a crashed earlier run must not
/// block this one).
pub fn open_node(config: &IpcConfig, role: &str) -> Result<IpcNode, StartupError> {
    let node = IpcNode::create(config, role)?;
    let cleaned = node.remove_dead_nodes(CleanupScope::Prefix(config.prefix()))?;
    if cleaned.removed > 0 {
        tracing::info!(
            removed = cleaned.removed,
            "removed the stale shared memory of dead processes of an earlier run"
        );
    }
    Ok(node)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_period_divides_the_rig_period() {
        assert_eq!(wall_period(0.25, 2.0).unwrap(), Duration::from_millis(125));
        assert_eq!(wall_period(0.25, 1.0).unwrap(), Duration::from_millis(250));
    }

    #[test]
    fn repeats_log_the_first_then_a_count_a_second() {
        let t0 = Instant::now();
        let ms = |n| t0 + Duration::from_millis(n);
        let mut r = Repeats::default();
        assert_eq!(r.note("a", ms(0)), Some(1));
        for i in 1..100 {
            assert_eq!(r.note("a", ms(i)), None);
        }
        // A second later: the 99 counted and this one.
        assert_eq!(r.note("a", ms(1000)), Some(100));
        // Another kind is logged at once; back to the first, too.
        assert_eq!(r.note("b", ms(1001)), Some(1));
        assert_eq!(r.note("a", ms(1002)), Some(1));
        assert_eq!(r.note("a", ms(1003)), None);
    }

    #[test]
    fn wall_period_refuses_bad_scales_naming_them() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e6] {
            let e = wall_period(0.25, bad).unwrap_err().to_string();
            assert!(e.contains("--time-scale"), "{e}");
        }
    }
}
