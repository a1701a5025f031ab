//! The actuator proxy and the rig emulator in the process trio: the real binaries over a
//! real pseudo-terminal and real iceoryx2 shared memory. This test process plays the
//! supervisor (it answers each actuator state k with a verdict for step k + 1, as the
//! simulator and the supervisor do together) and the operator (Control requests, the
//! estop event). Every test has its own run prefix and iceoryx2 domain; its processes are
//! killed when it ends, pass or fail.

use rt_tests::watch::batten_length;
use shared_types::transport::iceoryx2::prelude::{set_log_level, CallbackProgression, LogLevel};
use shared_types::transport::{
    monotonic_ns, ContractPublisher, ContractSubscriber, EmergencyStopNotifier, IpcNode,
};
use shared_types::{
    ActuatorState, AxisStatus, Control, ControlCommand, GroundTruth, Reasons, Verdict, VerdictKind,
};
use std::process::Command;
use std::time::{Duration, Instant};
use test_support::ipc::IsolatedDomain;
use test_support::trio::{shipped_rig_period_s, TrioOptions};
use test_support::{binary, ChildGuard};

const BAUD: &str = "1000000";
const AXES: usize = 12;
/// One encoder pulse.
const PULSE_M: f64 = 1.2e-5;

/// An emulator and a proxy in a run of their own, and this process's ports in it.
/// Fields drop in order: the proxy and the emulator are killed first, the domain's files
/// removed last.
struct Run {
    proxy: ChildGuard,
    emulator: ChildGuard,
    states: ContractSubscriber<ActuatorState>,
    truth: ContractSubscriber<GroundTruth>,
    /// The verdict publisher (the service admits one: see [`Run::verdicts_from`]).
    verdicts: Option<ContractPublisher<Verdict>>,
    /// The node of a publisher other than the test's own "supervisor" node.
    other: Option<IpcNode>,
    control: ContractPublisher<Control>,
    estop: EmergencyStopNotifier,
    node: IpcNode,
    time_scale: f64,
    _domain: IsolatedDomain,
}

impl Run {
    fn start(test: &str, time_scale: f64) -> Run {
        // iceoryx2 warns when a notifier is dropped late (harmless, docs/ipc.md).
        set_log_level(LogLevel::Error);
        let domain = IsolatedDomain::new(&format!("ap-{test}"), period(time_scale));
        let config = domain.config().clone();
        let prefix = config.prefix().to_string();
        let domain_name = config.domain().unwrap_or_default().to_string();
        // This process's ports first: the first actuator state is not missed.
        // The proxy executes only verdicts from the supervisor's node: this test plays it.
        let node = IpcNode::create(&config, "supervisor").unwrap();
        let states = node.subscriber::<ActuatorState>().unwrap();
        let truth = node.subscriber::<GroundTruth>().unwrap();
        let verdicts = node.publisher::<Verdict>().unwrap();
        let control = node.publisher::<Control>().unwrap();
        let estop = node.estop_notifier().unwrap();

        let mut common = TrioOptions {
            time_scale,
            ..TrioOptions::default()
        }
        .common_args(&prefix, &domain_name);
        common.extend(["--baud".to_string(), BAUD.to_string()]);
        let quiet = |cmd: &mut Command| {
            cmd.env("RUST_LOG", "info").env("NO_COLOR", "1");
        };
        let mut cmd = Command::new(binary("rig_emulator"));
        cmd.args(&common).arg("--print-path");
        quiet(&mut cmd);
        let emulator = ChildGuard::spawn_interactive("rig_emulator", &mut cmd).unwrap();
        // As the launcher does: the first line starting with /dev/ is the device.
        let path = emulator
            .expect_line(Duration::from_secs(20), |l| l.starts_with("/dev/"))
            .unwrap_or_else(|e| panic!("no device from the emulator: {e}"));
        let mut cmd = Command::new(binary("actuator_proxy"));
        cmd.args(&common).args(["--bus", path.trim()]);
        quiet(&mut cmd);
        let proxy = ChildGuard::spawn("actuator_proxy", &mut cmd).unwrap();
        Run {
            proxy,
            emulator,
            states,
            truth,
            verdicts: Some(verdicts),
            other: None,
            control,
            estop,
            node,
            time_scale,
            _domain: domain,
        }
    }

