//! One double-octahedral bay in closed form from its governing vector d (`docs/model.md`, "One bay").
//!
//! All diagonals are equal, so the top triangle is the bottom one mirrored through the
//! active plane, which is the perpendicular bisector plane of d. Everything here is in the
//! bay's bottom passive-plane frame.

use super::ModelError;
use nalgebra::{Matrix3, Vector3};

/// Newton stops when every length residual is below this (1e-12 m: far below an encoder pulse, 12 µm).
pub const NEWTON_TOLERANCE_M: f64 = 1e-12;
const NEWTON_MAX_ITERATIONS: usize = 60;

/// The fixed shape of a bay: passive triangle and diagonals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BayGeometry {
    /// s_p.
    pub passive_batten_m: f64,
    /// L_d.
    pub diagonal_m: f64,
    /// ρ = sqrt(L_d² − s_p²/4): radius of the circle an active node moves on.
    pub rho: f64,
    /// Passive-plane node j in its plane's frame.
    pub passive_nodes: [Vector3<f64>; 3],
    /// e_j: midpoint of passive edge (j, j+1).
    edge_mid: [Vector3<f64>; 3],
    /// w_j = e_j / |e_j|.
    edge_dir: [Vector3<f64>; 3],
}

/// Everything one bay's shape gives for one governing vector d.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BayPose {
    /// The governing vector d (top-plane origin in the bottom frame).
    pub d: Vector3<f64>,
    /// Active node j (m_j), bottom frame.
    pub active_nodes: [Vector3<f64>; 3],
    /// Actuator lengths l_j = |m_j − m_{j+1}|.
    pub lengths: Vector3<f64>,
    /// Top frame's rotation R(d) = (I − 2 n nᵀ) · diag(1, 1, −1).
    pub top_rotation: Matrix3<f64>,
    /// ∂m_j/∂d.
    pub active_node_jacobians: [Matrix3<f64>; 3],
    /// ∂l/∂d (row j: actuator j).
    pub length_jacobian: Matrix3<f64>,
    /// Ω(d): the top frame's angular velocity relative to the bottom one is Ω ḋ, in
    /// bottom-frame coordinates (rad/s per m/s). From `Ṙ Rᵀ = 2(ṅ nᵀ − n ṅᵀ)` follows
    /// `ω = 2 n × ṅ = 2 n × ḋ / |d|`, so `Ω = 2 [n]× / |d|` (Eq. 2's ᴬP_k = R_{k−1} Ω_k).
    pub angular_map: Matrix3<f64>,
}

impl BayGeometry {
    /// The bay shape for passive batten s_p and diagonal L_d.
    pub fn new(passive_batten_m: f64, diagonal_m: f64) -> Result<Self, ModelError> {
        if !(passive_batten_m.is_finite() && diagonal_m.is_finite()) {
            return Err(ModelError::NonFinite {
                what: "bay geometry",
            });
        }
        if passive_batten_m <= 0.0 || diagonal_m <= passive_batten_m / 2.0 {
            return Err(ModelError::Geometry {
                diagonal_m,
                batten_m: passive_batten_m,
            });
        }
        let rc = passive_batten_m / 3f64.sqrt();
        let passive_nodes = core::array::from_fn(|j| {
            let a = core::f64::consts::TAU * j as f64 / 3.0;
            Vector3::new(rc * a.cos(), rc * a.sin(), 0.0)
        });
        let edge_mid: [Vector3<f64>; 3] =
            core::array::from_fn(|j| (passive_nodes[j] + passive_nodes[(j + 1) % 3]) / 2.0);
        let edge_dir = core::array::from_fn(|j| edge_mid[j].normalize());
        Ok(Self {
            passive_batten_m,
            diagonal_m,
            rho: (diagonal_m * diagonal_m - passive_batten_m * passive_batten_m / 4.0).sqrt(),
            passive_nodes,
            edge_mid,
            edge_dir,
        })
    }

