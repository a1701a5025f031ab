//! The run's own settings and state as it publishes them ([`RunInfo`], service `run_info`),
//! and the fault requests of `vgt inject` it forwards to the rig emulator's input, answered
//! in the same [`RunInfo`].

use crate::children::Process;
use crate::inject::command_of;
use crate::runlog::{self, RigSource};
use controller::control::Outcome;
use controller::judge::Judge;
use rig_emulator::faults::FaultCommand;
use shared_types::transport::{
    monotonic_ns, ContractPublisher, IpcConfig, IpcNode, TransportError,
};
use shared_types::{
    write_text, BusKind, EmulatorFaults, FaultOutcome, FaultRequest, RunInfo, RunJudgement,
    RunState,
};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// What the run is, as its log's metadata and its [`RunInfo`] both state it.
pub struct Settings<'a> {
    pub scenario: &'a str,
    /// The `--scenario` given.
    pub scenario_source: &'a str,
    pub rig: &'a RigSource,
    pub axes: usize,
    /// The rig's control period, s.
    pub period_s: f64,
    pub time_scale: f64,
    pub wall_period: Duration,
    pub baud: u32,
    /// The real bus device; `None`: the rig emulator.
    pub device: Option<&'a str>,
    pub config: &'a IpcConfig,
    pub started_unix_ns: u64,
    /// The run log, absolute.
    pub record: Option<PathBuf>,
    /// The scenario's stated model-vs-truth bound, m (`final_docking.model_gap_m`).
    pub gap_bound_m: Option<f64>,
    /// What the run's truth is (the log's `truth`).
    pub truth: String,
}

impl Settings<'_> {
    /// The bus as text: the device, or the emulator (its pseudo-terminal is known only once
    /// it runs).
    fn bus(&self) -> &str {
        self.device.unwrap_or("the rig emulator (pseudo-terminal)")
    }

    /// The run log's metadata.
    pub fn log_meta(&self) -> runlog::Meta<'_> {
        runlog::Meta {
            writer: "vgt launch",
            scenario: self.scenario,
            scenario_source: self.scenario_source,
            rig: self.rig,
            period_s: self.period_s,
            time_scale: Some(self.time_scale),
            launch: Some(runlog::LaunchMeta {
                baud: self.baud,
                bus: self.bus(),
                prefix: self.config.prefix().as_str(),
                domain: self.config.domain(),
            }),
            started_unix_ns: self.started_unix_ns,
            truth: self.truth.clone(),
        }
    }

    /// The run's info, state `starting`.
    pub fn run_info(&self) -> RunInfo {
        let mut info = RunInfo::new(0, monotonic_ns().unwrap_or(0));
        info.launcher_pid = std::process::id();
        info.axis_count = self.axes as u32;
        info.bus_kind = match self.device {
            None => BusKind::Emulator,
            Some(_) => BusKind::Device,
        }
        .raw();
        info.baud = self.baud;
        info.time_scale = self.time_scale;
        info.period_s = self.period_s;
        info.wall_period_ns = self.wall_period.as_nanos() as u64;
        info.started_unix_ns = self.started_unix_ns;
        write_text(&mut info.scenario, self.scenario);
        if let Some(p) = &self.rig.path {
            write_text(&mut info.rig, &p.display().to_string());
        }
        info.rig_sha256 = self.rig.sha256;
        write_text(&mut info.bus, self.bus());
        if let Some(p) = &self.record {
            write_text(&mut info.record, &p.display().to_string());
        }
        write_text(&mut info.software, &runlog::software());
        if let Some(b) = self.gap_bound_m.filter(|b| b.is_finite() && *b >= 0.0) {
            info.judgement.known |= RunJudgement::GAP_BOUND;
            info.judgement.gap_bound_m = b;
        }
        info
    }
}

/// How long the emulator has to acknowledge a fault command.
const ACK_TIMEOUT: Duration = Duration::from_secs(3);

/// Index of each process's pid in [`RunInfo::pids`].
#[derive(Clone, Copy, Debug)]
pub enum Slot {
    Simulator = 0,
    Supervisor = 1,
    Proxy = 2,
    Emulator = 3,
}

