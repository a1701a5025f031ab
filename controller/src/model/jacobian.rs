//! Fixed-base and generalized (free-floating) Jacobians, paper Eqs. 1-8c, 13, 15, 21a.
//!
//! Joint coordinates are the governing-vector rates ḋ_1..ḋ_N (flat, bay-major, each in its
//! bay's bottom frame), as in the paper; [`FreeFloating::to_actuator_rates`] converts any
//! Jacobian to actuator rates l̇ through the bays' ∂l/∂d.
//!
//! The free endplane's reaction (Eq. 4 in 3-D): with ρ_n = x_n − c and the fixed-base node
//! velocities u_n = J_n ḋ, every node moves as ẋ_n = v + ω × ρ_n + u_n. P = 0 gives
//! M v = −Σ μ_n u_n and L = 0 gives I_c ω = −Σ g_n × u_n (see `momentum`). Both sums are
//! formed in O(N) from suffix sums over the planes above each bay, since everything above
//! bay k moves rigidly with it.

use super::chain::{node_index, ChainPose};
use super::mass::MassModel;
use super::momentum::MassProperties;
use super::ModelError;
use crate::linalg::BoundedMatrix;
use crate::{MAX_BAYS, MAX_JOINTS, MAX_PLANES};
use nalgebra::{Matrix3, Vector3};

/// A 3 × 3N matrix stored as one 3×3 block per bay: the shape of the Jacobian of any point
/// velocity or angular velocity with respect to the joint rates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlockRow {
    bays: usize,
    blocks: [Matrix3<f64>; MAX_BAYS],
}

impl BlockRow {
    /// The zero block row for N bays.
    pub fn zeros(bays: usize) -> Self {
        Self {
            bays,
            blocks: [Matrix3::zeros(); MAX_BAYS],
        }
    }

    /// Block of bay k (k = 1..=N).
    pub fn block(&self, k: usize) -> &Matrix3<f64> {
        &self.blocks[k - 1]
    }

    /// Mutable block of bay k (k = 1..=N).
    pub fn block_mut(&mut self, k: usize) -> &mut Matrix3<f64> {
        &mut self.blocks[k - 1]
    }

    /// Number of bays.
    pub fn bays(&self) -> usize {
        self.bays
    }

    /// The 3-vector this row gives for joint rates (3N, bay-major).
    pub fn apply(&self, rates: &[f64]) -> Vector3<f64> {
        debug_assert_eq!(rates.len(), 3 * self.bays);
        (0..self.bays).fold(Vector3::zeros(), |acc, k| {
            acc + self.blocks[k] * Vector3::from_column_slice(&rates[3 * k..3 * k + 3])
        })
    }

    /// M · self.
    pub fn premultiply(&self, m: &Matrix3<f64>) -> Self {
        let mut out = *self;
        for b in &mut out.blocks[..self.bays] {
            *b = m * *b;
        }
        out
    }

    /// self + other.
    pub fn plus(&self, other: &Self) -> Self {
        let mut out = *self;
        for (a, b) in out.blocks[..self.bays].iter_mut().zip(&other.blocks) {
            *a += b;
        }
        out
    }

    /// Writes the three rows into `out` at rows `row0..row0+3`, columns 0..3N.
    pub fn write_rows<const R: usize, const C: usize>(
        &self,
        out: &mut BoundedMatrix<R, C>,
        row0: usize,
    ) {
        for k in 0..self.bays {
            for i in 0..3 {
                for j in 0..3 {
                    out[(row0 + i, 3 * k + j)] = self.blocks[k][(i, j)];
                }
            }
        }
    }

    /// Writes `rows` (a 2×3 or 1×3 map applied to this row) into `out` at `row0..`.
    pub fn write_mapped_rows<const R: usize, const C: usize, const M: usize>(
        &self,
        map: &nalgebra::SMatrix<f64, M, 3>,
        out: &mut BoundedMatrix<R, C>,
        row0: usize,
    ) {
        for k in 0..self.bays {
            let b = map * self.blocks[k];
            for i in 0..M {
                for j in 0..3 {
                    out[(row0 + i, 3 * k + j)] = b[(i, j)];
                }
            }
        }
    }
}

