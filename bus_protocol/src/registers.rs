//! The register map of one emulated PMC-2(98)H control processor (two axes) and its
//! HS-330-05 drive modules, as documented in `docs/bus.md`. This module is the single
//! source of the map: the slave, the master and the documentation tests use it.
//!
//! Addresses are Modbus protocol addresses (0-based). Input registers (function 04) carry
//! identity and status, holding registers (functions 03, 06, 16) carry configuration and
//! commands. 32-bit values take two registers, high word first.

/// Identity value in input register [`input::PROCESSOR_ID`].
pub const PROCESSOR_ID: u16 = 0x2098;
/// Major version of this register map: a master refuses any other major version.
pub const MAP_VERSION_MAJOR: u8 = 1;
/// Minor version: additions that keep every documented register where it is. 1.1 added
/// the step table ([`holding::STEP_RELEASE`]), 1.2 the release age
/// ([`input::RELEASE_AGE`]) at the end of the status block.
pub const MAP_VERSION_MINOR: u8 = 2;
/// The map version as it appears in input register [`input::MAP_VERSION`].
pub const MAP_VERSION: u16 = ((MAP_VERSION_MAJOR as u16) << 8) | MAP_VERSION_MINOR as u16;
/// Axes per control processor.
pub const AXES_PER_UNIT: usize = 2;
/// Seconds per count of [`input::RELEASE_AGE`] (0.1 ms).
pub const RELEASE_AGE_UNIT_S: f64 = 1e-4;
/// [`input::RELEASE_AGE`] with no release since boot, or one longer ago than it counts.
pub const RELEASE_AGE_NONE: u16 = u16::MAX;
/// Modbus broadcast address: every processor executes the write, none replies.
pub const BROADCAST_UNIT: u8 = 0;
/// First unit id; processor `u` (0-based) answers to unit id `FIRST_UNIT + u`.
pub const FIRST_UNIT: u8 = 1;
/// Speed registers count in hundredths of a pulse per second.
pub const SPEED_SCALE: f64 = 100.0;
/// Most registers one function-16 frame writes (Modbus: a byte count of at most 246).
pub const MAX_WRITE_REGISTERS: usize = 123;

/// Input registers (function 04, read-only).
pub mod input {
    /// [`super::PROCESSOR_ID`].
    pub const PROCESSOR_ID: u16 = 0x0000;
    /// [`super::MAP_VERSION`]: major in the high byte, minor in the low byte.
    pub const MAP_VERSION: u16 = 0x0001;
    /// Number of axes (2).
    pub const AXIS_COUNT: u16 = 0x0002;
    /// The unit id this processor answers to.
    pub const UNIT_ID: u16 = 0x0003;
    /// Firmware (emulator) revision.
    pub const FIRMWARE: u16 = 0x0004;
    /// Registers in the identity block starting at 0.
    pub const IDENTITY_LEN: u16 = 5;

    /// First register of the status block read every bus cycle.
    pub const STATUS_BASE: u16 = 0x0010;
    /// Boots since power-on: a change means the processor rebooted and lost its state.
    pub const BOOT_COUNT: u16 = 0x0010;
    /// Sequence number of the last release (register `holding::RELEASE`) received.
    pub const RELEASE_SEQ: u16 = 0x0011;
    /// Processor flags, see [`super::proc_flags`].
    pub const PROC_FLAGS: u16 = 0x0012;
    /// Frames seen on the line with a bad CRC or broken framing since boot (saturates).
    pub const RX_ERRORS: u16 = 0x0013;
    /// First register of axis 0's status; axis `a` starts at `AXIS_STATUS_BASE + a * AXIS_STATUS_STRIDE`.
    pub const AXIS_STATUS_BASE: u16 = 0x0014;
    /// Registers per axis status.
    pub const AXIS_STATUS_STRIDE: u16 = 10;
    /// Time since the last release started this processor's axes, in
    /// [`super::RELEASE_AGE_UNIT_S`] of the processor's own clock, at the moment the
    /// block is read (saturates; [`super::RELEASE_AGE_NONE`] when none since boot). A
    /// master's own clock says when it sent the release, not when the processor acted on
    /// it: a line, adapter or processor that holds the frame up starts the axes later.
    pub const RELEASE_AGE: u16 = AXIS_STATUS_BASE + 2 * AXIS_STATUS_STRIDE;
    /// Registers in the whole status block (header, both axes, the release age).
    pub const STATUS_LEN: u16 = 4 + 2 * AXIS_STATUS_STRIDE + 1;

