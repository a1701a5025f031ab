//! Task priority of any order (Eqs. 16–18) and the self-motion of Eq. 20.
//!
//! With task 0 the main task (J_e, ẋ_e) and tasks 1, 2, … the motion constraints
//! (J_ci, ċ_i) in decreasing priority, starting from `ḋ_{−1} = 0`, `P_{−1} = I`:
//!
//! ```text
//! Ĵ_i = J_ci P_{i−1}
//! ḋ_i = ḋ_{i−1} + Ĵ_i⁺ (ċ_i − J_ci ḋ_{i−1})
//! P_i = P_{i−1} − Ĵ_i⁺ Ĵ_i                 (Eq. 17/18 form, ProjectorForm::Sum)
//!     = P_{i−1} (I − Ĵ_i⁺ Ĵ_i)             (Eq. 16 form,    ProjectorForm::Product)
//! ḋ   = ḋ_last + P_last ḋ_r
//! ```
//!
//! For i = 1, 2 this is literally Eqs. 16a/18a (`J_1 = J_c1(I − J_e⁺J_e)`,
//! `ẋ_1 = ċ_1 − J_c1 J_e⁺ẋ_e`, `ẋ_2 = ċ_2 − J_c2(J_e⁺ẋ_e + J_1⁺ẋ_1)`). The two projector
//! forms agree because `P_{i−1} Ĵ_i⁺ = Ĵ_i⁺` for a symmetric idempotent `P_{i−1}` (the
//! identity `B[CB]⁺ = [CB]⁺` the paper cites); they differ only in rounding. P_i is the
//! orthogonal projector onto `N(J_e) ∩ N(J_c1) ∩ … ∩ N(J_ci)`, so every later term leaves
//! all earlier tasks' rates untouched: `J_ck ḋ` is decided at level k alone.
//!
//! Truncation: a `Default`/`Relative` tolerance is taken relative to the Frobenius norm of
//! the unprojected J_ci, not of Ĵ_i. When the earlier tasks use up a lower task's freedom,
//! Ĵ_i is pure rounding residue (~ε‖J_ci‖); a tolerance relative to its own σ_max would
//! count that residue as rank and amplify it by ~1/ε.
//!
//! Damping (optional per level) uses the damped inverse for the step of that level but
//! the truncated, undamped projector, so damping a level never disturbs higher levels.

use super::error::{expect_dim, expect_finite, IkError};
use super::pinv::{apply_filter, subtract_row_space, DampingConfig};
use crate::linalg::{ops, BoundedMatrix, BoundedVector, Svd, Tolerance};

pub use crate::capacity::MAX_PRIORITY_LEVELS;

/// One priority level: `J_ci ḋ = ċ_i`.
#[derive(Clone, Copy, Debug)]
pub struct Task<'a, const R: usize, const C: usize> {
    /// The task Jacobian J_ci (m_i × n).
    pub jacobian: &'a BoundedMatrix<R, C>,
    /// The desired task rate ċ_i (m_i).
    pub rate: &'a BoundedVector<R>,
    /// Damped least squares for this level's step, when set.
    pub damping: Option<DampingConfig>,
}

impl<'a, const R: usize, const C: usize> Task<'a, R, C> {
    /// An undamped level.
    pub fn new(jacobian: &'a BoundedMatrix<R, C>, rate: &'a BoundedVector<R>) -> Self {
        Self {
            jacobian,
            rate,
            damping: None,
        }
    }

    /// The same level with a damped step.
    pub fn damped(self, damping: DampingConfig) -> Self {
        Self {
            damping: Some(damping),
            ..self
        }
    }
}

/// A fixed-capacity list of levels in priority order (index 0 = main task).
pub type TaskList<'a, const R: usize, const C: usize> =
    heapless::Vec<Task<'a, R, C>, MAX_PRIORITY_LEVELS>;

