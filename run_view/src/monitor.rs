//! A terminal dashboard of a live run (`vgt monitor`), drawn with ratatui over crossterm.
//!
//! This module owns the dashboard: [`Dashboard`] folds the run's samples into what is shown
//! (the supervisor's mode and latched reasons, step, period and stage, the docking errors
//! and their trend, every actuator's length against its stroke and its rate, the singular
//! values against the supervisor's thresholds, missed deadlines, loop latency percentiles
//! from the samples' stamps, the bus counters), [`render`] draws it, and [`run`] attaches to
//! a run and refreshes until `q`, Esc or Ctrl-C (or SIGINT/SIGTERM).
//!
//! A reader only: it opens the publish-subscribe services as a plain subscriber and polls
//! them a few times a second. It attaches no listener and sends nothing, so it has no
//! deadline to agree on with the run and can never slow it (the services drop a slow
//! subscriber's oldest samples). Started before the run, it waits for it; when the run's
//! processes go, it says the run ended and keeps the last values on screen.

use crate::RigLimits;
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Sparkline, Wrap};
use ratatui::Frame;
use shared_types::transport::{
    iceoryx2, CleanupScope, Ipc, IpcConfig, IpcNode, Liveness, TransportError,
};
use shared_types::{
    ActuatorState, JointRates, Payload, SupervisorMode, SupervisorStatus, Verdict, VerdictKind,
};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Why the monitor stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    /// The prefix or domain was refused (bad input) or the services could not be opened.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The terminal could not be set up, read or drawn.
    #[error("terminal: {0}")]
    Terminal(#[from] std::io::Error),
}

impl MonitorError {
    /// Whether the error is the input's fault (exit status 2).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            MonitorError::Transport(TransportError::Prefix(_) | TransportError::Name { .. })
        )
    }
}

/// How to attach.
#[derive(Clone, Debug)]
pub struct MonitorOptions {
    /// Run prefix (default `$VGT_IPC_PREFIX` or `vgt`).
    pub prefix: Option<String>,
    /// iceoryx2 domain (default `$VGT_IPC_DOMAIN` or iceoryx2's own).
    pub domain: Option<String>,
    /// The rig's limits (stroke range, rated speed, thresholds).
    pub limits: RigLimits,
    /// How often the screen is refreshed.
    pub refresh: Duration,
    /// The file where the run's launcher leaves one line on how the run ended (`vgt launch`
    /// writes it), read while no process of the run is alive: a run that ended is told from
    /// one not started yet.
    pub last_run_file: Option<PathBuf>,
}

/// Where the run is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunState {
    /// No process of the run is alive and none was seen yet.
    Waiting,
    /// These processes of the run are alive.
    Live(Vec<String>),
    /// Processes were seen and are all gone.
    Ended,
    /// No live process, and these died without cleaning up.
    Died(Vec<String>),
}

const TREND: usize = 120;
const LATENCIES: usize = 256;

/// Everything the dashboard shows, folded from the samples.
#[derive(Clone, Debug)]
pub struct Dashboard {
    /// The run's prefix.
    pub prefix: String,
    /// The rig's limits.
    pub limits: RigLimits,
    /// Where the run is.
    pub run: RunState,
    /// The newest supervisor status.
    pub status: Option<SupervisorStatus>,
    /// The newest actuator state.
    pub state: Option<ActuatorState>,
    /// The newest joint rates.
    pub rates: Option<JointRates>,
    /// The newest verdict.
    pub verdict: Option<Verdict>,
    /// Position error trend, µm.
    pub pos_trend: VecDeque<u64>,
    /// Angle error trend, millidegrees.
    pub angle_trend: VecDeque<u64>,
    /// Samples that failed the contract's validation.
    pub rejected: u64,
    /// Wall time between the last two actuator states, ns.
    pub wall_period_ns: Option<u64>,
    /// How the last run of the prefix ended, as its launcher recorded it (read while no
    /// process of the run is alive).
    pub last_run: Option<String>,
    state_stamps: VecDeque<(u64, u64)>,
    rates_stamps: VecDeque<(u64, u64)>,
    sim_latency_ns: VecDeque<u64>,
    sup_latency_ns: VecDeque<u64>,
}

