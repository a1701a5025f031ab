//! `vgt status`, `vgt reset` and `vgt estop`: a live run seen, its latched faults cleared, an
//! emergency stop latched, from another terminal, each reporting the outcome.
//!
//! They join the run as an [`Observer`]: their node only opens the run's services and states
//! no deadline, so they need no flag that must match the run (period, time scale, rig): the
//! period comes from the services' own deadline, the rest from the launcher's `RunInfo`.

use crate::inject::poll;
use crate::launch::lock::{last_run, TOOL_ROLE};
use crate::runlog::{hex, utc};
use serde_json::{json, Value};
use shared_types::transport::{
    monotonic_ns, CleanupScope, ContractPublisher, ContractSubscriber, IpcConfig, IpcNode, Liveness,
};
use shared_types::{
    ActuatorState, AxisStatus, BusKind, Control, ControlCommand, JointRates, Payload, Reasons,
    RunInfo, RunJudgement, ServiceId, SupervisorMode, SupervisorStatus, DEADLINE_PERIODS,
};
use std::process::ExitCode;
use std::time::Duration;

/// A tool's membership in a run: a node that opens the run's services, never creates one.
pub struct Observer {
    node: IpcNode,
    run_info: Option<ContractSubscriber<RunInfo>>,
}

/// How long a tool waits for a sample of a service published once per period, at least.
const PATIENCE: Duration = Duration::from_millis(1500);

impl Observer {
    /// Joins the run `run` as the tool `kind` (node `{prefix}/vgt-{kind}-{pid}`).
    pub fn open(run: &startup::RunId, kind: &str) -> Result<Self, String> {
        // An observer states no deadline: this period is never used.
        let config = IpcConfig::from_args(
            run.prefix.as_deref(),
            run.domain.as_deref(),
            Duration::from_secs(1),
        )
        .map_err(|e| e.to_string())?
        .observer();
        let node = IpcNode::create(
            &config,
            &format!("{TOOL_ROLE}{kind}-{}", std::process::id()),
        )
        .map_err(|e| e.to_string())?;
        let run_info = optional(node.subscriber::<RunInfo>())?;
        Ok(Self { node, run_info })
    }

    /// The node.
    pub fn node(&self) -> &IpcNode {
        &self.node
    }

    /// `P (domain D)`.
    pub fn describe(&self) -> String {
        let c = self.node.config();
        format!(
            "{} (domain {})",
            c.prefix(),
            c.domain().unwrap_or("iceoryx2 default")
        )
    }

    /// The launcher's run info, if a launcher publishes one.
    pub fn run_info(&self) -> Result<Option<RunInfo>, String> {
        self.wait_run_info(PATIENCE, |_| true)
    }

    /// The first run info for which `done` holds, within `timeout`.
    pub fn wait_run_info(
        &self,
        timeout: Duration,
        mut done: impl FnMut(&RunInfo) -> bool,
    ) -> Result<Option<RunInfo>, String> {
        let Some(sub) = &self.run_info else {
            return Ok(None);
        };
        Ok(poll(timeout, || latest(sub).filter(|i| done(i))))
    }

    /// The run's wall-clock period, read from the deadline of its supervisor's status service
    /// (`None`: no such service).
    pub fn period(&self) -> Result<Option<Duration>, String> {
        let listener = optional(self.node.listener(ServiceId::SupervisorStatus))?;
        Ok(listener
            .and_then(|l| l.deadline())
            .map(|d| d / DEADLINE_PERIODS))
    }

    /// A subscriber of `T`, `None` when the run has no such service.
    pub fn subscriber<T: Payload>(&self) -> Result<Option<ContractSubscriber<T>>, String> {
        optional(self.node.subscriber::<T>())
    }

