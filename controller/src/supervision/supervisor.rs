//! The supervisor's state between steps: what it saw last, what the approved commands
//! predict, latched faults and counters. Fixed size, no allocation.

use shared_types::{
    ActuatorState, ContractError, Control, ControlCommand, JointRates, Payload, Reasons,
    SupervisorMode, SupervisorStatus, Verdict, VerdictKind, MAX_AXES,
};

use super::checks::{
    approved_rates, build_verdict, check_axis_status, check_contract, check_following, check_rates,
    check_sequence, check_shape, check_singularity, check_stroke, contract_reasons,
    expected_lengths, Decided,
};
use super::{Decision, Limits};

/// What handling one input asks the process to do.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Effects {
    /// Publish this verdict.
    pub verdict: Option<Verdict>,
    /// An emergency stop was latched just now: trigger the `estop` event.
    pub estop: bool,
    /// A reset cleared the latched faults.
    pub reset: bool,
    /// A shutdown was requested: publish the final status and stop.
    pub shutdown: bool,
}

impl Effects {
    const NONE: Self = Self {
        verdict: None,
        estop: false,
        reset: false,
        shutdown: false,
    };
}

/// The lengths an executed verdict predicts for the actuator state of `step`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Expectation {
    step: u64,
    lengths: [f64; MAX_AXES],
}

/// A verdict this supervisor published: what the proxy may report it executed.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Given {
    step: u64,
    sequence: u64,
    executes: bool,
    rates: [f64; MAX_AXES],
}

/// How many of the last verdicts are kept to check the proxy's executed ones against.
const GIVEN: usize = 4;

/// For how many actuator states after a refused foreign sample the status says
/// `foreign_publisher`.
const FOREIGN_SHOWN_STEPS: u64 = 20;

/// The latest valid actuator state, as far as the checks need it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct LastState {
    step: u64,
    holding: bool,
}

/// The supervisor: feed it every input in arrival order ([`Supervisor::on_state`] before the
/// commands computed from it), publish what it returns.
#[derive(Clone, Debug)]
pub struct Supervisor {
    limits: Limits,
    latched: Reasons,
    stopping: bool,
    counters: SupervisorStatus,
    last_state: Option<LastState>,
    state_rejected: bool,
    state_hold: Reasons,
    unmeasured_run: u32,
    last_decided: Option<Decided>,
    last_executed: Option<u64>,
    expectations: [Option<Expectation>; 2],
    last_step: u64,
    last_kind: Option<VerdictKind>,
    last_reasons: Reasons,
    seen_state: bool,
    seen_command: bool,
    simulator_silent: bool,
    proxy_silent: bool,
    /// What the proxy reports it has latched (its latest state).
    proxy_latched: Reasons,
    /// The last state step at which a foreign sample was refused (here or by the proxy).
    foreign_at: Option<u64>,
    /// Since when something (ours or the proxy's) is latched, monotonic ns.
    latch_since_ns: Option<u64>,
    given: [Option<Given>; GIVEN],
}

impl Supervisor {
    /// A supervisor for a rig's limits, in mode `starting`.
    pub fn new(limits: Limits) -> Self {
        Self {
            limits,
            latched: Reasons::EMPTY,
            stopping: false,
            counters: SupervisorStatus::new(0, 0, SupervisorMode::Starting),
            last_state: None,
            state_rejected: false,
            state_hold: Reasons::EMPTY,
            unmeasured_run: 0,
            last_decided: None,
            last_executed: None,
            expectations: [None; 2],
            last_step: 0,
            last_kind: None,
            last_reasons: Reasons::EMPTY,
            seen_state: false,
            seen_command: false,
            simulator_silent: false,
            proxy_silent: false,
            proxy_latched: Reasons::EMPTY,
            foreign_at: None,
            latch_since_ns: None,
            given: [None; GIVEN],
        }
    }

    /// The limits it checks against.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The supervisor's own latched faults (empty unless in emergency stop).
    pub fn latched(&self) -> Reasons {
        self.latched
    }

    /// What the proxy reported latched in its latest state.
    pub fn proxy_latched(&self) -> Reasons {
        self.proxy_latched
    }