fn push_bounded<T>(q: &mut VecDeque<T>, v: T, cap: usize) {
    if q.len() == cap {
        q.pop_front();
    }
    q.push_back(v);
}

/// The p-th percentile (0..=1) of unsorted values.
pub fn percentile(values: &VecDeque<u64>, p: f64) -> Option<u64> {
    if values.is_empty() {
        return None;
    }
    let mut v: Vec<u64> = values.iter().copied().collect();
    v.sort_unstable();
    let i = ((v.len() - 1) as f64 * p.clamp(0.0, 1.0)).round() as usize;
    v.get(i).copied()
}

impl Dashboard {
    /// An empty dashboard of run `prefix`.
    pub fn new(prefix: &str, limits: RigLimits) -> Self {
        Dashboard {
            prefix: prefix.to_string(),
            limits,
            run: RunState::Waiting,
            status: None,
            state: None,
            rates: None,
            verdict: None,
            pos_trend: VecDeque::new(),
            angle_trend: VecDeque::new(),
            rejected: 0,
            wall_period_ns: None,
            last_run: None,
            state_stamps: VecDeque::new(),
            rates_stamps: VecDeque::new(),
            sim_latency_ns: VecDeque::new(),
            sup_latency_ns: VecDeque::new(),
        }
    }

    /// An actuator state arrived.
    pub fn on_state(&mut self, s: &ActuatorState) {
        if let Some(prev) = &self.state {
            if s.header.step > prev.header.step {
                let dt = s.header.stamp_ns.saturating_sub(prev.header.stamp_ns);
                let steps = s.header.step - prev.header.step;
                self.wall_period_ns = Some(dt / steps);
            }
        }
        push_bounded(
            &mut self.state_stamps,
            (s.header.step, s.header.stamp_ns),
            64,
        );
        self.state = Some(*s);
    }

    /// Joint rates arrived.
    pub fn on_rates(&mut self, r: &JointRates) {
        if let Some(&(_, stamp)) = self
            .state_stamps
            .iter()
            .rev()
            .find(|(step, _)| *step == r.source_step)
        {
            push_bounded(
                &mut self.sim_latency_ns,
                r.header.stamp_ns.saturating_sub(stamp),
                LATENCIES,
            );
        }
        push_bounded(
            &mut self.rates_stamps,
            (r.header.step, r.header.stamp_ns),
            64,
        );
        let e = r.task_error;
        let pos = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
        let ang = (e[3] * e[3] + e[4] * e[4]).sqrt();
        push_bounded(&mut self.pos_trend, (pos * 1e6) as u64, TREND);
        push_bounded(
            &mut self.angle_trend,
            (ang.to_degrees() * 1e3) as u64,
            TREND,
        );
        self.rates = Some(*r);
    }

    /// A verdict arrived.
    pub fn on_verdict(&mut self, v: &Verdict) {
        if let Some(&(_, stamp)) = self
            .rates_stamps
            .iter()
            .rev()
            .find(|(step, _)| *step == v.header.step)
        {
            push_bounded(
                &mut self.sup_latency_ns,
                v.header.stamp_ns.saturating_sub(stamp),
                LATENCIES,
            );
        }
        self.verdict = Some(*v);
    }

    /// A supervisor status arrived.
    pub fn on_status(&mut self, s: &SupervisorStatus) {
        self.status = Some(*s);
    }

    /// The step shown: the supervisor's, else the actuators'.
    pub fn step(&self) -> Option<u64> {
        self.status
            .map(|s| s.header.step)
            .or(self.state.map(|s| s.header.step))
    }

    /// The run's nodes as listed: the live ones (monitors and status queries left out) and
    /// the dead ones.
    pub fn on_nodes(&mut self, alive: Vec<String>, dead: Vec<String>) {
        self.run = if !alive.is_empty() {
            RunState::Live(alive)
        } else if !dead.is_empty() {
            RunState::Died(dead)
        } else {
            match self.run {
                RunState::Waiting => RunState::Waiting,
                _ => RunState::Ended,
            }
        };
    }
}

