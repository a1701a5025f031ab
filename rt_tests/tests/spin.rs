//! The spin option (`--spin-us`) of the real simulator and supervisor: with it on, this test
//! plays the actuator proxy (a state every period on a fixed grid) and both peers still
//! answer every step with an approved verdict for the next one, catch inputs while spinning,
//! keep the CPU each window spins inside its bound (a window is twice the option; a bug that
//! spun the whole period would burn ten times that, five times on a core shared with a
//! load), and stop cleanly. A missed deadline of either peer would make the supervisor
//! hold, which the approved count would show. A window too wide for the period is refused
//! before anything starts.

use controller::rig::Rig;
use controller::scenario::Scenario;
use rt_tests::ipc::{unique_domain, unique_prefix};
use rt_tests::process::ChildGuard;
use rt_tests::trio::TrioOptions;
use rt_tests::workspace::binary;
use shared_types::transport::iceoryx2::prelude::{CallbackProgression, PortFactory};
use shared_types::transport::{monotonic_ns, IpcConfig, IpcNode};
use shared_types::{ActuatorState, Control, ControlCommand, JointRates, Verdict, VerdictKind};
use std::process::Command;
use std::time::{Duration, Instant};

const TIME_SCALE: f64 = 10.0;
/// Wide enough that a loaded host's jitter of the inputs mostly stays inside the window.
const SPIN_US: u64 = 1000;
/// Enough steps that some input comes inside a window even on a host with no core to
/// spare (there, one window in twenty or so catches its input).
const STEPS: u64 = 150;

/// The numbers of a stop line's "spin ±N µs: W windows, C inputs caught spinning, M windows
/// missed, spun S ms" part.
fn spin_figures(stderr: &str) -> Option<(u64, u64, f64)> {
    let line = stderr.lines().find(|l| l.contains("spin ±"))?;
    let after = |word: &str| -> Option<f64> {
        let i = line.find(word)?;
        line[..i].split_whitespace().last()?.parse().ok()
    };
    let windows = after(" windows,")? as u64;
    let caught = after(" inputs caught")? as u64;
    let spun_ms: f64 = line
        .split("spun ")
        .nth(1)?
        .split_whitespace()
        .next()?
        .parse()
        .ok()?;
    Some((windows, caught, spun_ms))
}

#[test]
fn with_the_spin_option_both_peers_answer_every_step_within_the_bound() {
    let rig = Rig::paper_default();
    let scenario = Scenario::load("docking", &rig).unwrap();
    let n = rig.actuator_count();
    let period = Duration::from_secs_f64(rig.control.period_s / TIME_SCALE);
    let prefix = unique_prefix("spin").to_string();
    let domain = unique_domain();
    let mut args = TrioOptions {
        time_scale: TIME_SCALE,
        ..TrioOptions::default()
    }
    .common_args(&prefix, &domain);
    args.extend(["--spin-us".to_string(), SPIN_US.to_string()]);
    let mut supervisor =
        ChildGuard::spawn("supervisor", Command::new(binary("supervisor")).args(&args)).unwrap();
    let mut simulator = ChildGuard::spawn(
        "simulator",
        Command::new(binary("simulator"))
            .args(&args)
            .args(["--scenario", "docking"]),
    )
    .unwrap();

    let cfg = IpcConfig::from_args(Some(&prefix), Some(&domain), period).unwrap();
    let node = IpcNode::create(&cfg, "actuator_proxy").unwrap();
    let mut states = node.publisher::<ActuatorState>().unwrap();
    let verdicts = node.subscriber::<Verdict>().unwrap();
    let mut control = node.publisher::<Control>().unwrap();
    let waitset = node.waitset().unwrap();
    let _guard = verdicts.attach_to(&waitset).unwrap();
    // Every port the first step crosses exists before its state goes out: both peers listen
    // to the states, the simulator publishes commands, and the supervisor takes them and
    // publishes verdicts. Each peer opens its publishers after its subscribers, so counting
    // subscribers alone races a peer preempted between the two (the simulator's first
    // command then reaches no supervisor, and this lock-step test waits for a verdict that
    // never comes).
    let until = Instant::now() + Duration::from_secs(60);
    let listening = || {
        let at_least = |n: Option<usize>, min: usize| n.is_some_and(|n| n >= min);
        at_least(
            node.pubsub::<ActuatorState>()
                .ok()
                .map(|f| f.dynamic_config().number_of_subscribers()),
            2,
        ) && at_least(
            node.pubsub::<JointRates>().ok().map(|f| {
                let c = f.dynamic_config();
                c.number_of_subscribers().min(c.number_of_publishers())
            }),
            1,
        ) && at_least(
            node.pubsub::<Verdict>()
                .ok()
                .map(|f| f.dynamic_config().number_of_publishers()),
            1,
        )
    };
    while !listening() {
        assert!(
            Instant::now() < until,
            "the peers did not subscribe; stderr:\n{}\n{}",
            simulator.stderr(),
            supervisor.stderr()
        );
        std::thread::sleep(Duration::from_millis(20));
    }

    let mut lengths = vec![scenario.start_length_m; n];
    let mut executing = vec![0.0; n];
    let mut approved = 0;
    let t0 = Instant::now();
    for k in 0..STEPS {
        let mut state = ActuatorState::new(k, monotonic_ns().unwrap(), n as u32);
        state.lengths_m[..n].copy_from_slice(&lengths);
        states.publish(&state).unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        let verdict = loop {
            let mut got = None;
            while let Some(v) = verdicts.receive().unwrap() {
                if v.header.step == k + 1 {
                    got = Some(*v.payload());
                }
            }
            if let Some(v) = got {
                break v;
            }
            assert!(
                Instant::now() < deadline,
                "no verdict for step {} within 10 s; stderr:\n{}\n{}",
                k + 1,
                simulator.stderr(),
                supervisor.stderr()
            );
            waitset
                .wait_and_process_once_with_timeout(
                    |_| CallbackProgression::Stop,
                    Duration::from_millis(100),
                )
                .unwrap();
            let _ = verdicts.take_events();
        };
        // The first verdicts may hold (the plan of step 1 comes after its boundary).
        if matches!(
            verdict.kind(),
            Ok(VerdictKind::Approved | VerdictKind::Scaled)
        ) {
            approved += 1;
        }
        for (l, r) in lengths.iter_mut().zip(&executing) {
            *l += r * rig.control.period_s;
        }
        executing.fill(0.0);
        if matches!(
            verdict.kind(),
            Ok(VerdictKind::Approved | VerdictKind::Scaled)
        ) {
            executing.copy_from_slice(&verdict.rates()[..n]);
        }
        // A fixed grid, as the proxy keeps (a late step does not shift the next ones).
        let next = t0 + period * u32::try_from(k + 1).unwrap();
        if let Some(left) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(left);
        }
    }
    control
        .publish(&Control::new(
            STEPS,
            monotonic_ns().unwrap(),
            ControlCommand::Shutdown,
            std::process::id(),
        ))
        .unwrap();
    for child in [&mut simulator, &mut supervisor] {
        child
            .expect_success(Duration::from_secs(30))
            .unwrap_or_else(|e| panic!("{e}"));
    }
    assert!(
        approved >= STEPS - 3,
        "only {approved} of {STEPS} verdicts approved"
    );
    for child in [&simulator, &supervisor] {
        let err = child.stderr();
        let (windows, caught, spun_ms) = spin_figures(&err)
            .unwrap_or_else(|| panic!("{} printed no spin figures:\n{err}", child.name()));
        assert!(
            (1..=STEPS + 1).contains(&windows),
            "{windows} windows:\n{err}"
        );
        assert!(
            caught >= 1,
            "{} caught no input spinning:\n{err}",
            child.name()
        );
        // Twice the option a window of CPU, and room for the spin's system calls.
        let bound_ms = windows as f64 * (2.0 * SPIN_US as f64 / 1e3 + 2.0);
        assert!(
            spun_ms <= bound_ms,
            "{} spun {spun_ms} ms in {windows} windows (bound {bound_ms} ms):\n{err}",
            child.name()
        );
    }
}

