//! `supervisor`: the VGT rig's safety supervisor process.
//!
//! A thin iceoryx2 loop around `controller::supervision`: it waits on one WaitSet for the
//! actuator states, the simulator's commands and control requests (each with its service's
//! deadline), judges every command, publishes a verdict for it and, once per period, its
//! status. See `controller::supervision` for the checks.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use controller::rig::Rig;
use controller::supervision::{Effects, Limits, Supervisor};
use shared_types::transport::iceoryx2::prelude::{
    CallbackProgression, WaitSetAttachmentId, WaitSetGuard,
};
use shared_types::transport::iceoryx2::waitset::{WaitSetRunError, WaitSetRunResult};
use shared_types::transport::{
    monotonic_ns, ContractPublisher, ContractSubscriber, EmergencyStopNotifier, Ipc, IpcConfig,
    TransportError,
};
use shared_types::{
    ActuatorState, Control, ControlCommand, JointRates, Reasons, SupervisorStatus, Verdict,
    VerdictKind,
};
use startup::spin::{Spinner, Wake};
use startup::step_time::StepTimes;
use startup::{say, RefusalLog};
use std::time::Duration;
use tracing::{debug, error, info, warn};

/// The VGT rig's safety supervisor: nothing reaches the bus that it has not approved.
///
/// It checks every joint-rate command the simulator publishes, one step ahead of execution,
/// and publishes a verdict for that step, which is all the actuator proxy will execute:
/// approved; scaled (near a singularity, or faster than the rated speed); held (a check
/// failed: the axes decelerate to a stop and the run resumes by itself once commands pass
/// again); or emergency stop. Checked: NaN/inf and broken payloads, stale or out-of-sequence
/// commands, the smallest singular values of the task Jacobian and of J_d and the
/// manipulability, the predicted lengths against the stroke, the rates against the rated
/// speed, the following error between the approved plan and the measured lengths, the axes'
/// fault bits, and the liveness of the simulator and of the proxy (silent for two periods:
/// hold). Thresholds: the rig file's [supervisor] section (and drive.following_error_limit_m).
///
/// An emergency stop is latched: every later command gets an emergency-stop verdict until an
/// operator sends a reset (`vgt reset`). The actuator proxy's own latch (a bus or drive
/// fault) is shown with it. `vgt status` shows the mode, the latched faults and the counters
/// the supervisor publishes every period. A latch that holds the run for
/// supervisor.latch_timeout_s ends the run: the supervisor asks the trio to shut down, says
/// why on stdout ("run ended: ...") and exits with status 3.
///
/// Only the simulator's commands and the proxy's states are judged: a second process
/// publishing either is refused, logged once with its node id, and shown as
/// foreign_publisher. Started into a run already in motion (the simulator's checkpoint says
/// steps were planned: a restart) it comes up latched (restarted) until a reset.
///
/// Every process of a run must use the same rig period, time scale, prefix and domain.
/// Stops on SIGINT/SIGTERM or a shutdown request (a SIGSTOP/SIGCONT pause is no stop). Logs
/// go to stderr (RUST_LOG=debug for every verdict). Exit status: 0 after an orderly stop, 1
/// on an IPC failure, 2 on bad input, 3 the run ended on a latch that outlived its timeout.
// The doc comments below are clap's `--help` text, printed verbatim: `[supervisor]` is the
// rig file's TOML section, not an intra-doc link, and escaping it would show in the help.
#[allow(rustdoc::broken_intra_doc_links)]
#[derive(Parser, Debug)]
#[command(name = "supervisor", version, about, verbatim_doc_comment)]
struct Cli {
    /// Rig description (TOML) with the [supervisor] thresholds; default: the paper's 4-bay
    /// rig (embedded).
    #[arg(long, value_name = "FILE")]
    rig: Option<PathBuf>,
    #[command(flatten)]
    run: startup::RunArgs,
    #[command(flatten)]
    spin: startup::spin::SpinArgs,
}

/// Why the loop stopped with an error.
#[derive(Debug, thiserror::Error)]
enum RunError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    #[error(transparent)]
    Startup(#[from] startup::StartupError),
    #[error("the WaitSet failed: {0:?}")]
    WaitSet(WaitSetRunError),
}

