//! The latency and jitter suite on the two-core rig host: every figure an HDR histogram (p50,
//! p90, p99, p99.9, p99.99, max, count), written as text and as an SVG plot, each beside its
//! floor measured in the same run:
//!
//! 1. **one hop**: the contract's ActuatorState (736 B) out and Verdict (448 B) back through
//!    the project's services (`ContractPublisher`/`ContractSubscriber`: validation, sequence,
//!    notification, WaitSet), against a bare iceoryx2 publish + event hop of the same sizes
//!    and a Unix datagram socket doing the same; one way each, from `CLOCK_MONOTONIC` stamps
//!    taken by sender and receiver (this process on core 0, the echo on core 1);
//! 2. **the decision path**: this process plays the actuator proxy (core 0), publishes the
//!    state of step k to the real `simulator` (core 1) and `supervisor` (core 0) and waits
//!    until it holds the verdict for step k + 1; against a bare three-process iceoryx2 chain
//!    pinned the same way (736 B, 888 B, 448 B hops) plus the in-process compute of the
//!    simulator (`SimulatorCore::on_state`) and the supervisor (`Supervisor::on_state` +
//!    `on_command`) over the same steps; and again with the simulator (the chain's b) on
//!    core 0 too (`--placement`), each placement against its own floor: on a virtual host
//!    a wake-up across cores can cost several times one on the same core;
//! 3. **loop wake-up jitter**: a process waking on the proxy's fixed grid with the proxy's
//!    mechanism (`actuator_proxy::trio::Schedule::wait_plan`: a WaitSet timeout in whole
//!    milliseconds, the last one slept), at 1 ms and at the
//!    launcher's wall period (71.4 ms), against `cyclictest` (rt-tests) on the same core, at
//!    the same priority, period and count; a wake-up later than the next boundary is a
//!    missed deadline;
//! 4. **compute inside the running processes**: the actuator proxy's bus cycle from its own
//!    counter (`StepCounters::bus_cycle_ns` of every ActuatorState) in a `vgt launch` run,
//!    with its step counters, and the simulator's and the supervisor's step times from their
//!    own counters (`startup::step_time`, in their stop lines).
//!
//! Every measuring process locks its memory (`mlockall`) and runs SCHED_FIFO 50 when the
//! machine allows it (the output says when it does not); the simulator and supervisor get
//! SCHED_FIFO 50 from this process (they do not lock their memory). The `vgt launch` run of
//! part 4 runs at normal priority, as launched.
//!
//! `cargo bench -p rt_tests --bench latency_suite -- [--label idle] [--out DIR]
//! [--hops N] [--steps N] [--jitter-cycles N] [--rig-cycles N] [--skip-launch]
//! [--only hop,decision,jitter,launch] [--spin-us N] [--rounds N] [--baseline DIR]
//! [--placement split,together]`
//! (build the workspace's release binaries first). The decision path runs the bare chain
//! and the real peers in `--rounds` rounds (default 3), each variant once a round: this
//! build, this build with `--spin-us N` (default 200; 0: not) and, with `--baseline DIR`,
//! the `simulator` and `supervisor` binaries in DIR (an earlier build, before and after
//! side by side); each split hop by hop from the payloads' stamps, with the CPU the two
//! peers used (`/proc/PID/schedstat`); `scripts/latency_suite.sh` runs it idle
//! and under stress-ng and installs what it needs. Writes `DIR/LABEL/summary.txt` and one
//! SVG per figure.

use actuator_proxy::trio::Schedule;
use controller::rig::Rig;
use controller::scenario::Scenario;
use controller::supervision::{Limits, Supervisor};
use hdrhistogram::Histogram;
use rt_tests::ipc::{unique_domain, unique_prefix};
use rt_tests::process::ChildGuard;
use rt_tests::trio::TrioOptions;
use rt_tests::workspace::{binary, root};
use shared_types::transport::iceoryx2::prelude::{CallbackProgression, ServiceName};
use shared_types::transport::{monotonic_ns, IpcConfig, IpcNode};
use shared_types::{ActuatorState, Control, ControlCommand, Reasons, Verdict, VerdictKind};
use simulator::SimulatorCore;
use std::fmt::Write as _;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

const MEASURE_CORE: usize = 0;
const ECHO_CORE: usize = 1;
const STATE_BYTES: usize = size_of::<ActuatorState>();
const RATES_BYTES: usize = size_of::<shared_types::JointRates>();
const VERDICT_BYTES: usize = size_of::<Verdict>();
/// Pings, steps or cycles at the start of each measurement that are not recorded (first
/// use of every page and code path, the peers' start-up).
const WARM_UP: u64 = 20;
/// Time scale of the decision-path runs: the rig's 0.25 s period becomes 25 ms.
const DECISION_TIME_SCALE: f64 = 10.0;
/// The launcher's time scale (its wall period is the rig's jitter period).
const LAUNCH_TIME_SCALE: f64 = 3.5;

// ---------------------------------------------------------------------------------------
// Histograms, text, plots

fn histogram() -> Histogram<u64> {
    // 1 ns .. 100 s, 3 significant digits.
    Histogram::new_with_bounds(1, 100_000_000_000, 3).expect("valid bounds")
}

