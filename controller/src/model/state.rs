//! What the truth ([`super::plant::Plant`]) and the controller's model
//! ([`super::tracker::Tracker`]) both hold of a free-floating structure: the lengths, the
//! free endplane's attitude, the centre of mass that never moves, and the shape in the
//! body frame (free endplane at the identity) placed in the inertial frame. They differ
//! only in how they integrate the attitude.

use super::chain::ChainPose;
use super::jacobian::FreeFloating;
use super::{check_lengths, ModelError, VgtModel};
use crate::MAX_JOINTS;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// A free-floating structure's state.
#[derive(Clone, Debug)]
pub struct FloatingState {
    pub(super) model: VgtModel,
    pub(super) lengths: [f64; MAX_JOINTS],
    pub(super) attitude: UnitQuaternion<f64>,
    pub(super) centre: Vector3<f64>,
    /// The shape with the free endplane at the identity (Newton's warm start), and its
    /// reaction.
    pub(super) body: ChainPose,
    pub(super) body_free: FreeFloating,
    /// The configuration at the current state (inertial).
    pub(super) chain: ChainPose,
}

impl FloatingState {
    /// A structure at rest with the given lengths (bay-major), free endplane at the identity
    /// and centred at the origin; the centre of mass stays where that puts it.
    pub fn at_rest(model: &VgtModel, lengths: &[f64]) -> Result<Self, ModelError> {
        let n = 3 * model.bays();
        let body = model.body_from_lengths(lengths)?;
        let body_free = FreeFloating::new(&model.mass, &body)?;
        let mut l = [0.0; MAX_JOINTS];
        l[..n].copy_from_slice(lengths);
        Ok(Self {
            model: model.clone(),
            lengths: l,
            attitude: UnitQuaternion::identity(),
            centre: body_free.mass.centre,
            chain: body.clone(),
            body,
            body_free,
        })
    }

    /// Places the body-frame shape at the current attitude, with the centre of mass (at
    /// `body_centre` in the body frame) where it has always been; returns that rigid
    /// motion x ↦ R x + t as (R, t). No bay is solved again.
    pub(super) fn place_chain(
        &mut self,
        body_centre: &Vector3<f64>,
    ) -> (Matrix3<f64>, Vector3<f64>) {
        let rotation = self.attitude.to_rotation_matrix().into_inner();
        let origin = self.centre - rotation * body_centre;
        self.chain
            .place_shape(&self.model.geometry, &self.body, &rotation, &origin);
        (rotation, origin)
    }

    /// The constant actuator rates that take the lengths to `new_lengths` in `dt_s`:
    /// errors for a wrong count, a non-positive or non-finite step, or non-finite lengths.
    pub(super) fn rates_to(
        &self,
        dt_s: f64,
        new_lengths: &[f64],
    ) -> Result<[f64; MAX_JOINTS], ModelError> {
        check_lengths(3 * self.model.bays(), new_lengths.len())?;
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ModelError::NonFinite { what: "time step" });
        }
        let mut rates = [0.0; MAX_JOINTS];
        for (r, (new, old)) in rates.iter_mut().zip(new_lengths.iter().zip(&self.lengths)) {
            *r = (new - old) / dt_s;
        }
        if !rates.iter().all(|r| r.is_finite()) {
            return Err(ModelError::NonFinite {
                what: "actuator lengths",
            });
        }
        Ok(rates)
    }

    /// Actuator lengths, bay-major.
    pub fn lengths(&self) -> &[f64] {
        &self.lengths[..3 * self.model.bays()]
    }

    /// Inertial node positions in chain order.
    pub fn nodes(&self) -> &[Vector3<f64>] {
        self.chain.nodes()
    }

    /// The current configuration (inertial).
    pub fn chain(&self) -> &ChainPose {
        &self.chain
    }

    /// The free endplane's attitude q_0 (inertial ← free endplane), the quaternion the plant
    /// integrates with q̇_0 = ½ q_0 ⊗ ω_b.
    pub fn attitude(&self) -> &UnitQuaternion<f64> {
        &self.attitude
    }

    /// The centre of mass c, inertial, m: fixed for the whole run (P = 0).
    pub fn centre_of_mass(&self) -> &Vector3<f64> {
        &self.centre
    }

    /// The model of the structure.
    pub fn model(&self) -> &VgtModel {
        &self.model
    }
}