fn main() -> ExitCode {
    startup::init_logging();
    let cli = Cli::parse();
    let rig = match Rig::load_or_default(cli.rig.as_deref()) {
        Ok(r) => r,
        Err(e) => {
            error!("{e}");
            return ExitCode::from(2);
        }
    };
    let config = match cli.run.ipc_config(rig.control.period_s) {
        Ok(c) => c,
        Err(e) => {
            error!("{e}");
            return ExitCode::from(2);
        }
    };
    let spinner = match cli.spin.spinner(config.period()) {
        Ok(s) => s,
        Err(e) => {
            error!("{e}");
            return ExitCode::from(2);
        }
    };
    match run(&rig, &config, cli.run.time_scale, &spinner) {
        Ok(None) => ExitCode::SUCCESS,
        Ok(Some(reasons)) => {
            say!("run ended: {reasons}: a latch held the run for supervisor.latch_timeout_s without a reset");
            ExitCode::from(3)
        }
        Err(e) => {
            error!("{e}");
            ExitCode::FAILURE
        }
    }
}

/// The supervisor's output ports and what it published last.
struct Outputs {
    verdicts: ContractPublisher<Verdict>,
    status: ContractPublisher<SupervisorStatus>,
    estop: EmergencyStopNotifier,
    control: ContractPublisher<Control>,
    last_status: Option<SupervisorStatus>,
    last_verdict: Option<(VerdictKind, Reasons)>,
    /// A command was approved (or scaled) since the start.
    approved_once: bool,
    verdict_since_tick: bool,
    /// A latch that held the run too long: it ends, for these reasons.
    ended: Option<Reasons>,
    /// The wall time a latch may hold the run.
    latch_timeout: Duration,
    /// The proxy's latch as last logged.
    proxy_latched: Reasons,
    /// Refused and rejected samples, logged once and then as a count a second.
    refusals: RefusalLog,
    /// From taking a command to its verdict judged and published.
    times: StepTimes,
}

impl Outputs {
    fn apply(&mut self, sup: &mut Supervisor, effects: Effects) -> Result<bool, TransportError> {
        if effects.estop {
            error!(latched = %sup.latched(), "EMERGENCY STOP latched; a reset (vgt reset) is needed");
            if let Err(e) = self.estop.trigger() {
                error!("cannot trigger the estop event: {e}");
            }
        }
        if effects.reset {
            info!("reset: latched faults cleared");
        }
        if let Some(v) = effects.verdict {
            self.publish_verdict(sup, &v)?;
        }
        Ok(effects.shutdown)
    }

    fn publish_verdict(&mut self, sup: &mut Supervisor, v: &Verdict) -> Result<(), TransportError> {
        let published = self.verdicts.publish(v)?;
        self.times.record_notify(published.notify);
        sup.on_published(v, published.sequence);
        self.verdict_since_tick = true;
        let kind = v.kind().unwrap_or(VerdictKind::Held);
        let reasons = v.reasons().unwrap_or(Reasons::CONTRACT_VIOLATION);
        let step = v.header.step;
        if self.last_verdict != Some((kind, reasons)) {
            self.approved_once |= matches!(kind, VerdictKind::Approved | VerdictKind::Scaled);
            match kind {
                VerdictKind::Approved => info!(step, "approving commands"),
                VerdictKind::Scaled => {
                    info!(step, scale = v.scale, %reasons, "scaling commands")
                }
                // Before the first command is approved the simulator's first plan may take
                // longer than a period: an expected start-up hold, not a warning.
                VerdictKind::Held if !self.approved_once => {
                    info!(step, %reasons, "holding until the first command is approved")
                }
                VerdictKind::Held => warn!(step, %reasons, "holding"),
                VerdictKind::EmergencyStop => error!(step, %reasons, "emergency stop"),
            }
            self.last_verdict = Some((kind, reasons));
        }
        debug!(
            step,
            %kind,
            %reasons,
            scale = v.scale,
            command = v.command_sequence,
            subscribers = published.subscribers,
            "verdict"
        );
        Ok(())
    }