impl Slot {
    /// The slot of a process by its binary's name.
    pub fn of(name: &str) -> Option<Slot> {
        match name {
            "simulator" => Some(Slot::Simulator),
            "supervisor" => Some(Slot::Supervisor),
            "actuator_proxy" => Some(Slot::Proxy),
            "rig_emulator" => Some(Slot::Emulator),
            _ => None,
        }
    }
}

/// A fault command sent to the emulator, waiting for its `ok`.
struct Pending {
    request: FaultRequest,
    command: FaultCommand,
    line: String,
    since: Instant,
}

/// The run's [`RunInfo`] and its publisher.
pub struct RunPublisher {
    pub info: RunInfo,
    publisher: ContractPublisher<RunInfo>,
    pending: VecDeque<Pending>,
    failed: bool,
}

impl RunPublisher {
    /// Opens the run's `run_info` service with `info` (state `starting`).
    pub fn new(node: &IpcNode, info: RunInfo) -> Result<Self, TransportError> {
        Ok(Self {
            info,
            publisher: node.publisher::<RunInfo>()?,
            pending: VecDeque::new(),
            failed: false,
        })
    }

    /// Publishes the current info (the newest step seen in its header). A failure is logged
    /// once: the run goes on without it.
    pub fn publish(&mut self, step: u64) {
        self.info.header.step = step;
        self.info.header.stamp_ns = monotonic_ns().unwrap_or(0);
        if let Err(e) = self.publisher.publish(&self.info) {
            if !self.failed {
                tracing::error!("cannot publish the run's info: {e}");
            }
            self.failed = true;
        }
    }

    /// Sets the run's state.
    pub fn set_state(&mut self, state: RunState) {
        self.info.state = state.raw();
    }

    /// The run judged so far by `judge` (the estimate, the truth, the model-vs-truth gap,
    /// the fastest true speed) and, once it ended, its `outcome` judged by the truth.
    pub fn judged(&mut self, judge: &Judge, outcome: Option<Outcome>) {
        let j = &mut self.info.judgement;
        j.known &= RunJudgement::GAP_BOUND;
        let e = judge.estimate;
        put(
            &mut j.known,
            RunJudgement::ESTIMATE,
            [
                (e.position_m, &mut j.estimate_position_m),
                (e.angle_rad, &mut j.estimate_angle_rad),
            ],
        );
        if let Some(t) = judge.truth {
            put(
                &mut j.known,
                RunJudgement::TRUTH,
                [
                    (t.position_m, &mut j.truth_position_m),
                    (t.angle_rad, &mut j.truth_angle_rad),
                ],
            );
        }
        if let Some(g) = judge.gap {
            let now = judge.step_gap.map_or(0.0, |g| g.position_m);
            put(
                &mut j.known,
                RunJudgement::GAP,
                [
                    (g.position_m, &mut j.gap_position_m),
                    (g.angle_rad, &mut j.gap_angle_rad),
                    (now, &mut j.step_gap_m),
                ],
            );
        }
        if let Some(v) = judge.fastest_true_m_per_s {
            put(
                &mut j.known,
                RunJudgement::TRUE_SPEED,
                [(v, &mut j.fastest_true_m_per_s)],
            );
        }
        write_text(&mut j.outcome, outcome.map_or("", Outcome::as_str));
    }

    /// Records the pid of the process `name` (0: it is gone).
    pub fn set_pid(&mut self, name: &str, pid: u32) {
        if let Some(slot) = Slot::of(name) {
            self.info.pids[slot as usize] = pid;
        }
    }

    fn answer(&mut self, request: &FaultRequest, outcome: FaultOutcome) {
        self.info.faults_injected += 1;
        self.info.last_fault_stamp_ns = request.header.stamp_ns;
        self.info.last_fault_origin_pid = request.origin_pid;
        self.info.last_fault_outcome = outcome.raw();
    }

