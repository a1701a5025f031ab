//! Interoperability with an independent Modbus implementation (pymodbus, installed from
//! tests/requirements.txt): its RTU client drives the emulator through the documented map,
//! and the proxy drives a pymodbus RTU server that implements the documented map. The Python
//! processes are killed when a test ends, pass or fail.

mod common;

use actuator_proxy::error::StartError;
use actuator_proxy::proxy::{ActuatorProxy, Fault};
use bus_protocol::line;
use common::*;
use std::time::Duration;
use test_support::ChildGuard;

#[test]
fn pymodbus_client_reads_and_drives_the_emulator() {
    let emu = spawn(&emu_config(115_200));
    let start = emu.handle.truth().encoders;
    let mut py = spawn_python("client_drives_emulator.py", &["--port", &emu.slave_path]);
    let ok = py
        .expect_line(Duration::from_secs(60), |l| {
            l.contains("client_drives_emulator: OK") || l.contains("FAIL")
        })
        .ok();
    let status = py.wait_timeout(Duration::from_secs(10));
    let line = ok.unwrap_or_else(|| panic!("the pymodbus client said nothing; exit {status:?}"));
    assert!(line.contains(": OK"), "{line}");
    assert!(status.is_some_and(|s| s.success()), "{status:?}");
    // What it did is what the emulator's axes did.
    let end = emu.handle.truth().encoders;
    assert_eq!(end[0], start[0] + 100, "unit 1 axis 0");
    assert_eq!(end[5], start[5] - 50, "unit 3 axis 1");
    assert_eq!(end[2], start[2] + 40, "unit 2 axis 0 (step table)");
    assert_eq!(end[11], start[11] - 30, "unit 6 axis 1 (step table)");
    for i in [1, 3, 4, 6, 7, 8, 9, 10] {
        assert_eq!(end[i], start[i], "actuator {i} moved");
    }
    let log = emu.handle.log();
    assert!(log.broadcasts >= 2);
    assert!(log.releases.iter().any(|r| r.seq == 7 && r.broadcast));
    // The step table started exactly its two axes, in one broadcast frame.
    let table: Vec<_> = log.releases.iter().filter(|r| r.seq == 8).collect();
    assert_eq!(table.len(), 1, "{table:?}");
    assert!(
        table[0].broadcast && table[0].started == [2, 11],
        "{table:?}"
    );
    assert_eq!(log.frames_bad, 0, "{log:?}");
}

fn pymodbus_server(extra: &[&str]) -> (PtyBridge, ChildGuard) {
    let bridge = PtyBridge::new(&Default::default());
    let mut args = vec!["--port", bridge.a_path.as_str()];
    args.extend_from_slice(extra);
    let py = spawn_python("map_server.py", &args);
    py.expect_line(Duration::from_secs(60), |l| l.contains("READY"))
        .unwrap_or_else(|e| panic!("the pymodbus server did not start: {e}"));
    (bridge, py)
}

/// The proxy's settings against Python: an interoperability test, not a timing test, so
/// replies may take seconds on a loaded machine (asyncio behind other test processes), and
/// the processors' watchdog must outlast such a stall. pymodbus's RTU framer takes one
/// frame per read and drops what follows it in the same read: a request that reaches it
/// together with the broadcast before it (no reply paces the two) is lost. A long pause
/// after each broadcast makes that rare; the master's retry recovers it when it happens.
fn python_peer_config() -> actuator_proxy::config::ProxyConfig {
    let mut cfg = proxy_config(115_200);
    cfg.master.response_timeout_s = 5.0;
    cfg.master.broadcast_turnaround_s = 0.05;
    cfg.master.watchdog_s = Some(60.0);
    cfg
}

#[test]
fn proxy_drives_a_pymodbus_server() {
    let (bridge, _py) = pymodbus_server(&[]);
    let cfg = python_peer_config();
    let port = line::open(&bridge.b_path, &cfg.bus).unwrap();
    let mut proxy =
        ActuatorProxy::connect(port, &rig(), &cfg).expect("identifies 6 pymodbus processors");
    assert_eq!(proxy.processors().count(), 6);
    assert!(proxy.processors().all(|p| p.identity.firmware == 7));
    let mut released = 0;
    // 3 s at the rig's 0.25 s period: 12 steps when Python keeps up, fewer (each late) when
    // the machine is loaded; every one released without a fault.
    let steps = drive(&mut proxy, 3.0, 30.0, sine_lengths, |r| {
        let unrecovered: Vec<_> = r
            .faults
            .iter()
            .filter(|f| !matches!(f, Fault::BusRecovered { .. }))
            .collect();
        assert!(unrecovered.is_empty(), "{:?}", r.faults);
        released += usize::from(r.released);
    })
    .unwrap_or_else(|r| panic!("fatal fault: {:?}", r.faults));
    assert_eq!(released, steps);
    assert!(steps >= 4, "{steps} steps");
    let r = proxy.read_back();
    for (i, a) in r.axes().iter().enumerate() {
        assert_eq!(a.position_pulses, a.target_pulses, "actuator {i}");
    }
    // Hold goes through the broadcast and every processor.
    let r = proxy.hold();
    assert!(r.holding);
}

#[test]
fn proxy_refuses_a_processor_with_another_map_version() {
    // Another major version; 1.0, which has no step table; 1.1, which has no release age.
    for (version, name) in [
        ("0x0200", "register map 2.0"),
        ("0x0100", "register map 1.0"),
        ("0x0101", "register map 1.1"),
    ] {
        let (bridge, _py) = pymodbus_server(&["--map-version", version]);
        let cfg = python_peer_config();
        let port = line::open(&bridge.b_path, &cfg.bus).unwrap();
        match ActuatorProxy::connect(port, &rig(), &cfg) {
            Ok(_) => panic!("connected to an incompatible map {version}"),
            Err(e @ StartError::ProcessorIncompatible { unit: 1, .. }) => {
                let m = e.to_string();
                assert!(m.contains(name) && m.contains("1.2"), "{m}");
            }
            Err(e) => panic!("unexpected error: {e}"),
        }
    }
}
