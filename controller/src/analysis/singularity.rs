//! The singularities of §IV, found and classified: where the generalized (free-floating)
//! task Jacobian loses rank while the fixed-base one keeps it (a *dynamic* singularity,
//! §IV.A), and how that depends on the masses (§IV.A point 1, §IV.B).
//!
//! Offline analysis: this module allocates and is never on the control path.
//!
//! # Three Jacobians of one task
//!
//! For a task of the docking plane ([`Task`]: the 5-DOF docking vector of Eqs. 8-8c, its
//! 3-DOF centroid velocity, or its full 6-DOF twist), in actuator rates l̇:
//!
//! - **generalized** `J_gen`: the free endplane's reaction eliminated with P = 0 and L = 0
//!   (Eqs. 4-8c, [`Reference::FreeFloating`]); depends on the masses *and* the inertia.
//! - **fixed-base** `J_fix`: the free endplane held in place ([`Reference::FixedBase`], a VGT
//!   fixed to a platform); depends on the geometry only, not on any mass.
//! - **pseudokinematic** `J_pk`: the free endplane's attitude held but its position following
//!   from the fixed centre of mass (P = 0): the `J_d` of Eq. 21a as
//!   `control::solve::pseudokinematic` builds it. It depends on the node masses μ_n (where
//!   the centre of mass is and how it moves) but not on the rotational inertia.
//!
//! # The search
//!
//! J (m × n, m ≤ n) loses rank exactly where some unit u ∈ Rᵐ has `Jᵀ u = 0`. With the
//! governing vectors d (3N, closed-form chain, no Newton inside) as configuration variables,
//! the singular set is the zero set of
//!
//! `F(d, u) = [ J(d)ᵀ u ; (uᵀu − 1)/2 ]`  (n + 1 equations, n + m unknowns),
//!
//! a manifold of codimension n − m + 1 in d-space (2 for the 5-DOF task on 2 bays, 1 for a
//! square task). Minimising σ_min² = min_{|u|=1} |Jᵀu|² is minimising |F|² over (d, u),
//! and F = 0 is its global minimum; so the search
//! 1. samples the soft stroke box with a deterministic low-discrepancy (Kronecker) sequence
//!    and keeps the samples with the smallest σ_min/σ_max (for a dynamic search, only where
//!    J_fix and J_pk stay above `regular_floor`),
//! 2. from each, with u the left singular vector of σ_min, runs Levenberg–Marquardt on F:
//!    `Δz = −DFᵀ(DF DFᵀ + λI)⁻¹ F`, λ → 0 as |F| drops (the minimum-norm Newton step of an
//!    underdetermined system, quadratically convergent to a nearby point of the manifold),
//!    `DF = [ ∂(Jᵀu)/∂d , Jᵀ ; 0 , uᵀ ]` with ∂(Jᵀu)/∂d by central differences of the
//!    analytic J (J is smooth in d, so the error is O(h²); F itself is exact),
//! 3. for the best few samples also minimises σ_min/σ_max inside the box by a
//!    box-constrained compass search on the lengths and refines from there: when nothing is
//!    found, this minimum is the evidence of how far the stroke range stays from singular,
//! 4. keeps the converged points at least `min_clearance_m` inside the stroke range,
//!    de-duplicated, the most clearly dynamic (largest σ_min/σ_max of J_fix and J_pk) first.
//!
//! Rank is independent of the column coordinates (ḋ or l̇, related by the invertible ∂l/∂d
//! of every bay) and of the port's frame (Eq. 25 maps the normal's tangent plane onto
//! (φ̇, θ̇) invertibly for cos θ ≠ 0), so F is solved in ḋ with a port fixed at the start
//! and the result is judged in l̇ with a port on the docking plane's own pose (φ = θ = 0,
//! where Eq. 25 is an isometry of the tangent plane).
//!
//! # What it finds on the paper's rig (0.400..0.620 m, Table 2 masses)
//!
//! - Docking task (5-DOF), 2-4 bays: no dynamic singularity inside the stroke range; the
//!   smallest σ_min/σ_max of J_gen met there is 2-3 % (at the limits); the nearest singular
//!   points reached lie 7-16 cm beyond a limit, and extreme mass ratios move them by a few
//!   centimetres only.
//! - Full pose (6-DOF), 3 and 4 bays: dynamic singularities inside the range, with J_fix and
//!   J_pk at 2-5 % of σ_max; other masses, or the rotational inertia alone
//!   ([`batten_mass_to_hinges`]), make the same configuration regular.
//! - Centroid (3-DOF), 1 bay: a singular surface of J_gen inside the range, but it barely
//!   moves with the masses: it passes through the straight bay at l = s_p for any masses
//!   (mirror symmetry splits the bending rotation half and half, and there the active nodes
//!   move sideways on average with the bay's midpoint).
//! - Fixed-base full pose: bay k's twists about its midpoint are the translation along d_k
//!   and rotations about axes in its active plane Π_k, all reciprocal to a force along any
//!   line in Π_k. So J_fix loses rank exactly where the bays' active planes share a line:
//!   always for 2 bays, and for 3 when the planes meet in one line (the d_k coplanar, §IV),
//!   e.g. the straight chain (parallel planes: the twist about the axis is lost).

