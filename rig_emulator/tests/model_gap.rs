//! The controller's model against the truth with the emulated drives, without IPC or a
//! serial line: the docking run of the trio replayed in one process, step for step. Each
//! step the drives are given the actuator proxy's MOVE (target, speed, ramps), released,
//! read back a little later (encoder counts), and the simulator's one-step-ahead
//! prediction plans the next step from the count; the structure's truth integrates the
//! drives' real motion as the emulator does. Turning the drives' effects on one at a time
//! measures each share of the model-vs-truth gap: the integrator, the encoder's
//! quantization, the drives' ramps and lag inside a step (sampling once per step), and the
//! read-back's referral to the step's start. `GAP_SCENARIO=dual-docking` (say) replays another
//! shipped scenario for its table (`--nocapture`); the shares' checks are the docking run's.

use bus_protocol::registers::{AxisCommandBlock, Command, SPEED_SCALE};
use controller::control::ahead::StepAhead;
use controller::control::Controller;
use controller::judge::{actuator_lengths, PlanePose};
use controller::model::plant::Plant;
use controller::rig::{Rig, SpeedRule};
use controller::scenario::Scenario;
use nalgebra::Vector3;
use rig_emulator::motor::{Axis, AxisParams};

/// How the structure's truth is advanced between samples, as the emulator does
/// (`emulator.structure_update_s`).
const STRUCTURE_UPDATE_S: f64 = 0.02;

/// What the replay includes.
#[derive(Clone, Copy, Debug)]
struct Replay {
    /// The emulated drives (trapezoidal generator, servo lag, the proxy's speed rule);
    /// else every actuator runs its commanded rate exactly for the period.
    drives: bool,
    /// The controller sees encoder counts; else the true lengths.
    quantized: bool,
    /// The read-back comes this long after the release (emulated time), s.
    read_delay_s: f64,
    /// The rig's speed margin (None: the rig file's).
    speed_margin: Option<f64>,
    /// The simulator refers the read-back to the step's start ([`StepAhead`]).
    referred: bool,
    /// One step in this many lasts from 40 % to 200 % of the period (a loaded host
    /// releases it late or early); 0: every step lasts the period.
    jitter_every: u64,
    /// One step in this many is released `HELD_RELEASE_S` after its boundary (a line that
    /// held the broadcast up), its boundaries where they were; 0: none.
    held_every: u64,
    /// The simulator is told each step's lead (`ActuatorState.release_lead_s`).
    lead_known: bool,
    /// One step in this many is held by the proxy (its command came too late: no release,
    /// the drives stand, the proxy's commands restart from the read-back); 0: none.
    stood_every: u64,
}

/// How late a held-up release comes, s of drive time (50 ms at the launcher's time scale).
const HELD_RELEASE_S: f64 = 0.175;

/// What a replay measured.
#[derive(Debug, Default)]
struct Gaps {
    /// Largest docking-plane gap, model at the lengths it planned from (one step ahead)
    /// against the truth at that step's start, m.
    predicted_m: f64,
    /// The same, the model taken to the step's start as the simulator knows it (the
    /// read-back, referred to the start or not), m.
    measured_m: f64,
    /// The gap at the end, the drives at rest, m.
    final_m: f64,
    /// The truth's final error, m and rad.
    truth_m: f64,
    truth_rad: f64,
    /// Largest |true length at the step start − read-back|, m.
    referral_m: f64,
    /// Largest true travel over a step per period, m/s.
    fastest_m_per_s: f64,
    /// Simulated time to the end, s.
    time_s: f64,
    docked: bool,
}

/// The axes and what the actuator proxy keeps for them.
struct Drives {
    axes: Vec<Axis>,
    commanded_m: Vec<f64>,
    target: Vec<i32>,
    last_read: Vec<i32>,
    /// Each axis's last MOVE speed, pulses/s (0: it stood).
    last_pps: Vec<f64>,
    rule: SpeedRule,
    ramp: u16,
    max_pps: f64,
    period_s: f64,
    seq: u16,
}

impl Drives {
    fn new(rig: &Rig, length_m: f64) -> Self {
        let p = AxisParams::from_rig(rig, rig.drive.servo_lag_s, 2.4e-5);
        let n = rig.actuator_count();
        let axes: Vec<Axis> = (0..n).map(|_| Axis::new(p, length_m)).collect();
        let counts: Vec<i32> = axes.iter().map(Axis::encoder).collect();
        Drives {
            commanded_m: counts.iter().map(|c| p.length_of(f64::from(*c))).collect(),
            target: counts.clone(),
            last_read: counts,
            last_pps: vec![0.0; n],
            rule: rig.speed_rule(),
            axes,
            ramp: (rig.drive.acceleration_m_per_s2 / p.metres_per_pulse).round() as u16,
            max_pps: p.max_speed_pulses_per_s,
            period_s: rig.control.period_s,
            seq: 0,
        }
    }

