//! The Modbus RTU bus master: one transaction at a time, with honest line timing, bounded
//! retries, timeouts, CRC rejection and resynchronisation after noise. Nothing here
//! allocates: frames live in fixed buffers, errors are `Copy`.
//!
//! Timing. After a frame the master keeps the line silent for the 3.5-character interval
//! before its next one. It models its own transmission time (`bytes x char time` after the
//! write; a pseudo-terminal swallows the bytes at once, a UART takes that long), so its
//! cycle is the same on a pty as on a real port. A reply is awaited for the request's wire
//! time + the silence + the reply's wire time + `response_timeout_s`.
//!
//! Noise. Stale input is discarded before each request; a reply is searched for among
//! leading noise (resynchronisation); a frame whose CRC fails is never used. After a failed
//! attempt the master waits for the line to fall silent before retrying. A reply that comes
//! later than the timeout may be taken as the answer to the retry of the same request (Modbus
//! RTU has no transaction ids): for writes the answer is the same, for reads it is at most
//! one timeout old.

use crate::config::MasterSettings;
use crate::error::BusError;
use bus_protocol::line::LineTiming;
use bus_protocol::registers::{
    self, both_axes_registers, holding, input, AxisCommandBlock, Identity, UnitStatusRegs,
    AXES_PER_UNIT, BROADCAST_UNIT, MAX_WRITE_REGISTERS,
};
use bus_protocol::rtu::{self, FrameVec, ReplyScan, ReplyShape, MAX_FRAME};
use rmodbus::{client::ModbusRequest, consts::ModbusFunction, ModbusProto};
use serialport::{ClearBuffer, SerialPort};
use std::io::ErrorKind;
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

/// Counters of everything that happened on the bus since the master was created.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Transactions attempted (unicast and broadcast), retries not counted.
    pub transactions: u64,
    /// Broadcast frames sent.
    pub broadcasts: u64,
    /// Attempts repeated after a failure.
    pub retries: u64,
    /// Attempts without any valid reply in time.
    pub timeouts: u64,
    /// Attempts whose reply failed its CRC.
    pub crc_errors: u64,
    /// Replies with a good CRC but the wrong unit, function, length or echo.
    pub malformed: u64,
    /// Modbus exception replies.
    pub exceptions: u64,
    /// Bytes thrown away: stale input before a request, noise before a reply, after a failure.
    pub stray_bytes: u64,
    /// Replies found after leading noise.
    pub resyncs: u64,
    /// Transactions that failed after all their retries.
    pub failures: u64,
    /// Request frames written to the line (unicast and broadcast, retries included).
    pub frames_sent: u64,
    /// Valid reply frames received (CRC good and of the expected shape, exceptions included).
    pub frames_received: u64,
    /// The longest time from writing a request to having its valid reply, ns.
    pub max_round_trip_ns: u64,
}

/// Something that went wrong on one attempt (kept for the step's report).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BusEvent {
    pub unit: u8,
    pub error: BusError,
    /// The transaction still succeeded on a retry.
    pub recovered: bool,
}

/// Most events one step keeps; further ones are counted in `events_dropped`.
pub const MAX_EVENTS: usize = 64;

/// The bus master on one serial port.
pub struct BusMaster<P: SerialPort + AsRawFd> {
    port: P,
    timing: LineTiming,
    settings: MasterSettings,
    tx: FrameVec,
    rx: [u8; 2 * MAX_FRAME],
    line_free_at: Instant,
    /// When the last request frame started to be written.
    sent_at: Instant,
    /// When its last byte left the port (in the line model).
    request_end: Instant,
    stats: BusStats,
    events: heapless::Vec<BusEvent, MAX_EVENTS>,
    events_dropped: u32,
    regs: [u16; 128],
}

fn io(e: &std::io::Error) -> BusError {
    BusError::Io { kind: e.kind() }
}

impl<P: SerialPort + AsRawFd> BusMaster<P> {
    /// A master on an open port with the line's timing.
    pub fn new(port: P, timing: LineTiming, settings: MasterSettings) -> Self {
        Self {
            port,
            timing,
            settings,
            tx: FrameVec::new(),
            rx: [0; 2 * MAX_FRAME],
            line_free_at: Instant::now(),
            sent_at: Instant::now(),
            request_end: Instant::now(),
            stats: BusStats::default(),
            events: heapless::Vec::new(),
            events_dropped: 0,
            regs: [0; 128],
        }
    }

    /// The line's timing.
    pub fn timing(&self) -> &LineTiming {
        &self.timing
    }

    /// Counters since creation.
    pub fn stats(&self) -> &BusStats {
        &self.stats
    }

    /// Problems since the last [`Self::clear_events`].
    pub fn events(&self) -> &[BusEvent] {
        &self.events
    }

