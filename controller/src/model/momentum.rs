//! Mass properties and momentum of the whole structure from its nodes.
//!
//! Every member's linear and angular momentum is bilinear in its end nodes (`docs/model.md`'s rod
//! formula; a midpoint mass c = (a+b)/2 gives M c×ċ = M/4 (a+b)×(ȧ+ḃ)). So the structure has
//! a symmetric node weight matrix W with `P = Σ μ_n ẋ_n` (μ_n = Σ_n' W_nn') and
//! `L = Σ_nn' W_nn' x_n × ẋ_n'`. Writing the lever `g_n = Σ_n' W_nn' ρ_n'` (ρ = x − c) gives
//! `L_c = Σ_n g_n × ẋ_n` and the inertia `I_c = −Σ_n [g_n]× [ρ_n]×`, which the Jacobians use.
//!
//! [`member_momentum`] evaluates `docs/model.md`'s formulas member by member instead: it is the
//! independent audit of everything built on W.

use super::mass::MassModel;
use crate::MAX_NODES;
use nalgebra::{Matrix3, Vector3};

/// Total mass, centre of mass, inertia about it, and the per-node weights the Jacobians need.
#[derive(Clone, Debug, PartialEq)]
pub struct MassProperties {
    /// Total mass M, kg.
    pub total_kg: f64,
    /// Centre of mass c, m, same frame as the nodes.
    pub centre: Vector3<f64>,
    /// Inertia tensor I_c about c, kg·m², same frame as the nodes.
    pub inertia: Matrix3<f64>,
    /// μ_n per node (chain order), kg: the mass that moves with node n in P (module doc).
    pub node_mass: [f64; MAX_NODES],
    /// Lever g_n = Σ_n' W_nn' ρ_n' per node (chain order), kg·m: L_c = Σ g_n × ẋ_n (module
    /// doc).
    pub lever: [Vector3<f64>; MAX_NODES],
}

impl MassProperties {
    /// Mass properties of the structure whose nodes are `nodes` (chain order).
    pub fn new(model: &MassModel, nodes: &[Vector3<f64>]) -> Self {
        let mut props = Self {
            total_kg: model.total_kg(),
            centre: Vector3::zeros(),
            inertia: Matrix3::zeros(),
            node_mass: *model.node_masses(),
            lever: [Vector3::zeros(); MAX_NODES],
        };
        props.update(model, nodes);
        props
    }

    /// Recomputes these mass properties for new node positions of the same structure, in
    /// place (the control step keeps one and never copies it).
    pub fn update(&mut self, model: &MassModel, nodes: &[Vector3<f64>]) {
        let count = model.node_count();
        debug_assert_eq!(nodes.len(), count);
        self.total_kg = model.total_kg();
        self.node_mass = *model.node_masses();
        self.centre = nodes
            .iter()
            .zip(&self.node_mass)
            .fold(Vector3::zeros(), |acc, (x, m)| acc + *m * x)
            / self.total_kg;
        let mut rho = [Vector3::zeros(); MAX_NODES];
        for ((r, g), x) in rho.iter_mut().zip(&mut self.lever).zip(nodes) {
            *r = x - self.centre;
            *g = model.hinge_kg() * *r;
        }
        for m in model.members() {
            let (ra, rb) = (rho[m.a], rho[m.b]);
            self.lever[m.a] += m.own_weight_kg * ra + m.cross_weight_kg * rb;
            self.lever[m.b] += m.own_weight_kg * rb + m.cross_weight_kg * ra;
        }
        // −[g]×[ρ]× = (g·ρ) I − ρ gᵀ.
        let (mut trace, mut outer) = (0.0, Matrix3::zeros());
        for (g, r) in self.lever.iter().zip(&rho[..count]) {
            trace += g.dot(r);
            outer += r * g.transpose();
        }
        self.inertia = Matrix3::from_diagonal_element(trace) - outer;
    }

