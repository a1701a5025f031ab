//! The free-floating VGT structural model of `docs/model.md`.
//!
//! - [`bay`]: one double-octahedral bay in closed form from its governing vector d.
//! - [`chain`]: N bays stacked from the free endplane's pose: every node and plane pose.
//! - [`mass`]: the node-level mass model (rods, point masses, hinges).
//! - [`momentum`]: mass properties, linear and angular momentum, the free-floating reaction.
//! - [`jacobian`]: fixed-base and generalized Jacobians of planes, points and the docking task.
//! - [`port`]: a docking port, the five-DOF docking control vector (Eqs. 24-25).
//! - [`plant`]: the integrator that advances the true free-floating motion.
//! - [`tracker`]: the controller's own model, following the measured lengths step by step.
//! - [`state`]: what both hold: lengths, attitude, centre of mass, the shape placed.

pub mod bay;
pub mod chain;
pub mod error;
pub mod jacobian;
pub mod mass;
pub mod momentum;
pub mod plant;
pub mod port;
pub mod state;
pub mod tracker;

pub use error::ModelError;

use bay::BayGeometry;
use chain::ChainPose;
use mass::{ComponentMasses, MassModel};
use nalgebra::{Matrix3, Vector3};

/// The structure a rig describes: bay shape and mass model for N bays.
#[derive(Clone, Debug, PartialEq)]
pub struct VgtModel {
    /// The shape every bay shares: passive batten s_p and diagonal L_d.
    pub geometry: BayGeometry,
    /// The node-level mass model of the N bays (members and hinges, Table 2).
    pub mass: MassModel,
}

impl VgtModel {
    /// The model of N bays with the given shape and masses.
    pub fn new(
        bays: usize,
        geometry: BayGeometry,
        masses: &ComponentMasses,
    ) -> Result<Self, ModelError> {
        if !(1..=crate::MAX_BAYS).contains(&bays) {
            return Err(ModelError::BayCount(bays));
        }
        Ok(Self {
            geometry,
            mass: MassModel::new(bays, masses),
        })
    }

    /// Number of bays N.
    pub fn bays(&self) -> usize {
        self.mass.bays()
    }

    /// The straight chain with every actuator at `length`, free endplane at the identity.
    pub fn straight(&self, length: f64) -> Result<ChainPose, ModelError> {
        let d = self.geometry.straight(length, 1)?.d;
        let ds = [d; crate::MAX_BAYS];
        ChainPose::from_governing_vectors(
            &self.geometry,
            &Matrix3::identity(),
            &Vector3::zeros(),
            &ds[..self.bays()],
        )
    }

    /// The shape for actuator lengths (bay-major) with the free endplane at the identity,
    /// by Newton from the straight chain at their mean: where a plant or tracker starts.
    pub fn body_from_lengths(&self, lengths: &[f64]) -> Result<ChainPose, ModelError> {
        let n = 3 * self.bays();
        check_lengths(n, lengths.len())?;
        let start = self.straight(lengths.iter().sum::<f64>() / n as f64)?;
        self.chain_from_lengths(&Matrix3::identity(), &Vector3::zeros(), lengths, &start)
    }

    /// The chain for actuator lengths (bay-major) from a free endplane pose, by Newton from
    /// `warm`.
    pub fn chain_from_lengths(
        &self,
        base_rotation: &Matrix3<f64>,
        base_origin: &Vector3<f64>,
        lengths: &[f64],
        warm: &ChainPose,
    ) -> Result<ChainPose, ModelError> {
        ChainPose::from_lengths(&self.geometry, base_rotation, base_origin, lengths, warm)
    }
}

/// An error unless `got` actuator lengths are the `expected` 3N.
pub(crate) fn check_lengths(expected: usize, got: usize) -> Result<(), ModelError> {
    if expected == got {
        Ok(())
    } else {
        Err(ModelError::WrongLength {
            what: "actuator lengths",
            expected,
            got,
        })
    }
}
