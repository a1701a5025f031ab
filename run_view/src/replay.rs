//! A recorded run published back onto a run's services, so the monitor, the Python
//! subscriber or any iceoryx2 client can watch a past run as if it were live.
//!
//! This module owns the reconstruction of the contract's payloads from a log row (what the
//! log does not carry is filled in so that every sample passes the contract's `validate`)
//! and the pacing: row i goes out `(t_s[i] - t_s[0]) / speed` after the start, wall clock.
//! For row i (step k = its time over the period):
//! - `actuator_state` (step k): the lengths; axes `enabled` and `moving` or `in_position`;
//!   bus counters 0 (the log does not record them);
//! - `joint_rates` (step k + 1, from step k): the rates, the stage (`docked` on the last row
//!   if the log's metadata says the run docked), the predicted lengths `l + r T`, the task
//!   error as (position error, 0, 0, angle error, 0) (the log keeps only the two norms),
//!   σ_min and manipulability as recorded (`f64::MAX` for σ where not computed, as the
//!   simulator publishes it, 0 for a manipulability not computed);
//! - `verdict` (step k + 1): the `verdict` column if the log has one, else approved; its
//!   reasons from the `reasons` column (names separated by `|`, `;`, `+` or spaces, or the
//!   bits as a number), else `latched` for a verdict that must give a reason;
//! - `supervisor_status` (step k + 1): the mode the verdict implies (running, holding,
//!   emergency stop), counters summed over the replayed verdicts;
//! - `ground_truth` (step k): the recorded nodes.
//!
//! Between rows every publisher sends a keep-alive notification once a period, so a
//! listener with the run's deadline (2 periods of `limits.period_s / speed`) does not count
//! a log written with `--every n` as silent.

use crate::log::{LogError, RunLog, Verdict as LoggedVerdict};
use crate::RigLimits;
use shared_types::transport::{
    iceoryx2, monotonic_ns, CleanupScope, ContractPublisher, IpcConfig, IpcNode, TransportError,
};
use shared_types::{
    ActuatorState, AxisStatus, GroundTruth, JointRates, Prefix, Reasons, ScenarioStage,
    SupervisorMode, SupervisorStatus, Verdict, VerdictKind, MAX_AXES, MAX_BAYS,
};
use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

/// The prefix a replay publishes under unless told otherwise: never a live run's.
pub const DEFAULT_PREFIX: &str = "replay";

/// Why a replay stopped short.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The log is broken (bad input).
    #[error(transparent)]
    Log(#[from] LogError),
    /// The speed is not a positive number (bad input).
    #[error("--speed must be a positive number, got {0}")]
    Speed(f64),
    /// The log's truss does not fit the contract (bad input).
    #[error("the log has {0} bays; the contract carries at most {MAX_BAYS}")]
    TooManyBays(usize),
    /// The prefix, domain or period was refused (bad input), or the services could not be
    /// opened or written.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A row could not be turned into valid payloads.
    #[error("row {row}: {what}")]
    Row {
        /// The data row, from 1.
        row: usize,
        /// What went wrong.
        what: String,
    },
    /// Standard output could not be written.
    #[error("cannot write to standard output: {0}")]
    Output(#[from] std::io::Error),
}

impl ReplayError {
    /// Whether the error is the input's fault (exit status 2).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            ReplayError::Log(_)
                | ReplayError::Speed(_)
                | ReplayError::TooManyBays(_)
                | ReplayError::Transport(TransportError::Prefix(_) | TransportError::Name { .. })
        )
    }
}

/// How to replay.
#[derive(Clone, Debug)]
pub struct ReplayOptions {
    /// How many times faster than recorded (1: the recorded pace).
    pub speed: f64,
    /// Run prefix (default [`DEFAULT_PREFIX`]).
    pub prefix: Option<String>,
    /// iceoryx2 domain (default: `$VGT_IPC_DOMAIN` or iceoryx2's own).
    pub domain: Option<String>,
    /// The rig's limits (its control period sets the step numbers and the deadlines).
    pub limits: RigLimits,
}

