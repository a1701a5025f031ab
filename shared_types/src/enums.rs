//! Enums and bit sets of the contract.
//!
//! Payloads store them as raw `u32` (any bit pattern in shared memory is then a valid `u32`);
//! the checked conversions here turn a bad value into a [`ContractError`]. The value 0 is never
//! a valid enum variant, so a zeroed payload is always rejected.

use core::fmt;

use crate::ContractError;

macro_rules! contract_enum {
    (
        $(#[$meta:meta])*
        $name:ident {
            $( $(#[$vmeta:meta])* $variant:ident = $value:literal => $text:literal, )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name {
            $( $(#[$vmeta])* $variant = $value, )+
        }

        impl $name {
            /// All variants, in value order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// Checked conversion from the raw value stored in shared memory.
            pub const fn from_raw(raw: u32) -> Result<Self, ContractError> {
                match raw {
                    $( $value => Ok(Self::$variant), )+
                    _ => Err(ContractError::BadEnum { name: stringify!($name), value: raw }),
                }
            }

            /// The raw value to store in a payload.
            pub const fn raw(self) -> u32 {
                self as u32
            }

            /// A short lower-case name (logs, `vgt status`).
            pub const fn as_str(self) -> &'static str {
                match self {
                    $( Self::$variant => $text, )+
                }
            }
        }

        impl TryFrom<u32> for $name {
            type Error = ContractError;
            fn try_from(raw: u32) -> Result<Self, ContractError> {
                Self::from_raw(raw)
            }
        }

        impl From<$name> for u32 {
            fn from(value: $name) -> u32 {
                value.raw()
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}

contract_enum! {
    /// Which payload a [`crate::Header`] belongs to (`Header::payload`).
    PayloadId {
        /// [`crate::ActuatorState`]
        ActuatorState = 1 => "actuator_state",
        /// [`crate::JointRates`]
        JointRates = 2 => "joint_rates",
        /// [`crate::Verdict`]
        Verdict = 3 => "verdict",
        /// [`crate::SupervisorStatus`]
        SupervisorStatus = 4 => "supervisor_status",
        /// [`crate::GroundTruth`]
        GroundTruth = 5 => "ground_truth",
        /// [`crate::Control`]
        Control = 6 => "control",
        /// [`crate::RunInfo`]
        RunInfo = 7 => "run_info",
        /// [`crate::FaultRequest`]
        FaultRequest = 8 => "fault_request",
        /// [`crate::SimulatorCheckpoint`]
        SimulatorCheckpoint = 9 => "simulator_checkpoint",
    }
}

contract_enum! {
    /// The supervisor's decision on one step's command.
    VerdictKind {
        /// Execute the rates as computed (`scale` = 1, no reasons).
        Approved = 1 => "approved",
        /// Execute the rates scaled by `scale` (0 < scale < 1, reasons say why).
        Scaled = 2 => "scaled",
        /// Do not execute: decelerate the axes to a stop (rates 0, reasons say why).
        Held = 3 => "held",
        /// Emergency stop, latched until an explicit reset (rates 0, reasons say why).
        EmergencyStop = 4 => "emergency_stop",
    }
}

contract_enum! {
    /// The supervisor's mode.
    SupervisorMode {
        /// Waiting for its peers and the first actuator state.
        Starting = 1 => "starting",
        /// Checking and approving commands.
        Running = 2 => "running",
        /// Holding (a check failed or a peer is silent); resumes by itself when it clears.
        Holding = 3 => "holding",
        /// Emergency stop latched: only a [`ControlCommand::Reset`] leaves it.
        EmergencyStop = 4 => "emergency_stop",
        /// Orderly shutdown in progress.
        Stopping = 5 => "stopping",
    }
}

contract_enum! {
    /// The docking scenario's stage (`docs/model.md`, "The docking scenario").
    ScenarioStage {
        /// No motion commanded yet.
        Idle = 1 => "idle",
        /// Stage 1: bring the docking plane near the port without inverse kinematics.
        Approach = 2 => "approach",
        /// Stage 2: dock under inverse kinematics.
        Docking = 3 => "docking",
        /// Docked within tolerance: rates are zero from now on.
        Docked = 4 => "docked",
        /// The scenario gave up (workspace left, singular, ...).
        Aborted = 5 => "aborted",
    }
}

contract_enum! {
    /// How a scenario ended ([`crate::SimulatorCheckpoint::outcome`]; 0 there: not yet).
    RunOutcome {
        /// Every port reached within tolerance.
        Docked = 1 => "docked",
        /// The self-motion pattern ran its full duration.
        PatternCompleted = 2 => "pattern-completed",
        /// The task Jacobian stayed singular.
        Singular = 3 => "singular",
        /// The error stopped shrinking: out of reach.
        Unreachable = 4 => "unreachable",
        /// The error stopped shrinking with actuators at their stroke limits.
        Limit = 5 => "limit",
        /// The scenario's time limit passed.
        Timeout = 6 => "timeout",
    }
}

contract_enum! {
    /// A request on the `control` service.
    ControlCommand {
        /// Clear the supervisor's latched faults (`vgt reset`).
        Reset = 1 => "reset",
        /// Operator emergency stop.
        EmergencyStop = 2 => "emergency_stop",
        /// Orderly stop of the whole trio.
        Shutdown = 3 => "shutdown",
    }
}

contract_enum! {
    /// Where a launched run is in its life ([`crate::RunInfo`]).
    RunState {
        /// The processes are being started.
        Starting = 1 => "starting",
        /// Every process is up; the scenario runs.
        Running = 2 => "running",
        /// The run ends: the processes are being stopped.
        Stopping = 3 => "stopping",
    }
}

contract_enum! {
    /// What is on the other end of the run's serial line ([`crate::RunInfo`]).
    BusKind {
        /// The rig emulator, on a pseudo-terminal started by the launcher.
        Emulator = 1 => "emulator",
        /// A serial device: the real drives.
        Device = 2 => "device",
    }
}

contract_enum! {
    /// A fault the rig emulator can inject ([`crate::FaultRequest`]; the emulator's fault
    /// language, `rig_emulator::faults`).
    FaultKind {
        /// Corrupt this fraction of replies (`rate`).
        Crc = 1 => "crc",
        /// Flip a bit in this fraction of requests (`rate`).
        Noise = 2 => "noise",
        /// Execute but do not answer this fraction of requests (`rate`).
        Drop = 3 => "drop",
        /// Answer this fraction of requests (`rate`) `seconds` late.
        Late = 4 => "late",
        /// Processor `target` (unit id) hears nothing (`on`) or again (`on` = 0).
        Silent = 5 => "silent",
        /// Axis `target` does not move (`on`) or moves again (`on` = 0).
        Stuck = 6 => "stuck",
        /// The drive of axis `target` raises an alarm now.
        Alarm = 7 => "alarm",
        /// The encoder of axis `target` jumps by `amount` pulses.
        Glitch = 8 => "glitch",
        /// Processor `target` loses power for `seconds`.
        Reboot = 9 => "reboot",
        /// `amount` random bytes appear on the line now.
        Garbage = 10 => "garbage",
        /// Every fault off.
        Clear = 11 => "clear",
    }
}

contract_enum! {
    /// What became of the last [`crate::FaultRequest`] ([`crate::RunInfo`]).
    FaultOutcome {
        /// The emulator took it.
        Applied = 1 => "applied",
        /// The launcher refused it (no emulator in the run, or a target the rig lacks).
        Refused = 2 => "refused",
        /// The emulator did not acknowledge it in time.
        Unanswered = 3 => "unanswered",
    }
}

contract_enum! {
    /// The event ids used on the contract's event services (`EventId` values).
    Notification {
        /// A new sample was published on the publish-subscribe service of the same name.
        Sample = 1 => "sample",
        /// A notifier (a peer's port) was created (`notifier_created_event`).
        PortCreated = 2 => "port_created",
        /// A notifier was dropped (`notifier_dropped_event`).
        PortDropped = 3 => "port_dropped",
        /// A notifier's process died and its resources were cleaned (`notifier_dead_event`).
        PeerDied = 4 => "peer_died",
        /// Emergency stop, on the `estop` event service.
        EmergencyStop = 5 => "emergency_stop",
    }
}

impl Notification {
    /// The largest event id the contract uses; the services' `event_id_max_value`.
    pub const MAX_ID: usize = 15;

    /// Checked conversion from an iceoryx2 `EventId` value.
    pub fn from_event_id(raw: usize) -> Result<Self, ContractError> {
        match u32::try_from(raw) {
            Ok(v) => Self::from_raw(v),
            Err(_) => Err(ContractError::BadEnum {
                name: "Notification",
                value: u32::MAX,
            }),
        }
    }

    /// The iceoryx2 `EventId` value.
    pub const fn event_id(self) -> usize {
        self as usize
    }
}

const _: () = assert!(Notification::EmergencyStop.event_id() <= Notification::MAX_ID);

macro_rules! contract_bits {
    (
        $(#[$meta:meta])*
        $name:ident {
            $( $(#[$bmeta:meta])* $bit:ident = $shift:literal => $text:literal, )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
        pub struct $name(u32);

        impl $name {
            $( $(#[$bmeta])* pub const $bit: Self = Self(1 << $shift); )+

            /// No bit set.
            pub const EMPTY: Self = Self(0);
            /// Every defined bit.
            pub const DEFINED: u32 = 0 $( | (1 << $shift) )+;
            /// Every defined bit with its name, in bit order.
            pub const NAMED: &'static [(Self, &'static str)] = &[$( (Self::$bit, $text) ),+];

            /// Checked conversion from the raw bits stored in shared memory.
            pub const fn from_raw(raw: u32) -> Result<Self, ContractError> {
                let unknown = raw & !Self::DEFINED;
                if unknown != 0 {
                    Err(ContractError::UnknownBits { field: stringify!($name), bits: unknown })
                } else {
                    Ok(Self(raw))
                }
            }

            /// The raw bits to store in a payload.
            pub const fn bits(self) -> u32 {
                self.0
            }

            /// No bit set.
            pub const fn is_empty(self) -> bool {
                self.0 == 0
            }

            /// Every bit of `other` is set in `self`.
            pub const fn contains(self, other: Self) -> bool {
                self.0 & other.0 == other.0
            }

            /// Any bit of `other` is set in `self`.
            pub const fn intersects(self, other: Self) -> bool {
                self.0 & other.0 != 0
            }

            /// `self` with the bits of `other` added.
            #[must_use]
            pub const fn union(self, other: Self) -> Self {
                Self(self.0 | other.0)
            }

            /// `self` with the bits of `other` removed.
            #[must_use]
            pub const fn without(self, other: Self) -> Self {
                Self(self.0 & !other.0)
            }

            /// Iterates over the names of the set bits.
            pub fn names(self) -> impl Iterator<Item = &'static str> {
                Self::NAMED
                    .iter()
                    .filter(move |(bit, _)| self.contains(*bit))
                    .map(|(_, name)| *name)
            }
        }

        impl core::ops::BitOr for $name {
            type Output = Self;
            fn bitor(self, rhs: Self) -> Self {
                self.union(rhs)
            }
        }

        impl core::ops::BitOrAssign for $name {
            fn bitor_assign(&mut self, rhs: Self) {
                *self = self.union(rhs);
            }
        }

        impl TryFrom<u32> for $name {
            type Error = ContractError;
            fn try_from(raw: u32) -> Result<Self, ContractError> {
                Self::from_raw(raw)
            }
        }

        /// The set bits' names separated by `|`, or `none`.
        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                let mut first = true;
                for name in self.names() {
                    if !first {
                        f.write_str("|")?;
                    }
                    f.write_str(name)?;
                    first = false;
                }
                if first {
                    f.write_str("none")?;
                }
                Ok(())
            }
        }
    };
}

contract_bits! {
    /// Per-axis status bits reported by the actuator proxy (PMC-2(98)H and HS-330-05 state).
    AxisStatus {
        /// The drive is enabled (powered, accepting motion commands).
        ENABLED = 0 => "enabled",
        /// The axis is moving.
        MOVING = 1 => "moving",
        /// The axis reached its commanded position (HS-330-05 in-position).
        IN_POSITION = 2 => "in_position",
        /// The axis is decelerating to a stop because no approval came (hold).
        HOLDING = 3 => "holding",
        /// The axis was stopped by an emergency stop.
        STOPPED_BY_ESTOP = 4 => "stopped_by_estop",
        /// The length is at or below the soft minimum.
        AT_MIN = 5 => "at_min",
        /// The length is at or above the soft maximum.
        AT_MAX = 6 => "at_max",
        /// The following error (commanded vs measured) exceeds its limit.
        FOLLOWING_ERROR = 7 => "following_error",
        /// HS-330-05 counter overflow.
        OVERFLOW = 8 => "overflow",
        /// HS-330-05 alarm.
        ALARM = 9 => "alarm",
        /// The axis' control processor did not answer in time.
        COMM_TIMEOUT = 10 => "comm_timeout",
        /// The length was not measured this step (the value is the last known one).
        STALE = 11 => "stale",
    }
}

contract_bits! {
    /// Why the supervisor did not simply approve (a verdict's reasons), and its latched faults.
    Reasons {
        /// The task Jacobian's smallest singular value is below its threshold.
        SIGMA_TASK_LOW = 0 => "sigma_task_low",
        /// J_d's smallest singular value is below its threshold.
        SIGMA_JD_LOW = 1 => "sigma_jd_low",
        /// The manipulability is below its threshold.
        MANIPULABILITY_LOW = 2 => "manipulability_low",
        /// A predicted length is below the stroke range (with margin).
        STROKE_MIN = 3 => "stroke_min",
        /// A predicted length is above the stroke range (with margin).
        STROKE_MAX = 4 => "stroke_max",
        /// A rate exceeds the rated speed.
        RATE_LIMIT = 5 => "rate_limit",
        /// A NaN or infinite value in the command.
        NON_FINITE = 6 => "non_finite",
        /// The command is for a step already past.
        STALE_COMMAND = 7 => "stale_command",
        /// The command's step or sequence is out of order.
        OUT_OF_SEQUENCE = 8 => "out_of_sequence",
        /// No command arrived for the step.
        NO_COMMAND = 9 => "no_command",
        /// Commanded and measured lengths differ by more than the limit.
        FOLLOWING_ERROR = 10 => "following_error",
        /// The simulator is silent (missed deadline or dead node).
        SIMULATOR_SILENT = 11 => "simulator_silent",
        /// The actuator proxy is silent (missed deadline or dead node).
        PROXY_SILENT = 12 => "proxy_silent",
        /// A payload broke the contract (validation failed, wrong version).
        CONTRACT_VIOLATION = 13 => "contract_violation",
        /// An axis reports an alarm, overflow or communication timeout.
        AXIS_FAULT = 14 => "axis_fault",
        /// The bus reports errors beyond the limit.
        BUS_FAULT = 15 => "bus_fault",
        /// An operator requested an emergency stop.
        OPERATOR_ESTOP = 16 => "operator_estop",
        /// Held because faults are latched and no reset came yet.
        LATCHED = 17 => "latched",
        /// A sample from a process that does not hold the role was refused (a verdict not
        /// from the supervisor, a command not from the simulator, a state not from the
        /// proxy).
        FOREIGN_PUBLISHER = 18 => "foreign_publisher",
        /// A latch held the run for longer than `supervisor.latch_timeout_s`: the run ends.
        LATCH_TIMEOUT = 19 => "latch_timeout",
        /// The supervisor started into a run already in motion (a restart): latched until an
        /// operator's reset.
        RESTARTED = 20 => "restarted",
    }
}
