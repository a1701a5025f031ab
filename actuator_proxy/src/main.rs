//! actuator_proxy: the bus master of the VGT rig's motor control processors.
//! See `docs/bus.md`.

use actuator_proxy::config::ProxyConfig;
use actuator_proxy::profile::Profile;
use actuator_proxy::proxy::{ActuatorProxy, StepReport};
use actuator_proxy::trio::{Schedule, Trio};
use bus_protocol::line;
use bus_protocol::registers::{MotionState, StopCause};
use clap::Parser;
use controller::rig::Rig;
use shared_types::transport::iceoryx2::prelude::CallbackProgression;
use shared_types::transport::iceoryx2::waitset::WaitSetRunResult;
use shared_types::transport::monotonic_ns;
use shared_types::{ActuatorState, Control, ControlCommand, Reasons, Verdict};
use startup::{esay, say, RefusalLog, Refused};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Drives the rig's actuators over the motor processor bus (Modbus RTU).
///
/// It opens the serial device given by --bus (a real port such as /dev/ttyUSB0, or the
/// device printed by rig_emulator), identifies every control processor (unit ids 1..=6 for
/// the 4-bay rig) and refuses to run if one is missing or speaks another register map.
///
/// By default it joins the process trio over iceoryx2 shared memory (--prefix, --domain,
/// --time-scale; docs/ipc.md): at every step boundary (the rig's control period divided by
/// the time scale, on a fixed grid) it executes only the supervisor's verdict approved (or
/// scaled) for exactly that step, else holds (decelerates every axis to a stop, logged once
/// per episode as "holding: no approval for step k"); then it reads every axis back and
/// publishes the step's actuator state, with the verdict it executed and what it has
/// latched. Only the supervisor's verdicts are executed: a verdict from any other process is
/// refused (logged once with its node id, counted in the state). An emergency stop (the
/// estop event or a Control emergency_stop) stops every axis at once and holds until a
/// Control reset; so does a bus or drive fault, except silence (processors that gave no
/// reply: a line outage, a stalled host) and the drives' watchdog stop, which clear by
/// themselves once every processor answers unchanged (at most 10 times a minute). A Control
/// shutdown, SIGINT or SIGTERM stops the axes and exits; other signals (a SIGSTOP/SIGCONT
/// pause) do not.
///
/// With --identify it prints what it found and every actuator's length and state, then
/// exits. With --profile it drives the length profile on all axes, one step per control
/// period (targets loaded, released together by one broadcast, read back), holds on any
/// fault, and prints (and with --record writes) the read-back.
///
/// Exit status: 0 done (in the trio: after a shutdown request or a signal), 1 could not
/// start (bad arguments, configuration, device, a processor missing, shared memory), 2 a
/// fault stopped the run (the axes were decelerated to a stop; in the trio: the shared
/// memory transport failed while running).
#[derive(Parser, Debug)]
#[command(name = "actuator_proxy", version)]
struct Cli {
    /// Serial device of the motor processor bus.
    #[arg(long, value_name = "DEVICE")]
    bus: String,
    /// Proxy configuration (TOML: [bus], [master], [checks]); defaults apply without it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Rig description (TOML); the paper's rig is built in.
    #[arg(long, value_name = "FILE")]
    rig: Option<PathBuf>,
    #[command(flatten)]
    line: bus_protocol::line::LineArgs,
    /// Length profile to drive (CSV: header t_s,l0_m,...,l11_m; lengths in metres)
    /// instead of joining the trio.
    #[arg(long, value_name = "FILE.csv", conflicts_with = "identify")]
    profile: Option<PathBuf>,
    /// Identify the processors, print every axis, and exit (no shared memory).
    #[arg(long)]
    identify: bool,
    #[command(flatten)]
    run: startup::RunArgs,
    /// Record every step's targets and read-back to this CSV file.
    #[arg(long, value_name = "FILE.csv")]
    record: Option<PathBuf>,
    /// After the profile, wait at most this long for every axis to settle on its target.
    #[arg(long, default_value_t = 30.0, value_name = "SECONDS")]
    settle_timeout_s: f64,
    /// Print one line per step.
    #[arg(long)]
    verbose_steps: bool,
}