/// Everything the free-floating constraint gives for one configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct FreeFloating {
    bays: usize,
    /// Mass, centre and inertia of the whole structure.
    pub mass: MassProperties,
    /// W_k = R_{k−1} Ω_k: the angular velocity that ḋ_k gives everything above bay k.
    relative_angular: [Matrix3<f64>; MAX_BAYS],
    /// (∂l_k/∂d_k)⁻¹ per bay, for actuator-rate coordinates.
    inverse_length_jacobian: [Matrix3<f64>; MAX_BAYS],
    /// Fixed-base linear momentum per joint rate: `Σ μ_n J_n` (the P part of the paper's
    /// H_k, Eq. 3).
    pub linear_momentum: BlockRow,
    /// Fixed-base angular momentum about c per joint rate: `Σ [g_n]× J_n` (the L part of
    /// the paper's H_k, Eq. 3).
    pub angular_momentum: BlockRow,
    /// ω_0 = reaction_angular · ḋ (paper's −H_0⁻¹ H_k, Eq. 4).
    pub reaction_angular: BlockRow,
    /// Velocity of the point of the rigid base motion at the centre of mass: v = this · ḋ.
    pub reaction_linear: BlockRow,
}

impl FreeFloating {
    /// Mass properties and the reaction for this configuration.
    pub fn new(model: &MassModel, chain: &ChainPose) -> Result<Self, ModelError> {
        let bays = chain.bays();
        let mut free = Self {
            bays,
            mass: MassProperties::new(model, chain.nodes()),
            relative_angular: [Matrix3::zeros(); MAX_BAYS],
            inverse_length_jacobian: [Matrix3::zeros(); MAX_BAYS],
            linear_momentum: BlockRow::zeros(bays),
            angular_momentum: BlockRow::zeros(bays),
            reaction_angular: BlockRow::zeros(bays),
            reaction_linear: BlockRow::zeros(bays),
        };
        free.fill(chain)?;
        Ok(free)
    }

    /// Recomputes everything for a new configuration of the same structure, in place (the
    /// control step's path). After an error the contents are meaningless: update again.
    pub fn update(&mut self, model: &MassModel, chain: &ChainPose) -> Result<(), ModelError> {
        self.bays = chain.bays();
        self.mass.update(model, chain.nodes());
        self.fill(chain)
    }

    /// `body`'s reaction after the whole structure moves rigidly by x ↦ R x + t: every
    /// vector quantity turns with R (the reaction is equivariant), ∂l/∂d stays.
    pub fn move_from(&mut self, body: &Self, rotation: &Matrix3<f64>, translation: &Vector3<f64>) {
        let bays = body.bays;
        self.bays = bays;
        self.mass.move_from(&body.mass, rotation, translation);
        for (w, b) in self.relative_angular[..bays]
            .iter_mut()
            .zip(&body.relative_angular)
        {
            *w = rotation * b;
        }
        self.inverse_length_jacobian[..bays].copy_from_slice(&body.inverse_length_jacobian[..bays]);
        for (out, from) in [
            (&mut self.linear_momentum, &body.linear_momentum),
            (&mut self.angular_momentum, &body.angular_momentum),
            (&mut self.reaction_angular, &body.reaction_angular),
            (&mut self.reaction_linear, &body.reaction_linear),
        ] {
            out.bays = bays;
            for (o, b) in out.blocks[..bays].iter_mut().zip(&from.blocks) {
                *o = rotation * b;
            }
        }
    }

