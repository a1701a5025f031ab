//! Random bytes, truncated frames, wrong unit ids and adversarial frames with valid CRCs
//! thrown at both parsers (the processors' and the master's): no panic, no frame with a bad
//! CRC accepted, framing recovered afterwards.

mod common;

use actuator_proxy::master::BusMaster;
use bus_protocol::line;
use bus_protocol::registers::{input, unit_id};
use bus_protocol::rtu::{self, FrameVec, ReplyScan, ReplyShape};
use common::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rig_emulator::motor::{Axis, AxisParams};
use rig_emulator::slave::{ControlProcessor, Handled};
use rmodbus::client::ModbusRequest;
use rmodbus::ModbusProto;
use std::io::{Read, Write};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const MODBUS: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_MODBUS);

/// Appends a valid CRC (test-only: to craft frames that pass the CRC but are otherwise wrong).
fn sign(payload: &[u8]) -> Vec<u8> {
    let mut v = payload.to_vec();
    v.extend_from_slice(&MODBUS.checksum(payload).to_le_bytes());
    v
}

fn processor(unit: u8) -> ControlProcessor {
    let p = AxisParams::from_rig(&rig(), 0.02, 2.4e-5);
    ControlProcessor::new(unit, 500, [Axis::new(p, 0.5), Axis::new(p, 0.55)])
}

fn snapshot(p: &ControlProcessor) -> String {
    let mut q = p.clone();
    q.last_effects = Default::default();
    format!("{q:?}")
}

fn random_request(rng: &mut StdRng) -> FrameVec {
    let unit = rng.random_range(0..8u8);
    let mut req = ModbusRequest::new(unit, ModbusProto::Rtu);
    let mut v = FrameVec::new();
    // Identity and status, the command blocks, the step table (map 1.1) and past its end.
    let reg = match rng.random_range(0..3) {
        0 => rng.random_range(0..0x30),
        1 => rng.random_range(0x100..0x112),
        _ => rng.random_range(0x1f0..0x390),
    };
    let r = match rng.random_range(0..6) {
        0 => req.generate_get_inputs(reg, rng.random_range(0..130), &mut v),
        1 => req.generate_get_holdings(reg, rng.random_range(0..130), &mut v),
        2 => req.generate_set_holding(reg, rng.random(), &mut v),
        3 => {
            let n = rng.random_range(1..20);
            let vals: Vec<u16> = (0..n).map(|_| rng.random()).collect();
            req.generate_set_holdings_bulk(reg, &vals, &mut v)
        }
        4 => req.generate_get_coils(reg, rng.random_range(1..20), &mut v),
        _ => req.generate_set_coil(reg, 1u8, &mut v),
    };
    r.unwrap();
    v
}

#[test]
fn processor_parser_survives_random_bytes() {
    let mut rng = StdRng::seed_from_u64(1);
    let mut p = processor(3);
    let mut resp = FrameVec::new();
    let mut replies = 0;
    for _ in 0..200_000 {
        let n = rng.random_range(0..300);
        let mut buf = vec![0u8; n];
        rng.fill(&mut buf[..]);
        if n > 0 && rng.random_bool(0.5) {
            buf[0] = 3; // addressed to it
        }
        let h = p.handle(&buf, 0.0, &mut resp);
        if matches!(h, Handled::Reply | Handled::Broadcast) {
            assert!(
                rtu::crc_ok(&buf),
                "acted on a frame with a bad CRC: {buf:02x?}"
            );
            replies += 1;
        }
        let _ = rtu::find_request(&buf);
    }
    assert!(replies < 10, "{replies} random frames accepted");
}

#[test]
fn every_corrupted_request_is_rejected_and_changes_nothing() {
    let mut rng = StdRng::seed_from_u64(2);
    let mut p = processor(2);
    let mut resp = FrameVec::new();
    let mut handled = 0;
    for _ in 0..20_000 {
        let f = random_request(&mut rng);
        // The clean frame is processed normally (or answered with an exception).
        let h = p.handle(&f, 0.0, &mut resp);
        if h == Handled::Reply {
            assert!(rtu::crc_ok(&resp), "reply with a bad CRC");
            handled += 1;
        }
        // One to three flipped bits: CRC-16 catches them all.
        let mut g = f.clone();
        for _ in 0..rng.random_range(1..=3) {
            let bit = rng.random_range(0..g.len() * 8);
            g[bit / 8] ^= 1 << (bit % 8);
        }
        if g == f {
            continue;
        }
        let before = snapshot(&p);
        let h = p.handle(&g, 0.0, &mut resp);
        assert!(
            matches!(h, Handled::Rejected | Handled::Ignored),
            "corrupted frame {g:02x?} (from {f:02x?}) was {h:?}"
        );
        assert_eq!(
            before,
            snapshot(&p),
            "a corrupted frame changed the processor"
        );
        // Truncated frames are rejected too.
        let cut = rng.random_range(0..f.len());
        let h = p.handle(&f[..cut], 0.0, &mut resp);
        assert!(matches!(h, Handled::Rejected | Handled::Ignored));
    }
    assert!(handled > 1000);
}