fn record(h: &mut Histogram<u64>, ns: u64) {
    h.saturating_record(ns.max(1));
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

/// One figure: a name and its histogram (ns).
struct Series {
    name: String,
    h: Histogram<u64>,
}

impl Series {
    fn new(name: impl Into<String>, h: Histogram<u64>) -> Self {
        Self {
            name: name.into(),
            h,
        }
    }

    fn q(&self, p: f64) -> u64 {
        self.h.value_at_quantile(p)
    }

    fn line(&self) -> String {
        format!(
            "{:<58} p50 {:>9.1}  p90 {:>9.1}  p99 {:>9.1}  p99.9 {:>9.1}  p99.99 {:>9.1}  max {:>9.1} µs  n {}",
            self.name,
            us(self.q(0.5)),
            us(self.q(0.9)),
            us(self.q(0.99)),
            us(self.q(0.999)),
            us(self.q(0.9999)),
            us(self.h.max()),
            self.h.len()
        )
    }
}

/// The report: text lines, and the figures plotted per group.
struct Report {
    dir: PathBuf,
    label: String,
    text: String,
}

impl Report {
    fn say(&mut self, line: impl AsRef<str>) {
        println!("{}", line.as_ref());
        self.text.push_str(line.as_ref());
        self.text.push('\n');
    }

    /// Prints a group of series and plots them into `DIR/LABEL/<file>.svg`.
    fn group(&mut self, title: &str, file: &str, series: &[&Series]) {
        self.say(format!("\n== {title} [{}]", self.label));
        for s in series {
            self.say(format!("  {}", s.line()));
        }
        let path = self.dir.join(format!("{file}.svg"));
        if let Err(e) = plot(&path, &format!("{title} ({})", self.label), series) {
            self.say(format!("  (plot {} failed: {e})", path.display()));
        }
    }

    fn ratio(&mut self, what: &str, value: f64, goal: f64) {
        let verdict = if value <= goal { "met" } else { "NOT met" };
        self.say(format!(
            "  goal {what}: {value:.2} (goal <= {goal:.2}): {verdict}"
        ));
    }
}

/// Latency by percentile (x: 0 = p0 .. 5 = p99.999, log spaced), one line per series.
fn plot(path: &Path, title: &str, series: &[&Series]) -> Result<()> {
    use plotters::prelude::*;
    let root = SVGBackend::new(path, (960, 540)).into_drawing_area();
    root.fill(&WHITE)?;
    let ymax = series.iter().map(|s| us(s.h.max())).fold(1.0f64, f64::max) * 1.5;
    let ymin = series
        .iter()
        .map(|s| us(s.h.min()))
        .fold(f64::INFINITY, f64::min)
        .clamp(0.01, ymax / 10.0)
        * 0.7;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..5f64, (ymin..ymax).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("percentile")
        .y_desc("latency, µs (log)")
        .x_labels(6)
        .x_label_formatter(&|x| {
            let p = 100.0 * (1.0 - 10f64.powf(-x));
            format!(
                "p{}",
                format!("{p:.3}")
                    .trim_end_matches('0')
                    .trim_end_matches('.')
            )
        })
        .draw()?;
    let colors = [RED, BLUE, GREEN, MAGENTA, BLACK, CYAN];
    for (k, s) in series.iter().enumerate() {
        let color = colors[k % colors.len()];
        let points = (0..=500).map(|i| {
            let x = f64::from(i) / 100.0;
            let q = (1.0 - 10f64.powf(-x)).min(1.0);
            (x, us(s.h.value_at_quantile(q)).max(ymin))
        });
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(2)))?
            .label(s.name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    root.present()?;
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Real-time set-up and pinning

/// Pins the calling process to `core`.
fn pin_self(core: usize) {
    pin(0, core);
}

fn pin(pid: i32, core: usize) {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; the call only reads it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        libc::sched_setaffinity(pid, std::mem::size_of::<libc::cpu_set_t>(), &set);
    }
}

/// SCHED_FIFO 50 for `pid` (0: this process); the error when refused.
fn fifo(pid: i32) -> std::result::Result<(), String> {
    let param = libc::sched_param { sched_priority: 50 };
    // SAFETY: plain system call on a valid parameter.
    let r = unsafe { libc::sched_setscheduler(pid, libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error().to_string())
    }
}

/// mlockall + SCHED_FIFO 50 for this process; what was granted, in words.
fn realtime() -> String {
    // SAFETY: plain system call.
    let locked = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0;
    let lock = if locked {
        "mlockall granted".to_string()
    } else {
        format!("mlockall refused ({})", std::io::Error::last_os_error())
    };
    match fifo(0) {
        Ok(()) => format!("{lock}, SCHED_FIFO 50 granted"),
        Err(e) => format!("{lock}, SCHED_FIFO refused ({e}): normal priority"),
    }
}

// ---------------------------------------------------------------------------------------
// Arguments

struct Opts {
    role: Option<String>,
    label: String,
    out: PathBuf,
    hops: u64,
    steps: u64,
    jitter_cycles: u64,
    rig_cycles: u64,
    skip_launch: bool,
    /// Parts to run (hop, decision, jitter, launch); empty: all.
    only: Vec<String>,
    /// The decision path also with the peers spinning this many µs (0: not).
    spin_us: u64,
    /// A directory with baseline simulator and supervisor binaries, run beside this build's.
    baseline: Option<PathBuf>,
    /// Rounds of the decision path's variants.
    rounds: u64,
    /// Where the decision path's simulator runs, each placement measured in every round.
    placements: Vec<Placement>,
    /// Role arguments.
    prefix: String,
    domain: String,
    count: u64,
    period_ns: u64,
    file: Option<PathBuf>,
    core: usize,
}

fn opts() -> Result<Opts> {
    let mut o = Opts {
        role: None,
        label: "idle".into(),
        out: root().join("target/latency"),
        hops: 20_000,
        steps: 600,
        jitter_cycles: 500_000,
        rig_cycles: 300,
        skip_launch: false,
        only: Vec::new(),
        spin_us: 200,
        baseline: None,
        rounds: 3,
        placements: vec![Placement::Split, Placement::Together],
        prefix: String::new(),
        domain: String::new(),
        count: 0,
        period_ns: 1_000_000,
        file: None,
        core: ECHO_CORE,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut v = || it.next().ok_or_else(|| format!("{a} needs a value"));
        match a.as_str() {
            "--bench" => {}
            "--role" => o.role = Some(v()?),
            "--label" => o.label = v()?,
            "--out" => o.out = v()?.into(),
            "--hops" => o.hops = v()?.parse()?,
            "--steps" => o.steps = v()?.parse()?,
            "--jitter-cycles" => o.jitter_cycles = v()?.parse()?,
            "--rig-cycles" => o.rig_cycles = v()?.parse()?,
            "--skip-launch" => o.skip_launch = true,
            "--only" => o.only = v()?.split(',').map(str::to_string).collect(),
            "--spin-us" => o.spin_us = v()?.parse()?,
            "--baseline" => o.baseline = Some(v()?.into()),
            "--rounds" => o.rounds = v()?.parse()?,
            "--placement" => {
                o.placements = v()?
                    .split(',')
                    .map(Placement::parse)
                    .collect::<Result<_>>()?
            }
            "--prefix" => o.prefix = v()?,
            "--domain" => o.domain = v()?,
            "--count" => o.count = v()?.parse()?,
            "--period-ns" => o.period_ns = v()?.parse()?,
            "--file" => o.file = Some(v()?.into()),
            "--core" => o.core = v()?.parse()?,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    Ok(o)
}

fn main() -> Result<()> {
    let o = opts()?;
    match o.role.as_deref() {
        None => suite(&o),
        Some("echo-contract") => echo_contract(&o),
        Some("echo-bare") => echo_bare(&o),
        Some("echo-uds") => echo_uds(&o),
        Some("chain-b") => chain_relay(&o, "b"),
        Some("chain-c") => chain_relay(&o, "c"),
        Some("wakeup") => wakeup(&o),
        Some(other) => Err(format!("unknown role {other}").into()),
    }
}

/// This executable in `role`, pinned to `core`, waited for until it says READY.
fn spawn_role(role: &str, core: usize, args: &[String]) -> Result<ChildGuard> {
    let exe = std::env::current_exe()?;
    let child = ChildGuard::spawn(
        role,
        Command::new(exe)
            .args(["--role", role, "--core", &core.to_string()])
            .args(args),
    )?;
    child
        .expect_line(Duration::from_secs(30), |l| l.starts_with("READY"))
        .map_err(|e| format!("{role} did not start: {e}"))?;
    Ok(child)
}

/// A role's common start: pinned to `--core`, real-time where allowed (READY is printed
/// by the role once its ports exist).
fn role_setup(o: &Opts) {
    pin_self(o.core);
    let _ = realtime();
}

fn config(o: &Opts, period: Duration) -> Result<IpcConfig> {
    Ok(IpcConfig::from_args(
        Some(&o.prefix),
        Some(&o.domain),
        period,
    )?)
}

fn role_args(prefix: &str, domain: &str, count: u64) -> Vec<String> {
    vec![
        "--prefix".into(),
        prefix.into(),
        "--domain".into(),
        domain.into(),
        "--count".into(),
        count.to_string(),
    ]
}

// ---------------------------------------------------------------------------------------
// 1. One hop

/// The contract's services: ActuatorState in, Verdict out stamped with its arrival.
fn echo_contract(o: &Opts) -> Result<()> {
    role_setup(o);
    let node = IpcNode::create(&config(o, Duration::from_millis(1))?, "echo")?;
    let states = node.subscriber::<ActuatorState>()?;
    let mut verdicts = node.publisher::<Verdict>()?;
    let waitset = node.waitset()?;
    let _guard = states.attach_to(&waitset)?;
    println!("READY");
    let mut done = 0;
    let end = Instant::now() + Duration::from_secs(600);
    while done < o.count && Instant::now() < end {
        waitset.wait_and_process_once_with_timeout(
            |_| CallbackProgression::Stop,
            Duration::from_millis(100),
        )?;
        let _ = states.take_events();
        while let Some(s) = states.receive()? {
            let got = monotonic_ns()?;
            let mut v = Verdict::new(
                s.header.step,
                got,
                s.axis_count,
                VerdictKind::Approved,
                Reasons::default(),
            );
            v.rates_mps[0] = 1e-4;
            verdicts.publish(&v)?;
            done += 1;
        }
    }
    Ok(())
}

fn bare_name(prefix: &str, which: &str) -> Result<ServiceName> {
    Ok(ServiceName::new(&format!("{prefix}/bare/{which}"))?)
}

/// A bare iceoryx2 hop: a publisher and a notifier on `which`.
struct BareOut<const N: usize> {
    publisher: shared_types::transport::iceoryx2::port::publisher::Publisher<
        shared_types::transport::Ipc,
        [u8; N],
        (),
    >,
    notifier:
        shared_types::transport::iceoryx2::port::notifier::Notifier<shared_types::transport::Ipc>,
}

impl<const N: usize> BareOut<N> {
    fn new(node: &IpcNode, prefix: &str, which: &str) -> Result<Self> {
        let name = bare_name(prefix, which)?;
        let publisher = node
            .node()
            .service_builder(&name)
            .publish_subscribe::<[u8; N]>()
            .open_or_create()?
            .publisher_builder()
            .create()?;
        let notifier = node
            .node()
            .service_builder(&name)
            .event()
            .open_or_create()?
            .notifier_builder()
            .create()?;
        Ok(Self {
            publisher,
            notifier,
        })
    }

    /// Sends `stamp_ns` and `step` in the first 16 bytes of an N-byte sample, and notifies.
    fn send(&self, step: u64, stamp_ns: u64) -> Result<()> {
        self.send_words(&[step, stamp_ns])
    }

    /// Sends `words` (at most 4) at the start of an N-byte sample, and notifies.
    fn send_words(&self, words: &[u64]) -> Result<()> {
        let mut payload = [0u8; N];
        for (k, w) in words.iter().take(4).enumerate() {
            payload[8 * k..8 * k + 8].copy_from_slice(&w.to_ne_bytes());
        }
        self.publisher.send_copy(payload)?;
        self.notifier.notify()?;
        Ok(())
    }
}

/// The receiving end of a bare hop: a subscriber and a listener.
struct BareIn<const N: usize> {
    subscriber: shared_types::transport::iceoryx2::port::subscriber::Subscriber<
        shared_types::transport::Ipc,
        [u8; N],
        (),
    >,
    listener:
        shared_types::transport::iceoryx2::port::listener::Listener<shared_types::transport::Ipc>,
}

impl<const N: usize> BareIn<N> {
    fn new(node: &IpcNode, prefix: &str, which: &str) -> Result<Self> {
        let name = bare_name(prefix, which)?;
        let listener = node
            .node()
            .service_builder(&name)
            .event()
            .open_or_create()?
            .listener_builder()
            .create()?;
        let subscriber = node
            .node()
            .service_builder(&name)
            .publish_subscribe::<[u8; N]>()
            .open_or_create()?
            .subscriber_builder()
            .create()?;
        Ok(Self {
            subscriber,
            listener,
        })
    }

    /// Blocks on the event (at most `timeout`), then takes the newest sample: (step, stamp).
    fn wait(&self, timeout: Duration) -> Result<Option<(u64, u64)>> {
        Ok(self.wait_words(timeout)?.map(|w| (w[0], w[1])))
    }

    /// Blocks on the event (at most `timeout`), then takes the newest sample's first 4 words.
    fn wait_words(&self, timeout: Duration) -> Result<Option<[u64; 4]>> {
        if let Some(v) = self.take()? {
            return Ok(Some(v));
        }
        self.listener.timed_wait(|_| {}, timeout)?;
        self.take()
    }

    fn take(&self) -> Result<Option<[u64; 4]>> {
        let mut last = None;
        while let Some(s) = self.subscriber.receive()? {
            let p = s.payload();
            let word = |k: usize| u64::from_ne_bytes(p[8 * k..8 * k + 8].try_into().unwrap());
            last = Some([word(0), word(1), word(2), word(3)]);
        }
        Ok(last)
    }
}

fn echo_bare(o: &Opts) -> Result<()> {
    role_setup(o);
    let node = IpcNode::create(&config(o, Duration::from_millis(1))?, "echo")?;
    let input = BareIn::<STATE_BYTES>::new(&node, &o.prefix, "fwd")?;
    let output = BareOut::<VERDICT_BYTES>::new(&node, &o.prefix, "back")?;
    println!("READY");
    let mut done = 0;
    let end = Instant::now() + Duration::from_secs(600);
    while done < o.count && Instant::now() < end {
        if let Some((step, _)) = input.wait(Duration::from_millis(100))? {
            output.send(step, monotonic_ns()?)?;
            done += 1;
        }
    }
    Ok(())
}

fn uds_paths(prefix: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir();
    let tag = prefix.replace('/', "_");
    (
        dir.join(format!("{tag}-measure.sock")),
        dir.join(format!("{tag}-echo.sock")),
    )
}

fn echo_uds(o: &Opts) -> Result<()> {
    role_setup(o);
    let (measure, echo) = uds_paths(&o.prefix);
    let _ = std::fs::remove_file(&echo);
    let sock = UnixDatagram::bind(&echo)?;
    sock.set_read_timeout(Some(Duration::from_secs(5)))?;
    println!("READY");
    let mut buf = [0u8; STATE_BYTES];
    let mut reply = [0u8; VERDICT_BYTES];
    for _ in 0..o.count {
        let n = sock.recv(&mut buf)?;
        let got = monotonic_ns()?;
        if n < 16 {
            continue;
        }
        reply[..8].copy_from_slice(&buf[..8]);
        reply[8..16].copy_from_slice(&got.to_ne_bytes());
        sock.send_to(&reply, &measure)?;
    }
    let _ = std::fs::remove_file(&echo);
    Ok(())
}

/// Paces `count` pings every `period` on a fixed grid; `ping(k)` sends one and returns the
/// two one-way hops (out, back) in ns.
fn pace(
    count: u64,
    period: Duration,
    mut ping: impl FnMut(u64) -> Result<(u64, u64)>,
) -> Result<Histogram<u64>> {
    let mut h = histogram();
    let t0 = Instant::now();
    for k in 0..count + WARM_UP {
        let (out, back) = ping(k)?;
        if k >= WARM_UP {
            record(&mut h, out);
            record(&mut h, back);
        }
        let next = t0 + period * u32::try_from(k + 1).unwrap_or(u32::MAX);
        if let Some(left) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(left);
        }
    }
    Ok(h)
}

fn hops(o: &Opts, r: &mut Report) -> Result<()> {
    let period = Duration::from_millis(1);
    let n = o.hops;
    // The project's services.
    let prefix = unique_prefix("lat-hop").to_string();
    let domain = unique_domain();
    let cfg = IpcConfig::from_args(Some(&prefix), Some(&domain), period)?;
    let node = IpcNode::create(&cfg, "measure")?;
    let mut states = node.publisher::<ActuatorState>()?;
    let verdicts = node.subscriber::<Verdict>()?;
    let waitset = node.waitset()?;
    let _guard = verdicts.attach_to(&waitset)?;
    let echo = spawn_role(
        "echo-contract",
        ECHO_CORE,
        &role_args(&prefix, &domain, n + WARM_UP),
    )?;
    std::thread::sleep(Duration::from_millis(300));
    let axes = shared_types::axes_for_bays(4) as u32;
    let contract = pace(n, period, |k| {
        let mut s = ActuatorState::new(k, monotonic_ns()?, axes);
        s.lengths_m[..axes as usize].fill(0.5);
        states.publish(&s)?;
        let end = Instant::now() + Duration::from_secs(5);
        loop {
            if let Some(v) = verdicts.receive()? {
                if v.header.step == k {
                    let now = monotonic_ns()?;
                    return Ok((
                        v.header.stamp_ns.saturating_sub(s.header.stamp_ns),
                        now.saturating_sub(v.header.stamp_ns),
                    ));
                }
                continue;
            }
            if Instant::now() > end {
                return Err(format!("no verdict for ping {k}").into());
            }
            waitset.wait_and_process_once_with_timeout(
                |_| CallbackProgression::Stop,
                Duration::from_millis(100),
            )?;
            let _ = verdicts.take_events();
        }
    })?;
    drop(echo);

    // Bare iceoryx2, the same sizes.
    let prefix = unique_prefix("lat-bare").to_string();
    let domain = unique_domain();
    let cfg = IpcConfig::from_args(Some(&prefix), Some(&domain), period)?;
    let node = IpcNode::create(&cfg, "measure")?;
    let output = BareOut::<STATE_BYTES>::new(&node, &prefix, "fwd")?;
    let input = BareIn::<VERDICT_BYTES>::new(&node, &prefix, "back")?;
    let echo = spawn_role(
        "echo-bare",
        ECHO_CORE,
        &role_args(&prefix, &domain, n + WARM_UP),
    )?;
    std::thread::sleep(Duration::from_millis(300));
    let bare = pace(n, period, |k| {
        let sent = monotonic_ns()?;
        output.send(k, sent)?;
        let end = Instant::now() + Duration::from_secs(5);
        loop {
            if let Some((step, stamp)) = input.wait(Duration::from_millis(100))? {
                if step == k {
                    let now = monotonic_ns()?;
                    return Ok((stamp.saturating_sub(sent), now.saturating_sub(stamp)));
                }
            }
            if Instant::now() > end {
                return Err(format!("no bare reply for ping {k}").into());
            }
        }
    })?;
    drop(echo);

    // A Unix datagram socket.
    let prefix = unique_prefix("lat-uds").to_string();
    let (measure, echo_path) = uds_paths(&prefix);
    let _ = std::fs::remove_file(&measure);
    let sock = UnixDatagram::bind(&measure)?;
    sock.set_read_timeout(Some(Duration::from_secs(5)))?;
    let echo = spawn_role("echo-uds", ECHO_CORE, &role_args(&prefix, "-", n + WARM_UP))?;
    let mut buf = [0u8; STATE_BYTES];
    let mut reply = [0u8; VERDICT_BYTES];
    let uds = pace(n, period, |k| {
        let sent = monotonic_ns()?;
        buf[..8].copy_from_slice(&k.to_ne_bytes());
        buf[8..16].copy_from_slice(&sent.to_ne_bytes());
        sock.send_to(&buf, &echo_path)?;
        loop {
            sock.recv(&mut reply)?;
            let step = u64::from_ne_bytes(reply[..8].try_into()?);
            if step == k {
                let stamp = u64::from_ne_bytes(reply[8..16].try_into()?);
                let now = monotonic_ns()?;
                return Ok((stamp.saturating_sub(sent), now.saturating_sub(stamp)));
            }
        }
    })?;
    drop(echo);
    let _ = std::fs::remove_file(&measure);

    let contract = Series::new(
        "contract services (ActuatorState 736 B / Verdict 448 B)",
        contract,
    );
    let bare = Series::new("bare iceoryx2 publish + event, same sizes (floor)", bare);
    let uds = Series::new("Unix datagram socket, same sizes", uds);
    r.group(
        &format!("one hop, one way, core {MEASURE_CORE} <-> core {ECHO_CORE}, a ping every 1 ms"),
        "hop",
        &[&contract, &bare, &uds],
    );
    let med = contract.q(0.5) as f64 / bare.q(0.5) as f64;
    let p99 = contract.q(0.99) as f64 / bare.q(0.99) as f64;
    r.say(format!(
        "  contract / bare iceoryx2: median {med:.2}, p99 {p99:.2}; Unix socket / bare: median {:.2}",
        uds.q(0.5) as f64 / bare.q(0.5) as f64
    ));
    Ok(())
}

// ---------------------------------------------------------------------------------------
// 2. The decision path

/// A relay of the bare chain: b takes the state-sized sample and sends a rates-sized one,
/// c takes that and sends a verdict-sized one back. Each adds the instant it took its sample
/// (words 2 and 3) for the hop-by-hop split.
fn chain_relay(o: &Opts, which: &str) -> Result<()> {
    role_setup(o);
    let node = IpcNode::create(&config(o, Duration::from_millis(25))?, which)?;
    let end = Instant::now() + Duration::from_secs(600);
    let mut done = 0;
    if which == "b" {
        let input = BareIn::<STATE_BYTES>::new(&node, &o.prefix, "chain1")?;
        let output = BareOut::<RATES_BYTES>::new(&node, &o.prefix, "chain2")?;
        println!("READY");
        while done < o.count && Instant::now() < end {
            if let Some(w) = input.wait_words(Duration::from_millis(100))? {
                output.send_words(&[w[0], w[1], monotonic_ns()?])?;
                done += 1;
            }
        }
    } else {
        let input = BareIn::<RATES_BYTES>::new(&node, &o.prefix, "chain2")?;
        let output = BareOut::<VERDICT_BYTES>::new(&node, &o.prefix, "chain3")?;
        println!("READY");
        while done < o.count && Instant::now() < end {
            if let Some(w) = input.wait_words(Duration::from_millis(100))? {
                output.send_words(&[w[0], w[1], w[2], monotonic_ns()?])?;
                done += 1;
            }
        }
    }
    Ok(())
}

/// CPU time of process `pid` so far (`/proc/PID/schedstat`, ns).
fn cpu_ns(pid: u32) -> Option<u64> {
    std::fs::read_to_string(format!("/proc/{pid}/schedstat"))
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Where the decision path's middle process (the simulator, the bare chain's b) runs; the
/// proxy (this process) and the supervisor (c) are on `MEASURE_CORE` in both.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Placement {
    /// On `ECHO_CORE`, as `vgt launch` places it: the state and the rates cross cores.
    Split,
    /// On `MEASURE_CORE` with the other two: every hop a hand-off on one core.
    Together,
}

impl Placement {
    fn parse(s: &str) -> Result<Self> {
        match s {
            "split" => Ok(Self::Split),
            "together" => Ok(Self::Together),
            other => Err(format!("--placement takes split and together, not {other}").into()),
        }
    }

    fn middle_core(self) -> usize {
        match self {
            Self::Split => ECHO_CORE,
            Self::Together => MEASURE_CORE,
        }
    }

    fn describe(self) -> String {
        match self {
            Self::Split => {
                format!("simulator on core {ECHO_CORE}, the rest on core {MEASURE_CORE}")
            }
            Self::Together => format!("all on core {MEASURE_CORE}"),
        }
    }
}

/// One variant of the decision path, accumulated over the rounds: the path and its three
/// hops, and the CPU its two middle processes used while measured.
struct PathRun {
    name: String,
    path: Histogram<u64>,
    /// State published -> taken by the simulator (b).
    hop1: Histogram<u64>,
    /// Taken by the simulator -> taken by the supervisor (c): the simulator's compute and
    /// publish included.
    hop2: Histogram<u64>,
    /// Taken by the supervisor -> the verdict held by the proxy: its judging included.
    hop3: Histogram<u64>,
    /// CPU of the simulator (b) and the supervisor (c) over the measured steps, ns.
    cpu: [u64; 2],
    /// Wall time of the measured steps.
    wall: Duration,
    notes: Vec<String>,
}

impl PathRun {
    fn new(name: &str) -> Self {
        Self {
            name: name.into(),
            path: histogram(),
            hop1: histogram(),
            hop2: histogram(),
            hop3: histogram(),
            cpu: [0; 2],
            wall: Duration::ZERO,
            notes: Vec::new(),
        }
    }

    fn hops(&mut self, sent_ns: u64, first_ns: u64, second_ns: u64, held_ns: u64) {
        record(&mut self.hop1, first_ns.saturating_sub(sent_ns));
        record(&mut self.hop2, second_ns.saturating_sub(first_ns));
        record(&mut self.hop3, held_ns.saturating_sub(second_ns));
    }

    fn add_cpu(&mut self, before: [Option<u64>; 2], after: [Option<u64>; 2]) {
        for k in 0..2 {
            if let (Some(b), Some(a)) = (before[k], after[k]) {
                self.cpu[k] += a.saturating_sub(b);
            }
        }
    }

    fn line(&self) -> String {
        let q = |h: &Histogram<u64>, p: f64| us(h.value_at_quantile(p));
        let steps = self.path.len().max(1) as f64;
        let share = |ns: u64| 100.0 * ns as f64 / self.wall.as_nanos().max(1) as f64;
        format!(
            "{:<34} path p50 {:>6.1} p99 {:>6.1} | hops p50 {:>5.1} + {:>5.1} + {:>5.1} (p99 {:>5.1} + {:>5.1} + {:>5.1}) µs | CPU a step: simulator {:>6.1} µs ({:.2} % of a core), supervisor {:>6.1} µs ({:.2} %)",
            self.name,
            q(&self.path, 0.5),
            q(&self.path, 0.99),
            q(&self.hop1, 0.5),
            q(&self.hop2, 0.5),
            q(&self.hop3, 0.5),
            q(&self.hop1, 0.99),
            q(&self.hop2, 0.99),
            q(&self.hop3, 0.99),
            self.cpu[0] as f64 / 1e3 / steps,
            share(self.cpu[0]),
            self.cpu[1] as f64 / 1e3 / steps,
            share(self.cpu[1]),
        )
    }
}

/// A variant of the real simulator and supervisor: their binaries and extra arguments.
struct Peers {
    name: String,
    simulator: PathBuf,
    supervisor: PathBuf,
    extra: Vec<String>,
}

/// The bare chain for `steps` steps: this process (core 0) -> b (the placement's middle
/// core) -> c (core 0) -> this process.
fn chain_path(steps: u64, period: Duration, placement: Placement, run: &mut PathRun) -> Result<()> {
    let prefix = unique_prefix("lat-chain").to_string();
    let domain = unique_domain();
    let cfg = IpcConfig::from_args(Some(&prefix), Some(&domain), period)?;
    let node = IpcNode::create(&cfg, "a")?;
    let output = BareOut::<STATE_BYTES>::new(&node, &prefix, "chain1")?;
    let input = BareIn::<VERDICT_BYTES>::new(&node, &prefix, "chain3")?;
    let relays = role_args(&prefix, &domain, steps + WARM_UP);
    let b = spawn_role("chain-b", placement.middle_core(), &relays)?;
    let c = spawn_role("chain-c", MEASURE_CORE, &relays)?;
    let pids = [b.pid().ok_or("no pid")?, c.pid().ok_or("no pid")?];
    std::thread::sleep(Duration::from_millis(300));
    let mut cpu_before = [None; 2];
    let mut measured_from = Instant::now();
    let t0 = Instant::now();
    for k in 0..steps + WARM_UP {
        if k == WARM_UP {
            cpu_before = pids.map(cpu_ns);
            measured_from = Instant::now();
        }
        let sent = Instant::now();
        let sent_ns = monotonic_ns()?;
        output.send(k, sent_ns)?;
        let end = sent + Duration::from_secs(5);
        let words = loop {
            if let Some(w) = input.wait_words(Duration::from_millis(100))? {
                if w[0] == k {
                    break w;
                }
            }
            if Instant::now() > end {
                return Err(format!("the bare chain lost step {k}").into());
            }
        };
        let held_ns = monotonic_ns()?;
        if k >= WARM_UP {
            record(&mut run.path, sent.elapsed().as_nanos() as u64);
            run.hops(sent_ns, words[2], words[3], held_ns);
        }
        let next = t0 + period * u32::try_from(k + 1).unwrap_or(u32::MAX);
        if let Some(left) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(left);
        }
    }
    run.wall += measured_from.elapsed();
    run.add_cpu(cpu_before, pids.map(cpu_ns));
    drop((b, c));
    Ok(())
}

