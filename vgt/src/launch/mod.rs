//! `vgt launch`: the process trio (and the rig emulator unless a bus device is given) on
//! this host, watched until the scenario ends, then a summary like `vgt simulate`.
//!
//! The launcher only starts, watches and records: control flows between the trio alone. In
//! order:
//!
//! 1. the inputs are checked before anything starts ([`checks`]): the rig and scenario files,
//!    the time scale against the bus cycle the line allows, the prefix and domain;
//! 2. one run per prefix and domain ([`lock`]): a live run is named and left alone;
//! 3. the run log is created (with its metadata, [`crate::runlog`]), then a real bus device
//!    is opened once to see that it opens;
//! 4. the processes start: the emulator, the supervisor and the simulator, then (once those
//!    two listen) the proxy; the run publishes its own settings ([`info`]);
//! 5. the run is watched ([`watch`]): one log row per step, written as it comes; a progress
//!    line ([`report`]); `vgt inject` requests forwarded to the emulator; a dead simulator,
//!    supervisor or proxy restarted (at most [`RESTARTS`] restarts in [`RESTART_WINDOW`]
//!    between them), a dead emulator or a spent budget ends the run;
//! 6. it ends in order: the proxy first (it decelerates every axis to a stop), then the
//!    simulator and the supervisor, then the emulator (once the axes stand still);
//! 7. the summary, and the exit code: [`EXIT_DOCKED`], [`EXIT_STOPPED`], [`EXIT_BAD_INPUT`],
//!    [`EXIT_DIED`], [`EXIT_INTERRUPTED`].

mod checks;
mod info;
pub mod lock;
mod report;
mod watch;

use crate::children::{Process, Tie};
use crate::runlog::{self, RigSource};
use bus_protocol::line::LineSettings;
use bus_protocol::registers::units_for;
use controller::control::Outcome;
use controller::record::Recorder;
use controller::rig::Rig;
use controller::scenario::Scenario;
use info::RunPublisher;
use lock::RunLock;
use report::{print_report, Ending, Progress, Report};
use shared_types::transport::iceoryx2::prelude::CallbackProgression;
use shared_types::transport::iceoryx2::service::port_factory::PortFactory;
use shared_types::transport::iceoryx2::waitset::WaitSetRunResult;
use shared_types::transport::{monotonic_ns, ContractSubscriber, IpcConfig, IpcNode};
use shared_types::{
    write_text, ActuatorState, Control, ControlCommand, FaultRequest, GroundTruth, JointRates,
    Payload, Reasons, RunState, SupervisorStatus, Verdict,
};
use std::fs::File;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use watch::{StepRow, Watch};

/// Exit status: the scenario docked (or its pattern completed).
pub const EXIT_DOCKED: u8 = 0;
/// Exit status: the scenario or the supervisor stopped the run with a reason, or it did not
/// finish within the time limit.
pub const EXIT_STOPPED: u8 = 1;
/// Exit status: bad input (a flag, a file, a live run with the same prefix) or a device that
/// cannot be opened; nothing was started.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit status: a process of the run died (and could not be restarted); the others were
/// stopped.
pub const EXIT_DIED: u8 = 3;
/// Exit status: interrupted by Ctrl-C, SIGINT or SIGTERM; the run was stopped in order.
pub const EXIT_INTERRUPTED: u8 = 130;

/// A dead simulator, supervisor or actuator proxy is restarted, at most this many times
/// (between them) within [`RESTART_WINDOW`], then the run ends. Each is safe to restart
/// (docs/faults.md): while one is away the axes hold (no verdict: the proxy decelerates;
/// no proxy: the drives' watchdog stops every axis); a restarted simulator resumes from the
/// checkpoint the dead one left; a restarted supervisor comes up latched (`restarted`) and
/// the run goes on after `vgt reset`; a restarted proxy identifies every processor and reads
/// every axis back before it moves one, and moves only on a verdict for one of its steps. A
/// dead emulator (the rig itself) ends the run.
pub const RESTARTS: usize = 3;
/// See [`RESTARTS`].
pub const RESTART_WINDOW: Duration = Duration::from_secs(60);

/// The default time scale on the emulator: the default docking finishes in about a minute.
const EMULATOR_TIME_SCALE: f64 = 3.5;
/// The emulator's line speed for launched runs: a time-scaled step must still fit one bus
/// cycle (`docs/bus.md`).
const EMULATOR_BAUD: u32 = 1_000_000;