#[test]
fn valid_crc_frames_with_absurd_contents_do_not_panic() {
    let mut rng = StdRng::seed_from_u64(3);
    let mut p = processor(1);
    let mut resp = FrameVec::new();
    for _ in 0..100_000 {
        let n = rng.random_range(3..255);
        let mut payload = vec![0u8; n];
        rng.fill(&mut payload[..]);
        payload[0] = if rng.random_bool(0.8) { 1 } else { 0 };
        if rng.random_bool(0.7) {
            payload[1] = [3u8, 4, 6, 16, 1, 2, 5, 15, 0x17, 0x2b][rng.random_range(0..10)];
        }
        if payload.len() > 6 && rng.random_bool(0.5) {
            payload[6] = rng.random_range(240..=255);
        }
        let f = sign(&payload);
        assert!(rtu::crc_ok(&f));
        match p.handle(&f, 0.0, &mut resp) {
            Handled::Reply => {
                assert!(rtu::crc_ok(&resp));
                assert_eq!(resp[0], 1);
            }
            Handled::Broadcast => assert_eq!(f[0], 0),
            _ => {}
        }
        let _ = rtu::find_request(&f);
    }
}

#[test]
fn reply_scanner_survives_random_bytes() {
    let mut rng = StdRng::seed_from_u64(4);
    let shape = ReplyShape {
        unit: 2,
        function: 4,
        len: 5 + 2 * 24,
    };
    for _ in 0..100_000 {
        let n = rng.random_range(0..512);
        let mut buf = vec![0u8; n];
        rng.fill(&mut buf[..]);
        match rtu::find_reply(&buf, shape).0 {
            ReplyScan::Reply { start, len } => assert!(rtu::crc_ok(&buf[start..start + len])),
            ReplyScan::Exception { start, .. } => assert!(rtu::crc_ok(&buf[start..start + 5])),
            _ => {}
        }
    }
}

/// How the fake processor answers a request.
#[derive(Clone, Copy, Debug)]
enum Answer {
    Correct,
    RandomBytes(usize),
    Truncated(usize),
    WrongUnit,
    BadCrc,
    /// Valid CRC, byte count that does not match the request.
    WrongCount,
    /// Noise, then the correct reply, with no silence between.
    NoiseThenCorrect(usize),
    /// Our unit and function, random contents of this length, valid CRC.
    SignedGarbage(usize),
    Silence,
}

/// A fake processor on a pty: answers each request as the script says.
fn fake_processor(
    script: Arc<Mutex<Vec<Answer>>>,
) -> (
    String,
    std::thread::JoinHandle<()>,
    Arc<std::sync::atomic::AtomicBool>,
) {
    let pair = line::pty_pair(&Default::default()).unwrap();
    let path = pair.slave_path.clone();
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop2 = stop.clone();
    let t = std::thread::spawn(move || {
        let mut port = pair.master;
        let _keep = pair.slave;
        let mut proc = processor(2);
        let mut rng = StdRng::seed_from_u64(9);
        let mut buf = [0u8; 512];
        let mut len = 0;
        let mut last = Instant::now();
        let _ = serialport::SerialPort::set_timeout(&mut port, Duration::from_millis(1));
        while !stop2.load(std::sync::atomic::Ordering::SeqCst) {
            match port.read(&mut buf[len..]) {
                Ok(n) if n > 0 => {
                    len += n;
                    last = Instant::now();
                    continue;
                }
                _ => {}
            }
            if len == 0 || last.elapsed() < Duration::from_millis(2) {
                continue;
            }
            let frame = buf[..len].to_vec();
            len = 0;
            let mut resp = FrameVec::new();
            if proc.handle(&frame, 0.0, &mut resp) != Handled::Reply {
                continue;
            }
            let answer = {
                let mut s = script.lock().unwrap();
                if s.is_empty() {
                    Answer::Correct
                } else {
                    s.remove(0)
                }
            };
            let good = resp.to_vec();
            let out: Vec<u8> = match answer {
                Answer::Correct => good,
                Answer::RandomBytes(n) => (0..n).map(|_| rng.random()).collect(),
                Answer::Truncated(n) => good[..n.min(good.len() - 1)].to_vec(),
                Answer::WrongUnit => {
                    let mut p = good[..good.len() - 2].to_vec();
                    p[0] = 5;
                    sign(&p)
                }
                Answer::BadCrc => {
                    let mut g = good;
                    let k = g.len() - 1;
                    g[k] ^= 0x5a;
                    g
                }
                Answer::WrongCount => {
                    let mut p = good[..good.len() - 2].to_vec();
                    p[2] = p[2].wrapping_sub(2);
                    p.truncate(p.len() - 2);
                    sign(&p)
                }
                Answer::NoiseThenCorrect(n) => {
                    let mut v: Vec<u8> = (0..n).map(|_| rng.random_range(0x40..0xff)).collect();
                    v.extend_from_slice(&good);
                    v
                }
                Answer::SignedGarbage(n) => {
                    let mut p: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                    p[0] = good[0];
                    p[1] = good[1];
                    sign(&p)
                }
                Answer::Silence => Vec::new(),
            };
            let _ = port.write_all(&out);
        }
    });
    (path, t, stop)
}

