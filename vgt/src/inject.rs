//! `vgt inject FAULT`: a fault for the rig emulator of a launched run, through the run
//! itself: a [`FaultRequest`] on the run's `fault_request` service, which the launcher (the
//! owner of the emulator's input) forwards to the emulator and answers in its `RunInfo`.
//! Refused at once when the run drives real hardware.

use crate::status::Observer;
use bus_protocol::registers::units_for;
use rig_emulator::faults::FaultCommand;
use shared_types::transport::monotonic_ns;
use shared_types::{BusKind, FaultKind, FaultOutcome, FaultRequest, Payload};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The faults, as `vgt inject` names them.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultArg {
    /// Corrupt a fraction (--rate) of the emulator's replies (CRC errors).
    Crc,
    /// Flip a bit in a fraction (--rate) of the requests (line noise).
    Noise,
    /// Execute but do not answer a fraction (--rate) of the requests.
    Drop,
    /// Answer a fraction (--rate) of the requests late (--delay-s, default 0.2 s).
    Late,
    /// A processor (--unit, or the one of --axis) hears nothing; --off ends it.
    Silent,
    /// An axis (--axis) does not move; --off ends it.
    Stuck,
    /// The drive of an axis (--axis) raises an alarm now.
    Alarm,
    /// The encoder of an axis (--axis) jumps by --pulses (default 100).
    Glitch,
    /// A processor (--unit, or the one of --axis) loses power for --down-s (default 0.3 s).
    Reboot,
    /// --bytes random bytes (default 16) appear on the line now.
    Garbage,
    /// Every fault off.
    Clear,
}

/// What `vgt inject` was given.
#[derive(clap::Args, Debug)]
pub struct InjectArgs {
    /// The fault.
    #[arg(value_enum)]
    pub fault: FaultArg,
    /// The axis (actuator 0..=11 on the paper's rig) the fault hits.
    #[arg(long, value_name = "N")]
    pub axis: Option<u32>,
    /// The control processor (unit id 1..=6 on the paper's rig) the fault hits.
    #[arg(long, value_name = "U")]
    pub unit: Option<u32>,
    /// Fraction of frames hit, 0..=1 (0 ends the fault).
    #[arg(long, value_name = "P")]
    pub rate: Option<f64>,
    /// How late a late reply is, s.
    #[arg(long, value_name = "S")]
    pub delay_s: Option<f64>,
    /// How long a rebooting processor is down, s.
    #[arg(long, value_name = "S")]
    pub down_s: Option<f64>,
    /// Encoder jump of a glitch, pulses (signed).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub pulses: Option<i64>,
    /// Garbage bytes.
    #[arg(long, value_name = "N")]
    pub bytes: Option<u32>,
    /// End a silent or stuck fault instead of starting it.
    #[arg(long)]
    pub off: bool,
    #[command(flatten)]
    pub run: startup::RunId,
}

/// The emulator's command for a (valid) request.
pub fn command_of(r: &FaultRequest) -> Result<FaultCommand, String> {
    r.validate()
        .map_err(|e| format!("invalid fault request: {e}"))?;
    let unit = || u8::try_from(r.target).map_err(|_| format!("unit {} is too large", r.target));
    let axis = r.target as usize;
    let kind = r.kind().map_err(|e| e.to_string())?;
    Ok(match kind {
        FaultKind::Crc => FaultCommand::CrcRate(r.rate),
        FaultKind::Noise => FaultCommand::NoiseRate(r.rate),
        FaultKind::Drop => FaultCommand::DropRate(r.rate),
        FaultKind::Late => FaultCommand::Late {
            rate: r.rate,
            delay_s: r.seconds,
        },
        FaultKind::Silent => FaultCommand::Silent {
            unit: unit()?,
            on: r.on == 1,
        },
        FaultKind::Stuck => FaultCommand::Stuck {
            axis,
            on: r.on == 1,
        },
        FaultKind::Alarm => FaultCommand::Alarm { axis },
        FaultKind::Glitch => FaultCommand::Glitch {
            axis,
            pulses: r.amount as i32,
        },
        FaultKind::Reboot => FaultCommand::Reboot {
            unit: unit()?,
            down_s: r.seconds,
        },
        FaultKind::Garbage => FaultCommand::Garbage {
            bytes: r.amount as usize,
        },
        FaultKind::Clear => FaultCommand::Clear,
    })
}