fn fail(msg: impl std::fmt::Display) -> ExitCode {
    esay!("actuator_proxy: {msg}");
    ExitCode::from(1)
}

fn state_name(code: u16) -> &'static str {
    match MotionState::from_code(code) {
        Some(MotionState::Stopped) => "stopped",
        Some(MotionState::Loaded) => "loaded",
        Some(MotionState::Accelerating) => "accelerating",
        Some(MotionState::ConstantSpeed) => "constant",
        Some(MotionState::Decelerating) => "decelerating",
        None => "?",
    }
}

fn cause_name(code: u16) -> &'static str {
    match StopCause::from_code(code) {
        Some(StopCause::None) => "-",
        Some(StopCause::Done) => "done",
        Some(StopCause::Decelerated) => "decelerated",
        Some(StopCause::Immediate) => "immediate",
        Some(StopCause::Limit) => "limit",
        Some(StopCause::Alarm) => "alarm",
        Some(StopCause::Watchdog) => "watchdog",
        None => "?",
    }
}

fn print_axes(r: &StepReport) {
    say!("actuator  length_m   pulses  target   state         stop         flags");
    for (i, a) in r.axes().iter().enumerate() {
        say!(
            "{i:>8}  {:.6}  {:>6}  {:>6}   {:<12}  {:<11}  {:#06x}{}",
            a.length_m,
            a.position_pulses,
            a.target_pulses,
            state_name(a.status.motion_state),
            cause_name(a.status.stop_cause),
            a.status.flags,
            if a.fresh { "" } else { "  (not read)" }
        );
    }
}

fn print_faults(r: &StepReport) {
    for f in &r.faults {
        let kind = if f.is_fatal() { "FAULT" } else { "warning" };
        say!("{kind} (step {}): {f}", r.seq);
    }
}