/// The real simulator and supervisor of `peers` for `steps` steps, this process playing the
/// actuator proxy.
fn trio_path(
    steps: u64,
    period: Duration,
    placement: Placement,
    peers: &Peers,
    r: &mut Report,
    run: &mut PathRun,
) -> Result<()> {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("docking", &rig)?;
    let n = rig.actuator_count();
    let prefix = unique_prefix("lat-trio").to_string();
    let domain = unique_domain();
    let cfg = IpcConfig::from_args(Some(&prefix), Some(&domain), period)?;
    let common = TrioOptions {
        time_scale: DECISION_TIME_SCALE,
        ..TrioOptions::default()
    }
    .common_args(&prefix, &domain);
    let mut supervisor = ChildGuard::spawn(
        "supervisor",
        Command::new(&peers.supervisor)
            .args(&common)
            .args(&peers.extra),
    )?;
    let mut simulator = ChildGuard::spawn(
        "simulator",
        Command::new(&peers.simulator)
            .args(&common)
            .args(["--scenario", "docking"])
            .args(&peers.extra),
    )?;
    let mut rt = Vec::new();
    for (child, core) in [
        (&supervisor, MEASURE_CORE),
        (&simulator, placement.middle_core()),
    ] {
        let pid = child.pid().ok_or("child without a pid")? as i32;
        pin(pid, core);
        rt.push(match fifo(pid) {
            Ok(()) => format!("{} SCHED_FIFO 50", child.name()),
            Err(e) => format!("{} SCHED_FIFO refused ({e})", child.name()),
        });
    }
    let pids = [
        simulator.pid().ok_or("no pid")?,
        supervisor.pid().ok_or("no pid")?,
    ];
    if run.notes.is_empty() {
        r.say(format!(
            "  {}: {} (they do not mlockall){}",
            peers.name,
            rt.join(", "),
            if peers.extra.is_empty() {
                String::new()
            } else {
                format!(", both with {}", peers.extra.join(" "))
            }
        ));
    }
    let node = IpcNode::create(&cfg, "actuator_proxy")?;
    let mut states = node.publisher::<ActuatorState>()?;
    let verdicts = node.subscriber::<Verdict>()?;
    // The simulator's rates, for the hop-by-hop split: a subscriber without a listener
    // (the launcher's recorder has one, as the supervisor does).
    let rates = node
        .pubsub::<shared_types::JointRates>()?
        .subscriber_builder()
        .create()?;
    let mut control = node.publisher::<Control>()?;
    let waitset = node.waitset()?;
    let _guard = verdicts.attach_to(&waitset)?;
    // Both peers open their ports: wait until the supervisor answers.
    std::thread::sleep(Duration::from_secs(1));
    let mut lengths = vec![scenario.start_length_m; n];
    let mut executing = [0.0; shared_types::MAX_AXES];
    let mut cpu_before = [None; 2];
    let mut measured_from = Instant::now();
    let t0 = Instant::now();
    for k in 0..steps + WARM_UP {
        if k == WARM_UP {
            cpu_before = pids.map(cpu_ns);
            measured_from = Instant::now();
        }
        let sent_ns = monotonic_ns()?;
        let mut state = ActuatorState::new(k, sent_ns, n as u32);
        state.lengths_m[..n].copy_from_slice(&lengths);
        state.counters.steps = k + 1;
        state.counters.executed = k + 1;
        let sent = Instant::now();
        states.publish(&state)?;
        let mut got = None;
        while got.is_none() && sent.elapsed() < Duration::from_secs(2) {
            waitset.wait_and_process_once_with_timeout(
                |_| CallbackProgression::Stop,
                Duration::from_millis(100),
            )?;
            let _ = verdicts.take_events();
            while let Ok(Some(v)) = verdicts.receive() {
                if v.header.step == k + 1 {
                    got = Some(*v.payload());
                }
            }
        }
        let elapsed = sent.elapsed();
        let held_ns = monotonic_ns()?;
        let v = got.ok_or_else(|| format!("no verdict for step {}", k + 1))?;
        let mut planned_ns = None;
        while let Some(s) = rates.receive()? {
            if s.payload().header.step == k + 1 {
                planned_ns = Some(s.payload().header.stamp_ns);
            }
        }
        if k >= WARM_UP {
            record(&mut run.path, elapsed.as_nanos() as u64);
            if let Some(p) = planned_ns {
                run.hops(sent_ns, p, v.header.stamp_ns, held_ns);
            }
        }
        for (l, rate) in lengths.iter_mut().zip(&executing) {
            *l += rate * rig.control.period_s;
        }
        executing = [0.0; shared_types::MAX_AXES];
        if matches!(v.kind(), Ok(VerdictKind::Approved | VerdictKind::Scaled)) {
            executing[..n].copy_from_slice(&v.rates()[..n]);
        }
        let next = t0 + period * u32::try_from(k + 1).unwrap_or(u32::MAX);
        if let Some(left) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(left);
        }
    }
    run.wall += measured_from.elapsed();
    run.add_cpu(cpu_before, pids.map(cpu_ns));
    let _ = control.publish(&Control::new(
        steps,
        monotonic_ns()?,
        ControlCommand::Shutdown,
        std::process::id(),
    ));
    for child in [&mut simulator, &mut supervisor] {
        let _ = child.wait_timeout(Duration::from_secs(10));
        if let Some(line) = child
            .stderr()
            .lines()
            .find(|l| l.contains(" stopped") && l.contains("spin"))
        {
            let spin = line.split("spin=").nth(1).unwrap_or(line);
            let (spin, times) = spin.split_once(" step_times=").unwrap_or((spin, "?"));
            run.notes.push(format!(
                "{}: {}; step times {}",
                child.name(),
                spin.trim(),
                times.trim()
            ));
        }
    }
    Ok(())
}