    /// Offsets inside one axis status.
    pub mod axis {
        /// Actual position from the encoder, pulses, i32 high word.
        pub const POSITION_HI: u16 = 0;
        /// Actual position, low word.
        pub const POSITION_LO: u16 = 1;
        /// Pulses left to the target of the running move, i32 high word.
        pub const PULSES_LEFT_HI: u16 = 2;
        /// Pulses left, low word.
        pub const PULSES_LEFT_LO: u16 = 3;
        /// [`crate::registers::MotionState`].
        pub const MOTION_STATE: u16 = 4;
        /// [`crate::registers::StopCause`].
        pub const STOP_CAUSE: u16 = 5;
        /// [`crate::registers::ExecResult`] of the last command.
        pub const RESULT: u16 = 6;
        /// Flags, see [`crate::registers::axis_flags`].
        pub const FLAGS: u16 = 7;
        /// Sequence number of the last command this axis applied.
        pub const APPLIED_SEQ: u16 = 8;
        /// [`crate::registers::AlarmCode`].
        pub const ALARM_CODE: u16 = 9;
    }
}

/// Holding registers (functions 03, 06, 16).
pub mod holding {
    /// Communication watchdog, milliseconds (0 disables it). An axis decelerates to a stop
    /// when no valid command reached it for this long.
    pub const WATCHDOG_MS: u16 = 0x0000;
    /// Writing a sequence number here releases every loaded MOVE whose SEQ equals it.
    /// Written by broadcast (unit 0) so that all axes start together.
    pub const RELEASE: u16 = 0x0001;
    /// Registers in the processor block starting at 0.
    pub const PROCESSOR_LEN: u16 = 2;

    /// First register of axis 0's command block; axis `a` starts at
    /// `AXIS_COMMAND_BASE + a * AXIS_COMMAND_STRIDE`.
    pub const AXIS_COMMAND_BASE: u16 = 0x0100;
    /// Registers between the two axes' command blocks.
    pub const AXIS_COMMAND_STRIDE: u16 = 8;
    /// Registers used in one command block.
    pub const AXIS_COMMAND_LEN: u16 = 7;
    /// Registers written to load both axes in one frame (axis 0 block, its reserved word,
    /// axis 1 block).
    pub const BOTH_AXES_COMMAND_LEN: u16 = AXIS_COMMAND_STRIDE + AXIS_COMMAND_LEN;

    /// The step table (map 1.1): one function-16 frame written by broadcast carries every
    /// processor's two command blocks and the release, so one frame loads and starts every
    /// axis at the same instant. Its first register releases like [`RELEASE`], after the
    /// frame's command blocks were executed; every processor acts on the release even when
    /// the frame does not cover its own slice.
    pub const STEP_RELEASE: u16 = 0x0200;
    /// First register of unit id 1's slice; unit id `u` starts at
    /// `STEP_SLICE_BASE + (u - 1) * STEP_SLICE_LEN`. A slice is laid out as
    /// `AXIS_COMMAND_BASE..+STEP_SLICE_LEN` (both command blocks, each with its reserved
    /// word), and a write to it acts as a write there.
    pub const STEP_SLICE_BASE: u16 = 0x0201;
    /// Registers per slice.
    pub const STEP_SLICE_LEN: u16 = 2 * AXIS_COMMAND_STRIDE;
    /// Unit ids with a slice: 1..=24 (48 axes, the largest rig).
    pub const STEP_TABLE_UNITS: u16 = 24;
    /// One past the table's last register.
    pub const STEP_TABLE_END: u16 = STEP_SLICE_BASE + STEP_TABLE_UNITS * STEP_SLICE_LEN;
    /// Most slices one frame carries besides the release (a function-16 frame holds at
    /// most [`super::MAX_WRITE_REGISTERS`]).
    pub const STEP_SLICES_PER_FRAME: usize =
        (super::MAX_WRITE_REGISTERS - 1) / STEP_SLICE_LEN as usize;

