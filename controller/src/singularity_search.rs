//! The singularities of §IV, found and classified: where the generalized (free-floating)
//! task Jacobian loses rank while the fixed-base one keeps it (a *dynamic* singularity,
//! §IV.A), and how that depends on the masses (§IV.A point 1, §IV.B).
//!
//! Offline analysis: this module allocates and is never on the control path.
//!
//! # Three Jacobians of one task
//!
//! For the docking plane's task (the 5-DOF docking vector of Eqs. 8-8c, or the 3-DOF
//! centroid velocity alone), in actuator rates l̇:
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
//! a manifold of codimension n − m + 1 in d-space (2 for the 5-DOF task on 2 bays).
//! Minimising σ_min² = min_{|u|=1} |Jᵀu|² is minimising |F|² over (d, u), and F = 0 is its
//! global minimum; so the search
//! 1. samples the soft stroke box with a deterministic low-discrepancy (Kronecker) sequence
//!    and keeps the samples with the smallest σ_min/σ_max (the fixed-base Jacobian must stay
//!    regular there when a dynamic singularity is wanted),
//! 2. from each, with u the left singular vector of σ_min, runs Levenberg–Marquardt on F:
//!    `Δz = −DFᵀ(DF DFᵀ + λI)⁻¹ F`, λ → 0 as |F| drops (the minimum-norm Newton step of an
//!    underdetermined system, quadratically convergent to the nearest point of the
//!    manifold), `DF = [ ∂(Jᵀu)/∂d , Jᵀ ; 0 , uᵀ ]` with ∂(Jᵀu)/∂d by central differences
//!    of the analytic J (J is smooth in d, so the error is O(h²)),
//! 3. keeps the converged points whose lengths are inside the stroke box, de-duplicated,
//!    best (largest stroke clearance) first.
//!
//! Rank is independent of the column coordinates (ḋ or l̇, related by the invertible ∂l/∂d
//! of every bay) and of the port's frame (Eq. 25 maps the normal's tangent plane onto
//! (φ̇, θ̇) invertibly for cos θ ≠ 0), so F is solved in ḋ with a fixed port and the result
//! is judged in l̇ with a port on the docking plane's own pose (φ = θ = 0, where Eq. 25 is
//! an isometry of the tangent plane).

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
const BORDER_COLS: usize = MAX_JOINTS + 5;
type Border = BoundedMatrix<BORDER_ROWS, BORDER_COLS>;

/// Central-difference step in d for ∂(Jᵀu)/∂d, m.
const FD_STEP_M: f64 = 1e-6;
/// Levenberg–Marquardt iterations per start.
const MAX_ITERATIONS: usize = 80;
/// Largest change of any governing-vector component in one step, m.
const MAX_STEP_M: f64 = 0.02;
/// Two converged points closer than this (largest length difference) are the same one.
const SAME_POINT_M: f64 = 1e-4;

/// Which task of the docking plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Task {
    /// The five-DOF docking vector: centroid velocity and (φ̇, θ̇) of its normal (Eqs. 8-8c).
    Docking,
    /// The docking plane's centroid velocity alone (3 rows, Eq. 8b).
    Centroid,
}

impl Task {
    /// Rows of the task.
    pub fn rows(self) -> usize {
        match self {
            Task::Docking => 5,
            Task::Centroid => 3,
        }
    }

