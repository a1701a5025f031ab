//! `ipc_probe`: a small publisher of the contract's payloads for the IPC tests.
//!
//! ```text
//! ipc_probe --prefix P [--domain D] [--period-ms 20] [--count N | --forever]
//!           [--payloads state,verdict] [--start-step 1] [--axes 12]
//!           [--wait-subscribers K] [--corrupt-every M] [--max-runtime-s 60]
//! ```
//!
//! It publishes [`rt_tests::fixtures`] payloads, one of each kind per period, driven by a
//! WaitSet interval. Stdout: `READY pid=<pid>` once its ports exist, `PUBLISHING` when it
//! starts, `DONE sent=<n> corrupt=<c> missed_deadlines=<m>` at the end. With
//! `--corrupt-every M`, every M-th step it also writes an invalid actuator state (a NaN
//! length) straight into shared memory through the raw iceoryx2 publisher, bypassing the
//! contract's checks, to prove that subscribers reject it. It stops by itself after
//! `--max-runtime-s` even with `--forever`, so it can never outlive a crashed test for long.

use std::error::Error;
use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use rt_tests::fixtures;
use shared_types::transport::iceoryx2::prelude::CallbackProgression;
use shared_types::transport::{monotonic_ns, ContractPublisher, IpcConfig, IpcNode};
use shared_types::{ActuatorState, Payload, Prefix, Verdict};

struct Args {
    prefix: String,
    domain: Option<String>,
    period_ms: u64,
    count: Option<u64>,
    state: bool,
    verdict: bool,
    start_step: u64,
    axes: u32,
    wait_subscribers: usize,
    corrupt_every: Option<u64>,
    max_runtime: Duration,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        prefix: String::new(),
        domain: None,
        period_ms: 20,
        count: Some(10),
        state: true,
        verdict: true,
        start_step: 1,
        axes: fixtures::DEFAULT_AXES,
        wait_subscribers: 0,
        corrupt_every: None,
        max_runtime: Duration::from_secs(60),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        let num = |v: String| v.parse::<u64>().map_err(|e| format!("{flag}: {e}"));
        match flag.as_str() {
            "--prefix" => args.prefix = value()?,
            "--domain" => args.domain = Some(value()?),
            "--period-ms" => args.period_ms = num(value()?)?,
            "--count" => args.count = Some(num(value()?)?),
            "--forever" => args.count = None,
            "--payloads" => {
                let v = value()?;
                args.state = v.split(',').any(|p| p == "state");
                args.verdict = v.split(',').any(|p| p == "verdict");
            }
            "--start-step" => args.start_step = num(value()?)?,
            "--axes" => {
                args.axes = u32::try_from(num(value()?)?).map_err(|e| format!("{flag}: {e}"))?
            }
            "--wait-subscribers" => {
                args.wait_subscribers =
                    usize::try_from(num(value()?)?).map_err(|e| format!("{flag}: {e}"))?
            }
            "--corrupt-every" => args.corrupt_every = Some(num(value()?)?.max(1)),
            "--max-runtime-s" => args.max_runtime = Duration::from_secs(num(value()?)?),
            other => return Err(format!("unknown argument {other}")),
        }
    }
    if args.prefix.is_empty() {
        return Err("--prefix is required".into());
    }
    Ok(args)
}

fn say(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}");
    let _ = out.flush();
}

fn subscribers_of<T: Payload>(node: &IpcNode) -> Result<usize, Box<dyn Error>> {
    use shared_types::transport::iceoryx2::prelude::PortFactory;
    Ok(node.pubsub::<T>()?.dynamic_config().number_of_subscribers())
}

fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let start = Instant::now();
    let mut config = IpcConfig::new(
        Prefix::new(&args.prefix)?,
        Duration::from_millis(args.period_ms),
    )?;
    if let Some(domain) = &args.domain {
        config = config.with_domain(domain)?;
    }
    let node = IpcNode::create(&config, "probe")?;
    let mut state_pub: Option<ContractPublisher<ActuatorState>> = match args.state {
        true => Some(node.publisher()?),
        false => None,
    };
    let mut verdict_pub: Option<ContractPublisher<Verdict>> = match args.verdict {
        true => Some(node.publisher()?),
        false => None,
    };
    say(&format!("READY pid={}", std::process::id()));

    let waitset = node.waitset()?;
    let tick = waitset.attach_interval(config.period())?;

    if args.wait_subscribers > 0 {
        let mut waiting_error = None;
        waitset.wait_and_process(|_| {
            let ready = (|| -> Result<bool, Box<dyn Error>> {
                Ok((!args.state
                    || subscribers_of::<ActuatorState>(&node)? >= args.wait_subscribers)
                    && (!args.verdict
                        || subscribers_of::<Verdict>(&node)? >= args.wait_subscribers))
            })();
            match ready {
                Ok(true) => CallbackProgression::Stop,
                Ok(false) if start.elapsed() < args.max_runtime => CallbackProgression::Continue,
                Ok(false) => {
                    waiting_error = Some("no subscribers came".to_string());
                    CallbackProgression::Stop
                }
                Err(e) => {
                    waiting_error = Some(e.to_string());
                    CallbackProgression::Stop
                }
            }
        })?;
        if let Some(e) = waiting_error {
            return Err(e.into());
        }
    }
    say("PUBLISHING");

    let mut sent = 0u64;
    let mut corrupt = 0u64;
    let mut failure: Option<String> = None;
    let result = waitset.wait_and_process(|id| {
        if !id.has_event_from(&tick) {
            return CallbackProgression::Continue;
        }
        let step = args.start_step + sent;
        let mut publish = || -> Result<u64, Box<dyn Error>> {
            let now = monotonic_ns()?;
            let mut corrupted = 0;
            if let Some(p) = state_pub.as_mut() {
                if args.corrupt_every.is_some_and(|m| step.is_multiple_of(m)) {
                    // Straight into shared memory, bypassing validation.
                    let mut bad = fixtures::actuator_state(step, args.axes, now);
                    bad.lengths_m[0] = f64::NAN;
                    bad.header.sequence = u64::MAX;
                    p.publisher().send_copy(bad)?;
                    corrupted = 1;
                }
                p.publish(&fixtures::actuator_state(step, args.axes, now))?;
            }
            if let Some(p) = verdict_pub.as_mut() {
                p.publish(&fixtures::verdict(step, args.axes, now))?;
            }
            Ok(corrupted)
        };
        match publish() {
            Ok(c) => {
                corrupt += c;
                sent += 1;
            }
            Err(e) => {
                failure = Some(e.to_string());
                return CallbackProgression::Stop;
            }
        }
        if args.count.is_some_and(|n| sent >= n) || start.elapsed() >= args.max_runtime {
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    });
    result?;
    if let Some(e) = failure {
        return Err(e.into());
    }
    let missed = state_pub.as_ref().map_or(0, |p| p.missed_deadlines())
        + verdict_pub.as_ref().map_or(0, |p| p.missed_deadlines());
    say(&format!(
        "DONE sent={sent} corrupt={corrupt} missed_deadlines={missed}"
    ));
    Ok(())
}

fn main() -> ExitCode {
    use shared_types::transport::iceoryx2::prelude::{set_log_level_from_env_or, LogLevel};
    set_log_level_from_env_or(LogLevel::Error);
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("ipc_probe: {e}");
            return ExitCode::from(2);
        }
    };
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ipc_probe: {e}");
            ExitCode::FAILURE
        }
    }
}
