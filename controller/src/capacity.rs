//! Every capacity of the control library in one place. The control step works on
//! fixed-capacity storage sized by these (no heap on the step's path); a rig or scenario that
//! exceeds one is refused when its file is loaded, never in the step.
//!
//! The bay count's limit is the IPC contract's: a chain the controller accepts always fits
//! the shared-memory payloads.

/// Largest number of bays a chain may have (chosen at run time, 1..=MAX_BAYS).
pub const MAX_BAYS: usize = shared_types::MAX_BAYS;
/// Largest number of joint (governing-vector or actuator) coordinates: 3 per bay.
pub const MAX_JOINTS: usize = 3 * MAX_BAYS;
/// Largest number of planes in chain order, p = 0..=2N.
pub const MAX_PLANES: usize = 2 * MAX_BAYS + 1;
/// Largest number of nodes (hinges): 3 per plane.
pub const MAX_NODES: usize = 3 * MAX_PLANES;
/// Most members a chain can have: 3(N+1) passive + 3N active battens + 12N diagonals.
pub const MAX_MEMBERS: usize = 18 * MAX_BAYS + 3;
/// Largest number of rows of one stacked task (e.g. a 5-row docking task plus the
/// constraint rows of several passive planes).
pub const MAX_TASK_ROWS: usize = 24;
/// Most priority levels one task-priority solve accepts.
pub const MAX_PRIORITY_LEVELS: usize = 8;
/// Most obstacles a scenario may list.
pub const MAX_OBSTACLES: usize = 4;

const _: () = assert!(MAX_JOINTS == shared_types::MAX_AXES);
const _: () = assert!(MAX_NODES == shared_types::MAX_NODES);