/// What the operator asked for.
pub struct LaunchArgs {
    pub scenario: String,
    pub rig: Option<PathBuf>,
    /// The rig emulator's own rig file (its structure is the truth): a model-error run.
    pub emulator_rig: Option<PathBuf>,
    pub bus: Option<String>,
    pub record: Option<PathBuf>,
    pub time_scale: Option<f64>,
    pub prefix: Option<String>,
    pub domain: Option<String>,
    pub baud: Option<u32>,
    pub timeout_s: Option<f64>,
    /// The nice value of the run's processes (`None`: the default).
    pub nice: Option<i32>,
    /// The simulator's and the supervisor's spin window (`startup::spin`).
    pub spin: startup::spin::SpinArgs,
}

/// How to start one of the run's processes (again).
struct Spec {
    name: &'static str,
    args: Vec<String>,
    core: Option<usize>,
    tie: Tie,
    nice: Option<i32>,
}

impl Spec {
    fn start(&self) -> std::io::Result<Process> {
        Process::start(self.name, &self.args, self.core, self.tie, self.nice)
    }
}

/// The launcher's ports in the run.
struct Ports {
    node: IpcNode,
    states: ContractSubscriber<ActuatorState>,
    rates: ContractSubscriber<JointRates>,
    verdicts: ContractSubscriber<Verdict>,
    truth: ContractSubscriber<GroundTruth>,
    status: ContractSubscriber<SupervisorStatus>,
    faults: ContractSubscriber<FaultRequest>,
}

impl Ports {
    fn open(config: &IpcConfig) -> Result<Self, String> {
        let e = |e: shared_types::transport::TransportError| e.to_string();
        let node = startup::open_node(config, "launcher").map_err(|e| e.to_string())?;
        // Subscribe before anyone publishes, so the first step is in the log.
        Ok(Self {
            states: node.subscriber().map_err(e)?,
            rates: node.subscriber().map_err(e)?,
            verdicts: node.subscriber().map_err(e)?,
            truth: node.subscriber().map_err(e)?,
            status: node.subscriber().map_err(e)?,
            faults: node.subscriber().map_err(e)?,
            node,
        })
    }

    /// True once SIGINT or SIGTERM arrived (the node catches them).
    fn interrupted(&self) -> bool {
        self.node.node().wait(Duration::ZERO).is_err()
    }
}

/// Takes every pending valid sample.
fn drain<T: Payload>(sub: &ContractSubscriber<T>, mut f: impl FnMut(&T)) {
    loop {
        match sub.receive() {
            Ok(Some(s)) => f(s.payload()),
            Ok(None) => break,
            Err(e) => tracing::debug!("{e}"),
        }
    }
}

/// A command or an actuator state, to be handled in the order they were stamped.
enum Sample {
    Command(Box<JointRates>),
    State(Box<ActuatorState>),
}

impl Sample {
    fn stamp_ns(&self) -> u64 {
        match self {
            Sample::Command(r) => r.header.stamp_ns,
            Sample::State(s) => s.header.stamp_ns,
        }
    }
}

/// Writes `row` to the log, if there is one; a failed write ends the log, not the run.
fn write_row(recorder: &mut Option<Recorder<File>>, row: &StepRow, w: &Watch) {
    if let Some(r) = recorder.as_mut() {
        if let Err(e) = r.write(&row.as_row(w)) {
            tracing::error!("cannot write the run log ({e}); the run goes on without it");
            *recorder = None;
        }
    }
}

/// A launched run, from its first process to its last.
struct Run<'a> {
    args: &'a LaunchArgs,
    rig: Rig,
    ports: &'a Ports,
    control: shared_types::transport::ContractPublisher<Control>,
    info: RunPublisher,
    watch: Watch,
    recorder: Option<Recorder<File>>,
    children: Vec<Process>,
    specs: Vec<Spec>,
    restarts: Vec<Instant>,
    progress: Progress,
    proxy_summary: Option<String>,
    emulator_summary: Option<String>,
    /// The simulator's and the supervisor's stop lines (their step times).
    step_times: [Option<String>; 2],
    /// The supervisor's "run ended: REASONS" (a latch held the run for
    /// `supervisor.latch_timeout_s`): why the trio shut itself down.
    run_ended: Option<String>,
}