    /// The current mode: `stopping` after a shutdown, `emergency_stop` while faults are
    /// latched, `holding` while the proxy has a latch, `starting` until both peers spoke
    /// once, `holding` while a peer is silent or the last verdict did not execute, `running`
    /// otherwise.
    pub fn mode(&self) -> SupervisorMode {
        if self.stopping {
            SupervisorMode::Stopping
        } else if !self.latched.is_empty() {
            SupervisorMode::EmergencyStop
        } else if !self.proxy_latched.is_empty() {
            SupervisorMode::Holding
        } else if !(self.seen_state && self.seen_command) {
            SupervisorMode::Starting
        } else if self.simulator_silent
            || self.proxy_silent
            || !matches!(
                self.last_kind,
                Some(VerdictKind::Approved | VerdictKind::Scaled)
            )
        {
            SupervisorMode::Holding
        } else {
            SupervisorMode::Running
        }
    }

    /// The status to publish: mode, every latch (ours and the proxy's), the last verdict's
    /// reasons (plus `simulator_silent` / `proxy_silent` while a peer is silent and
    /// `foreign_publisher` for a while after a foreign sample was refused), counters;
    /// `header.step` is the last step a verdict was given for.
    pub fn status(&self, stamp_ns: u64) -> SupervisorStatus {
        let mut s = self.counters;
        s.header = SupervisorStatus::new(self.last_step, stamp_ns, self.mode()).header;
        s.mode = self.mode().raw();
        s.latched_faults = (self.latched | self.proxy_latched).bits();
        s.proxy_latched = self.proxy_latched.bits();
        let now = self.last_state.map_or(0, |l| l.step);
        let foreign = match self.foreign_at {
            Some(at) if now.saturating_sub(at) <= FOREIGN_SHOWN_STEPS => Reasons::FOREIGN_PUBLISHER,
            _ => Reasons::EMPTY,
        };
        s.last_reasons = (self.last_reasons | self.silence() | foreign).bits();
        s
    }

    /// A sample from a process that does not hold the role was refused (a command not from
    /// the simulator, a state not from the proxy): counted, and shown in the status.
    pub fn on_foreign(&mut self) {
        self.counters.foreign_samples = self.counters.foreign_samples.saturating_add(1);
        self.foreign_at = Some(self.last_state.map_or(0, |l| l.step));
    }

    /// This supervisor started into a run already in motion (steps were planned): it
    /// does not know what was approved before, so it comes up latched (`restarted`) until an
    /// operator's reset. The axes hold meanwhile (every verdict is an emergency stop); no
    /// `estop` event, since nothing moves without a verdict.
    pub fn restarted(&mut self) {
        self.latch(Reasons::RESTARTED);
    }

    /// A verdict was published with `sequence`: the proxy may now report it executed.
    pub fn on_published(&mut self, verdict: &Verdict, sequence: u64) {
        self.given.rotate_left(1);
        self.given[GIVEN - 1] = Some(Given {
            step: verdict.header.step,
            sequence,
            executes: matches!(
                verdict.kind(),
                Ok(VerdictKind::Approved | VerdictKind::Scaled)
            ),
            rates: verdict.rates_mps,
        });
    }

    /// The run has been held by a latch (ours or the proxy's) for `timeout_ns` without a
    /// reset: the reasons it ends with (the latch's plus `latch_timeout`). Call it with the
    /// time every period; the clock starts when a latch appears and stops when none is left.
    pub fn latch_expired(&mut self, now_ns: u64, timeout_ns: u64) -> Option<Reasons> {
        let all = self.latched | self.proxy_latched;
        if all.is_empty() || self.stopping {
            self.latch_since_ns = None;
            return None;
        }
        let since = *self.latch_since_ns.get_or_insert(now_ns);
        (now_ns.saturating_sub(since) >= timeout_ns).then_some(all | Reasons::LATCH_TIMEOUT)
    }

    fn silence(&self) -> Reasons {
        let mut r = Reasons::EMPTY;
        if self.simulator_silent {
            r |= Reasons::SIMULATOR_SILENT;
        }
        if self.proxy_silent {
            r |= Reasons::PROXY_SILENT;
        }
        r
    }

    /// Latches `reasons`; true when this starts an emergency stop (trigger the event).
    fn latch(&mut self, reasons: Reasons) -> bool {
        let first = self.latched.is_empty();
        self.latched |= reasons.without(Reasons::LATCHED);
        if self.latched.is_empty() {
            self.latched = Reasons::CONTRACT_VIOLATION;
        }
        self.expectations = [None; 2];
        self.last_executed = None;
        if first {
            self.counters.emergency_stops = self.counters.emergency_stops.saturating_add(1);
        }
        first
    }