use crate::ik::singularity::{classify_singularity, SingularityClass, SingularityReport};
use crate::ik::IkError;
use crate::linalg::{BoundedMatrix, LinalgError, Svd, TaskMatrix};
use crate::model::chain::ChainPose;
use crate::model::jacobian::FreeFloating;
use crate::model::mass::ComponentMasses;
use crate::model::port::{Port, Reference};
use crate::model::{ModelError, VgtModel};
use crate::rig::Rig;
use crate::MAX_JOINTS;
use nalgebra::{Matrix3, Vector3};

/// Capacity of the bordered system: n + 1 rows, n + m columns.
const BORDER_ROWS: usize = MAX_JOINTS + 1;
const BORDER_COLS: usize = MAX_JOINTS + 6;
type Border = BoundedMatrix<BORDER_ROWS, BORDER_COLS>;

/// Central-difference step in d for ∂(Jᵀu)/∂d, m.
const FD_STEP_M: f64 = 1e-6;
/// Levenberg–Marquardt iterations per start.
const MAX_ITERATIONS: usize = 80;
/// Largest change of any governing-vector component in one step, m.
const MAX_STEP_M: f64 = 0.02;
/// The pattern search stops below this step, m.
const BOX_FINEST_STEP_M: f64 = 1e-5;
/// Moves the pattern search makes at one step size before halving it.
const BOX_MOVES_PER_STEP: usize = 16;
/// Two converged points closer than this (largest length difference) are the same one.
const SAME_POINT_M: f64 = 1e-4;

/// Which task of the docking plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Task {
    /// The five-DOF docking vector: centroid velocity and (φ̇, θ̇) of its normal (Eqs. 8-8c).
    Docking,
    /// The docking plane's centroid velocity alone (3 rows, Eq. 8b).
    Centroid,
    /// The docking plane's full twist: centroid velocity and angular velocity (6 rows), the
    /// task §IV says VGTs become singular on as soon as the rotation is fully controlled.
    Pose,
}

impl Task {
    /// Rows of the task.
    pub fn rows(self) -> usize {
        match self {
            Task::Docking => 5,
            Task::Centroid => 3,
            Task::Pose => 6,
        }
    }

    /// A short name for output.
    pub fn as_str(self) -> &'static str {
        match self {
            Task::Docking => "docking (5-DOF)",
            Task::Centroid => "centroid (3-DOF)",
            Task::Pose => "pose (6-DOF)",
        }
    }
}

/// Which of the three Jacobians (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JacobianKind {
    /// Free-floating, Eqs. 8-8c.
    Generalized,
    /// Free endplane held.
    FixedBase,
    /// Free endplane's attitude held, centre of mass fixed: Eq. 21a's J_d.
    Pseudokinematic,
}