    /// Publishes the status when its mode or latched faults changed (what an operator's
    /// reset or emergency stop waits for), or `force`: once per period, with the counters.
    /// Not after every verdict: the proxy, waiting for the verdict, may share the core.
    fn publish_status(&mut self, sup: &Supervisor, force: bool) -> Result<(), TransportError> {
        let changed = self
            .last_status
            .is_none_or(|s| s.mode != sup.mode().raw() || s.latched_faults != sup.latched().bits());
        if !(changed || force) {
            return Ok(());
        }
        let status = sup.status(monotonic_ns()?);
        if self.last_status.map(|s| s.mode) != Some(status.mode) {
            info!(mode = %sup.mode(), latched = %sup.latched(), "mode");
        }
        self.status.publish(&status)?;
        self.last_status = Some(status);
        Ok(())
    }

    /// Once per period: the status, and a keep-alive on the verdict service when no verdict
    /// went out (the proxy tells a silent supervisor from a silent simulator). A latch that
    /// held the run too long ends it here: true to stop.
    fn tick(&mut self, sup: &mut Supervisor) -> Result<bool, TransportError> {
        let timeout = u64::try_from(self.latch_timeout.as_nanos()).unwrap_or(u64::MAX);
        if let Some(reasons) = sup.latch_expired(monotonic_ns()?, timeout) {
            error!(
                %reasons,
                timeout_s = self.latch_timeout.as_secs_f64(),
                "a latch held the run without a reset for supervisor.latch_timeout_s: ending the run"
            );
            sup.end(reasons);
            let mut c = Control::new(
                sup.status(0).header.step,
                monotonic_ns()?,
                ControlCommand::Shutdown,
                std::process::id(),
            );
            c.reasons = reasons.bits();
            self.control.publish(&c)?;
            self.ended = Some(reasons);
            return Ok(true);
        }
        self.publish_status(sup, true)?;
        if !self.verdict_since_tick {
            self.verdicts.heartbeat()?;
        }
        self.verdict_since_tick = false;
        Ok(false)
    }
}

/// The input ports and their WaitSet attachments.
struct Inputs<'w, 'a> {
    states: &'a ContractSubscriber<ActuatorState>,
    commands: &'a ContractSubscriber<JointRates>,
    controls: &'a ContractSubscriber<Control>,
    state_guard: WaitSetGuard<'w, 'a, Ipc>,
    command_guard: WaitSetGuard<'w, 'a, Ipc>,
    control_guard: WaitSetGuard<'w, 'a, Ipc>,
    tick: WaitSetGuard<'w, 'static, Ipc>,
    /// The spin option: the commands are the input it spins for.
    spinner: &'a Spinner,
}

impl Inputs<'_, '_> {
    /// Handles one WaitSet attachment, or an input seen while spinning (`None`: its event
    /// is taken by a later wake-up); true: stop (shutdown requested).
    fn on_wake(
        &self,
        id: Option<&WaitSetAttachmentId<Ipc>>,
        sup: &mut Supervisor,
        out: &mut Outputs,
    ) -> Result<bool, TransportError> {
        let Some(id) = id else {
            self.drain_states(sup, out)?;
            self.drain_commands(sup, out)?;
            return Ok(false);
        };
        // Take the events of the listener that woke the WaitSet (only that one: the WaitSet
        // resets a deadline when its listener wakes it).
        if id.has_event_from(&self.control_guard) {
            self.controls.take_events()?;
        }
        if id.has_event_from(&self.state_guard) {
            self.states.take_events()?;
        }
        if id.has_event_from(&self.command_guard) {
            self.commands.take_events()?;
        }
        // Inputs in causal order, whichever woke us: requests, actuator states, then the
        // commands computed from them (a command must meet the state it was computed from).
        let mut stop = self.drain_controls(sup, out)?;
        self.drain_states(sup, out)?;
        self.drain_commands(sup, out)?;
        if id.has_missed_deadline(&self.state_guard) {
            let before = sup.mode();
            let effects = sup.on_proxy_silent();
            out.apply(sup, effects)?;
            if before != sup.mode() {
                warn!("the actuator proxy is silent (no actuator state for two periods)");
            }
        }
        if id.has_missed_deadline(&self.command_guard) {
            let before = sup.mode();
            let effects = sup.on_simulator_silent(monotonic_ns()?);
            stop |= out.apply(sup, effects)?;
            if before != sup.mode() {
                warn!("the simulator is silent (no command for two periods)");
            }
        }
        if sup.proxy_latched() != out.proxy_latched {
            out.proxy_latched = sup.proxy_latched();
            match out.proxy_latched {
                r if r.is_empty() => info!("the actuator proxy's latch cleared"),
                r => warn!(reasons = %r, "the actuator proxy holds, latched"),
            }
        }
        if id.has_event_from(&self.tick) {
            stop |= out.tick(sup)?;
        } else {
            out.publish_status(sup, false)?;
        }
        Ok(stop)
    }