    /// Events that did not fit since the last clear.
    pub fn events_dropped(&self) -> u32 {
        self.events_dropped
    }

    /// Forgets the recorded events.
    pub fn clear_events(&mut self) {
        self.events.clear();
        self.events_dropped = 0;
    }

    fn event(&mut self, unit: u8, error: BusError, recovered: bool) {
        if self
            .events
            .push(BusEvent {
                unit,
                error,
                recovered,
            })
            .is_err()
        {
            self.events_dropped = self.events_dropped.saturating_add(1);
        }
    }

    fn count_reply(&mut self) {
        self.stats.frames_received += 1;
        let rtt = u64::try_from(self.sent_at.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.stats.max_round_trip_ns = self.stats.max_round_trip_ns.max(rtt);
    }

    fn wait_line_free(&self) {
        let now = Instant::now();
        if self.line_free_at > now {
            std::thread::sleep(self.line_free_at - now);
        }
    }

    fn discard_input(&mut self) -> Result<(), BusError> {
        let n = self.port.bytes_to_read().unwrap_or(0);
        if n > 0 {
            self.stats.stray_bytes += u64::from(n);
            self.port
                .clear(ClearBuffer::Input)
                .map_err(|_| BusError::Io {
                    kind: ErrorKind::Other,
                })?;
        }
        Ok(())
    }

    /// Sends `self.tx`; returns when its last byte has (in the model) left the port.
    fn send(&mut self) -> Result<Instant, BusError> {
        self.wait_line_free();
        self.discard_input()?;
        let start = Instant::now();
        self.sent_at = start;
        self.stats.frames_sent += 1;
        self.port.write_all(&self.tx).map_err(|e| io(&e))?;
        let _ = self.port.flush();
        self.request_end = start + self.timing.wire(self.tx.len());
        Ok(self.request_end)
    }

    /// When the processors acted on the last frame sent: its end on the wire plus the
    /// 3.5-character silence that tells a slave the frame is complete. A processor samples
    /// its status for a read then, so this (not when the reply arrived, which a busy host
    /// may delay) is the instant a read-back describes.
    pub fn last_frame_acted_at(&self) -> Instant {
        self.request_end + self.timing.t35()
    }

    /// Waits until the line has been silent for the 3.5-character interval (bounded),
    /// discarding whatever arrives.
    fn resync(&mut self) {
        let silence = self.timing.t35() + Duration::from_micros(500);
        let give_up = Instant::now()
            + Duration::from_secs_f64(self.settings.response_timeout_s)
            + self.timing.wire(MAX_FRAME);
        let mut scratch = [0u8; 64];
        loop {
            let now = Instant::now();
            if now >= give_up {
                break;
            }
            match bus_protocol::line::wait_readable(self.port.as_raw_fd(), silence) {
                Ok(true) => {}
                _ => break,
            }
            match self.port.read(&mut scratch) {
                Ok(n) if n > 0 => self.stats.stray_bytes += n as u64,
                _ => break,
            }
        }
        self.line_free_at = Instant::now() + self.timing.t35();
    }

    /// Receives the reply `shape` until `deadline`; returns (start, len) in `self.rx`.
    fn receive(
        &mut self,
        shape: ReplyShape,
        deadline: Instant,
    ) -> Result<(usize, usize), BusError> {
        let unit = shape.unit;
        let mut len = 0usize;
        let mut quiet_deadline: Option<Instant> = None;
        let mut foreign = 0usize;
        let silence = self.timing.t35() + Duration::from_millis(1);
        loop {
            let now = Instant::now();
            let limit = match quiet_deadline {
                Some(q) => q.min(deadline),
                None => deadline,
            };
            if now >= limit {
                self.stats.stray_bytes += len as u64;
                return Err(if len == foreign {
                    BusError::Timeout { unit }
                } else {
                    BusError::Crc { unit }
                });
            }
            match bus_protocol::line::wait_readable(self.port.as_raw_fd(), limit - now) {
                Ok(true) => {}
                Ok(false) => continue,
                Err(e) => return Err(io(&e)),
            }
            match self.port.read(&mut self.rx[len..]) {
                Ok(0) => continue,
                Ok(n) => len += n,
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                    ) =>
                {
                    continue
                }
                Err(e) => return Err(io(&e)),
            }
            let (scan, f) = rtu::find_reply(&self.rx[..len], shape);
            foreign = f;
            match scan {
                ReplyScan::Reply { start, len: l } => {
                    self.count_reply();
                    if start > 0 {
                        self.stats.resyncs += 1;
                        self.stats.stray_bytes += start as u64;
                    }
                    self.stats.stray_bytes += (len - start - l) as u64;
                    return Ok((start, l));
                }
                ReplyScan::Exception { code, .. } => {
                    self.count_reply();
                    return Err(BusError::Exception { unit, code });
                }
                ReplyScan::Corrupt => {
                    quiet_deadline = Some(Instant::now() + silence);
                }
                ReplyScan::Incomplete => {}
            }
            if len == self.rx.len() {
                self.stats.stray_bytes += len as u64;
                return Err(BusError::Crc { unit });
            }
        }
    }

