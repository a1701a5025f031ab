//! `simulator`: the paper's simulator process. Each actuator state (step k) it receives is
//! answered with the joint rates for step k+1, computed one step ahead of execution.

use clap::Parser;
use controller::control::{ControlError, Controller};
use controller::rig::Rig;
use controller::scenario::Scenario;
use shared_types::transport::iceoryx2::prelude::CallbackProgression;
use shared_types::transport::monotonic_ns;
use shared_types::{ActuatorState, Control, ControlCommand, JointRates, ScenarioStage};
use simulator::SimulatorCore;
use startup::spin::Wake;
use startup::step_time::StepTimes;
use startup::{esay, say, RefusalLog};
use std::path::PathBuf;
use std::process::ExitCode;

/// The VGT simulator process: plans every next control step of the running scenario.
///
/// It waits for the actuator proxy's state of step k (shared memory, iceoryx2), predicts
/// the lengths at the end of step k from what the proxy says it executed in step k,
/// computes the rates for step k+1 and publishes them for the supervisor to check. Only the
/// proxy's states are taken (a second process publishing states is refused and logged).
///
/// Stage 1's plan is made from the first state on a thread of its own; until it is ready
/// every state is answered at once with a hold (zero rates, stage idle), so no command is
/// late however long the plan takes.
///
/// After every step it leaves a checkpoint (its model of the structure and its progress) in
/// the run's shared memory; a simulator started into a running trio, after one died, goes
/// on from it. Stops on SIGINT/SIGTERM or a shutdown request, not on other signals (a
/// SIGSTOP/SIGCONT pause is no stop).
#[derive(Parser, Debug)]
#[command(name = "simulator", version, about, long_about)]
struct Args {
    /// Shipped scenario name or scenario file.
    #[arg(long, default_value = "docking")]
    scenario: String,
    /// Rig description (TOML); default: the paper's 4-bay rig.
    #[arg(long, value_name = "FILE")]
    rig: Option<PathBuf>,
    #[command(flatten)]
    run: startup::RunArgs,
    #[command(flatten)]
    spin: startup::spin::SpinArgs,
}