fn decision(o: &Opts, r: &mut Report) -> Result<()> {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("docking", &rig)?;
    let n = rig.actuator_count();
    let period = Duration::from_secs_f64(rig.control.period_s / DECISION_TIME_SCALE);
    let steps = o.steps;

    // In-process compute over the same steps: the simulator's planning, the supervisor's
    // judging, on the states the run would produce.
    let mut core = SimulatorCore::new(&rig, &scenario);
    let mut sup = Supervisor::new(Limits::from_rig(&rig));
    let mut sim_h = histogram();
    let mut sup_h = histogram();
    let mut lengths = vec![scenario.start_length_m; n];
    let mut running: Option<Verdict> = None;
    for k in 0..steps + WARM_UP {
        let stamp = monotonic_ns()?;
        let mut state = ActuatorState::new(k, stamp, n as u32);
        state.lengths_m[..n].copy_from_slice(&lengths);
        // What the proxy reports it released for this step (the simulator predicts from it).
        if let Some(v) = &running {
            state.executed_rates_mps[..n].copy_from_slice(v.rates());
            state.executed_verdict = k.max(1);
        }
        let t = Instant::now();
        let rates = core
            .on_state(&state, stamp)?
            .ok_or("the simulator planned nothing for a new step")?;
        let sim_ns = t.elapsed().as_nanos() as u64;
        let t = Instant::now();
        sup.on_state(&state);
        let verdict = sup.on_command(&rates, stamp).verdict;
        if k >= WARM_UP {
            record(&mut sim_h, sim_ns);
            record(&mut sup_h, t.elapsed().as_nanos() as u64);
        }
        if let Some(v) = &running {
            for (l, rate) in lengths.iter_mut().zip(v.rates()) {
                *l += rate * rig.control.period_s;
            }
        }
        running = verdict.or_else(|| {
            let mut v = Verdict::new(
                k + 1,
                stamp,
                n as u32,
                VerdictKind::Approved,
                Reasons::default(),
            );
            v.rates_mps[..n].copy_from_slice(rates.rates());
            Some(v)
        });
    }

    // The variants of the real peers, run in rounds (each round every variant once, in
    // turn) so that a change of the host's load hits them alike.
    let mut variants = Vec::new();
    if let Some(dir) = &o.baseline {
        variants.push(Peers {
            name: format!("baseline build ({})", dir.display()),
            simulator: dir.join("simulator"),
            supervisor: dir.join("supervisor"),
            extra: Vec::new(),
        });
    }
    variants.push(Peers {
        name: "this build".into(),
        simulator: binary("simulator"),
        supervisor: binary("supervisor"),
        extra: Vec::new(),
    });
    if o.spin_us > 0 {
        variants.push(Peers {
            name: format!("this build, --spin-us {}", o.spin_us),
            simulator: binary("simulator"),
            supervisor: binary("supervisor"),
            extra: vec!["--spin-us".into(), o.spin_us.to_string()],
        });
    }
    let rounds = o.rounds.max(1);
    let per_round = steps.div_ceil(rounds);
    let sim = Series::new(
        "simulator compute in process (SimulatorCore::on_state)",
        sim_h,
    );
    let supc = Series::new(
        "supervisor compute in process (on_state + on_command)",
        sup_h,
    );
    // Per placement: the bare chain, then each variant of the peers.
    let mut placed: Vec<(Placement, PathRun, Vec<PathRun>)> = o
        .placements
        .iter()
        .map(|&placement| {
            let runs = variants
                .iter()
                .map(|p| {
                    PathRun::new(&if p.extra.is_empty() && o.baseline.is_none() {
                        "decision path".to_string()
                    } else {
                        format!("decision path, {}", p.name)
                    })
                })
                .collect();
            (
                placement,
                PathRun::new("bare 3-process chain (floor)"),
                runs,
            )
        })
        .collect();
    for _ in 0..rounds {
        for (placement, chain, runs) in &mut placed {
            chain_path(per_round, period, *placement, chain)?;
            for (peers, run) in variants.iter().zip(runs.iter_mut()) {
                trio_path(per_round, period, *placement, peers, r, run)?;
            }
        }
    }
    let what = format!(
        "{steps} steps of the docking scenario ({rounds} rounds), period {:.0} ms",
        period.as_secs_f64() * 1e3
    );
    let mut medians = Vec::new();
    for (placement, chain, runs) in &placed {
        let median = report_placement(r, &what, *placement, chain, runs, &variants, [&sim, &supc]);
        medians.push((*placement, median));
    }
    if let [(a, ma), (b, mb)] = medians[..] {
        r.say(format!(
            "\n  decision path median, {} / {}: {:.2} ({:.1} / {:.1} µs, measured in the same rounds)",
            b.describe(),
            a.describe(),
            mb / ma,
            mb / 1e3,
            ma / 1e3
        ));
    }
    Ok(())
}

