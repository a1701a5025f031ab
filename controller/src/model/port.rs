//! A docking port and the five-DOF docking control vector (paper §III.A and §V.D.1).
//!
//! The control vector is the docking plane centroid's position (3) and the two angles
//! (φ, θ) of its outward normal expressed in the port's frame (Eq. 24):
//! `n = (sin θ, −sin φ cos θ, cos φ cos θ)`. Docked means centroid on the port's centre and
//! n = (0, 0, 1): the normal along the port's approach axis (the port frame's z axis).
//! Rotation about the normal is left free.

use super::chain::ChainPose;
use super::jacobian::FreeFloating;
use crate::linalg::BoundedMatrix;
use nalgebra::{Matrix2x3, Matrix3, Vector3, Vector5};

/// A docking port: where a plane's centroid must go and which way its outward normal must
/// point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Port {
    /// The port's centre, inertial.
    pub centre: Vector3<f64>,
    /// The port frame (inertial ← port); its z column is the approach axis.
    pub rotation: Matrix3<f64>,
}

/// The control vector's current value and its error against the port.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DockingState {
    /// (centroid x, y, z, φ, θ).
    pub control: Vector5<f64>,
    /// Distance from centroid to port centre, m.
    pub position_error_m: f64,
    /// Angle between the outward normal and the approach axis, rad.
    pub angle_error_rad: f64,
}

impl Port {
    /// A port at `centre` whose approach axis is `axis` (any length > 0).
    pub fn new(centre: Vector3<f64>, axis: &Vector3<f64>) -> Self {
        let z = axis.normalize();
        // Any frame with this z will do: the roll about the normal is not controlled.
        let helper = if z.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let y = z.cross(&helper).normalize();
        let x = y.cross(&z);
        Self {
            centre,
            rotation: Matrix3::from_columns(&[x, y, z]),
        }
    }

    /// The approach axis (port z), inertial.
    pub fn axis(&self) -> Vector3<f64> {
        self.rotation.column(2).into_owned()
    }

    /// (φ, θ) of an inertial unit normal, per Eq. 24 in this port's frame.
    pub fn normal_angles(&self, normal: &Vector3<f64>) -> (f64, f64) {
        let n = self.rotation.transpose() * normal;
        (f64::atan2(-n.y, n.z), n.x.clamp(-1.0, 1.0).asin())
    }

    /// The plane's control vector and errors.
    pub fn state(&self, centroid: &Vector3<f64>, normal: &Vector3<f64>) -> DockingState {
        let (phi, theta) = self.normal_angles(normal);
        DockingState {
            control: Vector5::new(centroid.x, centroid.y, centroid.z, phi, theta),
            position_error_m: (self.centre - centroid).norm(),
            // atan2 keeps its precision at small angles, where acos of a dot product has none.
            angle_error_rad: normal
                .cross(&self.axis())
                .norm()
                .atan2(normal.dot(&self.axis())),
        }
    }

    /// Writes the 5 × 3N docking-task Jacobian of passive plane `plane` (Eqs. 8-8c) into
    /// rows `row0..row0+5` of `out`, in governing-vector rates ḋ, and returns the current
    /// state. The plane's outward normal is used (for the free endplane, −z of its frame).
    /// `reference` picks the generalized (free-floating) Jacobian or the fixed-base one
    /// (free endplane held; not Eq. 21a's J_d, see [`Reference::FixedBase`]).
    pub fn task_jacobian<const R: usize, const C: usize>(
        &self,
        chain: &ChainPose,
        free: &FreeFloating,
        plane: usize,
        reference: Reference,
        out: &mut BoundedMatrix<R, C>,
        row0: usize,
    ) -> DockingState {
        let centroid = chain.plane_origin(plane);
        let normal = chain.outward_normal(plane);
        let state = self.state(centroid, &normal);
        let (point, angular) = match reference {
            Reference::FreeFloating => (
                free.point(chain, plane, centroid),
                free.plane_angular(plane),
            ),
            Reference::FixedBase => (
                free.point_fixed(chain, plane, centroid),
                free.plane_angular_fixed(plane),
            ),
        };
        point.write_rows(out, row0);
        angular.write_mapped_rows(&self.normal_rate_map(&state, &normal), out, row0 + 3);
        state
    }

    /// The 2×3 map from the plane's angular velocity to (φ̇, θ̇): `ṅ_e = ω × n_e = −[n_e]× ω`
    /// (Eqs. 7-7a), taken into the port frame, then Eq. 25's Φ̄.
    pub fn normal_rate_map(&self, state: &DockingState, normal: &Vector3<f64>) -> Matrix2x3<f64> {
        angle_rate_map(state.control[3], state.control[4])
            * self.rotation.transpose()
            * (-normal.cross_matrix())
    }
}

/// Which Jacobian of a plane: with the free endplane's reaction, or with it held.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reference {
    /// The generalized Jacobian (Eqs. 5-8c).
    FreeFloating,
    /// The free endplane held still (its twist zero): the kinematic Jacobian of a VGT on a
    /// fixed base, whose rank loss is a kinematic singularity. (Eq. 21a's J_d also carries
    /// the centre of mass's reaction; `control::solve` builds that one for Eq. 23.)
    FixedBase,
}

/// Eq. 25: (φ̇, θ̇) = Φ̄ ṅ for n of Eq. 24.
///
/// The printed first row is (0, −cos φ / cos θ, sin φ / cos θ); differentiating
/// φ = atan2(−n_y, n_z) gives φ̇ = −(cos φ ṅ_y + sin φ ṅ_z) / cos θ, so the last entry's
/// sign is a misprint. The second row is as printed.
pub fn angle_rate_map(phi: f64, theta: f64) -> Matrix2x3<f64> {
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    Matrix2x3::new(0.0, -cp / ct, -sp / ct, ct, sp * st, -cp * st)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_round_trip_eq_24() {
        let port = Port::new(Vector3::zeros(), &Vector3::new(0.2, -0.3, 1.0));
        for (phi, theta) in [(0.1, -0.2), (-0.7, 0.4), (0.0, 0.0)] {
            let local = Vector3::new(
                f64::sin(theta),
                -f64::sin(phi) * f64::cos(theta),
                f64::cos(phi) * f64::cos(theta),
            );
            let (p, t) = port.normal_angles(&(port.rotation * local));
            assert!((p - phi).abs() < 1e-14 && (t - theta).abs() < 1e-14);
        }
    }

    #[test]
    fn eq_25_matches_finite_differences() {
        let n_of = |phi: f64, theta: f64| {
            Vector3::new(
                theta.sin(),
                -phi.sin() * theta.cos(),
                phi.cos() * theta.cos(),
            )
        };
        let (phi, theta, dphi, dtheta) = (0.4, -0.3, 0.7, -0.2);
        let h = 1e-6;
        let ndot = (n_of(phi + h * dphi, theta + h * dtheta)
            - n_of(phi - h * dphi, theta - h * dtheta))
            / (2.0 * h);
        let rates = angle_rate_map(phi, theta) * ndot;
        assert!((rates[0] - dphi).abs() < 1e-8, "{rates}");
        assert!((rates[1] - dtheta).abs() < 1e-8, "{rates}");
    }
}