    fn wall_period(&self) -> Duration {
        period(self.time_scale)
    }

    /// Waits for the next `count` actuator states; `answer` is called with each at once
    /// and may return a verdict to publish. Truth samples are collected on the way.
    fn states(
        &mut self,
        count: usize,
        truths: &mut Vec<GroundTruth>,
        mut answer: impl FnMut(&ActuatorState) -> Option<Verdict>,
    ) -> Vec<ActuatorState> {
        let waitset = self.node.waitset().unwrap();
        let guard = self.states.attach_to(&waitset).unwrap();
        let mut out = Vec::new();
        let give_up = Instant::now() + Duration::from_secs(20) + self.wall_period() * count as u32;
        while out.len() < count {
            assert!(
                Instant::now() < give_up,
                "only {} of {count} actuator states\nproxy:\n{}\nemulator:\n{}",
                out.len(),
                self.proxy.stderr(),
                self.emulator.stderr()
            );
            if let Some(s) = self.proxy.exited() {
                panic!("the proxy exited ({s}):\n{}", self.proxy.stderr());
            }
            let mut got = Vec::new();
            waitset
                .wait_and_process_once_with_timeout(
                    |id| {
                        if id.has_event_from(&guard) {
                            let _ = self.states.take_events();
                            while let Some(s) = self.states.receive().unwrap() {
                                got.push(*s.payload());
                            }
                        }
                        CallbackProgression::Continue
                    },
                    Duration::from_millis(200),
                )
                .unwrap();
            for s in got {
                if let Some(v) = answer(&s) {
                    self.verdicts
                        .as_mut()
                        .expect("a publisher")
                        .publish(&v)
                        .unwrap();
                }
                out.push(s);
            }
            while let Some(t) = self.truth.receive().unwrap() {
                truths.push(*t.payload());
            }
        }
        out
    }

    /// Verdicts from now on come from a new publisher of a node named `name` (the test's own
    /// "supervisor" node for that name): the old publisher goes first.
    fn verdicts_from(&mut self, name: &str) {
        self.verdicts = None;
        self.other = None;
        self.verdicts = Some(if name == "supervisor" {
            self.node.publisher().unwrap()
        } else {
            let node = IpcNode::create(&self.node.config().clone(), name).unwrap();
            let p = node.publisher().unwrap();
            self.other = Some(node);
            p
        });
    }

    fn request(&mut self, command: ControlCommand) {
        let c = Control::new(0, monotonic_ns().unwrap(), command, std::process::id());
        self.control.publish(&c).unwrap();
    }

    /// The emulator's own view (`status` on its standard input).
    fn emulator_status(&mut self) -> String {
        self.emulator.send_line("status").unwrap();
        self.emulator
            .expect_line(Duration::from_secs(5), |l| l.starts_with("truth"))
            .expect("the emulator answers status")
    }

    fn signal(&self, child: &ChildGuard, sig: i32) {
        child.signal(sig).unwrap();
    }
}

/// The wall period at `time_scale`.
fn period(time_scale: f64) -> Duration {
    Duration::from_secs_f64(shipped_rig_period_s() / time_scale)
}

fn approved(step: u64, rates: &[f64; AXES]) -> Verdict {
    let mut v = Verdict::new(
        step,
        monotonic_ns().unwrap(),
        AXES as u32,
        VerdictKind::Approved,
        Reasons::EMPTY,
    );
    v.rates_mps[..AXES].copy_from_slice(rates);
    v
}

fn held(step: u64) -> Verdict {
    Verdict::new(
        step,
        monotonic_ns().unwrap(),
        AXES as u32,
        VerdictKind::Held,
        Reasons::NO_COMMAND,
    )
}

