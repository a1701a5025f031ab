//! The one step ahead (§V.C): while step k runs, where step k runs from and where step k+1
//! will start, from the lengths read back during step k.
//!
//! The drives are position-commanded: each step the actuator proxy integrates the approved
//! rates into commanded lengths and sends every axis to its commanded length on the
//! encoder's grid (its target). With the rig's speed margin
//! (`drive.speed_margin`), which the proxy's MOVE speeds use to make up a speed-up's ramps
//! ([`crate::rig::SpeedRule`]), a step's travel is done inside the step, so a step starts
//! with every drive at rest on the target of the step before. The read-back, though, comes
//! after the step's motion is released: the axes have already left their targets by a
//! few pulses, toward the new ones. Taking it as the step's start (the referral error) puts
//! the model a few micrometres off the truth on every step, and rounding to the encoder
//! grid another few.
//!
//! The actuator proxy already refers each reading back along the running command by the
//! time since the release (as if the axis had moved at the commanded rate from the
//! release on). A drive that starts from rest has not travelled that far yet: the state
//! reads short of where the axis really started, by at most `|l̇| τ + l̇²/2a` (τ the servo
//! lag, a the drive's acceleration: the reading falls behind while the drive is slower
//! than the command, that is for τ + |l̇|/a, and the drive catches up from then on),
//! whenever the read-back comes.
//!
//! [`StepAhead`] refers each read-back to the step's start: an axis read between its
//! previous target and its new one (a pulse of slack either way, and that bound on the
//! side it comes from) is taken to have started on its previous target, exactly; the next
//! step then starts on its new target. Farther behind, between where its last step started
//! and that step's target, the axis did not finish its last step (a step cut short by a
//! late host, a release the line held up): it starts where it was read, and the proxy's
//! MOVE (fast enough to cover target minus reading in a period) takes it to the new target.
//! An axis read anywhere else is off its targets (stuck, or a command the model did not see
//! executed): it starts where it was read, and the next step after this one's rates, as
//! the plain prediction has it.
//!
//! A MOVE ends one period after its release, so a step whose release came later than the
//! steps' usual lead (`ActuatorState.release_lead_s` above the floor of the last few) has
//! that share of its travel still to go at the next boundary: the prediction stops short by
//! it; and no MOVE goes faster than the drives' rated speed, so an axis catching up gets
//! at most a period of it. Nothing here allocates.

use crate::rig::Rig;
use crate::MAX_JOINTS;

/// An axis off its targets for this many steps in a row has commanded lengths the model
/// no longer knows (a command it did not see executed): they are taken again from the
/// read-back.
const RESYNC_STEPS: u8 = 2;

/// Steps whose leads make the floor a late release is measured against.
const LEAD_STEPS: usize = 8;

/// The usual lead of the releases: the least of the last few released steps'
/// (`ActuatorState.release_lead_s`), which a late release is measured against.
///
/// The model's start of a step is where the drives stand when the step before's MOVE has
/// run its period, that is one usual lead after the step's boundary: what the truth is
/// compared with (the launcher refers each truth to that instant with the same floor).
#[derive(Clone, Debug)]
pub struct LeadFloor {
    leads: [f64; LEAD_STEPS],
    next: usize,
}

impl Default for LeadFloor {
    fn default() -> Self {
        Self {
            leads: [f64::NAN; LEAD_STEPS],
            next: 0,
        }
    }
}

impl LeadFloor {
    /// Takes a released step's lead, s (ignored unless finite and ≥ 0); returns the floor
    /// with it (NaN before any).
    pub fn push(&mut self, lead_s: f64) -> f64 {
        if lead_s.is_finite() && lead_s >= 0.0 {
            self.leads[self.next] = lead_s;
            self.next = (self.next + 1) % LEAD_STEPS;
        }
        self.leads.iter().copied().fold(f64::NAN, f64::min)
    }
}

/// Where a step runs from and where the next one starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ahead {
    /// The lengths at the start of the running step, m (bay-major, `joints` of them).
    pub start: [f64; MAX_JOINTS],
    /// The lengths the next step starts from, m: what the controller plans it from.
    pub next: [f64; MAX_JOINTS],
    /// Number of axes in use.
    pub joints: usize,
    /// Axes whose read-back was referred to their previous target (the rest: read behind,
    /// taken as read).
    pub referred: usize,
}

/// The one-step-ahead bookkeeping (see the module's doc).
#[derive(Clone, Debug)]
pub struct StepAhead {
    joints: usize,
    period_s: f64,
    /// Length at encoder count 0 and one count, m.
    origin_m: f64,
    pulse_m: f64,
    /// The drives' servo lag, s, and acceleration, m/s².
    lag_s: f64,
    accel_m_per_s2: f64,
    /// The drives' rated speed, m/s.
    rated_m_per_s: f64,
    /// The drives' commanded lengths (unrounded), the approved rates integrated.
    commanded: [f64; MAX_JOINTS],
    /// Their targets of the step before, on the grid.
    target: [f64; MAX_JOINTS],
    /// Steps in a row each axis was read off its targets.
    off: [u8; MAX_JOINTS],
    /// Where each axis's running step started, m.
    last_start: [f64; MAX_JOINTS],
    /// The usual lead of the releases.
    leads: LeadFloor,
    started: bool,
}