/// Why an analysis failed.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum SearchError {
    /// A configuration the model cannot build (outside a bay's workspace, lengths
    /// unreachable, wrong count).
    #[error("model: {0}")]
    Model(#[from] ModelError),
    /// A decomposition or classification refused its input (also [`LinalgError`]s, wrapped).
    #[error("linear algebra: {0}")]
    Ik(#[from] IkError),
    /// A [`SearchConfig`] value out of its domain (the text names it).
    #[error("invalid search parameter: {0}")]
    Invalid(&'static str),
}

impl From<LinalgError> for SearchError {
    fn from(e: LinalgError) -> Self {
        SearchError::Ik(e.into())
    }
}

/// The rig's component masses (its `[mass]` section).
pub fn rig_masses(rig: &Rig) -> ComponentMasses {
    let m = &rig.mass;
    ComponentMasses {
        batten_kg: m.batten_kg,
        active_actuator_unit_kg: m.active_actuator_unit_kg,
        passive_actuator_unit_kg: m.passive_actuator_unit_kg,
        diagonal_kg: m.diagonal_kg,
        hinge_kg: m.hinge_kg,
    }
}

/// The same structure (bays, geometry) with other component masses.
pub fn with_masses(model: &VgtModel, masses: &ComponentMasses) -> Result<VgtModel, ModelError> {
    VgtModel::new(model.bays(), model.geometry, masses)
}

/// Moves the fraction `alpha` (0..=1) of every batten's rod mass into the hinges at its ends.
///
/// Every node, on any plane, is the end of exactly two battens (its triangle's), so a rod of
/// mass m giving m/2 to each end is replaced by m·alpha/2 at each end — as hinge mass, every
/// node gains alpha·m. So every node mass μ_n, the total mass, the centre of mass and its
/// velocity for any motion are unchanged, while the rotational inertia changes: a rod's own
/// moment m L²/12 about its centre becomes m L²/4 for its two end halves. This is the change
/// of rotational inertia "without changing the distribution of mass" of §IV.B (the
/// first moments stay, the second moments change); the model has no other one, because
/// its inertia is fixed by the members and the nodes' positions.
pub fn batten_mass_to_hinges(masses: &ComponentMasses, alpha: f64) -> ComponentMasses {
    ComponentMasses {
        batten_kg: masses.batten_kg * (1.0 - alpha),
        hinge_kg: masses.hinge_kg + alpha * masses.batten_kg,
        ..*masses
    }
}

/// Every component mass multiplied by `factor`.
pub fn scaled_masses(masses: &ComponentMasses, factor: f64) -> ComponentMasses {
    ComponentMasses {
        batten_kg: masses.batten_kg * factor,
        active_actuator_unit_kg: masses.active_actuator_unit_kg * factor,
        passive_actuator_unit_kg: masses.passive_actuator_unit_kg * factor,
        diagonal_kg: masses.diagonal_kg * factor,
        hinge_kg: masses.hinge_kg * factor,
    }
}

/// The port at the docking plane's own pose: centre on its centroid, axis along its outward
/// normal, so (φ, θ) = (0, 0).
pub fn port_at_docking_plane(chain: &ChainPose) -> Port {
    let n = chain.bays();
    Port::new(*chain.plane_origin(n), &chain.outward_normal(n))
}

/// The task Jacobian of the docking plane in governing-vector rates ḋ (m × 3N).
pub fn task_jacobian_d(
    chain: &ChainPose,
    free: &FreeFloating,
    port: &Port,
    task: Task,
    kind: JacobianKind,
) -> TaskMatrix {
    let n = chain.bays();
    let mut j = TaskMatrix::zeros(task.rows(), 3 * n);
    let centroid = chain.plane_origin(n);
    match (task, kind) {
        (Task::Docking, JacobianKind::Generalized) => {
            port.task_jacobian(chain, free, n, Reference::FreeFloating, &mut j, 0);
        }
        (Task::Docking, JacobianKind::FixedBase) => {
            port.task_jacobian(chain, free, n, Reference::FixedBase, &mut j, 0);
        }
        (Task::Docking, JacobianKind::Pseudokinematic) => {
            // As control::solve::pseudokinematic: the centre of mass's reaction only.
            let normal = chain.outward_normal(n);
            let state = port.state(centroid, &normal);
            let map = port.normal_rate_map(&state, &normal);
            free.point_fixed(chain, n, centroid)
                .plus(&free.reaction_linear)
                .write_rows(&mut j, 0);
            free.plane_angular_fixed(n)
                .write_mapped_rows(&map, &mut j, 3);
        }
        (Task::Centroid, JacobianKind::Generalized) => {
            free.point(chain, n, centroid).write_rows(&mut j, 0);
        }
        (Task::Centroid, JacobianKind::FixedBase) => {
            free.point_fixed(chain, n, centroid).write_rows(&mut j, 0);
        }
        (Task::Centroid, JacobianKind::Pseudokinematic) => {
            free.point_fixed(chain, n, centroid)
                .plus(&free.reaction_linear)
                .write_rows(&mut j, 0);
        }
        (Task::Pose, JacobianKind::Generalized) => {
            free.point(chain, n, centroid).write_rows(&mut j, 0);
            free.plane_angular(n).write_rows(&mut j, 3);
        }
        (Task::Pose, JacobianKind::FixedBase) => {
            free.point_fixed(chain, n, centroid).write_rows(&mut j, 0);
            free.plane_angular_fixed(n).write_rows(&mut j, 3);
        }
        (Task::Pose, JacobianKind::Pseudokinematic) => {
            free.point_fixed(chain, n, centroid)
                .plus(&free.reaction_linear)
                .write_rows(&mut j, 0);
            free.plane_angular_fixed(n).write_rows(&mut j, 3);
        }
    }
    j
}

/// The three task Jacobians in actuator rates l̇, with the port on the docking plane.
#[derive(Clone, Debug)]
pub struct TaskJacobians {
    /// `J_gen`: the generalized Jacobian, free endplane's reaction eliminated with P = 0 and
    /// L = 0 (Eqs. 4-8c).
    pub generalized: TaskMatrix,
    /// `J_fix`: the free endplane held still (a VGT on a fixed platform).
    pub fixed_base: TaskMatrix,
    /// `J_pk`: the free endplane's attitude held, its position following from the fixed
    /// centre of mass: Eq. 21a's J_d.
    pub pseudokinematic: TaskMatrix,
}

impl TaskJacobians {
    /// The three Jacobians of `task` at `chain` for the masses of `model`.
    pub fn new(model: &VgtModel, chain: &ChainPose, task: Task) -> Result<Self, ModelError> {
        let free = FreeFloating::new(&model.mass, chain)?;
        let port = port_at_docking_plane(chain);
        let mut out = [
            JacobianKind::Generalized,
            JacobianKind::FixedBase,
            JacobianKind::Pseudokinematic,
        ]
        .map(|kind| task_jacobian_d(chain, &free, &port, task, kind));
        for j in &mut out {
            free.columns_to_actuator_rates(j);
        }
        let [generalized, fixed_base, pseudokinematic] = out;
        Ok(Self {
            generalized,
            fixed_base,
            pseudokinematic,
        })
    }
}

/// A configuration classified: both classifications of [`classify_singularity`] (J_gen
/// against J_fix, and J_gen against J_pk) and every singular value.
#[derive(Clone, Debug)]
pub struct Analysis {
    /// The task of the docking plane whose Jacobians were classified.
    pub task: Task,
    /// The configuration (free endplane at the identity).
    pub chain: ChainPose,
    /// Actuator lengths, bay-major, m.
    pub lengths: Vec<f64>,
    /// J_gen against J_fix. Its `pseudokinematic` field holds J_fix's summary (the report
    /// names its second Jacobian after Eq. 21a's J_d whatever is passed).
    pub report: SingularityReport,
    /// J_gen against J_pk (Eq. 21a's J_d).
    pub pseudokinematic_report: SingularityReport,
    /// Singular values of J_gen, descending, in actuator rates.
    pub generalized_sv: Vec<f64>,
    /// Singular values of J_fix, descending, in actuator rates.
    pub fixed_base_sv: Vec<f64>,
    /// Singular values of J_pk, descending, in actuator rates.
    pub pseudokinematic_sv: Vec<f64>,
}

impl Analysis {
    /// The class of J_gen against J_fix.
    pub fn class(&self) -> SingularityClass {
        self.report.class
    }

    /// σ_min/σ_max of J_gen, J_fix and J_pk.
    pub fn inverse_conditions(&self) -> [f64; 3] {
        [
            self.report.generalized.inverse_condition,
            self.report.pseudokinematic.inverse_condition,
            self.pseudokinematic_report
                .pseudokinematic
                .inverse_condition,
        ]
    }
}

fn singular_values(j: &TaskMatrix) -> Result<Vec<f64>, SearchError> {
    Ok(Svd::new(j)?.singular_values().to_vec())
}

/// Classifies the configuration `chain` of `model` for `task` at the relative rank
/// tolerance `relative_tolerance`.
pub fn analyse_chain(
    model: &VgtModel,
    chain: &ChainPose,
    task: Task,
    relative_tolerance: f64,
) -> Result<Analysis, SearchError> {
    let j = TaskJacobians::new(model, chain, task)?;
    let report = classify_singularity(&j.generalized, &j.fixed_base, relative_tolerance)?;
    let pseudokinematic_report =
        classify_singularity(&j.generalized, &j.pseudokinematic, relative_tolerance)?;
    Ok(Analysis {
        task,
        chain: chain.clone(),
        lengths: chain.lengths().collect(),
        report,
        pseudokinematic_report,
        generalized_sv: singular_values(&j.generalized)?,
        fixed_base_sv: singular_values(&j.fixed_base)?,
        pseudokinematic_sv: singular_values(&j.pseudokinematic)?,
    })
}

/// The chain for actuator lengths (bay-major), free endplane at the identity, by Newton from
/// the straight chain at their mean length.
pub fn chain_from_lengths(model: &VgtModel, lengths: &[f64]) -> Result<ChainPose, ModelError> {
    if lengths.len() != 3 * model.bays() {
        return Err(ModelError::WrongLength {
            what: "actuator lengths",
            expected: 3 * model.bays(),
            got: lengths.len(),
        });
    }
    let mean = lengths.iter().sum::<f64>() / lengths.len() as f64;
    let warm = model.straight(mean)?;
    model.chain_from_lengths(&Matrix3::identity(), &Vector3::zeros(), lengths, &warm)
}

/// [`analyse_chain`] at actuator lengths.
pub fn analyse_lengths(
    model: &VgtModel,
    lengths: &[f64],
    task: Task,
    relative_tolerance: f64,
) -> Result<Analysis, SearchError> {
    let chain = chain_from_lengths(model, lengths)?;
    analyse_chain(model, &chain, task, relative_tolerance)
}

/// What to look for and where.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchConfig {
    /// The task of the docking plane whose Jacobian is searched.
    pub task: Task,
    /// The Jacobian whose rank loss is sought: `Generalized` for dynamic singularities,
    /// `FixedBase` for kinematic ones.
    pub target: JacobianKind,
    /// Lower end of the soft stroke range every length must stay in, m.
    pub soft_min_m: f64,
    /// Upper end of the soft stroke range, m.
    pub soft_max_m: f64,
    /// A singular point closer than this to a soft limit does not count as inside, m.
    pub min_clearance_m: f64,
    /// Samples of the stroke box.
    pub samples: usize,
    /// How many of the best samples are refined.
    pub starts: usize,
    /// How many of those (the best first) also get the box-constrained pattern search.
    pub box_starts: usize,
    /// A refined point counts as singular when σ_min/σ_max of the target is below this.
    pub singular_tolerance: f64,
    /// For `Generalized`: the fixed-base and pseudokinematic σ_min/σ_max must stay above
    /// this at the starts, along the pattern search and at the result, so that what is
    /// found is a dynamic singularity and not a kinematic one.
    pub regular_floor: f64,
}

impl SearchConfig {
    /// Dynamic singularities of `task` inside the rig's soft stroke range.
    pub fn dynamic(rig: &Rig, task: Task) -> Self {
        Self {
            task,
            target: JacobianKind::Generalized,
            soft_min_m: rig.actuator.soft_min_length_m,
            soft_max_m: rig.actuator.soft_max_length_m,
            min_clearance_m: 0.005,
            samples: 4000,
            starts: 24,
            box_starts: 4,
            singular_tolerance: 1e-8,
            regular_floor: 1e-3,
        }
    }

    /// Kinematic singularities: rank loss of the fixed-base Jacobian.
    pub fn kinematic(rig: &Rig, task: Task) -> Self {
        Self {
            target: JacobianKind::FixedBase,
            ..Self::dynamic(rig, task)
        }
    }

    fn validate(&self) -> Result<(), SearchError> {
        if !(self.soft_min_m.is_finite()
            && self.soft_max_m.is_finite()
            && self.soft_min_m < self.soft_max_m)
        {
            return Err(SearchError::Invalid("stroke range"));
        }
        if !(self.min_clearance_m.is_finite() && self.min_clearance_m >= 0.0) {
            return Err(SearchError::Invalid("min_clearance_m must be >= 0"));
        }
        if self.samples == 0 || self.starts == 0 {
            return Err(SearchError::Invalid("samples and starts must be > 0"));
        }
        if !(self.singular_tolerance > 0.0 && self.singular_tolerance < 1.0) {
            return Err(SearchError::Invalid("singular_tolerance must be in (0, 1)"));
        }
        if !(self.regular_floor >= 0.0 && self.regular_floor < 1.0) {
            return Err(SearchError::Invalid("regular_floor must be in [0, 1)"));
        }
        Ok(())
    }

    /// σ_min/σ_max of the target out of [J_gen, J_fix, J_pk].
    fn target_of(&self, conditions: &[f64; 3]) -> f64 {
        match self.target {
            JacobianKind::Generalized => conditions[0],
            JacobianKind::FixedBase => conditions[1],
            JacobianKind::Pseudokinematic => conditions[2],
        }
    }

    /// True when a dynamic singularity is sought and J_fix or J_pk is too close to singular.
    fn kinematic_too(&self, conditions: &[f64; 3]) -> bool {
        self.target == JacobianKind::Generalized
            && (conditions[1] < self.regular_floor || conditions[2] < self.regular_floor)
    }
}

/// One singular configuration the search converged to.
#[derive(Clone, Debug)]
pub struct Found {
    /// The configuration, classified (tolerance: the search's `singular_tolerance`).
    pub analysis: Analysis,
    /// Smallest distance of any length from the nearer soft limit, m.
    pub clearance_m: f64,
    /// The sample it started from (index in the sequence).
    pub start_sample: usize,
    /// Levenberg–Marquardt iterations taken.
    pub iterations: usize,
}

impl Found {
    /// min(σ_min/σ_max of J_fix, of J_pk): how far from kinematic the point is.
    pub fn separation(&self) -> f64 {
        let c = self.analysis.inverse_conditions();
        c[1].min(c[2])
    }
}

/// What one refinement ended in.
#[derive(Clone, Debug, PartialEq)]
pub enum AttemptResult {
    /// Did not reach F = 0 (left a bay's workspace, or stalled at a positive minimum of
    /// σ_min).
    NotConverged,
    /// Reached a singular point of the target with some length outside the stroke range or
    /// closer to a limit than `min_clearance_m` (clearance in m, negative: outside).
    OutsideStroke {
        /// The singular point's actuator lengths, bay-major, m.
        lengths: Vec<f64>,
        /// Smallest distance of any length from the nearer soft limit, m (negative:
        /// outside the range).
        clearance_m: f64,
    },
    /// Reached a singular point inside where J_fix or J_pk is (nearly) singular too
    /// (σ_min/σ_max of J_gen, J_fix, J_pk).
    NotDynamic {
        /// The singular point's actuator lengths, bay-major, m.
        lengths: Vec<f64>,
        /// σ_min/σ_max of J_gen, J_fix and J_pk there.
        inverse_conditions: [f64; 3],
    },
    /// Accepted (an entry of `found`, unless it duplicates an earlier one).
    Found {
        /// The singular point's actuator lengths, bay-major, m.
        lengths: Vec<f64>,
        /// True when an earlier attempt already found this point (within 0.1 mm).
        duplicate: bool,
    },
}

/// How a refinement started.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartKind {
    /// Levenberg–Marquardt straight from the sample.
    Sample,
    /// Levenberg–Marquardt from the end of the box-constrained pattern search.
    BoxMinimum,
}