fn mode_style(mode: Option<SupervisorMode>) -> Style {
    let c = match mode {
        Some(SupervisorMode::Running) => Color::Green,
        Some(SupervisorMode::Holding) => Color::Yellow,
        Some(SupervisorMode::EmergencyStop) => Color::Red,
        _ => Color::Cyan,
    };
    Style::default().fg(c).add_modifier(Modifier::BOLD)
}

fn ms(ns: Option<u64>) -> String {
    ns.map_or("-".into(), |v| format!("{:.2}", v as f64 / 1e6))
}

/// How a value compares with a slow/stop threshold pair.
fn against(v: f64, slow: f64, stop: f64) -> (String, Color) {
    if !v.is_finite() || v == f64::MAX {
        ("not computed".into(), Color::DarkGray)
    } else if v <= stop {
        ("HELD".into(), Color::Red)
    } else if v < slow {
        ("scaled".into(), Color::Yellow)
    } else {
        ("ok".into(), Color::Green)
    }
}

fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        "-".into()
    }
}

fn fmt_sigma(v: f64) -> String {
    if !v.is_finite() || v == f64::MAX {
        "-".into()
    } else {
        format!("{v:.4}")
    }
}

/// Draws the dashboard.
pub fn render(frame: &mut Frame<'_>, d: &Dashboard) {
    let axes = d
        .state
        .map_or(0, |s| s.lengths().len())
        .max(d.rates.map_or(0, |r| r.rates().len()));
    let [top, sup, dock, act, sig, bottom] = Layout::vertical([
        // Two lines: the last run's ending is long.
        Constraint::Length(4),
        Constraint::Length(5),
        Constraint::Length(5),
        Constraint::Length(axes.max(1) as u16 + 2),
        Constraint::Length(5),
        Constraint::Length(6),
    ])
    .areas(frame.area());

    let (run_text, run_color) = match &d.run {
        RunState::Waiting => (
            match &d.last_run {
                Some(last) => format!(
                    "no process of this run is alive: its last run {last}; waiting for the next"
                ),
                None => "waiting: no process of this run is alive (not launched yet)".into(),
            },
            Color::Yellow,
        ),
        RunState::Live(names) => (format!("live: {}", names.join(", ")), Color::Green),
        RunState::Ended => (
            format!(
                "run ended{}: its processes are gone; last values shown{}",
                d.step()
                    .map(|s| format!(" at step {s}"))
                    .unwrap_or_default(),
                d.last_run
                    .as_ref()
                    .map(|l| format!(" ({l})"))
                    .unwrap_or_default()
            ),
            Color::Magenta,
        ),
        RunState::Died(names) => (format!("processes died: {}", names.join(", ")), Color::Red),
    };
    frame.render_widget(
        Paragraph::new(Line::from(vec![
            Span::styled(
                format!("VGT monitor, run {} ", d.prefix),
                Style::default().add_modifier(Modifier::BOLD),
            ),
            Span::styled(run_text, Style::default().fg(run_color)),
        ]))
        .wrap(Wrap { trim: true })
        .block(Block::default().borders(Borders::ALL).title(" q quits ")),
        top,
    );

    let [left, right] =
        Layout::horizontal([Constraint::Percentage(55), Constraint::Percentage(45)]).areas(sup);
    let status_lines = match &d.status {
        Some(s) => {
            let mode = s.mode().ok();
            vec![
                Line::from(vec![
                    Span::raw("mode "),
                    Span::styled(mode.map_or("?".into(), |m| m.to_string()), mode_style(mode)),
                    Span::raw(format!("   step {}", s.header.step)),
                ]),
                Line::from(format!(
                    "latched [{}]  last reasons [{}]",
                    s.latched_faults().map_or("?".into(), |r| r.to_string()),
                    s.last_reasons().map_or("?".into(), |r| r.to_string())
                )),
                Line::from(format!(
                    "{} checked: {} approved, {} scaled, {} held, {} e-stops",
                    s.commands_checked, s.approved, s.scaled, s.held, s.emergency_stops
                )),
            ]
        }
        None => vec![Line::from("mode -   (no supervisor status yet)")],
    };
    frame.render_widget(
        Paragraph::new(status_lines)
            .block(Block::default().borders(Borders::ALL).title(" supervisor ")),
        left,
    );
    let stage = d.rates.map_or("-".into(), |r| {
        r.stage().map_or("?".into(), |s| s.to_string())
    });
    let period = d.rates.map(|r| r.period_s).unwrap_or(d.limits.period_s);
    let wall = d.wall_period_ns.map(|n| n as f64 / 1e9);
    let verdict = d.verdict.map_or("-".into(), |v| {
        v.kind().map_or("?".into(), |k| match k {
            VerdictKind::Scaled => format!("scaled x{:.2}", v.scale),
            k => k.to_string(),
        })
    });
    frame.render_widget(
        Paragraph::new(vec![
            Line::from(format!(
                "step {}   stage {stage}",
                d.step().map_or("-".into(), |s| s.to_string())
            )),
            Line::from(format!(
                "period {:.3} s, wall {}{}",
                period,
                wall.map_or("-".into(), |w| format!("{w:.3} s")),
                wall.filter(|w| *w > 0.0)
                    .map(|w| format!(" (x{:.2})", period / w))
                    .unwrap_or_default()
            )),
            Line::from(format!("last verdict {verdict}")),
        ])
        .block(Block::default().borders(Borders::ALL).title(" step ")),
        right,
    );

    let [dl, dr] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(dock);
    let (pos, ang) = d.rates.map_or((f64::NAN, f64::NAN), |r| {
        let e = r.task_error;
        (
            (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt(),
            (e[3] * e[3] + e[4] * e[4]).sqrt(),
        )
    });
    let pos_data: Vec<u64> = d.pos_trend.iter().copied().collect();
    let ang_data: Vec<u64> = d.angle_trend.iter().copied().collect();
    frame.render_widget(
        Sparkline::default()
            .block(
                Block::default()
                    .borders(Borders::ALL)
                    .title(format!(" position error {} mm ", num(pos * 1e3, 3))),
            )
            .data(&pos_data)
            .style(Style::default().fg(Color::Cyan)),
        dl,
    );
    frame.render_widget(
        Sparkline::default()
            .block(
                Block::default()
                    .borders(Borders::ALL)
                    .title(format!(" angle error {} deg ", num(ang.to_degrees(), 4))),
            )
            .data(&ang_data)
            .style(Style::default().fg(Color::Cyan)),
        dr,
    );

    let lim = &d.limits;
    let block = Block::default().borders(Borders::ALL).title(format!(
        " actuators: length in {:.3}..{:.3} m, rate (rated {:.2} mm/s) ",
        lim.soft_min_length_m,
        lim.soft_max_length_m,
        lim.rated_speed_m_per_s * 1e3
    ));
    let inner = block.inner(act);
    frame.render_widget(block, act);
    let rows = Layout::vertical(vec![Constraint::Length(1); axes.max(1)]).split(inner);
    for (i, row) in rows.iter().enumerate().take(axes) {
        let l = d
            .state
            .and_then(|s| s.lengths().get(i).copied())
            .unwrap_or(f64::NAN);
        let r = d
            .verdict
            .and_then(|v| v.rates().get(i).copied())
            .or(d.rates.and_then(|r| r.rates().get(i).copied()))
            .unwrap_or(f64::NAN);
        let span = (lim.soft_max_length_m - lim.soft_min_length_m).max(1e-9);
        let ratio = ((l - lim.soft_min_length_m) / span).clamp(0.0, 1.0);
        let near = (l - lim.soft_min_length_m).min(lim.soft_max_length_m - l) < 0.01 * span * 5.0;
        let fast = r.abs() > lim.rated_speed_m_per_s * (1.0 + 1e-6);
        let color = if fast || near {
            Color::Yellow
        } else {
            Color::Green
        };
        let label = format!("b{}a{} {:.4} m {:+7.3} mm/s ", i / 3 + 1, i % 3, l, r * 1e3);
        let width = (row.width as usize).saturating_sub(label.chars().count() + 2);
        let filled = if ratio.is_finite() {
            (ratio * width as f64).round() as usize
        } else {
            0
        };
        frame.render_widget(
            Paragraph::new(Line::from(vec![
                Span::raw(label),
                Span::raw("["),
                Span::styled("█".repeat(filled), Style::default().fg(color)),
                Span::styled(
                    "·".repeat(width.saturating_sub(filled)),
                    Style::default().fg(Color::DarkGray),
                ),
                Span::raw("]"),
            ])),
            *row,
        );
    }

    let sig_lines = match &d.rates {
        Some(r) => {
            let rows = [
                (
                    "σ_min task ",
                    r.sigma_min_task,
                    lim.sigma_task_slow,
                    lim.sigma_task_stop,
                ),
                (
                    "σ_min J_d  ",
                    r.sigma_min_jd,
                    lim.sigma_jd_slow,
                    lim.sigma_jd_stop,
                ),
                (
                    "manipul.   ",
                    if r.manipulability > 0.0 {
                        r.manipulability
                    } else {
                        f64::NAN
                    },
                    lim.manipulability_slow,
                    lim.manipulability_stop,
                ),
            ];
            rows.iter()
                .map(|(name, v, slow, stop)| {
                    let (verdict, color) = against(*v, *slow, *stop);
                    Line::from(vec![
                        Span::raw(format!(
                            "{name}{:>10}  (scaled below {slow}, held at {stop})  ",
                            fmt_sigma(*v)
                        )),
                        Span::styled(verdict, Style::default().fg(color)),
                    ])
                })
                .collect()
        }
        None => vec![Line::from("no joint rates yet")],
    };
    frame.render_widget(
        Paragraph::new(sig_lines).block(
            Block::default()
                .borders(Borders::ALL)
                .title(" singular values "),
        ),
        sig,
    );

    let [bl, br] =
        Layout::horizontal([Constraint::Percentage(55), Constraint::Percentage(45)]).areas(bottom);
    let missed = d.status.map_or("-".into(), |s| {
        format!(
            "missed deadlines: simulator {}, proxy {}; contract violations {}",
            s.missed_deadlines_simulator, s.missed_deadlines_proxy, s.contract_violations
        )
    });
    let lat = |q: &VecDeque<u64>| {
        format!(
            "p50 {} p90 {} p99 {} ms (n {})",
            ms(percentile(q, 0.5)),
            ms(percentile(q, 0.9)),
            ms(percentile(q, 0.99)),
            q.len()
        )
    };
    frame.render_widget(
        Paragraph::new(vec![
            Line::from(missed),
            Line::from(format!("state->rates  {}", lat(&d.sim_latency_ns))),
            Line::from(format!("rates->verdict {}", lat(&d.sup_latency_ns))),
            Line::from(format!(
                "samples rejected by validation here: {}",
                d.rejected
            )),
        ])
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(" deadlines and latency "),
        ),
        bl,
    );
    let bus = d
        .state
        .map_or(vec![Line::from("no actuator state yet")], |s| {
            let b = s.bus;
            vec![
                Line::from(format!(
                    "frames sent {}, received {}",
                    b.frames_sent, b.frames_received
                )),
                Line::from(format!(
                    "CRC errors {}, timeouts {}, retries {}",
                    b.crc_errors, b.timeouts, b.retries
                )),
                Line::from(format!(
                    "slowest round trip {} ms",
                    ms(Some(b.max_round_trip_ns))
                )),
            ]
        });
    frame.render_widget(
        Paragraph::new(bus).block(Block::default().borders(Borders::ALL).title(" bus ")),
        br,
    );
}