    fn drain_controls(
        &self,
        sup: &mut Supervisor,
        out: &mut Outputs,
    ) -> Result<bool, TransportError> {
        let mut stop = false;
        loop {
            let effects = match self.controls.receive() {
                Ok(Some(sample)) => {
                    let c = sample.payload();
                    let command = c.command().map(|c| c.as_str()).unwrap_or("?");
                    info!(command, origin_pid = c.origin_pid, "control request");
                    sup.on_control(c)
                }
                Ok(None) => break,
                Err(e @ TransportError::Contract { error, .. }) => {
                    out.refusals.log("control request", &e);
                    sup.on_control_rejected(error)
                }
                Err(e) => return Err(e),
            };
            stop |= out.apply(sup, effects)?;
        }
        Ok(stop)
    }

    fn drain_states(&self, sup: &mut Supervisor, out: &mut Outputs) -> Result<(), TransportError> {
        loop {
            let effects = match self.states.receive() {
                Ok(Some(sample)) => sup.on_state(sample.payload()),
                Ok(None) => break,
                Err(e @ TransportError::ForeignPublisher { .. }) => {
                    out.refusals.log("actuator state", &e);
                    sup.on_foreign();
                    continue;
                }
                Err(e @ TransportError::Contract { error, .. }) => {
                    out.refusals.log("actuator state", &e);
                    sup.on_state_rejected(error)
                }
                Err(e) => return Err(e),
            };
            out.apply(sup, effects)?;
        }
        Ok(())
    }

    fn drain_commands(
        &self,
        sup: &mut Supervisor,
        out: &mut Outputs,
    ) -> Result<(), TransportError> {
        loop {
            // A command is published after the state it was computed from, so that state is
            // in our queue by now even if it arrived after this wake's state drain.
            self.drain_states(sup, out)?;
            let effects = match self.commands.receive() {
                Ok(Some(sample)) => {
                    let taken = Instant::now();
                    self.spinner.arrived(taken);
                    let effects = sup.on_command(sample.payload(), monotonic_ns()?);
                    let computed = taken.elapsed();
                    out.apply(sup, effects)?;
                    out.times.record(computed, taken.elapsed());
                    continue;
                }
                Ok(None) => break,
                Err(e @ TransportError::ForeignPublisher { .. }) => {
                    out.refusals.log("command", &e);
                    sup.on_foreign();
                    continue;
                }
                Err(e @ TransportError::Contract { error, .. }) => {
                    out.refusals.log("command", &e);
                    sup.on_command_rejected(error, monotonic_ns()?)
                }
                Err(e) => return Err(e),
            };
            out.apply(sup, effects)?;
        }
        Ok(())
    }
}

