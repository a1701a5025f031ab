//! One whole bus cycle (12 axes commanded, started together, read back) against the
//! emulator's honest line timing over a pseudo-terminal, at 115200 and 1,000,000 baud, as a
//! ratio to the minimum that the bytes on the wire and the required silences allow; the
//! proxy's cycle (map 1.2: one broadcast step table, one status read per processor) beside
//! the map 1.0 cycle it replaced (one acknowledged load per processor, a broadcast release,
//! one status read per processor), measured in the same run on the same line.
//!
//! Run: `cargo bench -p actuator_proxy --bench bus_cycle` (optionally `-- CYCLES`).
//!
//! Minimum of one cycle = (bytes of every frame) x (character time) + (frames) x (the
//! 3.5-character silence, 1.75 ms above 19200 baud). The processors' turnaround is not in
//! the minimum: it is the emulator's configured processing time (reported separately).

use actuator_proxy::config::ProxyConfig;
use actuator_proxy::proxy::ActuatorProxy;
use bus_protocol::line::{self, LineTiming};
use bus_protocol::registers::{
    holding, input, unit_id, units_for, AxisCommandBlock, Command, AXES_PER_UNIT,
};
use controller::rig::Rig;
use rig_emulator::config::EmulatorConfig;
use rig_emulator::emulator::PtyEmulator;
use std::time::Instant;

/// The frames of one cycle: request and reply bytes, frame count, replies (turnarounds).
struct Cycle {
    name: &'static str,
    bytes: usize,
    frames: usize,
    replies: usize,
}

const READ_REQ: usize = 8;
const READ_RESP: usize = 5 + 2 * input::STATUS_LEN as usize;

/// Map 1.0: per processor a 15-register load and its echo, one broadcast release, per
/// processor a status read and its reply.
fn two_phase_cycle(units: usize) -> Cycle {
    let load_req = 9 + 2 * usize::from(holding::BOTH_AXES_COMMAND_LEN);
    let load_resp = 8;
    let release = 8;
    Cycle {
        name: "map 1.0: load x6, release, read x6",
        bytes: units * (load_req + load_resp + READ_REQ + READ_RESP) + release,
        frames: units * 4 + 1,
        replies: 2 * units,
    }
}

