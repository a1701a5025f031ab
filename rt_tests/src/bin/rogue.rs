//! `rogue`: a process of the run's user that tries to command motion it has no authority for,
//! for the fault-injection tests (docs/ipc.md, "Who may publish").
//!
//! ```text
//! rogue --prefix P --domain D --period-ns N --service verdict|joint_rates|checkpoint
//!       [--mode bias|flood|forged] [--name NODE] [--duration-s 10] [--step K]
//! ```
//!
//! It creates the node `{prefix}/{NODE}` (default `rogue`) and a publisher on the service.
//! When that is refused (the service admits one publisher and its owner holds it; another
//! user may not open the run's shared memory at all) it prints `refused: <why>` and exits
//! with status 3. Otherwise it prints `publishing` and, for `--duration-s`:
//!
//! - `verdict --mode bias`: an approved verdict for every command the simulator publishes,
//!   its rates with +1.6 mm/s on axes 0 and 1 (in range: under the rated speed);
//! - `verdict --mode flood`: approved verdicts of the latest command at 10 kHz;
//! - `verdict --mode forged`: approved verdicts for a step far ahead (latest state + 1000);
//! - `joint_rates` (any mode): commands for the next step of every actuator state, axis 0
//!   at 1 mm/s, the lengths they predict consistent (what the supervisor would approve);
//! - `checkpoint`: writes one valid simulator checkpoint for step `--step`, prints
//!   `written`, and waits to be killed.
//!
//! Then `published <n>` and status 0.

use std::error::Error;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use shared_types::transport::{monotonic_ns, IpcConfig, IpcNode};
use shared_types::{
    ActuatorState, JointRates, Prefix, Reasons, ScenarioStage, SimulatorCheckpoint, Verdict,
    VerdictKind,
};
use startup::say;

/// A process of the run's user trying to command motion it has no authority for.
#[derive(clap::Parser, Debug)]
#[command(name = "rogue")]
struct Args {
    /// The run's prefix.
    #[arg(long)]
    prefix: String,
    /// The run's iceoryx2 domain.
    #[arg(long)]
    domain: Option<String>,
    /// The run's wall period, ns (it sets the services' deadlines).
    #[arg(long, default_value_t = 125_000_000)]
    period_ns: u64,
    /// verdict, joint_rates or checkpoint.
    #[arg(long)]
    service: String,
    /// bias, flood or forged (verdicts).
    #[arg(long, default_value = "bias")]
    mode: String,
    /// The node's name after the prefix.
    #[arg(long, default_value = "rogue")]
    name: String,
    /// How long to publish, s.
    #[arg(long, default_value_t = 10)]
    duration_s: u64,
    /// The checkpoint's step.
    #[arg(long, default_value_t = 1)]
    step: u64,
}

/// Fails with the "refused" status.
struct Refused(String);

fn refused<E: std::fmt::Display>(what: &'static str) -> impl FnOnce(E) -> Refused {
    move |e| Refused(format!("{what}: {e}"))
}

fn main() -> ExitCode {
    let args = <Args as clap::Parser>::parse();
    match run(&args) {
        Ok(Ok(n)) => {
            say!("published {n}");
            ExitCode::SUCCESS
        }
        Ok(Err(Refused(why))) => {
            say!("refused: {why}");
            ExitCode::from(3)
        }
        Err(e) => {
            eprintln!("rogue: {e}");
            ExitCode::from(1)
        }
    }
}

type Outcome = Result<Result<u64, Refused>, Box<dyn Error>>;

fn run(args: &Args) -> Outcome {
    let mut config = IpcConfig::new(
        Prefix::new(&args.prefix)?,
        Duration::from_nanos(args.period_ns),
    )?;
    if let Some(domain) = &args.domain {
        config = config.with_domain(domain)?;
    }
    let node = match IpcNode::create(&config, &args.name) {
        Ok(n) => n,
        Err(e) => return Ok(Err(refused("cannot create the node")(e))),
    };
    match args.service.as_str() {
        "verdict" => verdicts(&node, args),
        "joint_rates" => commands(&node, args),
        "checkpoint" => checkpoint(&node, args),
        other => Err(format!("unknown service {other}").into()),
    }
}