    /// One unicast transaction on the request in `self.tx`, with retries. On success the
    /// reply is at `self.rx[start..start + len]`.
    fn transact(&mut self, shape: ReplyShape) -> Result<(usize, usize), BusError> {
        self.stats.transactions += 1;
        let mut last = BusError::Timeout { unit: shape.unit };
        for attempt in 0..=self.settings.retries {
            if attempt > 0 {
                self.stats.retries += 1;
            }
            let tx_end = self.send()?;
            let deadline = tx_end
                + self.timing.t35()
                + self.timing.wire(shape.len)
                + Duration::from_secs_f64(self.settings.response_timeout_s);
            let r = self.receive(shape, deadline);
            match r {
                Ok(pos) => {
                    self.line_free_at = Instant::now() + self.timing.t35();
                    if attempt > 0 {
                        self.event(shape.unit, last, true);
                    }
                    return Ok(pos);
                }
                Err(e @ BusError::Exception { .. }) => {
                    self.stats.exceptions += 1;
                    self.line_free_at = Instant::now() + self.timing.t35();
                    self.stats.failures += 1;
                    self.event(shape.unit, e, false);
                    return Err(e);
                }
                Err(e @ BusError::Io { .. }) => {
                    self.stats.failures += 1;
                    self.event(shape.unit, e, false);
                    return Err(e);
                }
                Err(e) => {
                    match e {
                        BusError::Timeout { .. } => self.stats.timeouts += 1,
                        BusError::Crc { .. } => self.stats.crc_errors += 1,
                        _ => self.stats.malformed += 1,
                    }
                    tracing::debug!(unit = shape.unit, attempt, "bus attempt failed: {e}");
                    last = e;
                    self.resync();
                }
            }
        }
        self.stats.failures += 1;
        self.event(shape.unit, last, false);
        Err(last)
    }

    fn read_words(
        &mut self,
        unit: u8,
        func: ModbusFunction,
        address: u16,
        count: u16,
    ) -> Result<&[u16], BusError> {
        if count == 0 || usize::from(count) > self.regs.len() || unit == BROADCAST_UNIT {
            return Err(BusError::Encode);
        }
        let mut req = ModbusRequest::new(unit, ModbusProto::Rtu);
        let r = match func {
            ModbusFunction::GetInputs => req.generate_get_inputs(address, count, &mut self.tx),
            _ => req.generate_get_holdings(address, count, &mut self.tx),
        };
        r.map_err(|_| BusError::Encode)?;
        let shape = ReplyShape {
            unit,
            function: func.byte(),
            len: 5 + 2 * usize::from(count),
        };
        let mut tries = 0;
        loop {
            let (start, len) = self.transact(shape)?;
            let frame = &self.rx[start..start + len];
            let ok = frame[2] as usize == 2 * usize::from(count);
            let data = match req.parse_slice(frame) {
                Ok(d) if ok && d.len() == 2 * usize::from(count) => d,
                _ => {
                    self.stats.malformed += 1;
                    tries += 1;
                    if tries > self.settings.retries {
                        self.stats.failures += 1;
                        self.event(unit, BusError::Malformed { unit }, false);
                        return Err(BusError::Malformed { unit });
                    }
                    self.resync();
                    continue;
                }
            };
            for (i, c) in data.chunks_exact(2).enumerate() {
                self.regs[i] = u16::from_be_bytes([c[0], c[1]]);
            }
            return Ok(&self.regs[..usize::from(count)]);
        }
    }

    /// Function 04: input registers.
    pub fn read_input_registers(
        &mut self,
        unit: u8,
        address: u16,
        count: u16,
    ) -> Result<&[u16], BusError> {
        self.read_words(unit, ModbusFunction::GetInputs, address, count)
    }

    /// Function 03: holding registers.
    pub fn read_holding_registers(
        &mut self,
        unit: u8,
        address: u16,
        count: u16,
    ) -> Result<&[u16], BusError> {
        self.read_words(unit, ModbusFunction::GetHoldings, address, count)
    }

    fn after_broadcast(&mut self, tx_end: Instant) {
        self.stats.transactions += 1;
        self.stats.broadcasts += 1;
        self.line_free_at = tx_end
            + self.timing.t35()
            + Duration::from_secs_f64(self.settings.broadcast_turnaround_s);
    }

