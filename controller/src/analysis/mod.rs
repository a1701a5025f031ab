//! Offline studies of the rig, which allocate by design and are never on the control path:
//! the search for the singularities of §IV ([`singularity`]). The control step's modules
//! (`model`, `linalg`, `ik`, `control`, `supervision`) do not use this one.

pub mod reach;
pub mod singularity;