    /// The proxy's step: targets integrate the rates, each MOVE's speed is the rig's
    /// [`SpeedRule`] for the larger of the target's step and its distance from the last
    /// read-back (`actuator_proxy`'s `speed_for`), the ramps the rig's; then one release.
    fn release(&mut self, rates: &[f64]) {
        self.seq = self.seq.wrapping_add(1).max(1);
        for (i, a) in self.axes.iter_mut().enumerate() {
            self.commanded_m[i] += rates[i] * self.period_s;
            let t = a.params().pulses_of(self.commanded_m[i]).round() as i32;
            let step = f64::from(t - self.target[i]).abs();
            let behind = f64::from(t - self.last_read[i]).abs();
            let mpp = a.params().metres_per_pulse;
            let pps = (self
                .rule
                .speed_m_per_s(step.max(behind) * mpp, self.last_pps[i] * mpp)
                / mpp)
                .clamp(1.0, self.max_pps);
            self.last_pps[i] = pps;
            a.command(&AxisCommandBlock {
                command: Command::Move.code(),
                seq: self.seq,
                target_pulses: t,
                speed: (pps * SPEED_SCALE).floor().clamp(1.0, 65_535.0) as u16,
                accel: self.ramp,
                decel: self.ramp,
            });
            a.release(self.seq);
            self.target[i] = t;
        }
    }

    /// The proxy's held step: nothing released, its commands restart from where the axes
    /// stand (`actuator_proxy`'s `hold_step`).
    fn hold(&mut self) {
        let counts = self.read();
        for (i, c) in counts.iter().enumerate() {
            self.target[i] = *c;
            self.last_pps[i] = 0.0;
            self.commanded_m[i] = self.axes[i].params().length_of(f64::from(*c));
        }
    }

    fn read(&mut self) -> Vec<i32> {
        self.last_read = self.axes.iter().map(Axis::encoder).collect();
        self.last_read.clone()
    }
}

/// The docking plane's pose, and the actuator lengths, of the truth.
fn truth_of(plant: &Plant, bays: usize) -> (PlanePose, Vec<f64>) {
    (
        PlanePose::from_nodes(plant.nodes(), bays),
        actuator_lengths(plant.nodes(), bays),
    )
}

/// How long step k really lasts: the period, or (one in `every`) from 0.4 to 2 periods on
/// a fixed pseudo-random pattern.
fn step_length(k: u64, every: u64, period: f64) -> f64 {
    if every == 0 || k % every != 3 {
        return period;
    }
    let u = ((k.wrapping_mul(2_654_435_761) >> 7) % 1000) as f64 / 1000.0;
    period * (0.4 + 1.6 * u)
}