    /// First register of unit id `unit`'s slice of the step table, if it has one.
    pub const fn step_slice(unit: u8) -> Option<u16> {
        if unit == 0 || unit as u16 > STEP_TABLE_UNITS {
            None
        } else {
            Some(STEP_SLICE_BASE + (unit as u16 - 1) * STEP_SLICE_LEN)
        }
    }

    /// Offsets inside one axis command block.
    pub mod axis {
        /// [`crate::registers::Command`] code; writing it executes (or loads) the command with
        /// the block's values after the whole frame has been stored.
        pub const COMMAND: u16 = 0;
        /// Sequence number chosen by the master.
        pub const SEQ: u16 = 1;
        /// Target position, pulses, i32 high word.
        pub const TARGET_HI: u16 = 2;
        /// Target position, low word.
        pub const TARGET_LO: u16 = 3;
        /// Speed, hundredths of a pulse per second.
        pub const SPEED: u16 = 4;
        /// Acceleration, pulses per second squared.
        pub const ACCEL: u16 = 5;
        /// Deceleration, pulses per second squared.
        pub const DECEL: u16 = 6;
        /// Reserved (reads 0, writes ignored).
        pub const RESERVED: u16 = 7;
    }
}

/// Bits of `input::PROC_FLAGS`.
pub mod proc_flags {
    /// The watchdog register was written since boot (a master configured this processor).
    pub const CONFIGURED: u16 = 1 << 0;
    /// The watchdog stopped at least one axis since the last valid command.
    pub const WATCHDOG_TRIPPED: u16 = 1 << 1;
}

/// Bits of an axis's FLAGS register.
pub mod axis_flags {
    /// Stopped at the target, encoder within one pulse of it (HS-330-05 in-position).
    pub const IN_POSITION: u16 = 1 << 0;
    /// Following error beyond its limit (HS-330-05 overflow).
    pub const OVERFLOW: u16 = 1 << 1;
    /// Alarm raised (see ALARM_CODE); commands are rejected until RESET_ALARM.
    pub const ALARM: u16 = 1 << 2;
    /// The member sits on a mechanical limit.
    pub const LIMIT: u16 = 1 << 3;
    /// The pulse generator is running.
    pub const MOVING: u16 = 1 << 4;
    /// The communication watchdog stopped this axis (cleared by the next accepted command).
    pub const WATCHDOG: u16 = 1 << 5;
    /// A MOVE is loaded and waits for its release.
    pub const LOADED: u16 = 1 << 6;
}

