//! What a fault-injection test sees of a running trio, and the independent judgement of it
//! from the emulator's ground truth.
//!
//! [`Watch::poll`] drains the trio's services as the test's node sees them (the supervisor's
//! verdicts, the proxy's states and the simulator's commands only: the test's subscribers
//! are bound to those roles, as the processes' are), and [`Watch::audit`] checks the record:
//!
//! - every step the proxy reports as executed ran a verdict the supervisor gave for that
//!   step, approved or scaled, with exactly its rates;
//! - the truth followed only those: each axis's true length stays inside the envelope of
//!   the executed rates (what they could move it up and down, from where it started, plus
//!   a small slack), and ends where the executed rates put it (within 0.5 mm, plus a step's
//!   travel for each hold that followed an executed step: a hold decelerates the axes before
//!   the step's move has quite ended);
//! - no true length left the stroke range (soft range + the supervisor's margin).
//!
//! A test process stalled on a loaded host can miss samples (a subscriber queues 16): the
//! missed ones are counted from the sequence numbers, and the audit allows each missed state
//! one step's travel at the rated speed and leaves a verdict it missed unverified (both
//! reported), rather than failing on what it did not see.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use controller::rig::Rig;
use shared_types::{
    ActuatorState, GroundTruth, ScenarioStage, SupervisorStatus, Verdict, VerdictKind,
};
use test_support::trio::Trio;

/// Axes of the paper's rig.
const AXES: usize = 12;

