//! One whole bus cycle (12 axes loaded, released by one broadcast, read back) against the
//! emulator's honest line timing over a pseudo-terminal, at 115200 and 1,000,000 baud, as a
//! ratio to the minimum that the bytes on the wire and the required silences allow.
//!
//! Run: `cargo bench -p actuator_proxy --bench bus_cycle` (optionally `-- CYCLES`).
//!
//! Minimum of one cycle = (bytes of every frame) x (character time) + (frames) x (the
//! 3.5-character silence, 1.75 ms above 19200 baud). The processors' turnaround is not in
//! the minimum: it is the emulator's configured processing time (reported separately).

use actuator_proxy::config::ProxyConfig;
use actuator_proxy::proxy::ActuatorProxy;
use bus_protocol::line;
use bus_protocol::registers::{step_traffic, units_for};
use controller::rig::Rig;
use rig_emulator::config::EmulatorConfig;
use rig_emulator::emulator::PtyEmulator;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let k = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[k]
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
    let start: Vec<f64> = proxy.report().axes().iter().map(|a| a.length_m).collect();
    let mut targets = start.clone();
    let mut times = Vec::with_capacity(cycles);
    for k in 0..cycles + 5 {
        for (i, t) in targets.iter_mut().enumerate() {
            *t = start[i] + 1e-5 * ((k + i) % 7) as f64;
        }
        let r = proxy.step_lengths(&targets[..n]).expect("step");
        assert!(!r.has_fatal(), "{:?}", r.faults);
        if k >= 5 {
            times.push(r.bus_cycle_s);
        }
    }
    let stats = proxy.report().stats;
    assert_eq!(stats.retries, 0, "clean line expected: {stats:?}");
    drop(proxy);
    let _ = emu.shutdown();

    times.sort_by(f64::total_cmp);
    let timing = ecfg.bus.timing();
    let shape = step_traffic(units_for(n));
    let wire = timing.wire_s(shape.bytes);
    let silences = shape.frames as f64 * timing.t35_s;
    let minimum = wire + silences;
    let turnaround = 2.0 * units_for(n) as f64 * turnaround_s;
    let median = percentile(&times, 0.5);
    println!(
        "bus_cycle baud={baud:>7} turnaround={:.2}ms: {} bytes + {} silences -> minimum {:.2} ms (wire {:.2} + silences {:.2}); measured median {:.2} ms (p10 {:.2}, p90 {:.2}, n={}); ratio median/minimum = {:.3}; emulated turnaround share {:.2} ms",
        turnaround_s * 1e3,
        shape.bytes,
        shape.frames,
        minimum * 1e3,
        wire * 1e3,
        silences * 1e3,
        median * 1e3,
        percentile(&times, 0.1) * 1e3,
        percentile(&times, 0.9) * 1e3,
        times.len(),
        median / minimum,
        turnaround * 1e3,
    );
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