    /// Everything but the mass properties, which are current.
    fn fill(&mut self, chain: &ChainPose) -> Result<(), ModelError> {
        let bays = self.bays;
        let nodes = chain.nodes();
        let mass = &self.mass;
        let c = mass.centre;
        for k in 1..=bays {
            self.relative_angular[k - 1] = chain.plane_rotation(k - 1) * chain.bay(k).angular_map;
            self.inverse_length_jacobian[k - 1] = chain
                .bay(k)
                .length_jacobian
                .try_inverse()
                .ok_or(ModelError::BaySingular { bay: k })?;
        }

        // Suffix sums over planes p' >= p of Σg, Σ[g]×[ρ]×, Σμ, Σμρ.
        let planes = 2 * bays + 1;
        let mut sum_g = [Vector3::zeros(); MAX_PLANES + 1];
        let mut sum_gr = [Matrix3::zeros(); MAX_PLANES + 1];
        let mut sum_m = [0.0; MAX_PLANES + 1];
        let mut sum_mr = [Vector3::zeros(); MAX_PLANES + 1];
        for p in (0..planes).rev() {
            let (mut g, mut gr, mut m, mut mr) =
                (sum_g[p + 1], sum_gr[p + 1], sum_m[p + 1], sum_mr[p + 1]);
            for j in 0..3 {
                let n = node_index(p, j);
                let rho = nodes[n] - c;
                g += mass.lever[n];
                // [g]×[ρ]× = ρ gᵀ − (g·ρ) I.
                gr += rho * mass.lever[n].transpose();
                gr -= Matrix3::from_diagonal_element(mass.lever[n].dot(&rho));
                m += mass.node_mass[n];
                mr += mass.node_mass[n] * rho;
            }
            (sum_g[p], sum_gr[p], sum_m[p], sum_mr[p]) = (g, gr, m, mr);
        }

        let inertia_inverse = mass
            .inertia
            .try_inverse()
            .ok_or(ModelError::NonFinite { what: "inertia" })?;
        let inverse_mass = -1.0 / mass.total_kg;
        for out in [
            &mut self.linear_momentum,
            &mut self.angular_momentum,
            &mut self.reaction_angular,
            &mut self.reaction_linear,
        ] {
            out.bays = bays;
        }
        for k in 1..=bays {
            let r = chain.plane_rotation(k - 1);
            let w = self.relative_angular[k - 1];
            // Pivot of the rigid motion above bay k, relative to c.
            let pivot = (chain.plane_origin(k) - c).cross_matrix();
            let above = 2 * k;
            let (g, gr, m, mr) = (sum_g[above], sum_gr[above], sum_m[above], sum_mr[above]);
            let mut lin = m * r - (mr.cross_matrix() - m * pivot) * w;
            let mut ang = g.cross_matrix() * r - (gr - g.cross_matrix() * pivot) * w;
            for j in 0..3 {
                let n = node_index(2 * k - 1, j);
                let dm = r * chain.bay(k).active_node_jacobians[j];
                lin += mass.node_mass[n] * dm;
                ang += mass.lever[n].cross_matrix() * dm;
            }
            *self.linear_momentum.block_mut(k) = lin;
            *self.angular_momentum.block_mut(k) = ang;
            *self.reaction_angular.block_mut(k) = -(inertia_inverse * ang);
            *self.reaction_linear.block_mut(k) = inverse_mass * lin;
        }
        Ok(())
    }

    /// Number of bays.
    pub fn bays(&self) -> usize {
        self.bays
    }

    /// Fixed-base Jacobian of a point rigidly attached to passive plane i (Eq. 1's A_{i,k}
    /// with the free endplane held): ḋ_k for k ≤ i moves it as R_{k−1}ḋ_k + W_k ḋ_k × (x − r_k).
    pub fn point_fixed(&self, chain: &ChainPose, plane: usize, x: &Vector3<f64>) -> BlockRow {
        let mut row = BlockRow::zeros(self.bays);
        for k in 1..=plane.min(self.bays) {
            *row.block_mut(k) = chain.plane_rotation(k - 1)
                - (x - chain.plane_origin(k)).cross_matrix() * self.relative_angular[k - 1];
        }
        row
    }

    /// Generalized Jacobian of a point rigidly attached to passive plane i (Eqs. 5, 13):
    /// fixed-base part plus the reaction v + ω × (x − c).
    pub fn point(&self, chain: &ChainPose, plane: usize, x: &Vector3<f64>) -> BlockRow {
        let mut row = self.point_fixed(chain, plane, x);
        let lever = -(x - self.mass.centre).cross_matrix();
        for ((b, v), w) in row.blocks[..self.bays]
            .iter_mut()
            .zip(&self.reaction_linear.blocks)
            .zip(&self.reaction_angular.blocks)
        {
            *b += v + lever * w;
        }
        row
    }

    /// Fixed-base angular-velocity Jacobian of passive plane i: Σ_{k ≤ i} W_k.
    pub fn plane_angular_fixed(&self, plane: usize) -> BlockRow {
        let mut row = BlockRow::zeros(self.bays);
        for k in 1..=plane.min(self.bays) {
            *row.block_mut(k) = self.relative_angular[k - 1];
        }
        row
    }

    /// Generalized angular-velocity Jacobian of passive plane i (Eq. 6).
    pub fn plane_angular(&self, plane: usize) -> BlockRow {
        let mut row = self.plane_angular_fixed(plane);
        for (b, w) in row.blocks[..self.bays]
            .iter_mut()
            .zip(&self.reaction_angular.blocks)
        {
            *b += w;
        }
        row
    }