    /// The run's processes: name, pid, alive.
    pub fn processes(&self) -> Result<Vec<(String, Option<i32>, bool)>, String> {
        let c = self.node.config();
        let nodes = self
            .node
            .list_nodes(CleanupScope::Prefix(c.prefix()))
            .map_err(|e| e.to_string())?;
        Ok(nodes
            .into_iter()
            .filter_map(|n| {
                let name = n.name?;
                let role = name
                    .strip_prefix(c.prefix().as_str())?
                    .trim_start_matches('/');
                (!role.starts_with(TOOL_ROLE))
                    .then(|| (role.to_string(), n.pid, n.liveness == Liveness::Alive))
            })
            .collect())
    }
}

/// `Ok(None)` for a service the run does not have.
fn optional<T>(r: Result<T, shared_types::transport::TransportError>) -> Result<Option<T>, String> {
    match r {
        Ok(v) => Ok(Some(v)),
        Err(e) if e.service_missing() => Ok(None),
        Err(e) => Err(e.to_string()),
    }
}

/// The newest valid sample pending, if any (invalid ones are skipped).
fn latest<T: Payload>(sub: &ContractSubscriber<T>) -> Option<T> {
    let mut last = None;
    loop {
        match sub.receive() {
            Ok(Some(s)) => last = Some(*s.payload()),
            Ok(None) => return last,
            Err(_) => {}
        }
    }
}

/// Everything `vgt status` shows.
struct Snapshot {
    processes: Vec<(String, Option<i32>, bool)>,
    run: Option<RunInfo>,
    period: Option<Duration>,
    supervisor: Option<SupervisorStatus>,
    state: Option<ActuatorState>,
    rates: Option<JointRates>,
}

impl Snapshot {
    fn take(obs: &Observer) -> Result<Self, String> {
        let processes = obs.processes()?;
        let supervisor = obs.subscriber::<SupervisorStatus>()?;
        let states = obs.subscriber::<ActuatorState>()?;
        let rates = obs.subscriber::<JointRates>()?;
        let period = obs.period()?;
        let wait = period.map_or(PATIENCE, |p| PATIENCE.max(4 * p));
        let mut snap = Self {
            processes,
            run: None,
            period,
            supervisor: None,
            state: None,
            rates: None,
        };
        // Late joiners get the newest sample of services with history at the publisher's
        // next sample; the commands (no history) come once per period.
        poll(wait, || {
            snap.run = obs.run_info.as_ref().and_then(latest).or(snap.run);
            snap.supervisor = supervisor.as_ref().and_then(latest).or(snap.supervisor);
            snap.state = states.as_ref().and_then(latest).or(snap.state);
            snap.rates = rates.as_ref().and_then(latest).or(snap.rates);
            let got = |present: bool, have: bool| !present || have;
            (got(obs.run_info.is_some(), snap.run.is_some())
                && got(supervisor.is_some(), snap.supervisor.is_some())
                && got(states.is_some(), snap.state.is_some())
                && got(rates.is_some(), snap.rates.is_some()))
            .then_some(())
        });
        Ok(snap)
    }

    fn alive(&self) -> usize {
        self.processes.iter().filter(|p| p.2).count()
    }

