//! rig_emulator: the VGT rig's six control processors (twelve axes) and the free-floating
//! structure, on a serial line. See `docs/bus.md`.

use bus_protocol::line;
use bus_protocol::registers::MotionState;
use clap::Parser;
use controller::rig::Rig;
use rig_emulator::config::EmulatorConfig;
use rig_emulator::emulator::{Emulator, EmulatorHandle, EmulatorHooks, NoHooks, TruthSample};
use rig_emulator::faults::FaultCommand;
use shared_types::transport::iceoryx2::node::NodeWaitFailure;
use shared_types::transport::{monotonic_ns, ContractPublisher, IpcNode};
use shared_types::GroundTruth;
use startup::{esay, say, StartupError};
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// After a termination request the emulator keeps serving the bus so that the proxy's last
/// commands (its decelerate-to-stop) reach the axes: until every axis stands and the line
/// has been quiet this long...
const LINE_QUIET: Duration = Duration::from_millis(300);
/// ...but no longer than this.
const STOP_GRACE: Duration = Duration::from_secs(3);

/// Emulates the rig's motor control processors (PMC-2(98)H, two axes each) as Modbus RTU
/// slaves with unit ids 1..=6, the drives and motors behind them, and the free-floating
/// structure they move.
///
/// By default it creates a pseudo-terminal pair and prints the device the actuator proxy
/// should open (`listening on /dev/pts/N`); with --device it serves a real serial port.
///
/// Faults can be injected from the configuration file ([faults]) and at run time by typing
/// commands on standard input, one per line: crc RATE | noise RATE | drop RATE |
/// late RATE [DELAY_S] | silent UNIT on|off | stuck AXIS on|off | alarm AXIS |
/// glitch AXIS PULSES | reboot UNIT [DOWN_S] | garbage N | clear | status | quit.
/// Units are 1..=6, axes (actuators) 0..=11. Each accepted command is answered
/// `rig_emulator: ok COMMAND` on standard output (vgt launch owns this input and forwards
/// `vgt inject` there).
///
/// With --time-scale X the motors, the drives (their watchdog included) and the structure
/// run X times faster than the wall clock (the line keeps its real timing), for a proxy
/// run at the same time scale. With --prefix it also publishes the structure's ground
/// truth over iceoryx2 shared memory (service ground_truth, docs/ipc.md) once per control
/// period of emulated time, and stops cleanly on SIGINT/SIGTERM.
#[derive(Parser, Debug)]
#[command(name = "rig_emulator", version)]
struct Cli {
    /// Emulator configuration (TOML: [bus], [emulator], [faults]); defaults apply without it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Rig description (TOML); the paper's rig is built in.
    #[arg(long, value_name = "FILE")]
    rig: Option<PathBuf>,
    /// Serve this serial device instead of creating a pseudo-terminal pair.
    #[arg(long, value_name = "PATH")]
    device: Option<String>,
    #[command(flatten)]
    line: bus_protocol::line::LineArgs,
    /// Write the ground truth (true lengths, encoders, node positions) to this CSV file
    /// every 0.1 s.
    #[arg(long, value_name = "FILE")]
    truth_log: Option<PathBuf>,
    /// Also print the pty path alone on the first line (for scripts).
    #[arg(long)]
    print_path: bool,
    /// Stop when standard input closes (its owner, e.g. vgt launch, ended or died), once
    /// every axis stands still and the line has been quiet for 0.3 s (10 s at most): the
    /// proxy's last commands, which decelerate the axes, are still served.
    #[arg(long)]
    stop_when_input_closes: bool,
    /// The run (with --prefix, the ground truth is published over iceoryx2 under it) and
    /// its time scale: emulated seconds per wall second for the motors, the drives and the
    /// structure.
    #[command(flatten)]
    run: startup::RunArgs,
}

/// Publishes every truth sample as a GroundTruth; stops the line loop after SIGINT/SIGTERM
/// once the axes stand still and the line is quiet ([`LINE_QUIET`], [`STOP_GRACE`]).
struct TruthPublisher {
    node: IpcNode,
    publisher: ContractPublisher<GroundTruth>,
    payload: GroundTruth,
    failures: u64,
    handle: Option<EmulatorHandle>,
    /// When the termination request came, the frames served so far and when the last came.
    stopping: Option<(Instant, u64, Instant)>,
}

impl TruthPublisher {
    fn new(cli: &Cli, rig: &Rig) -> Result<Self, StartupError> {
        let config = cli.run.ipc_config(rig.control.period_s)?;
        let node = startup::open_node(&config, "rig_emulator")?;
        let publisher = node.publisher::<GroundTruth>()?;
        let nodes = shared_types::nodes_for_bays(rig.bays) as u32;
        Ok(Self {
            node,
            publisher,
            payload: GroundTruth::new(0, 0, nodes),
            failures: 0,
            handle: None,
            stopping: None,
        })
    }

