//! Modbus RTU framing on top of `rmodbus`: CRC checks, frame-length rules and the search for a
//! valid frame in a buffer that may hold line noise. Both ends (the emulator's slaves and the
//! bus master) delimit frames with these functions; `rmodbus` computes and checks every CRC.

use rmodbus::{
    client::ModbusRequest, consts::ModbusFunction, guess_request_frame_len,
    guess_response_frame_len, ErrorKind, ModbusProto,
};

/// Largest RTU frame (address + PDU of 253 bytes + CRC).
pub const MAX_FRAME: usize = 256;
/// Smallest frame worth checking (address, function, one byte, CRC: an exception reply).
pub const MIN_FRAME: usize = 5;

/// A frame buffer that never allocates.
pub type FrameVec = heapless::Vec<u8, MAX_FRAME>;

/// True when `frame` (exactly one frame: address .. CRC) carries a valid CRC-16.
///
/// The check is rmodbus's: its reply parser verifies the CRC over the whole buffer before
/// anything else. Set up for a write function, the parser can only fail after the CRC with a
/// Modbus exception code (function mismatch), never with `FrameCRCError` or `FrameBroken`,
/// so those two answers mean a bad CRC (the length and address are checked here first).
pub fn crc_ok(frame: &[u8]) -> bool {
    if frame.len() < MIN_FRAME || frame.len() > MAX_FRAME {
        return false;
    }
    let mut req = ModbusRequest::new(frame[0], ModbusProto::Rtu);
    req.func = ModbusFunction::SetHolding;
    !matches!(
        req.parse_ok(frame),
        Err(ErrorKind::FrameCRCError) | Err(ErrorKind::FrameBroken)
    )
}

/// Length a request frame must have, from its first bytes (`None`: cannot tell yet, or
/// impossible). Unknown function codes are given the 8-byte shape of functions 1-6.
pub fn request_len(buf: &[u8]) -> Option<usize> {
    if buf.len() < 2 {
        return None;
    }
    // Function codes are 1..=127 (128 and up mark exception replies). Guard rmodbus, whose
    // exception reply adds 0x80 to the code and overflows on such a request.
    if buf[1] == 0 || buf[1] >= 0x80 {
        return None;
    }
    if matches!(buf[1], 0x0F | 0x10) {
        if buf.len() < 7 {
            return None;
        }
        // Guard rmodbus: a byte count above 246 cannot fit in a frame.
        if buf[6] > 246 {
            return None;
        }
    }
    guess_request_frame_len(buf, ModbusProto::Rtu)
        .ok()
        .map(usize::from)
}

/// True when `frame` has the exact length its function code implies.
pub fn request_shape_ok(frame: &[u8]) -> bool {
    request_len(frame) == Some(frame.len())
}

/// The first valid request in `buf`: (start, length). Bytes before `start` are noise.
pub fn find_request(buf: &[u8]) -> Option<(usize, usize)> {
    for start in 0..buf.len() {
        let rest = &buf[start..];
        if rest.len() < 8 {
            break;
        }
        if let Some(len) = request_len(rest) {
            if len <= rest.len() && crc_ok(&rest[..len]) {
                return Some((start, len));
            }
        }
    }
    None
}

/// What a master expects back for one request.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReplyShape {
    pub unit: u8,
    pub function: u8,
    /// Length of a normal reply.
    pub len: usize,
}

/// Where a reply sits in a receive buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReplyScan {
    /// A normal reply with a valid CRC at (start, len).
    Reply { start: usize, len: usize },
    /// An exception reply with a valid CRC at start (5 bytes).
    Exception { start: usize, code: u8 },
    /// Enough bytes for a reply, but no valid frame of ours among them.
    Corrupt,
    /// Not enough bytes yet.
    Incomplete,
}

/// Looks for the reply `shape` in `buf`, skipping leading noise and whole valid frames
/// that are not ours (a late reply of another unit or function). Also returns how many
/// bytes such foreign frames took.
pub fn find_reply(buf: &[u8], shape: ReplyShape) -> (ReplyScan, usize) {
    let mut complete_candidate = false;
    let mut foreign = 0usize;
    let mut start = 0usize;
    while start + MIN_FRAME <= buf.len() {
        let rest = &buf[start..];
        let ours = rest[0] == shape.unit;
        if ours && rest[1] == shape.function | 0x80 && crc_ok(&rest[..MIN_FRAME]) {
            return (
                ReplyScan::Exception {
                    start,
                    code: rest[2],
                },
                foreign,
            );
        }
        if ours && rest[1] == shape.function && rest.len() >= shape.len {
            complete_candidate = true;
            if crc_ok(&rest[..shape.len]) {
                return (
                    ReplyScan::Reply {
                        start,
                        len: shape.len,
                    },
                    foreign,
                );
            }
        }
        if let Ok(l) = guess_response_frame_len(rest, ModbusProto::Rtu) {
            let l = usize::from(l);
            if (MIN_FRAME..=rest.len()).contains(&l) && crc_ok(&rest[..l]) {
                foreign += l;
                start += l;
                continue;
            }
        }
        start += 1;
    }
    let scan = if complete_candidate || buf.len() - foreign >= shape.len {
        ReplyScan::Corrupt
    } else {
        ReplyScan::Incomplete
    };
    (scan, foreign)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_request() -> FrameVec {
        let mut v = FrameVec::new();
        ModbusRequest::new(3, ModbusProto::Rtu)
            .generate_get_inputs(0x10, 24, &mut v)
            .unwrap();
        v
    }

    #[test]
    fn crc_accepts_good_and_rejects_every_single_bit_flip() {
        let f = read_request();
        assert!(crc_ok(&f));
        for i in 0..f.len() * 8 {
            let mut g = f.clone();
            g[i / 8] ^= 1 << (i % 8);
            assert!(!crc_ok(&g), "bit {i} flipped was accepted");
        }
    }

    #[test]
    fn crc_ok_on_write_frames_and_exceptions() {
        let mut v = FrameVec::new();
        let mut r = ModbusRequest::new(2, ModbusProto::Rtu);
        r.generate_set_holdings_bulk(0x100, &[1, 2, 3, 4, 5], &mut v)
            .unwrap();
        assert!(crc_ok(&v));
        assert!(request_shape_ok(&v));
        r.generate_set_holding(1, 7, &mut v).unwrap();
        assert!(crc_ok(&v));
    }

    #[test]
    fn finds_a_request_after_noise() {
        let f = read_request();
        let mut buf = FrameVec::new();
        buf.extend_from_slice(&[0x55, 0x03, 0x99]).unwrap();
        buf.extend_from_slice(&f).unwrap();
        assert_eq!(find_request(&buf), Some((3, 8)));
        assert_eq!(find_request(&f[..7]), None);
    }

    #[test]
    fn absurd_byte_count_is_refused_not_panicking() {
        let buf = [1u8, 0x10, 0, 0, 0, 1, 250, 0, 0];
        assert_eq!(request_len(&buf), None);
        assert_eq!(find_request(&buf), None);
    }
}
