//! Turning the free-floating truss about a horizontal axis by swimming: closed loops in the
//! shape space that bring the structure back to its start shape turned, before stage 1.
//!
//! A free-floating structure's attitude follows its shape almost as a function of it about
//! any axis across the chain: along a path from the straight start it ends nearly where the
//! straight path would have put it, so a port that needs the structure turned toward it
//! (a plane far to the side with little tilt, where the bend's reaction turns the free
//! endplane away) stays out of reach however stage 1 bends. Only a loop that changes the
//! halves' inertia while bent turns it for good: bend the whole chain toward the port,
//! stretch the upper half and shorten the lower, unbend, and restore the lengths. Each such
//! loop tilts the structure toward the bend's direction, 0.42° in 294 s at the commanded
//! speed on the paper's rig (`docs/reach.md`, `controller/tests/swim.rs`); bending loops
//! without the stretch turn it ten times less, and a bend whose direction goes round turns
//! it only about its own axis. Stage 1 (`Controller::new`) swims as few loops as let the controller
//! dock when it rehearses the run on its own model, up to the scenario's
//! `approach.swim_loops_max`.

use super::approach::{self, ApproachGoal, ApproachLimits, ApproachPlan};
use super::{far_from, Controller, Outcome, Stage};
use crate::model::plant::Plant;
use crate::model::tracker::Tracker;
use crate::rig::Rig;
use crate::scenario::Scenario;
use core::f64::consts::TAU;

/// The loop's corners stay this far inside the soft stroke range, m.
const CLEARANCE_M: f64 = 0.005;
/// The bend's share of the room the loop has (the rest is the stretch): the ratio that
/// turned the paper's rig fastest per second in a scan of bends, stretches and splits.
const BEND_SHARE: f64 = 0.47;

/// One swimming loop, repeated `loops` times from the start lengths: corner 0 bends every
/// bay by `bend_m` toward `alpha`; corner 1 also stretches the upper half by `stretch_m` and
/// shortens the lower half as much; corner 2 unbends; corner 3 is the start lengths again.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Swim {
    /// How many loops stage 1 swims before its approach.
    pub loops: u32,
    /// The bend's direction, rad in the bays' frame (that of the actuator angles β_j): the
    /// loop tilts the structure toward it.
    pub alpha: f64,
    /// The bend, m (the largest length change it makes).
    pub bend_m: f64,
    /// The stretch of the upper half (and shortening of the lower), m.
    pub stretch_m: f64,
}

impl Swim {
    /// The lengths of corner `corner` (0..4; 3 is `start` itself) of a loop from `start`.
    pub fn corner(&self, start: &[f64], corner: usize, out: &mut [f64]) {
        let bays = start.len() / 3;
        let (bend, stretch) = match corner % 4 {
            0 => (self.bend_m, 0.0),
            1 => (self.bend_m, self.stretch_m),
            2 => (0.0, self.stretch_m),
            _ => (0.0, 0.0),
        };
        for (i, (o, l0)) in out.iter_mut().zip(start).enumerate() {
            let beta = TAU * ((i % 3) as f64 + 1.0) / 3.0;
            let e = if i / 3 < bays / 2 { -stretch } else { stretch };
            *o = l0 + e - bend * (self.alpha - beta).cos();
        }
    }

    /// The loop from `start` that `limits` leave room for, toward `alpha`; None when the
    /// chain has no halves (one bay) or the start leaves no room.
    fn sized(start: &[f64], alpha: f64, limits: &ApproachLimits) -> Option<Self> {
        let room = start
            .iter()
            .map(|l| (l - limits.soft_min_m - CLEARANCE_M).min(limits.soft_max_m - CLEARANCE_M - l))
            .fold(f64::INFINITY, f64::min);
        // Corner 1 shortens a lower actuator by bend + stretch and lengthens an upper one
        // by stretch + bend/2: bend + stretch = room keeps both inside.
        (start.len() >= 6 && room > 0.0).then_some(Self {
            loops: 0,
            alpha,
            bend_m: BEND_SHARE * room,
            stretch_m: (1.0 - BEND_SHARE) * room,
        })
    }

    /// Runs one loop on `plant` (which stands at `start`); None when it leaves the
    /// workspace.
    fn swim_once(&self, plant: &mut Plant, start: &[f64], speed_m_per_s: f64) -> Option<()> {
        let mut corner = start.to_vec();
        for k in 0..4 {
            self.corner(start, k, &mut corner);
            let far = far_from(&corner, plant.lengths());
            plant.advance_to(far / speed_m_per_s, &corner).ok()?;
        }
        Some(())
    }
}

