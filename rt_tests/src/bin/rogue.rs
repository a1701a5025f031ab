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

struct Args {
    prefix: String,
    domain: Option<String>,
    period_ns: u64,
    service: String,
    mode: String,
    name: String,
    duration: Duration,
    step: u64,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        prefix: String::new(),
        domain: None,
        period_ns: 125_000_000,
        service: String::new(),
        mode: "bias".into(),
        name: "rogue".into(),
        duration: Duration::from_secs(10),
        step: 1,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        let num = |v: String| v.parse::<u64>().map_err(|e| format!("{flag}: {e}"));
        match flag.as_str() {
            "--prefix" => args.prefix = value()?,
            "--domain" => args.domain = Some(value()?),
            "--period-ns" => args.period_ns = num(value()?)?,
            "--service" => args.service = value()?,
            "--mode" => args.mode = value()?,
            "--name" => args.name = value()?,
            "--duration-s" => args.duration = Duration::from_secs(num(value()?)?),
            "--step" => args.step = num(value()?)?,
            other => return Err(format!("unknown argument {other}")),
        }
    }
    if args.prefix.is_empty() || args.service.is_empty() {
        return Err("--prefix and --service are required".into());
    }
    Ok(args)
}

/// Fails with the "refused" status.
struct Refused(String);

fn refused<E: std::fmt::Display>(what: &'static str) -> impl FnOnce(E) -> Refused {
    move |e| Refused(format!("{what}: {e}"))
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("rogue: {e}");
            return ExitCode::from(2);
        }
    };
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
    let end = Instant::now() + args.duration;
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
    let end = Instant::now() + args.duration;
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
    board.write(&c)?;
    say!("written");
    loop {
        std::thread::sleep(Duration::from_secs(1));
    }
}