/// Rates well inside the rated 1.1 mm/s, of both signs.
fn test_rates() -> [f64; AXES] {
    let mut r = [0.0; AXES];
    for (i, x) in r.iter_mut().enumerate() {
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        *x = sign * (0.0003 + 0.0001 * (i % 3) as f64);
    }
    r
}

fn bits(s: &ActuatorState, i: usize) -> AxisStatus {
    s.status(i).unwrap()
}

fn holding(s: &ActuatorState) -> bool {
    (0..AXES).all(|i| bits(s, i).contains(AxisStatus::HOLDING))
}

fn executed(s: &ActuatorState) -> bool {
    (0..AXES).all(|i| !bits(s, i).contains(AxisStatus::HOLDING))
}

/// Largest length change of any axis between two states, in pulses.
fn largest_change_pulses(a: &ActuatorState, b: &ActuatorState) -> f64 {
    (0..AXES)
        .map(|i| ((b.lengths_m[i] - a.lengths_m[i]) / PULSE_M).abs())
        .fold(0.0, f64::max)
}

/// Steps are consecutive and numbered from where the run is.
fn assert_consecutive(states: &[ActuatorState]) {
    for w in states.windows(2) {
        assert_eq!(
            w[1].header.step,
            w[0].header.step + 1,
            "steps not consecutive"
        );
    }
}

/// In steady motion (from the fourth executed step after a start from rest on: the drives
/// ramp up, then catch up), each axis moves at its commanded rate from one state to the
/// next: by rate x period, within 2 pulses.
fn assert_moved_as_commanded(states: &[ActuatorState], rates: &[f64; AXES], what: &str) {
    let mut run = 0;
    let mut checked = 0;
    let mut moved_total = [0.0f64; AXES];
    let mut time_total = 0.0;
    for w in states.windows(2) {
        run = if executed(&w[1]) { run + 1 } else { 0 };
        if run < 4 {
            continue;
        }
        // A state is the axes at its step's start (the proxy refers each read-back there
        // along the executing command), so consecutive states are one period apart in the
        // drives' time, however the read-back's own timing jitters.
        let dt = (w[1].header.step - w[0].header.step) as f64 * shipped_rig_period_s();
        for (i, r) in rates.iter().enumerate() {
            let moved = w[1].lengths_m[i] - w[0].lengths_m[i];
            let want = r * dt;
            assert!(
                (moved - want).abs() <= 2.0 * PULSE_M,
                "{what}: step {} axis {i} moved {:.1} pulses in {dt:.3} s, commanded {:.1}",
                w[1].header.step,
                moved / PULSE_M,
                want / PULSE_M
            );
            moved_total[i] += moved;
        }
        time_total += dt;
        checked += 1;
    }
    assert!(
        checked >= 3,
        "{what}: only {checked} steps in steady motion"
    );
    // On average one rig period of motion per step.
    let per_step = time_total / checked as f64;
    assert!(
        (per_step / shipped_rig_period_s() - 1.0).abs() < 0.05,
        "{what}: {per_step:.3} s of motion per step"
    );
    for (i, r) in rates.iter().enumerate() {
        let want = r * shipped_rig_period_s() * checked as f64;
        assert!(
            (moved_total[i] - want).abs() <= 3.0 * PULSE_M,
            "{what}: axis {i} moved {:.1} pulses in {checked} steps, commanded {:.1}",
            moved_total[i] / PULSE_M,
            want / PULSE_M
        );
    }
}

/// From two states after the first held one on, nothing moves by more than a pulse per
/// step; every state of the episode says holding; the proxy logged the episode.
fn assert_holds(run: &Run, states: &[ActuatorState], what: &str) {
    let first = states
        .iter()
        .position(holding)
        .unwrap_or_else(|| panic!("{what}: the proxy never held"));
    assert!(
        first <= 1,
        "{what}: held only from the {first}th state of the episode"
    );
    assert!(
        states[first..].iter().all(holding),
        "{what}: not every state of the episode says holding"
    );
    for w in states[first + 2..].windows(2) {
        let d = largest_change_pulses(&w[0], &w[1]);
        assert!(
            d <= 1.0,
            "{what}: step {} still moved {d:.1} pulses",
            w[1].header.step
        );
    }
    let k = states[first].header.step;
    let line = format!("holding: no approval for step {k} ");
    let end = Instant::now() + Duration::from_secs(2);
    while !run.proxy.stderr().contains(&line) && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        run.proxy.stderr().contains(&line),
        "{what}: no \"{line}\" in the log:\n{}",
        run.proxy.stderr()
    );
}