    /// Generalized Jacobian of node n (chain order), for every node including active ones.
    pub fn node(&self, chain: &ChainPose, n: usize) -> BlockRow {
        let (plane, j) = (n / 3, n % 3);
        let x = chain.nodes()[n];
        if plane % 2 == 0 {
            return self.point(chain, plane / 2, &x);
        }
        let k = plane.div_ceil(2);
        let mut row = self.point(chain, k - 1, &x);
        let own = chain.plane_rotation(k - 1) * chain.bay(k).active_node_jacobians[j];
        *row.block_mut(k) += own;
        row
    }

    /// The free endplane's twist Jacobian (Eq. 15): rows 0-2 its centroid's velocity,
    /// rows 3-5 its angular velocity.
    pub fn free_endplane(&self, chain: &ChainPose) -> BoundedMatrix<6, MAX_JOINTS> {
        let mut out = BoundedMatrix::zeros(6, 3 * self.bays);
        self.point(chain, 0, chain.plane_origin(0))
            .write_rows(&mut out, 0);
        self.reaction_angular.write_rows(&mut out, 3);
        out
    }

    /// Converts a Jacobian in ḋ to one in actuator rates l̇ (right-multiplies each bay's
    /// block by (∂l_k/∂d_k)⁻¹).
    pub fn to_actuator_rates(&self, row: &BlockRow) -> BlockRow {
        let mut out = *row;
        for k in 0..self.bays {
            out.blocks[k] = row.blocks[k] * self.inverse_length_jacobian[k];
        }
        out
    }

    /// Converts the columns of any Jacobian in ḋ (3N columns, bay-major) to actuator
    /// rates l̇, in place: each bay's three columns are right-multiplied by (∂l_k/∂d_k)⁻¹.
    pub fn columns_to_actuator_rates<const R: usize, const C: usize>(
        &self,
        m: &mut BoundedMatrix<R, C>,
    ) {
        for k in 0..self.bays {
            let g = &self.inverse_length_jacobian[k];
            for r in 0..m.rows() {
                let row =
                    nalgebra::RowVector3::new(m[(r, 3 * k)], m[(r, 3 * k + 1)], m[(r, 3 * k + 2)]);
                let conv = row * g;
                for j in 0..3 {
                    m[(r, 3 * k + j)] = conv[j];
                }
            }
        }
    }

    /// The free endplane's angular velocity ω_0 for actuator rates l̇ (3N, bay-major).
    pub fn endplane_angular_velocity(&self, actuator_rates: &[f64]) -> Vector3<f64> {
        let mut d_rates = [0.0; MAX_JOINTS];
        let d_rates = &mut d_rates[..actuator_rates.len()];
        self.governing_rates(actuator_rates, d_rates);
        self.reaction_angular.apply(d_rates)
    }

    /// ḋ from actuator rates l̇ (both 3N, bay-major).
    pub fn governing_rates(&self, actuator_rates: &[f64], out: &mut [f64]) {
        for k in 0..self.bays {
            let l = Vector3::from_column_slice(&actuator_rates[3 * k..3 * k + 3]);
            out[3 * k..3 * k + 3].copy_from_slice((self.inverse_length_jacobian[k] * l).as_slice());
        }
    }

    /// The momentum split of Eq. 21 (in 3-D): with the free endplane's twist Φ̇_0 =
    /// (ṙ_0, ω_0), `H_0 Φ̇_0 + H_d ḋ = (P, L_c)`. Returns (H_0, H_d), H_d in ḋ.
    pub fn momentum_split(
        &self,
        chain: &ChainPose,
    ) -> (nalgebra::Matrix6<f64>, BoundedMatrix<6, MAX_JOINTS>) {
        let mut h0 = nalgebra::Matrix6::zeros();
        let m = self.mass.total_kg;
        let lever = chain.plane_origin(0) - self.mass.centre;
        // P = M ṙ_0 + M ω_0 × (c − r_0) + ...;  L_c = I_c ω_0 + ...
        h0.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::from_diagonal_element(m));
        h0.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(m * lever.cross_matrix()));
        h0.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&self.mass.inertia);
        let mut hd = BoundedMatrix::zeros(6, 3 * self.bays);
        self.linear_momentum.write_rows(&mut hd, 0);
        self.angular_momentum.write_rows(&mut hd, 3);
        (h0, hd)
    }
}
