//! The real `supervisor` process driven over iceoryx2 shared memory from this test process,
//! which plays the actuator proxy, the simulator and the operator: verdicts, latches and
//! resets, silence of its peers, a clean stop on SIGTERM, and refused bad input. The pure
//! checks it runs are tested in `controller/tests/supervision.rs`.

// Lengths, rates and offsets are parallel per-axis arrays: index loops read best.
#![allow(clippy::needless_range_loop)]

use controller::rig::Rig;
use shared_types::{ControlCommand, JointRates, Reasons, SupervisorMode, Verdict, VerdictKind};

fn rig() -> &'static Rig {
    static RIG: std::sync::OnceLock<Rig> = std::sync::OnceLock::new();
    RIG.get_or_init(Rig::paper_default)
}

/// The rig's control period, s.
fn t() -> f64 {
    rig().control.period_s
}

fn rated() -> f64 {
    rig().rated_actuator_speed_m_per_s()
}

// ---------------------------------------------------------------------------------------------
// the real process, driven over iceoryx2 from this test

mod process {
    use std::process::Command;
    use std::time::{Duration, Instant};
    use test_support::ipc::IsolatedDomain;
    use test_support::{binary, ChildGuard};

    use shared_types::transport::iceoryx2::prelude::{
        set_log_level_from_env_or, CallbackProgression, LogLevel, WaitSet,
    };
    use shared_types::transport::{
        ContractPublisher, ContractSubscriber, EventListener, Ipc, IpcConfig, IpcNode,
        TransportError,
    };
    use shared_types::{
        ActuatorState, AxisStatus, Control, ControlCommand, JointRates, Reasons, ScenarioStage,
        SupervisorMode, SupervisorStatus, Verdict, VerdictKind,
    };

    use super::t;

    /// Wall period = rig period / 0.5 (0.5 s for 0.25 s), deadlines twice that: room for a
    /// loaded 2-core machine.
    const TIME_SCALE: f64 = 0.5;
    pub const N: usize = 12;
    const WAIT: Duration = Duration::from_secs(10);

    /// A unique run: its own prefix in an iceoryx2 domain of its own, whose files in
    /// /dev/shm are removed on drop (declare it before the nodes).
    pub struct Run {
        pub config: IpcConfig,
        _domain: IsolatedDomain,
    }

    impl Run {
        pub fn new(test: &str) -> Self {
            let period = Duration::from_secs_f64(t() / TIME_SCALE);
            let domain = IsolatedDomain::new(&format!("sup-{test}"), period);
            Self {
                config: domain.config().clone(),
                _domain: domain,
            }
        }
    }

    /// The `supervisor` child: killed (SIGKILL) and reaped on drop; stderr kept for messages.
    pub struct Supervisor(ChildGuard);

    impl Supervisor {
        pub fn spawn(run: &Run) -> Self {
            let mut cmd = Command::new(binary("supervisor"));
            cmd.arg("--prefix")
                .arg(run.config.prefix().as_str())
                .arg("--domain")
                .arg(run.config.domain().unwrap_or_default())
                .arg("--time-scale")
                .arg(TIME_SCALE.to_string())
                .env("RUST_LOG", "debug")
                .env_remove("VGT_IPC_PREFIX")
                .env_remove("VGT_IPC_DOMAIN");
            Self(ChildGuard::spawn("supervisor", &mut cmd).expect("spawn the supervisor"))
        }

        pub fn pid(&self) -> u32 {
            self.0.pid().unwrap_or(0)
        }

        pub fn stderr(&self) -> String {
            self.0.stderr()
        }

        /// Waits for the exit; true if it exited with status 0 within `timeout`.
        pub fn exits_successfully(&mut self, timeout: Duration) -> bool {
            self.0
                .wait_timeout(timeout)
                .is_some_and(|status| status.success())
        }
    }

    /// What the test process saw of the supervisor.
    #[derive(Default)]
    pub struct Seen {
        pub verdicts: Vec<Verdict>,
        pub statuses: Vec<SupervisorStatus>,
        pub estops: u64,
        pub rejected: usize,
        /// The longest command-published-to-verdict-received time.
        pub worst_verdict: Duration,
    }

    impl Seen {
        pub fn status(&self) -> Option<&SupervisorStatus> {
            self.statuses.last()
        }
    }