/// What a replay did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Replayed {
    /// Rows published.
    pub rows: usize,
    /// Whether it stopped early on SIGINT/SIGTERM.
    pub interrupted: bool,
}

/// Reads the log and publishes it; progress lines go to `out`.
pub fn run(
    path: &Path,
    opts: &ReplayOptions,
    out: &mut impl Write,
) -> Result<Replayed, ReplayError> {
    if !(opts.speed.is_finite() && opts.speed > 0.0) {
        return Err(ReplayError::Speed(opts.speed));
    }
    let log = RunLog::load(path)?;
    if log.bays > MAX_BAYS {
        return Err(ReplayError::TooManyBays(log.bays));
    }
    let period = opts.limits.period_s;
    if !(period.is_finite() && period > 0.0) {
        return Err(ReplayError::Row {
            row: 0,
            what: format!("the rig's control period {period} s is not positive"),
        });
    }
    let wall_period = Duration::from_secs_f64(period / opts.speed);
    let prefix = opts.prefix.as_deref().unwrap_or(DEFAULT_PREFIX);
    // iceoryx2's own warnings (a late port event) would write over the screen and the
    // progress lines: errors only from here on.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let config = IpcConfig::from_args(Some(prefix), opts.domain.as_deref(), wall_period)?;
    let node = IpcNode::create(&config, "replay")?;
    node.remove_dead_nodes(CleanupScope::Prefix(config.prefix()))?;
    let mut p = Publishers {
        states: node.publisher()?,
        rates: node.publisher()?,
        verdicts: node.publisher()?,
        status: node.publisher()?,
        truth: node.publisher()?,
    };
    writeln!(
        out,
        "replaying {}: {} rows, {} bays, on prefix {}{} (period {} ns wall, speed {})",
        path.display(),
        log.rows(),
        log.bays,
        Prefix::as_str(config.prefix()),
        config
            .domain()
            .map(|d| format!(", domain {d}"))
            .unwrap_or_default(),
        wall_period.as_nanos(),
        opts.speed
    )?;
    out.flush()?;
    let mut rebuild = Rebuild::new(&log, period);
    let start = Instant::now();
    let t0 = log.t_s[0];
    for row in 0..log.rows() {
        let due = start + Duration::from_secs_f64(((log.t_s[row] - t0) / opts.speed).max(0.0));
        // Keep-alives once a period until the row is due; stop on SIGINT/SIGTERM.
        loop {
            let now = Instant::now();
            if now >= due {
                break;
            }
            if node.node().wait((due - now).min(wall_period)).is_err() {
                writeln!(out, "replay interrupted after {row} rows")?;
                return Ok(Replayed {
                    rows: row,
                    interrupted: true,
                });
            }
            if Instant::now() < due {
                p.heartbeat()?;
            }
        }
        let stamp = monotonic_ns()?;
        let samples = rebuild
            .row(row, stamp)
            .map_err(|what| ReplayError::Row { row: row + 1, what })?;
        p.publish(&samples)?;
        if row == 0 || (row + 1) % 100 == 0 {
            writeln!(
                out,
                "step {} published (row {})",
                samples.state.header.step,
                row + 1
            )?;
            out.flush()?;
        }
    }
    writeln!(out, "replay finished: {} rows published", log.rows())?;
    out.flush()?;
    Ok(Replayed {
        rows: log.rows(),
        interrupted: false,
    })
}

struct Publishers {
    states: ContractPublisher<ActuatorState>,
    rates: ContractPublisher<JointRates>,
    verdicts: ContractPublisher<Verdict>,
    status: ContractPublisher<SupervisorStatus>,
    truth: ContractPublisher<GroundTruth>,
}

