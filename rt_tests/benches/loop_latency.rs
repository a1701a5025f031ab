//! Control-loop latency on two cores: the bench plays the actuator proxy (core 0), the real
//! `simulator` (core 1) and `supervisor` (core 0) run as processes on iceoryx2. For each step
//! it publishes ActuatorState(k) and times the arrival of Verdict(k+1): the whole decision
//! path of a control step across three processes. Side by side, the baseline: the same
//! steps planned in this process by the same `SimulatorCore`, without IPC.
//!
//! The round trip is timed in four blocks, alternately without and with `vgt monitor`
//! attached to the run (in a tmux pane, refreshing ten times a second): the monitor is a
//! reader only and must not slow the trio (issue 12), so the blocks with it are compared
//! with those without, in the same run.
//!
//! `cargo bench -p rt_tests --bench loop_latency` (build the workspace's binaries first; needs
//! tmux). Prints a histogram of each and the median ratios.

use controller::rig::Rig;
use controller::scenario::Scenario;
use rt_tests::ipc::{unique_domain, unique_prefix};
use rt_tests::process::ChildGuard;
use rt_tests::terminal::Tmux;
use rt_tests::trio::TrioOptions;
use rt_tests::workspace::binary;
use shared_types::transport::{monotonic_ns, IpcConfig, IpcNode};
use shared_types::{ActuatorState, Verdict, VerdictKind};
use simulator::SimulatorCore;
use std::process::Command;
use std::time::{Duration, Instant};

/// Steps of each block; four blocks are timed, two with the monitor.
const STEPS: u64 = 400;
const TIME_SCALE: f64 = 10.0;

/// The actuator state of step `k` as the proxy publishes it: the lengths at its start and
/// the rates it released for it.
fn proxy_state(k: u64, stamp_ns: u64, lengths: &[f64], executing: &[f64; 48]) -> ActuatorState {
    let n = lengths.len();
    let mut state = ActuatorState::new(k, stamp_ns, n as u32);
    state.lengths_m[..n].copy_from_slice(lengths);
    if executing.iter().any(|r| *r != 0.0) {
        state.executed_verdict = k.max(1);
        state.executed_rates_mps = *executing;
    }
    state
}

fn pin_self(core: usize) {
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
    }
}

fn pin(pid: u32, core: usize) {
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        libc::sched_setaffinity(pid as i32, std::mem::size_of::<libc::cpu_set_t>(), &set);
    }
}

fn histogram(name: &str, mut us: Vec<f64>) -> f64 {
    us.sort_by(f64::total_cmp);
    let q = |p: f64| us[((us.len() - 1) as f64 * p).round() as usize];
    println!(
        "{name}: n {} median {:.1} µs  p90 {:.1}  p99 {:.1}  max {:.1}",
        us.len(),
        q(0.5),
        q(0.9),
        q(0.99),
        q(1.0)
    );
    let edges = [
        10.0,
        20.0,
        50.0,
        100.0,
        200.0,
        500.0,
        1000.0,
        2000.0,
        5000.0,
        f64::INFINITY,
    ];
    let mut lo = 0.0;
    for hi in edges {
        let count = us.iter().filter(|&&x| x >= lo && x < hi).count();
        if count > 0 {
            let bar = "#".repeat((60 * count).div_ceil(us.len()));
            println!("  {lo:>6.0}..{hi:<6.0} µs {count:>5} {bar}");
        }
        lo = hi;
    }
    q(0.5)
}