    /// The test's side of the run: the proxy's and the simulator's publishers, subscribers to
    /// the supervisor's verdicts and status and to the estop event.
    pub struct Peer {
        _node: IpcNode,
        _proxy: IpcNode,
        simulator: IpcNode,
        pub states: ContractPublisher<ActuatorState>,
        rates: Option<ContractPublisher<JointRates>>,
        pub control: ContractPublisher<Control>,
        verdicts: ContractSubscriber<Verdict>,
        statuses: ContractSubscriber<SupervisorStatus>,
        estop: EventListener,
        waitset: WaitSet<Ipc>,
        pub seen: Seen,
    }

    fn drain<P: shared_types::Payload>(
        sub: &ContractSubscriber<P>,
        out: &mut Vec<P>,
        rejected: &mut usize,
    ) {
        loop {
            match sub.receive() {
                Ok(Some(s)) => out.push(*s.payload()),
                Ok(None) => return,
                Err(TransportError::Contract { .. }) => *rejected += 1,
                Err(e) => panic!("receive: {e}"),
            }
        }
    }

    impl Peer {
        pub fn new(run: &Run) -> Self {
            set_log_level_from_env_or(LogLevel::Error);
            let node = IpcNode::create(&run.config, "test").expect("node");
            // The supervisor takes states from the proxy's node and commands from the
            // simulator's only.
            let proxy = IpcNode::create(&run.config, "actuator_proxy").expect("node");
            let simulator = IpcNode::create(&run.config, "simulator").expect("node");
            Self {
                states: proxy.publisher().expect("state publisher"),
                rates: Some(simulator.publisher().expect("rates publisher")),
                _proxy: proxy,
                simulator,
                control: node.publisher().expect("control publisher"),
                verdicts: node.subscriber().expect("verdict subscriber"),
                statuses: node.subscriber().expect("status subscriber"),
                estop: node.estop_listener().expect("estop listener"),
                waitset: node.waitset().expect("waitset"),
                _node: node,
                seen: Seen::default(),
            }
        }

        fn drain(&mut self) {
            drain(
                &self.verdicts,
                &mut self.seen.verdicts,
                &mut self.seen.rejected,
            );
            drain(
                &self.statuses,
                &mut self.seen.statuses,
                &mut self.seen.rejected,
            );
            let events = self.estop.take_events().expect("estop events");
            self.seen.estops += events.emergency_stops;
        }

        /// Waits (on a WaitSet: verdict, status and estop listeners) until `done` or
        /// `timeout`.
        pub fn wait_for(&mut self, timeout: Duration, done: impl Fn(&Seen) -> bool) -> bool {
            let end = Instant::now() + timeout;
            loop {
                self.drain();
                if done(&self.seen) {
                    return true;
                }
                let left = end.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    return false;
                }
                let _g1 = self.verdicts.attach_to(&self.waitset).expect("attach");
                let _g2 = self.statuses.attach_to(&self.waitset).expect("attach");
                let _g3 = self.estop.attach_to(&self.waitset).expect("attach");
                self.waitset
                    .wait_and_process_once_with_timeout(
                        |_| CallbackProgression::Continue,
                        left.min(Duration::from_millis(100)),
                    )
                    .expect("the WaitSet runs");
            }
        }

        /// The simulator's publisher (see [`Peer::commands_from`]).
        pub fn rates(&mut self) -> &mut ContractPublisher<JointRates> {
            self.rates.as_mut().expect("a commands publisher")
        }

        /// The commands from now on come from a node named `name`: the service admits one
        /// publisher, so the present one goes first.
        pub fn commands_from(&mut self, run: &Run, name: &str) {
            self.rates = None;
            self.simulator = IpcNode::create(&run.config, name).expect("node");
            self.rates = Some(self.simulator.publisher().expect("rates publisher"));
        }

        /// Publishes `c` and returns the verdict for it.
        pub fn judge(&mut self, c: &JointRates, sup: &Supervisor) -> Verdict {
            let sent = Instant::now();
            let sequence = self.rates().publish(c).expect("publish rates").sequence;
            let step = c.header.step;
            let found = |s: &Seen| {
                s.verdicts
                    .iter()
                    .any(|v| v.header.step == step && v.command_sequence == sequence)
            };
            assert!(
                self.wait_for(WAIT, found),
                "no verdict for step {step}; stderr:\n{}",
                sup.stderr()
            );
            self.seen.worst_verdict = self.seen.worst_verdict.max(sent.elapsed());
            *self
                .seen
                .verdicts
                .iter()
                .rev()
                .find(|v| v.header.step == step && v.command_sequence == sequence)
                .unwrap()
        }