pub fn run(args: &LaunchArgs) -> Result<ExitCode, String> {
    // 1. Inputs, before anything starts.
    let rig = Rig::load_or_default(args.rig.as_deref()).map_err(|e| e.to_string())?;
    let rig_source = RigSource::of(args.rig.as_deref())?;
    let scenario = Scenario::load(&args.scenario, &rig).map_err(|e| e.to_string())?;
    let emulated = args.bus.is_none();
    if let Some(r) = &args.emulator_rig {
        let truth = Rig::load(r).map_err(|e| format!("--emulator-rig: {e}"))?;
        if !emulated {
            return Err("--emulator-rig: only with the rig emulator (no --bus)".into());
        }
        if truth.bays != rig.bays {
            return Err("--emulator-rig: the structure must have as many bays as --rig".into());
        }
    }
    let scale = args
        .time_scale
        .unwrap_or(if emulated { EMULATOR_TIME_SCALE } else { 1.0 });
    let baud = args.baud.unwrap_or(if emulated {
        EMULATOR_BAUD
    } else {
        LineSettings::default().baud
    });
    let line = checks::line(baud)?;
    let wall_period =
        checks::wall_period(rig.control.period_s, scale, &line, rig.actuator_count())?;
    // Refused here, not by the children once the run is half started.
    args.spin.spinner(wall_period).map_err(|e| e.to_string())?;
    if let Some(t) = args.timeout_s {
        if !(t.is_finite() && t > 0.0) {
            return Err(format!("--timeout-s {t}: must be a duration > 0 s"));
        }
    }
    let config = IpcConfig::from_args(args.prefix.as_deref(), args.domain.as_deref(), wall_period)
        .map_err(|e| format!("--prefix/--domain: {e}"))?;

    // 2. One run per prefix and domain.
    let lock = RunLock::acquire(&config)?;

    // 3. The log, then the bus.
    let settings = info::Settings {
        scenario: &scenario.name,
        scenario_source: &args.scenario,
        rig: &rig_source,
        axes: rig.actuator_count(),
        period_s: rig.control.period_s,
        time_scale: scale,
        wall_period,
        baud,
        device: args.bus.as_deref(),
        config: &config,
        started_unix_ns: runlog::unix_now_ns(),
        record: args
            .record
            .as_ref()
            .map(|p| std::path::absolute(p).unwrap_or_else(|_| p.clone())),
        gap_bound_m: scenario.final_docking.map(|f| f.model_gap_m),
        truth: if emulated {
            runlog::truth(
                "the rig emulator's ground truth",
                args.emulator_rig
                    .as_deref()
                    .map(|p| RigSource::of(Some(p)))
                    .transpose()?
                    .as_ref(),
            )
        } else {
            "none (real drives: the node and true_* columns are NaN)".into()
        },
    };
    let record = settings.record.clone();
    let recorder = match &record {
        Some(p) => Some(runlog::create(p, rig.bays, &settings.log_meta())?),
        None => None,
    };
    if let Some(device) = &args.bus {
        if let Err(e) = checks::device(device, &line) {
            if let Some(p) = &record {
                let _ = std::fs::remove_file(p);
            }
            return Err(e);
        }
    }

    // 4. The launcher's node and the run's settings, then the processes.
    let ports = Ports::open(&config).map_err(|e| format!("cannot join the run: {e}"))?;
    let info = settings.run_info();
    let info = RunPublisher::new(&ports.node, info).map_err(|e| e.to_string())?;
    let control = ports.node.publisher().map_err(|e| e.to_string())?;

    let mut run = Run {
        args,
        rig: rig.clone(),
        ports: &ports,
        control,
        info,
        watch: Watch::new(&rig, &scenario, wall_period),
        recorder,
        children: Vec::new(),
        specs: Vec::new(),
        restarts: Vec::new(),
        progress: Progress::new(),
        proxy_summary: None,
        emulator_summary: None,
        step_times: [None, None],
        run_ended: None,
    };
    let started = Instant::now();
    let ending = match run.start(&config, scale, baud) {
        Ok(()) => {
            println!(
                "launched {} against {} (prefix {}, period {} ns wall, time scale {scale})",
                scenario.name,
                args.bus.as_deref().unwrap_or("the rig emulator"),
                config.prefix(),
                wall_period.as_nanos()
            );
            if let Some(p) = &record {
                println!("run log: {}", p.display());
            }
            let limit = Duration::from_secs_f64(
                args.timeout_s
                    .unwrap_or(scenario.time_limit_s / scale + 60.0),
            );
            run.watch_until_done(wall_period, started, limit)
        }
        Err(ending) => ending,
    };
    run.progress.finish();
    run.stop_all();
    // The rows whose estimate never came (the simulator stopped), judged without it.
    for row in run.watch.flush() {
        run.log(&row);
    }

    // 7. The summary, judged by the truth where there is one (controller::judge).
    let summary = run.watch.summary();
    run.info.judged(&run.watch.judge, Some(summary.outcome));
    run.info.publish(run.watch.last_step.unwrap_or(0));
    let report = Report {
        scenario: &scenario.name,
        ending: ending.clone(),
        summary,
        wall_s: started.elapsed().as_secs_f64(),
        supervisor: run.watch.status,
        proxy: run.proxy_summary.clone(),
        emulator: run.emulator_summary.clone(),
        step_times: run.step_times.clone(),
        counts: run.watch.counts,
        record: record.as_deref(),
        restarts: [
            run.info.info.simulator_restarts,
            run.info.info.supervisor_restarts,
            run.info.info.proxy_restarts,
        ],
    };
    print_report(&report);
    lock.record_end(&format!(
        "ended {}: {}, {}{}",
        runlog::utc(runlog::unix_now_ns()),
        scenario.name,
        report::ending_text(&report),
        record.as_deref().map_or(String::new(), |p| format!(
            "; run log {} ({} rows)",
            p.display(),
            report.counts.rows
        ))
    ));
    Ok(ExitCode::from(match ending {
        Ending::Scenario if summary.outcome.is_success() => EXIT_DOCKED,
        Ending::Scenario | Ending::Timeout(_) | Ending::Ended(_) => EXIT_STOPPED,
        Ending::Died(..) => EXIT_DIED,
        Ending::Interrupted => EXIT_INTERRUPTED,
    }))
}

