//! The controller's own model of the free-floating structure: it follows the actuator
//! lengths measured at each step's start and works out, from momentum conservation, where
//! that has turned and moved the whole structure.
//!
//! The truth ([`super::plant::Plant`]) integrates the free endplane's attitude by RK4, four
//! shape evaluations per sub-step. The controller needs the shape at the new lengths anyway
//! (the inverse kinematics linearises there), and the actuator rates are constant within a
//! step, so the trapezoidal rule on the body-frame angular velocity,
//!
//! ```text
//! θ = h/2 (ω_b(l_0) + ω_b(l_1)),   ω_b(l) = J_ω(l) (∂l/∂d)⁻¹ l̇,   q_1 = q_0 ⊗ exp(θ),
//! ```
//!
//! costs no evaluation beyond that one. Its error per step is h³/12 of ω_b's second
//! derivative: the reaction changes on the scale of centimetres while a step moves an
//! actuator a fraction of a millimetre, so it stays orders of magnitude below what RK4
//! against the truth is checked to (controller/tests/tracker.rs measures it).
//!
//! Everything is computed once, in the body frame (free endplane at the identity), and
//! placed in the inertial frame by the rigid motion that keeps the centre of mass fixed:
//! the chain and the reaction are equivariant, so nothing is solved twice. Updates are in
//! place; after construction nothing here allocates or copies a whole chain.

use super::chain::ChainPose;
use super::jacobian::FreeFloating;
use super::{check_lengths, ModelError, VgtModel};
use crate::MAX_JOINTS;
use nalgebra::{UnitQuaternion, Vector3};

/// The structure as the controller believes it to be.
#[derive(Clone, Debug)]
pub struct Tracker {
    model: VgtModel,
    lengths: [f64; MAX_JOINTS],
    attitude: UnitQuaternion<f64>,
    centre: Vector3<f64>,
    /// The shape with the free endplane at the identity, and its reaction.
    body: ChainPose,
    body_free: FreeFloating,
    /// The same, placed in the inertial frame.
    chain: ChainPose,
    free: FreeFloating,
}

impl Tracker {
    /// A structure at rest with the given lengths (bay-major), free endplane at the identity
    /// and centred at the origin, as [`super::plant::Plant::new`] starts the truth.
    pub fn new(model: &VgtModel, lengths: &[f64]) -> Result<Self, ModelError> {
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
            free: body_free.clone(),
            body,
            body_free,
        })
    }

    /// Follows every length linearly to `new_lengths` over `dt_s` (constant actuator
    /// rates). On error nothing changes.
    pub fn advance_to(&mut self, dt_s: f64, new_lengths: &[f64]) -> Result<(), ModelError> {
        let n = 3 * self.model.bays();
        check_lengths(n, new_lengths.len())?;
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ModelError::NonFinite { what: "time step" });
        }
        let mut rates = [0.0; MAX_JOINTS];
        for (r, (new, old)) in rates.iter_mut().zip(new_lengths.iter().zip(&self.lengths)) {
            *r = (new - old) / dt_s;
        }
        if !rates[..n].iter().all(|r| r.is_finite()) {
            return Err(ModelError::NonFinite {
                what: "actuator lengths",
            });
        }
        let before = body_angular_velocity(&self.body_free, &rates[..n]);
        self.body
            .update_lengths(&self.model.geometry, new_lengths)?;
        if let Err(e) = self.body_free.update(&self.model.mass, &self.body) {
            // Back to the shape that was valid a moment ago.
            let old = self.lengths;
            self.body.update_lengths(&self.model.geometry, &old[..n])?;
            self.body_free.update(&self.model.mass, &self.body)?;
            return Err(e);
        }
        let after = body_angular_velocity(&self.body_free, &rates[..n]);
        let turn = UnitQuaternion::from_scaled_axis((before + after) * (dt_s / 2.0));
        self.attitude = UnitQuaternion::new_normalize(*(self.attitude * turn).quaternion());
        self.lengths[..n].copy_from_slice(new_lengths);
        self.place();
        Ok(())
    }

    /// Places the body-frame shape and reaction at the current attitude, with the centre of
    /// mass where it has always been.
    fn place(&mut self) {
        let rotation = self.attitude.to_rotation_matrix().into_inner();
        let origin = self.centre - rotation * self.body_free.mass.centre;
        self.chain
            .place_shape(&self.model.geometry, &self.body, &rotation, &origin);
        self.free.move_from(&self.body_free, &rotation, &origin);
    }

    /// Actuator lengths, bay-major.
    pub fn lengths(&self) -> &[f64] {
        &self.lengths[..3 * self.model.bays()]
    }

    /// The current configuration (inertial).
    pub fn chain(&self) -> &ChainPose {
        &self.chain
    }

    /// Mass properties and the free-floating reaction of the current configuration.
    pub fn free_floating(&self) -> &FreeFloating {
        &self.free
    }

    /// The free endplane's attitude.
    pub fn attitude(&self) -> &UnitQuaternion<f64> {
        &self.attitude
    }

    /// The (fixed) centre of mass.
    pub fn centre_of_mass(&self) -> &Vector3<f64> {
        &self.centre
    }

    /// The model this tracker follows.
    pub fn model(&self) -> &VgtModel {
        &self.model
    }
}

/// ω of the free endplane in its own frame for actuator rates l̇ at `body`'s shape.
fn body_angular_velocity(body: &FreeFloating, rates: &[f64]) -> Vector3<f64> {
    let mut d_rates = [0.0; MAX_JOINTS];
    body.governing_rates(rates, &mut d_rates[..rates.len()]);
    body.reaction_angular.apply(&d_rates[..rates.len()])
}