        /// Waits for a status satisfying `pred`.
        pub fn status_where(
            &mut self,
            sup: &Supervisor,
            what: &str,
            pred: impl Fn(&SupervisorStatus) -> bool,
        ) -> SupervisorStatus {
            assert!(
                self.wait_for(WAIT, |s| s.status().is_some_and(&pred)),
                "no status with {what}; last {:?}; stderr:\n{}",
                self.seen.status(),
                sup.stderr()
            );
            *self.seen.status().unwrap()
        }

        pub fn request(&mut self, command: ControlCommand) {
            let c = Control::new(0, 1, command, std::process::id());
            self.control.publish(&c).expect("publish control");
        }
    }

    /// The proxy and the simulator as the timing contract has them, with a perfect plant.
    pub struct Plant {
        pub step: u64,
        pub lengths: [f64; N],
        pub executing: [f64; N],
        /// The sequence number of the verdict executing (0: none), reported in the state as
        /// the proxy does.
        pub executing_verdict: u64,
    }

    impl Plant {
        pub fn new() -> Self {
            Self {
                step: 1,
                lengths: [0.51; N],
                executing: [0.0; N],
                executing_verdict: 0,
            }
        }

        pub fn state(&self, offset: [f64; N]) -> ActuatorState {
            let mut s = ActuatorState::new(self.step, 1, N as u32);
            for i in 0..N {
                s.lengths_m[i] = self.lengths[i] + offset[i];
                s.axis_status[i] = (AxisStatus::ENABLED | AxisStatus::MOVING).bits();
                s.executed_rates_mps[i] = self.executing[i];
            }
            s.executed_verdict = self.executing_verdict;
            s
        }

        /// The command for the next step at `rates` (predicted as the simulator does).
        pub fn command(&self, rates: [f64; N]) -> JointRates {
            let mut c = JointRates::new(self.step + 1, 1, N as u32);
            c.source_step = self.step;
            c.stage = ScenarioStage::Docking.raw();
            c.period_s = t();
            for i in 0..N {
                c.rates_mps[i] = rates[i];
                c.predicted_lengths_m[i] = self.lengths[i] + (self.executing[i] + rates[i]) * t();
            }
            c.sigma_min_task = 0.3;
            c.sigma_min_jd = 0.8;
            c.manipulability = 2.5;
            c
        }

        /// The boundary: run the executing verdict over the step, take up `verdict`.
        pub fn boundary(&mut self, verdict: &Verdict) {
            for i in 0..N {
                self.lengths[i] += self.executing[i] * t();
            }
            self.step += 1;
            let executes = matches!(
                verdict.kind(),
                Ok(VerdictKind::Approved | VerdictKind::Scaled)
            );
            self.executing = [0.0; N];
            self.executing_verdict = 0;
            if executes && verdict.header.step == self.step {
                self.executing.copy_from_slice(&verdict.rates_mps[..N]);
                self.executing_verdict = verdict.header.sequence;
            }
        }
    }

    pub fn kind_reasons(v: &Verdict) -> (VerdictKind, Reasons) {
        (v.kind().unwrap(), v.reasons().unwrap())
    }

    pub fn mode(s: &SupervisorStatus) -> SupervisorMode {
        s.mode().unwrap()
    }
}