    fn count_violation(&mut self) {
        self.counters.contract_violations = self.counters.contract_violations.saturating_add(1);
    }

    fn latched_decision(&self) -> Decision {
        Decision::emergency_stop(self.latched | Reasons::LATCHED)
    }

    /// An actuator state: checks its axis status bits and the following error against what
    /// the executed verdicts predicted for it. A fault latches an emergency stop
    /// (`Effects::estop`); the verdict for the next command carries it.
    pub fn on_state(&mut self, state: &ActuatorState) -> Effects {
        if let Err(e) = state.validate() {
            return self.on_state_rejected(e);
        }
        if state.axis_count as usize != self.limits.axis_count {
            self.count_violation();
            self.state_rejected = true;
            return Effects::NONE;
        }
        self.seen_state = true;
        self.proxy_silent = false;
        self.state_rejected = false;
        let step = state.header.step;
        self.proxy_latched = state.latched().unwrap_or(Reasons::CONTRACT_VIOLATION);
        if state.foreign_verdicts > self.counters.proxy_foreign_verdicts {
            self.foreign_at = Some(step);
        }
        self.counters.proxy_foreign_verdicts = state.foreign_verdicts;
        let previous = self.last_state;
        if previous.is_some_and(|p| step <= p.step) {
            // A restarted proxy (or a replayed state): start the step bookkeeping afresh.
            self.last_decided = None;
            self.last_executed = None;
            self.expectations = [None; 2];
        }
        let n = self.limits.axis_count;
        let status = &state.axis_status[..n];
        // A latched proxy holds already and says why: axes it cannot read are its latch's
        // matter (a line outage clears by itself), not a second latch of ours.
        let limits = if self.proxy_latched.is_empty() {
            self.limits
        } else {
            Limits {
                comm_timeout_steps: u32::MAX,
                ..self.limits
            }
        };
        let axes = check_axis_status(status, self.unmeasured_run, &limits);
        self.unmeasured_run = if self.proxy_latched.is_empty() {
            axes.unmeasured_run
        } else {
            0
        };
        let mut found = axes.decision.and(self.check_executed(state));
        let slot = (step % 2) as usize;
        if let Some(expected) = self.expectations[slot].take() {
            let previous_holding = previous.is_some_and(|p| p.holding);
            if expected.step == step && !axes.holding && !previous_holding {
                let f = check_following(
                    state.lengths(),
                    &expected.lengths[..n],
                    status,
                    self.limits.following_error_limit_m,
                );
                found = found.and(f.decision);
            }
        }
        self.state_hold = match found.kind {
            VerdictKind::Held => found.cause,
            _ => Reasons::EMPTY,
        };
        self.last_state = Some(LastState {
            step,
            holding: axes.holding,
        });
        let estop = found.kind == VerdictKind::EmergencyStop && self.latch(found.cause);
        Effects {
            estop,
            ..Effects::NONE
        }
    }

    /// What the proxy reports it executed in the state's step must be a verdict this
    /// supervisor gave for that step, approved, with exactly its rates: else an emergency
    /// stop (`foreign_publisher`: the axes ran a command that did not come from here).
    fn check_executed(&self, state: &ActuatorState) -> Decision {
        if state.executed_verdict == 0 {
            return Decision::APPROVED;
        }
        let n = self.limits.axis_count;
        let ours = self.given.iter().flatten().any(|g| {
            g.step == state.header.step
                && g.sequence == state.executed_verdict
                && g.executes
                && g.rates[..n] == state.executed_rates_mps[..n]
        });
        if ours {
            Decision::APPROVED
        } else {
            Decision::emergency_stop(Reasons::FOREIGN_PUBLISHER)
        }
    }

    /// An actuator state that broke the contract (dropped by the subscriber): counted; the
    /// next command is held (`contract_violation`) until a valid state arrives.
    pub fn on_state_rejected(&mut self, _error: ContractError) -> Effects {
        self.count_violation();
        self.state_rejected = true;
        Effects::NONE
    }