impl Publishers {
    fn publish(&mut self, s: &Samples) -> Result<(), TransportError> {
        self.states.publish(&s.state)?;
        let mut rates = s.rates;
        rates.header.sequence = 0;
        let sent = self.rates.publish(&rates)?;
        let mut verdict = s.verdict;
        verdict.command_sequence = sent.sequence;
        self.verdicts.publish(&verdict)?;
        self.status.publish(&s.status)?;
        self.truth.publish(&s.truth)?;
        Ok(())
    }

    fn heartbeat(&mut self) -> Result<(), TransportError> {
        self.states.heartbeat()?;
        self.rates.heartbeat()?;
        self.verdicts.heartbeat()?;
        self.status.heartbeat()?;
        self.truth.heartbeat()?;
        Ok(())
    }
}

/// The payloads of one row.
#[derive(Clone, Copy, Debug)]
pub struct Samples {
    /// `actuator_state`.
    pub state: ActuatorState,
    /// `joint_rates`.
    pub rates: JointRates,
    /// `verdict`.
    pub verdict: Verdict,
    /// `supervisor_status`.
    pub status: SupervisorStatus,
    /// `ground_truth`.
    pub truth: GroundTruth,
}

/// Turns rows into payloads, keeping the supervisor's counters.
pub struct Rebuild<'a> {
    log: &'a RunLog,
    period_s: f64,
    status: SupervisorStatus,
    docked: bool,
}

/// Reads a `reasons` cell.
pub fn parse_reasons(text: &str) -> Option<Reasons> {
    let t = text.trim();
    if t.is_empty() || t.eq_ignore_ascii_case("none") {
        return Some(Reasons::EMPTY);
    }
    if let Ok(bits) = t.parse::<u32>() {
        return Reasons::from_raw(bits).ok();
    }
    let mut r = Reasons::EMPTY;
    for name in t.split(['|', ';', '+', ' ']).filter(|n| !n.is_empty()) {
        let (bit, _) = Reasons::NAMED
            .iter()
            .find(|(_, n)| n.eq_ignore_ascii_case(name))?;
        r |= *bit;
    }
    Some(r)
}

impl<'a> Rebuild<'a> {
    /// A reconstruction of `log` at control period `period_s`.
    pub fn new(log: &'a RunLog, period_s: f64) -> Self {
        Rebuild {
            log,
            period_s,
            status: SupervisorStatus::new(0, 0, SupervisorMode::Starting),
            docked: crate::report::analysis::docked(log) == Some(true),
        }
    }

