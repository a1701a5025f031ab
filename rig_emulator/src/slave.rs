//! One emulated control processor (PMC-2(98)H): a Modbus RTU slave with two axes, the
//! register file of `docs/bus.md` and the communication watchdog.
//!
//! Requests are decoded and replies encoded by `rmodbus` (`ModbusFrame` with external
//! reads and writes); this module maps register addresses to the axes: the command blocks
//! at 0x0100 and the processor's own slice of the step table (map 1.1) are the same
//! registers, and the table's release is RELEASE's.

use crate::motor::Axis;
use bus_protocol::registers::{
    holding, input, proc_flags, AxisCommandBlock, Command, ExecResult, AXES_PER_UNIT, MAP_VERSION,
    PROCESSOR_ID,
};
use bus_protocol::rtu::{self, FrameVec};
use rmodbus::server::{ModbusFrame, Read, Write};
use rmodbus::{consts::ModbusFunction, ErrorKind, ModbusProto};

/// Firmware revision reported by the emulator.
pub const EMULATOR_FIRMWARE: u16 = 1;

/// What a processor did with a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Handled {
    /// Not addressed to it (or a read broadcast): ignored.
    Ignored,
    /// Executed, no reply (a broadcast write).
    Broadcast,
    /// A reply is in the response buffer.
    Reply,
    /// The frame failed rmodbus's own checks (never acted on).
    Rejected,
}

/// What a valid write did, for the emulator's event log.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteEffects {
    /// A RELEASE with this sequence number was written.
    pub release: Option<u16>,
    /// Axes whose MOVE started on that release.
    pub started: [bool; AXES_PER_UNIT],
    /// Axes whose COMMAND register was written.
    pub commanded: [bool; AXES_PER_UNIT],
}

/// A holding register as one processor sees it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum HoldingReg {
    Watchdog,
    /// RELEASE, or the step table's release.
    Release,
    /// A register of an axis's command block (at 0x0100 or in its own step-table slice).
    Command {
        axis: usize,
        reg: u16,
    },
    /// Another processor's slice of the step table: stored by that one, ignored here.
    OtherSlice,
}

/// One control processor with two axes.
#[derive(Clone, Debug)]
pub struct ControlProcessor {
    unit_id: u8,
    boot_count: u16,
    default_watchdog_ms: u16,
    watchdog_ms: u16,
    configured: bool,
    release_seq: u16,
    /// Emulator time of the last release that reached this processor.
    released_at_s: Option<f64>,
    /// Emulator time of the frame being handled.
    now_s: f64,
    rx_errors: u16,
    watchdog_tripped: bool,
    blocks: [AxisCommandBlock; AXES_PER_UNIT],
    last_command_s: [f64; AXES_PER_UNIT],
    axes: [Axis; AXES_PER_UNIT],
    /// Set by the last processed write.
    pub last_effects: WriteEffects,
}

impl ControlProcessor {
    /// A freshly booted processor.
    pub fn new(unit_id: u8, default_watchdog_ms: u16, axes: [Axis; AXES_PER_UNIT]) -> Self {
        Self {
            unit_id,
            boot_count: 1,
            default_watchdog_ms,
            watchdog_ms: default_watchdog_ms,
            configured: false,
            release_seq: 0,
            released_at_s: None,
            now_s: 0.0,
            rx_errors: 0,
            watchdog_tripped: false,
            blocks: [AxisCommandBlock::default(); AXES_PER_UNIT],
            last_command_s: [0.0; AXES_PER_UNIT],
            axes,
            last_effects: WriteEffects::default(),
        }
    }

    /// The unit id it answers to.
    pub fn unit_id(&self) -> u8 {
        self.unit_id
    }

    /// Its axes.
    pub fn axes(&self) -> &[Axis; AXES_PER_UNIT] {
        &self.axes
    }

    /// Its axes, mutable (fault injection).
    pub fn axes_mut(&mut self) -> &mut [Axis; AXES_PER_UNIT] {
        &mut self.axes
    }

    /// Boots since power-on.
    pub fn boot_count(&self) -> u16 {
        self.boot_count
    }

