//! actuator_proxy: the bus master of the VGT rig's motor control processors.
//! See `docs/bus.md`.

use actuator_proxy::config::ProxyConfig;
use actuator_proxy::line::{self, Parity};
use actuator_proxy::profile::Profile;
use actuator_proxy::proxy::{ActuatorProxy, StepReport};
use actuator_proxy::registers::{MotionState, StopCause};
use clap::Parser;
use controller::rig::Rig;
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
/// Without --profile it prints what it found and every actuator's length and state, then
/// exits. With --profile it drives the length profile on all axes, one step per control
/// period (targets loaded, released together by one broadcast, read back), holds on any
/// fault, and prints (and with --record writes) the read-back.
///
/// Exit status: 0 done, 1 could not start (bad arguments, configuration, device or a
/// processor missing), 2 a fault stopped the run (the axes were decelerated to a stop).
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
    /// Line speed in bits/s (overrides bus.baud).
    #[arg(long)]
    baud: Option<u32>,
    /// Parity: none, even or odd (overrides bus.parity).
    #[arg(long, value_parser = ["none", "even", "odd"])]
    parity: Option<String>,
    /// Stop bits: 1 or 2 (overrides bus.stop_bits; the default framing is 8N2).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=2))]
    stop_bits: Option<u8>,
    /// Length profile to drive (CSV: header t_s,l0_m,...,l11_m; lengths in metres).
    #[arg(long, value_name = "FILE.csv")]
    profile: Option<PathBuf>,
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
    eprintln!("actuator_proxy: {msg}");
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
    println!("actuator  length_m   pulses  target   state         stop         flags");
    for (i, a) in r.axes().iter().enumerate() {
        println!(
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
        println!("{kind} (step {}): {f}", r.seq);
    }
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    if !(cli.settle_timeout_s.is_finite() && cli.settle_timeout_s >= 0.0) {
        return fail("--settle-timeout-s must be a duration >= 0");
    }
    let rig = match &cli.rig {
        Some(p) => match Rig::load(p) {
            Ok(r) => r,
            Err(e) => return fail(format!("rig file {}: {e}", p.display())),
        },
        None => Rig::paper_default(),
    };
    let mut cfg = match &cli.config {
        Some(p) => match ProxyConfig::load(p) {
            Ok(c) => c,
            Err(e) => return fail(e),
        },
        None => ProxyConfig::default(),
    };
    if let Some(b) = cli.baud {
        cfg.bus.baud = b;
    }
    if let Some(p) = &cli.parity {
        cfg.bus.parity = match p.as_str() {
            "none" => Parity::None,
            "odd" => Parity::Odd,
            _ => Parity::Even,
        };
    }
    if let Some(sb) = cli.stop_bits {
        cfg.bus.stop_bits = sb;
    }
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
    for p in proxy.processors() {
        println!(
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
                eprintln!("actuator_proxy: step refused: {e}");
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
            println!(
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
                eprintln!(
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
    println!(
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
        println!("actuator_proxy: stopped on a fault; the axes were decelerated to a stop");
        ExitCode::from(2)
    } else {
        println!("actuator_proxy: profile done, every axis settled on its target");
        ExitCode::SUCCESS
    }
}

fn proxy_length(pulses: i32, rig: &Rig) -> f64 {
    rig.actuator.min_length_m + f64::from(pulses) * rig.metres_per_pulse()
}