/// How the null-space projector is carried from level to level (same result in exact
/// arithmetic).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProjectorForm {
    /// Eq. 16: `P_i = P_{i−1}(I − Ĵ_i⁺Ĵ_i)`, the product of projectors.
    Product,
    /// Eqs. 17/18: `P_i = I − Σ_k Ĵ_k⁺Ĵ_k`; cheaper and symmetric by construction.
    Sum,
}

/// Solver options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PriorityConfig {
    /// Truncation of each level (see the module doc for what `Default`/`Relative` mean).
    pub tolerance: Tolerance,
    /// Projector update.
    pub form: ProjectorForm,
}

impl Default for PriorityConfig {
    fn default() -> Self {
        Self {
            tolerance: Tolerance::Default,
            form: ProjectorForm::Sum,
        }
    }
}

/// Result of a priority solve.
#[derive(Clone, Debug)]
pub struct PrioritySolution<const C: usize> {
    /// The joint rates ḋ.
    pub rates: BoundedVector<C>,
    /// The final projector P_last onto the joint motions no level constrains.
    pub projector: BoundedMatrix<C, C>,
    /// Number of levels solved.
    pub levels: usize,
    /// rank(Ĵ_i) per level: less than the level's rows means that level is (partly)
    /// blocked by higher ones or singular.
    pub level_ranks: [usize; MAX_PRIORITY_LEVELS],
    /// λ² used per level (0 when undamped or far from singular).
    pub lambda_sq: [f64; MAX_PRIORITY_LEVELS],
    /// What each level added to `rates` (its step Ĵ_i⁺(ċ_i − J_ci ḋ_{i−1})), and, after
    /// the last level, the null-space term P_last ḋ_r: `rates` is their sum. Level i's
    /// step lies in the null space of every higher level, so scaling it down (to respect a
    /// speed limit, say) never disturbs the higher levels.
    pub increments: [BoundedVector<C>; MAX_PRIORITY_LEVELS + 1],
    /// Singular values of the main task's Jacobian (level 0, unprojected), descending:
    /// the solve has them anyway, and singularity monitoring needs them.
    main_sigma: [f64; C],
    main_sigma_len: usize,
}

impl<const C: usize> PrioritySolution<C> {
    /// An empty solution for `n` joints (what a [`PrioritySolver`] fills in place).
    fn empty(n: usize) -> Self {
        Self {
            rates: BoundedVector::zeros(n, 1),
            projector: BoundedMatrix::identity(n),
            levels: 0,
            level_ranks: [0; MAX_PRIORITY_LEVELS],
            lambda_sq: [0.0; MAX_PRIORITY_LEVELS],
            increments: [BoundedVector::zeros(n, 1); MAX_PRIORITY_LEVELS + 1],
            main_sigma: [0.0; C],
            main_sigma_len: 0,
        }
    }

    /// Singular values of the main task's Jacobian J_e, descending.
    pub fn main_singular_values(&self) -> &[f64] {
        &self.main_sigma[..self.main_sigma_len]
    }
}

/// Levels that keep a decomposition of their own in a [`PrioritySolver`]: the shipped
/// scenarios stack at most three (each decomposition has the full capacity, and a deep
/// stack of them would not fit a thread's stack).
pub const WARM_LEVELS: usize = 3;

/// The solver with its workspace: a control loop keeps one and solves every step in place,
/// so no step copies or zeroes the capacity-sized projector and decompositions again.
#[derive(Clone, Debug)]
pub struct PrioritySolver<const R: usize, const C: usize> {
    /// One decomposition per level for the first [`WARM_LEVELS`] levels, each starting
    /// from its level's last one (a control loop's Jacobians change slowly); deeper levels
    /// share the last slot. Any start gives the same result to rounding.
    svds: [Svd<R, C>; WARM_LEVELS + 1],
    j_hat: BoundedMatrix<R, C>,
    solution: PrioritySolution<C>,
}

