//! `step_counters`: watches a run's actuator states and prints the actuator proxy's own step
//! counters (`ActuatorState::counters`, docs/ipc.md) when the run ends: what the process
//! that executes the commands executed, held and missed. With `--cycles FILE` it also
//! writes every step's bus cycle (the proxy's own counter), one per line in µs.
//!
//! ```text
//! step_counters --prefix P [--domain D] [--time-scale 3.5] [--quiet-s 3]
//!               [--max-runtime-s 900] [--cycles FILE]
//! ```
//!
//! `--time-scale` must be the run's (the launcher's default 3.5): the services' deadline is
//! the shipped rig's period divided by it, and a subscriber with another one cannot open
//! them.
//!
//! It ends once states have arrived and none came for `--quiet-s` (the proxy stopped), or
//! after `--max-runtime-s`. Stdout: `WATCHING` once subscribed, then one line `counters at
//! step K: steps N: executed .., held .. (.. episodes), missed deadlines .., overruns ..,
//! skipped .., longest bus cycle .. ms; bus retries .., timeouts ..; states .., lost ..`.
//! Exit 1 when no state came.

use shared_types::transport::iceoryx2::prelude::CallbackProgression;
use shared_types::transport::{IpcConfig, IpcNode};
use shared_types::ActuatorState;
use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

struct Args {
    prefix: String,
    domain: Option<String>,
    time_scale: f64,
    quiet: Duration,
    max_runtime: Duration,
    cycles: Option<std::path::PathBuf>,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        prefix: String::new(),
        domain: None,
        time_scale: 3.5,
        quiet: Duration::from_secs(3),
        max_runtime: Duration::from_secs(900),
        cycles: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        let secs = |v: String| {
            v.parse::<f64>()
                .ok()
                .filter(|s| s.is_finite() && *s > 0.0)
                .map(Duration::from_secs_f64)
                .ok_or_else(|| format!("{flag}: a positive number of seconds"))
        };
        match flag.as_str() {
            "--prefix" => args.prefix = value()?,
            "--domain" => args.domain = Some(value()?),
            "--time-scale" => {
                args.time_scale = value()?.parse().map_err(|e| format!("--time-scale: {e}"))?
            }
            "--quiet-s" => args.quiet = secs(value()?)?,
            "--max-runtime-s" => args.max_runtime = secs(value()?)?,
            "--cycles" => args.cycles = Some(value()?.into()),
            "--help" | "-h" => {
                return Err(
                    "usage: step_counters --prefix P [--domain D] [--time-scale 3.5] \
                            [--quiet-s 3] [--max-runtime-s 900] [--cycles FILE]"
                        .into(),
                )
            }
            other => return Err(format!("unknown argument {other}")),
        }
    }
    if args.prefix.is_empty() {
        return Err("--prefix is required".into());
    }
    Ok(args)
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("step_counters: {e}");
            return ExitCode::from(2);
        }
    };
    match run(&args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("step_counters: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(args: &Args) -> Result<bool, Box<dyn std::error::Error>> {
    let rig = controller::rig::Rig::load_or_default(None)?;
    let period = startup::wall_period(rig.control.period_s, args.time_scale)?;
    let config = IpcConfig::from_args(Some(&args.prefix), args.domain.as_deref(), period)?;
    let node = IpcNode::create(&config, "step_counters")?;
    let states = node.subscriber::<ActuatorState>()?;
    let waitset = node.waitset()?;
    let guard = states.attach_to(&waitset)?;
    println!("WATCHING");
    let mut cycles_us: Vec<u64> = Vec::new();
    let mut last: Option<ActuatorState> = None;
    let mut count = 0u64;
    let mut lost = 0u64;
    let start = Instant::now();
    let mut last_seen = Instant::now();
    while start.elapsed() < args.max_runtime {
        if last.is_some() && last_seen.elapsed() > args.quiet {
            break;
        }
        waitset.wait_and_process_once_with_timeout(
            |id| {
                if id.has_event_from(&guard) {
                    let _ = states.take_events();
                }
                CallbackProgression::Stop
            },
            Duration::from_millis(200),
        )?;
        while let Some(s) = states.receive()? {
            let s = *s.payload();
            if let Some(p) = &last {
                lost += s.header.step.saturating_sub(p.header.step + 1);
            }
            cycles_us.push(s.counters.bus_cycle_ns / 1_000);
            count += 1;
            last = Some(s);
            last_seen = Instant::now();
        }
    }
    let Some(s) = last else {
        println!("counters none: no actuator state arrived");
        return Ok(false);
    };
    println!(
        "counters at step {}: {}; bus retries {}, timeouts {}; states {count}, lost {lost}",
        s.header.step, s.counters, s.bus.retries, s.bus.timeouts
    );
    if let Some(path) = &args.cycles {
        let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
        for us in &cycles_us {
            writeln!(f, "{us}")?;
        }
        f.flush()?;
    }
    Ok(true)
}
