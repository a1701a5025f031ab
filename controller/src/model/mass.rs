//! The node-level mass model (`docs/model.md`, "Mass model"; the paper's Table 2).
//!
//! Every batten is a uniform rod between its nodes with an actuator unit as a point mass at
//! its midpoint; every diagonal a uniform rod; every hinge a point mass at its node. Each
//! member's kinetic quantities are bilinear in its two end nodes, which is what lets the
//! momentum be written with one symmetric node weight matrix W (see `momentum`).

use super::chain::node_index;
use crate::{MAX_BAYS, MAX_NODES};

pub use crate::capacity::MAX_MEMBERS;

/// Component masses, kg.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ComponentMasses {
    /// Every batten, passive or active, as a uniform rod between its two nodes, kg.
    pub batten_kg: f64,
    /// Motor unit (with encoder, driven) of an active-plane batten, a point mass at the
    /// batten's midpoint, kg.
    pub active_actuator_unit_kg: f64,
    /// Motor unit (without encoder, never driven) of a passive-plane batten, a point mass
    /// at the batten's midpoint, kg.
    pub passive_actuator_unit_kg: f64,
    /// Every diagonal, as a uniform rod, kg.
    pub diagonal_kg: f64,
    /// Every hinge, a point mass at its node, kg.
    pub hinge_kg: f64,
}

/// One member between nodes a and b.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Member {
    /// First end node (chain-order index, `node_index`).
    pub a: usize,
    /// Second end node (chain-order index).
    pub b: usize,
    /// Uniform rod mass between a and b, kg.
    pub rod_kg: f64,
    /// Point mass at the midpoint (the actuator unit; zero for diagonals), kg.
    pub midpoint_kg: f64,
    /// This member's diagonal entries of the node weight matrix W (see
    /// [`momentum`](super::momentum)): W_aa = W_bb = rod/3 + midpoint/4, kg.
    pub own_weight_kg: f64,
    /// This member's off-diagonal entry of W: W_ab = W_ba = rod/6 + midpoint/4, kg.
    pub cross_weight_kg: f64,
}

/// All members and hinge masses of an N-bay chain.
#[derive(Clone, Debug, PartialEq)]
pub struct MassModel {
    bays: usize,
    members: [Member; MAX_MEMBERS],
    member_count: usize,
    hinge_kg: f64,
    /// μ_n and the total, fixed by the members: computed once, read every control step.
    node_mass: [f64; MAX_NODES],
    total_kg: f64,
}

impl MassModel {
    /// The members of an N-bay chain with the given component masses.
    pub fn new(bays: usize, masses: &ComponentMasses) -> Self {
        assert!(
            (1..=MAX_BAYS).contains(&bays),
            "bay count validated by the rig"
        );
        let empty = Member {
            a: 0,
            b: 0,
            rod_kg: 0.0,
            midpoint_kg: 0.0,
            own_weight_kg: 0.0,
            cross_weight_kg: 0.0,
        };
        let mut members = [empty; MAX_MEMBERS];
        let mut count = 0;
        let mut push = |a, b, rod_kg, midpoint_kg| {
            members[count] = Member {
                a,
                b,
                rod_kg,
                midpoint_kg,
                own_weight_kg: rod_kg / 3.0 + midpoint_kg / 4.0,
                cross_weight_kg: rod_kg / 6.0 + midpoint_kg / 4.0,
            };
            count += 1;
        };
        for p in 0..=2 * bays {
            let unit = if p % 2 == 0 {
                masses.passive_actuator_unit_kg
            } else {
                masses.active_actuator_unit_kg
            };
            for j in 0..3 {
                push(
                    node_index(p, j),
                    node_index(p, (j + 1) % 3),
                    masses.batten_kg,
                    unit,
                );
            }
        }
        for k in 1..=bays {
            for j in 0..3 {
                let active = node_index(2 * k - 1, j);
                for plane in [2 * k - 2, 2 * k] {
                    for corner in [j, (j + 1) % 3] {
                        push(active, node_index(plane, corner), masses.diagonal_kg, 0.0);
                    }
                }
            }
        }
        let mut model = Self {
            bays,
            members,
            member_count: count,
            hinge_kg: masses.hinge_kg,
            node_mass: [0.0; MAX_NODES],
            total_kg: 0.0,
        };
        let nodes = model.node_count();
        for n in model.node_mass.iter_mut().take(nodes) {
            *n = model.hinge_kg;
        }
        for m in &model.members[..count] {
            let half = (m.rod_kg + m.midpoint_kg) / 2.0;
            model.node_mass[m.a] += half;
            model.node_mass[m.b] += half;
        }
        let members: f64 = model
            .members()
            .iter()
            .map(|m| m.rod_kg + m.midpoint_kg)
            .sum();
        model.total_kg = members + model.hinge_kg * model.node_count() as f64;
        model
    }

    /// Number of bays.
    pub fn bays(&self) -> usize {
        self.bays
    }

    /// Number of nodes, 3(2N+1).
    pub fn node_count(&self) -> usize {
        3 * (2 * self.bays + 1)
    }

    /// All members.
    pub fn members(&self) -> &[Member] {
        &self.members[..self.member_count]
    }

    /// Point mass of every hinge, kg.
    pub fn hinge_kg(&self) -> f64 {
        self.hinge_kg
    }

    /// Total mass M of the structure, kg.
    pub fn total_kg(&self) -> f64 {
        self.total_kg
    }

    /// μ_n: the mass that moves with node n in the linear momentum (half of every member
    /// touching it, plus its hinge).
    pub fn node_masses(&self) -> &[f64; MAX_NODES] {
        &self.node_mass
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn paper_masses() -> ComponentMasses {
        ComponentMasses {
            batten_kg: 0.530,
            active_actuator_unit_kg: 0.200,
            passive_actuator_unit_kg: 0.210,
            diagonal_kg: 0.040,
            hinge_kg: 0.050,
        }
    }

    #[test]
    fn four_bays_weigh_the_papers_total() {
        let m = MassModel::new(4, &paper_masses());
        assert_eq!(m.members().len(), 27 + 48);
        assert!((m.total_kg() - 23.13).abs() < 1e-12);
        let mu: f64 = m.node_masses().iter().sum();
        assert!((mu - 23.13).abs() < 1e-12);
    }

    #[test]
    fn every_node_has_its_members() {
        let m = MassModel::new(3, &paper_masses());
        let mut degree = [0; MAX_NODES];
        for member in m.members() {
            degree[member.a] += 1;
            degree[member.b] += 1;
        }
        // End-plane nodes: 2 battens + 2 diagonals; inner passive: 2 + 4; active: 2 + 4.
        for p in 0..=6 {
            let expect = if p == 0 || p == 6 { 4 } else { 6 };
            for j in 0..3 {
                assert_eq!(degree[node_index(p, j)], expect, "plane {p} node {j}");
            }
        }
    }
}