    /// A command: every check, then the verdict for its step.
    pub fn on_command(&mut self, rates: &JointRates, stamp_ns: u64) -> Effects {
        self.counters.commands_checked = self.counters.commands_checked.saturating_add(1);
        self.seen_command = true;
        self.simulator_silent = false;
        let step = rates.header.step;
        let contract = check_contract(rates);
        if contract.kind != VerdictKind::Approved {
            self.count_violation();
        }
        let mut decision = if contract.kind == VerdictKind::Approved {
            let n = (rates.axis_count as usize).min(MAX_AXES);
            let mut d = check_shape(rates, &self.limits)
                .and(check_sequence(
                    step,
                    rates.source_step,
                    self.last_state.map(|s| s.step),
                    self.last_decided,
                ))
                .and(check_stroke(&rates.predicted_lengths_m[..n], &self.limits))
                .and(check_singularity(rates, &self.limits))
                .and(check_rates(&rates.rates_mps[..n], &self.limits));
            if self.state_rejected {
                d = d.and(Decision::held(Reasons::CONTRACT_VIOLATION));
            }
            if !self.state_hold.is_empty() {
                d = d.and(Decision::held(self.state_hold));
            }
            if self.proxy_silent {
                d = d.and(Decision::held(Reasons::PROXY_SILENT));
            }
            if !self.proxy_latched.is_empty() {
                d = d.and(Decision::held(Reasons::LATCHED | self.proxy_latched));
            }
            d
        } else {
            contract
        };
        // A new emergency-stop finding is latched (added to the faults if some already are);
        // while latched, every verdict is an emergency stop with `latched`.
        let was_latched = !self.latched.is_empty();
        let estop = decision.kind == VerdictKind::EmergencyStop && self.latch(decision.cause);
        if was_latched {
            decision = self.latched_decision();
        }
        let n = self.limits.axis_count;
        let approved = if contract.kind == VerdictKind::Approved {
            approved_rates(&rates.rates_mps[..n], &decision, &self.limits)
        } else {
            [0.0; MAX_AXES]
        };
        let verdict = build_verdict(
            step,
            stamp_ns,
            n,
            rates.header.sequence,
            &decision,
            &approved,
        );
        self.record(&verdict, Some(rates), &approved);
        match verdict.kind() {
            Ok(VerdictKind::Approved) => {
                self.counters.approved = self.counters.approved.saturating_add(1)
            }
            Ok(VerdictKind::Scaled) => {
                self.counters.scaled = self.counters.scaled.saturating_add(1)
            }
            Ok(VerdictKind::Held) => self.counters.held = self.counters.held.saturating_add(1),
            _ => {}
        }
        Effects {
            verdict: Some(verdict),
            estop,
            ..Effects::NONE
        }
    }

    /// A command that broke the contract (dropped by the subscriber, so its step is not
    /// known): counted, and the step that is due (last actuator state's + 1) is held with
    /// [`contract_reasons`]. No verdict before the first actuator state.
    pub fn on_command_rejected(&mut self, error: ContractError, stamp_ns: u64) -> Effects {
        self.counters.commands_checked = self.counters.commands_checked.saturating_add(1);
        self.count_violation();
        self.seen_command = true;
        self.simulator_silent = false;
        let Some(state) = self.last_state else {
            return Effects::NONE;
        };
        let step = state.step.saturating_add(1);
        let decision = if self.latched.is_empty() {
            Decision::held(contract_reasons(&error))
        } else {
            self.latched_decision()
        };
        let zero = [0.0; MAX_AXES];
        let verdict = build_verdict(step, stamp_ns, self.limits.axis_count, 0, &decision, &zero);
        self.record(&verdict, None, &zero);
        if decision.kind == VerdictKind::Held {
            self.counters.held = self.counters.held.saturating_add(1);
        }
        Effects {
            verdict: Some(verdict),
            ..Effects::NONE
        }
    }

    /// Bookkeeping after a verdict for a command (`command` when it was valid).
    fn record(&mut self, verdict: &Verdict, command: Option<&JointRates>, approved: &[f64]) {
        let step = verdict.header.step;
        let kind = verdict.kind().unwrap_or(VerdictKind::Held);
        self.last_decided = Some(Decided {
            step,
            by_command: true,
        });
        self.last_step = step;
        self.last_kind = Some(kind);
        self.last_reasons = verdict.reasons().unwrap_or(Reasons::CONTRACT_VIOLATION);
        let target = step.wrapping_add(1);
        let slot = (target % 2) as usize;
        let executes = matches!(kind, VerdictKind::Approved | VerdictKind::Scaled);
        self.expectations[slot] = match command {
            // The simulator's prediction rests on the verdict before this one too.
            Some(c) if executes && self.last_executed == Some(step.wrapping_sub(1)) => {
                Some(Expectation {
                    step: target,
                    lengths: expected_lengths(c, approved),
                })
            }
            _ => None,
        };
        self.last_executed = if executes { Some(step) } else { None };
    }

