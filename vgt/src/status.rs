//! `vgt status` and `vgt reset`: the live trio seen, and its latched faults cleared, from
//! another terminal.

use shared_types::transport::{monotonic_ns, CleanupScope, IpcConfig, IpcNode, Liveness};
use shared_types::{ActuatorState, Control, ControlCommand, JointRates, SupervisorStatus};
use std::process::ExitCode;
use std::time::Duration;

fn node(
    prefix: Option<&str>,
    domain: Option<&str>,
    rig: Option<&std::path::Path>,
    scale: f64,
) -> Result<IpcNode, Box<dyn std::error::Error>> {
    let rig = controller::rig::Rig::load_or_default(rig)?;
    let period = Duration::from_secs_f64(rig.control.period_s / scale);
    let config = IpcConfig::from_args(prefix, domain, period)?;
    Ok(IpcNode::create(
        &config,
        &format!("status-{}", std::process::id()),
    )?)
}

/// Prints the processes of the run, the supervisor's mode and counters, and the last step.
pub fn status(
    prefix: Option<&str>,
    domain: Option<&str>,
    rig: Option<&std::path::Path>,
    scale: f64,
) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let node = node(prefix, domain, rig, scale)?;
    let config = node.config().clone();
    println!("run {}:", config.prefix());
    let mut alive = 0;
    for n in node.list_nodes(CleanupScope::Prefix(config.prefix()))? {
        let name = n.name.unwrap_or_else(|| "?".into());
        if name.contains("/status-") {
            continue;
        }
        let state = match n.liveness {
            Liveness::Alive => {
                alive += 1;
                "running"
            }
            _ => "dead (stale resources; the next launch removes them)",
        };
        println!(
            "  process {name} (pid {}): {state}",
            n.pid.map_or("?".into(), |p| p.to_string())
        );
    }
    if alive == 0 {
        println!("  no live process");
        return Ok(ExitCode::from(1));
    }
    // Late-joining subscribers get the newest sample of services with history.
    let status = node.subscriber::<SupervisorStatus>()?;
    let states = node.subscriber::<ActuatorState>()?;
    let rates = node.subscriber::<JointRates>()?;
    std::thread::sleep(config.period() * 3);
    if let Some(s) = status.receive_latest()? {
        println!(
            "  supervisor: mode {}, step {}, latched faults [{}], last reasons [{}]",
            s.mode().map_or("?".into(), |m| m.to_string()),
            s.header.step,
            s.latched_faults().map_or("?".into(), |r| r.to_string()),
            s.last_reasons().map_or("?".into(), |r| r.to_string()),
        );
        println!(
            "  commands: {} checked, {} approved, {} scaled, {} held, {} emergency stops; missed deadlines {}",
            s.commands_checked, s.approved, s.scaled, s.held, s.emergency_stops, s.missed_deadlines()
        );
    } else {
        println!("  supervisor: no status published");
    }
    if let Some(s) = states.receive_latest()? {
        println!(
            "  actuators: step {}, lengths {:?} m",
            s.header.step,
            s.lengths()
                .iter()
                .map(|l| (l * 1e4).round() / 1e4)
                .collect::<Vec<_>>()
        );
    }
    if let Some(r) = rates.receive_latest()? {
        let e = r.task_error;
        println!(
            "  simulator: stage {}, docking error {:.2} mm, sigma_min {:.3e}",
            r.stage().map_or("?".into(), |s| s.to_string()),
            (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt() * 1e3,
            r.sigma_min_task
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Asks the supervisor to clear its latched faults.
pub fn reset(
    prefix: Option<&str>,
    domain: Option<&str>,
    rig: Option<&std::path::Path>,
    scale: f64,
) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let node = node(prefix, domain, rig, scale)?;
    let mut control = node.publisher::<Control>()?;
    let sent = control.publish(&Control::new(
        0,
        monotonic_ns()?,
        ControlCommand::Reset,
        std::process::id(),
    ))?;
    if sent.subscribers == 0 {
        println!(
            "no supervisor is listening on run {}",
            node.config().prefix()
        );
        return Ok(ExitCode::from(1));
    }
    // The sample lives in this process's shared memory: stay until the peers have read it
    // (they wake on its event within a period).
    std::thread::sleep(node.config().period() * 4);
    println!("reset sent to run {}", node.config().prefix());
    Ok(ExitCode::SUCCESS)
}