#[test]
fn proxy_executes_only_approved_commands() {
    let mut run = Run::start("approved", 1.0);
    let rates = test_rates();
    let mut truths = Vec::new();
    // Until the first verdict: no approval, the proxy holds from step 0.
    let start = run.states(2, &mut truths, |_| None);
    assert_eq!(start[0].header.step, 0, "the first state is step 0");
    assert!(start.iter().all(holding));
    let l0 = start[1];

    // Approved verdicts for the right steps: the axes move as commanded.
    let a = run.states(10, &mut truths, |s| {
        Some(approved(s.header.step + 1, &rates))
    });
    assert_consecutive(&a);
    assert!(
        holding(&a[0]),
        "step {} ran without a verdict",
        a[0].header.step
    );
    assert!(a[1..].iter().all(executed), "an approved step was held");
    assert_moved_as_commanded(&a, &rates, "approved");
    for (i, r) in rates.iter().enumerate() {
        let moved = a[9].lengths_m[i] - l0.lengths_m[i];
        assert!(moved * r.signum() > 0.0, "axis {i} moved the wrong way");
    }
    assert_eq!(a[9].bus.crc_errors, 0);
    assert!(a[9].bus.frames_received > a[0].bus.frames_received);

    // Verdicts for the wrong step (approved, but two steps ahead): hold.
    let b = run.states(6, &mut truths, |s| {
        Some(approved(s.header.step + 2, &rates))
    });
    assert_holds(&run, &b, "wrong step");

    // Approved again: moves again.
    let c = run.states(8, &mut truths, |s| {
        Some(approved(s.header.step + 1, &rates))
    });
    assert!(c[1..].iter().all(executed), "an approved step was held");
    assert_moved_as_commanded(&c, &rates, "approved after a hold");

    // Held verdicts for the right steps: hold.
    let d = run.states(6, &mut truths, |s| Some(held(s.header.step + 1)));
    assert_holds(&run, &d, "held verdicts");

    // Approved, then no verdict at all: hold.
    let e = run.states(5, &mut truths, |s| {
        Some(approved(s.header.step + 1, &rates))
    });
    assert!(e[1..].iter().all(executed));
    let f = run.states(6, &mut truths, |_| None);
    assert_holds(&run, &f, "no verdict");
    // The published step counters say what the states showed: executed and held steps,
    // hold episodes; a missed deadline is a hold for want of a verdict for the step (wrong
    // step, none), not a held verdict.
    let missed = |s: &ActuatorState| s.counters.missed_deadlines;
    assert_eq!(
        missed(&d[5]),
        missed(&c[7]),
        "held verdicts are not missed deadlines"
    );
    assert_eq!(
        missed(&f[5]) - missed(&e[4]),
        5,
        "no verdict: missed deadlines"
    );
    assert!(
        missed(&b[5]) - missed(&a[9]) >= 4,
        "wrong step: missed deadlines"
    );
    let all: Vec<ActuatorState> = [start, a, b, c, d, e, f].concat();
    assert_consecutive(&all);
    let (mut executed_n, mut held_n, mut episodes) = (0, 0, 0);
    for (k, s) in all.iter().enumerate() {
        if executed(s) {
            executed_n += 1;
        } else {
            held_n += 1;
            episodes += u64::from(k == 0 || executed(&all[k - 1]));
        }
        let c = s.counters;
        assert_eq!(
            (c.steps + c.skipped, c.executed, c.held, c.hold_episodes),
            (s.header.step + 1, executed_n, held_n, episodes),
            "step {}",
            s.header.step
        );
        assert!(c.max_bus_cycle_ns > 0 && c.missed_deadlines <= c.held);
    }
    assert_eq!(run.states.stats().rejected, 0);
}

