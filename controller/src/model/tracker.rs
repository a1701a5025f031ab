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

use super::jacobian::FreeFloating;
use super::state::FloatingState;
use super::{ModelError, VgtModel};
use crate::MAX_JOINTS;
use nalgebra::{UnitQuaternion, Vector3};

/// The structure as the controller believes it to be (its state's accessors through
/// `Deref`).
#[derive(Clone, Debug)]
pub struct Tracker {
    state: FloatingState,
    /// The body-frame reaction placed in the inertial frame.
    free: FreeFloating,
}

impl core::ops::Deref for Tracker {
    type Target = FloatingState;
    fn deref(&self) -> &FloatingState {
        &self.state
    }
}

impl Tracker {
    /// A structure at rest with the given lengths (bay-major), free endplane at the identity
    /// and centred at the origin, as [`super::plant::Plant::new`] starts the truth.
    pub fn new(model: &VgtModel, lengths: &[f64]) -> Result<Self, ModelError> {
        let state = FloatingState::at_rest(model, lengths)?;
        let free = state.body_free.clone();
        Ok(Self { state, free })
    }

    /// A structure at `lengths` (bay-major) turned to `attitude` (free endplane, inertial
    /// frame) with its centre of mass at `centre`: where a tracker that stood there was (a
    /// restarted simulator going on from its checkpoint).
    pub fn resume(
        model: &VgtModel,
        lengths: &[f64],
        attitude: UnitQuaternion<f64>,
        centre: nalgebra::Vector3<f64>,
    ) -> Result<Self, ModelError> {
        let mut state = FloatingState::at_rest(model, lengths)?;
        state.attitude = attitude;
        state.centre = centre;
        let free = state.body_free.clone();
        let mut t = Self { state, free };
        t.place();
        Ok(t)
    }

    /// Follows every length linearly to `new_lengths` over `dt_s` (constant actuator
    /// rates). On error nothing changes.
    pub fn advance_to(&mut self, dt_s: f64, new_lengths: &[f64]) -> Result<(), ModelError> {
        let rates = self.state.rates_to(dt_s, new_lengths)?;
        let s = &mut self.state;
        let n = new_lengths.len();
        let before = s.body_free.endplane_angular_velocity(&rates[..n]);
        s.body.update_lengths(&s.model.geometry, new_lengths)?;
        if let Err(e) = s.body_free.update(&s.model.mass, &s.body) {
            // Back to the shape that was valid a moment ago.
            let old = s.lengths;
            s.body.update_lengths(&s.model.geometry, &old[..n])?;
            s.body_free.update(&s.model.mass, &s.body)?;
            return Err(e);
        }
        let after = s.body_free.endplane_angular_velocity(&rates[..n]);
        let turn = UnitQuaternion::from_scaled_axis((before + after) * (dt_s / 2.0));
        s.attitude = UnitQuaternion::new_normalize(*(s.attitude * turn).quaternion());
        s.lengths[..n].copy_from_slice(new_lengths);
        self.place();
        Ok(())
    }

    /// Places the body-frame shape and reaction at the current attitude.
    fn place(&mut self) {
        let body_centre = self.state.body_free.mass.centre;
        let (rotation, origin) = self.state.place_chain(&body_centre);
        self.free
            .move_from(&self.state.body_free, &rotation, &origin);
    }

    /// Mass properties and the free-floating reaction of the current configuration.
    pub fn free_floating(&self) -> &FreeFloating {
        &self.free
    }

    /// Passive plane `plane`'s centroid and outward normal at `lengths`, close to the
    /// current ones, to first order in the difference (the generalized Jacobian: the
    /// structure's reaction included, Eqs. 5-6): what the model says of lengths it has not
    /// integrated to, such as the measured ones when it runs a step ahead of them. The
    /// error is of the order of the difference squared over the bays' size (a micrometre
    /// for a step's travel). Allocates nothing; `None` for a wrong number of lengths.
    pub fn plane_near(
        &self,
        plane: usize,
        lengths: &[f64],
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let own = self.state.lengths();
        if lengths.len() != own.len() || plane > self.state.model.bays() {
            return None;
        }
        let mut dl = [0.0; MAX_JOINTS];
        let mut dd = [0.0; MAX_JOINTS];
        let n = own.len();
        for (d, (a, b)) in dl.iter_mut().zip(lengths.iter().zip(own)) {
            *d = a - b;
        }
        self.free.governing_rates(&dl[..n], &mut dd[..n]);
        let chain = self.state.chain();
        let origin = chain.plane_origin(plane);
        let moved = self.free.point(chain, plane, origin).apply(&dd[..n]);
        let turned = self.free.plane_angular(plane).apply(&dd[..n]);
        let normal = chain.outward_normal(plane);
        Some((origin + moved, (normal + turned.cross(&normal)).normalize()))
    }
}