fn main() -> ExitCode {
    startup::init_logging();
    let cli = Cli::parse();
    if !(cli.settle_timeout_s.is_finite() && cli.settle_timeout_s >= 0.0) {
        return fail("--settle-timeout-s must be a duration >= 0");
    }
    let rig = match Rig::load_or_default(cli.rig.as_deref()) {
        Ok(r) => r,
        Err(e) => return fail(format!("rig file: {e}")),
    };
    if let Err(e) = cli.run.wall_period(rig.control.period_s) {
        return fail(e);
    }
    let mut cfg = match &cli.config {
        Some(p) => match ProxyConfig::load(p) {
            Ok(c) => c,
            Err(e) => return fail(e),
        },
        None => ProxyConfig::default(),
    };
    cli.line.apply(&mut cfg.bus);
    if let Err(e) = cfg.validate("command line") {
        return fail(e);
    }
    let profile = match &cli.profile {
        Some(p) => match Profile::load(
            p,
            rig.actuator_count(),
            rig.actuator.soft_min_length_m,
            rig.actuator.soft_max_length_m,
        ) {
            Ok(pr) => Some(pr),
            Err(e) => return fail(e),
        },
        None => None,
    };
    let mut record = match &cli.record {
        Some(p) => match std::fs::File::create(p) {
            Ok(f) => Some(std::io::BufWriter::new(f)),
            Err(e) => return fail(format!("cannot create {}: {e}", p.display())),
        },
        None => None,
    };
    let port = match line::open(&cli.bus, &cfg.bus) {
        Ok(p) => p,
        Err(e) => return fail(e),
    };
    let mut proxy = match ActuatorProxy::connect(port, &rig, &cfg) {
        Ok(p) => p,
        Err(e) => return fail(format!("refusing to run: {e}")),
    };
    if cli.profile.is_none() && !cli.identify {
        return match run_trio(&cli, &rig, &mut proxy) {
            Ok(code) => code,
            Err(e) => {
                proxy.hold();
                esay!("actuator_proxy: {e}; the axes were decelerated to a stop");
                ExitCode::from(e.exit_code)
            }
        };
    }
    for p in proxy.processors() {
        say!(
            "processor {}: PMC-2(98)H id {:#06x}, register map {}.{}, firmware {}, boot {}",
            p.unit,
            p.identity.processor_id,
            p.identity.map_major(),
            p.identity.map_minor(),
            p.identity.firmware,
            p.boot_count
        );
    }
    let Some(profile) = profile else {
        let r = proxy.read_back();
        print_axes(r);
        print_faults(r);
        return if r.has_fatal() {
            ExitCode::from(2)
        } else {
            ExitCode::SUCCESS
        };
    };

    let n = rig.actuator_count();
    if let Some(f) = record.as_mut() {
        let mut h = String::from("t_s,seq,bus_cycle_s,released,holding");
        for i in 0..n {
            h.push_str(&format!(",target{i}_m"));
        }
        for i in 0..n {
            h.push_str(&format!(",l{i}_m"));
        }
        for i in 0..n {
            h.push_str(&format!(",flags{i}"));
        }
        let _ = writeln!(f, "{h}");
    }
    let period = Duration::from_secs_f64(rig.control.period_s);
    let t0 = Instant::now();
    let mut next = t0;
    let mut targets = vec![0.0; n];
    let mut overruns = 0u64;
    let mut steps = 0u64;
    let mut fatal = false;
    let mut settle_started: Option<Instant> = None;
    loop {
        let t = t0.elapsed().as_secs_f64();
        profile.at(t + rig.control.period_s, &mut targets);
        let report = match proxy.step_lengths(&targets) {
            Ok(r) => r,
            Err(e) => {
                esay!("actuator_proxy: step refused: {e}");
                fatal = true;
                break;
            }
        };
        steps += 1;
        if report.bus_cycle_s > rig.control.period_s {
            overruns += 1;
            if overruns == 1 {
                tracing::warn!(
                    "bus cycle {:.1} ms exceeds the control period {:.1} ms (raise the baud rate)",
                    report.bus_cycle_s * 1e3,
                    rig.control.period_s * 1e3
                );
            }
        }
        if cli.verbose_steps {
            let worst = report
                .axes()
                .iter()
                .map(|a| (a.target_pulses - a.position_pulses).abs())
                .max()
                .unwrap_or(0);
            say!(
                "step {:>5} t={:.3}s bus {:.1} ms, largest lag {} pulses{}",
                report.seq,
                t,
                report.bus_cycle_s * 1e3,
                worst,
                if report.faults.is_empty() {
                    ""
                } else {
                    ", faults"
                }
            );
        }
        if let Some(f) = record.as_mut() {
            let mut s = format!(
                "{t:.4},{},{:.6},{},{}",
                report.seq,
                report.bus_cycle_s,
                u8::from(report.released),
                u8::from(report.holding)
            );
            for a in report.axes() {
                s.push_str(&format!(",{:.6}", proxy_length(a.target_pulses, &rig)));
            }
            for a in report.axes() {
                s.push_str(&format!(",{:.6}", a.length_m));
            }
            for a in report.axes() {
                s.push_str(&format!(",{}", a.status.flags));
            }
            let _ = writeln!(f, "{s}");
        }
        print_faults(report);
        if report.has_fatal() {
            fatal = true;
            break;
        }
        if t >= profile.duration_s() {
            if report.all_settled() {
                break;
            }
            let s = *settle_started.get_or_insert_with(Instant::now);
            if s.elapsed().as_secs_f64() > cli.settle_timeout_s {
                esay!(
                    "actuator_proxy: axes did not settle within {} s after the profile",
                    cli.settle_timeout_s
                );
                fatal = true;
                break;
            }
        }
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
    if let Some(f) = record.as_mut() {
        let _ = f.flush();
    }
    let r = if fatal && !proxy.holding() {
        proxy.hold()
    } else {
        proxy.read_back()
    };
    say!(
        "steps {steps}, overruns {overruns}, bus: {} transactions, {} retries, {} timeouts, {} CRC errors, {} malformed, {} resyncs, {} stray bytes",
        r.stats.transactions,
        r.stats.retries,
        r.stats.timeouts,
        r.stats.crc_errors,
        r.stats.malformed,
        r.stats.resyncs,
        r.stats.stray_bytes
    );
    print_axes(r);
    if fatal {
        say!("actuator_proxy: stopped on a fault; the axes were decelerated to a stop");
        ExitCode::from(2)
    } else {
        say!("actuator_proxy: profile done, every axis settled on its target");
        ExitCode::SUCCESS
    }
}

fn proxy_length(pulses: i32, rig: &Rig) -> f64 {
    rig.actuator.min_length_m + f64::from(pulses) * rig.metres_per_pulse()
}

/// Why the trio loop ended early.
struct TrioError {
    message: String,
    exit_code: u8,
}

impl std::fmt::Display for TrioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

fn at_start<E: std::fmt::Display>(what: &str) -> impl FnOnce(E) -> TrioError + '_ {
    move |e| TrioError {
        message: format!("cannot join the run: {what}: {e}"),
        exit_code: 1,
    }
}