#[test]
fn emergency_stop_stops_the_axes_until_a_reset() {
    let mut run = Run::start("estop", 1.0);
    let rates = test_rates();
    let mut truths = Vec::new();
    let answer = |s: &ActuatorState| Some(approved(s.header.step + 1, &rates));
    let a = run.states(6, &mut truths, answer);
    assert!(a[1..].iter().all(executed));

    for (how, trigger) in [("control request", true), ("estop event", false)] {
        // Moving at full commanded speed, then the emergency stop between two boundaries.
        let moving = run.states(4, &mut truths, answer);
        assert!(
            largest_change_pulses(&moving[2], &moving[3]) >= 5.0,
            "{how}: not moving"
        );
        if trigger {
            run.request(ControlCommand::EmergencyStop);
        } else {
            assert!(run.estop.trigger().unwrap() >= 1, "nobody listens to estop");
        }
        // Approved verdicts keep coming: the latch holds anyway. Stopped at once: the first
        // state after the request is where the axes stay.
        let stopped = run.states(6, &mut truths, answer);
        for s in &stopped[1..] {
            assert!(holding(s), "{how}: step {} executed", s.header.step);
            assert!(
                (0..AXES).all(|i| bits(s, i).contains(AxisStatus::STOPPED_BY_ESTOP)),
                "{how}: step {} not stopped by the estop",
                s.header.step
            );
        }
        for w in stopped[1..].windows(2) {
            let d = largest_change_pulses(&w[0], &w[1]);
            assert!(d <= 1.0, "{how}: moved {d:.1} pulses after the stop");
        }
        // At once: no deceleration ramp (which would take 0.25 s and 2-3 pulses more).
        assert!(
            run.proxy
                .stderr()
                .contains(&format!("emergency stop ({how})")),
            "{how}:\n{}",
            run.proxy.stderr()
        );
        run.request(ControlCommand::Reset);
        let resumed = run.states(9, &mut truths, answer);
        let back = resumed
            .iter()
            .position(executed)
            .unwrap_or_else(|| panic!("{how}: never resumed after the reset"));
        assert!(back <= 2, "{how}: resumed only after {back} states");
        assert!(resumed[back..].iter().all(executed));
        assert!(!(0..AXES).any(|i| bits(&resumed[8], i).contains(AxisStatus::STOPPED_BY_ESTOP)));
        assert_moved_as_commanded(&resumed[back..], &rates, how);
    }
    assert!(run.proxy.stderr().contains("reset: latch cleared"));
}

