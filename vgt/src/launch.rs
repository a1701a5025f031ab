//! `vgt launch`: the process trio (and the rig emulator unless a bus device is given) on
//! this host, watched until the scenario ends, then a summary like `vgt simulate`.
//!
//! The launcher only starts, watches and records: control flows between the trio alone.

use crate::children::Process;
use crate::simulate::print_summary;
use controller::audit::Auditor;
use controller::control::Outcome;
use controller::judge::{Errors, Estimate, Judge, PlanePose, Truth};
use controller::offline::Summary;
use controller::record::{Recorder, Row};
use controller::rig::Rig;
use controller::scenario::Scenario;
use nalgebra::Vector3;
use shared_types::transport::iceoryx2::prelude::CallbackProgression;
use shared_types::transport::{monotonic_ns, IpcConfig};
use shared_types::{
    ActuatorState, Control, ControlCommand, GroundTruth, JointRates, ScenarioStage,
    SupervisorStatus, Verdict, VerdictKind,
};
use std::collections::VecDeque;
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// What the operator asked for.
pub struct LaunchArgs {
    pub scenario: String,
    pub rig: Option<PathBuf>,
    /// The rig emulator's own rig file (its structure is the truth): a model-error run.
    pub emulator_rig: Option<PathBuf>,
    pub bus: Option<String>,
    pub record: Option<PathBuf>,
    pub time_scale: Option<f64>,
    pub prefix: Option<String>,
    pub domain: Option<String>,
    pub baud: Option<u32>,
    pub timeout_s: Option<f64>,
}

/// Wall time the emulator run is allowed by default: the run is simulated faster than
/// real time so the default docking finishes in well under a minute.
const EMULATOR_TIME_SCALE: f64 = 3.5;
/// The emulator's line speed for launched runs: a time-scaled step must still fit one bus
/// cycle (`docs/bus.md`).
const EMULATOR_BAUD: u32 = 1_000_000;