    /// True while the proxy may still be stopping the axes after a termination request.
    fn serving_the_stop(&mut self) -> bool {
        let Some(h) = &self.handle else {
            return false;
        };
        let frames = h.log().frames_ok;
        let now = Instant::now();
        let (since, seen, last) = self.stopping.get_or_insert((now, frames, now));
        if frames != *seen {
            *seen = frames;
            *last = now;
        }
        if now.duration_since(*since) > STOP_GRACE {
            return false;
        }
        moving_axes(h) > 0 || now.duration_since(*last) < LINE_QUIET
    }
}

impl EmulatorHooks for TruthPublisher {
    fn truth(&mut self, s: &TruthSample<'_>) {
        let p = &mut self.payload;
        p.header.step = s.step;
        p.header.stamp_ns = monotonic_ns().unwrap_or(0);
        p.time_s = s.t_s.max(0.0);
        let n = (p.node_count as usize).min(s.nodes_m.len());
        p.nodes_m[..n].copy_from_slice(&s.nodes_m[..n]);
        if let Err(e) = self.publisher.publish(p) {
            self.failures += 1;
            if self.failures == 1 {
                tracing::error!("cannot publish the ground truth: {e}");
            }
        }
    }

    fn keep_running(&mut self) -> bool {
        if self.stopping.is_none() {
            // An error once SIGINT or SIGTERM arrived (the node catches them); an interrupted
            // sleep (e.g. SIGCONT after a SIGSTOP) is no stop.
            match self.node.node().wait(Duration::ZERO) {
                Err(NodeWaitFailure::TerminationRequest) => tracing::info!(
                    "termination requested: serving the bus until the axes stand still"
                ),
                _ => return true,
            }
        }
        self.serving_the_stop()
    }
}

fn fail(msg: impl std::fmt::Display) -> ExitCode {
    esay!("rig_emulator: {msg}");
    ExitCode::from(1)
}

fn main() -> ExitCode {
    startup::init_logging();
    let cli = Cli::parse();
    let rig = match Rig::load_or_default(cli.rig.as_deref()) {
        Ok(r) => r,
        Err(e) => return fail(format!("rig file: {e}")),
    };
    let mut cfg = match &cli.config {
        Some(p) => match EmulatorConfig::load(p, &rig) {
            Ok(c) => c,
            Err(e) => return fail(e),
        },
        None => EmulatorConfig::default(),
    };
    cli.line.apply(&mut cfg.bus);
    if let Err(e) = cfg.validate("command line", &rig) {
        return fail(e);
    }
    if let Err(e) = cli.run.wall_period(rig.control.period_s) {
        return fail(e);
    }
    let mut emu = match Emulator::new(&rig, &cfg) {
        Ok(e) => e,
        Err(e) => return fail(e),
    };
    emu.set_time_scale(cli.run.time_scale);
    let mut truth = match cli.run.id.prefix {
        Some(_) => {
            if !cfg.emulator.structure {
                return fail(
                    "--prefix needs the structure (emulator.structure = true) for its ground truth",
                );
            }
            match TruthPublisher::new(&cli, &rig) {
                Ok(t) => {
                    emu.set_truth_period(rig.control.period_s);
                    Some(t)
                }
                Err(e) => return fail(format!("cannot join the run: {e}")),
            }
        }
        None => None,
    };
    let handle = emu.handle();
    if let Some(t) = truth.as_mut() {
        t.handle = Some(handle.clone());
    }
    let units = bus_protocol::registers::units_for(rig.actuator_count());

    let (mut port, _slave_keepalive, path) = match &cli.device {
        Some(d) => match line::open(d, &cfg.bus) {
            Ok(p) => (p, None, d.clone()),
            Err(e) => return fail(e),
        },
        None => match line::pty_pair(&cfg.bus) {
            Ok(pair) => {
                // The run's user only: another user's process must not reach the drives.
                use std::os::unix::fs::PermissionsExt;
                let owner_only = std::fs::Permissions::from_mode(0o600);
                if let Err(e) = std::fs::set_permissions(&pair.slave_path, owner_only) {
                    return fail(format!(
                        "cannot restrict {} to its owner: {e}",
                        pair.slave_path
                    ));
                }
                (pair.master, Some(pair.slave), pair.slave_path)
            }
            Err(e) => return fail(e),
        },
    };
    if cli.print_path {
        say!("{path}");
    }
    say!(
        "rig_emulator: listening on {path} ({units} processors, unit ids 1..={units}, {} axes, {} baud, {:?} parity, {} stop bit(s)); connect with: actuator_proxy --bus {path}",
        rig.actuator_count(),
        cfg.bus.baud,
        cfg.bus.parity,
        cfg.bus.stop_bits
    );

    spawn_stdin(
        handle.clone(),
        units,
        rig.actuator_count(),
        cli.stop_when_input_closes,
    );
    if let Some(p) = &cli.truth_log {
        match std::fs::File::create(p) {
            Ok(f) => spawn_truth_log(handle.clone(), f),
            Err(e) => return fail(format!("cannot create {}: {e}", p.display())),
        }
    }
    let result = match truth.as_mut() {
        Some(t) => emu.run_with(&mut port, t),
        None => emu.run_with(&mut port, &mut NoHooks),
    };
    match result {
        Ok(()) => {
            let log = handle.log();
            let moving = moving_axes(&handle);
            if moving > 0 {
                tracing::warn!(moving, "rig emulator stopped with axes still moving");
            } else {
                tracing::info!("rig emulator stopped, every axis standing still");
            }
            say!(
                "rig_emulator: stopped; frames ok {}, bad {}, replies {} (corrupted {}, dropped {}, late {}), unanswered {}, broadcasts {}, watchdog stops {}, axes moving {moving}",
                log.frames_ok,
                log.frames_bad,
                log.replies,
                log.replies_corrupted,
                log.replies_dropped,
                log.replies_late,
                log.unanswered,
                log.broadcasts,
                log.watchdog_stops
            );
            // How the axes were left (the proxy's last DECEL_STOP should have reached them).
            print_status(&handle);
            ExitCode::SUCCESS
        }
        Err(e) => fail(e),
    }
}