/// The subscribers the monitor polls.
struct Feeds {
    status: iceoryx2::port::subscriber::Subscriber<Ipc, SupervisorStatus, ()>,
    states: iceoryx2::port::subscriber::Subscriber<Ipc, ActuatorState, ()>,
    rates: iceoryx2::port::subscriber::Subscriber<Ipc, JointRates, ()>,
    verdicts: iceoryx2::port::subscriber::Subscriber<Ipc, Verdict, ()>,
}

fn subscribe<T: Payload>(
    node: &IpcNode,
) -> Result<iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>, TransportError> {
    node.pubsub::<T>()?
        .subscriber_builder()
        .create()
        .map_err(|source| TransportError::Subscriber {
            name: node.config().service_name(T::SERVICE),
            source,
        })
}

fn drain<T: Payload>(
    sub: &iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>,
    rejected: &mut u64,
    mut f: impl FnMut(&T),
) -> Result<(), TransportError> {
    while let Some(sample) = sub.receive()? {
        let p = *sample.payload();
        drop(sample);
        match p.validate() {
            Ok(()) => f(&p),
            Err(_) => *rejected += 1,
        }
    }
    Ok(())
}

impl Feeds {
    fn open(node: &IpcNode) -> Result<Self, TransportError> {
        Ok(Feeds {
            status: subscribe(node)?,
            states: subscribe(node)?,
            rates: subscribe(node)?,
            verdicts: subscribe(node)?,
        })
    }