    fn json(&self, obs: &Observer) -> Value {
        let c = obs.node().config();
        let run = self.run.map(|i| {
            json!({
                "state": i.state().map_or("?", |s| s.as_str()),
                "launcher_pid": i.launcher_pid,
                "started_utc": utc(i.started_unix_ns),
                "scenario": i.scenario().unwrap_or("?"),
                "rig": i.rig().ok().filter(|r| !r.is_empty()),
                "rig_sha256": hex(&i.rig_sha256),
                "bus_kind": i.bus_kind().map_or("?", |b| b.as_str()),
                "bus": i.bus().unwrap_or("?"),
                "baud": i.baud,
                "time_scale": i.time_scale,
                "period_s": i.period_s,
                "wall_period_s": i.wall_period_ns as f64 * 1e-9,
                "record": i.record().ok().filter(|r| !r.is_empty()),
                "software": i.software().unwrap_or("?"),
                "pids": {
                    "simulator": i.pids[0], "supervisor": i.pids[1],
                    "actuator_proxy": i.pids[2], "rig_emulator": i.pids[3],
                },
                "simulator_restarts": i.simulator_restarts,
                "supervisor_restarts": i.supervisor_restarts,
                "proxy_restarts": i.proxy_restarts,
                "faults_in_force": faults_in_force(&i),
                "faults_injected": i.faults_injected,
                "last_fault_outcome": i.last_fault_outcome().ok().flatten().map(|o| o.as_str()),
                "judgement": judgement_json(&i.judgement),
            })
        });
        json!({
            "prefix": c.prefix().as_str(),
            "domain": c.domain(),
            "processes": self.processes.iter().map(|(n, pid, alive)| json!({
                "name": n, "pid": pid, "alive": alive,
            })).collect::<Vec<_>>(),
            "wall_period_s": self.period.map(|p| p.as_secs_f64()),
            "run": run,
            "supervisor": self.supervisor.map(|s| json!({
                "mode": s.mode().map_or("?", |m| m.as_str()),
                "step": s.header.step,
                "latched_faults": s.latched_faults().map_or("?".into(), |r| r.to_string()),
                "proxy_latched": s.proxy_latched().map_or("?".into(), |r| r.to_string()),
                "last_reasons": s.last_reasons().map_or("?".into(), |r| r.to_string()),
                "commands_checked": s.commands_checked,
                "approved": s.approved,
                "scaled": s.scaled,
                "held": s.held,
                "emergency_stops": s.emergency_stops,
                "missed_deadlines_simulator": s.missed_deadlines_simulator,
                "missed_deadlines_proxy": s.missed_deadlines_proxy,
                "contract_violations": s.contract_violations,
                "resets": s.resets,
                "foreign_samples": s.foreign_samples,
                "proxy_foreign_verdicts": s.proxy_foreign_verdicts,
            })),
            "actuators": self.state.map(|s| json!({
                "step": s.header.step,
                "lengths_m": s.lengths(),
                "crc_errors": s.bus.crc_errors,
                "timeouts": s.bus.timeouts,
                "retries": s.bus.retries,
            })),
            "simulator": self.rates.map(|r| json!({
                "step": r.header.step,
                "stage": r.stage().map_or("?", |s| s.as_str()),
                "docking_error_m": docking_error_m(&r),
                "sigma_min": r.sigma_min_task,
            })),
        })
    }