    /// The payloads of `row`, stamped `stamp_ns`; every one passes `validate`.
    pub fn row(&mut self, row: usize, stamp_ns: u64) -> Result<Samples, String> {
        let log = self.log;
        let n = log.axes();
        if n > MAX_AXES {
            return Err(format!("{n} axes, more than the contract's {MAX_AXES}"));
        }
        let steps = ((log.t_s[row] - log.t_s[0]) / self.period_s).round();
        let k = if steps.is_finite() && steps >= 0.0 {
            steps as u64
        } else {
            row as u64
        };
        let axes = n as u32;
        let lengths = &log.lengths_m[row];
        let rates = &log.rates_m_per_s[row];

        let mut state = ActuatorState::new(k, stamp_ns, axes);
        for i in 0..n {
            state.lengths_m[i] = lengths[i];
            let motion = if rates[i] != 0.0 {
                AxisStatus::MOVING
            } else {
                AxisStatus::IN_POSITION
            };
            state.axis_status[i] = (AxisStatus::ENABLED | motion).bits();
        }

        let mut cmd = JointRates::new(k + 1, stamp_ns, axes);
        cmd.source_step = k;
        cmd.period_s = self.period_s;
        let last = row + 1 == log.rows();
        cmd.stage = match ScenarioStage::try_from(u32::from(log.stage[row])) {
            _ if last && self.docked => ScenarioStage::Docked,
            Ok(stage) => stage,
            Err(_) => ScenarioStage::Docking,
        }
        .raw();
        for i in 0..n {
            cmd.rates_mps[i] = rates[i];
            let p = lengths[i] + rates[i] * self.period_s;
            cmd.predicted_lengths_m[i] = if p > 0.0 { p } else { lengths[i] };
        }
        let finite_or = |x: f64, v: f64| if x.is_finite() { x } else { v };
        cmd.task_error = [
            finite_or(log.pos_err_m[row], 0.0),
            0.0,
            0.0,
            finite_or(log.angle_err_rad[row], 0.0),
            0.0,
        ];
        let non_negative = |x: f64, v: f64| if x.is_finite() && x >= 0.0 { x } else { v };
        cmd.sigma_min_task = non_negative(log.sigma_min[row], f64::MAX);
        cmd.sigma_min_jd = log
            .sigma_min_fixed
            .as_ref()
            .map_or(f64::MAX, |v| non_negative(v[row], f64::MAX));
        cmd.manipulability = log
            .manipulability
            .as_ref()
            .map_or(0.0, |v| non_negative(v[row], 0.0));

        let logged = log
            .verdicts
            .as_ref()
            .and_then(|v| v[row])
            .unwrap_or(LoggedVerdict::Approved);
        let recorded = log
            .reasons
            .as_ref()
            .and_then(|r| parse_reasons(&r[row]))
            .unwrap_or(Reasons::EMPTY);
        let (kind, scale) = match logged {
            LoggedVerdict::Approved => (VerdictKind::Approved, 1.0),
            LoggedVerdict::Scaled => {
                let s = log.speed_scale.as_ref().map_or(0.5, |v| v[row]);
                (
                    VerdictKind::Scaled,
                    if s > 0.0 && s < 1.0 { s } else { 0.5 },
                )
            }
            LoggedVerdict::Held => (VerdictKind::Held, 0.0),
            LoggedVerdict::EmergencyStop => (VerdictKind::EmergencyStop, 0.0),
        };
        let reasons = match kind {
            VerdictKind::Approved => Reasons::EMPTY,
            _ if recorded.is_empty() => Reasons::LATCHED,
            _ => recorded,
        };
        let mut verdict = Verdict::new(k + 1, stamp_ns, axes, kind, reasons);
        verdict.scale = scale;
        if scale > 0.0 {
            for (v, r) in verdict.rates_mps.iter_mut().zip(rates) {
                *v = r * scale;
            }
        }

        let s = &mut self.status;
        s.header.step = k + 1;
        s.header.stamp_ns = stamp_ns;
        s.commands_checked += 1;
        s.last_reasons = reasons.bits();
        let mode = match kind {
            VerdictKind::Approved => {
                s.approved += 1;
                SupervisorMode::Running
            }
            VerdictKind::Scaled => {
                s.scaled += 1;
                SupervisorMode::Running
            }
            VerdictKind::Held => {
                s.held += 1;
                SupervisorMode::Holding
            }
            VerdictKind::EmergencyStop => {
                s.emergency_stops += 1;
                SupervisorMode::EmergencyStop
            }
        };
        // The log tells what the supervisor decided on every step: a row after an emergency
        // stop that was approved again came after a reset, which cleared the latch.
        s.latched_faults = if kind == VerdictKind::EmergencyStop {
            reasons.bits()
        } else {
            0
        };
        s.mode = mode.raw();
        let status = *s;

        let nodes = &log.nodes_m[row];
        let mut truth = GroundTruth::new(k, stamp_ns, nodes.len() as u32);
        truth.time_s = log.t_s[row].max(0.0);
        for (slot, p) in truth.nodes_m.iter_mut().zip(nodes) {
            *slot = *p;
        }
        let samples = Samples {
            state,
            rates: cmd,
            verdict,
            status,
            truth,
        };
        use shared_types::Payload;
        samples.state.validate().map_err(|e| e.to_string())?;
        samples.rates.validate().map_err(|e| e.to_string())?;
        samples.verdict.validate().map_err(|e| e.to_string())?;
        samples.status.validate().map_err(|e| e.to_string())?;
        samples.truth.validate().map_err(|e| e.to_string())?;
        Ok(samples)
    }
}