fn running(what: &str) -> impl FnOnce(shared_types::transport::TransportError) -> TrioError + '_ {
    move |e| TrioError {
        message: format!("shared memory failed while running: {what}: {e}"),
        exit_code: 2,
    }
}

/// Counters of the loop (the trio's own are in [`Trio::counters`]).
#[derive(Default)]
struct LoopStats {
    overruns: u64,
    skipped: u64,
    cycle_sum_s: f64,
    cycle_max_s: f64,
    work_max_s: f64,
    verdict_deadlines_missed: u64,
    state_deadlines_missed: u64,
    rejected: u64,
    /// Refused and rejected samples, logged once and then as a count a second.
    refusals: RefusalLog,
}

/// The trio: one step per boundary of the fixed schedule, events handled in between.
fn run_trio(
    cli: &Cli,
    rig: &Rig,
    proxy: &mut ActuatorProxy<serialport::TTYPort>,
) -> Result<ExitCode, TrioError> {
    let scale = cli.run.time_scale;
    let period_s = rig.control.period_s;
    proxy.set_time_scale(scale);
    let config = cli
        .run
        .ipc_config(period_s)
        .map_err(at_start("configuration"))?;
    let wall_period = config.period();
    let node = startup::open_node(&config, "actuator_proxy").map_err(at_start("node"))?;
    // Only the supervisor's verdicts are ever executed.
    let verdicts = node
        .subscriber_from::<Verdict>("supervisor")
        .map_err(at_start("verdicts"))?;
    // Held open so that the simulator's checkpoint outlives a simulator that dies.
    let _checkpoints = node.checkpoint_board().map_err(at_start("checkpoint"))?;
    let control = node.subscriber::<Control>().map_err(at_start("control"))?;
    let estop = node.estop_listener().map_err(at_start("estop"))?;
    let mut states = node
        .publisher::<ActuatorState>()
        .map_err(at_start("actuator states"))?;
    let waitset = node.waitset().map_err(at_start("waitset"))?;
    let verdict_guard = verdicts.attach_to(&waitset).map_err(at_start("waitset"))?;
    let control_guard = control.attach_to(&waitset).map_err(at_start("waitset"))?;
    let estop_guard = estop.attach_to(&waitset).map_err(at_start("waitset"))?;

    let mut trio = Trio::new(proxy, period_s);
    let mut stats = LoopStats::default();
    let mut shutdown = false;
    let mut supervisor_silent = false;
    let mut last_overrun_log: Option<Instant> = None;
    let mut overruns_logged = 0u64;
    tracing::info!(
        prefix = %config.prefix(),
        period_ms = wall_period.as_secs_f64() * 1e3,
        time_scale = scale,
        axes = proxy.axis_count(),
        "actuator proxy joined the run"
    );
    let mut schedule = Schedule::new(Instant::now(), wall_period);
    loop {
        if let Some(due) = schedule.take(Instant::now()) {
            if due.skipped > 0 {
                stats.skipped += due.skipped;
                tracing::warn!(
                    step = due.step,
                    skipped = due.skipped,
                    "step boundaries missed entirely (the host stalled); their steps are skipped"
                );
            }
            // Verdicts already here whose events the next wait takes.
            drain_verdicts(&verdicts, &mut trio, &mut stats, &mut supervisor_silent);
            let boundary = schedule.boundary(due.step);
            let step = trio.step(proxy, due.step, boundary, || monotonic_ns().unwrap_or(0));
            stats.cycle_sum_s += step.bus_cycle_s;
            stats.cycle_max_s = stats.cycle_max_s.max(step.bus_cycle_s);
            // Known before publishing (which takes microseconds), so the state says it.
            let overran = Instant::now() > schedule.boundary(due.step + 1);
            stats.overruns += u64::from(overran);
            trio.set_loop_counters(stats.overruns, stats.skipped);
            match states.publish(trio.state()) {
                Ok(p) if p.missed_deadline => stats.state_deadlines_missed += 1,
                Ok(_) => {}
                Err(e) => return Err(running("publishing the actuator state")(e)),
            }
            let done = Instant::now();
            let work = done.saturating_duration_since(schedule.boundary(due.step));
            stats.work_max_s = stats.work_max_s.max(work.as_secs_f64());
            if overran {
                let quiet = last_overrun_log.is_some_and(|t| t.elapsed() < Duration::from_secs(1));
                if !quiet {
                    tracing::warn!(
                        step = due.step,
                        overruns = stats.overruns,
                        since_last_log = stats.overruns - overruns_logged,
                        "step overran the period: {:.1} ms from its boundary (bus cycle {:.1} ms), period {:.1} ms",
                        work.as_secs_f64() * 1e3,
                        step.bus_cycle_s * 1e3,
                        wall_period.as_secs_f64() * 1e3
                    );
                    last_overrun_log = Some(done);
                    overruns_logged = stats.overruns;
                }
            }
            continue;
        }
        // Events until the last millisecond before the boundary, then a precise sleep and
        // a look (without blocking) at what came meanwhile.
        let timeout = schedule.waitset_timeout(Instant::now());
        let result = waitset.wait_and_process_once_with_timeout(
            |id| {
                if id.has_event_from(&estop_guard) {
                    if let Ok(ev) = estop.take_events() {
                        if ev.emergency_stops > 0 {
                            trio.emergency_stop(proxy, "estop event", Reasons::LATCHED);
                        }
                    }
                }
                if id.has_event_from(&control_guard) {
                    let _ = control.take_events();
                    loop {
                        match control.receive() {
                            Ok(Some(c)) => match c.payload().command() {
                                Ok(ControlCommand::EmergencyStop) => {
                                    trio.emergency_stop(
                                        proxy,
                                        "control request",
                                        Reasons::OPERATOR_ESTOP,
                                    );
                                }
                                Ok(ControlCommand::Reset) => {
                                    trio.reset(proxy);
                                }
                                Ok(ControlCommand::Shutdown) => {
                                    tracing::info!(
                                        origin_pid = c.payload().origin_pid,
                                        reasons = %c.payload().reasons().unwrap_or_default(),
                                        "shutdown requested"
                                    );
                                    shutdown = true;
                                    return CallbackProgression::Stop;
                                }
                                Err(_) => {}
                            },
                            Ok(None) => break,
                            Err(e) if e.contract_violation().is_some() => {
                                stats.rejected += 1;
                                tracing::warn!("control request rejected: {e}");
                            }
                            Err(e) => {
                                tracing::error!("control requests: {e}");
                                break;
                            }
                        }
                    }
                }
                if id.has_event_from(&verdict_guard) {
                    let _ = verdicts.take_events();
                    drain_verdicts(&verdicts, &mut trio, &mut stats, &mut supervisor_silent);
                }
                if id.has_missed_deadline(&verdict_guard) {
                    stats.verdict_deadlines_missed += 1;
                    if !supervisor_silent {
                        supervisor_silent = true;
                        tracing::warn!(
                            "no verdict within two periods: is the supervisor running? (holding)"
                        );
                    }
                }
                CallbackProgression::Continue
            },
            timeout,
        );
        match result {
            Ok(WaitSetRunResult::TerminationRequest) => {
                tracing::info!("termination signal");
                break;
            }
            // A signal broke the wait (e.g. SIGCONT after a SIGSTOP): not a stop request.
            Ok(WaitSetRunResult::Interrupt) => {}
            Ok(WaitSetRunResult::StopRequest) if shutdown => break,
            Ok(_) => {}
            Err(e) => {
                return Err(TrioError {
                    message: format!("shared memory failed while running: waitset: {e:?}"),
                    exit_code: 2,
                })
            }
        }
    }
    let r = proxy.hold();
    let faults = r.faults.len();
    let c = *trio.counters();
    let steps = c.steps.max(1) as f64;
    say!(
        "actuator_proxy: stopped after {} steps: executed {}, held {} ({} episodes), missed deadlines {}, emergency stops {}, resets {}, latches cleared by themselves {}, refused {}, foreign verdicts refused {}, overruns {}, skipped {}; bus cycle mean {:.1} ms, max {:.1} ms; step work max {:.1} ms of {:.1} ms; verdict deadlines missed {}, state deadlines missed {}; bus retries {}, CRC errors {}, timeouts {}; the axes were decelerated to a stop",
        c.steps,
        c.executed,
        c.held,
        c.hold_episodes,
        c.missed_deadlines,
        c.emergency_stops,
        c.resets,
        c.recoveries,
        c.refused,
        c.foreign_verdicts,
        stats.overruns,
        stats.skipped,
        stats.cycle_sum_s / steps * 1e3,
        stats.cycle_max_s * 1e3,
        stats.work_max_s * 1e3,
        wall_period.as_secs_f64() * 1e3,
        stats.verdict_deadlines_missed,
        stats.state_deadlines_missed,
        r.stats.retries,
        r.stats.crc_errors,
        r.stats.timeouts,
    );
    if faults > 0 {
        tracing::warn!(faults, "faults seen while stopping");
    }
    Ok(ExitCode::SUCCESS)
}

fn drain_verdicts(
    verdicts: &shared_types::transport::ContractSubscriber<Verdict>,
    trio: &mut Trio,
    stats: &mut LoopStats,
    supervisor_silent: &mut bool,
) {
    loop {
        let bindings = verdicts.stats().bindings;
        match verdicts.receive() {
            Ok(Some(v)) => {
                if verdicts.stats().bindings != bindings {
                    tracing::info!(
                        bound_to = ?verdicts.bound_to(),
                        "executing the verdicts of this supervisor"
                    );
                }
                trio.offer_verdict(v.payload());
                if *supervisor_silent {
                    *supervisor_silent = false;
                    tracing::info!("verdicts arrive again");
                }
            }
            Ok(None) => break,
            Err(e) => match stats.refusals.log("verdict", &e) {
                Refused::Foreign => trio.refuse_verdict(),
                Refused::Broken(_) => stats.rejected += 1,
                Refused::Other => break,
            },
        }
    }
}