#[test]
fn process_supervisor_judges_latches_resets_and_notices_silence() {
    use process::*;
    use std::time::{Duration, Instant};

    let started = Instant::now();
    let run = process::Run::new("judge");
    let mut peer = Peer::new(&run);
    let sup = process::Supervisor::spawn(&run);
    let mut sup = sup;
    let first = peer.status_where(&sup, "mode starting", |s| {
        mode(s) == SupervisorMode::Starting
    });
    assert_eq!(first.commands_checked, 0);
    let ready = started.elapsed();
    let v0 = rated();
    let mut plant = Plant::new();
    fn publish_state(peer: &mut Peer, plant: &Plant, offset: [f64; N]) {
        peer.states
            .publish(&plant.state(offset))
            .expect("publish state");
    }
    /// The verdict for `c`, then the boundary and the next state.
    fn step(
        peer: &mut Peer,
        plant: &mut Plant,
        c: &JointRates,
        sup: &process::Supervisor,
    ) -> Verdict {
        let v = peer.judge(c, sup);
        plant.boundary(&v);
        publish_state(peer, plant, [0.0; N]);
        v
    }
    publish_state(&mut peer, &plant, [0.0; N]);

    // 1. Approved (step 2).
    let t0 = Instant::now();
    let c = plant.command([0.5 * v0; N]);
    let v = step(&mut peer, &mut plant, &c, &sup);
    let first_verdict = t0.elapsed();
    assert_eq!(kind_reasons(&v), (VerdictKind::Approved, Reasons::EMPTY));
    assert_eq!((v.scale, v.command_sequence), (1.0, 1));
    assert_eq!(v.rates(), &c.rates_mps[..N]);

    // 2. Rate limited (step 3): scaled so the fastest axis runs at exactly rated.
    let mut fast = [0.3 * v0; N];
    fast[4] = 2.0 * v0;
    fast[7] = -1.5 * v0;
    let v = {
        let c = plant.command(fast);
        step(&mut peer, &mut plant, &c, &sup)
    };
    assert_eq!(kind_reasons(&v), (VerdictKind::Scaled, Reasons::RATE_LIMIT));
    assert_eq!(v.scale, 0.5);
    assert_eq!(v.rates_mps[4], v0, "exactly rated");
    assert_eq!(v.rates_mps[7], -0.75 * v0);
    assert!(v.rates().iter().all(|r| r.abs() <= v0));

    // 3. Stroke (step 4): a predicted length beyond the soft maximum + margin, held.
    let mut c = plant.command([0.3 * v0; N]);
    c.predicted_lengths_m[5] = 0.621;
    let v = step(&mut peer, &mut plant, &c, &sup);
    assert_eq!(kind_reasons(&v), (VerdictKind::Held, Reasons::STROKE_MAX));
    assert!(v.rates_mps.iter().all(|&r| r == 0.0));

    // 4. NaN (step 5), written straight into shared memory past the contract's checks.
    let mut bad = plant.command([0.3 * v0; N]);
    bad.rates_mps[2] = f64::NAN;
    bad.header.sequence = u64::MAX;
    peer.rates().publisher().send_copy(bad).expect("raw send");
    peer.rates().heartbeat().expect("notify");
    let due = plant.step + 1;
    assert!(
        peer.wait_for(Duration::from_secs(10), |s| s
            .verdicts
            .iter()
            .any(|v| v.header.step == due)),
        "no verdict for the NaN command; stderr:\n{}",
        sup.stderr()
    );
    let v = *peer
        .seen
        .verdicts
        .iter()
        .find(|v| v.header.step == due)
        .unwrap();
    assert_eq!(
        kind_reasons(&v),
        (
            VerdictKind::Held,
            Reasons::NON_FINITE | Reasons::CONTRACT_VIOLATION
        )
    );
    assert_eq!(v.command_sequence, 0);
    plant.boundary(&v);
    publish_state(&mut peer, &plant, [0.0; N]);

    // 5. Following error: three approved steps (6, 7, 8) give a plan for state 8; it comes
    // 1 mm off on axis 2 (the limit is 0.5 mm): emergency stop, latched.
    for _ in 0..2 {
        let v = {
            let c = plant.command([0.5 * v0; N]);
            step(&mut peer, &mut plant, &c, &sup)
        };
        assert_eq!(v.kind(), Ok(VerdictKind::Approved));
    }
    let v = peer.judge(&plant.command([0.5 * v0; N]), &sup);
    assert_eq!(v.kind(), Ok(VerdictKind::Approved));
    plant.boundary(&v);
    let mut off = [0.0; N];
    off[2] = 0.001;
    publish_state(&mut peer, &plant, off);
    let s = peer.status_where(&sup, "mode emergency_stop", |s| {
        mode(s) == SupervisorMode::EmergencyStop
    });
    assert_eq!(s.latched_faults, Reasons::FOLLOWING_ERROR.bits());
    assert_eq!(s.emergency_stops, 1);
    assert!(
        peer.wait_for(Duration::from_secs(5), |s| s.estops >= 1),
        "the estop event was not triggered"
    );
    // It persists: every command gets an emergency stop with `latched`.
    for _ in 0..2 {
        let v = {
            let c = plant.command([0.5 * v0; N]);
            step(&mut peer, &mut plant, &c, &sup)
        };
        assert_eq!(
            kind_reasons(&v),
            (
                VerdictKind::EmergencyStop,
                Reasons::FOLLOWING_ERROR | Reasons::LATCHED
            )
        );
        assert!(v.rates_mps.iter().all(|&r| r == 0.0));
    }
    assert_eq!(
        mode(peer.seen.status().unwrap()),
        SupervisorMode::EmergencyStop
    );

    // 6. Reset: cleared; the next command is approved again.
    peer.request(ControlCommand::Reset);
    let s = peer.status_where(&sup, "the reset", |s| s.resets == 1);
    assert_eq!(s.latched_faults, 0);
    assert_eq!(mode(&s), SupervisorMode::Holding);
    let v = {
        let c = plant.command([0.5 * v0; N]);
        step(&mut peer, &mut plant, &c, &sup)
    };
    assert_eq!(kind_reasons(&v), (VerdictKind::Approved, Reasons::EMPTY));
    let s = peer.status_where(&sup, "mode running", |s| mode(s) == SupervisorMode::Running);
    assert_eq!(s.latched_faults, 0);

    // 7. The simulator falls silent (the proxy goes on): holding within the deadline, a
    // no_command verdict for the due step, the missed deadline counted.
    let silent_from = Instant::now();
    let mut last_state = Instant::now();
    let holding = loop {
        if last_state.elapsed() >= run.config.period() / 2 {
            plant.boundary(&Verdict::new(
                plant.step + 1,
                0,
                N as u32,
                VerdictKind::Held,
                Reasons::NO_COMMAND,
            ));
            publish_state(&mut peer, &plant, [0.0; N]);
            last_state = Instant::now();
        }
        let found = peer.wait_for(Duration::from_millis(100), |s| {
            s.status().is_some_and(|s| {
                mode(s) == SupervisorMode::Holding
                    && s.last_reasons()
                        .unwrap()
                        .contains(Reasons::SIMULATOR_SILENT)
                    && s.missed_deadlines_simulator >= 1
            })
        });
        if found {
            break silent_from.elapsed();
        }
        assert!(
            silent_from.elapsed() < Duration::from_secs(10),
            "no holding status; last {:?}; stderr:\n{}",
            peer.seen.status(),
            sup.stderr()
        );
    };
    let no_command = peer
        .seen
        .verdicts
        .iter()
        .find(|v| v.reasons().unwrap().contains(Reasons::NO_COMMAND))
        .copied()
        .expect("a no_command verdict");
    assert_eq!(
        kind_reasons(&no_command),
        (
            VerdictKind::Held,
            Reasons::NO_COMMAND | Reasons::SIMULATOR_SILENT
        )
    );
    assert_eq!(no_command.command_sequence, 0);

    // 8. Shutdown: a last status in mode stopping, exit status 0.
    peer.request(ControlCommand::Shutdown);
    let last = peer.status_where(&sup, "mode stopping", |s| {
        mode(s) == SupervisorMode::Stopping
    });
    assert!(
        sup.exits_successfully(Duration::from_secs(10)),
        "no clean exit; stderr:\n{}",
        sup.stderr()
    );
    // Commands 2..=11 (the NaN one included): 5 approved, 1 scaled, 2 held (stroke, NaN),
    // 2 emergency stops; one latch, one reset, one contract violation.
    assert_eq!(
        (
            last.commands_checked,
            last.approved,
            last.scaled,
            last.held,
            last.emergency_stops,
            last.resets,
            last.contract_violations
        ),
        (10, 5, 1, 2, 1, 1, 1)
    );
    assert!(last.missed_deadlines_simulator >= 1);
    assert_eq!(peer.seen.rejected, 0, "every verdict and status was valid");
    eprintln!(
        "supervisor ready after {ready:?}, first verdict {first_verdict:?} after its command \
         (worst {:?}), \
         holding {holding:?} after the simulator's last command (deadline {:?}); \
         {} verdicts, {} statuses, missed deadlines: simulator {}, proxy {}; total {:?}",
        peer.seen.worst_verdict,
        2 * run.config.period(),
        peer.seen.verdicts.len(),
        peer.seen.statuses.len(),
        last.missed_deadlines_simulator,
        last.missed_deadlines_proxy,
        started.elapsed()
    );
}