macro_rules! code_enum {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $var:ident = $val:expr),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        #[repr(u16)]
        pub enum $name { $($(#[$vm])* $var = $val),+ }
        impl $name {
            /// The register value.
            pub const fn code(self) -> u16 { self as u16 }
            /// Decodes a register value; `None` for a value outside the map.
            pub const fn from_code(v: u16) -> Option<Self> {
                match v { $($val => Some(Self::$var),)+ _ => None }
            }
            /// Every value, in code order.
            pub const ALL: &'static [Self] = &[$(Self::$var),+];
        }
    };
}

code_enum!(
    /// Axis commands (holding register COMMAND).
    Command {
        /// Nothing (the block's values are stored only).
        None = 0,
        /// Move at constant speed to TARGET with ACCEL/DECEL ramps. Loaded; starts on release.
        Move = 1,
        /// Change the running move's speed to SPEED at once.
        ChangeSpeed = 2,
        /// Decelerate to a stop at DECEL at once (or the configured deceleration if DECEL is 0).
        DecelStop = 3,
        /// Stop the pulse generator at once.
        StopNow = 4,
        /// Clear a latched alarm and the overflow and watchdog flags.
        ResetAlarm = 5,
        /// Set the actual position counter to TARGET (axis stopped only).
        PresetPosition = 6,
    }
);

code_enum!(
    /// Motion state (input register MOTION_STATE).
    MotionState {
        Stopped = 0,
        /// Stopped, a MOVE is loaded and waits for its release.
        Loaded = 1,
        Accelerating = 2,
        ConstantSpeed = 3,
        Decelerating = 4,
    }
);

code_enum!(
    /// How the axis last stopped (input register STOP_CAUSE).
    StopCause {
        /// Not stopped since boot, or moving.
        None = 0,
        /// Reached its target.
        Done = 1,
        /// Decelerated to a stop on a DECEL_STOP command.
        Decelerated = 2,
        /// Stopped at once on a STOP_NOW command.
        Immediate = 3,
        /// Hit a mechanical limit.
        Limit = 4,
        /// Stopped by an alarm (drive fault or overflow).
        Alarm = 5,
        /// Decelerated by the communication watchdog.
        Watchdog = 6,
    }
);

code_enum!(
    /// Execution result of the last command (input register RESULT).
    ExecResult {
        None = 0,
        /// Loaded (MOVE) or applied (every other command).
        Accepted = 1,
        /// The released MOVE is running.
        Running = 2,
        /// The MOVE reached its target.
        Completed = 3,
        /// The MOVE stopped before its target (stop command, limit, alarm, watchdog).
        Aborted = 4,
        /// Rejected: an alarm is latched.
        RejectedAlarm = 5,
        /// Rejected: a parameter is out of range (speed 0 or above the motor's, ramp 0).
        RejectedParameter = 6,
        /// Rejected: unknown command code.
        RejectedCommand = 7,
        /// A loaded MOVE was discarded: a release carried another sequence number.
        RejectedStale = 8,
        /// Rejected: the command needs a stopped axis.
        RejectedMoving = 9,
        /// Rejected: no master configured the processor since it booted (WATCHDOG_MS not
        /// written): after a reboot the position reference is lost, so it refuses to move.
        RejectedNotConfigured = 10,
    }
);

code_enum!(
    /// Alarm cause (input register ALARM_CODE).
    AlarmCode {
        None = 0,
        /// Following error beyond its limit (overflow).
        FollowingError = 1,
        /// The drive module raised an alarm (overcurrent, driver fault).
        DriveFault = 2,
    }
);

/// One axis's command block as written to the holding registers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct AxisCommandBlock {
    pub command: u16,
    pub seq: u16,
    pub target_pulses: i32,
    /// Hundredths of a pulse per second.
    pub speed: u16,
    /// Pulses per second squared.
    pub accel: u16,
    /// Pulses per second squared.
    pub decel: u16,
}

impl AxisCommandBlock {
    /// The block's registers in map order.
    pub fn to_registers(&self) -> [u16; holding::AXIS_COMMAND_LEN as usize] {
        let (hi, lo) = split_i32(self.target_pulses);
        [
            self.command,
            self.seq,
            hi,
            lo,
            self.speed,
            self.accel,
            self.decel,
        ]
    }

    /// Decodes a block from its registers.
    pub fn from_registers(r: &[u16; holding::AXIS_COMMAND_LEN as usize]) -> Self {
        Self {
            command: r[0],
            seq: r[1],
            target_pulses: join_i32(r[2], r[3]),
            speed: r[4],
            accel: r[5],
            decel: r[6],
        }
    }
}

/// Both axes' command blocks as one contiguous write starting at `holding::AXIS_COMMAND_BASE`.
pub fn both_axes_registers(
    blocks: &[AxisCommandBlock; AXES_PER_UNIT],
) -> [u16; holding::BOTH_AXES_COMMAND_LEN as usize] {
    let mut out = [0u16; holding::BOTH_AXES_COMMAND_LEN as usize];
    out[..7].copy_from_slice(&blocks[0].to_registers());
    out[8..15].copy_from_slice(&blocks[1].to_registers());
    out
}