impl StepAhead {
    /// For `rig`'s axes, control period and encoder grid.
    pub fn new(rig: &Rig) -> Self {
        Self {
            joints: rig.actuator_count(),
            period_s: rig.control.period_s,
            origin_m: rig.actuator.min_length_m,
            pulse_m: rig.metres_per_pulse(),
            lag_s: rig.drive.servo_lag_s,
            accel_m_per_s2: rig.drive.acceleration_m_per_s2,
            rated_m_per_s: rig.rated_actuator_speed_m_per_s(),
            commanded: [0.0; MAX_JOINTS],
            target: [0.0; MAX_JOINTS],
            off: [0; MAX_JOINTS],
            last_start: [0.0; MAX_JOINTS],
            leads: LeadFloor::default(),
            started: false,
        }
    }

    /// The share of a released step's travel left at the next boundary because its release
    /// came `lead_s` after its boundary, later than the recent steps' floor.
    fn late_share(&mut self, lead_s: f64) -> f64 {
        if !lead_s.is_finite() || lead_s < 0.0 {
            return 0.0;
        }
        let floor = self.leads.push(lead_s);
        ((lead_s - floor) / self.period_s).clamp(0.0, 1.0)
    }

    /// The length on the encoder grid nearest `length_m` (what a drive is sent to).
    fn on_grid(&self, length_m: f64) -> f64 {
        on_grid(self.origin_m, self.pulse_m, length_m)
    }

    /// Step k: `measured` read back after its motion was released `lead_s` after the
    /// step's boundary (drive time), `executing` the rates it runs (`None`: held, the
    /// drives stop where they stand). `None` for a wrong number of lengths.
    pub fn step(
        &mut self,
        measured: &[f64],
        executing: Option<&[f64]>,
        lead_s: f64,
    ) -> Option<Ahead> {
        let n = self.joints;
        if measured.len() != n || executing.is_some_and(|r| r.len() != n) {
            return None;
        }
        let late = if executing.is_some() {
            self.late_share(lead_s)
        } else {
            0.0
        };
        if !self.started {
            self.last_start[..n].copy_from_slice(measured);
            self.commanded[..n].copy_from_slice(measured);
            let (origin, pulse) = (self.origin_m, self.pulse_m);
            for (t, m) in self.target.iter_mut().zip(measured) {
                *t = on_grid(origin, pulse, *m);
            }
            self.started = true;
        }
        let mut out = Ahead {
            start: [0.0; MAX_JOINTS],
            next: [0.0; MAX_JOINTS],
            joints: n,
            referred: 0,
        };
        let slack = self.pulse_m * (1.0 + 1e-6);
        for i in 0..n {
            let m = measured[i];
            let rate = executing.map_or(0.0, |r| r[i]);
            // Held: the proxy restarts its commands from where the axis stands.
            let commanded = match executing {
                Some(_) => self.commanded[i] + rate * self.period_s,
                None => m,
            };
            let (before, after) = (self.target[i], self.on_grid(commanded));
            // The proxy's referral moves the reading back against the running rate.
            let referral = rate.abs() * self.lag_s + rate * rate / (2.0 * self.accel_m_per_s2);
            let (behind, ahead) = if rate >= 0.0 {
                (referral, 0.0)
            } else {
                (0.0, referral)
            };
            let on_the_way =
                m >= before.min(after) - slack - behind && m <= before.max(after) + slack + ahead;
            let from = self.last_start[i];
            let finishing = executing.is_some()
                && m >= from.min(before) - slack
                && m <= from.max(before) + slack;
            if on_the_way || finishing {
                out.start[i] = if on_the_way { before } else { m };
                let want = after - out.start[i];
                let travel = want.abs().min(self.rated_m_per_s * self.period_s) * (1.0 - late);
                out.next[i] = out.start[i] + travel.copysign(want);
                out.referred += 1;
                self.off[i] = 0;
                self.commanded[i] = commanded;
            } else {
                out.start[i] = m;
                out.next[i] = m + rate * self.period_s;
                self.off[i] = self.off[i].saturating_add(1);
                self.commanded[i] = if self.off[i] >= RESYNC_STEPS {
                    out.next[i]
                } else {
                    commanded
                };
            }
            self.target[i] = self.on_grid(self.commanded[i]);
            self.last_start[i] = out.start[i];
        }
        Some(out)
    }
}

/// The length on the grid of `pulse_m` from `origin_m` nearest `length_m`.
fn on_grid(origin_m: f64, pulse_m: f64, length_m: f64) -> f64 {
    origin_m + ((length_m - origin_m) / pulse_m).round() * pulse_m
}