/// The decision path's figures in one placement beside its floor: the group and its plot,
/// the hops, the goals. Returns the first variant's median, ns.
fn report_placement(
    r: &mut Report,
    what: &str,
    placement: Placement,
    chain: &PathRun,
    runs: &[PathRun],
    variants: &[Peers],
    [sim, supc]: [&Series; 2],
) -> f64 {
    let chain_s = Series::new(
        "bare 3-process iceoryx2 chain, same pinning (floor)",
        chain.path.clone(),
    );
    let paths: Vec<Series> = runs
        .iter()
        .map(|p| {
            Series::new(
                format!("{}: state -> simulator -> supervisor -> verdict", p.name),
                p.path.clone(),
            )
        })
        .collect();
    let mut all: Vec<&Series> = paths.iter().collect();
    all.extend([&chain_s, sim, supc]);
    r.group(
        &format!("decision path, {what}, {}", placement.describe()),
        match placement {
            Placement::Split => "decision_path",
            Placement::Together => "decision_path_together",
        },
        &all,
    );
    r.say("  hop by hop (1: state published -> taken by the simulator or b; 2: -> taken by the supervisor or c, the simulator's compute included; 3: -> the verdict held, the supervisor's judging included), and the CPU of the middle two while measured:");
    for run in std::iter::once(chain).chain(runs) {
        r.say(format!("  {}", run.line()));
        for note in &run.notes {
            r.say(format!("      {note}"));
        }
    }
    let floor_median = (chain_s.q(0.5) + sim.q(0.5) + supc.q(0.5)) as f64;
    r.say(format!(
        "  floor median = chain {:.1} + simulator {:.1} + supervisor {:.1} = {:.1} µs",
        us(chain_s.q(0.5)),
        us(sim.q(0.5)),
        us(supc.q(0.5)),
        floor_median / 1e3
    ));
    for (peers, path) in variants.iter().zip(&paths) {
        if !peers.extra.is_empty() {
            let median = us(path.q(0.5));
            let verdict = if median < 40.0 { "met" } else { "NOT met" };
            r.say(format!(
                "  goal decision median with {}: {median:.1} µs (goal < 40 µs): {verdict}",
                peers.extra.join(" ")
            ));
            continue;
        }
        r.say(format!("  {}:", peers.name));
        r.ratio(
            "decision median / (chain + compute) median",
            path.q(0.5) as f64 / floor_median,
            1.2,
        );
        r.ratio(
            "decision p99 / chain p99",
            path.q(0.99) as f64 / chain_s.q(0.99) as f64,
            1.5,
        );
    }
    paths.first().map_or(f64::NAN, |p| p.q(0.5) as f64)
}

