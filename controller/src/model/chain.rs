//! N bays stacked from the free endplane's pose (`docs/model.md`, "The chain"):
//! `R_k = R_{k-1} R(d_k)`, `r_k = r_{k-1} + R_{k-1} d_k`.
//!
//! Node indexing, used by every log and payload: plane p = 0..=2N in chain order (even p:
//! passive plane p/2; odd p = 2k−1: active plane of bay k), node j = 0..2, index 3p + j.

use super::bay::{BayGeometry, BayPose};
use super::{check_lengths, ModelError};
use crate::{MAX_BAYS, MAX_NODES};
use nalgebra::{Matrix3, Vector3};

/// Index of node j on plane p.
pub const fn node_index(plane: usize, node: usize) -> usize {
    3 * plane + node
}

/// The whole structure's configuration: every bay, passive-plane pose and node.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainPose {
    bays: usize,
    /// Bay k (1-based in the paper) at index k−1.
    bay: [BayPose; MAX_BAYS],
    /// Passive plane i's rotation R_i (inertial ← plane), i = 0..=N.
    plane_rotation: [Matrix3<f64>; MAX_BAYS + 1],
    /// Passive plane i's origin r_i (its centroid), inertial.
    plane_origin: [Vector3<f64>; MAX_BAYS + 1],
    nodes: [Vector3<f64>; MAX_NODES],
}

impl ChainPose {
    /// The chain for governing vectors `d` (one per bay) from the free endplane's pose.
    pub fn from_governing_vectors(
        geometry: &BayGeometry,
        base_rotation: &Matrix3<f64>,
        base_origin: &Vector3<f64>,
        d: &[Vector3<f64>],
    ) -> Result<Self, ModelError> {
        check_bays(d.len())?;
        let mut bay = [placeholder_bay(); MAX_BAYS];
        for (k, dk) in d.iter().enumerate() {
            bay[k] = geometry.pose(dk, k + 1)?;
        }
        Ok(Self::assemble(
            geometry,
            base_rotation,
            base_origin,
            d.len(),
            bay,
        ))
    }

    /// The chain for actuator lengths (3 per bay, bay-major), by Newton from `warm`'s
    /// governing vectors (the last known configuration).
    pub fn from_lengths(
        geometry: &BayGeometry,
        base_rotation: &Matrix3<f64>,
        base_origin: &Vector3<f64>,
        lengths: &[f64],
        warm: &ChainPose,
    ) -> Result<Self, ModelError> {
        let bays = warm.bays;
        check_lengths(3 * bays, lengths.len())?;
        let mut bay = [placeholder_bay(); MAX_BAYS];
        for k in 0..bays {
            let l = Vector3::new(lengths[3 * k], lengths[3 * k + 1], lengths[3 * k + 2]);
            bay[k] = geometry.solve_lengths(&l, &warm.bay[k].d, k + 1)?;
        }
        Ok(Self::assemble(
            geometry,
            base_rotation,
            base_origin,
            bays,
            bay,
        ))
    }

    /// Re-solves this chain in place for new actuator lengths (bay-major), by Newton from
    /// its own bays, keeping its base pose: the control step's path, which copies nothing.
    /// On error the chain is left as it was.
    pub fn update_lengths(
        &mut self,
        geometry: &BayGeometry,
        lengths: &[f64],
    ) -> Result<(), ModelError> {
        let bays = self.bays;
        check_lengths(3 * bays, lengths.len())?;
        let mut previous = [Vector3::zeros(); MAX_BAYS];
        for (p, b) in previous.iter_mut().zip(&self.bay[..bays]) {
            *p = b.d;
        }
        for k in 0..bays {
            let l = Vector3::new(lengths[3 * k], lengths[3 * k + 1], lengths[3 * k + 2]);
            match geometry.solve_lengths_from(&l, &self.bay[k], k + 1) {
                Ok(pose) => self.bay[k] = pose,
                Err(e) => {
                    // The bays before k were valid at their previous vectors a moment ago.
                    for (j, d) in previous[..k].iter().enumerate() {
                        if let Ok(pose) = geometry.pose(d, j + 1) {
                            self.bay[j] = pose;
                        }
                    }
                    return Err(e);
                }
            }
        }
        let (rotation, origin) = (self.plane_rotation[0], self.plane_origin[0]);
        self.place(geometry, &rotation, &origin);
        Ok(())
    }