/// Stage 1's plan after as few swimming loops (at most `loops_max`) as it needs to dock:
/// the plan from the start as it stands, and, when the controller rehearsing it on its own
/// model does not dock, the plans from the structure turned by 1, 2, ... loops toward the
/// first goal's port, until one docks in rehearsal; the plan without loops when none does.
/// None when no plan stays inside the limits.
pub(super) fn plan_with_swim(
    rig: &Rig,
    scenario: &Scenario,
    start: &Plant,
    goals: &[ApproachGoal],
    limits: &ApproachLimits,
    loops_max: u32,
) -> Option<ApproachPlan> {
    let first = approach::plan(start, goals, limits)?;
    if loops_max == 0 || rehearse(rig, scenario, start, first) {
        return Some(first);
    }
    let goal = goals.first()?;
    let chain = start.chain();
    let aim = goal.port.centre - goal.standoff_m * goal.port.axis();
    // The aim's direction in the bays' frame: the actuator angles β_j are the body's.
    let toward = start.attitude().inverse() * (aim - chain.plane_origin(goal.plane));
    let Some(mut swim) = Swim::sized(start.lengths(), toward.y.atan2(toward.x), limits) else {
        return Some(first);
    };
    let speed = rig.commanded_speed_limit_m_per_s();
    let l0 = start.lengths().to_vec();
    let mut plant = start.clone();
    for k in 1..=loops_max {
        if swim.swim_once(&mut plant, &l0, speed).is_none() {
            break;
        }
        let Some(mut p) = approach::plan(&plant, goals, limits) else {
            continue;
        };
        // From where the loops leave the structure first (quick), then the whole run,
        // loops and all, as it will be executed: near the stroke limits stage 2 can end
        // otherwise after a step's difference in the corners.
        if rehearse(rig, scenario, &plant, p) {
            swim.loops = k;
            p.swim = Some(swim);
            if rehearse(rig, scenario, start, p) {
                return Some(p);
            }
        }
    }
    Some(first)
}

/// Whether the controller docks with `plan` from where `plant` stands, run on its own model
/// (as the offline run does, the model its own truth; from the start, exactly the offline
/// run): the test a candidate number of loops must pass.
fn rehearse(rig: &Rig, scenario: &Scenario, plant: &Plant, plan: ApproachPlan) -> bool {
    // On a thread of its own: a controller inside a controller's planning, each holding
    // its fixed-capacity model inline, outgrows a default 2 MiB thread stack unoptimised.
    std::thread::scope(|s| {
        std::thread::Builder::new()
            .name("stage-1 rehearsal".into())
            .stack_size(REHEARSAL_STACK_BYTES)
            .spawn_scoped(s, || rehearse_here(rig, scenario, plant, plan))
            .is_ok_and(|h| h.join().unwrap_or(false))
    })
}

/// The rehearsal thread's stack, bytes.
const REHEARSAL_STACK_BYTES: usize = 16 << 20;

fn rehearse_here(rig: &Rig, scenario: &Scenario, plant: &Plant, plan: ApproachPlan) -> bool {
    // Given its plan, the rehearsing controller must not plan (nor swim) again.
    let mut given = scenario.clone();
    given.approach = None;
    let model = rig.model();
    let (Ok(mut c), Ok(tracker)) = (
        Controller::new(rig, &given, plant.lengths()),
        Tracker::resume(
            &model,
            plant.lengths(),
            *plant.attitude(),
            *plant.centre_of_mass(),
        ),
    ) else {
        return false;
    };
    c.model = tracker;
    c.plan = Some(plan);
    c.stage = Stage::Approach;
    let mut plant = plant.clone();
    let period = rig.control.period_s;
    let mut next = plant.lengths().to_vec();
    loop {
        let Ok(cmd) = c.step_unmonitored(plant.lengths()) else {
            return false;
        };
        if let Some(outcome) = cmd.finished {
            return outcome == Outcome::Docked;
        }
        for (x, (l, r)) in next.iter_mut().zip(plant.lengths().iter().zip(&cmd.rates)) {
            *x = l + r * period;
        }
        if plant.advance_to(period, &next).is_err() {
            return false;
        }
    }
}