fn replay(opts: Replay) -> Gaps {
    let mut rig = Rig::paper_default();
    if let Some(m) = opts.speed_margin {
        rig.drive.speed_margin = m;
    }
    let scenario = Scenario::load(
        &std::env::var("GAP_SCENARIO").unwrap_or_else(|_| "docking".into()),
        &rig,
    )
    .unwrap();
    let port = scenario.docking_port.unwrap().port();
    let (n, period) = (rig.bays, rig.control.period_s);
    let joints = rig.actuator_count();
    let mut drives = Drives::new(&rig, scenario.start_length_m);
    let p = *drives.axes[0].params();
    let true_lengths =
        |d: &Drives| -> Vec<f64> { d.axes.iter().map(Axis::true_length_m).collect() };
    let start = true_lengths(&drives);
    let mut plant = Plant::new(&rig.model(), &start).unwrap();
    let mut ideal = start.clone();
    let mut controller: Option<Controller> = None;
    let mut ahead = StepAhead::new(&rig);
    let mut rates = vec![0.0; joints];
    let mut planned_at: Option<(Vector3<f64>, Vector3<f64>)> = None;
    let mut gaps = Gaps::default();
    let mut last_true: Option<Vec<f64>> = None;
    for k in 0..4000u64 {
        // The step's start: the truth, then this step's motion released.
        let (real, real_lengths) = truth_of(&plant, n);
        if let Some((c, nrm)) = planned_at {
            gaps.predicted_m = gaps.predicted_m.max((c - real.centroid).norm());
            let _ = nrm;
        }
        if let Some(last) = &last_true {
            let travel = real_lengths
                .iter()
                .zip(last)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            gaps.fastest_m_per_s = gaps.fastest_m_per_s.max(travel / period);
        }
        last_true = Some(real_lengths.clone());
        let held = opts.held_every > 0 && k % opts.held_every == 5;
        let lead = if held { HELD_RELEASE_S } else { 0.0 };
        let stood = opts.stood_every > 0 && k % opts.stood_every == 7;
        if stood {
            rates.fill(0.0);
        }
        // Motion until the read-back.
        let advance = |plant: &mut Plant, drives: &mut Drives, ideal: &mut Vec<f64>, dt: f64| {
            let mut left = dt;
            while left > 1e-12 {
                let h = left.min(STRUCTURE_UPDATE_S);
                let next = if opts.drives {
                    for a in &mut drives.axes {
                        a.advance(h);
                    }
                    true_lengths(drives)
                } else {
                    for (l, r) in ideal.iter_mut().zip(&rates) {
                        *l += r * h;
                    }
                    ideal.clone()
                };
                plant.advance_to(h, &next).unwrap();
                left -= h;
            }
        };
        // The step before's MOVEs run on until the release.
        advance(&mut plant, &mut drives, &mut ideal, lead);
        if opts.drives && stood {
            drives.hold();
        } else if opts.drives {
            drives.release(&rates);
        }
        advance(&mut plant, &mut drives, &mut ideal, opts.read_delay_s);
        // The proxy refers each reading back along the running command by the time since
        // the release (`actuator_proxy::trio`).
        let measured: Vec<f64> = if opts.drives && opts.quantized {
            drives
                .read()
                .iter()
                .zip(&rates)
                .map(|(c, r)| p.length_of(f64::from(*c)) - r * opts.read_delay_s)
                .collect()
        } else if opts.quantized {
            plant
                .lengths()
                .iter()
                .map(|l| p.length_of(p.pulses_of(*l).round()))
                .collect()
        } else {
            if opts.drives {
                drives.read();
            }
            plant.lengths().to_vec()
        };
        for (a, b) in real_lengths.iter().zip(&measured) {
            gaps.referral_m = gaps.referral_m.max((a - b).abs());
        }
        // The simulator: the next step's start predicted from the read-back (referred to
        // the step's start, or plainly: measured plus this step's rates).
        let executing = (k > 0 && !stood).then_some(&rates[..]);
        let (start, predicted): (Vec<f64>, Vec<f64>) = if opts.referred {
            let told = if opts.lead_known { lead } else { 0.0 };
            let a = ahead.step(&measured, executing, told).unwrap();
            (a.start[..joints].to_vec(), a.next[..joints].to_vec())
        } else {
            let next = measured.iter().zip(&rates).map(|(m, r)| m + r * period);
            (measured.clone(), next.collect())
        };
        let c =
            controller.get_or_insert_with(|| Controller::new(&rig, &scenario, &predicted).unwrap());
        let cmd = c.step(&predicted).unwrap();
        if k > 0 {
            let (centroid, _) = c.model().plane_near(n, &start).unwrap();
            let g = (centroid - real.centroid).norm();
            gaps.measured_m = gaps.measured_m.max(g);
        }
        let chain = c.model().chain();
        planned_at = Some((*chain.plane_origin(n), chain.outward_normal(n)));
        if let Some(o) = cmd.finished {
            gaps.docked = o.is_success();
            gaps.time_s = k as f64 * period;
            break;
        }
        advance(
            &mut plant,
            &mut drives,
            &mut ideal,
            step_length(k, opts.jitter_every, period) - opts.read_delay_s - lead,
        );
        rates.copy_from_slice(&cmd.rates[..joints]);
    }
    // Let the drives come to rest, then the final comparison.
    rates.fill(0.0);
    for _ in 0..8 {
        if opts.drives {
            drives.release(&rates);
        }
        let mut left = period;
        while left > 1e-12 {
            let h = left.min(STRUCTURE_UPDATE_S);
            for a in &mut drives.axes {
                a.advance(h);
            }
            let next = if opts.drives {
                true_lengths(&drives)
            } else {
                ideal.clone()
            };
            plant.advance_to(h, &next).unwrap();
            left -= h;
        }
    }
    let c = controller.unwrap();
    let real = PlanePose::from_nodes(plant.nodes(), n);
    let (centroid, _) = c.model().plane_near(n, plant.lengths()).unwrap();
    gaps.final_m = (centroid - real.centroid).norm();
    let e = real.errors(&port);
    (gaps.truth_m, gaps.truth_rad) = (e.position_m, e.angle_rad);
    gaps
}

fn show(name: &str, g: &Gaps) {
    eprintln!(
        "{name:<52} gap: predicted {:7.4} mm, measured {:7.4} mm, final {:7.4} mm; \
         read-back {:5.1} um; truth {:.3} mm {:.4} deg; fastest {:.4} mm/s; {:.0} s{}",
        g.predicted_m * 1e3,
        g.measured_m * 1e3,
        g.final_m * 1e3,
        g.referral_m * 1e6,
        g.truth_m * 1e3,
        g.truth_rad.to_degrees(),
        g.fastest_m_per_s * 1e3,
        g.time_s,
        if g.docked { "" } else { " NOT DOCKED" }
    );
}