    fn print(&self, obs: &Observer) {
        if self.processes.is_empty() && self.run.is_none() {
            println!("run {}: no process", obs.describe());
            return;
        }
        match &self.run {
            Some(i) => {
                println!(
                    "run {}: {}, launched by vgt launch (pid {}) at {}",
                    obs.describe(),
                    i.state().map_or("?", |s| s.as_str()),
                    i.launcher_pid,
                    utc(i.started_unix_ns)
                );
                println!(
                    "  scenario {}, rig {} (sha256 {})",
                    i.scenario().unwrap_or("?"),
                    i.rig()
                        .ok()
                        .filter(|r| !r.is_empty())
                        .unwrap_or("embedded paper rig"),
                    hex(&i.rig_sha256)
                );
                let bus = match i.bus_kind() {
                    Ok(BusKind::Emulator) => "the rig emulator on",
                    _ => "real drives on",
                };
                println!("  bus: {bus} {} at {} baud", i.bus().unwrap_or("?"), i.baud);
                println!(
                    "  time scale {}, period {} s ({:.2} ms wall)",
                    i.time_scale,
                    i.period_s,
                    i.wall_period_ns as f64 * 1e-6
                );
                if let Ok(r) = i.record() {
                    if !r.is_empty() {
                        println!("  run log {r}");
                    }
                }
            }
            None => {
                println!(
                    "run {}: not started by vgt launch (no run info published)",
                    obs.describe()
                );
                if let Some(p) = self.period {
                    println!(
                        "  period {:.2} ms wall (from the services' deadline)",
                        p.as_secs_f64() * 1e3
                    );
                }
            }
        }
        for (name, pid, alive) in &self.processes {
            println!(
                "  process {name} (pid {}): {}",
                pid.map_or("?".into(), |p| p.to_string()),
                if *alive {
                    "running"
                } else {
                    "dead (stale resources; the next launch removes them)"
                }
            );
        }
        if let Some(s) = &self.supervisor {
            println!(
                "  supervisor: mode {}, step {}, latched faults {}, last reasons [{}]",
                s.mode().map_or("?".into(), |m| m.to_string()),
                s.header.step,
                latches(s),
                s.last_reasons().map_or("?".into(), |r| r.to_string()),
            );
            println!("  supervisor counts: {}", counters(s));
        } else {
            println!("  supervisor: no status published");
        }
        if let Some(s) = &self.state {
            println!(
                "  actuators: step {}, lengths {:?} m; bus: {} CRC errors, {} timeouts, {} retries",
                s.header.step,
                s.lengths()
                    .iter()
                    .map(|l| (l * 1e4).round() / 1e4)
                    .collect::<Vec<_>>(),
                s.bus.crc_errors,
                s.bus.timeouts,
                s.bus.retries
            );
        }
        if let Some(r) = &self.rates {
            println!(
                "  simulator: stage {}, docking error {:.2} mm, sigma_min {:.3e}",
                r.stage().map_or("?".into(), |s| s.to_string()),
                docking_error_m(r) * 1e3,
                r.sigma_min_task
            );
        }
        if let Some(i) = &self.run {
            if i.bus_kind() == Ok(BusKind::Emulator) {
                let last = i
                    .last_fault_outcome()
                    .ok()
                    .flatten()
                    .map_or(String::new(), |o| {
                        format!(" (last {o}, from pid {})", i.last_fault_origin_pid)
                    });
                println!(
                    "  emulator faults in force: {}; {} requests{last}",
                    faults_in_force(i).join(", "),
                    i.faults_injected
                );
            }
            println!(
                "  restarts: simulator {}, supervisor {}, actuator proxy {}",
                i.simulator_restarts, i.supervisor_restarts, i.proxy_restarts
            );
            for line in judgement_lines(&i.judgement) {
                println!("  {line}");
            }
        }
    }
}

/// The run's judgement by the truth as JSON: each figure `null` while unknown; `outcome`
/// `null` while the run goes on.
fn judgement_json(j: &RunJudgement) -> Value {
    let known = |bit: u32, v: f64| j.has(bit).then_some(v);
    json!({
        "outcome": j.outcome().ok().filter(|o| !o.is_empty()),
        "estimate": j.has(RunJudgement::ESTIMATE).then(|| json!({
            "position_m": j.estimate_position_m,
            "angle_rad": j.estimate_angle_rad,
        })),
        "truth": j.has(RunJudgement::TRUTH).then(|| json!({
            "position_m": j.truth_position_m,
            "angle_rad": j.truth_angle_rad,
        })),
        "model_gap": j.has(RunJudgement::GAP).then(|| json!({
            "largest_position_m": j.gap_position_m,
            "largest_angle_rad": j.gap_angle_rad,
            "now_m": j.step_gap_m,
        })),
        "fastest_true_m_per_s": known(RunJudgement::TRUE_SPEED, j.fastest_true_m_per_s),
        "model_gap_bound_m": known(RunJudgement::GAP_BOUND, j.gap_bound_m),
    })
}