impl<const R: usize, const C: usize> Default for PrioritySolver<R, C> {
    fn default() -> Self {
        Self {
            svds: core::array::from_fn(|_| Svd::default()),
            j_hat: BoundedMatrix::default(),
            solution: PrioritySolution::empty(0),
        }
    }
}

/// Solves the levels in priority order, then adds `P_last ḋ_r` when `d_r` is given.
pub fn solve_priority<const R: usize, const C: usize>(
    tasks: &[Task<'_, R, C>],
    d_r: Option<&BoundedVector<C>>,
    cfg: &PriorityConfig,
) -> Result<PrioritySolution<C>, IkError> {
    PrioritySolver::<R, C>::default()
        .solve(tasks, d_r, cfg)
        .cloned()
}

impl<const R: usize, const C: usize> PrioritySolver<R, C> {
    /// The last solution (empty before the first solve).
    pub fn solution(&self) -> &PrioritySolution<C> {
        &self.solution
    }

    /// As [`solve_priority`], into this solver's storage.
    pub fn solve(
        &mut self,
        tasks: &[Task<'_, R, C>],
        d_r: Option<&BoundedVector<C>>,
        cfg: &PriorityConfig,
    ) -> Result<&PrioritySolution<C>, IkError> {
        let Some(first) = tasks.first() else {
            return Err(IkError::InvalidParameter {
                what: "task list is empty",
            });
        };
        if tasks.len() > MAX_PRIORITY_LEVELS {
            return Err(IkError::InvalidParameter {
                what: "more than MAX_PRIORITY_LEVELS tasks",
            });
        }
        let n = first.jacobian.cols();
        for t in tasks {
            expect_dim("task jacobian cols", n, t.jacobian.cols())?;
            expect_dim("task rate rows", t.jacobian.rows(), t.rate.len())?;
            expect_finite("task rate", t.rate)?;
            if let Some(c) = &t.damping {
                c.validate()?;
            }
        }
        if let Some(d_r) = d_r {
            expect_dim("d_r rows", n, d_r.len())?;
            expect_finite("d_r", d_r)?;
        }
        let (j_hat, sol) = (&mut self.j_hat, &mut self.solution);
        sol.rates.reset(n, 1);
        sol.projector.set_identity(n);
        sol.levels = tasks.len();
        sol.level_ranks = [0; MAX_PRIORITY_LEVELS];
        sol.lambda_sq = [0.0; MAX_PRIORITY_LEVELS];
        for inc in &mut sol.increments {
            inc.reset(n, 1);
        }
        for (i, t) in tasks.iter().enumerate() {
            let svd = &mut self.svds[i.min(WARM_LEVELS)];
            if i == 0 {
                svd.compute_warm(t.jacobian)?; // P_{−1} = I
                let sigma = svd.singular_values();
                sol.main_sigma[..sigma.len()].copy_from_slice(sigma);
                sol.main_sigma_len = sigma.len();
            } else {
                ops::mul_into(j_hat, t.jacobian, &sol.projector)?;
                svd.compute_warm(j_hat)?;
            }
            let thr = level_threshold(t.jacobian, cfg.tolerance)?;
            let r = svd.rank(Tolerance::Absolute(thr))?;
            // Residual ċ_i − J_ci ḋ_{i−1} of this level before its own step.
            let mut res = *t.rate;
            ops::gemv_into(&mut res, -1.0, t.jacobian, &sol.rates, 1.0)?;
            let step = match &t.damping {
                None => apply_filter(svd, &res, r, |s| 1.0 / s),
                Some(c) => {
                    let l2 = if r > 0 {
                        c.lambda_sq_for(svd.singular_values()[r - 1])
                    } else {
                        0.0
                    };
                    sol.lambda_sq[i] = l2;
                    apply_filter(svd, &res, r, |s| s / (s * s + l2))
                }
            };
            sol.rates.axpy(1.0, &step);
            sol.increments[i] = step;
            sol.level_ranks[i] = r;
            match cfg.form {
                ProjectorForm::Sum => subtract_row_space(&mut sol.projector, svd, r),
                ProjectorForm::Product => multiply_complement(&mut sol.projector, svd, r),
            }
        }
        if let Some(d_r) = d_r {
            let h = &mut sol.increments[tasks.len()];
            ops::mul_into(h, &sol.projector, d_r)?;
            sol.rates.axpy(1.0, h);
        }
        Ok(&self.solution)
    }
}

/// Absolute truncation threshold of a level, scaled by the unprojected ‖J_ci‖_F.
pub(crate) fn level_threshold<const R: usize, const C: usize>(
    j: &BoundedMatrix<R, C>,
    tol: Tolerance,
) -> Result<f64, IkError> {
    let scale = j.view().norm();
    let t = match tol {
        Tolerance::Default => j.rows().max(j.cols()) as f64 * f64::EPSILON * scale,
        Tolerance::Relative(r) if r.is_finite() && r >= 0.0 => r * scale,
        Tolerance::Absolute(a) if a.is_finite() && a >= 0.0 => a,
        _ => return Err(IkError::InvalidParameter { what: "tolerance" }),
    };
    Ok(t)
}

/// `p ← p (I − V_r V_rᵀ) = p − (p V_r) V_rᵀ` (Eq. 16's product, without the n³ product).
fn multiply_complement<const R: usize, const C: usize>(
    p: &mut BoundedMatrix<C, C>,
    svd: &Svd<R, C>,
    r: usize,
) {
    let n = svd.cols();
    let v = svd.v();
    let pv =
        BoundedMatrix::<C, R>::from_fn(n, r, |i, k| (0..n).map(|l| p[(i, l)] * v[(l, k)]).sum());
    for j in 0..n {
        for i in 0..n {
            p[(i, j)] -= (0..r).map(|k| pv[(i, k)] * v[(j, k)]).sum::<f64>();
        }
    }
}

/// Self-motion with both endplanes static (§III.C.3, Eq. 20 corrected).
///
/// The printed Eq. 20, `ḋ = J_c2 (I − J_e⁺J_e − J_1⁺J_1) ċ_2`, cannot be right: J_c2 is
/// q×n and the projector n×n, so the product is q×n and cannot multiply the q-vector ċ_2
/// (unless q = n), and it would yield a task-space, not a joint-space, vector. Setting
/// `ẋ_e = 0` and `ċ_1 = 0` in Eq. 18 gives `ḋ_1 = J_e⁺·0 + J_1⁺(0 − J_c1·0) = 0`, so
/// `ẋ_2 = ċ_2` and
///
/// `ḋ = [J_c2 (I − J_e⁺J_e − J_1⁺J_1)]⁺ ċ_2 + P_2 ḋ_r = J_2⁺ ċ_2 + P_2 ḋ_r`,
///
/// the pseudo-inverse brackets having been lost in print. Because the rows of `J_2⁺` lie
/// in `N(J_e) ∩ N(J_c1)`, the result keeps both endplanes still: `J_e ḋ = 0`, `J_c1 ḋ = 0`.
pub fn self_motion<const R: usize, const C: usize>(
    j_e: &BoundedMatrix<R, C>,
    j_c1: &BoundedMatrix<R, C>,
    j_c2: &BoundedMatrix<R, C>,
    c2_dot: &BoundedVector<R>,
    d_r: Option<&BoundedVector<C>>,
    cfg: &PriorityConfig,
) -> Result<PrioritySolution<C>, IkError> {
    let still_e = BoundedVector::<R>::zeros(j_e.rows(), 1);
    let still_1 = BoundedVector::<R>::zeros(j_c1.rows(), 1);
    let tasks = [
        Task::new(j_e, &still_e),
        Task::new(j_c1, &still_1),
        Task::new(j_c2, c2_dot),
    ];
    solve_priority(&tasks, d_r, cfg)
}