    fn poll(&self, d: &mut Dashboard) -> Result<(), TransportError> {
        let mut rejected = d.rejected;
        // Actuator states first: a rate's latency is measured against its state's stamp.
        drain(&self.states, &mut rejected, |s| d.on_state(s))?;
        drain(&self.rates, &mut rejected, |r| d.on_rates(r))?;
        drain(&self.verdicts, &mut rejected, |v| d.on_verdict(v))?;
        drain(&self.status, &mut rejected, |s| d.on_status(s))?;
        d.rejected = rejected;
        Ok(())
    }
}

/// Whether a node of the run is one of the run's own processes (not a monitor, a status
/// query or a test's watcher).
fn is_run_process(name: &str) -> bool {
    let role = name.rsplit('/').next().unwrap_or(name);
    !(role.starts_with("monitor-") || role.starts_with("status-"))
}

fn list(
    node: &IpcNode,
    last_run_file: Option<&Path>,
    d: &mut Dashboard,
) -> Result<(), TransportError> {
    let mut alive = Vec::new();
    let mut dead = Vec::new();
    for n in node.list_nodes(CleanupScope::Prefix(node.config().prefix()))? {
        let Some(name) = n.name else { continue };
        if !is_run_process(&name) {
            continue;
        }
        let role = name.rsplit('/').next().unwrap_or(&name).to_string();
        match n.liveness {
            Liveness::Alive => alive.push(role),
            Liveness::Dead => dead.push(role),
            _ => {}
        }
    }
    alive.sort();
    dead.sort();
    if alive.is_empty() {
        d.last_run = last_run_file
            .and_then(|p| std::fs::read_to_string(p).ok())
            .map(|l| l.trim_end().to_string());
    }
    d.on_nodes(alive, dead);
    Ok(())
}