fn print_status(h: &EmulatorHandle) {
    let t = h.truth();
    let mut s = format!("truth t_s={:.3}", t.t_s);
    for (i, (l, e)) in t.lengths_m.iter().zip(&t.encoders).enumerate() {
        s.push_str(&format!(" l{i}_m={l:.6}(enc {e})"));
    }
    let join = |v: &[u16]| {
        v.iter()
            .map(|c| c.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    s.push_str(&format!(
        " motion_states={} stop_causes={}",
        join(&t.motion_states),
        join(&t.stop_causes)
    ));
    if let Some(e) = &t.structure_error {
        s.push_str(&format!(" structure_error=\"{e}\""));
    }
    say!("{s}");
}

/// Axes that do not stand still (motion state neither `stopped` nor `loaded`).
fn moving_axes(h: &EmulatorHandle) -> usize {
    h.truth()
        .motion_states
        .iter()
        .filter(|&&c| {
            !matches!(
                MotionState::from_code(c),
                Some(MotionState::Stopped | MotionState::Loaded)
            )
        })
        .count()
}

/// After the input closed: stops the emulator once every axis stands still and no frame came
/// for [`LINE_QUIET`], or after [`LAST_CALL`] whatever the axes do.
fn stop_when_still(h: &EmulatorHandle) {
    const LAST_CALL: Duration = Duration::from_secs(10);
    let start = std::time::Instant::now();
    let mut frames = h.with_log(|l| l.frames_ok + l.frames_bad);
    let mut quiet_since = std::time::Instant::now();
    while start.elapsed() < LAST_CALL && !h.stopping() {
        std::thread::sleep(Duration::from_millis(20));
        let now = h.with_log(|l| l.frames_ok + l.frames_bad);
        if now != frames {
            frames = now;
            quiet_since = std::time::Instant::now();
        } else if quiet_since.elapsed() >= LINE_QUIET && moving_axes(h) == 0 {
            break;
        }
    }
    tracing::info!("standard input closed: stopping");
    h.stop();
}

fn spawn_stdin(h: EmulatorHandle, units: usize, axes: usize, stop_when_closed: bool) {
    std::thread::spawn(move || {
        let stdin = std::io::stdin();
        for line in stdin.lock().lines() {
            let Ok(line) = line else { break };
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            match line.parse::<FaultCommand>() {
                Ok(c) => {
                    if let Err(e) = c.check_targets(units, axes) {
                        esay!("rig_emulator: `{line}`: {e}");
                        continue;
                    }
                    if c == FaultCommand::Status {
                        print_status(&h);
                    } else {
                        say!("rig_emulator: ok {line}");
                        h.inject(c);
                    }
                }
                Err(e) => esay!("rig_emulator: {e}"),
            }
        }
        // End of input: keep running unless told otherwise; stop with `quit` or a signal.
        if stop_when_closed {
            stop_when_still(&h);
        }
    });
}

fn spawn_truth_log(h: EmulatorHandle, mut f: std::fs::File) {
    std::thread::spawn(move || {
        let mut header_done = false;
        while !h.stopping() {
            let t = h.truth();
            if !header_done {
                let mut s = String::from("t_s");
                for i in 0..t.lengths_m.len() {
                    s.push_str(&format!(",l{i}_m"));
                }
                for i in 0..t.encoders.len() {
                    s.push_str(&format!(",enc{i}"));
                }
                for i in 0..t.nodes_m.len() {
                    s.push_str(&format!(",n{i}_x_m,n{i}_y_m,n{i}_z_m"));
                }
                if writeln!(f, "{s}").is_err() {
                    return;
                }
                header_done = true;
            }
            let mut s = format!("{:.4}", t.t_s);
            for l in &t.lengths_m {
                s.push_str(&format!(",{l:.7}"));
            }
            for e in &t.encoders {
                s.push_str(&format!(",{e}"));
            }
            for n in &t.nodes_m {
                s.push_str(&format!(",{:.7},{:.7},{:.7}", n[0], n[1], n[2]));
            }
            if writeln!(f, "{s}").is_err() {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    });
}