fn main() -> ExitCode {
    startup::init_logging();
    let args = Args::parse();
    match run(&args) {
        Ok(code) => code,
        Err(e) => {
            esay!("simulator: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(args: &Args) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let rig = Rig::load_or_default(args.rig.as_deref())?;
    let scenario = Scenario::load(&args.scenario, &rig)?;
    let wall_period = args.run.wall_period(rig.control.period_s)?;
    let config = args.run.id.ipc_config(wall_period)?;
    let spinner = args.spin.spinner(wall_period)?;
    let node = startup::open_node(&config, "simulator")?;
    // Only the proxy's states: they say what it executed, which is what the next step
    // starts from.
    let states = node.subscriber_from::<ActuatorState>("actuator_proxy")?;
    let control = node.subscriber::<Control>()?;
    let mut rates = node.publisher::<JointRates>()?;
    let mut board = node.checkpoint_board()?;
    let waitset = node.waitset()?;
    let state_guard = states.attach_to(&waitset)?;
    let control_guard = control.attach_to(&waitset)?;

    let mut core = match board.read()? {
        Some(cp) => {
            let core = SimulatorCore::resume(&rig, &scenario, &cp)?;
            tracing::warn!(
                step = cp.header.step,
                stage = %cp.stage().map_or("?", |s| s.as_str()),
                "resuming the run from the checkpoint a previous simulator left"
            );
            core
        }
        // Stage 1's plan is made on a thread of its own while the structure holds still
        // (SimulatorCore::plan_apart): the first commands come in time however long it takes.
        None => SimulatorCore::new(&rig, &scenario).plan_apart(),
    };
    let mut planning: Option<std::thread::JoinHandle<Result<Controller, ControlError>>> = None;
    let mut resumed_at = core.last_step();
    tracing::info!(scenario = %scenario.name, prefix = %config.prefix(), period_ms = wall_period.as_secs_f64() * 1e3, "simulator ready");

    let mut missed = 0u64;
    let mut failure: Option<String> = None;
    let mut announced = false;
    let mut refusals = RefusalLog::default();
    let mut times = StepTimes::new();
    let started = std::time::Instant::now();
    let ready = || states.subscriber().has_samples().unwrap_or(false);
    startup::spin::run(&waitset, &spinner, ready, |wake| {
        // Wake::Spun: a state was seen while spinning; its event comes with a later wake-up.
        if let Wake::Event(id) = wake {
            if id.has_event_from(&control_guard) {
                let _ = control.take_events();
                while let Ok(Some(c)) = control.receive() {
                    if matches!(c.payload().command(), Ok(ControlCommand::Shutdown)) {
                        let why = c.payload().reasons().unwrap_or_default();
                        tracing::info!(reasons = %why, "shutdown requested");
                        return CallbackProgression::Stop;
                    }
                }
            }
            if id.has_missed_deadline(&state_guard) {
                missed += 1;
                tracing::warn!(missed, "no actuator state within two periods");
            }
            if !id.has_event_from(&state_guard) {
                return CallbackProgression::Continue;
            }
            let _ = states.take_events();
        }
        loop {
            let state = match states.receive() {
                Ok(Some(s)) => {
                    spinner.arrived(std::time::Instant::now());
                    *s.payload()
                }
                Ok(None) => break,
                Err(e) => {
                    refusals.log("actuator state", &e);
                    continue;
                }
            };
            let k = state.header.step;
            if core.last_step().is_some_and(|last| k < last) {
                tracing::warn!(
                    step = k,
                    "the actuator proxy counts from step {k} again (restarted)"
                );
            }
            if let Some(r) = resumed_at.take().filter(|r| k > r + 1) {
                tracing::warn!(
                    held = k - r - 1,
                    "resumed at step {k}: the steps since the checkpoint were held"
                );
            }
            if planning.as_ref().is_some_and(|p| p.is_finished()) {
                match planning.take().map(std::thread::JoinHandle::join) {
                    Some(Ok(Ok(controller))) => {
                        tracing::info!(step = k, "stage 1 planned: the run starts moving");
                        core.install(controller);
                    }
                    Some(Ok(Err(e))) => {
                        failure = Some(format!("controller: {e}"));
                        return CallbackProgression::Stop;
                    }
                    _ => {
                        failure = Some("the stage-1 planning thread panicked".into());
                        return CallbackProgression::Stop;
                    }
                }
            }
            let stamp = monotonic_ns().unwrap_or(0);
            let taken = std::time::Instant::now();
            let out = match core.on_state(&state, stamp) {
                Ok(Some(out)) => out,
                Ok(None) => continue,
                Err(e) => {
                    failure = Some(e.to_string());
                    return CallbackProgression::Stop;
                }
            };
            let computed = taken.elapsed();
            match rates.publish(&out) {
                Ok(published) => times.record_notify(published.notify),
                Err(e) => {
                    failure = Some(format!("publishing joint rates: {e}"));
                    return CallbackProgression::Stop;
                }
            }
            times.record(computed, taken.elapsed());
            if let (None, Some(lengths)) = (&planning, core.plan_request()) {
                let (rig, scenario, lengths) = (rig.clone(), scenario.clone(), lengths.to_vec());
                tracing::info!(
                    step = k,
                    "planning stage 1 from the first state; holding still meanwhile"
                );
                let spawned = std::thread::Builder::new()
                    .name("stage-1 plan".into())
                    .spawn(move || Controller::new(&rig, &scenario, &lengths));
                match spawned {
                    Ok(handle) => planning = Some(handle),
                    Err(e) => {
                        failure = Some(format!("starting the stage-1 planning thread: {e}"));
                        return CallbackProgression::Stop;
                    }
                }
            }
            if let Some(cp) = core.checkpoint(stamp) {
                if let Err(e) = board.write(&cp) {
                    failure = Some(format!("writing the checkpoint: {e}"));
                    return CallbackProgression::Stop;
                }
            }
            let done = matches!(
                out.stage(),
                Ok(ScenarioStage::Docked | ScenarioStage::Aborted)
            );
            if done && !announced {
                announced = true;
                let outcome = core.outcome().map_or("?", |o| o.as_str());
                tracing::info!(outcome, step = k, "scenario finished");
                // For the launcher, which reports it.
                say!("outcome: {outcome}");
            }
        }
        CallbackProgression::Continue
    })?;
    if let Some(f) = failure {
        return Err(f.into());
    }
    tracing::info!(
        missed_deadlines = missed,
        spin = %startup::spin::report(&spinner, started.elapsed()),
        step_times = %times,
        "simulator stopped"
    );
    // For the launcher's summary.
    say!("simulator: stopped; step times: {times}");
    Ok(match core.outcome() {
        Some(o) if !o.is_success() => ExitCode::from(1),
        _ => ExitCode::SUCCESS,
    })
}