// ---------------------------------------------------------------------------------------
// 3. Wake-up jitter

/// The proxy's wake-up: a fixed grid (`Schedule`), a WaitSet with an attached (silent)
/// listener waited on as the proxy does (`Schedule::wait_plan`: whole milliseconds on the
/// WaitSet, the last one slept). Writes `value_ns count` lines of the
/// lateness histogram to `--file` and `MISSED n` (woke after the next boundary) to stdout.
fn wakeup(o: &Opts) -> Result<()> {
    role_setup(o);
    let period = Duration::from_nanos(o.period_ns);
    let node = IpcNode::create(&config(o, period)?, "wakeup")?;
    let silent = node.listener(shared_types::ServiceId::EmergencyStop)?;
    let waitset = node.waitset()?;
    let _guard = silent.attach_to(&waitset)?;
    let mut h = histogram();
    let mut missed = 0u64;
    println!("READY");
    let mut schedule = Schedule::new(Instant::now() + period, period);
    let mut cycles = 0;
    while cycles < o.count {
        if let Some(due) = schedule.take(Instant::now()) {
            // Late for the first boundary it missed, when it missed some.
            let late = due.late + period * u32::try_from(due.skipped).unwrap_or(u32::MAX);
            record(&mut h, late.as_nanos() as u64);
            // A boundary passed without a wake-up (the next one came first) is missed.
            missed += due.skipped;
            cycles += 1 + due.skipped;
            continue;
        }
        let timeout = schedule.waitset_timeout(Instant::now());
        waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)?;
    }
    let mut text = String::new();
    for v in h.iter_recorded() {
        writeln!(text, "{} {}", v.value_iterated_to(), v.count_at_value())?;
    }
    std::fs::write(o.file.as_ref().ok_or("--file is needed")?, text)?;
    println!("MISSED {missed}");
    Ok(())
}