#[test]
fn master_parser_rejects_bad_replies_and_recovers() {
    use Answer::*;
    let script = Arc::new(Mutex::new(Vec::new()));
    let (path, thread, stop) = fake_processor(script.clone());
    let mut cfg = proxy_config(115_200);
    cfg.master.retries = 0;
    let port = line::open(&path, &cfg.bus).unwrap();
    let mut m = BusMaster::new(port, cfg.bus.timing(), cfg.master);
    let good = m
        .read_status(unit_id(1))
        .expect("a correct reply is accepted");
    let cases = [
        RandomBytes(53),
        RandomBytes(7),
        RandomBytes(200),
        Truncated(20),
        Truncated(1),
        WrongUnit,
        BadCrc,
        WrongCount,
        SignedGarbage(3),
        SignedGarbage(40),
        SignedGarbage(60),
        Silence,
    ];
    for c in cases {
        script.lock().unwrap().push(c);
        let r = m.read_status(unit_id(1));
        assert!(r.is_err(), "{c:?} accepted: {r:?}");
        // The very next transaction is clean again: framing recovered within one frame.
        let r = m
            .read_status(unit_id(1))
            .unwrap_or_else(|e| panic!("after {c:?}: {e}"));
        assert_eq!(r.axes[0].position_pulses, good.axes[0].position_pulses);
    }
    // Noise before a correct reply: found, counted as a resync.
    script.lock().unwrap().push(NoiseThenCorrect(17));
    let r = m.read_status(unit_id(1)).expect("reply after noise");
    assert_eq!(r.axes[1].position_pulses, good.axes[1].position_pulses);
    assert!(m.stats().resyncs >= 1);
    // With retries, every one of these is survived.
    let mut cfg = proxy_config(115_200);
    cfg.master.retries = 1;
    drop(m);
    let port = line::open(&path, &cfg.bus).unwrap();
    let mut m = BusMaster::new(port, cfg.bus.timing(), cfg.master);
    for c in cases {
        script.lock().unwrap().push(c);
        m.read_input_registers(unit_id(1), input::STATUS_BASE, input::STATUS_LEN)
            .unwrap_or_else(|e| panic!("{c:?} not survived by a retry: {e}"));
    }
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    thread.join().unwrap();
}

#[test]
fn emulator_framing_recovers_after_garbage_and_wrong_units() {
    let emu = spawn(&emu_config(115_200));
    let cfg = proxy_config(115_200);
    let mut raw = line::open(&emu.slave_path, &cfg.bus).unwrap();
    let mut rng = StdRng::seed_from_u64(5);
    // Garbage, truncated frames and frames for absent units, each followed by silence.
    for k in 0..30 {
        let mut junk = vec![0u8; rng.random_range(1..80)];
        rng.fill(&mut junk[..]);
        if k % 3 == 0 {
            let f = random_request(&mut rng);
            junk = f[..f.len() - 1].to_vec();
        } else if k % 3 == 1 {
            let mut v = FrameVec::new();
            ModbusRequest::new(rng.random_range(7..250), ModbusProto::Rtu)
                .generate_get_inputs(0, 5, &mut v)
                .unwrap();
            junk = v.to_vec();
        }
        raw.write_all(&junk).unwrap();
        // Longer than the junk's wire time plus the 3.5-character silence.
        std::thread::sleep(Duration::from_millis(12));
    }
    // Anything the emulator still says is stale now.
    std::thread::sleep(Duration::from_millis(50));
    drop(raw);
    let mut proxy = connect(&emu, &cfg);
    let r = proxy.read_back();
    assert!(r.faults.is_empty(), "{:?}", r.faults);
    let log = emu.handle.log();
    assert!(log.frames_bad >= 18, "{log:?}");
    assert!(log.unanswered >= 10);
}