/// One frame of the step table: the release word `release` (when `Some`) followed by the
/// slices of `units.len()` consecutive unit ids from `first_unit`, written into `out`.
/// Returns (start address, registers used); `None` when they do not fit in one frame or
/// the table.
pub fn step_table_frame(
    release: Option<u16>,
    first_unit: u8,
    units: &[[AxisCommandBlock; AXES_PER_UNIT]],
    out: &mut [u16; MAX_WRITE_REGISTERS],
) -> Option<(u16, usize)> {
    let slice = usize::from(holding::STEP_SLICE_LEN);
    let head = usize::from(release.is_some());
    let len = head + units.len() * slice;
    let last = usize::from(first_unit) + units.len();
    if units.is_empty()
        || len > MAX_WRITE_REGISTERS
        || last > usize::from(holding::STEP_TABLE_UNITS) + 1
    {
        return None;
    }
    let first = holding::step_slice(first_unit)?;
    if let Some(seq) = release {
        if first != holding::STEP_SLICE_BASE {
            return None;
        }
        out[0] = seq;
    }
    for (k, blocks) in units.iter().enumerate() {
        let at = head + k * slice;
        out[at..at + usize::from(holding::BOTH_AXES_COMMAND_LEN)]
            .copy_from_slice(&both_axes_registers(blocks));
        out[at + usize::from(holding::BOTH_AXES_COMMAND_LEN)] = 0;
    }
    let start = if release.is_some() {
        holding::STEP_RELEASE
    } else {
        first
    };
    Some((start, len))
}

/// One axis's status as read from the input registers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct AxisStatusRegs {
    pub position_pulses: i32,
    pub pulses_left: i32,
    pub motion_state: u16,
    pub stop_cause: u16,
    pub result: u16,
    pub flags: u16,
    pub applied_seq: u16,
    pub alarm_code: u16,
}

impl AxisStatusRegs {
    /// The status's registers in map order.
    pub fn to_registers(&self) -> [u16; input::AXIS_STATUS_STRIDE as usize] {
        let (ph, pl) = split_i32(self.position_pulses);
        let (lh, ll) = split_i32(self.pulses_left);
        [
            ph,
            pl,
            lh,
            ll,
            self.motion_state,
            self.stop_cause,
            self.result,
            self.flags,
            self.applied_seq,
            self.alarm_code,
        ]
    }

    /// Decodes a status from its registers.
    pub fn from_registers(r: &[u16]) -> Option<Self> {
        if r.len() < input::AXIS_STATUS_STRIDE as usize {
            return None;
        }
        Some(Self {
            position_pulses: join_i32(r[0], r[1]),
            pulses_left: join_i32(r[2], r[3]),
            motion_state: r[4],
            stop_cause: r[5],
            result: r[6],
            flags: r[7],
            applied_seq: r[8],
            alarm_code: r[9],
        })
    }

    /// True when `bit` (one of [`axis_flags`]) is set.
    pub fn flag(&self, bit: u16) -> bool {
        self.flags & bit != 0
    }
}

/// The whole status block of one processor (input registers `STATUS_BASE..+STATUS_LEN`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct UnitStatusRegs {
    pub boot_count: u16,
    pub release_seq: u16,
    pub proc_flags: u16,
    pub rx_errors: u16,
    pub axes: [AxisStatusRegs; AXES_PER_UNIT],
    pub release_age: u16,
}

impl UnitStatusRegs {
    /// Decodes the block; `None` when `r` is shorter than `input::STATUS_LEN`.
    pub fn from_registers(r: &[u16]) -> Option<Self> {
        if r.len() < input::STATUS_LEN as usize {
            return None;
        }
        let s = input::AXIS_STATUS_STRIDE as usize;
        Some(Self {
            boot_count: r[0],
            release_seq: r[1],
            proc_flags: r[2],
            rx_errors: r[3],
            axes: [
                AxisStatusRegs::from_registers(&r[4..4 + s])?,
                AxisStatusRegs::from_registers(&r[4 + s..4 + 2 * s])?,
            ],
            release_age: r[4 + 2 * s],
        })
    }

    /// The release age in seconds of the processor's clock; `None` when it has none.
    pub fn release_age_s(&self) -> Option<f64> {
        (self.release_age != RELEASE_AGE_NONE)
            .then(|| f64::from(self.release_age) * RELEASE_AGE_UNIT_S)
    }
}