fn read_histogram(path: &Path) -> Result<Histogram<u64>> {
    let mut h = histogram();
    for line in std::fs::read_to_string(path)?.lines() {
        let mut it = line.split_whitespace();
        if let (Some(v), Some(c)) = (it.next(), it.next()) {
            h.record_n(v.parse()?, c.parse()?)?;
        }
    }
    Ok(h)
}

/// cyclictest on `MEASURE_CORE` at SCHED_FIFO 50, mlockall, the same period and count;
/// its µs histogram as ns. `None` (with why) when it cannot run.
fn cyclictest(period: Duration, cycles: u64) -> std::result::Result<(Histogram<u64>, u64), String> {
    let bins = 100_000u64;
    let out = Command::new("cyclictest")
        .args([
            "-m",
            "-p",
            "50",
            "-t",
            "1",
            "-a",
            &MEASURE_CORE.to_string(),
            "-i",
            &period.as_micros().to_string(),
            "-l",
            &cycles.to_string(),
            "-h",
            &bins.to_string(),
            "-q",
        ])
        .output()
        .map_err(|e| format!("cannot run cyclictest ({e}): apt-get install rt-tests"))?;
    if !out.status.success() {
        return Err(format!(
            "cyclictest failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let mut h = histogram();
    let mut max_us = 0u64;
    let mut overflows = 0u64;
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        if let Some(rest) = line.strip_prefix("# Max Latencies:") {
            max_us = rest.trim().parse().unwrap_or(0);
        } else if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            overflows = rest.trim().parse().unwrap_or(0);
        } else if !line.starts_with('#') {
            let mut it = line.split_whitespace();
            if let (Some(v), Some(c)) = (it.next(), it.next()) {
                if let (Ok(v), Ok(c)) = (v.parse::<u64>(), c.parse::<u64>()) {
                    if c > 0 {
                        h.record_n((v * 1000).max(1), c)
                            .map_err(|e| e.to_string())?;
                    }
                }
            }
        }
    }
    if overflows > 0 {
        h.record_n(max_us * 1000, overflows)
            .map_err(|e| e.to_string())?;
    }
    let missed = h.count_between(period.as_nanos() as u64 + 1, u64::MAX);
    Ok((h, missed))
}

fn jitter(r: &mut Report, period: Duration, cycles: u64, file: &str) -> Result<()> {
    let prefix = unique_prefix("lat-wake").to_string();
    let domain = unique_domain();
    let hist_file = r.dir.join(format!("{file}_loop.hist"));
    let mut args = role_args(&prefix, &domain, cycles);
    args.extend([
        "--period-ns".into(),
        period.as_nanos().to_string(),
        "--file".into(),
        hist_file.display().to_string(),
    ]);
    let mut child = spawn_role("wakeup", MEASURE_CORE, &args)?;
    let timeout = period * u32::try_from(cycles).unwrap_or(u32::MAX) * 2 + Duration::from_secs(60);
    let missed_line = child
        .expect_line(timeout, |l| l.starts_with("MISSED"))
        .map_err(|e| format!("the wake-up loop did not finish: {e}"))?;
    let _ = child.wait_timeout(Duration::from_secs(10));
    let ours_missed: u64 = missed_line
        .trim_start_matches("MISSED")
        .trim()
        .parse()
        .unwrap_or(u64::MAX);
    let ours = Series::new(
        "proxy's loop (Schedule::wait_plan), wake-up lateness",
        read_histogram(&hist_file)?,
    );
    let title = format!(
        "loop wake-up jitter, period {:.3} ms, {cycles} cycles, core {MEASURE_CORE}",
        period.as_secs_f64() * 1e3
    );
    match cyclictest(period, cycles) {
        Ok((h, ct_missed)) => {
            let ct = Series::new("cyclictest (clock_nanosleep), same core/priority/period", h);
            r.group(&title, file, &[&ours, &ct]);
            r.say(format!(
                "  missed deadlines (woke after the next boundary): proxy's loop {ours_missed}, cyclictest {ct_missed}"
            ));
            r.ratio(
                "jitter p99.99 / cyclictest p99.99",
                ours.q(0.9999) as f64 / ct.q(0.9999).max(1) as f64,
                1.5,
            );
        }
        Err(e) => {
            r.group(&title, file, &[&ours]);
            r.say(format!(
                "  missed deadlines: proxy's loop {ours_missed}; no cyclictest: {e}"
            ));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// 4. Compute inside the running processes

fn launched(r: &mut Report) -> Result<()> {
    let rig = Rig::paper_default();
    let period = startup_period(&rig)?;
    let prefix = unique_prefix("lat-launch").to_string();
    let domain = unique_domain();
    let cfg = IpcConfig::from_args(Some(&prefix), Some(&domain), period)?;
    let node = IpcNode::create(&cfg, "latency_suite")?;
    let states = node.subscriber::<ActuatorState>()?;
    let waitset = node.waitset()?;
    let _guard = states.attach_to(&waitset)?;
    let mut launch = ChildGuard::spawn(
        "vgt launch",
        Command::new(binary("vgt")).args(["launch", "--prefix", &prefix, "--domain", &domain]),
    )?;
    let mut cycle_h = histogram();
    let mut last: Option<ActuatorState> = None;
    let end = Instant::now() + Duration::from_secs(900);
    let status = loop {
        waitset.wait_and_process_once_with_timeout(
            |_| CallbackProgression::Stop,
            Duration::from_millis(200),
        )?;
        let _ = states.take_events();
        while let Ok(Some(s)) = states.receive() {
            record(&mut cycle_h, s.counters.bus_cycle_ns);
            last = Some(*s.payload());
        }
        if let Some(status) = launch.exited() {
            break Some(status);
        }
        if Instant::now() > end {
            break None;
        }
    };
    let cycles = Series::new(
        "actuator proxy bus cycle (its own counter, every step)",
        cycle_h,
    );
    r.group(
        "compute inside the running processes: vgt launch, docking, time scale 3.5, 1 Mbaud",
        "proxy_bus_cycle",
        &[&cycles],
    );
    let summary: Vec<String> = launch
        .stdout_lines()
        .into_iter()
        .filter(|l| l.contains("scenario") || l.contains("steps"))
        .collect();
    r.say(format!(
        "  vgt launch exit {:?}: {}",
        status.and_then(|s| s.code()),
        summary.join("; ").trim()
    ));
    if let Some(s) = last {
        r.say(format!(
            "  proxy counters: {}, of a {:.1} ms period",
            s.counters,
            period.as_secs_f64() * 1e3
        ));
    }
    // The simulator's and the supervisor's own step-time counters, from their stop lines
    // in the launcher's summary.
    for line in launch.stdout_lines() {
        if line.contains("stopped; step times") {
            r.say(format!("  {}", line.trim()));
        }
    }
    Ok(())
}

fn startup_period(rig: &Rig) -> Result<Duration> {
    Ok(Duration::from_secs_f64(
        rig.control.period_s / LAUNCH_TIME_SCALE,
    ))
}

// ---------------------------------------------------------------------------------------

fn suite(o: &Opts) -> Result<()> {
    let dir = o.out.join(&o.label);
    std::fs::create_dir_all(&dir)?;
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    pin_self(MEASURE_CORE);
    let rt = realtime();
    let mut r = Report {
        dir: dir.clone(),
        label: o.label.clone(),
        text: String::new(),
    };
    r.say(format!(
        "latency suite [{}]: {} cores; this process: {rt}; measuring processes pinned to core {MEASURE_CORE}, echoes and the simulator to core {ECHO_CORE} (and to core {MEASURE_CORE} in the decision path's second placement)",
        o.label, cores
    ));
    let started = Instant::now();
    let part = |name: &str| o.only.is_empty() || o.only.iter().any(|p| p == name);
    if part("hop") {
        hops(o, &mut r)?;
    }
    if part("decision") {
        decision(o, &mut r)?;
    }
    if part("jitter") {
        jitter(
            &mut r,
            Duration::from_millis(1),
            o.jitter_cycles,
            "jitter_1ms",
        )?;
        jitter(
            &mut r,
            startup_period(&Rig::paper_default())?,
            o.rig_cycles,
            "jitter_rig_period",
        )?;
    }
    if part("launch") && !o.skip_launch {
        launched(&mut r)?;
    }
    r.say(format!(
        "\nsuite [{}] took {:.0} s; figures in {}",
        o.label,
        started.elapsed().as_secs_f64(),
        dir.display()
    ));
    std::fs::write(dir.join("summary.txt"), &r.text)?;
    Ok(())
}
