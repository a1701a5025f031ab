//! The true free-floating motion: advances the actuator lengths and the free endplane's
//! attitude under given actuator rates with P = 0 and L = 0.
//!
//! State: the lengths l and the free endplane's attitude q_0. The reaction depends on the
//! shape only, so the body-frame angular velocity is ω_b = J_ω(l) ḋ with J_ω computed with
//! the free endplane at the identity, and q̇_0 = ½ q_0 ⊗ ω_b. Classical RK4 on (l, q_0);
//! the free endplane's position then follows exactly from the fixed centre of mass, and
//! q_0 is renormalised after every step. This is the truth that the emulator and the
//! offline runs use.

use super::momentum::MassProperties;
use super::state::FloatingState;
use super::{ModelError, VgtModel};
use crate::MAX_JOINTS;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Largest length change of any actuator within one RK4 sub-step: the reaction varies with
/// the shape on the scale of centimetres, so millimetre sub-steps keep RK4 far below the
/// encoder's resolution.
const MAX_SUBSTEP_LENGTH_M: f64 = 2e-3;

/// The free-floating structure, moving (its state's accessors through `Deref`).
#[derive(Clone, Debug)]
pub struct Plant {
    state: FloatingState,
    time_s: f64,
    max_substep_m: f64,
}

impl core::ops::Deref for Plant {
    type Target = FloatingState;
    fn deref(&self) -> &FloatingState {
        &self.state
    }
}

impl Plant {
    /// A structure at rest with the given lengths (bay-major), free endplane at the identity
    /// and centred at the origin; the centre of mass stays where that puts it.
    pub fn new(model: &VgtModel, lengths: &[f64]) -> Result<Self, ModelError> {
        Ok(Self {
            state: FloatingState::at_rest(model, lengths)?,
            time_s: 0.0,
            max_substep_m: MAX_SUBSTEP_LENGTH_M,
        })
    }

    /// Moves every length linearly to `new_lengths` over `dt_s` (constant actuator rates).
    pub fn advance_to(&mut self, dt_s: f64, new_lengths: &[f64]) -> Result<(), ModelError> {
        let rates = self.state.rates_to(dt_s, new_lengths)?;
        let n = new_lengths.len();
        self.integrate(dt_s, &|_, out: &mut [f64]| out.copy_from_slice(&rates[..n]))?;
        // Constant rates integrate exactly; drop the round-off.
        self.state.lengths[..n].copy_from_slice(new_lengths);
        self.refresh()
    }

    /// Advances `dt_s` under actuator rates given as a function of time
    /// (`rates(t_s, out)`, out has 3N entries), by RK4 sub-steps.
    pub fn advance(
        &mut self,
        dt_s: f64,
        rates: impl Fn(f64, &mut [f64]),
    ) -> Result<(), ModelError> {
        self.integrate(dt_s, &rates)?;
        self.refresh()
    }

    fn integrate(&mut self, dt_s: f64, rates: &impl Fn(f64, &mut [f64])) -> Result<(), ModelError> {
        let n = 3 * self.state.model.bays();
        let mut probe = [0.0; MAX_JOINTS];
        rates(self.time_s, &mut probe[..n]);
        let fastest = probe[..n].iter().fold(0.0f64, |a, r| a.max(r.abs()));
        if !fastest.is_finite() {
            return Err(ModelError::NonFinite {
                what: "actuator rates",
            });
        }
        let substeps = ((fastest * dt_s / self.max_substep_m).ceil() as usize).max(1);
        let h = dt_s / substeps as f64;
        for _ in 0..substeps {
            self.rk4(h, rates)?;
        }
        Ok(())
    }

    fn rk4(&mut self, h: f64, rates: &impl Fn(f64, &mut [f64])) -> Result<(), ModelError> {
        let n = 3 * self.state.model.bays();
        let (t0, l0, q0) = (
            self.time_s,
            self.state.lengths,
            *self.state.attitude.quaternion(),
        );
        let mut ldot = [[0.0; MAX_JOINTS]; 4];
        let mut qdot = [Quaternion::identity(); 4];
        let mut l = l0;
        let mut q = q0;
        for stage in 0..4 {
            let dt = match stage {
                0 => 0.0,
                3 => h,
                _ => h / 2.0,
            };
            if stage > 0 {
                for i in 0..n {
                    l[i] = l0[i] + dt * ldot[stage - 1][i];
                }
                q = q0 + qdot[stage - 1] * dt;
            }
            rates(t0 + dt, &mut ldot[stage][..n]);
            let omega = self.body_angular_velocity(&l[..n], &ldot[stage][..n])?;
            qdot[stage] = q * Quaternion::from_imag(omega) * 0.5;
        }
        for i in 0..n {
            self.state.lengths[i] =
                l0[i] + h / 6.0 * (ldot[0][i] + 2.0 * ldot[1][i] + 2.0 * ldot[2][i] + ldot[3][i]);
        }
        let q = q0 + (qdot[0] + qdot[1] * 2.0 + qdot[2] * 2.0 + qdot[3]) * (h / 6.0);
        self.state.attitude = UnitQuaternion::from_quaternion(q);
        self.time_s = t0 + h;
        Ok(())
    }

    /// ω of the free endplane in its own frame for lengths l and rates l̇.
    fn body_angular_velocity(
        &mut self,
        lengths: &[f64],
        rates: &[f64],
    ) -> Result<Vector3<f64>, ModelError> {
        let state = &mut self.state;
        state.body.update_lengths(&state.model.geometry, lengths)?;
        state.body_free.update(&state.model.mass, &state.body)?;
        Ok(state.body_free.endplane_angular_velocity(rates))
    }

    /// Rebuilds the inertial chain: the attitude from q_0, the position from the fixed
    /// centre of mass.
    fn refresh(&mut self) -> Result<(), ModelError> {
        let state = &mut self.state;
        let n = 3 * state.model.bays();
        state
            .body
            .update_lengths(&state.model.geometry, &state.lengths[..n])?;
        let body_centre = MassProperties::new(&state.model.mass, state.body.nodes()).centre;
        state.place_chain(&body_centre);
        Ok(())
    }

    /// Coarser (or finer) RK4 sub-steps: the largest length change of any actuator within
    /// one sub-step. Planning uses coarse ones; the truth keeps the default.
    pub fn set_substep_length(&mut self, metres: f64) {
        self.max_substep_m = metres;
    }

    /// Simulated time since the start, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }
}