    /// A `Control` request: reset (clears the latched faults; ignored when neither this
    /// supervisor nor the proxy has any latched), operator emergency stop (latches `operator_estop`), shutdown.
    pub fn on_control(&mut self, control: &Control) -> Effects {
        let command = match control.validate().and_then(|_| control.command()) {
            Ok(c) => c,
            Err(e) => return self.on_control_rejected(e),
        };
        match command {
            ControlCommand::Reset => {
                // The proxy takes the same request for its own latch; counted here too, so
                // that a reset of the proxy's latch alone is seen to be taken.
                if (self.latched | self.proxy_latched).is_empty() {
                    return Effects::NONE;
                }
                self.latched = Reasons::EMPTY;
                self.counters.resets = self.counters.resets.saturating_add(1);
                self.expectations = [None; 2];
                self.last_executed = None;
                Effects {
                    reset: true,
                    ..Effects::NONE
                }
            }
            ControlCommand::EmergencyStop => Effects {
                estop: self.latch(Reasons::OPERATOR_ESTOP),
                ..Effects::NONE
            },
            ControlCommand::Shutdown => {
                self.stopping = true;
                Effects {
                    shutdown: true,
                    ..Effects::NONE
                }
            }
        }
    }

    /// An orderly stop (a termination signal): mode `stopping` for the final status.
    pub fn stop(&mut self) {
        self.stopping = true;
    }

    /// The run ends for `reasons` (a latch that outlived its timeout): mode `stopping`, and
    /// the final status's `last_reasons` say why.
    pub fn end(&mut self, reasons: Reasons) {
        self.stopping = true;
        self.last_reasons = reasons;
    }

    /// A `Control` sample that broke the contract: counted, otherwise ignored.
    pub fn on_control_rejected(&mut self, _error: ContractError) -> Effects {
        self.count_violation();
        Effects::NONE
    }

    /// No command within the deadline (2 periods): counted, mode `holding` with
    /// `simulator_silent`, and the due step (last actuator state's + 1), if it has no verdict
    /// yet, gets a held one with `no_command` + `simulator_silent` (an emergency stop with
    /// `latched` while latched). Ignored before the simulator's first command.
    pub fn on_simulator_silent(&mut self, stamp_ns: u64) -> Effects {
        if !self.seen_command {
            return Effects::NONE;
        }
        self.counters.missed_deadlines_simulator =
            self.counters.missed_deadlines_simulator.saturating_add(1);
        self.simulator_silent = true;
        let Some(state) = self.last_state else {
            return Effects::NONE;
        };
        let step = state.step.saturating_add(1);
        if self.last_decided.is_some_and(|d| d.step >= step) {
            return Effects::NONE;
        }
        let silent = Reasons::NO_COMMAND | Reasons::SIMULATOR_SILENT;
        let decision = if self.latched.is_empty() {
            Decision::held(silent)
        } else {
            Decision::emergency_stop(self.latched | Reasons::LATCHED | silent)
        };
        let zero = [0.0; MAX_AXES];
        let verdict = build_verdict(step, stamp_ns, self.limits.axis_count, 0, &decision, &zero);
        self.last_decided = Some(Decided {
            step,
            by_command: false,
        });
        self.last_step = step;
        self.last_kind = Some(decision.kind);
        self.last_reasons = decision.reasons;
        self.expectations[(step.wrapping_add(1) % 2) as usize] = None;
        self.last_executed = None;
        Effects {
            verdict: Some(verdict),
            ..Effects::NONE
        }
    }

    /// No actuator state within the deadline: counted, mode `holding` with `proxy_silent`
    /// until the next state (commands meanwhile are held). Ignored before the first state.
    pub fn on_proxy_silent(&mut self) -> Effects {
        if !self.seen_state {
            return Effects::NONE;
        }
        self.counters.missed_deadlines_proxy =
            self.counters.missed_deadlines_proxy.saturating_add(1);
        self.proxy_silent = true;
        Effects::NONE
    }
}