impl Run<'_> {
    /// Starts the processes; the ending when the run could not start.
    fn start(&mut self, config: &IpcConfig, scale: f64, baud: u32) -> Result<(), Ending> {
        let mut common = vec![
            "--prefix".to_string(),
            config.prefix().to_string(),
            "--time-scale".to_string(),
            scale.to_string(),
        ];
        if let Some(d) = config.domain() {
            common.extend(["--domain".to_string(), d.to_string()]);
        }
        if let Some(r) = &self.args.rig {
            common.extend(["--rig".to_string(), r.display().to_string()]);
        }
        let with = |extra: &[&str]| {
            let mut a = common.clone();
            a.extend(extra.iter().map(|s| s.to_string()));
            a
        };
        let baud_text = baud.to_string();
        let bus = match &self.args.bus {
            Some(device) => device.clone(),
            None => {
                let mut args = with(&[
                    "--baud",
                    &baud_text,
                    "--print-path",
                    "--stop-when-input-closes",
                ]);
                if let Some(r) = &self.args.emulator_rig {
                    // Its own structure instead of the common rig: the truth differs from
                    // the controller's model.
                    if let Some(i) = args.iter().position(|a| a == "--rig") {
                        args.drain(i..i + 2);
                    }
                    args.extend(["--rig".to_string(), r.display().to_string()]);
                }
                let spec = Spec {
                    name: "rig_emulator",
                    args,
                    core: Some(0),
                    tie: Tie::Stdin,
                    nice: self.args.nice,
                };
                self.spawn(spec)?;
                let emulator = self.children.last_mut().ok_or(Ending::Interrupted)?;
                let path = emulator
                    .wait_line(Duration::from_secs(20), |l| {
                        l.starts_with("/dev/").then(|| l.trim().to_string())
                    })
                    .ok_or_else(|| {
                        Ending::Died("rig_emulator", "it printed no device within 20 s".into())
                    })?;
                write_text(&mut self.info.info.bus, &path);
                path
            }
        };
        let mut peers = common.clone();
        if self.args.spin.spin_us > 0 {
            peers.extend(["--spin-us".to_string(), self.args.spin.spin_us.to_string()]);
        }
        self.spawn(Spec {
            name: "supervisor",
            args: peers.clone(),
            core: Some(0),
            tie: Tie::ParentDeath,
            nice: self.args.nice,
        })?;
        // One process joins at a time: each removes the stale nodes of the run as it starts,
        // and iceoryx2 takes a node still being created for a dead one whose details it
        // cannot read (it then logs that it found no config file).
        self.await_listeners(2, Duration::from_secs(30))?;
        // Core 1 for the simulator's computation; the bus and the checks share core 0.
        self.spawn(Spec {
            name: "simulator",
            args: [peers, vec!["--scenario".into(), self.args.scenario.clone()]].concat(),
            core: Some(1),
            tie: Tie::ParentDeath,
            nice: self.args.nice,
        })?;
        self.await_listeners(3, Duration::from_secs(30))?;
        self.spawn(Spec {
            name: "actuator_proxy",
            args: with(&["--bus", &bus, "--baud", &baud_text]),
            core: Some(0),
            tie: Tie::ParentDeath,
            nice: self.args.nice,
        })?;
        self.info.set_state(RunState::Running);
        self.info.publish(0);
        Ok(())
    }

    fn spawn(&mut self, spec: Spec) -> Result<(), Ending> {
        if self.ports.interrupted() {
            return Err(Ending::Interrupted);
        }
        let p = spec
            .start()
            .map_err(|e| Ending::Died(spec.name, format!("cannot start it: {e}")))?;
        self.info.set_pid(spec.name, p.pid());
        self.info.publish(0);
        self.children.push(p);
        self.specs.push(spec);
        Ok(())
    }

    /// Waits until `count` subscribers (the launcher, then the supervisor, then the
    /// simulator) listen to the actuator states, so the proxy's first state reaches them (no
    /// step is lost to a start-up race).
    fn await_listeners(&mut self, count: usize, timeout: Duration) -> Result<(), Ending> {
        let factory = self.ports.node.pubsub::<ActuatorState>().ok();
        let end = Instant::now() + timeout;
        loop {
            if factory
                .as_ref()
                .is_none_or(|f| f.dynamic_config().number_of_subscribers() >= count)
            {
                return Ok(());
            }
            if let Some(e) = self.dead_child() {
                return Err(e);
            }
            if self.ports.interrupted() {
                return Err(Ending::Interrupted);
            }
            if Instant::now() >= end {
                let (name, what) = if count <= 2 {
                    ("supervisor", "the supervisor did not subscribe")
                } else {
                    ("simulator", "the simulator did not subscribe")
                };
                return Err(Ending::Died(name, format!("{what} within {timeout:?}")));
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// The first child found dead, as an ending.
    fn dead_child(&mut self) -> Option<Ending> {
        self.children
            .iter_mut()
            .find_map(|c| c.exited().map(|s| Ending::Died(c.name, s.to_string())))
    }

    /// Watches the run until it ends (step 5); returns how.
    fn watch_until_done(&mut self, period: Duration, started: Instant, limit: Duration) -> Ending {
        let ports = self.ports;
        let waitset = match ports.node.waitset() {
            Ok(w) => w,
            Err(e) => return Ending::Died("launcher", e.to_string()),
        };
        let guards = (
            ports.states.attach_to(&waitset),
            ports.faults.attach_to(&waitset),
        );
        let (Ok(state_guard), Ok(fault_guard)) = guards else {
            return Ending::Died("launcher", "cannot attach to its WaitSet".into());
        };
        loop {
            let woke = waitset.wait_and_process_once_with_timeout(
                |id| {
                    if id.has_event_from(&state_guard) {
                        let _ = ports.states.take_events();
                    }
                    if id.has_event_from(&fault_guard) {
                        let _ = ports.faults.take_events();
                    }
                    CallbackProgression::Continue
                },
                period,
            );
            match woke {
                Ok(WaitSetRunResult::TerminationRequest) => return Ending::Interrupted,
                // An interrupted wait (a signal: SIGCONT after a pause, or the SIGINT the
                // next wait reports) is not a stop.
                Ok(_) => {}
                Err(e) => return Ending::Died("launcher", format!("its WaitSet failed: {e:?}")),
            }
            self.take_samples();
            if let Some(ending) = self.check_children() {
                return ending;
            }
            let step = self.watch.last_step.unwrap_or(0);
            self.info.judged(&self.watch.judge, None);
            self.info.publish(step);
            self.progress.update(&self.watch);
            if self.watch.done() {
                return Ending::Scenario;
            }
            if started.elapsed() > limit {
                return Ending::Timeout(limit.as_secs_f64());
            }
        }
    }

    /// Writes a step's row to the log (complete once its step was judged).
    fn log(&mut self, row: &StepRow) {
        write_row(&mut self.recorder, row, &self.watch);
    }

    /// Every pending sample of the run, rows written as they come (a step's once its
    /// estimate came, with the next step's command).
    fn take_samples(&mut self) {
        let w = &mut self.watch;
        let recorder = &mut self.recorder;
        // The commands and the states are handled in the order they were stamped, after
        // everything they are paired with is in, however many steps came since the last
        // call: a state takes its step's command (planned from the state before), verdict
        // and the truth sampled at its release, all published before it; a command takes
        // the estimate of the state it was planned from, published before it.
        let mut samples = Vec::new();
        drain(&self.ports.rates, |r| {
            samples.push(Sample::Command(Box::new(*r)))
        });
        drain(&self.ports.states, |s| {
            samples.push(Sample::State(Box::new(*s)))
        });
        drain(&self.ports.verdicts, |v| w.verdict(v));
        drain(&self.ports.truth, |t| w.truth(t));
        drain(&self.ports.status, |s| w.status = Some(*s));
        samples.sort_by_key(Sample::stamp_ns);
        for sample in &samples {
            match sample {
                Sample::State(s) => {
                    if let Some(row) = w.state(s) {
                        write_row(recorder, &row, w);
                    }
                }
                Sample::Command(r) => {
                    for row in w.rates(r) {
                        write_row(recorder, &row, w);
                    }
                }
            }
        }
        let mut requests = Vec::new();
        drain(&self.ports.faults, |r| requests.push(*r));
        let axes = self.rig.actuator_count();
        for r in requests {
            let emulator = self.children.iter_mut().find(|c| c.name == "rig_emulator");
            self.info.on_request(&r, emulator, units_for(axes), axes);
        }
        let mut lines = Vec::new();
        for c in &mut self.children {
            lines.extend(c.take_lines().into_iter().map(|l| (c.name, l)));
        }
        for (name, line) in lines {
            self.on_line(name, line);
        }
        self.info.expire();
    }

    /// A line a child printed: the emulator's acknowledgements, the simulator's outcome,
    /// the proxy's and the emulator's stop summaries.
    fn on_line(&mut self, name: &str, line: String) {
        if line.starts_with(&format!("{name}: stopped")) {
            match name {
                "actuator_proxy" => self.proxy_summary = Some(line),
                "rig_emulator" => self.emulator_summary = Some(line),
                "simulator" => self.step_times[0] = Some(line),
                "supervisor" => self.step_times[1] = Some(line),
                _ => {}
            }
            return;
        }
        match name {
            "rig_emulator" => self.info.on_emulator_line(&line),
            "simulator" => {
                if let Some(o) = line.strip_prefix("outcome: ").and_then(Outcome::parse) {
                    let step = self.watch.last_step.unwrap_or(0);
                    self.watch.finish(o, step, true);
                }
            }
            "supervisor" => {
                if let Some(why) = line.strip_prefix("run ended: ") {
                    let reasons = why.split(':').next().unwrap_or(why).trim();
                    self.run_ended = Some(reasons.to_string());
                }
            }
            _ => {}
        }
    }

    /// A dead simulator, supervisor or proxy is restarted within the budget ([`RESTARTS`]);
    /// the supervisor's end of the run on a latch that nobody reset is that ending; any other
    /// death ends the run.
    fn check_children(&mut self) -> Option<Ending> {
        let i = self
            .children
            .iter_mut()
            .position(|c| c.exited().is_some())?;
        let status = self.children[i]
            .exited()
            .map(|s| s.to_string())
            .unwrap_or_default();
        let name = self.children[i].name;
        // What it said last (the supervisor's "run ended: ..." comes just before its exit).
        let last = self.children[i].remaining_lines(Duration::from_millis(300));
        for line in last {
            self.on_line(name, line);
        }
        let clean = self.children[i].exited().is_some_and(|s| s.success());
        if self.run_ended.is_none() && clean && name != "supervisor" {
            // A clean exit is a requested stop: the supervisor's shutdown of the trio on a
            // latch that outlived its timeout says why as it exits (the proxy may be first).
            if let Some(sup) = self.child("supervisor") {
                let lines = sup.remaining_lines(Duration::from_secs(3));
                for line in lines {
                    self.on_line("supervisor", line);
                }
            }
        }
        self.take_samples();
        if self.run_ended.is_none() {
            // Or its last status: the run's end, with the latch's reasons.
            self.run_ended = self
                .watch
                .status
                .filter(|s| {
                    s.last_reasons()
                        .is_ok_and(|r| r.contains(Reasons::LATCH_TIMEOUT))
                })
                .and_then(|s| s.latched_faults().ok())
                .map(|r| (r | Reasons::LATCH_TIMEOUT).to_string());
        }
        if let Some(reasons) = &self.run_ended {
            return Some(Ending::Ended(reasons.clone()));
        }
        let Some(role) = ["simulator", "supervisor", "actuator_proxy"]
            .iter()
            .position(|n| *n == name)
        else {
            return Some(Ending::Died(name, status));
        };
        self.restarts.retain(|t| t.elapsed() < RESTART_WINDOW);
        if self.restarts.len() >= RESTARTS {
            tracing::error!(
                "the {name} exited ({status}); {RESTARTS} restarts within {} s already: stopping the run",
                RESTART_WINDOW.as_secs()
            );
            return Some(Ending::Died(name, status));
        }
        let respawned = self.specs[i].start();
        match respawned {
            Ok(p) => {
                self.restarts.push(Instant::now());
                let counter = match role {
                    0 => &mut self.info.info.simulator_restarts,
                    1 => &mut self.info.info.supervisor_restarts,
                    _ => &mut self.info.info.proxy_restarts,
                };
                *counter += 1;
                self.info.set_pid(name, p.pid());
                let after = match role {
                    0 => "it resumes from the checkpoint",
                    1 => "it comes up latched: `vgt reset` to go on",
                    _ => "it reads every axis back before it moves one",
                };
                tracing::warn!(
                    "the {name} exited ({status}); restarted it (pid {}, {} of {} restarts within {} s): {after}",
                    p.pid(),
                    self.restarts.len(),
                    RESTARTS,
                    RESTART_WINDOW.as_secs()
                );
                self.children[i] = p;
                None
            }
            Err(e) => Some(Ending::Died(
                name,
                format!("{status}; cannot restart it: {e}"),
            )),
        }
    }

    fn child(&mut self, name: &str) -> Option<&mut Process> {
        self.children.iter_mut().find(|c| c.name == name)
    }

    /// Waits up to `timeout` for `name` to exit, taking the run's samples meanwhile (the
    /// supervisor's final status, the last rows); then SIGTERM, SIGKILL.
    fn stop_child(&mut self, name: &str, grace: Duration) {
        let end = Instant::now() + grace;
        while Instant::now() < end {
            if self.child(name).is_none_or(|c| c.exited().is_some()) {
                break;
            }
            self.take_samples();
            std::thread::sleep(Duration::from_millis(10));
        }
        if let Some(c) = self.child(name) {
            c.stop(Duration::ZERO);
        }
        self.take_samples();
        self.info.set_pid(name, 0);
    }

    /// Stops the run in order (step 6): the proxy decelerates every axis to a stop and exits;
    /// then the simulator and the supervisor; then the emulator, once the axes stand still.
    fn stop_all(&mut self) {
        self.info.set_state(RunState::Stopping);
        self.info.publish(self.watch.last_step.unwrap_or(0));
        if let Some(p) = self.child("actuator_proxy") {
            p.terminate();
        }
        self.stop_child("actuator_proxy", Duration::from_secs(5));
        let shutdown = Control::new(
            0,
            monotonic_ns().unwrap_or(0),
            ControlCommand::Shutdown,
            std::process::id(),
        );
        let _ = self.control.publish(&shutdown);
        self.stop_child("simulator", Duration::from_secs(3));
        self.stop_child("supervisor", Duration::from_secs(3));
        if let Some(e) = self.child("rig_emulator") {
            e.close_stdin();
        }
        self.stop_child("rig_emulator", Duration::from_secs(12));
        self.info.publish(self.watch.last_step.unwrap_or(0));
        let mut rest = Vec::new();
        for c in &mut self.children {
            for line in c.remaining_lines(Duration::from_millis(500)) {
                rest.push((c.name, line));
            }
        }
        for (name, line) in rest {
            self.on_line(name, line);
        }
    }
}