    /// Counts a frame on the line that failed its CRC or framing.
    pub fn count_rx_error(&mut self) {
        self.rx_errors = self.rx_errors.saturating_add(1);
    }

    /// Power loss and restart: every register returns to its boot value, the position
    /// counters restart at 0, the boot counter increments.
    pub fn reboot(&mut self) {
        let boots = self.boot_count.wrapping_add(1).max(1);
        for a in &mut self.axes {
            a.power_cycle();
        }
        let axes = self.axes.clone();
        *self = ControlProcessor::new(self.unit_id, self.default_watchdog_ms, axes);
        self.boot_count = boots;
    }

    /// Advances both axes to `now_s` by `dt_s` and runs the watchdog.
    pub fn advance(&mut self, now_s: f64, dt_s: f64) {
        for a in &mut self.axes {
            a.advance(dt_s);
        }
        if self.watchdog_ms > 0 {
            let limit = f64::from(self.watchdog_ms) * 1e-3;
            for (i, a) in self.axes.iter_mut().enumerate() {
                if a.is_active() && now_s - self.last_command_s[i] > limit && a.watchdog_expire() {
                    self.watchdog_tripped = true;
                    tracing::warn!(
                        unit = self.unit_id,
                        axis = i,
                        "watchdog: no valid command for {} ms, decelerating to a stop",
                        self.watchdog_ms
                    );
                }
            }
        }
    }

    /// Handles one frame (already delimited on the line; its CRC is checked again here by
    /// rmodbus). `now_s` is the emulator time the frame ended.
    pub fn handle(&mut self, frame: &[u8], now_s: f64, response: &mut FrameVec) -> Handled {
        self.last_effects = WriteEffects::default();
        self.now_s = now_s;
        response.clear();
        if frame.is_empty() || !rtu::request_shape_ok(frame) || !rtu::crc_ok(frame) {
            return Handled::Rejected;
        }
        let broadcast = frame[0] == bus_protocol::registers::BROADCAST_UNIT;
        if !broadcast && frame[0] != self.unit_id {
            return Handled::Ignored;
        }
        let mut mf = ModbusFrame::new(self.unit_id, frame, ModbusProto::Rtu, response);
        if mf.parse().is_err() {
            return Handled::Rejected;
        }
        if mf.processing_required {
            let outcome = if mf.readonly {
                let func = mf.func;
                let res = match mf.get_external_read() {
                    Ok(Read::Words(w)) => self.read_words(func, w.address, w.count, w.buf),
                    Ok(Read::Bits(_)) => Err(ErrorKind::IllegalFunction),
                    Err(e) => Err(e),
                };
                mf.process_external_read(res)
            } else {
                let res = match mf.get_external_write() {
                    Ok(Write::Words(w)) => self.write_words(w.address, w.count, w.data, now_s),
                    Ok(Write::Bits(_)) => Err(ErrorKind::IllegalFunction),
                    Err(e) => Err(e),
                };
                mf.process_external_write(res)
            };
            if outcome.is_err() {
                return Handled::Rejected;
            }
        }
        if !mf.response_required {
            response.clear();
            return if broadcast {
                Handled::Broadcast
            } else {
                Handled::Ignored
            };
        }
        if mf.finalize_response().is_err() {
            return Handled::Rejected;
        }
        Handled::Reply
    }

    fn input_register(&self, addr: u16) -> Option<u16> {
        match addr {
            input::PROCESSOR_ID => Some(PROCESSOR_ID),
            input::MAP_VERSION => Some(MAP_VERSION),
            input::AXIS_COUNT => Some(AXES_PER_UNIT as u16),
            input::UNIT_ID => Some(u16::from(self.unit_id)),
            input::FIRMWARE => Some(EMULATOR_FIRMWARE),
            0x0005..=0x000F => Some(0),
            input::BOOT_COUNT => Some(self.boot_count),
            input::RELEASE_SEQ => Some(self.release_seq),
            input::PROC_FLAGS => {
                let mut f = 0;
                if self.configured {
                    f |= proc_flags::CONFIGURED;
                }
                if self.watchdog_tripped {
                    f |= proc_flags::WATCHDOG_TRIPPED;
                }
                Some(f)
            }
            input::RX_ERRORS => Some(self.rx_errors),
            input::RELEASE_AGE => Some(bus_protocol::registers::release_age_register(
                self.released_at_s.map(|t| self.now_s - t),
            )),
            a if (input::AXIS_STATUS_BASE..input::RELEASE_AGE).contains(&a) => {
                let off = a - input::AXIS_STATUS_BASE;
                let axis = usize::from(off / input::AXIS_STATUS_STRIDE);
                let reg = usize::from(off % input::AXIS_STATUS_STRIDE);
                Some(self.axes[axis].status().to_registers()[reg])
            }
            _ => None,
        }
    }