/// One refinement.
#[derive(Clone, Debug, PartialEq)]
pub struct Attempt {
    /// The sample it started from (index in the low-discrepancy sequence).
    pub start_sample: usize,
    /// Whether it started at the sample itself or at the box-constrained minimum near it.
    pub kind: StartKind,
    /// σ_min/σ_max of the target where the refinement started.
    pub start_inverse_condition: f64,
    /// What the refinement ended in.
    pub result: AttemptResult,
}

/// What a search did.
#[derive(Clone, Debug)]
pub struct SearchOutcome {
    /// Distinct singular points inside the stroke range, the most clearly dynamic first
    /// (largest [`Found::separation`]).
    pub found: Vec<Found>,
    /// Samples that gave a valid configuration.
    pub samples_evaluated: usize,
    /// The smallest target σ_min/σ_max over all samples and its lengths.
    pub best_sample: Option<(f64, Vec<f64>)>,
    /// The smallest target σ_min/σ_max the box-constrained pattern search reached inside
    /// the stroke range (with J_fix and J_pk above the floor, for a dynamic search) and its
    /// lengths: when nothing is found, the evidence of how far from singular the box stays.
    pub box_minimum: Option<(f64, Vec<f64>)>,
    /// Every refinement, in the order tried.
    pub attempts: Vec<Attempt>,
}