    /// `body`'s mass properties after the structure moves rigidly by x ↦ R x + t: the
    /// centre moves, the levers turn and the inertia becomes R I Rᵀ.
    pub fn move_from(&mut self, body: &Self, rotation: &Matrix3<f64>, translation: &Vector3<f64>) {
        self.total_kg = body.total_kg;
        self.centre = rotation * body.centre + translation;
        self.inertia = rotation * body.inertia * rotation.transpose();
        self.node_mass = body.node_mass;
        for (g, b) in self.lever.iter_mut().zip(&body.lever) {
            *g = rotation * b;
        }
    }
}

/// Linear momentum P and angular momentum L about the origin, member by member from
/// `docs/model.md`'s formulas (rods, midpoint masses, hinges).
pub fn member_momentum(
    model: &MassModel,
    nodes: &[Vector3<f64>],
    velocities: &[Vector3<f64>],
) -> (Vector3<f64>, Vector3<f64>) {
    let mut p = Vector3::zeros();
    let mut l = Vector3::zeros();
    for (x, v) in nodes.iter().zip(velocities).take(model.node_count()) {
        p += model.hinge_kg() * v;
        l += model.hinge_kg() * x.cross(v);
    }
    for m in model.members() {
        let (a, b, va, vb) = (nodes[m.a], nodes[m.b], velocities[m.a], velocities[m.b]);
        p += m.rod_kg * (va + vb) / 2.0;
        l += m.rod_kg * ((a.cross(&va) + b.cross(&vb)) / 3.0 + (a.cross(&vb) + b.cross(&va)) / 6.0);
        let (c, vc) = ((a + b) / 2.0, (va + vb) / 2.0);
        p += m.midpoint_kg * vc;
        l += m.midpoint_kg * c.cross(&vc);
    }
    (p, l)
}

/// The scale against which momentum residuals are judged: Σ m|v| and Σ m|ρ||v| over the
/// nodes (ρ from the centre of mass), i.e. the momentum the structure would have if every
/// node's motion added up instead of cancelling.
pub fn momentum_scale(
    props: &MassProperties,
    nodes: &[Vector3<f64>],
    velocities: &[Vector3<f64>],
) -> (f64, f64) {
    nodes
        .iter()
        .zip(velocities)
        .zip(&props.node_mass)
        .fold((0.0, 0.0), |(p, l), ((x, v), m)| {
            (
                p + m * v.norm(),
                l + m * (x - props.centre).norm() * v.norm(),
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::bay::BayGeometry;
    use crate::model::chain::ChainPose;
    use crate::model::mass::ComponentMasses;

    fn masses() -> ComponentMasses {
        ComponentMasses {
            batten_kg: 0.530,
            active_actuator_unit_kg: 0.200,
            passive_actuator_unit_kg: 0.210,
            diagonal_kg: 0.040,
            hinge_kg: 0.050,
        }
    }

    /// Rigid motion: the lever form must give exactly the member formulas, and I ω.
    #[test]
    fn lever_form_matches_member_formulas_for_rigid_motion() {
        let g = BayGeometry::new(0.4, 0.4).unwrap();
        let d = [
            Vector3::new(0.02, 0.01, 0.62),
            Vector3::new(-0.03, 0.02, 0.6),
            Vector3::new(0.0, -0.04, 0.63),
        ];
        let rot = nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 0.7).into_inner();
        let chain =
            ChainPose::from_governing_vectors(&g, &rot, &Vector3::new(0.1, 0.2, -0.3), &d).unwrap();
        let model = MassModel::new(3, &masses());
        let props = MassProperties::new(&model, chain.nodes());
        let (v, w) = (Vector3::new(0.3, -0.1, 0.2), Vector3::new(-0.4, 0.5, 0.25));
        let vel: Vec<_> = chain
            .nodes()
            .iter()
            .map(|x| v + w.cross(&(x - props.centre)))
            .collect();
        let (p, l) = member_momentum(&model, chain.nodes(), &vel);
        assert!((p - props.total_kg * v).norm() < 1e-12);
        let l_expect = props.inertia * w + props.centre.cross(&(props.total_kg * v));
        assert!((l - l_expect).norm() < 1e-12, "{l} vs {l_expect}");
        assert!((props.inertia - props.inertia.transpose()).amax() < 1e-14);
        assert!(props.inertia.symmetric_eigenvalues().min() > 0.0);
    }
}