fn main() {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("docking", &rig).unwrap();
    let n = rig.actuator_count();
    let period = Duration::from_secs_f64(rig.control.period_s / TIME_SCALE);
    let prefix = unique_prefix("latency").to_string();
    let domain = unique_domain();
    let config = IpcConfig::from_args(Some(&prefix), Some(&domain), period).unwrap();
    pin_self(0);

    // Baseline: the same planning work in this process.
    let mut core = SimulatorCore::new(&rig, &scenario);
    let mut lengths = vec![scenario.start_length_m; n];
    let mut baseline = Vec::new();
    let mut running = [0.0; 48];
    for k in 0..STEPS {
        let state = proxy_state(k, 0, &lengths, &running);
        let start = Instant::now();
        let out = core.on_state(&state, 0).unwrap();
        baseline.push(start.elapsed().as_secs_f64() * 1e6);
        // Step k runs what was approved for it; the rates just planned run in step k+1.
        for (l, r) in lengths.iter_mut().zip(&running) {
            *l += r * rig.control.period_s;
        }
        if let Some(out) = out {
            running[..n].copy_from_slice(out.rates());
        }
    }

    let common = TrioOptions {
        time_scale: TIME_SCALE,
        ..TrioOptions::default()
    }
    .common_args(&prefix, &domain);
    let supervisor = ChildGuard::spawn(
        "supervisor",
        Command::new(binary("supervisor")).args(&common),
    )
    .unwrap();
    let simulator = ChildGuard::spawn(
        "simulator",
        Command::new(binary("simulator"))
            .args(&common)
            .args(["--scenario", "docking"]),
    )
    .unwrap();
    pin(supervisor.pid().unwrap(), 0);
    pin(simulator.pid().unwrap(), 1);
    let node = IpcNode::create(&config, "actuator_proxy").unwrap();
    let mut states = node.publisher::<ActuatorState>().unwrap();
    let verdicts = node.subscriber::<Verdict>().unwrap();
    let waitset = node.waitset().unwrap();
    let guard = verdicts.attach_to(&waitset).unwrap();
    std::thread::sleep(Duration::from_secs(1)); // let both processes open their ports

    let mut lengths = vec![scenario.start_length_m; n];
    let mut executing = [0.0; 48];
    let mut without = Vec::new();
    let mut with = Vec::new();
    let mut k = 0;
    for block in 0..4 {
        let monitor = (block % 2 == 1).then(|| attach_monitor(&prefix, &domain));
        let times = if monitor.is_some() {
            &mut with
        } else {
            &mut without
        };
        for _ in 0..STEPS {
            let state = proxy_state(k, monotonic_ns().unwrap(), &lengths, &executing);
            let sent = Instant::now();
            states.publish(&state).unwrap();
            let mut got = None;
            while got.is_none() && sent.elapsed() < Duration::from_secs(2) {
                let _ = waitset.wait_and_process_once_with_timeout(
                    |id| {
                        if id.has_event_from(&guard) {
                            let _ = verdicts.take_events();
                        }
                        shared_types::transport::iceoryx2::prelude::CallbackProgression::Stop
                    },
                    Duration::from_millis(100),
                );
                while let Ok(Some(v)) = verdicts.receive() {
                    if v.header.step == k + 1 {
                        got = Some(*v.payload());
                    }
                }
            }
            let v = got.unwrap_or_else(|| panic!("no verdict for step {}", k + 1));
            times.push(sent.elapsed().as_secs_f64() * 1e6);
            for (l, r) in lengths.iter_mut().zip(&executing) {
                *l += r * rig.control.period_s;
            }
            executing = [0.0; 48];
            if matches!(v.kind(), Ok(VerdictKind::Approved | VerdictKind::Scaled)) {
                executing[..n].copy_from_slice(&v.rates()[..n]);
            }
            k += 1;
            // Keep the period: the supervisor judges staleness against it.
            if let Some(left) = period.checked_sub(sent.elapsed()) {
                std::thread::sleep(left);
            }
        }
        if let Some(m) = monitor {
            // Still following the run at the block's end, or the block proves nothing.
            let shown = m
                .wait_for(Duration::from_secs(5), |s| {
                    s.contains("live:").then_some(())
                })
                .is_ok();
            assert!(shown, "the monitor lost the run:\n{:?}", m.screen());
            m.keys("q").unwrap();
        }
    }
    drop((simulator, supervisor));
    println!(
        "control-loop latency, {} steps of the docking scenario, 2 cores",
        4 * STEPS
    );
    let base = histogram("baseline: SimulatorCore::on_state in process", baseline);
    let trip = histogram(
        "state -> simulator -> supervisor -> verdict (3 processes), no monitor",
        without,
    );
    let watched = histogram(
        "the same with vgt monitor attached (refreshing every 100 ms)",
        with,
    );
    println!(
        "median ratio round trip / in-process planning: {:.2}",
        trip / base
    );
    println!(
        "median ratio with / without the monitor: {:.3}",
        watched / trip
    );
}

/// `vgt monitor` on the run in a tmux pane, once it shows the run live.
fn attach_monitor(prefix: &str, domain: &str) -> Tmux {
    let command = format!(
        "{} monitor --prefix {prefix} --domain {domain}; exec sleep 600",
        binary("vgt").display()
    );
    let tmux = Tmux::start("bench-monitor", &command, 150, 50).expect("tmux starts");
    tmux.wait_for(Duration::from_secs(30), |s| {
        s.contains("live:").then_some(())
    })
    .expect("the monitor attaches to the run");
    tmux
}