    /// A `vgt inject` request: checked against the rig, then sent to the emulator's input
    /// (answered when it acknowledges), or refused at once.
    pub fn on_request(
        &mut self,
        request: &FaultRequest,
        emulator: Option<&mut Process>,
        units: usize,
        axes: usize,
    ) {
        let origin = request.origin_pid;
        let refuse = |why: String| {
            tracing::warn!(origin_pid = origin, "fault request refused: {why}");
        };
        let Some(emulator) = emulator else {
            refuse("this run drives real hardware, not the rig emulator".into());
            self.answer(request, FaultOutcome::Refused);
            return;
        };
        let command =
            match command_of(request).and_then(|c| c.check_targets(units, axes).map(|_| c)) {
                Ok(c) => c,
                Err(e) => {
                    refuse(e);
                    self.answer(request, FaultOutcome::Refused);
                    return;
                }
            };
        let line = command.to_string();
        if let Err(e) = emulator.send_line(&line) {
            refuse(format!("cannot write to the rig emulator: {e}"));
            self.answer(request, FaultOutcome::Unanswered);
            return;
        }
        self.pending.push_back(Pending {
            request: *request,
            command,
            line,
            since: Instant::now(),
        });
    }

    /// A line of the emulator's output: the acknowledgement of the oldest pending command.
    pub fn on_emulator_line(&mut self, line: &str) {
        let Some(acked) = line.strip_prefix("rig_emulator: ok ") else {
            return;
        };
        let Some(i) = self.pending.iter().position(|p| p.line == acked.trim()) else {
            return;
        };
        let Some(p) = self.pending.remove(i) else {
            return;
        };
        apply(&mut self.info.faults, p.command);
        tracing::warn!(
            origin_pid = p.request.origin_pid,
            "fault injected into the rig emulator: {} (vgt inject)",
            p.line
        );
        self.answer(&p.request, FaultOutcome::Applied);
    }

    /// Pending commands the emulator did not acknowledge in time.
    pub fn expire(&mut self) {
        while let Some(p) = self.pending.front() {
            if p.since.elapsed() < ACK_TIMEOUT {
                break;
            }
            let request = p.request;
            tracing::warn!(
                "the rig emulator did not acknowledge the fault command `{}`",
                p.line
            );
            self.pending.pop_front();
            self.answer(&request, FaultOutcome::Unanswered);
        }
    }
}

/// Sets the figures of `bit` and marks them known, when the contract can carry them all
/// (finite, not negative); else they stay unknown.
fn put<const N: usize>(known: &mut u32, bit: u32, figures: [(f64, &mut f64); N]) {
    if figures.iter().all(|(v, _)| v.is_finite() && *v >= 0.0) {
        *known |= bit;
        for (v, field) in figures {
            *field = v;
        }
    }
}

/// The faults in force after `command`.
fn apply(f: &mut EmulatorFaults, command: FaultCommand) {
    let bit = |on: bool, mask: u64, set: &mut u64| {
        if on {
            *set |= mask;
        } else {
            *set &= !mask;
        }
    };
    match command {
        FaultCommand::CrcRate(r) => f.crc_rate = r,
        FaultCommand::NoiseRate(r) => f.noise_rate = r,
        FaultCommand::DropRate(r) => f.drop_rate = r,
        FaultCommand::Late { rate, delay_s } => {
            f.late_rate = rate;
            f.late_delay_s = delay_s;
        }
        FaultCommand::Silent { unit, on } => {
            let mut units = u64::from(f.silent_units);
            bit(on, 1 << (unit - 1), &mut units);
            f.silent_units = units as u32;
        }
        FaultCommand::Stuck { axis, on } => bit(on, 1 << axis, &mut f.stuck_axes),
        FaultCommand::Clear => {
            *f = EmulatorFaults {
                late_delay_s: f.late_delay_s,
                ..EmulatorFaults::default()
            }
        }
        // One-shot: nothing stays in force.
        FaultCommand::Alarm { .. }
        | FaultCommand::Glitch { .. }
        | FaultCommand::Reboot { .. }
        | FaultCommand::Garbage { .. }
        | FaultCommand::Status
        | FaultCommand::Quit => {}
    }
}