    fn write_checked(&mut self, unit: u8, function: u8) -> Result<(), BusError> {
        if unit == BROADCAST_UNIT {
            let end = self.send()?;
            self.after_broadcast(end);
            return Ok(());
        }
        let shape = ReplyShape {
            unit,
            function,
            len: 8,
        };
        let mut tries = 0;
        loop {
            let (start, len) = self.transact(shape)?;
            // The echo must repeat the request's address and count (or value).
            if self.rx[start..start + 6] == self.tx[..6] && len == 8 {
                return Ok(());
            }
            self.stats.malformed += 1;
            tries += 1;
            if tries > self.settings.retries {
                self.stats.failures += 1;
                self.event(unit, BusError::Malformed { unit }, false);
                return Err(BusError::Malformed { unit });
            }
            self.resync();
        }
    }

    /// Function 06: one holding register (unit 0 broadcasts, no reply).
    pub fn write_register(&mut self, unit: u8, address: u16, value: u16) -> Result<(), BusError> {
        ModbusRequest::new(unit, ModbusProto::Rtu)
            .generate_set_holding(address, value, &mut self.tx)
            .map_err(|_| BusError::Encode)?;
        self.write_checked(unit, ModbusFunction::SetHolding.byte())
    }

    /// Function 16: holding registers (unit 0 broadcasts, no reply).
    pub fn write_registers(
        &mut self,
        unit: u8,
        address: u16,
        values: &[u16],
    ) -> Result<(), BusError> {
        if values.is_empty() || values.len() > MAX_WRITE_REGISTERS {
            return Err(BusError::Encode);
        }
        ModbusRequest::new(unit, ModbusProto::Rtu)
            .generate_set_holdings_bulk(address, values, &mut self.tx)
            .map_err(|_| BusError::Encode)?;
        self.write_checked(unit, ModbusFunction::SetHoldingsBulk.byte())
    }

    /// Reads a processor's identity block.
    pub fn identify(&mut self, unit: u8) -> Result<Identity, BusError> {
        let r = self.read_input_registers(unit, 0, input::IDENTITY_LEN)?;
        Identity::from_registers(r).ok_or(BusError::Malformed { unit })
    }

    /// Reads a processor's status block (both axes).
    pub fn read_status(&mut self, unit: u8) -> Result<UnitStatusRegs, BusError> {
        let r = self.read_input_registers(unit, input::STATUS_BASE, input::STATUS_LEN)?;
        UnitStatusRegs::from_registers(r).ok_or(BusError::Malformed { unit })
    }

    /// Writes both axes' command blocks of a processor in one frame (unit 0: every processor).
    pub fn load(
        &mut self,
        unit: u8,
        blocks: &[AxisCommandBlock; AXES_PER_UNIT],
    ) -> Result<(), BusError> {
        let regs = both_axes_registers(blocks);
        self.write_registers(unit, holding::AXIS_COMMAND_BASE, &regs)
    }

    /// Writes the step table (map 1.1): the command blocks of the processors with unit ids
    /// `1..=units.len()` and the release `seq`, in as few frames as fit (one up to 7
    /// processors). Frames without the release go first, so the last one starts every
    /// loaded MOVE with SEQ `seq` at once. `unit` 0 broadcasts (the control step);
    /// another unit id writes the same frames to that processor alone, acknowledged.
    pub fn write_step_table(
        &mut self,
        unit: u8,
        seq: u16,
        units: &[[AxisCommandBlock; AXES_PER_UNIT]],
    ) -> Result<(), BusError> {
        let per = holding::STEP_SLICES_PER_FRAME;
        if units.is_empty() || units.len() > usize::from(holding::STEP_TABLE_UNITS) {
            return Err(BusError::Encode);
        }
        let mut regs = [0u16; MAX_WRITE_REGISTERS];
        // Chunks after the first (units 8.., without the release), then the first.
        for c in (0..units.len().div_ceil(per)).rev() {
            let chunk = &units[c * per..units.len().min((c + 1) * per)];
            let release = (c == 0).then_some(seq);
            let first = registers::unit_id(c * per);
            let (address, n) = registers::step_table_frame(release, first, chunk, &mut regs)
                .ok_or(BusError::Encode)?;
            self.write_registers(unit, address, &regs[..n])?;
        }
        Ok(())
    }

    /// Releases every loaded MOVE with SEQ `seq` on every processor at once (broadcast).
    pub fn release_all(&mut self, seq: u16) -> Result<(), BusError> {
        self.write_register(BROADCAST_UNIT, holding::RELEASE, seq)
    }

    /// Writes the communication watchdog of a processor (this also marks it configured).
    pub fn configure(&mut self, unit: u8, watchdog_ms: u16) -> Result<(), BusError> {
        self.write_register(unit, holding::WATCHDOG_MS, watchdog_ms)
    }

    /// The port (tests).
    pub fn port_mut(&mut self) -> &mut P {
        &mut self.port
    }
}