#[test]
fn process_supervisor_stops_cleanly_on_sigterm_and_refuses_bad_input() {
    use process::*;
    use std::time::Duration;

    let run = process::Run::new("sigterm");
    let mut peer = Peer::new(&run);
    let mut sup = process::Supervisor::spawn(&run);
    peer.status_where(&sup, "mode starting", |s| {
        mode(s) == SupervisorMode::Starting
    });
    let status = std::process::Command::new("kill")
        .arg("-TERM")
        .arg(sup.pid().to_string())
        .status()
        .expect("kill -TERM");
    assert!(status.success());
    peer.status_where(&sup, "mode stopping", |s| {
        mode(s) == SupervisorMode::Stopping
    });
    assert!(
        sup.exits_successfully(Duration::from_secs(10)),
        "no clean exit on SIGTERM; stderr:\n{}",
        sup.stderr()
    );
    assert!(
        sup.stderr().contains("termination requested"),
        "{}",
        sup.stderr()
    );

    // Bad input: exit status 2 and a message naming the problem.
    let bad = |args: &[&str]| {
        let out = std::process::Command::new(test_support::binary("supervisor"))
            .args(args)
            .output()
            .expect("run the supervisor");
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let (code, err) = bad(&["--time-scale", "0"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("--time-scale"), "{err}");
    let (code, err) = bad(&["--rig", "/nonexistent/rig.toml"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("/nonexistent/rig.toml"), "{err}");
    let (code, err) = bad(&["--prefix", "bad prefix"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("prefix"), "{err}");
    let (code, _) = bad(&["--frobnicate"]);
    assert_eq!(code, Some(2));
    let (code, _) = bad(&["--help"]);
    assert_eq!(code, Some(0));
}

#[test]
fn process_supervisor_judges_only_its_simulator_and_checks_what_the_proxy_ran() {
    use process::*;
    use std::time::Duration;

    let run = process::Run::new("authority");
    let mut peer = Peer::new(&run);
    let sup = process::Supervisor::spawn(&run);
    peer.status_where(&sup, "mode starting", |s| {
        mode(s) == SupervisorMode::Starting
    });
    let v0 = rated();
    let mut plant = Plant::new();
    peer.states.publish(&plant.state([0.0; N])).unwrap();
    // Two approved steps from the simulator; the plant reports the verdict it ran, which is
    // the supervisor's: nothing to object to.
    for _ in 0..2 {
        let v = peer.judge(&plant.command([0.5 * v0; N]), &sup);
        assert_eq!(kind_reasons(&v), (VerdictKind::Approved, Reasons::EMPTY));
        plant.boundary(&v);
        peer.states.publish(&plant.state([0.0; N])).unwrap();
    }
    let s = peer.status_where(&sup, "mode running", |s| mode(s) == SupervisorMode::Running);
    assert_eq!(s.foreign_samples, 0);

    // The simulator's publisher goes; a process named "rogue" takes the slot and publishes
    // a command the checks would approve: refused, counted, shown, no verdict for it.
    peer.commands_from(&run, "rogue");
    let c = plant.command([0.5 * v0; N]);
    let sequence = peer.rates().publish(&c).unwrap().sequence;
    let s = peer.status_where(&sup, "a refused foreign command", |s| {
        s.foreign_samples >= 1
    });
    assert!(
        s.last_reasons()
            .unwrap()
            .contains(Reasons::FOREIGN_PUBLISHER),
        "{:?}",
        s.last_reasons()
    );
    assert!(
        !peer.wait_for(Duration::from_secs(1), |seen| seen.verdicts.iter().any(
            |v| v.header.step == c.header.step && v.command_sequence == sequence
        )),
        "a verdict for the rogue's command"
    );
    let stderr = sup.stderr();
    assert!(
        stderr.contains("refused a joint_rates sample from node") && stderr.contains("/rogue"),
        "{stderr}"
    );
    // A simulator again (its node named so), for the next step (the one due got a
    // no_command verdict meanwhile): judged again.
    peer.commands_from(&run, "simulator");
    plant.boundary(&Verdict::new(
        plant.step + 1,
        0,
        N as u32,
        VerdictKind::Held,
        Reasons::NO_COMMAND,
    ));
    peer.states.publish(&plant.state([0.0; N])).unwrap();
    let v = peer.judge(&plant.command([0.5 * v0; N]), &sup);
    assert_eq!(v.kind(), Ok(VerdictKind::Approved));
    plant.boundary(&v);

    // The proxy reports having run a verdict this supervisor never gave (another sequence):
    // an emergency stop that says so.
    let mut state = plant.state([0.0; N]);
    state.executed_verdict = 9_999;
    peer.states.publish(&state).unwrap();
    let s = peer.status_where(&sup, "an emergency stop for a foreign verdict", |s| {
        mode(s) == SupervisorMode::EmergencyStop
    });
    assert_eq!(s.latched_faults, Reasons::FOREIGN_PUBLISHER.bits());
}