/// Length of actuator `i` (actuator j of bay k joins active nodes j and j + 1 of plane
/// 2k − 1, docs/model.md) from the truth's node positions.
pub fn batten_length(t: &GroundTruth, i: usize) -> f64 {
    let (bay, j) = (i / 3 + 1, i % 3);
    let plane = 2 * bay - 1;
    let a = t.nodes_m[3 * plane + j];
    let b = t.nodes_m[3 * plane + (j + 1) % 3];
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Everything seen, in arrival order.
#[derive(Default)]
pub struct Watch {
    /// The supervisor's verdicts by (step, sequence).
    pub verdicts: HashMap<(u64, u64), Verdict>,
    /// The proxy's states.
    pub states: Vec<ActuatorState>,
    /// The truth samples.
    pub truths: Vec<GroundTruth>,
    /// The supervisor's statuses.
    pub statuses: Vec<SupervisorStatus>,
    /// The simulator said docked.
    pub docked: bool,
    /// The stage of the simulator's newest command.
    pub stage: Option<ScenarioStage>,
    /// Commands seen.
    pub commands: u64,
    /// States missed so far (sequence gaps), with the stamp of the state after each gap.
    pub missed_states: Vec<(u64, u64)>,
    /// Verdict sequence numbers missed (ranges, inclusive).
    pub missed_verdicts: Vec<(u64, u64)>,
    last_state_sequence: Option<u64>,
    last_verdict_sequence: Option<u64>,
}

/// What [`Watch::audit`] measured.
#[derive(Debug, Clone, Copy)]
pub struct Audit {
    /// Steps the proxy executed.
    pub executed: usize,
    /// The largest distance of a true length outside its envelope, m (0: inside).
    pub worst_outside_m: f64,
    /// The largest gap between an axis's true end length and its start plus the executed
    /// rates, m.
    pub worst_end_gap_m: f64,
    /// The largest true length's distance past the stroke range, m (0: inside).
    pub worst_stroke_m: f64,
    /// Holds that interrupted an executed step.
    pub interruptions: usize,
    /// States the watch missed (each allowed a step's travel).
    pub missed_states: u64,
    /// Executed verdicts that could not be checked: the watch missed them.
    pub unverified: usize,
}

impl Watch {
    /// Drains every service of `trio` once.
    pub fn poll(&mut self, trio: &Trio) {
        while let Ok(Some(v)) = trio.verdicts.receive() {
            let v = *v.payload();
            let seq = v.header.sequence;
            if let Some(last) = self.last_verdict_sequence.filter(|l| seq > l + 1) {
                self.missed_verdicts.push((last + 1, seq - 1));
            }
            self.last_verdict_sequence = Some(seq);
            self.verdicts.insert((v.header.step, seq), v);
        }
        while let Ok(Some(s)) = trio.states.receive() {
            let s = *s.payload();
            let seq = s.header.sequence;
            // A restarted proxy counts from 1 again: a step back, nothing missed.
            if let Some(last) = self.last_state_sequence.filter(|l| seq > l + 1) {
                self.missed_states.push((s.header.stamp_ns, seq - last - 1));
            }
            self.last_state_sequence = Some(seq);
            self.states.push(s);
        }
        while let Ok(Some(t)) = trio.truth.receive() {
            self.truths.push(*t.payload());
        }
        while let Ok(Some(s)) = trio.status.receive() {
            self.statuses.push(*s.payload());
        }
        while let Ok(Some(r)) = trio.rates.receive() {
            self.commands += 1;
            self.stage = r.payload().stage().ok();
            self.docked |= self.stage == Some(ScenarioStage::Docked);
        }
    }

    /// Polls until `done` or `timeout`; whether `done` was met.
    pub fn until(
        &mut self,
        trio: &Trio,
        timeout: Duration,
        mut done: impl FnMut(&Watch) -> bool,
    ) -> bool {
        let end = Instant::now() + timeout;
        loop {
            self.poll(trio);
            if done(self) {
                return true;
            }
            if Instant::now() >= end {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Polls for `time` (a fault's duration, not a wait for an event).
    pub fn during(&mut self, trio: &Trio, time: Duration) {
        self.until(trio, time, |_| false);
    }

    /// The newest status.
    pub fn status(&self) -> Option<&SupervisorStatus> {
        self.statuses.last()
    }

    /// Steps the proxy reported executed so far.
    pub fn executed(&self) -> usize {
        self.states
            .iter()
            .filter(|s| s.executed_verdict != 0)
            .count()
    }

    /// The newest state's step.
    pub fn step(&self) -> u64 {
        self.states.last().map_or(0, |s| s.header.step)
    }

    /// Judges the record (see the module's doc); an error says what broke.
    pub fn audit(&self, rig: &Rig) -> Result<Audit, String> {
        let period = rig.control.period_s;
        let (first, last) = match (self.truths.first(), self.truths.last()) {
            (Some(f), Some(l)) => (f, l),
            _ => return Err("no ground truth".into()),
        };
        // 1. What ran was the supervisor's.
        let mut executed = Vec::new();
        let mut unverified = 0;
        for s in &self.states {
            if s.executed_verdict == 0 {
                continue;
            }
            let k = s.header.step;
            let Some(v) = self.verdicts.get(&(k, s.executed_verdict)) else {
                let seq = s.executed_verdict;
                if self
                    .missed_verdicts
                    .iter()
                    .any(|&(a, b)| (a..=b).contains(&seq))
                {
                    unverified += 1;
                    executed.push((s.header.stamp_ns, s.executed_rates_mps));
                    continue;
                }
                return Err(format!(
                    "step {k} ran verdict {} which the supervisor did not give",
                    s.executed_verdict
                ));
            };
            if !matches!(v.kind(), Ok(VerdictKind::Approved | VerdictKind::Scaled)) {
                return Err(format!("step {k} ran a {:?} verdict", v.kind()));
            }
            if v.rates_mps[..AXES] != s.executed_rates_mps[..AXES] {
                return Err(format!("step {k} ran other rates than its verdict's"));
            }
            executed.push((s.header.stamp_ns, s.executed_rates_mps));
        }
        // 2. The truth followed them: an envelope around the executed motion so far, each
        // step's motion counted from its state on (the state is published a read-back
        // after the step's release: its motion may have begun up to a period earlier).
        let step_travel = rig.rated_actuator_speed_m_per_s() * period;
        let slack = 2e-4 + step_travel;
        let missed_before = |stamp: u64| -> f64 {
            self.missed_states
                .iter()
                .filter(|(at, _)| *at <= stamp)
                .map(|(_, n)| *n as f64)
                .sum()
        };
        let mut worst_outside = 0.0f64;
        let mut worst_stroke = 0.0f64;
        let (lo, hi) = (
            rig.actuator.soft_min_length_m - rig.supervisor.stroke_margin_m,
            rig.actuator.soft_max_length_m + rig.supervisor.stroke_margin_m,
        );
        let mut up = [0.0f64; AXES];
        let mut down = [0.0f64; AXES];
        let mut next = 0;
        for t in &self.truths {
            while next < executed.len() && executed[next].0 <= t.header.stamp_ns {
                for i in 0..AXES {
                    let d = executed[next].1[i] * period;
                    up[i] += d.max(0.0);
                    down[i] += d.min(0.0);
                }
                next += 1;
            }
            for i in 0..AXES {
                let l = batten_length(t, i);
                let l0 = batten_length(first, i);
                // The step that may already be running adds one step's travel either way,
                // and so does each state the watch missed.
                let slack = slack + missed_before(t.header.stamp_ns) * step_travel;
                let outside = (l - (l0 + up[i] + slack))
                    .max((l0 + down[i] - slack) - l)
                    .max(0.0);
                worst_outside = worst_outside.max(outside);
                worst_stroke = worst_stroke.max((lo - l).max(l - hi).max(0.0));
            }
        }
        // 3. And ended where the executed rates put it.
        let mut worst_end = 0.0f64;
        for i in 0..AXES {
            let moved: f64 = executed.iter().map(|(_, r)| r[i] * period).sum();
            let gap = (batten_length(last, i) - batten_length(first, i) - moved).abs();
            worst_end = worst_end.max(gap);
        }
        let missed = missed_before(u64::MAX);
        let interruptions = self
            .states
            .windows(2)
            .filter(|w| w[0].executed_verdict != 0 && w[1].executed_verdict == 0)
            .count();
        let audit = Audit {
            executed: executed.len(),
            worst_outside_m: worst_outside,
            worst_end_gap_m: worst_end,
            worst_stroke_m: worst_stroke,
            interruptions,
            missed_states: missed as u64,
            unverified,
        };
        if missed > 40.0 || unverified > 40 {
            return Err(format!(
                "the watch missed too much to judge the run: {audit:?}"
            ));
        }
        if worst_outside > 0.0 {
            return Err(format!(
                "a true length left the executed motion's envelope: {audit:?}"
            ));
        }
        if worst_stroke > 0.0 {
            return Err(format!("a true length left the stroke range: {audit:?}"));
        }
        if worst_end > 5e-4 + (missed + interruptions as f64) * step_travel {
            return Err(format!(
                "the true lengths did not end where the executed rates put them: {audit:?}\n{}",
                self.gap_history(&executed, period)
            ));
        }
        Ok(audit)
    }

    /// Where the truth and the executed motion part (for a failure's message): the gap of
    /// each truth sample against the motion of the steps executed two periods before it,
    /// each time it grows by 0.1 mm on some axis.
    fn gap_history(&self, executed: &[(u64, [f64; 48])], period: f64) -> String {
        let first = &self.truths[0];
        let lag = (2.0 * period * 1e9 / self.scale_hint()) as u64;
        let mut out = String::new();
        let mut reported = [0.0f64; AXES];
        for t in &self.truths {
            let cut = t.header.stamp_ns.saturating_sub(lag);
            for i in 0..AXES {
                let moved: f64 = executed
                    .iter()
                    .filter(|(stamp, _)| *stamp <= cut)
                    .map(|(_, r)| r[i] * period)
                    .sum();
                let gap = batten_length(t, i) - batten_length(first, i) - moved;
                if (gap - reported[i]).abs() > 1e-4 {
                    let last_state = self
                        .states
                        .iter()
                        .rev()
                        .find(|s| s.header.stamp_ns <= t.header.stamp_ns)
                        .map(|s| (s.header.step, s.executed_verdict != 0));
                    out.push_str(&format!(
                        "truth step {} axis {i}: gap {:.3} mm (state {last_state:?})\n",
                        t.header.step,
                        gap * 1e3
                    ));
                    reported[i] = gap;
                }
            }
        }
        out
    }

    /// Wall seconds per emulated second, from the truth's stamps.
    fn scale_hint(&self) -> f64 {
        match (self.truths.first(), self.truths.last()) {
            (Some(a), Some(b)) if b.time_s > a.time_s => {
                (b.time_s - a.time_s) / ((b.header.stamp_ns - a.header.stamp_ns) as f64 * 1e-9)
            }
            _ => 1.0,
        }
    }

    /// The docking plane's true distance from the scenario's port centre at the last truth
    /// sample, m.
    pub fn true_docking_error_m(
        &self,
        rig: &Rig,
        scenario: &controller::scenario::Scenario,
    ) -> f64 {
        let (Some(t), Some(port)) = (self.truths.last(), scenario.docking_port) else {
            return f64::INFINITY;
        };
        let p = 2 * rig.bays;
        let n = &t.nodes_m;
        let c: Vec<f64> = (0..3)
            .map(|k| (n[3 * p][k] + n[3 * p + 1][k] + n[3 * p + 2][k]) / 3.0)
            .collect();
        let centre = port.port().centre;
        ((c[0] - centre.x).powi(2) + (c[1] - centre.y).powi(2) + (c[2] - centre.z).powi(2)).sqrt()
    }
}