/// Map 1.2: the step table (release + one slice per processor, split every 7 processors),
/// then per processor a status read and its reply.
fn step_table_cycle(units: usize) -> Cycle {
    let per = holding::STEP_SLICES_PER_FRAME;
    let slice = usize::from(holding::STEP_SLICE_LEN);
    let frames = units.div_ceil(per);
    let table_bytes = frames * 9 + 2 * (1 + units * slice);
    Cycle {
        name: "map 1.2: step table, read x6",
        bytes: table_bytes + units * (READ_REQ + READ_RESP),
        frames: frames + 2 * units,
        replies: units,
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let k = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[k]
}

fn report(cycle: &Cycle, timing: &LineTiming, baud: u32, turnaround_s: f64, times: &mut [f64]) {
    times.sort_by(f64::total_cmp);
    let wire = timing.wire_s(cycle.bytes);
    let silences = cycle.frames as f64 * timing.t35_s;
    let minimum = wire + silences;
    let median = percentile(times, 0.5);
    println!(
        "bus_cycle baud={baud:>7} turnaround={:.2}ms {:<36}: {} bytes + {} silences -> minimum {:.2} ms (wire {:.2} + silences {:.2}); measured median {:.2} ms (p10 {:.2}, p90 {:.2}, max {:.2}, n={}); ratio median/minimum = {:.3}; emulated turnaround share {:.2} ms",
        turnaround_s * 1e3,
        cycle.name,
        cycle.bytes,
        cycle.frames,
        minimum * 1e3,
        wire * 1e3,
        silences * 1e3,
        median * 1e3,
        percentile(times, 0.1) * 1e3,
        percentile(times, 0.9) * 1e3,
        times[times.len() - 1] * 1e3,
        times.len(),
        median / minimum,
        cycle.replies as f64 * turnaround_s * 1e3,
    );
}

fn bench(rig: &Rig, baud: u32, turnaround_s: f64, cycles: usize) {
    let mut ecfg = EmulatorConfig::default();
    ecfg.bus.baud = baud;
    ecfg.emulator.structure = false;
    ecfg.emulator.turnaround_s = turnaround_s;
    let emu = PtyEmulator::spawn(rig, &ecfg).expect("emulator on a pty");
    let mut pcfg = ProxyConfig::default();
    pcfg.bus.baud = baud;
    let port = line::open(&emu.slave_path, &pcfg.bus).expect("open pty");
    let mut proxy = ActuatorProxy::connect(port, rig, &pcfg).expect("connect");
    let n = rig.actuator_count();
    let units = units_for(n);
    let start: Vec<f64> = proxy.report().axes().iter().map(|a| a.length_m).collect();
    let mut targets = start.clone();
    let mut proxy_times = Vec::with_capacity(cycles);
    let mut old_times = Vec::with_capacity(cycles);
    for k in 0..cycles + 5 {
        for (i, t) in targets.iter_mut().enumerate() {
            *t = start[i] + 1e-5 * ((k + i) % 7) as f64;
        }
        // The proxy's step (map 1.2).
        let r = proxy.step_lengths(&targets[..n]).expect("step");
        assert!(!r.has_fatal(), "{:?}", r.faults);
        let cycle_s = r.bus_cycle_s;
        // The map 1.0 cycle on the same line, the same targets: the baseline.
        let seq = 30_000 + k as u16;
        let m = proxy.master();
        let t0 = Instant::now();
        for u in 0..units {
            let mut blocks = [AxisCommandBlock::default(); AXES_PER_UNIT];
            for (a, b) in blocks.iter_mut().enumerate() {
                let pulses = pulses_of(rig, targets[u * AXES_PER_UNIT + a]);
                *b = AxisCommandBlock {
                    command: Command::Move.code(),
                    seq,
                    target_pulses: pulses,
                    speed: 9000,
                    accel: 167,
                    decel: 167,
                };
            }
            m.load(unit_id(u), &blocks).expect("load");
        }
        m.release_all(seq).expect("release");
        for u in 0..units {
            let s = m.read_status(unit_id(u)).expect("read");
            assert_eq!(s.release_seq, seq);
        }
        let old_s = t0.elapsed().as_secs_f64();
        if k >= 5 {
            proxy_times.push(cycle_s);
            old_times.push(old_s);
        }
    }
    // A clean line: a retry is the host stalling the emulator past the response timeout
    // (counted, the cycle kept in the figures).
    let stats = *proxy.master().stats();
    println!(
        "bus_cycle baud={baud:>7} turnaround={:.2}ms: {} retries in {} transactions (both cycles)",
        turnaround_s * 1e3,
        stats.retries,
        stats.transactions
    );
    drop(proxy);
    let _ = emu.shutdown();
    let timing = ecfg.bus.timing();
    report(
        &two_phase_cycle(units),
        &timing,
        baud,
        turnaround_s,
        &mut old_times,
    );
    report(
        &step_table_cycle(units),
        &timing,
        baud,
        turnaround_s,
        &mut proxy_times,
    );
}

/// Encoder count of a length, as the proxy computes it.
fn pulses_of(rig: &Rig, length_m: f64) -> i32 {
    ((length_m - rig.actuator.min_length_m) / rig.metres_per_pulse()).round() as i32
}

fn main() {
    // `cargo bench` passes `--bench`; a bare number sets the cycle count.
    let cycles = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<usize>().ok())
        .unwrap_or(60)
        .max(5);
    let rig = Rig::paper_default();
    for baud in [115_200, 1_000_000] {
        bench(
            &rig,
            baud,
            EmulatorConfig::default().emulator.turnaround_s,
            cycles,
        );
        bench(&rig, baud, 0.0, cycles);
    }
}
