//! Why a model computation can fail.

/// A configuration the model cannot represent, or input it refuses.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The diagonals cannot close around this governing vector: d lies outside the bay's
    /// workspace.
    #[error("bay {bay}: governing vector outside the bay's workspace (active node {node} has no position)")]
    OutsideWorkspace {
        /// The bay, k = 1..=N.
        bay: usize,
        /// The active node j = 0..2 whose circle misses the bisector plane of d.
        node: usize,
    },
    /// Newton's method for lengths -> d did not reach the tolerance.
    #[error("bay {bay}: lengths are not reachable (Newton residual {residual_m:.3e} m after {iterations} iterations)")]
    LengthsUnreachable {
        /// The bay, k = 1..=N.
        bay: usize,
        /// Largest |l_j(d) − l_j*| left, m.
        residual_m: f64,
        /// Newton iterations performed.
        iterations: usize,
    },
    /// dl/dd lost rank: the bay sits on one of its own singularities.
    #[error("bay {bay}: singular (dl/dd loses rank)")]
    BaySingular {
        /// The bay, k = 1..=N.
        bay: usize,
    },
    /// A number that should be finite is NaN or infinite.
    #[error("non-finite input: {what}")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// A slice has the wrong length for this chain.
    #[error("{what}: expected {expected} values, got {got}")]
    WrongLength {
        /// Which slice.
        what: &'static str,
        /// The length this chain needs (3N for actuator lengths).
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// The bay count (carried) is outside `1..=MAX_BAYS`.
    #[error("bay count {0} outside 1..=16")]
    BayCount(usize),
    /// The geometry itself is impossible (diagonals too short to span a batten).
    #[error("diagonal length {diagonal_m} m cannot span half a passive batten {batten_m} m")]
    Geometry {
        /// L_d, m.
        diagonal_m: f64,
        /// s_p, m.
        batten_m: f64,
    },
}
