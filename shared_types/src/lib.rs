//! The IPC contract between the VGT processes (simulator, supervisor, actuator proxy, emulator,
//! launcher and tools).
//!
//! Everything a process must agree on with its peers lives here:
//!
//! - the payloads ([`ActuatorState`], [`JointRates`], [`Verdict`], [`SupervisorStatus`],
//!   [`GroundTruth`], [`Control`], and the simulator's [`SimulatorCheckpoint`] on a blackboard):
//!   fixed-size `#[repr(C)]` structs without pointers and without
//!   implicit padding (checked at compile time by `PlainOldDataWithoutPadding`), deriving
//!   iceoryx2's `ZeroCopySend` with an explicit, versioned-by-contract type name;
//! - the [`Header`] every payload starts with, carrying [`CONTRACT_VERSION`];
//! - enums stored as raw `u32` in the payloads and decoded with checked conversions, so a bad
//!   value in shared memory is a [`ContractError`], never undefined behaviour;
//! - [`Payload::validate`]: NaN/inf, counts out of range, unknown enum values or bits, wrong
//!   version, inconsistent verdicts;
//! - service names built from a run [`Prefix`] ([`ServiceId::write_name`]);
//! - the services' static configuration ([`ServiceId::pubsub_qos`], [`ServiceId::event_qos`]),
//!   which iceoryx2 checks when a process opens a service and is therefore part of the contract.
//!
//! The contract is `no_std`, heap-free and has no logic beyond validation. The iceoryx2 glue
//! (node creation, opening the services with the contract's QoS, typed ports, stale resource
//! cleanup) is in [`transport`], behind the cargo feature `transport` (std + iceoryx2).
//!
//! The byte layout is documented in `docs/ipc.md` for programs in other languages.
#![no_std]
#![deny(missing_docs)]

mod enums;
mod error;
mod header;
mod names;
mod payloads;
mod qos;

// The transport (and only it) uses std: the contract itself stays `no_std`.
#[cfg(feature = "transport")]
extern crate std;

#[cfg(feature = "transport")]
pub mod transport;

pub use enums::{
    AxisStatus, BusKind, ControlCommand, FaultKind, FaultOutcome, Notification, PayloadId, Reasons,
    RunOutcome, RunState, ScenarioStage, SupervisorMode, VerdictKind,
};
pub use error::ContractError;
pub use header::Header;
pub use names::{Prefix, PrefixError, ServiceId, DEFAULT_PREFIX, MAX_PREFIX_LEN, PREFIX_ENV};
pub use payloads::{
    text_of, write_text, ActuatorState, BusHealth, Control, EmulatorFaults, FaultRequest,
    GroundTruth, JointRates, Payload, RunInfo, RunJudgement, SimulatorCheckpoint, StepCounters,
    SupervisorStatus, Verdict, MAX_UNITS, TASK_DIM,
};
pub use qos::{Deadline, EventQos, PubSubQos, DEADLINE_PERIODS};

/// The version of this contract. Every payload carries it in its [`Header`], every service
/// carries it as the attribute [`CONTRACT_VERSION_ATTRIBUTE`]; a process built against another
/// version refuses the payloads (and fails to open the services).
///
/// Bump it on any change of a payload's layout or meaning, of a service name or of a QoS value.
pub const CONTRACT_VERSION: u32 = 3;

/// The service attribute key that carries [`CONTRACT_VERSION`] (as decimal text).
pub const CONTRACT_VERSION_ATTRIBUTE: &str = "vgt.contract_version";

/// The largest number of bays the contract can carry.
pub const MAX_BAYS: usize = 16;
/// Actuators (driven axes) per bay: the three active battens of its active plane.
pub const AXES_PER_BAY: usize = 3;
/// The largest number of axes: 3 per bay.
pub const MAX_AXES: usize = MAX_BAYS * AXES_PER_BAY;
/// The largest number of planes: 2 N + 1 (passive and active planes in chain order).
pub const MAX_PLANES: usize = 2 * MAX_BAYS + 1;
/// Nodes (hinges) per plane.
pub const NODES_PER_PLANE: usize = 3;
/// The largest number of nodes: 3 per plane.
pub const MAX_NODES: usize = MAX_PLANES * NODES_PER_PLANE;

const _: () = assert!(MAX_AXES == 48);
const _: () = assert!(MAX_PLANES == 33);
const _: () = assert!(MAX_NODES == 99);

/// Number of axes of a structure with `bays` bays.
pub const fn axes_for_bays(bays: usize) -> usize {
    bays * AXES_PER_BAY
}

/// Number of nodes of a structure with `bays` bays.
pub const fn nodes_for_bays(bays: usize) -> usize {
    (2 * bays + 1) * NODES_PER_PLANE
}