/// The request the arguments ask for; an error names the flag that is missing or does not
/// apply.
pub fn request(a: &InjectArgs, step: u64, stamp_ns: u64) -> Result<FaultRequest, String> {
    use FaultArg::*;
    let kind = match a.fault {
        Crc => FaultKind::Crc,
        Noise => FaultKind::Noise,
        Drop => FaultKind::Drop,
        Late => FaultKind::Late,
        Silent => FaultKind::Silent,
        Stuck => FaultKind::Stuck,
        Alarm => FaultKind::Alarm,
        Glitch => FaultKind::Glitch,
        Reboot => FaultKind::Reboot,
        Garbage => FaultKind::Garbage,
        Clear => FaultKind::Clear,
    };
    let name = kind.as_str();
    let mut r = FaultRequest::new(step, stamp_ns, kind, std::process::id());
    let takes_rate = matches!(a.fault, Crc | Noise | Drop | Late);
    let takes_axis = matches!(a.fault, Stuck | Alarm | Glitch | Silent | Reboot);
    let takes_unit = matches!(a.fault, Silent | Reboot);
    let unused: [(&str, bool, bool); 8] = [
        ("--rate", a.rate.is_some(), takes_rate),
        ("--axis", a.axis.is_some(), takes_axis),
        ("--unit", a.unit.is_some(), takes_unit),
        ("--delay-s", a.delay_s.is_some(), a.fault == Late),
        ("--down-s", a.down_s.is_some(), a.fault == Reboot),
        ("--pulses", a.pulses.is_some(), a.fault == Glitch),
        ("--bytes", a.bytes.is_some(), a.fault == Garbage),
        ("--off", a.off, matches!(a.fault, Silent | Stuck)),
    ];
    for (flag, given, applies) in unused {
        if given && !applies {
            return Err(format!("{flag} does not apply to `{name}`"));
        }
    }
    if takes_rate {
        r.rate = a
            .rate
            .ok_or_else(|| format!("`{name}` needs --rate P (a fraction 0..=1)"))?;
    }
    if takes_unit {
        r.target = match (a.unit, a.axis) {
            (Some(u), None) => u,
            // Two axes per processor: axis n is on unit n / 2 + 1.
            (None, Some(axis)) => axis / 2 + 1,
            (Some(_), Some(_)) => return Err(format!("`{name}` takes --unit or --axis, not both")),
            (None, None) => return Err(format!("`{name}` needs --unit U or --axis N")),
        };
    } else if takes_axis {
        r.target = a.axis.ok_or_else(|| format!("`{name}` needs --axis N"))?;
    }
    r.on = u32::from(!a.off && matches!(a.fault, Silent | Stuck));
    match a.fault {
        Late => r.seconds = a.delay_s.unwrap_or(0.2),
        Reboot => r.seconds = a.down_s.unwrap_or(0.3),
        Glitch => r.amount = a.pulses.unwrap_or(100) as f64,
        Garbage => r.amount = f64::from(a.bytes.unwrap_or(16)),
        _ => {}
    }
    // Ranges: the contract's rules, with the flag named.
    r.validate().map_err(|e| {
        let flag = match a.fault {
            Late if !(0.0..=60.0).contains(&r.seconds) => "--delay-s",
            Reboot if !(0.0..=60.0).contains(&r.seconds) => "--down-s",
            Glitch => "--pulses",
            Garbage => "--bytes",
            Silent | Reboot => "--unit/--axis",
            Stuck | Alarm => "--axis",
            _ => "--rate",
        };
        format!("{flag}: {e}")
    })?;
    Ok(r)
}

/// Asks the run for the fault and reports what became of it.
pub fn run(a: &InjectArgs) -> Result<ExitCode, String> {
    let obs = Observer::open(&a.run, "inject")?;
    let Some(info) = obs.run_info()? else {
        println!(
            "run {}: no launcher publishes its run info; faults go through `vgt launch`, which owns the rig emulator's input",
            obs.describe()
        );
        return Ok(ExitCode::from(1));
    };
    if info.bus_kind() == Ok(BusKind::Device) {
        return Err(format!(
            "run {} drives real hardware on {}: fault injection needs the rig emulator (vgt launch without --bus)",
            obs.describe(),
            info.bus().unwrap_or("?")
        ));
    }
    let stamp = monotonic_ns().map_err(|e| e.to_string())?;
    let request = request(a, info.header.step, stamp)?;
    let axes = info.axis_count as usize;
    let command = command_of(&request)?;
    command
        .check_targets(units_for(axes), axes)
        .map_err(|e| format!("{}: {e} on this rig", a.fault_flag()))?;
    let mut requests = obs
        .node()
        .publisher::<FaultRequest>()
        .map_err(|e| format!("cannot reach the run's launcher: {e}"))?;
    requests
        .publish(&request)
        .map_err(|e| format!("cannot send the request: {e}"))?;
    let answered = obs.wait_run_info(Duration::from_secs(5), |i| {
        i.last_fault_stamp_ns == stamp && i.last_fault_origin_pid == request.origin_pid
    })?;
    let outcome = answered.and_then(|i| i.last_fault_outcome().ok().flatten());
    match outcome {
        Some(FaultOutcome::Applied) => {
            println!("injected into run {}: {command}", obs.describe());
            Ok(ExitCode::SUCCESS)
        }
        Some(o) => {
            println!(
                "run {}: `{command}` {o} (the launcher's log says why)",
                obs.describe()
            );
            Ok(ExitCode::from(1))
        }
        None => {
            println!(
                "run {}: no answer to `{command}` from the launcher",
                obs.describe()
            );
            Ok(ExitCode::from(1))
        }
    }
}

impl InjectArgs {
    fn fault_flag(&self) -> &'static str {
        if self.unit.is_some() {
            "--unit"
        } else {
            "--axis"
        }
    }
}

/// Waits until `f` returns something or `timeout` passes, polling every 5 ms.
pub fn poll<T>(timeout: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let end = Instant::now() + timeout;
    loop {
        if let Some(v) = f() {
            return Some(v);
        }
        if Instant::now() >= end {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}