/// Runs until a stop; `Some(reasons)` when a latch that outlived its timeout ended the run.
fn run(
    rig: &Rig,
    config: &IpcConfig,
    time_scale: f64,
    spinner: &Spinner,
) -> Result<Option<Reasons>, RunError> {
    let node = startup::open_node(config, "supervisor")?;
    // Held open so that the simulator's checkpoint outlives a simulator that dies. A
    // checkpoint on it already: the simulator has planned steps, so this supervisor was
    // (re)started into a run in motion.
    let checkpoints = node.checkpoint_board()?;
    let restarted = checkpoints.read()?;
    // Only the proxy's states and the simulator's commands are judged.
    let states = node.subscriber_from::<ActuatorState>("actuator_proxy")?;
    let commands = node.subscriber_from::<JointRates>("simulator")?;
    let controls = node.subscriber::<Control>()?;
    let mut out = Outputs {
        verdicts: node.publisher::<Verdict>()?,
        status: node.publisher::<SupervisorStatus>()?,
        estop: node.estop_notifier()?,
        control: node.publisher::<Control>()?,
        last_status: None,
        last_verdict: None,
        approved_once: false,
        verdict_since_tick: false,
        ended: None,
        latch_timeout: Duration::from_secs_f64(rig.supervisor.latch_timeout_s / time_scale),
        proxy_latched: Reasons::EMPTY,
        refusals: RefusalLog::default(),
        times: StepTimes::new(),
    };
    let waitset = node.waitset()?;
    let inputs = Inputs {
        states: &states,
        commands: &commands,
        controls: &controls,
        state_guard: states.attach_to(&waitset)?,
        command_guard: commands.attach_to(&waitset)?,
        control_guard: controls.attach_to(&waitset)?,
        tick: waitset
            .attach_interval(config.period())
            .map_err(TransportError::Attach)?,
        spinner,
    };
    let limits = Limits::from_rig(rig);
    let mut sup = Supervisor::new(limits);
    if let Some(cp) = restarted {
        sup.restarted();
        warn!(
            checkpoint_step = cp.header.step,
            "started into a run in motion (the simulator has planned steps): latched as restarted until a reset (vgt reset)"
        );
    }
    out.publish_status(&sup, true)?;
    info!(
        prefix = %config.prefix(),
        domain = config.domain().unwrap_or("(iceoryx2 default)"),
        period_ms = config.period().as_secs_f64() * 1e3,
        deadline_ms = 2.0 * config.period().as_secs_f64() * 1e3,
        axes = limits.axis_count,
        rated_speed_m_per_s = limits.rated_speed_m_per_s,
        following_error_limit_m = limits.following_error_limit_m,
        "supervisor ready"
    );

    let mut failure = None;
    let started = Instant::now();
    // The commands come a few tens of microseconds after the states: a window around the
    // command's due instant catches both.
    let ready = || {
        states.subscriber().has_samples().unwrap_or(false)
            || commands.subscriber().has_samples().unwrap_or(false)
    };
    let result = startup::spin::run(&waitset, spinner, ready, |wake| {
        let id = match &wake {
            Wake::Event(id) => Some(id),
            Wake::Spun => None,
        };
        match inputs.on_wake(id, &mut sup, &mut out) {
            Ok(false) => CallbackProgression::Continue,
            Ok(true) => CallbackProgression::Stop,
            Err(e) => {
                failure = Some(e);
                CallbackProgression::Stop
            }
        }
    });
    sup.stop();
    match (&result, &failure) {
        (_, Some(_)) => {}
        (Ok(WaitSetRunResult::TerminationRequest), _) => {
            info!("termination requested, stopping")
        }
        (Ok(_), None) => info!("shutdown requested, stopping"),
        (Err(_), None) => {}
    }
    if let Err(e) = out.publish_status(&sup, true) {
        warn!("cannot publish the final status: {e}");
    }
    let s = sup.status(0);
    info!(
        commands = s.commands_checked,
        approved = s.approved,
        scaled = s.scaled,
        held = s.held,
        emergency_stops = s.emergency_stops,
        missed_deadlines_simulator = s.missed_deadlines_simulator,
        missed_deadlines_proxy = s.missed_deadlines_proxy,
        contract_violations = s.contract_violations,
        resets = s.resets,
        spin = %startup::spin::report(spinner, started.elapsed()),
        step_times = %out.times,
        "supervisor stopped"
    );
    // For the launcher's summary.
    say!("supervisor: stopped; step times: {}", out.times);
    if let Some(e) = failure {
        return Err(e.into());
    }
    result.map(|_| out.ended).map_err(RunError::WaitSet)
}