/// The run's judgement by the truth as the status prints it.
fn judgement_lines(j: &RunJudgement) -> Vec<String> {
    let errors = |p: f64, a: f64| format!("{:.3} mm, {:.4} deg", p * 1e3, a.to_degrees());
    let mut lines = Vec::new();
    if let Ok(o) = j.outcome() {
        if !o.is_empty() {
            lines.push(format!(
                "outcome (judged by the truth where there is one): {o}"
            ));
        }
    }
    let estimate = j
        .has(RunJudgement::ESTIMATE)
        .then(|| errors(j.estimate_position_m, j.estimate_angle_rad));
    let truth = if j.has(RunJudgement::TRUTH) {
        errors(j.truth_position_m, j.truth_angle_rad)
    } else {
        "none (real drives)".into()
    };
    if let Some(e) = estimate {
        lines.push(format!("docking error: estimate {e}; truth {truth}"));
    }
    if j.has(RunJudgement::GAP) {
        lines.push(format!(
            "model vs truth: docking plane {:.4} mm apart now, {:.4} mm ({:.4} deg) at most",
            j.step_gap_m * 1e3,
            j.gap_position_m * 1e3,
            j.gap_angle_rad.to_degrees()
        ));
    } else if j.has(RunJudgement::GAP_BOUND) {
        lines.push(format!(
            "model vs truth: no truth; the scenario's gap measured on the rig emulator is {:.3} mm",
            j.gap_bound_m * 1e3
        ));
    }
    if j.has(RunJudgement::TRUE_SPEED) {
        lines.push(format!(
            "fastest actuator in the truth: {:.3} mm/s (per control step)",
            j.fastest_true_m_per_s * 1e3
        ));
    }
    lines
}

/// The supervisor's counters as one phrase (`vgt status` and the launch summary).
pub fn counters(s: &SupervisorStatus) -> String {
    format!(
        "{} commands checked: {} approved, {} scaled, {} held, {} emergency stops, {} resets; missed deadlines: simulator {}, proxy {}; {} contract violations; foreign samples refused: {} by the supervisor, {} verdicts by the proxy",
        s.commands_checked,
        s.approved,
        s.scaled,
        s.held,
        s.emergency_stops,
        s.resets,
        s.missed_deadlines_simulator,
        s.missed_deadlines_proxy,
        s.contract_violations,
        s.foreign_samples,
        s.proxy_foreign_verdicts
    )
}

/// Every latch of the run with its reasons, and which of them the proxy holds: `none`, or
/// `[bus_fault] (the proxy's: [bus_fault])`.
pub fn latches(s: &SupervisorStatus) -> String {
    let all = s.latched_faults().unwrap_or(Reasons::CONTRACT_VIOLATION);
    if all.is_empty() {
        return "none".into();
    }
    match s.proxy_latched() {
        Ok(p) if !p.is_empty() => format!("[{all}] (the proxy's: [{p}])"),
        _ => format!("[{all}]"),
    }
}