    /// Closed-form bay pose for governing vector d. `bay` only labels errors.
    pub fn pose(&self, d: &Vector3<f64>, bay: usize) -> Result<BayPose, ModelError> {
        let norm_d = d.norm();
        if !norm_d.is_finite() {
            return Err(ModelError::NonFinite {
                what: "governing vector",
            });
        }
        if norm_d == 0.0 {
            return Err(ModelError::OutsideWorkspace { bay, node: 0 });
        }
        let z = Vector3::z();
        let mut active_nodes = [Vector3::zeros(); 3];
        let mut active_node_jacobians = [Matrix3::zeros(); 3];
        for j in 0..3 {
            let (e, w) = (self.edge_mid[j], self.edge_dir[j]);
            // (e + ρ(cosψ w + sinψ z))·d = |d|²/2  <=>  A cosψ + B sinψ = C.
            let a = self.rho * w.dot(d);
            let b = self.rho * d.z;
            let c = norm_d * norm_d / 2.0 - e.dot(d);
            // The two roots in closed form, (cos ψ, sin ψ) = (A C ± B q, B C ∓ A q) / R²
            // with q = sqrt(R² − C²): no trigonometry in the control step's hot path.
            let r2 = a * a + b * b;
            let disc = r2 - c * c;
            if r2 == 0.0 || disc < 0.0 {
                return Err(ModelError::OutsideWorkspace { bay, node: j });
            }
            let q = disc.sqrt();
            let roots = [
                ((a * c + b * q) / r2, (b * c - a * q) / r2),
                ((a * c - b * q) / r2, (b * c + a * q) / r2),
            ];
            let (co, s) = roots
                .into_iter()
                .filter(|&(_, s)| s > 0.0)
                .max_by(|p, q| p.0.total_cmp(&q.0))
                .ok_or(ModelError::OutsideWorkspace { bay, node: j })?;
            let m = e + self.rho * (co * w + s * z);
            // Implicit differentiation of m·d = |d|²/2 along the circle's tangent t.
            let t = self.rho * (-s * w + co * z);
            let td = t.dot(d);
            if td.abs() < 1e-12 * self.rho * norm_d {
                return Err(ModelError::BaySingular { bay });
            }
            active_nodes[j] = m;
            active_node_jacobians[j] = t * (d - m).transpose() / td;
        }
        let mut lengths = Vector3::zeros();
        let mut length_jacobian = Matrix3::zeros();
        for j in 0..3 {
            let k = (j + 1) % 3;
            let edge = active_nodes[j] - active_nodes[k];
            lengths[j] = edge.norm();
            let u = edge / lengths[j];
            let row = u.transpose() * (active_node_jacobians[j] - active_node_jacobians[k]);
            length_jacobian.set_row(j, &row);
        }
        let n = d / norm_d;
        let reflection = Matrix3::identity() - 2.0 * n * n.transpose();
        let top_rotation = reflection * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        Ok(BayPose {
            d: *d,
            active_nodes,
            lengths,
            top_rotation,
            active_node_jacobians,
            length_jacobian,
            angular_map: 2.0 * n.cross_matrix() / norm_d,
        })
    }

    /// Lengths -> d by Newton's method from `start`, to [`NEWTON_TOLERANCE_M`].
    ///
    /// Steps that leave the workspace are halved, so a start anywhere inside the workspace
    /// reaches any reachable lengths along a continuous path.
    pub fn solve_lengths(
        &self,
        lengths: &Vector3<f64>,
        start: &Vector3<f64>,
        bay: usize,
    ) -> Result<BayPose, ModelError> {
        if !lengths.iter().all(|l| l.is_finite()) {
            return Err(ModelError::NonFinite {
                what: "actuator lengths",
            });
        }
        self.newton(lengths, self.pose(start, bay)?, bay)
    }

    /// As [`BayGeometry::solve_lengths`], from a pose already known (the last step's): its
    /// lengths and ∂l/∂d give the first Newton step without evaluating the start again.
    pub fn solve_lengths_from(
        &self,
        lengths: &Vector3<f64>,
        start: &BayPose,
        bay: usize,
    ) -> Result<BayPose, ModelError> {
        if !lengths.iter().all(|l| l.is_finite()) {
            return Err(ModelError::NonFinite {
                what: "actuator lengths",
            });
        }
        self.newton(lengths, *start, bay)
    }