#[test]
fn ground_truth_matches_the_measured_lengths_at_the_launchers_time_scale() {
    let scale = 3.5;
    let mut run = Run::start("truth", scale);
    let rates = test_rates();
    let mut truths = Vec::new();
    let wall0 = Instant::now();
    let idle = run.states(3, &mut truths, |_| None);
    let moving = run.states(24, &mut truths, |s| {
        Some(approved(s.header.step + 1, &rates))
    });
    let executed_steps = moving[1..].iter().filter(|s| executed(s)).count();
    let rest = run.states(6, &mut truths, |_| None);
    let wall = wall0.elapsed().as_secs_f64();
    assert_eq!(
        run.truth.stats().rejected,
        0,
        "invalid ground truth samples"
    );
    assert!(truths.len() >= 20, "{} truth samples", truths.len());
    // A sample at every release (a step's start) and, while none comes, one per control
    // period of emulated time, counted by header.step: never more than 1.5 periods apart
    // (plus the host's scheduling, 0.1 s emulated = 29 ms wall), and one period apart
    // while the steps run.
    let period = shipped_rig_period_s();
    let mut widest_gap_s = 0.0f64;
    for w in truths.windows(2) {
        assert_eq!(w[1].header.step, w[0].header.step + 1);
        assert_eq!(w[1].node_count, 27);
        let gap = w[1].time_s - w[0].time_s;
        assert!(
            gap > 0.0 && gap < 1.5 * period + 0.1,
            "samples {} and {} {gap} s apart",
            w[0].header.step,
            w[1].header.step
        );
        widest_gap_s = widest_gap_s.max(gap);
    }
    let mut running: Vec<f64> = truths
        .windows(2)
        .map(|w| w[1].time_s - w[0].time_s)
        .collect();
    running.sort_by(f64::total_cmp);
    let median = running[running.len() / 2];
    assert!(
        (median / period - 1.0).abs() < 0.1,
        "samples {median} s apart in the middle, the period is {period} s"
    );
    // Emulated time runs `scale` times faster than the wall clock.
    let (first, last) = (truths.first().unwrap(), truths.last().unwrap());
    let rate = (last.time_s - first.time_s)
        / ((last.header.stamp_ns - first.header.stamp_ns) as f64 * 1e-9);
    assert!(
        (rate / scale - 1.0).abs() < 0.05,
        "emulated time runs {rate:.2} x wall, not {scale}"
    );
    // At this time scale the motors move `scale` times faster per wall second, and the
    // proxy's steps stay one rig period of motion each.
    assert_moved_as_commanded(&moving, &rates, "time scale 3.5");
    assert_holds(&run, &rest, "time scale 3.5, no verdict");

    // Moving: each state against the truth sample nearest in time, allowing the motion in
    // between (plus 2 pulses). A state is stamped when its read-back ended, but it holds the
    // axes at its step's start (the read-back is referred back along the command), up to a
    // period earlier.
    let read_back_s = shipped_rig_period_s();
    let mut worst_moving = 0.0f64;
    for s in &moving {
        let t = truths
            .iter()
            .min_by_key(|t| t.header.stamp_ns.abs_diff(s.header.stamp_ns))
            .unwrap();
        let dt = t.header.stamp_ns.abs_diff(s.header.stamp_ns) as f64 * 1e-9 * scale;
        for (i, r) in rates.iter().enumerate() {
            let d = (batten_length(t, i) - s.lengths_m[i]).abs();
            let allowed = r.abs() * (dt + read_back_s) + 2.0 * PULSE_M;
            assert!(
                d <= allowed,
                "step {} axis {i}: truth {:.6} m, measured {:.6} m ({dt:.3} s apart)",
                s.header.step,
                batten_length(t, i),
                s.lengths_m[i]
            );
            worst_moving = worst_moving.max(d - r.abs() * dt);
        }
    }
    // At rest: the truth's battens are the encoders' lengths within 2 pulses.
    let s = rest.last().unwrap();
    let t = truths.last().unwrap();
    let mut worst_rest = 0.0f64;
    for i in 0..AXES {
        let d = (batten_length(t, i) - s.lengths_m[i]).abs();
        worst_rest = worst_rest.max(d);
        assert!(
            d <= 2.0 * PULSE_M,
            "axis {i} at rest: {:.2} pulses apart",
            d / PULSE_M
        );
    }
    // The structure moved: the free endplane rotated (momentum conservation) or at least
    // the nodes changed.
    let moved = first
        .nodes()
        .iter()
        .zip(last.nodes())
        .map(|(a, b)| (a[0] - b[0]).abs() + (a[1] - b[1]).abs() + (a[2] - b[2]).abs())
        .fold(0.0, f64::max);
    assert!(moved > 1e-4, "the truth's nodes did not move ({moved} m)");
    let _ = idle;
    // The truth conserves momentum (the independent audit of the node trajectories, as
    // the launcher runs it on the log), the stop at the end included.
    let rig = controller::rig::Rig::paper_default();
    let mut audit = controller::audit::Auditor::new(&rig.model().mass);
    for t in &truths {
        let nodes: Vec<nalgebra::Vector3<f64>> = t
            .nodes()
            .iter()
            .map(|p| nalgebra::Vector3::new(p[0], p[1], p[2]))
            .collect();
        audit.push(t.time_s, &nodes);
    }
    let audit = audit.result();
    let residual = audit.p_residual.max(audit.l_residual);
    assert!(
        audit.intervals >= 20 && residual < 1e-4,
        "momentum audit of the truth: {audit:?}"
    );

    run.signal(&run.proxy, libc::SIGTERM);
    let status = run.proxy.wait_timeout(Duration::from_secs(5));
    assert_eq!(status.and_then(|s| s.code()), Some(0));
    let summary = {
        let end = Instant::now() + Duration::from_secs(2);
        loop {
            if let Some(l) = run
                .proxy
                .stdout_lines()
                .into_iter()
                .find(|l| l.contains("stopped after"))
            {
                break l;
            }
            assert!(Instant::now() < end, "no summary line");
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    eprintln!(
        "time scale {scale}: {executed_steps} of {} approved steps executed; {} truth samples in {wall:.1} s wall; \
         worst truth-measured gap moving {:.2} pulses (beyond the motion between the stamps), at rest {:.2} pulses; \
         momentum audit residual {residual:.1e} over {} intervals; truth samples at most {:.1} ms (emulated) apart\n{summary}",
        moving.len() - 1,
        truths.len(),
        worst_moving / PULSE_M,
        worst_rest / PULSE_M,
        audit.intervals,
        widest_gap_s * 1e3
    );
    // The state is published ~64 ms into the 71 ms period: this process's verdict comes
    // in time unless the host stalls (a step that overruns holds the next one: at most two
    // such here, on a shared machine).
    assert!(
        executed_steps + 2 >= moving.len() - 1,
        "{executed_steps} of {} approved steps executed at time scale {scale}: {summary}",
        moving.len() - 1
    );
}

/// A run at time scale 1 whose axes move: six steps approved at the test rates, the last two
/// states a few pulses apart.
fn moving(test: &str) -> Run {
    let mut run = Run::start(test, 1.0);
    let rates = test_rates();
    let mut truths = Vec::new();
    let s = run.states(6, &mut truths, |s| {
        Some(approved(s.header.step + 1, &rates))
    });
    assert!(largest_change_pulses(&s[4], &s[5]) >= 5.0, "not moving");
    run
}

#[test]
fn sigterm_exits_cleanly_with_the_axes_commanded_to_stop() {
    let mut run = moving("sigterm");
    run.signal(&run.proxy, libc::SIGTERM);
    let status = run.proxy.wait_timeout(Duration::from_secs(5));
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(0),
        "{}",
        run.proxy.stderr()
    );
    assert!(run.proxy.stderr().contains("termination signal"));
    // Decelerated by the proxy's command (stop cause 2), not by the drives' watchdog (6),
    // and standing still.
    std::thread::sleep(Duration::from_millis(1000));
    let a = run.emulator_status();
    std::thread::sleep(Duration::from_millis(500));
    let b = run.emulator_status();
    let field = |l: &str, key: &str| -> Vec<u16> {
        let v = l
            .split_whitespace()
            .find_map(|w| w.strip_prefix(key))
            .unwrap_or_else(|| panic!("no {key} in {l}"));
        v.split(',').map(|x| x.parse().unwrap()).collect()
    };
    assert_eq!(field(&b, "stop_causes="), vec![2; AXES], "{b}");
    assert_eq!(field(&b, "motion_states="), vec![0; AXES], "{b}");
    let encoders = |l: &str| -> Vec<String> {
        l.split("(enc ")
            .skip(1)
            .map(|x| x.split(')').next().unwrap().to_string())
            .collect()
    };
    assert_eq!(encoders(&a), encoders(&b), "still moving:\n{a}\n{b}");
    assert!(
        !run.emulator.stderr().contains("watchdog"),
        "{}",
        run.emulator.stderr()
    );
    // The emulator stops cleanly on SIGTERM too.
    run.signal(&run.emulator, libc::SIGTERM);
    let status = run.emulator.wait_timeout(Duration::from_secs(5));
    assert_eq!(status.and_then(|s| s.code()), Some(0));
}

#[test]
fn proxy_executes_only_its_supervisors_verdicts_and_reports_what_it_ran() {
    let mut run = Run::start("authority", 1.0);
    let rates = test_rates();
    let mut truths = Vec::new();
    let answer = |s: &ActuatorState| Some(approved(s.header.step + 1, &rates));
    let a = run.states(6, &mut truths, answer);
    assert!(a[1..].iter().all(executed));
    // Every executing state says which verdict ran, with its rates.
    for s in &a[1..] {
        assert_ne!(s.executed_verdict, 0, "step {}", s.header.step);
        assert_eq!(
            &s.executed_rates_mps[..AXES],
            &rates[..],
            "step {}",
            s.header.step
        );
        assert_eq!((s.latched, s.foreign_verdicts), (0, 0));
    }
    assert_eq!(a[0].executed_rates_mps, [0.0; 48]);

    // The supervisor's publisher goes; "rogue" takes the slot with approved verdicts for
    // every step: refused on every sample, counted, logged once, and nothing moves.
    run.verdicts_from("rogue");
    let b = run.states(8, &mut truths, answer);
    assert_holds(&run, &b, "foreign verdicts");
    // (The first state may still run the supervisor's last verdict.)
    assert!(b[1..].iter().all(|s| s.executed_verdict == 0));
    let refused = b.last().unwrap().foreign_verdicts;
    assert!(refused >= 6, "{refused} foreign verdicts counted");
    let log = run.proxy.stderr();
    let lines = log
        .lines()
        .filter(|l| l.contains("refused a verdict sample from node"))
        .count();
    assert!(log.contains("/rogue"), "{log}");
    // Logged once, then as a count at most once a second (the 8 states take 2 s).
    assert!(
        lines <= 3,
        "{lines} log lines for {refused} refusals:\n{log}"
    );

    // A supervisor again (a restarted one, its node named so): bound, executed.
    run.verdicts_from("supervisor");
    let c = run.states(8, &mut truths, answer);
    let back = c.iter().position(executed).expect("executing again");
    assert!(back <= 2, "resumed only after {back} states");
    assert!(c[back..].iter().all(|s| s.executed_verdict != 0));
    // The rogue's answer to the last of those states may have been refused too; nothing
    // since.
    let after = c[0].foreign_verdicts;
    assert!(
        (refused..=refused + 1).contains(&after),
        "{after} after {refused}"
    );
    assert!(c.iter().all(|s| s.foreign_verdicts == after));
}

#[test]
fn sigterm_to_the_proxy_and_the_emulator_at_once_stops_the_axes_before_the_emulator_exits() {
    // A launcher that dies takes both down at once (their parent-death signal): the
    // emulator serves the line until the proxy's DECEL_STOP has stopped every axis.
    let mut run = moving("sigterm-both");
    run.signal(&run.proxy, libc::SIGTERM);
    run.signal(&run.emulator, libc::SIGTERM);
    for child in [&mut run.proxy, &mut run.emulator] {
        let status = child.wait_timeout(Duration::from_secs(10));
        assert_eq!(
            status.and_then(|s| s.code()),
            Some(0),
            "{}: {}",
            child.name(),
            child.stderr()
        );
    }
    let out = run.emulator.stdout_lines();
    let stopped = out
        .iter()
        .position(|l| l.starts_with("rig_emulator: stopped"))
        .unwrap_or_else(|| panic!("no stop line: {out:?}"));
    assert!(
        out[stopped].contains("watchdog stops 0"),
        "{}",
        out[stopped]
    );
    let truth = &out[stopped + 1];
    let field = |key: &str| -> Vec<u16> {
        truth
            .split_whitespace()
            .find_map(|w| w.strip_prefix(key))
            .unwrap_or_else(|| panic!("no {key} in {truth}"))
            .split(',')
            .map(|x| x.parse().unwrap())
            .collect()
    };
    // Standing, stopped by the proxy's command (stop cause 2), none by the watchdog (6).
    assert_eq!(field("motion_states="), vec![0; AXES], "{truth}");
    assert_eq!(field("stop_causes="), vec![2; AXES], "{truth}");
}