    /// What a holding register address is to this processor (`None`: not in the map).
    fn holding_target(&self, addr: u16) -> Option<HoldingReg> {
        let command = |off: u16| HoldingReg::Command {
            axis: usize::from(off / holding::AXIS_COMMAND_STRIDE),
            reg: off % holding::AXIS_COMMAND_STRIDE,
        };
        let blocks = holding::AXIS_COMMAND_BASE
            ..holding::AXIS_COMMAND_BASE + 2 * holding::AXIS_COMMAND_STRIDE;
        match addr {
            holding::WATCHDOG_MS => Some(HoldingReg::Watchdog),
            holding::RELEASE | holding::STEP_RELEASE => Some(HoldingReg::Release),
            a if blocks.contains(&a) => Some(command(a - holding::AXIS_COMMAND_BASE)),
            a if (holding::STEP_SLICE_BASE..holding::STEP_TABLE_END).contains(&a) => {
                match holding::step_slice(self.unit_id) {
                    Some(own) if (own..own + holding::STEP_SLICE_LEN).contains(&a) => {
                        Some(command(a - own))
                    }
                    _ => Some(HoldingReg::OtherSlice),
                }
            }
            _ => None,
        }
    }

    fn holding_register(&self, addr: u16) -> Option<u16> {
        Some(match self.holding_target(addr)? {
            HoldingReg::Watchdog => self.watchdog_ms,
            HoldingReg::Release => self.release_seq,
            HoldingReg::Command { reg, .. } if reg == holding::axis::RESERVED => 0,
            HoldingReg::Command { axis, reg } => self.blocks[axis].to_registers()[usize::from(reg)],
            HoldingReg::OtherSlice => 0,
        })
    }

    fn read_words(
        &self,
        func: ModbusFunction,
        address: u16,
        count: u16,
        buf: &mut [u8],
    ) -> Result<(), ErrorKind> {
        if count == 0 || buf.len() != usize::from(count) * 2 {
            return Err(ErrorKind::IllegalDataValue);
        }
        for i in 0..count {
            let addr = address
                .checked_add(i)
                .ok_or(ErrorKind::IllegalDataAddress)?;
            let v = match func {
                ModbusFunction::GetInputs => self.input_register(addr),
                ModbusFunction::GetHoldings => self.holding_register(addr),
                _ => return Err(ErrorKind::IllegalFunction),
            }
            .ok_or(ErrorKind::IllegalDataAddress)?;
            let k = usize::from(i) * 2;
            buf[k..k + 2].copy_from_slice(&v.to_be_bytes());
        }
        Ok(())
    }