    fn newton(
        &self,
        lengths: &Vector3<f64>,
        start: BayPose,
        bay: usize,
    ) -> Result<BayPose, ModelError> {
        let mut pose = start;
        let mut residual = pose.lengths - lengths;
        for iteration in 0..NEWTON_MAX_ITERATIONS {
            let err = residual.amax();
            if err <= NEWTON_TOLERANCE_M {
                return Ok(pose);
            }
            // 3×3: the closed-form inverse is exact enough and far cheaper than an LU.
            let Some(inverse) = pose.length_jacobian.try_inverse() else {
                return Err(ModelError::BaySingular { bay });
            };
            let step = inverse * residual;
            let mut scale = 1.0;
            loop {
                let trial = pose.d - scale * step;
                match self.pose(&trial, bay) {
                    Ok(p) if (p.lengths - lengths).amax() < err || scale < 1e-3 => {
                        residual = p.lengths - lengths;
                        pose = p;
                        break;
                    }
                    _ if scale < 1e-3 => {
                        return Err(ModelError::LengthsUnreachable {
                            bay,
                            residual_m: err,
                            iterations: iteration,
                        })
                    }
                    _ => scale /= 2.0,
                }
            }
        }
        // Newton converges quadratically to a regular root; creeping up to one (a residual
        // this small after this many iterations) means the root is singular.
        let sv = pose.length_jacobian.singular_values();
        if residual.amax() < 1e-6 || sv.min() < 1e-3 * sv.max() {
            return Err(ModelError::BaySingular { bay });
        }
        Err(ModelError::LengthsUnreachable {
            bay,
            residual_m: residual.amax(),
            iterations: NEWTON_MAX_ITERATIONS,
        })
    }

    /// The straight configuration (d along z) with all three lengths equal to `length`.
    pub fn straight(&self, length: f64, bay: usize) -> Result<BayPose, ModelError> {
        // Active nodes at radius l/√3 on the edge-midpoint directions, at height |d|/2.
        let outward = length / 3f64.sqrt() - self.edge_mid[0].norm();
        let half_height_sq = self.rho * self.rho - outward * outward;
        if half_height_sq.is_nan() || half_height_sq <= 0.0 {
            return Err(ModelError::OutsideWorkspace { bay, node: 0 });
        }
        self.pose(&Vector3::new(0.0, 0.0, 2.0 * half_height_sq.sqrt()), bay)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> BayGeometry {
        BayGeometry::new(0.4, 0.4).unwrap()
    }

    #[test]
    fn model_md_check_values() {
        let g = paper();
        for (l, expect) in [(0.4, 0.653197), (0.51, 0.593184)] {
            let p = g.straight(l, 1).unwrap();
            assert!((p.d.norm() - expect).abs() < 5e-7, "{l}: {}", p.d.norm());
            assert!((p.lengths - Vector3::repeat(l)).amax() < 1e-12);
        }
    }

    #[test]
    fn top_rotation_is_proper_and_mirrors_the_bottom() {
        let g = paper();
        let p = g.pose(&Vector3::new(0.05, -0.03, 0.6), 1).unwrap();
        assert!((p.top_rotation.determinant() - 1.0).abs() < 1e-12);
        for j in 0..3 {
            let top = p.d + p.top_rotation * g.passive_nodes[j];
            for node in [p.active_nodes[j], p.active_nodes[(j + 2) % 3]] {
                assert!(((top - node).norm() - 0.4).abs() < 1e-12);
                assert!(((g.passive_nodes[j] - node).norm() - 0.4).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn zero_vector_is_outside() {
        assert!(matches!(
            paper().pose(&Vector3::zeros(), 3),
            Err(ModelError::OutsideWorkspace { bay: 3, .. })
        ));
    }
}