pub fn run(args: &LaunchArgs) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let rig = controller::rig::Rig::load_or_default(args.rig.as_deref())?;
    let scenario = Scenario::load(&args.scenario, &rig)?;
    let scale = args.time_scale.unwrap_or(if args.bus.is_some() {
        1.0
    } else {
        EMULATOR_TIME_SCALE
    });
    let wall_period = startup::wall_period(rig.control.period_s, scale)?;
    let config = IpcConfig::from_args(args.prefix.as_deref(), args.domain.as_deref(), wall_period)?;
    let node = startup::open_node(&config, "launcher")?;
    // Subscribe before anyone publishes, so the first step is in the log.
    let states = node.subscriber::<ActuatorState>()?;
    let rates = node.subscriber::<JointRates>()?;
    let verdicts = node.subscriber::<Verdict>()?;
    let truth = node.subscriber::<GroundTruth>()?;
    let status = node.subscriber::<SupervisorStatus>()?;
    let mut control = node.publisher::<Control>()?;

    let mut common = vec![
        "--prefix".to_string(),
        config.prefix().to_string(),
        "--time-scale".to_string(),
        scale.to_string(),
    ];
    if let Some(d) = config.domain() {
        common.extend(["--domain".to_string(), d.to_string()]);
    }
    if let Some(r) = &args.rig {
        common.extend(["--rig".to_string(), r.display().to_string()]);
    }
    let mut children: Vec<Process> = Vec::new();
    let bus = match &args.bus {
        Some(device) => device.clone(),
        None => {
            let baud = args.baud.unwrap_or(EMULATOR_BAUD);
            let mut em_args = common.clone();
            if let Some(r) = &args.emulator_rig {
                // Its own rig instead of the common one.
                Rig::load(r)?;
                if let Some(i) = em_args.iter().position(|a| a == "--rig") {
                    em_args.drain(i..i + 2);
                }
                em_args.extend(["--rig".to_string(), r.display().to_string()]);
            }
            em_args.extend([
                "--baud".to_string(),
                baud.to_string(),
                "--print-path".to_string(),
            ]);
            let mut emulator = Process::start("rig_emulator", &em_args, Some(0))?;
            let path = emulator
                .wait_line(Duration::from_secs(10), |l| {
                    l.starts_with("/dev/").then(|| l.trim().to_string())
                })
                .ok_or("the rig emulator did not print its device")?;
            children.push(emulator);
            path
        }
    };
    let mut proxy_args = common.clone();
    proxy_args.extend(["--bus".to_string(), bus]);
    if let Some(b) = args.baud.or(args.bus.is_none().then_some(EMULATOR_BAUD)) {
        proxy_args.extend(["--baud".to_string(), b.to_string()]);
    }
    let mut sim_args = common.clone();
    sim_args.extend(["--scenario".to_string(), args.scenario.clone()]);
    // Core 1 for the simulator's computation; the bus and the checks share core 0.
    children.push(Process::start("supervisor", &common, Some(0))?);
    children.push(Process::start("simulator", &sim_args, Some(1))?);
    children.push(Process::start("actuator_proxy", &proxy_args, Some(0))?);
    println!(
        "launched {} against {} (prefix {}, period {} ns wall, time scale {scale})",
        scenario.name,
        args.bus.as_deref().unwrap_or("the rig emulator"),
        config.prefix(),
        wall_period.as_nanos()
    );

    let mut recorder = match &args.record {
        Some(p) => Some(Recorder::new(BufWriter::new(File::create(p)?), rig.bays)?),
        None => None,
    };
    let mut watch = Watch::new(&rig, &scenario, wall_period);
    let started = Instant::now();
    let limit = Duration::from_secs_f64(
        args.timeout_s
            .unwrap_or(scenario.time_limit_s / scale + 60.0),
    );
    let waitset = node.waitset()?;
    // Wakes the loop every period even when no sample comes, to watch the children.
    let _tick = waitset.attach_interval(wall_period)?;
    let state_guard = states.attach_to(&waitset)?;
    let mut died: Option<(&'static str, String)> = None;
    let mut write_error = None;
    // A step's row is complete once its estimate came (with the next step's command).
    let mut log = |row: &StepRow, w: &Watch| {
        if let Some(r) = recorder.as_mut() {
            if let Err(e) = r.write(&row.as_row(w)) {
                write_error.get_or_insert(e);
            }
        }
    };
    waitset.wait_and_process(|id| {
        if id.has_event_from(&state_guard) {
            let _ = states.take_events();
        }
        drain(&rates, |r| {
            for row in watch.rates(r) {
                log(&row, &watch);
            }
        });
        drain(&verdicts, |v| watch.verdict(v));
        drain(&truth, |t| watch.truth(t));
        drain(&status, |s| watch.status = Some(*s));
        drain(&states, |s| {
            if let Some(row) = watch.state(s) {
                log(&row, &watch);
            }
        });
        for c in &mut children {
            if let Some(s) = c.exited() {
                died = Some((c.name, s.to_string()));
                return CallbackProgression::Stop;
            }
        }
        if watch.done() || started.elapsed() > limit {
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    })?;
    for row in watch.flush() {
        log(&row, &watch);
    }
    let shutdown = Control::new(
        0,
        monotonic_ns().unwrap_or(0),
        ControlCommand::Shutdown,
        std::process::id(),
    );
    let _ = control.publish(&shutdown);
    for c in &mut children {
        c.stop(Duration::from_secs(3));
    }
    if let Some(r) = recorder {
        r.finish()?;
    }
    if let Some(e) = write_error {
        return Err(format!("writing the log: {e}").into());
    }
    // The simulator says how the scenario ended (a stage only says docked or aborted).
    if let Some(sim) = children.iter_mut().find(|c| c.name == "simulator") {
        if let Some(o) = sim.wait_line(Duration::from_millis(200), |l| {
            l.strip_prefix("outcome: ").and_then(Outcome::parse)
        }) {
            watch.finished = Some(o);
        }
    }
    let summary = watch.summary();
    print_summary(&scenario.name, &summary, started.elapsed().as_secs_f64());
    if let Some(s) = watch.status {
        println!(
            "  supervisor: {} approved, {} scaled, {} held, {} emergency stops, {} missed deadlines",
            s.approved, s.scaled, s.held, s.emergency_stops, s.missed_deadlines()
        );
    }
    if let Some((name, status)) = died {
        println!("  {name} exited unexpectedly ({status}); the others were stopped");
        return Ok(ExitCode::from(3));
    }
    Ok(match watch.finished.map(|_| summary.outcome) {
        Some(o) if o.is_success() => ExitCode::SUCCESS,
        Some(_) => ExitCode::from(1),
        None => {
            println!(
                "  the run did not finish within {:.0} s",
                limit.as_secs_f64()
            );
            ExitCode::from(1)
        }
    })
}

/// Takes every pending valid sample.
fn drain<T: shared_types::Payload>(
    sub: &shared_types::transport::ContractSubscriber<T>,
    mut f: impl FnMut(&T),
) {
    loop {
        match sub.receive() {
            Ok(Some(s)) => f(s.payload()),
            Ok(None) => break,
            Err(e) => tracing::warn!("{e}"),
        }
    }
}

/// The run as the launcher sees it from the streams.
struct Watch {
    rig: Rig,
    scenario: Scenario,
    auditor: Auditor,
    truth: Option<GroundTruth>,
    verdicts: [Option<Verdict>; 4],
    status: Option<SupervisorStatus>,
    summary: Summary,
    /// The estimate judged against the emulator's truth.
    judge: Judge,
    /// Steps seen in their actuator state whose estimate has not come yet: the simulator
    /// reports its model of a step's start with the command it plans from that state.
    pending: VecDeque<StepRow>,
    finished: Option<Outcome>,
    /// The step the simulator finished from, and when the launcher saw it: the run is over
    /// once the estimate of the step after it (the drives at rest) came, or a few periods
    /// later.
    finishing: Option<(u64, Instant)>,
    last_judged: Option<u64>,
    wall_period: Duration,
    nodes: Vec<Vector3<f64>>,
    t_s: f64,
}

/// One log row's owned values: a step's actuator state and truth, then its estimate.
struct StepRow {
    step: u64,
    t_s: f64,
    lengths: Vec<f64>,
    rates: Vec<f64>,
    nodes: Vec<Vector3<f64>>,
    truth_t_s: Option<f64>,
    stage: u8,
    estimate: Errors,
    sigma_min: f64,
    sigma_min_fixed: f64,
    manipulability: f64,
}

impl StepRow {
    fn as_row<'a>(&'a self, w: &'a Watch) -> Row<'a> {
        Row {
            t_s: self.t_s,
            stage: self.stage,
            lengths_m: &self.lengths,
            rates_m_per_s: &self.rates,
            nodes_m: &self.nodes,
            port: w.scenario.docking_port.map(|p| {
                let port = p.port();
                (port.centre, port.axis())
            }),
            pos_err_m: self.estimate.position_m,
            angle_err_rad: self.estimate.angle_rad,
            sigma_min: self.sigma_min,
            sigma_min_fixed: self.sigma_min_fixed,
            manipulability: self.manipulability,
            speed_scale: 1.0,
            locked_joints: 0,
            clearance_m: f64::INFINITY,
            truth_t_s: self.truth_t_s,
            truth: self.truth_t_s.and(w.judge.truth),
            model_gap_m: w.judge.step_gap.map(|g| g.position_m),
        }
    }
}

impl Watch {
    fn new(rig: &Rig, scenario: &Scenario, wall_period: Duration) -> Self {
        Self {
            rig: rig.clone(),
            scenario: scenario.clone(),
            auditor: Auditor::new(&rig.model().mass),
            truth: None,
            verdicts: [None; 4],
            status: None,
            summary: Summary::start(scenario),
            judge: Judge::new(rig, scenario),
            pending: VecDeque::new(),
            finished: None,
            finishing: None,
            last_judged: None,
            wall_period,
            nodes: vec![Vector3::zeros(); 3 * (2 * rig.bays + 1)],
            t_s: 0.0,
        }
    }

    /// The scenario ended and the truth of its drives at rest is in (or will not come).
    fn done(&self) -> bool {
        self.finishing.is_some_and(|(step, seen)| {
            self.last_judged > Some(step) || seen.elapsed() > 4 * self.wall_period
        })
    }

    /// A command: the simulator's estimate of the start of the step it was planned from
    /// judges that step, whose row is then complete (with those of earlier steps whose
    /// estimate never came).
    fn rates(&mut self, r: &JointRates) -> Vec<StepRow> {
        if r.sigma_min_task < self.summary.smallest_sigma {
            self.summary.smallest_sigma = r.sigma_min_task;
        }
        let ended = match r.stage() {
            Ok(ScenarioStage::Docked) => Some(Outcome::Docked),
            Ok(ScenarioStage::Aborted) => Some(Outcome::Unreachable),
            _ => None,
        };
        if let Some(o) = ended {
            self.finished = self.finished.or(Some(o));
            self.finishing = self.finishing.or(Some((r.source_step, Instant::now())));
        }
        let mut done = Vec::new();
        while let Some(mut row) = self.pending.pop_front() {
            if row.step > r.source_step {
                self.pending.push_front(row);
                break;
            }
            let own = row.step == r.source_step;
            let estimate = own.then(|| self.estimate(r)).flatten();
            if let Some(e) = &estimate {
                row.estimate = e.errors;
                row.stage = match r.stage() {
                    Ok(ScenarioStage::Approach) => 1,
                    Ok(ScenarioStage::Idle) => 0,
                    _ => 2,
                };
                let finite = |x: f64| if x == f64::MAX { f64::INFINITY } else { x };
                row.sigma_min = finite(r.sigma_min_task);
                row.sigma_min_fixed = finite(r.sigma_min_jd);
                row.manipulability = r.manipulability;
            }
            self.judge_row(&row, estimate.as_ref());
            done.push(row);
        }
        done
    }

    fn judge_row(&mut self, row: &StepRow, estimate: Option<&Estimate>) {
        let truth = row.truth_t_s.map(|t_s| Truth {
            t_s,
            nodes: &row.nodes,
        });
        self.judge.push(row.step, estimate, truth);
        self.last_judged = Some(row.step);
    }

    fn verdict(&mut self, v: &Verdict) {
        let slot = (v.header.step % 4) as usize;
        self.verdicts[slot] = Some(*v);
    }

    fn truth(&mut self, t: &GroundTruth) {
        for (n, p) in self.nodes.iter_mut().zip(t.nodes()) {
            *n = Vector3::new(p[0], p[1], p[2]);
        }
        self.auditor.push(t.time_s, &self.nodes);
        self.truth = Some(*t);
    }

    /// The simulator's estimate in a command: its docking plane at the start of the step
    /// the command was planned from.
    fn estimate(&self, r: &JointRates) -> Option<Estimate> {
        let port = self.scenario.docking_port?.port();
        let plane = PlanePose::from_task_error(&port, &r.task_error);
        Some(Estimate {
            errors: plane.errors(&port),
            docking_plane: Some(plane),
        })
    }

    /// A new actuator state, with the newest truth (the emulator samples it when the
    /// step's motion is released, before the state is read back): kept until its estimate
    /// comes. A step that already waits too long is given up (its row returned).
    fn state(&mut self, s: &ActuatorState) -> Option<StepRow> {
        let k = s.header.step;
        self.t_s = k as f64 * self.rig.control.period_s;
        let n = self.rig.actuator_count();
        let lengths = s.lengths()[..n].to_vec();
        let (lo, hi) = (
            self.rig.actuator.soft_min_length_m,
            self.rig.actuator.soft_max_length_m,
        );
        for l in &lengths {
            self.summary.tightest_stroke_margin_m = self
                .summary
                .tightest_stroke_margin_m
                .min((l - lo).min(hi - l));
        }
        let executing = self.verdicts[(k % 4) as usize].filter(|v| {
            v.header.step == k
                && matches!(v.kind(), Ok(VerdictKind::Approved | VerdictKind::Scaled))
        });
        let rates: Vec<f64> = (0..n)
            .map(|i| executing.map_or(0.0, |v| v.rates()[i]))
            .collect();
        for r in &rates {
            self.summary.fastest_rate_m_per_s = self.summary.fastest_rate_m_per_s.max(r.abs());
        }
        self.summary.steps = k;
        self.summary.simulated_s = self.t_s;
        self.pending.push_back(StepRow {
            step: k,
            t_s: self.t_s,
            lengths,
            rates,
            nodes: self.nodes.clone(),
            truth_t_s: self.truth.map(|t| t.time_s),
            stage: 0,
            estimate: Errors::UNKNOWN,
            sigma_min: f64::NAN,
            sigma_min_fixed: f64::NAN,
            manipulability: f64::NAN,
        });
        if self.pending.len() > 4 {
            let row = self.pending.pop_front()?;
            self.judge_row(&row, None);
            return Some(row);
        }
        None
    }

    /// The rows still waiting for their estimate, at the end of the run.
    fn flush(&mut self) -> Vec<StepRow> {
        let rows: Vec<StepRow> = self.pending.drain(..).collect();
        for row in &rows {
            self.judge_row(row, None);
        }
        rows
    }

    fn summary(&mut self) -> Summary {
        let a = self.auditor.result();
        self.summary.momentum_residual = a.p_residual.max(a.l_residual);
        self.summary
            .judged(&self.judge, self.finished.unwrap_or(Outcome::Timeout));
        self.summary
    }
}