/// The docking plane's distance to its port, as the simulator's model sees it.
fn docking_error_m(r: &JointRates) -> f64 {
    let e = r.task_error;
    (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
}

/// The emulator faults in force, in the fault language (`none` when there is none).
fn faults_in_force(i: &RunInfo) -> Vec<String> {
    let f = &i.faults;
    let mut out = Vec::new();
    for (name, rate) in [
        ("crc", f.crc_rate),
        ("noise", f.noise_rate),
        ("drop", f.drop_rate),
    ] {
        if rate > 0.0 {
            out.push(format!("{name} {rate}"));
        }
    }
    if f.late_rate > 0.0 {
        out.push(format!("late {} {}", f.late_rate, f.late_delay_s));
    }
    for u in 0..32 {
        if f.silent_units & (1 << u) != 0 {
            out.push(format!("silent {}", u + 1));
        }
    }
    for a in 0..64 {
        if f.stuck_axes & (1 << a) != 0 {
            out.push(format!("stuck {a}"));
        }
    }
    if out.is_empty() {
        out.push("none".into());
    }
    out
}

/// Prints the run's settings, processes, supervisor, actuators and simulator (as JSON with
/// `json`), once or (with `watch`) once a second until Ctrl-C. Exit 1 when no process of the
/// run is alive.
pub fn status(run: &startup::RunId, json_out: bool, watch: bool) -> Result<ExitCode, String> {
    let obs = Observer::open(run, "status")?;
    loop {
        let snap = Snapshot::take(&obs)?;
        // A run whose processes are gone is told from one that never started by what its
        // launcher left on ending.
        let last = (snap.alive() == 0)
            .then(|| last_run(obs.node().config()))
            .flatten();
        if json_out {
            let mut v = snap.json(&obs);
            v["last_run"] = last.as_ref().map_or(Value::Null, |line| json!(line));
            println!("{v}");
        } else {
            snap.print(&obs);
        }
        if snap.alive() == 0 {
            if !json_out {
                println!("  no live process");
                if let Some(line) = &last {
                    println!("  last run {line}");
                }
            }
            return Ok(ExitCode::from(1));
        }
        if !watch {
            return Ok(ExitCode::SUCCESS);
        }
        if !json_out {
            println!();
        }
        // Sleeps a second, or returns at Ctrl-C / SIGTERM (the node catches them).
        if obs.node().node().wait(Duration::from_secs(1)).is_err() {
            return Ok(ExitCode::SUCCESS);
        }
    }
}

/// The supervisor's status stream of a run.
struct Supervision {
    obs: Observer,
    status: ContractSubscriber<SupervisorStatus>,
    period: Duration,
    /// Kept while the tool waits: a sample lives in its publisher's shared memory, and the
    /// peers read it when they wake (within a period).
    control: ContractPublisher<Control>,
}

impl Supervision {
    /// Joins the run's supervision as the tool `kind`; `None` (said why) when the run has no
    /// supervisor or takes no requests.
    fn open(run: &startup::RunId, kind: &str) -> Result<Option<Self>, String> {
        let obs = Observer::open(run, kind)?;
        let status = obs.subscriber::<SupervisorStatus>()?;
        let control = optional(obs.node().publisher::<Control>())?;
        let (Some(status), Some(control)) = (status, control) else {
            println!("run {}: no supervisor", obs.describe());
            return Ok(None);
        };
        let period = obs.period()?.unwrap_or(Duration::from_millis(250));
        Ok(Some(Self {
            obs,
            status,
            period,
            control,
        }))
    }

    /// Waits up to `periods` periods (at least [`PATIENCE`]) for a status `done` accepts.
    fn wait(
        &self,
        periods: u32,
        mut done: impl FnMut(&SupervisorStatus) -> bool,
    ) -> Option<SupervisorStatus> {
        let timeout = PATIENCE.max(self.period * periods);
        poll(timeout, || latest(&self.status).filter(|s| done(s)))
    }

    fn send(&mut self, command: ControlCommand, step: u64) -> Result<(), String> {
        let sent = self
            .control
            .publish(&Control::new(
                step,
                monotonic_ns().map_err(|e| e.to_string())?,
                command,
                std::process::id(),
            ))
            .map_err(|e| format!("cannot send the request: {e}"))?;
        if sent.subscribers == 0 {
            return Err(format!(
                "run {}: nobody listens for requests",
                self.obs.describe()
            ));
        }
        Ok(())
    }
}

/// Clears the run's latched faults: exit 0 only when the supervisor reports the latch clear
/// (and still clear a few periods later) and the proxy executes approved commands again; 1
/// with the reasons still latched otherwise.
pub fn reset(run: &startup::RunId) -> Result<ExitCode, String> {
    let Some(mut sup) = Supervision::open(run, "reset")? else {
        return Ok(ExitCode::from(1));
    };
    let Some(before) = sup.wait(4, |_| true) else {
        println!(
            "run {}: the supervisor publishes no status",
            sup.obs.describe()
        );
        return Ok(ExitCode::from(1));
    };
    sup.send(ControlCommand::Reset, before.header.step)?;
    let latched = |s: &SupervisorStatus| {
        s.mode() == Ok(SupervisorMode::EmergencyStop) || s.latched_faults() != Ok(Reasons::EMPTY)
    };
    // The reset is taken once the supervisor counts it; with nothing latched it counts none.
    let was_latched = latched(&before);
    let taken = sup.wait(10, |s| !was_latched || s.resets > before.resets);
    let Some(taken) = taken else {
        println!(
            "run {}: the supervisor did not take the reset; still latched [{}]",
            sup.obs.describe(),
            before
                .latched_faults()
                .map_or("?".into(), |r| r.to_string())
        );
        return Ok(ExitCode::from(1));
    };
    // A fault that is still there latches again at once: watch a few periods more, from
    // the first status that rests on a proxy state after the reset (the proxy takes the same
    // request for its own latch within a step: the status of the step the reset came in
    // may still show the proxy's latch from before it).
    let Some(settled) = sup.wait(10, |s| s.header.step >= taken.header.step + 2) else {
        println!(
            "run {}: the supervisor took the reset, then gave no verdict for two steps",
            sup.obs.describe()
        );
        return Ok(ExitCode::from(1));
    };
    let mut last = settled;
    let relatched = if latched(&settled) {
        Some(settled)
    } else {
        sup.wait(4, |s| {
            last = *s;
            latched(s)
        })
    };
    if let Some(s) = relatched.or(latched(&last).then_some(last)) {
        println!(
            "run {}: still latched at step {}: [{}] (the fault is still there?)",
            sup.obs.describe(),
            s.header.step,
            s.latched_faults().map_or("?".into(), |r| r.to_string())
        );
        return Ok(ExitCode::from(1));
    }
    // The proxy has latches of its own (a bus or drive fault): cleared only when it executes
    // approved commands again, which its actuator states say (no axis holding).
    if let Some(states) = sup.obs.subscriber::<ActuatorState>()? {
        let executing = poll(PATIENCE.max(sup.period * 10), || {
            latest(&states).filter(|s| {
                (0..s.lengths().len())
                    .all(|i| s.status(i).is_ok_and(|b| !b.contains(AxisStatus::HOLDING)))
            })
        });
        if executing.is_none() {
            println!(
                "run {}: the supervisor cleared its latch, but the actuator proxy still holds every axis (its log says why)",
                sup.obs.describe()
            );
            return Ok(ExitCode::from(1));
        }
    }
    println!(
        "run {}: {} at step {}; mode {}; the actuator proxy executes again",
        sup.obs.describe(),
        if was_latched {
            "latch cleared"
        } else {
            "nothing was latched"
        },
        last.header.step,
        last.mode().map_or("?".into(), |m| m.to_string())
    );
    Ok(ExitCode::SUCCESS)
}

/// Latches an emergency stop at once (the estop event stops every axis, the supervisor
/// latches `operator_estop`): exit 0 once the supervisor and the proxy confirm it.
pub fn estop(run: &startup::RunId) -> Result<ExitCode, String> {
    let Some(mut sup) = Supervision::open(run, "estop")? else {
        return Ok(ExitCode::from(1));
    };
    // The event first: the proxy stops every axis the moment it wakes.
    sup.obs
        .node()
        .estop_notifier()
        .and_then(|n| n.trigger().map(|_| ()))
        .map_err(|e| format!("cannot trigger the emergency stop event: {e}"))?;
    let states = sup.obs.subscriber::<ActuatorState>()?;
    sup.send(ControlCommand::EmergencyStop, 0)?;
    let latched = sup.wait(10, |s| {
        s.mode() == Ok(SupervisorMode::EmergencyStop)
            && s.latched_faults()
                .is_ok_and(|r| r.contains(Reasons::OPERATOR_ESTOP))
    });
    let Some(latched) = latched else {
        println!(
            "run {}: the supervisor did not confirm the emergency stop",
            sup.obs.describe()
        );
        return Ok(ExitCode::from(1));
    };
    let stopped = states.as_ref().and_then(|st| {
        poll(PATIENCE.max(sup.period * 10), || {
            latest(st).filter(|s| {
                (0..s.lengths().len()).all(|i| {
                    s.status(i)
                        .is_ok_and(|b| b.contains(AxisStatus::STOPPED_BY_ESTOP))
                })
            })
        })
    });
    match stopped {
        Some(s) => {
            println!(
                "run {}: emergency stop latched at step {} (supervisor), every axis stopped at step {} (proxy); `vgt reset` to go on",
                sup.obs.describe(),
                latched.header.step,
                s.header.step
            );
            Ok(ExitCode::SUCCESS)
        }
        None => {
            println!(
                "run {}: the supervisor latched the emergency stop at step {}, but the proxy did not report every axis stopped",
                sup.obs.describe(),
                latched.header.step
            );
            Ok(ExitCode::from(1))
        }
    }
}