    fn write_words(
        &mut self,
        address: u16,
        count: u16,
        data: &[u8],
        now_s: f64,
    ) -> Result<(), ErrorKind> {
        if count == 0 || data.len() != usize::from(count) * 2 {
            return Err(ErrorKind::IllegalDataValue);
        }
        // Validate every address first: a write is all or nothing.
        for i in 0..count {
            let addr = address
                .checked_add(i)
                .ok_or(ErrorKind::IllegalDataAddress)?;
            if self.holding_register(addr).is_none() {
                return Err(ErrorKind::IllegalDataAddress);
            }
        }
        let mut release = None;
        let mut commanded = [false; AXES_PER_UNIT];
        let mut touched = [false; AXES_PER_UNIT];
        for i in 0..count {
            let addr = address + i;
            let k = usize::from(i) * 2;
            let v = u16::from_be_bytes([data[k], data[k + 1]]);
            // Validated above: every address is in the map.
            match self.holding_target(addr) {
                Some(HoldingReg::Watchdog) => {
                    self.watchdog_ms = v;
                    self.configured = true;
                    touched = [true; AXES_PER_UNIT];
                }
                Some(HoldingReg::Release) => {
                    release = Some(v);
                    touched = [true; AXES_PER_UNIT];
                }
                Some(HoldingReg::Command { axis, reg }) => {
                    let mut r = self.blocks[axis].to_registers();
                    if reg != holding::axis::RESERVED {
                        r[usize::from(reg)] = v;
                        self.blocks[axis] = AxisCommandBlock::from_registers(&r);
                    }
                    touched[axis] = true;
                    if reg == holding::axis::COMMAND {
                        commanded[axis] = true;
                    }
                }
                Some(HoldingReg::OtherSlice) | None => {}
            }
        }
        for a in 0..AXES_PER_UNIT {
            if touched[a] {
                self.last_command_s[a] = now_s;
            }
            if commanded[a] {
                let block = self.blocks[a];
                let moves = matches!(
                    Command::from_code(block.command),
                    Some(Command::Move | Command::ChangeSpeed | Command::PresetPosition)
                );
                if moves && !self.configured {
                    self.axes[a].reject(ExecResult::RejectedNotConfigured);
                } else {
                    self.axes[a].command(&block);
                }
            }
        }
        if touched.iter().any(|t| *t) {
            self.watchdog_tripped = false;
        }
        let mut started = [false; AXES_PER_UNIT];
        if let Some(seq) = release {
            self.release_seq = seq;
            self.released_at_s = Some(self.now_s);
            for (a, axis) in self.axes.iter_mut().enumerate() {
                started[a] = axis.release(seq);
            }
        }
        self.last_effects = WriteEffects {
            release,
            started,
            commanded,
        };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motor::AxisParams;
    use bus_protocol::registers::UnitStatusRegs;
    use controller::rig::Rig;
    use rmodbus::client::ModbusRequest;

    fn proc() -> ControlProcessor {
        let p = AxisParams::from_rig(&Rig::paper_default(), 0.02, 2.4e-5);
        ControlProcessor::new(2, 500, [Axis::new(p, 0.5), Axis::new(p, 0.55)])
    }

    fn status(p: &mut ControlProcessor) -> UnitStatusRegs {
        status_at(p, 0.0)
    }

    fn status_at(p: &mut ControlProcessor, now_s: f64) -> UnitStatusRegs {
        let mut req = ModbusRequest::new(p.unit_id(), ModbusProto::Rtu);
        let mut q = FrameVec::new();
        req.generate_get_inputs(input::STATUS_BASE, input::STATUS_LEN, &mut q)
            .unwrap();
        let mut resp = FrameVec::new();
        assert_eq!(p.handle(&q, now_s, &mut resp), Handled::Reply);
        let data = req.parse_slice(&resp).unwrap();
        let regs: heapless::Vec<u16, 128> = data
            .chunks(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect();
        UnitStatusRegs::from_registers(&regs).unwrap()
    }

    #[test]
    fn identity_over_modbus() {
        let mut p = proc();
        let mut req = ModbusRequest::new(2, ModbusProto::Rtu);
        let mut q = FrameVec::new();
        req.generate_get_inputs(0, input::IDENTITY_LEN, &mut q)
            .unwrap();
        let mut resp = FrameVec::new();
        assert_eq!(p.handle(&q, 0.0, &mut resp), Handled::Reply);
        let data = req.parse_slice(&resp).unwrap();
        assert_eq!(&data[..4], &[0x20, 0x98, 0x01, 0x02]);
        // Another unit id is ignored.
        let mut other = ModbusRequest::new(3, ModbusProto::Rtu);
        other.generate_get_inputs(0, 5, &mut q).unwrap();
        assert_eq!(p.handle(&q, 0.0, &mut resp), Handled::Ignored);
    }

    #[test]
    fn load_broadcast_release_and_watchdog() {
        let mut p = proc();
        let start = p.axes()[0].encoder();
        let mut req = ModbusRequest::new(2, ModbusProto::Rtu);
        let mut q = FrameVec::new();
        let mut resp = FrameVec::new();
        // Unconfigured since boot: a MOVE is refused.
        let mv = [
            AxisCommandBlock {
                command: Command::Move.code(),
                seq: 8,
                target_pulses: start + 40,
                speed: 8000,
                accel: 167,
                decel: 167,
            },
            AxisCommandBlock::default(),
        ];
        req.generate_set_holdings_bulk(
            holding::AXIS_COMMAND_BASE,
            &bus_protocol::registers::both_axes_registers(&mv),
            &mut q,
        )
        .unwrap();
        assert_eq!(p.handle(&q, 0.0, &mut resp), Handled::Reply);
        assert_eq!(
            status(&mut p).axes[0].result,
            ExecResult::RejectedNotConfigured.code()
        );
        req.generate_set_holding(holding::WATCHDOG_MS, 500, &mut q)
            .unwrap();
        assert_eq!(p.handle(&q, 0.0, &mut resp), Handled::Reply);
        let blocks = [
            AxisCommandBlock {
                command: Command::Move.code(),
                seq: 9,
                target_pulses: start + 40,
                speed: 8000,
                accel: 167,
                decel: 167,
            },
            AxisCommandBlock::default(),
        ];
        let regs = bus_protocol::registers::both_axes_registers(&blocks);
        let mut req = ModbusRequest::new(2, ModbusProto::Rtu);
        let mut q = FrameVec::new();
        req.generate_set_holdings_bulk(holding::AXIS_COMMAND_BASE, &regs, &mut q)
            .unwrap();
        let mut resp = FrameVec::new();
        assert_eq!(p.handle(&q, 0.0, &mut resp), Handled::Reply);
        req.parse_ok(&resp).unwrap();
        assert!(status(&mut p).axes[0].flag(bus_protocol::registers::axis_flags::LOADED));
        let mut b = ModbusRequest::new(0, ModbusProto::Rtu);
        b.generate_set_holding(holding::RELEASE, 9, &mut q).unwrap();
        assert_eq!(p.handle(&q, 0.01, &mut resp), Handled::Broadcast);
        assert!(resp.is_empty());
        assert_eq!(p.last_effects.started, [true, false]);
        p.advance(0.3, 0.29);
        let s = status(&mut p);
        assert_eq!(s.axes[0].applied_seq, 9);
        assert!(s.axes[0].position_pulses > start);
        // No command for longer than the watchdog: the axis stops.
        p.advance(0.6, 0.3);
        p.advance(2.0, 1.4);
        let s = status(&mut p);
        assert_eq!(
            s.axes[0].stop_cause,
            bus_protocol::registers::StopCause::Watchdog.code()
        );
        assert_ne!(s.proc_flags & proc_flags::WATCHDOG_TRIPPED, 0);
    }

    #[test]
    fn step_table_loads_and_starts_each_processor_from_its_own_slice() {
        let p = AxisParams::from_rig(&Rig::paper_default(), 0.02, 2.4e-5);
        let mut procs: Vec<ControlProcessor> = (1..=3)
            .map(|u| ControlProcessor::new(u, 500, [Axis::new(p, 0.5), Axis::new(p, 0.5)]))
            .collect();
        let start = procs[0].axes()[0].encoder();
        let mv = |seq, d| AxisCommandBlock {
            command: Command::Move.code(),
            seq,
            target_pulses: start + d,
            speed: 8000,
            accel: 167,
            decel: 167,
        };
        let mut q = FrameVec::new();
        let mut resp = FrameVec::new();
        let mut b = ModbusRequest::new(0, ModbusProto::Rtu);
        b.generate_set_holding(holding::WATCHDOG_MS, 500, &mut q)
            .unwrap();
        for p in &mut procs {
            assert_eq!(p.handle(&q, 0.0, &mut resp), Handled::Broadcast);
        }
        // Units 1 and 2 get a MOVE each (their own target), unit 3 none; one release.
        let units = [
            [mv(4, 30), mv(4, -30)],
            [mv(4, 60), AxisCommandBlock::default()],
            [AxisCommandBlock::default(); 2],
        ];
        let mut regs = [0u16; bus_protocol::registers::MAX_WRITE_REGISTERS];
        let (addr, n) =
            bus_protocol::registers::step_table_frame(Some(4), 1, &units, &mut regs).unwrap();
        b.generate_set_holdings_bulk(addr, &regs[..n], &mut q)
            .unwrap();
        assert_eq!(status_at(&mut procs[0], 0.05).release_age_s(), None);
        for p in &mut procs {
            assert_eq!(p.handle(&q, 0.1, &mut resp), Handled::Broadcast);
            assert_eq!(p.last_effects.release, Some(4));
        }
        assert_eq!(procs[0].last_effects.started, [true, true]);
        assert_eq!(procs[1].last_effects.started, [true, false]);
        assert_eq!(procs[2].last_effects.started, [false, false]);
        // Its own clock: how long ago the release reached it, whenever it is read.
        let age = status_at(&mut procs[0], 0.35).release_age_s().unwrap();
        assert!((age - 0.25).abs() < 1e-9, "{age}");
        for p in &mut procs {
            p.advance(5.0, 4.9);
        }
        let end: Vec<[i32; 2]> = procs
            .iter_mut()
            .map(|p| {
                let s = status(p);
                assert_eq!(s.release_seq, 4);
                [s.axes[0].position_pulses, s.axes[1].position_pulses]
            })
            .collect();
        assert_eq!(
            end,
            [
                [start + 30, start - 30],
                [start + 60, start],
                [start, start]
            ]
        );
        // A slice reads back as the blocks at 0x0100; other slices read 0.
        let mut r = ModbusRequest::new(2, ModbusProto::Rtu);
        let slice = holding::step_slice(2).unwrap();
        r.generate_get_holdings(slice - 16, 32, &mut q).unwrap();
        assert_eq!(procs[1].handle(&q, 5.0, &mut resp), Handled::Reply);
        let data = r.parse_slice(&resp).unwrap();
        let words: Vec<u16> = data
            .chunks(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect();
        assert_eq!(&words[..16], &[0; 16]);
        assert_eq!(&words[16..23], &mv(4, 60).to_registers());
        // Past the table: illegal address, nothing stored.
        r.generate_set_holdings_bulk(holding::STEP_TABLE_END - 1, &[1, 2], &mut q)
            .unwrap();
        assert_eq!(procs[1].handle(&q, 5.0, &mut resp), Handled::Reply);
        assert_eq!(resp[1], 0x90);
        assert_eq!(resp[2], 0x02);
    }

    #[test]
    fn illegal_addresses_give_exceptions() {
        let mut p = proc();
        let mut req = ModbusRequest::new(2, ModbusProto::Rtu);
        let mut q = FrameVec::new();
        req.generate_get_holdings(0x0002, 3, &mut q).unwrap();
        let mut resp = FrameVec::new();
        assert_eq!(p.handle(&q, 0.0, &mut resp), Handled::Reply);
        assert_eq!(resp[1], 0x83);
        assert_eq!(resp[2], 0x02);
        req.generate_get_coils(0, 3, &mut q).unwrap();
        assert_eq!(p.handle(&q, 0.0, &mut resp), Handled::Reply);
        assert_eq!(resp[1], 0x81);
    }

    #[test]
    fn reboot_resets_state() {
        let mut p = proc();
        let mut req = ModbusRequest::new(2, ModbusProto::Rtu);
        let mut q = FrameVec::new();
        req.generate_set_holding(holding::WATCHDOG_MS, 300, &mut q)
            .unwrap();
        let mut resp = FrameVec::new();
        p.handle(&q, 0.0, &mut resp);
        assert_ne!(status(&mut p).proc_flags & proc_flags::CONFIGURED, 0);
        p.reboot();
        let s = status(&mut p);
        assert_eq!(s.boot_count, 2);
        assert_eq!(s.proc_flags & proc_flags::CONFIGURED, 0);
        assert_eq!(s.axes[0].position_pulses, 0);
    }
}