/// The shares of the gap, one effect added at a time, then what closes them: the table is
/// printed (`--nocapture`), and each share is checked to be there and then gone.
#[test]
fn gap_budget() {
    let plain = Replay {
        drives: false,
        quantized: false,
        read_delay_s: 0.0,
        speed_margin: Some(0.0),
        referred: false,
        jitter_every: 0,
        held_every: 0,
        lead_known: true,
        stood_every: 0,
    };
    let quantized = Replay {
        quantized: true,
        ..plain
    };
    let drives = Replay {
        drives: true,
        ..quantized
    };
    let late = Replay {
        read_delay_s: 0.025,
        ..drives
    };
    let margin = Replay {
        speed_margin: None,
        ..late
    };
    let shipped = Replay {
        referred: true,
        ..margin
    };
    let slow_bus = Replay {
        read_delay_s: 0.06,
        ..shipped
    };
    let loaded = Replay {
        jitter_every: 10,
        ..shipped
    };
    let held = Replay {
        held_every: 10,
        ..shipped
    };
    let stood = Replay {
        stood_every: 40,
        ..shipped
    };
    let held_blind = Replay {
        lead_known: false,
        ..held
    };
    let run = |name: &str, opts: Replay| {
        let g = replay(opts);
        show(name, &g);
        assert!(g.docked, "{name}: not docked");
        g
    };
    let a = run("integrator only (exact rates and lengths)", plain);
    let b = run("+ encoder quantization", quantized);
    let c = run("+ drives (ramps, servo lag, proxy speeds)", drives);
    let d = run("+ read-back 25 ms after the release", late);
    let e = run("+ the rig's speed margin", margin);
    let f = run("+ read-back referred to the step start", shipped);
    let g = run("  the same, read-back 60 ms late", slow_bus);
    let h = run(
        "  the same, 1 step in 10 from 0.4 to 2 periods long",
        loaded,
    );
    let i = run("  the same, 1 release in 10 held up 0.175 s", held);
    let j = run("  the same, the simulator not told the lead", held_blind);
    let k = run("  the same, 1 step in 40 held by the proxy", stood);
    // The integrator is far below a micrometre; the encoder's rounding makes ~25 um at the
    // plane; the drives' lag behind the commanded lengths at a step's start puts the
    // prediction ~0.2 mm off; a late read-back adds its motion to the measured start.
    assert!(a.measured_m < 3e-6 && a.final_m < 1e-6, "{a:?}");
    assert!(b.measured_m > 1e-5, "{b:?}");
    assert!(c.predicted_m > 0.1e-3, "{c:?}");
    assert!(d.measured_m > 1.5 * c.measured_m, "{d:?} vs {c:?}");
    // None of it accumulates: at rest at the end the model is within a few micrometres.
    for x in [&a, &b, &c, &d, &e, &f, &g, &h, &i, &j, &k] {
        assert!(x.final_m < 5e-6, "{x:?}");
    }
    // The margin and the referral close it: a few hundredths of a millimetre at every
    // step's start, twice that when one step in ten is cut short or held long.
    assert!(e.measured_m < d.measured_m, "{e:?} vs {d:?}");
    for x in [&f, &g] {
        assert!(x.measured_m < 0.05e-3 && x.predicted_m < 0.05e-3, "{x:?}");
    }
    assert!(h.measured_m < 0.15e-3, "{h:?}");
    // A release the line held up: told its lead, the prediction stops short of the targets
    // by the travel left at the next boundary, and the catch-up after it at the rated
    // speed; not told, it is off by that travel. What stays is the catch-up's ramps (and
    // the measured start of the step after, within the referral's lag allowance of a
    // target it has not quite reached): as when a step is cut short.
    assert!(i.predicted_m < 0.1e-3 && i.measured_m < 0.15e-3, "{i:?}");
    assert!(j.predicted_m > 4.0 * i.predicted_m, "{j:?} vs {i:?}");
    // A step the proxy held: the drives stood, and the first step after it starts from
    // rest; its MOVE makes up the ramps (the speed rule), so it ends on its targets as any
    // step does (at the average speed it ended 27 µm short: 0.11 mm at the plane).
    assert!(k.measured_m < 0.05e-3 && k.predicted_m < 0.05e-3, "{k:?}");
    for x in [&f, &g, &h, &i, &k] {
        assert!(
            x.truth_m <= 0.5e-3 && x.truth_rad <= 0.05f64.to_radians(),
            "{x:?}"
        );
    }
    let rated = Rig::paper_default().rated_actuator_speed_m_per_s();
    for x in [&a, &b, &c, &d, &e, &f, &g, &h, &k] {
        assert!(x.fastest_m_per_s <= rated * 1.01, "{x:?}");
    }
}