/// Attaches to the run and shows the dashboard until the operator quits.
pub fn run(opts: &MonitorOptions) -> Result<(), MonitorError> {
    use crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
    // The period only matters for event deadlines, and the monitor opens no event service.
    let period = Duration::from_secs_f64(opts.limits.period_s.max(1e-3));
    // iceoryx2's own warnings (a late port event) would write over the screen and the
    // progress lines: errors only from here on.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let config = IpcConfig::from_args(opts.prefix.as_deref(), opts.domain.as_deref(), period)?;
    let node = IpcNode::create(&config, &format!("monitor-{}", std::process::id()))?;
    let feeds = Feeds::open(&node)?;
    let mut d = Dashboard::new(config.prefix().as_str(), opts.limits);
    let mut terminal = ratatui::try_init()?;
    let result = (|| -> Result<(), MonitorError> {
        let mut last_list = None::<Instant>;
        loop {
            if last_list.is_none_or(|t| t.elapsed() >= Duration::from_millis(500)) {
                list(&node, opts.last_run_file.as_deref(), &mut d)?;
                last_list = Some(Instant::now());
            }
            feeds.poll(&mut d)?;
            terminal.draw(|f| render(f, &d))?;
            if event::poll(opts.refresh)? {
                if let Event::Key(k) = event::read()? {
                    let ctrl_c = k.modifiers.contains(KeyModifiers::CONTROL)
                        && matches!(k.code, KeyCode::Char('c'));
                    if k.kind == KeyEventKind::Press
                        && (ctrl_c || matches!(k.code, KeyCode::Char('q') | KeyCode::Esc))
                    {
                        return Ok(());
                    }
                }
            }
            // SIGINT/SIGTERM from outside (the node catches them).
            if node.node().wait(Duration::ZERO).is_err() {
                return Ok(());
            }
        }
    })();
    let restored = ratatui::try_restore();
    result?;
    restored?;
    Ok(())
}