#[test]
fn a_spin_window_too_wide_for_the_period_is_refused() {
    for bin in ["simulator", "supervisor"] {
        // At time scale 10 the wall period is 25 ms: a quarter is 6250 µs, the cap 5000.
        for bad in ["5001", "-3", "lots"] {
            let out = Command::new(binary(bin))
                .args(["--time-scale", "10", &format!("--spin-us={bad}")])
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{bin} --spin-us {bad}: {err}");
            assert!(err.contains("--spin-us"), "{bin} --spin-us {bad}: {err}");
        }
        let out = Command::new(binary(bin))
            .args(["--time-scale", "100", "--spin-us", "1000"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bin}: {err}");
        assert!(err.contains("quarter of the wall period"), "{bin}: {err}");
    }
}

#[test]
fn vgt_launch_passes_the_spin_option_on_and_refuses_a_bad_one_before_anything_starts() {
    let prefix = unique_prefix("spin-launch").to_string();
    let domain = unique_domain();
    let launch = |extra: &[&str]| {
        let mut cmd = Command::new(binary("vgt"));
        cmd.args(["launch", "--prefix", &prefix, "--domain", &domain])
            .args(extra)
            .env("RUST_LOG", "info");
        cmd
    };
    let out = launch(&["--spin-us", "99999"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--spin-us 99999"), "{err}");
    assert!(
        !String::from_utf8_lossy(&out.stdout).contains("launched"),
        "nothing starts on a bad window"
    );

    // A short run (its time limit ends it): both peers spin and say so when they stop.
    // Long enough for a few hundred windows: see STEPS.
    let mut run = ChildGuard::spawn(
        "vgt launch",
        &mut launch(&["--spin-us", &SPIN_US.to_string(), "--timeout-s", "20"]),
    )
    .unwrap();
    let status = run
        .wait_timeout(Duration::from_secs(180))
        .expect("the launcher stops at its time limit");
    let err = run.stderr();
    assert_eq!(status.code(), Some(1), "{err}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.contains(&format!("spin ±{SPIN_US} µs")))
        .collect();
    assert_eq!(
        lines.len(),
        2,
        "one stop line each, simulator and supervisor:\n{err}"
    );
    for l in &lines {
        let (windows, caught, _) = spin_figures(l).unwrap_or_else(|| panic!("{l}"));
        assert!(windows > 0 && caught > 0, "{l}");
    }
}