    /// A short name for output.
    pub fn as_str(self) -> &'static str {
        match self {
            Task::Docking => "docking (5-DOF)",
            Task::Centroid => "centroid (3-DOF)",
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
    #[error("model: {0}")]
    Model(#[from] ModelError),
    #[error("linear algebra: {0}")]
    Ik(#[from] IkError),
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
    }
    j
}

/// The three task Jacobians in actuator rates l̇, with the port on the docking plane.
#[derive(Clone, Debug)]
pub struct TaskJacobians {
    pub generalized: TaskMatrix,
    pub fixed_base: TaskMatrix,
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

/// A configuration classified: both classifications of `classify_singularity` (against the
/// fixed-base and against the pseudokinematic J_d) and every singular value.
#[derive(Clone, Debug)]
pub struct Analysis {
    pub task: Task,
    pub chain: ChainPose,
    /// Actuator lengths, bay-major.
    pub lengths: Vec<f64>,
    /// J_gen against the fixed-base J_d.
    pub report: SingularityReport,
    /// J_gen against the pseudokinematic J_d.
    pub pseudokinematic_report: SingularityReport,
    /// Singular values (descending) of J_gen, J_fix and J_pk, in actuator rates.
    pub generalized_sv: Vec<f64>,
    pub fixed_base_sv: Vec<f64>,
    pub pseudokinematic_sv: Vec<f64>,
}

impl Analysis {
    /// The class against the fixed-base J_d.
    pub fn class(&self) -> SingularityClass {
        self.report.class
    }

    /// σ_min/σ_max of J_gen, J_fix and J_pk.
    pub fn inverse_conditions(&self) -> [f64; 3] {
        [
            self.report.generalized.inverse_condition,
            self.report.pseudokinematic.inverse_condition,
            self.pseudokinematic_report.pseudokinematic.inverse_condition,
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
    pub task: Task,
    /// The Jacobian whose rank loss is sought: `Generalized` for dynamic singularities,
    /// `FixedBase` for kinematic ones.
    pub target: JacobianKind,
    /// The soft stroke range every length must stay in.
    pub soft_min_m: f64,
    pub soft_max_m: f64,
    /// Samples of the stroke box.
    pub samples: usize,
    /// How many of the best samples are refined.
    pub starts: usize,
    /// A refined point counts as singular when σ_min/σ_max of the target is below this.
    pub singular_tolerance: f64,
    /// For `Generalized`: the fixed-base and pseudokinematic σ_min/σ_max must stay above
    /// this (at the samples chosen as starts and at the result), so that what is found is a
    /// dynamic singularity and not a kinematic one.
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
            samples: 4000,
            starts: 12,
            singular_tolerance: 1e-8,
            regular_floor: 1e-3,
        }
    }

    fn validate(&self) -> Result<(), SearchError> {
        if !(self.soft_min_m.is_finite()
            && self.soft_max_m.is_finite()
            && self.soft_min_m < self.soft_max_m)
        {
            return Err(SearchError::Invalid("stroke range"));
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
}

/// One singular configuration the search converged to.
#[derive(Clone, Debug)]
pub struct Found {
    /// The configuration, classified (tolerance: the search's `singular_tolerance`).
    pub analysis: Analysis,
    /// Smallest distance of any length from the nearer soft limit, m.
    pub clearance_m: f64,
    /// The sample it started from (index in the sequence) and its σ_min/σ_max there.
    pub start_sample: usize,
    pub start_inverse_condition: f64,
    /// Levenberg–Marquardt iterations taken.
    pub iterations: usize,
}

/// What a search did.
#[derive(Clone, Debug)]
pub struct SearchOutcome {
    /// Distinct singular points inside the stroke range, largest clearance first.
    pub found: Vec<Found>,
    /// Samples that gave a valid configuration.
    pub samples_evaluated: usize,
    /// Starts refined.
    pub starts_refined: usize,
    /// The smallest target σ_min/σ_max over all samples (before refinement) and its
    /// lengths.
    pub best_sample: Option<(f64, Vec<f64>)>,
    /// Every refinement, in the order tried: what became of each start.
    pub attempts: Vec<Attempt>,
}

/// What one refinement ended in.
#[derive(Clone, Debug, PartialEq)]
pub enum AttemptResult {
    /// Did not reach F = 0 (left a bay's workspace or stalled at a positive minimum of
    /// σ_min).
    NotConverged,
    /// Reached a singular point of the target, but some length is outside the stroke range
    /// (negative clearance, m).
    OutsideStroke { lengths: Vec<f64>, clearance_m: f64 },
    /// Reached a singular point inside the range where the fixed-base or pseudokinematic
    /// Jacobian is singular too (σ_min/σ_max of J_gen, J_fix, J_pk).
    NotDynamic { lengths: Vec<f64>, inverse_conditions: [f64; 3] },
    /// Accepted (an entry of `found`, unless it duplicates an earlier one).
    Found { lengths: Vec<f64>, duplicate: bool },
}

/// One start and its refinement.
#[derive(Clone, Debug, PartialEq)]
pub struct Attempt {
    pub start_sample: usize,
    pub start_inverse_condition: f64,
    pub result: AttemptResult,
}

/// Point i of the Kronecker sequence in `dims` dimensions (Roberts' generalized golden
/// ratio): evenly spread in the unit cube, deterministic.
fn kronecker(i: usize, dims: usize, out: &mut [f64]) {
    // φ_d: the positive root of x^(d+1) = x + 1.
    let mut phi = 2.0f64;
    for _ in 0..64 {
        phi = (1.0 + phi).powf(1.0 / (dims as f64 + 1.0));
    }
    let mut alpha = 1.0;
    for o in out.iter_mut().take(dims) {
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
    ChainPose::from_governing_vectors(&model.geometry, &Matrix3::identity(), &Vector3::zeros(), &ds)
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

/// Levenberg–Marquardt on F from (d, u); returns the final d and the iterations, or None
/// when it leaves the workspace for good or stalls above the tolerance.
fn refine(
    model: &VgtModel,
    d0: &[f64],
    u0: &[f64],
    port: &Port,
    cfg: &SearchConfig,
) -> Result<Option<(Vec<f64>, usize)>, SearchError> {
    let (n, m) = (d0.len(), u0.len());
    let mut d = d0.to_vec();
    let mut u = u0.to_vec();
    let mut j = target_jacobian(model, &d, port, cfg)?;
    let mut f = residual(&j, &u);
    let mut lambda = 1e-3;
    for iteration in 0..MAX_ITERATIONS {
        let scale = j.view().norm();
        // |Jᵀu| with |u| = 1 is σ_min once u is the left singular vector: stop at rounding.
        if norm(&f[..n]) <= 1e-15 * scale && f[n].abs() < 1e-15 {
            return Ok(Some((d, iteration)));
        }
        // DF = [∂(Jᵀu)/∂d , Jᵀ ; 0 , uᵀ].
        let mut df = Border::zeros(n + 1, n + m);
        for i in 0..n {
            let mut shifted = d.clone();
            shifted[i] = d[i] + FD_STEP_M;
            let plus = target_jacobian(model, &shifted, port, cfg);
            shifted[i] = d[i] - FD_STEP_M;
            let minus = target_jacobian(model, &shifted, port, cfg);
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
            // Δz = −Σ σ/(σ² + λσ_max²) (u_kᵀF) v_k.
            let l2 = lambda * sv[0] * sv[0];
            let mut step = vec![0.0; n + m];
            for (k, &s) in sv.iter().enumerate() {
                if s <= 0.0 {
                    continue;
                }
                let g = s / (s * s + l2) * coef[k];
                for (x, st) in step.iter_mut().enumerate() {
                    *st -= g * vv[(x, k)];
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
            if let Ok(j_try) = target_jacobian(model, &d_try, port, cfg) {
                let f_try = residual(&j_try, &u_try);
                if norm(&f_try) < norm(&f) {
                    (d, u, j, f) = (d_try, u_try, j_try, f_try);
                    lambda = (lambda / 10.0).max(1e-15);
                    accepted = true;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !accepted {
            // No step decreases |F|: converged to rounding, or stuck at a positive minimum.
            let ok = norm(&f[..n]) <= 1e-12 * scale;
            return Ok(ok.then_some((d, iteration)));
        }
    }
    Ok(None)
}

/// Finds singular points of the target Jacobian inside the stroke range (module doc).
pub fn search(model: &VgtModel, cfg: &SearchConfig) -> Result<SearchOutcome, SearchError> {
    cfg.validate()?;
    let joints = 3 * model.bays();
    let (lo, hi) = (cfg.soft_min_m, cfg.soft_max_m);
    let warm = model.straight((lo + hi) / 2.0)?;
    let mut unit = vec![0.0; joints];
    let mut lengths = vec![0.0; joints];
    // (target σ_min/σ_max, sample index, governing vectors).
    let mut candidates: Vec<(f64, usize, Vec<f64>)> = Vec::new();
    let mut evaluated = 0;
    let mut best_sample: Option<(f64, Vec<f64>)> = None;
    for i in 0..cfg.samples {
        kronecker(i, joints, &mut unit);
        for (l, x) in lengths.iter_mut().zip(&unit) {
            *l = lo + (hi - lo) * x;
        }
        let Ok(chain) =
            model.chain_from_lengths(&Matrix3::identity(), &Vector3::zeros(), &lengths, &warm)
        else {
            continue;
        };
        let Ok(j) = TaskJacobians::new(model, &chain, cfg.task) else {
            continue;
        };
        evaluated += 1;
        let cond = |m: &TaskMatrix| -> Result<f64, SearchError> {
            let svd = Svd::new(m)?;
            Ok(svd.sigma_min() / svd.sigma_max())
        };
        let target = match cfg.target {
            JacobianKind::Generalized => &j.generalized,
            JacobianKind::FixedBase => &j.fixed_base,
            JacobianKind::Pseudokinematic => &j.pseudokinematic,
        };
        let c = cond(target)?;
        if best_sample.as_ref().is_none_or(|(b, _)| c < *b) {
            best_sample = Some((c, lengths.clone()));
        }
        if cfg.target == JacobianKind::Generalized
            && (cond(&j.fixed_base)? < cfg.regular_floor
                || cond(&j.pseudokinematic)? < cfg.regular_floor)
        {
            continue;
        }
        candidates.push((c, i, flat(&chain)));
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    candidates.truncate(cfg.starts);

    let mut found: Vec<Found> = Vec::new();
    let mut attempts = Vec::new();
    let starts_refined = candidates.len();
    for (c0, index, d0) in candidates {
        let result = refine_start(model, cfg, &d0)?;
        let result = match result {
            None => AttemptResult::NotConverged,
            Some((chain, iterations)) => {
                let lengths: Vec<f64> = chain.lengths().collect();
                let clearance_m = stroke_clearance(&lengths, lo, hi);
                let analysis = analyse_chain(model, &chain, cfg.task, cfg.singular_tolerance)?;
                let conds = analysis.inverse_conditions();
                let target = match cfg.target {
                    JacobianKind::Generalized => conds[0],
                    JacobianKind::FixedBase => conds[1],
                    JacobianKind::Pseudokinematic => conds[2],
                };
                if target >= cfg.singular_tolerance {
                    AttemptResult::NotConverged
                } else if clearance_m < 0.0 {
                    AttemptResult::OutsideStroke {
                        lengths,
                        clearance_m,
                    }
                } else if cfg.target == JacobianKind::Generalized
                    && (conds[1] < cfg.regular_floor || conds[2] < cfg.regular_floor)
                {
                    AttemptResult::NotDynamic {
                        lengths,
                        inverse_conditions: conds,
                    }
                } else {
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
                            start_sample: index,
                            start_inverse_condition: c0,
                            iterations,
                        });
                    }
                    AttemptResult::Found { lengths, duplicate }
                }
            }
        };
        attempts.push(Attempt {
            start_sample: index,
            start_inverse_condition: c0,
            result,
        });
    }
    found.sort_by(|a, b| b.clearance_m.total_cmp(&a.clearance_m));
    Ok(SearchOutcome {
        found,
        samples_evaluated: evaluated,
        starts_refined,
        best_sample,
        attempts,
    })
}

/// Refines one start (flat governing vectors): u from the SVD there, then [`refine`].
fn refine_start(
    model: &VgtModel,
    cfg: &SearchConfig,
    d0: &[f64],
) -> Result<Option<(ChainPose, usize)>, SearchError> {
    let chain0 = chain_from_flat(model, d0)?;
    let port = port_at_docking_plane(&chain0);
    let free = FreeFloating::new(&model.mass, &chain0)?;
    let j0 = task_jacobian_d(&chain0, &free, &port, cfg.task, cfg.target);
    let svd = Svd::new(&j0)?;
    let k = svd.singular_values().len() - 1;
    let u0: Vec<f64> = (0..j0.rows()).map(|r| svd.u()[(r, k)]).collect();
    let Some((d, iterations)) = refine(model, d0, &u0, &port, cfg)? else {
        return Ok(None);
    };
    Ok(chain_from_flat(model, &d).ok().map(|c| (c, iterations)))
}