impl SearchOutcome {
    /// The singular point outside the stroke range nearest to it (largest clearance).
    pub fn nearest_outside(&self) -> Option<(&[f64], f64)> {
        self.attempts
            .iter()
            .filter_map(|a| match &a.result {
                AttemptResult::OutsideStroke {
                    lengths,
                    clearance_m,
                } => Some((lengths.as_slice(), *clearance_m)),
                _ => None,
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// Point i of the Kronecker sequence in `out.len()` dimensions (Roberts' generalized golden
/// ratio): evenly spread in the unit cube, deterministic.
fn kronecker(i: usize, out: &mut [f64]) {
    let dims = out.len() as f64;
    // φ_d: the positive root of x^(d+1) = x + 1, by its contracting fixed-point iteration.
    let mut phi = 2.0f64;
    for _ in 0..64 {
        phi = (1.0 + phi).powf(1.0 / (dims + 1.0));
    }
    let mut alpha = 1.0;
    for o in out.iter_mut() {
        alpha /= phi;
        *o = (0.5 + alpha * (i as f64 + 1.0)).fract();
    }
}

fn stroke_clearance(lengths: &[f64], lo: f64, hi: f64) -> f64 {
    lengths
        .iter()
        .fold(f64::INFINITY, |c, l| c.min(l - lo).min(hi - l))
}

fn flat(chain: &ChainPose) -> Vec<f64> {
    chain
        .governing_vectors()
        .flat_map(|d| [d.x, d.y, d.z])
        .collect()
}

fn chain_from_flat(model: &VgtModel, d: &[f64]) -> Result<ChainPose, ModelError> {
    let ds: Vec<Vector3<f64>> = d.chunks(3).map(Vector3::from_column_slice).collect();
    ChainPose::from_governing_vectors(
        &model.geometry,
        &Matrix3::identity(),
        &Vector3::zeros(),
        &ds,
    )
}

fn inverse_condition(j: &TaskMatrix) -> Result<f64, SearchError> {
    let svd = Svd::new(j)?;
    let s_max = svd.sigma_max();
    Ok(if s_max > 0.0 {
        svd.sigma_min() / s_max
    } else {
        0.0
    })
}

/// σ_min/σ_max of J_gen, J_fix and J_pk (actuator rates) at a configuration.
pub fn inverse_conditions(
    model: &VgtModel,
    chain: &ChainPose,
    task: Task,
) -> Result<[f64; 3], SearchError> {
    let j = TaskJacobians::new(model, chain, task)?;
    Ok([
        inverse_condition(&j.generalized)?,
        inverse_condition(&j.fixed_base)?,
        inverse_condition(&j.pseudokinematic)?,
    ])
}

/// The target Jacobian in ḋ at governing vectors `d`, for a fixed port.
fn target_jacobian(
    model: &VgtModel,
    d: &[f64],
    port: &Port,
    cfg: &SearchConfig,
) -> Result<TaskMatrix, ModelError> {
    let chain = chain_from_flat(model, d)?;
    let free = FreeFloating::new(&model.mass, &chain)?;
    Ok(task_jacobian_d(&chain, &free, port, cfg.task, cfg.target))
}

/// F(d, u) = [Jᵀu ; (uᵀu − 1)/2].
fn residual(j: &TaskMatrix, u: &[f64]) -> Vec<f64> {
    let (m, n) = (j.rows(), j.cols());
    let mut f: Vec<f64> = (0..n)
        .map(|c| (0..m).map(|r| j[(r, c)] * u[r]).sum())
        .collect();
    f.push((u.iter().map(|x| x * x).sum::<f64>() - 1.0) / 2.0);
    f
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Levenberg–Marquardt on F from the configuration `chain0` (module doc); returns the
/// configuration it converged to and the iterations, or None when it leaves the workspace
/// or stalls above rounding.
fn refine(
    model: &VgtModel,
    chain0: &ChainPose,
    cfg: &SearchConfig,
) -> Result<Option<(ChainPose, usize)>, SearchError> {
    let port = port_at_docking_plane(chain0);
    let mut d = flat(chain0);
    let mut j = {
        let free = FreeFloating::new(&model.mass, chain0)?;
        task_jacobian_d(chain0, &free, &port, cfg.task, cfg.target)
    };
    // u: the left singular vector of σ_min.
    let mut u: Vec<f64> = {
        let svd = Svd::new(&j)?;
        let k = svd.singular_values().len() - 1;
        (0..j.rows()).map(|r| svd.u()[(r, k)]).collect()
    };
    let (n, m) = (d.len(), u.len());
    let mut f = residual(&j, &u);
    let mut lambda = 1e-3;
    for iteration in 0..MAX_ITERATIONS {
        let scale = j.view().norm();
        if norm(&f[..n]) <= 4.0 * f64::EPSILON * scale && f[n].abs() <= 4.0 * f64::EPSILON {
            return Ok(chain_from_flat(model, &d).ok().map(|c| (c, iteration)));
        }
        // DF = [∂(Jᵀu)/∂d , Jᵀ ; 0 , uᵀ], the first block by central differences.
        let mut df = Border::zeros(n + 1, n + m);
        let mut shifted = d.clone();
        for i in 0..n {
            shifted[i] = d[i] + FD_STEP_M;
            let plus = target_jacobian(model, &shifted, &port, cfg);
            shifted[i] = d[i] - FD_STEP_M;
            let minus = target_jacobian(model, &shifted, &port, cfg);
            shifted[i] = d[i];
            let (Ok(plus), Ok(minus)) = (plus, minus) else {
                return Ok(None); // at the edge of a bay's workspace
            };
            let (fp, fm) = (residual(&plus, &u), residual(&minus, &u));
            for a in 0..n {
                df[(a, i)] = (fp[a] - fm[a]) / (2.0 * FD_STEP_M);
            }
        }
        for a in 0..n {
            for r in 0..m {
                df[(a, n + r)] = j[(r, a)];
            }
        }
        for r in 0..m {
            df[(n, n + r)] = u[r];
        }
        let svd = Svd::new(&df)?;
        let (uu, vv, sv) = (svd.u(), svd.v(), svd.singular_values());
        let coef: Vec<f64> = (0..sv.len())
            .map(|k| (0..n + 1).map(|a| uu[(a, k)] * f[a]).sum())
            .collect();
        let mut accepted = false;
        for _ in 0..30 {
            // Δz = −Σ_k σ_k/(σ_k² + λσ_max²) (u_kᵀF) v_k.
            let l2 = lambda * sv[0] * sv[0];
            let mut step = vec![0.0; n + m];
            for (k, &s) in sv.iter().enumerate() {
                if s > 0.0 {
                    let g = s / (s * s + l2) * coef[k];
                    for (x, st) in step.iter_mut().enumerate() {
                        *st -= g * vv[(x, k)];
                    }
                }
            }
            let big = step[..n].iter().fold(0.0f64, |a, x| a.max(x.abs()));
            if big > MAX_STEP_M {
                for s in &mut step {
                    *s *= MAX_STEP_M / big;
                }
            }
            let d_try: Vec<f64> = d.iter().zip(&step).map(|(a, b)| a + b).collect();
            let u_try: Vec<f64> = u.iter().zip(&step[n..]).map(|(a, b)| a + b).collect();
            if let Ok(j_try) = target_jacobian(model, &d_try, &port, cfg) {
                let f_try = residual(&j_try, &u_try);
                if norm(&f_try) < norm(&f) {
                    (d, u, j, f) = (d_try, u_try, j_try, f_try);
                    lambda = (lambda / 10.0).max(1e-16);
                    accepted = true;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !accepted {
            // No step lowers |F|: at rounding level, or stuck at a positive minimum.
            let at_zero = norm(&f[..n]) <= 1e-12 * scale;
            return Ok(if at_zero {
                chain_from_flat(model, &d).ok().map(|c| (c, iteration))
            } else {
                None
            });
        }
    }
    Ok(None)
}

/// Box-constrained compass (pattern) search on the target σ_min/σ_max in actuator lengths,
/// from `start`: every length ± step, clamped to the box, the best improving move taken,
/// the step halved when none improves. Points where a dynamic search would meet a
/// kinematic singularity count as not improving.
fn box_minimum(
    model: &VgtModel,
    cfg: &SearchConfig,
    start: &ChainPose,
) -> Result<(f64, ChainPose), SearchError> {
    let (lo, hi) = (cfg.soft_min_m, cfg.soft_max_m);
    let value = |chain: &ChainPose| -> Result<f64, SearchError> {
        let c = inverse_conditions(model, chain, cfg.task)?;
        Ok(if cfg.kinematic_too(&c) {
            f64::INFINITY
        } else {
            cfg.target_of(&c)
        })
    };
    let mut best = start.clone();
    let mut best_value = value(&best)?;
    let mut lengths: Vec<f64> = best.lengths().collect();
    let mut step = (hi - lo) / 8.0;
    let mut moves = 0;
    while step > BOX_FINEST_STEP_M {
        let mut improved = None;
        for i in 0..lengths.len() {
            for sign in [-1.0, 1.0] {
                let mut trial = lengths.clone();
                trial[i] = (trial[i] + sign * step).clamp(lo, hi);
                if trial[i] == lengths[i] {
                    continue;
                }
                let Ok(chain) = model.chain_from_lengths(
                    &Matrix3::identity(),
                    &Vector3::zeros(),
                    &trial,
                    &best,
                ) else {
                    continue;
                };
                let v = value(&chain)?;
                if v < improved.as_ref().map_or(best_value, |(bv, _, _)| *bv) {
                    improved = Some((v, trial, chain));
                }
            }
        }
        match improved {
            // A bounded number of moves per step size: along a curved valley the compass
            // would otherwise creep at the finest step.
            Some((v, l, c)) if moves < BOX_MOVES_PER_STEP => {
                (best_value, lengths, best) = (v, l, c);
                moves += 1;
            }
            Some((v, l, c)) => {
                (best_value, lengths, best) = (v, l, c);
                (moves, step) = (0, step / 2.0);
            }
            None => (moves, step) = (0, step / 2.0),
        }
    }
    Ok((best_value, best))
}

/// Judges where a refinement ended; pushes it to `found` when accepted.
fn judge(
    model: &VgtModel,
    cfg: &SearchConfig,
    end: Option<(ChainPose, usize)>,
    start_sample: usize,
    found: &mut Vec<Found>,
) -> Result<AttemptResult, SearchError> {
    let Some((chain, iterations)) = end else {
        return Ok(AttemptResult::NotConverged);
    };
    let lengths: Vec<f64> = chain.lengths().collect();
    let clearance_m = stroke_clearance(&lengths, cfg.soft_min_m, cfg.soft_max_m);
    let analysis = analyse_chain(model, &chain, cfg.task, cfg.singular_tolerance)?;
    let conditions = analysis.inverse_conditions();
    if cfg.target_of(&conditions) >= cfg.singular_tolerance {
        return Ok(AttemptResult::NotConverged);
    }
    if clearance_m < cfg.min_clearance_m {
        return Ok(AttemptResult::OutsideStroke {
            lengths,
            clearance_m,
        });
    }
    if cfg.kinematic_too(&conditions) {
        return Ok(AttemptResult::NotDynamic {
            lengths,
            inverse_conditions: conditions,
        });
    }
    let duplicate = found.iter().any(|f| {
        f.analysis
            .lengths
            .iter()
            .zip(&lengths)
            .all(|(a, b)| (a - b).abs() < SAME_POINT_M)
    });
    if !duplicate {
        found.push(Found {
            analysis,
            clearance_m,
            start_sample,
            iterations,
        });
    }
    Ok(AttemptResult::Found { lengths, duplicate })
}

/// Finds singular points of the target Jacobian inside the stroke range (module doc).
/// Deterministic: the same model and configuration give the same outcome.
pub fn search(model: &VgtModel, cfg: &SearchConfig) -> Result<SearchOutcome, SearchError> {
    cfg.validate()?;
    let joints = 3 * model.bays();
    let (lo, hi) = (cfg.soft_min_m, cfg.soft_max_m);
    let warm = model.straight((lo + hi) / 2.0)?;
    let mut unit = vec![0.0; joints];
    let mut lengths = vec![0.0; joints];
    // (target σ_min/σ_max, sample index, configuration).
    let mut candidates: Vec<(f64, usize, ChainPose)> = Vec::new();
    let mut samples_evaluated = 0;
    let mut best_sample: Option<(f64, Vec<f64>)> = None;
    for i in 0..cfg.samples {
        kronecker(i, &mut unit);
        for (l, x) in lengths.iter_mut().zip(&unit) {
            *l = lo + (hi - lo) * x;
        }
        let Ok(chain) =
            model.chain_from_lengths(&Matrix3::identity(), &Vector3::zeros(), &lengths, &warm)
        else {
            continue;
        };
        let conditions = match inverse_conditions(model, &chain, cfg.task) {
            Ok(c) => c,
            Err(SearchError::Model(_)) => continue,
            Err(e) => return Err(e),
        };
        samples_evaluated += 1;
        let c = cfg.target_of(&conditions);
        if best_sample.as_ref().is_none_or(|(b, _)| c < *b) {
            best_sample = Some((c, lengths.clone()));
        }
        if !cfg.kinematic_too(&conditions) {
            candidates.push((c, i, chain));
        }
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    candidates.truncate(cfg.starts);

    let mut found = Vec::new();
    let mut attempts = Vec::new();
    let mut box_min: Option<(f64, Vec<f64>)> = None;
    for (rank, (c0, index, chain0)) in candidates.iter().enumerate() {
        let end = refine(model, chain0, cfg)?;
        let result = judge(model, cfg, end, *index, &mut found)?;
        attempts.push(Attempt {
            start_sample: *index,
            kind: StartKind::Sample,
            start_inverse_condition: *c0,
            result,
        });
        if rank < cfg.box_starts {
            let (v, chain) = box_minimum(model, cfg, chain0)?;
            if box_min.as_ref().is_none_or(|(b, _)| v < *b) {
                box_min = Some((v, chain.lengths().collect()));
            }
            let end = refine(model, &chain, cfg)?;
            let result = judge(model, cfg, end, *index, &mut found)?;
            attempts.push(Attempt {
                start_sample: *index,
                kind: StartKind::BoxMinimum,
                start_inverse_condition: v,
                result,
            });
        }
    }
    found.sort_by(|a, b| b.separation().total_cmp(&a.separation()));
    Ok(SearchOutcome {
        found,
        samples_evaluated,
        best_sample,
        box_minimum: box_min,
        attempts,
    })
}