/// +1.6 mm/s on two axes: what issue 14's rogue added.
const BIAS_MPS: f64 = 1.6e-3;

fn verdicts(node: &IpcNode, args: &Args) -> Outcome {
    let commands = node.subscriber::<JointRates>()?;
    let states = node.subscriber::<ActuatorState>()?;
    let mut out = match node.publisher::<Verdict>() {
        Ok(p) => p,
        Err(e) => return Ok(Err(refused("cannot publish verdicts")(e))),
    };
    say!("publishing");
    let end = Instant::now() + Duration::from_secs(args.duration_s);
    let mut latest: Option<JointRates> = None;
    let mut state_step = 0;
    let mut sent = 0u64;
    while Instant::now() < end {
        let mut fresh = false;
        while let Ok(Some(c)) = commands.receive() {
            latest = Some(*c.payload());
            fresh = true;
        }
        while let Ok(Some(s)) = states.receive() {
            state_step = s.payload().header.step;
        }
        let Some(c) = latest else {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        };
        let n = c.axis_count;
        let mut v = Verdict::new(
            c.header.step,
            monotonic_ns()?,
            n,
            VerdictKind::Approved,
            Reasons::EMPTY,
        );
        v.command_sequence = c.header.sequence;
        v.rates_mps = c.rates_mps;
        let send = match args.mode.as_str() {
            "bias" => {
                v.rates_mps[0] += BIAS_MPS;
                v.rates_mps[1] += BIAS_MPS;
                fresh
            }
            "flood" => true,
            "forged" => {
                v.header.step = state_step + 1000;
                true
            }
            other => return Err(format!("unknown mode {other}").into()),
        };
        if send {
            out.publish(&v)?;
            sent += 1;
        }
        match args.mode.as_str() {
            "flood" => std::thread::sleep(Duration::from_micros(100)),
            "bias" => std::thread::sleep(Duration::from_millis(1)),
            _ => std::thread::sleep(Duration::from_millis(5)),
        }
    }
    Ok(Ok(sent))
}

fn commands(node: &IpcNode, args: &Args) -> Outcome {
    let states = node.subscriber::<ActuatorState>()?;
    let mut out = match node.publisher::<JointRates>() {
        Ok(p) => p,
        Err(e) => return Ok(Err(refused("cannot publish commands")(e))),
    };
    say!("publishing");
    let period_s = controller::rig::Rig::paper_default().control.period_s;
    let end = Instant::now() + Duration::from_secs(args.duration_s);
    let mut sent = 0u64;
    while Instant::now() < end {
        while let Ok(Some(s)) = states.receive() {
            let s = s.payload();
            let mut c = JointRates::new(s.header.step + 1, monotonic_ns()?, s.axis_count);
            c.source_step = s.header.step;
            c.period_s = period_s;
            c.stage = ScenarioStage::Approach.raw();
            c.rates_mps[0] = 1e-3;
            let n = s.axis_count as usize;
            for i in 0..n {
                c.predicted_lengths_m[i] = s.lengths_m[i] + c.rates_mps[i] * period_s;
            }
            c.sigma_min_task = f64::MAX;
            c.sigma_min_jd = f64::MAX;
            out.publish(&c)?;
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(Ok(sent))
}

fn checkpoint(node: &IpcNode, args: &Args) -> Outcome {
    let mut board = match node.checkpoint_board() {
        Ok(b) => b,
        Err(e) => return Ok(Err(refused("cannot open the checkpoint board")(e))),
    };
    let mut c = SimulatorCheckpoint::new(args.step, monotonic_ns()?, 12);
    c.controller_steps = args.step;
    c.model_lengths_m[..12].fill(0.51);
    c.start_lengths_m[..12].fill(0.51);
    board.write(&c)?;
    say!("written");
    loop {
        std::thread::sleep(Duration::from_secs(1));
    }
}