/// [`input::RELEASE_AGE`] for a release `age_s` seconds ago (`None`: no release).
pub fn release_age_register(age_s: Option<f64>) -> u16 {
    match age_s {
        Some(a) if a.is_finite() && a >= 0.0 => {
            let counts = (a / RELEASE_AGE_UNIT_S).round();
            if counts < f64::from(RELEASE_AGE_NONE) {
                counts as u16
            } else {
                RELEASE_AGE_NONE
            }
        }
        _ => RELEASE_AGE_NONE,
    }
}

/// The identity block (input registers `0..IDENTITY_LEN`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Identity {
    pub processor_id: u16,
    pub map_version: u16,
    pub axis_count: u16,
    pub unit_id: u16,
    pub firmware: u16,
}

impl Identity {
    /// Decodes the block; `None` when `r` is shorter than `input::IDENTITY_LEN`.
    pub fn from_registers(r: &[u16]) -> Option<Self> {
        if r.len() < input::IDENTITY_LEN as usize {
            return None;
        }
        Some(Self {
            processor_id: r[0],
            map_version: r[1],
            axis_count: r[2],
            unit_id: r[3],
            firmware: r[4],
        })
    }

    /// Major version of the map this processor speaks.
    pub fn map_major(&self) -> u8 {
        (self.map_version >> 8) as u8
    }

    /// Minor version.
    pub fn map_minor(&self) -> u8 {
        (self.map_version & 0xff) as u8
    }
}

/// Splits an i32 into (high, low) register words.
pub fn split_i32(v: i32) -> (u16, u16) {
    let u = v as u32;
    ((u >> 16) as u16, (u & 0xffff) as u16)
}

/// Joins (high, low) register words into an i32.
pub fn join_i32(hi: u16, lo: u16) -> i32 {
    (((hi as u32) << 16) | lo as u32) as i32
}

/// Unit id of processor `unit_index` (0-based).
pub fn unit_id(unit_index: usize) -> u8 {
    FIRST_UNIT + unit_index as u8
}

/// (unit index, axis on that unit) of actuator `actuator` (0-based, chain order).
pub fn actuator_location(actuator: usize) -> (usize, usize) {
    (actuator / AXES_PER_UNIT, actuator % AXES_PER_UNIT)
}

/// Processors needed for `actuators` axes.
pub fn units_for(actuators: usize) -> usize {
    actuators.div_ceil(AXES_PER_UNIT)
}

/// What one control step puts on the line (`docs/bus.md`, "The synchronised start").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StepTraffic {
    /// Bytes of every frame, requests and replies.
    pub bytes: usize,
    /// Frames, each followed by the 3.5-character silence.
    pub frames: usize,
}