    /// Makes this chain `shape`'s bays placed at another free-endplane pose, in place
    /// (rigid motion needs no bay solved again).
    pub fn place_shape(
        &mut self,
        geometry: &BayGeometry,
        shape: &ChainPose,
        base_rotation: &Matrix3<f64>,
        base_origin: &Vector3<f64>,
    ) {
        self.bays = shape.bays;
        self.bay[..shape.bays].copy_from_slice(&shape.bay[..shape.bays]);
        self.place(geometry, base_rotation, base_origin);
    }

    fn assemble(
        geometry: &BayGeometry,
        base_rotation: &Matrix3<f64>,
        base_origin: &Vector3<f64>,
        bays: usize,
        bay: [BayPose; MAX_BAYS],
    ) -> Self {
        let mut chain = Self {
            bays,
            bay,
            plane_rotation: [Matrix3::identity(); MAX_BAYS + 1],
            plane_origin: [Vector3::zeros(); MAX_BAYS + 1],
            nodes: [Vector3::zeros(); MAX_NODES],
        };
        chain.place(geometry, base_rotation, base_origin);
        chain
    }

    /// Plane poses and nodes from the bays and the free endplane's pose.
    fn place(
        &mut self,
        geometry: &BayGeometry,
        base_rotation: &Matrix3<f64>,
        base_origin: &Vector3<f64>,
    ) {
        self.plane_rotation[0] = *base_rotation;
        self.plane_origin[0] = *base_origin;
        for k in 1..=self.bays {
            let (r, o) = (self.plane_rotation[k - 1], self.plane_origin[k - 1]);
            let b = &self.bay[k - 1];
            for j in 0..3 {
                self.nodes[node_index(2 * k - 1, j)] = o + r * b.active_nodes[j];
            }
            self.plane_rotation[k] = r * b.top_rotation;
            self.plane_origin[k] = o + r * b.d;
        }
        for i in 0..=self.bays {
            for j in 0..3 {
                self.nodes[node_index(2 * i, j)] =
                    self.plane_origin[i] + self.plane_rotation[i] * geometry.passive_nodes[j];
            }
        }
    }

    /// Number of bays N.
    pub fn bays(&self) -> usize {
        self.bays
    }

    /// Bay k, k = 1..=N.
    pub fn bay(&self, k: usize) -> &BayPose {
        &self.bay[k - 1]
    }

    /// Passive plane i's rotation, i = 0..=N (0: free endplane, N: docking plane).
    pub fn plane_rotation(&self, i: usize) -> &Matrix3<f64> {
        &self.plane_rotation[i]
    }

    /// Passive plane i's centroid, inertial.
    pub fn plane_origin(&self, i: usize) -> &Vector3<f64> {
        &self.plane_origin[i]
    }

    /// Passive plane i's normal, pointing up the chain (its frame's z axis).
    pub fn plane_normal(&self, i: usize) -> Vector3<f64> {
        self.plane_rotation[i].column(2).into_owned()
    }

    /// Passive plane i's outward normal: −z for the free endplane (i = 0), +z for the others;
    /// for the docking plane (i = N) it points away from the structure, into the port.
    pub fn outward_normal(&self, i: usize) -> Vector3<f64> {
        if i == 0 {
            -self.plane_normal(0)
        } else {
            self.plane_normal(i)
        }
    }

    /// All 3(2N+1) nodes in chain order.
    pub fn nodes(&self) -> &[Vector3<f64>] {
        &self.nodes[..3 * (2 * self.bays + 1)]
    }

    /// All actuator lengths, bay-major (bay 1 actuators 0..2, bay 2, ...).
    pub fn lengths(&self) -> impl Iterator<Item = f64> + '_ {
        self.bay[..self.bays]
            .iter()
            .flat_map(|b| b.lengths.iter().copied())
    }

    /// The governing vectors d_1..d_N.
    pub fn governing_vectors(&self) -> impl Iterator<Item = Vector3<f64>> + '_ {
        self.bay[..self.bays].iter().map(|b| b.d)
    }
}

fn check_bays(bays: usize) -> Result<(), ModelError> {
    if (1..=MAX_BAYS).contains(&bays) {
        Ok(())
    } else {
        Err(ModelError::BayCount(bays))
    }
}

/// Filler for unused bay slots (never read: every accessor stops at `bays`).
fn placeholder_bay() -> BayPose {
    BayPose {
        d: Vector3::zeros(),
        active_nodes: [Vector3::zeros(); 3],
        lengths: Vector3::zeros(),
        top_rotation: Matrix3::identity(),
        active_node_jacobians: [Matrix3::zeros(); 3],
        length_jacobian: Matrix3::zeros(),
        angular_map: Matrix3::zeros(),
    }
}