/// The traffic of one step on `units` processors (map 1.1): the step table written by
/// broadcast (the release and every processor's slice, split into frames of at most
/// [`holding::STEP_SLICES_PER_FRAME`] slices; broadcasts get no reply), then per processor an
/// 8-byte status read and its reply (13 frames for the paper's 6 processors).
pub fn step_traffic(units: usize) -> StepTraffic {
    let table_frames = units.div_ceil(holding::STEP_SLICES_PER_FRAME);
    // Function 16: unit, function, start, count, byte count, CRC (9 bytes) + the registers.
    let table_bytes = table_frames * 9 + 2 * (1 + units * usize::from(holding::STEP_SLICE_LEN));
    let read = 8;
    let reply = 5 + 2 * usize::from(input::STATUS_LEN);
    StepTraffic {
        bytes: table_bytes + units * (read + reply),
        frames: table_frames + 2 * units,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_of_the_paper_rig_is_13_frames() {
        let t = step_traffic(units_for(12));
        assert_eq!(t.frames, 13);
        // One status block per processor, read back, dominates; the table is one frame.
        assert_eq!(
            t.bytes,
            9 + 2 * (1 + 6 * usize::from(holding::STEP_SLICE_LEN))
                + 6 * (8 + 5 + 2 * usize::from(input::STATUS_LEN))
        );
    }

    #[test]
    fn i32_round_trip() {
        for v in [0, 1, -1, 18_333, -20_000, i32::MAX, i32::MIN] {
            let (h, l) = split_i32(v);
            assert_eq!(join_i32(h, l), v);
        }
    }

    #[test]
    fn blocks_round_trip() {
        let b = AxisCommandBlock {
            command: Command::Move.code(),
            seq: 7,
            target_pulses: -5,
            speed: 9167,
            accel: 167,
            decel: 167,
        };
        assert_eq!(AxisCommandBlock::from_registers(&b.to_registers()), b);
        let both = both_axes_registers(&[b, b]);
        assert_eq!(both[7], 0);
        assert_eq!(&both[8..15], &b.to_registers());
    }

    #[test]
    fn codes_round_trip() {
        for c in Command::ALL {
            assert_eq!(Command::from_code(c.code()), Some(*c));
        }
        assert_eq!(StopCause::from_code(99), None);
        assert_eq!(MAP_VERSION, 0x0102);
    }

    #[test]
    fn the_release_age_ends_the_status_block_and_saturates() {
        assert_eq!(input::RELEASE_AGE, 0x0028);
        assert_eq!(
            input::STATUS_BASE + input::STATUS_LEN,
            input::RELEASE_AGE + 1
        );
        assert_eq!(release_age_register(Some(0.0123)), 123);
        assert_eq!(release_age_register(Some(6.5534)), 65534);
        assert_eq!(release_age_register(Some(7.0)), RELEASE_AGE_NONE);
        for bad in [None, Some(-1.0), Some(f64::NAN)] {
            assert_eq!(release_age_register(bad), RELEASE_AGE_NONE);
        }
        let mut r = [0u16; input::STATUS_LEN as usize];
        r[usize::from(input::RELEASE_AGE - input::STATUS_BASE)] = 250;
        let st = UnitStatusRegs::from_registers(&r).unwrap();
        assert_eq!(st.release_age_s(), Some(0.025));
        r[usize::from(input::RELEASE_AGE - input::STATUS_BASE)] = RELEASE_AGE_NONE;
        assert_eq!(
            UnitStatusRegs::from_registers(&r).unwrap().release_age_s(),
            None
        );
    }

    #[test]
    fn step_table_frames() {
        let b = AxisCommandBlock {
            command: Command::Move.code(),
            seq: 3,
            target_pulses: 70_000,
            speed: 100,
            accel: 1,
            decel: 2,
        };
        let units = [[b, AxisCommandBlock::default()]; 6];
        let mut out = [0u16; MAX_WRITE_REGISTERS];
        // The paper's rig: one frame, the release then six slices.
        let (start, len) = step_table_frame(Some(3), 1, &units, &mut out).unwrap();
        assert_eq!((start, len), (holding::STEP_RELEASE, 97));
        assert_eq!(out[0], 3);
        for u in 0..6 {
            let at = 1 + 16 * u;
            assert_eq!(&out[at..at + 7], &b.to_registers());
            assert_eq!(out[at + 7], 0);
            assert_eq!(&out[at + 8..at + 16], &[0; 8]);
        }
        assert_eq!(holding::step_slice(6), Some(0x0201 + 5 * 16));
        // Without the release a frame starts at its first unit's slice.
        let (start, len) = step_table_frame(None, 8, &units, &mut out).unwrap();
        assert_eq!((start, len), (holding::step_slice(8).unwrap(), 96));
        // Seven slices fit with the release, eight do not; nothing past unit 24.
        assert_eq!(holding::STEP_SLICES_PER_FRAME, 7);
        let eight = [[b; 2]; 8];
        assert!(step_table_frame(Some(1), 1, &eight[..7], &mut out).is_some());
        assert!(step_table_frame(Some(1), 1, &eight, &mut out).is_none());
        assert!(step_table_frame(None, 18, &eight[..7], &mut out).is_some());
        assert!(step_table_frame(None, 19, &eight[..7], &mut out).is_none());
        assert!(step_table_frame(Some(1), 2, &eight[..1], &mut out).is_none());
        assert!(step_table_frame(None, 0, &eight[..1], &mut out).is_none());
        assert_eq!(holding::step_slice(25), None);
    }

    #[test]
    fn actuator_mapping() {
        assert_eq!(actuator_location(0), (0, 0));
        assert_eq!(actuator_location(11), (5, 1));
        assert_eq!(units_for(12), 6);
        assert_eq!(units_for(3), 2);
        assert_eq!(unit_id(5), 6);
    }
}
