//! The structural model checked against first principles: exact member lengths, every
//! analytic Jacobian against central finite differences, the reaction against the
//! independent member-by-member momentum formulas, and the l -> d -> l round trip.

use controller::model::chain::ChainPose;
use controller::model::jacobian::FreeFloating;
use controller::model::momentum::member_momentum;
use controller::model::plant::Plant;
use controller::model::port::{Port, Reference};
use controller::model::{ModelError, VgtModel};
use controller::rig::Rig;
use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn rig() -> Rig {
    Rig::paper_default()
}

fn model_with(bays: usize) -> VgtModel {
    let mut r = rig();
    r.bays = bays;
    r.model()
}

fn random_lengths(rng: &mut StdRng, rig: &Rig, bays: usize) -> Vec<f64> {
    let (lo, hi) = (
        rig.actuator.soft_min_length_m,
        rig.actuator.soft_max_length_m,
    );
    (0..3 * bays).map(|_| rng.random_range(lo..hi)).collect()
}

fn random_chain(rng: &mut StdRng, model: &VgtModel, lengths: &[f64]) -> ChainPose {
    let rot = Rotation3::from_euler_angles(
        rng.random_range(-3.0..3.0),
        rng.random_range(-1.5..1.5),
        rng.random_range(-3.0..3.0),
    )
    .into_inner();
    let origin = Vector3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    let warm = model_with(lengths.len() / 3).straight(0.51).unwrap();
    model
        .chain_from_lengths(&rot, &origin, lengths, &warm)
        .unwrap()
}

fn assert_close(what: &str, analytic: f64, numeric: f64, scale: f64) {
    let err = (analytic - numeric).abs() / scale;
    assert!(
        err < 1e-6,
        "{what}: analytic {analytic} vs numeric {numeric} (rel {err:.2e})"
    );
}

#[test]
fn member_lengths_are_exact_after_any_forward_computation() {
    let rig = rig();
    let model = rig.model();
    let mut rng = StdRng::seed_from_u64(1);
    for _ in 0..50 {
        let lengths = random_lengths(&mut rng, &rig, 4);
        let chain = random_chain(&mut rng, &model, &lengths);
        for m in model.mass.members() {
            let len = (chain.nodes()[m.a] - chain.nodes()[m.b]).norm();
            let expect = match (m.a / 3 % 2, m.b / 3 % 2, m.a / 3 == m.b / 3) {
                (0, 0, true) => 0.4,                                  // passive batten
                (1, 1, true) => lengths[(m.a / 3) / 2 * 3 + m.a % 3], // actuator j of bay k
                _ => 0.4,                                             // diagonal
            };
            assert!(
                (len - expect).abs() < 1e-12,
                "member {m:?}: {len} vs {expect}"
            );
        }
        for (a, b) in chain.lengths().zip(&lengths) {
            assert!((a - b).abs() < 1e-12);
        }
    }
}

#[test]
fn length_jacobian_matches_finite_differences() {
    let g = rig().model().geometry;
    let mut rng = StdRng::seed_from_u64(2);
    let warm = g.straight(0.51, 1).unwrap().d;
    for _ in 0..100 {
        let l = Vector3::from_fn(|_, _| rng.random_range(0.4..0.62));
        let pose = g.solve_lengths(&l, &warm, 1).unwrap();
        let h = 1e-6;
        for c in 0..3 {
            let mut e = Vector3::zeros();
            e[c] = h;
            let plus = g.pose(&(pose.d + e), 1).unwrap();
            let minus = g.pose(&(pose.d - e), 1).unwrap();
            let scale = pose.length_jacobian.amax();
            for r in 0..3 {
                let fd = (plus.lengths[r] - minus.lengths[r]) / (2.0 * h);
                assert_close("dl/dd", pose.length_jacobian[(r, c)], fd, scale);
                for j in 0..3 {
                    let fd = (plus.active_nodes[j][r] - minus.active_nodes[j][r]) / (2.0 * h);
                    let scale = pose.active_node_jacobians[j].amax();
                    assert_close("dm/dd", pose.active_node_jacobians[j][(r, c)], fd, scale);
                }
            }
            // Ω: (R(d+h) − R(d−h))/2h · Rᵀ = [Ω e_c]×.
            let rdot = (plus.top_rotation - minus.top_rotation) / (2.0 * h);
            let w = rdot * pose.top_rotation.transpose();
            let omega = pose.angular_map.column(c);
            let scale = pose.angular_map.amax();
            assert_close("Ω x", omega[0], w[(2, 1)], scale);
            assert_close("Ω y", omega[1], w[(0, 2)], scale);
            assert_close("Ω z", omega[2], w[(1, 0)], scale);
        }
    }
}

/// Fixed-base node Jacobians: move d with the free endplane held, difference the nodes.
#[test]
fn fixed_base_node_jacobians_match_finite_differences() {
    let rig = rig();
    let mut rng = StdRng::seed_from_u64(3);
    for bays in [1, 2, 4, 7] {
        let model = model_with(bays);
        let lengths = random_lengths(&mut rng, &rig, bays);
        let chain = random_chain(&mut rng, &model, &lengths);
        let free = FreeFloating::new(&model.mass, &chain).unwrap();
        let d: Vec<Vector3<f64>> = chain.governing_vectors().collect();
        let h = 1e-6;
        for col in 0..3 * bays {
            let shifted = |sign: f64| {
                let mut dd = d.clone();
                dd[col / 3][col % 3] += sign * h;
                ChainPose::from_governing_vectors(
                    &model.geometry,
                    chain.plane_rotation(0),
                    chain.plane_origin(0),
                    &dd,
                )
                .unwrap()
            };
            let (plus, minus) = (shifted(1.0), shifted(-1.0));
            for n in 0..chain.nodes().len() {
                let fd = (plus.nodes()[n] - minus.nodes()[n]) / (2.0 * h);
                // Fixed-base part = generalized minus the reaction's rigid motion.
                let row = free.node(&chain, n);
                let rigid = free.reaction_linear.plus(
                    &free
                        .reaction_angular
                        .premultiply(&(-(chain.nodes()[n] - free.mass.centre).cross_matrix())),
                );
                let k = col / 3 + 1;
                let analytic = (row.block(k) - rigid.block(k)).column(col % 3).into_owned();
                for r in 0..3 {
                    assert_close("node", analytic[r], fd[r], 1.0);
                }
            }
        }
    }
}

/// The reaction makes P = 0 and L = 0 by `docs/model.md`'s member formulas, for any joint rates.
#[test]
fn generalized_node_velocities_carry_no_momentum() {
    let rig = rig();
    let mut rng = StdRng::seed_from_u64(4);
    for bays in [1, 3, 4, 16] {
        let model = model_with(bays);
        let lengths = random_lengths(&mut rng, &rig, bays);
        let chain = random_chain(&mut rng, &model, &lengths);
        let free = FreeFloating::new(&model.mass, &chain).unwrap();
        let rates: Vec<f64> = (0..3 * bays)
            .map(|_| rng.random_range(-1e-3..1e-3))
            .collect();
        let vel: Vec<Vector3<f64>> = (0..chain.nodes().len())
            .map(|n| free.node(&chain, n).apply(&rates))
            .collect();
        let (p, l) = member_momentum(&model.mass, chain.nodes(), &vel);
        let (ps, ls) = controller::model::momentum::momentum_scale(&free.mass, chain.nodes(), &vel);
        assert!(p.norm() < 1e-12 * ps, "P {p} scale {ps}");
        // L about the origin: the structure sits up to 1 m away, so compare with scale + M|c||v|.
        assert!(
            l.norm() < 1e-12 * (ls + ps * free.mass.centre.norm()),
            "L {l}"
        );
    }
}

/// The generalized Jacobians against the plant: central differences of a tiny forward and
/// backward motion of the true free-floating structure.
#[test]
fn generalized_jacobians_match_the_plant() {
    let rig = rig();
    let model = rig.model();
    let mut rng = StdRng::seed_from_u64(5);
    for _ in 0..8 {
        let bays = 4;
        let lengths = random_lengths(&mut rng, &rig, bays);
        let plant = Plant::new(&model, &lengths).unwrap();
        let chain = plant.chain().clone();
        let free = FreeFloating::new(&model.mass, &chain).unwrap();
        let port = Port::new(Vector3::new(0.3, 0.1, 2.5), &Vector3::new(0.2, 0.1, 1.0));
        let mut task = controller::linalg::BoundedMatrix::<5, 48>::zeros(5, 3 * bays);
        let state = port.task_jacobian(&chain, &free, bays, Reference::FreeFloating, &mut task, 0);
        let mut task_l = task;
        free.columns_to_actuator_rates(&mut task_l);
        let free_end = free.free_endplane(&chain);
        let h = 2e-5;
        for col in 0..3 * bays {
            let moved = |sign: f64| {
                let mut p = plant.clone();
                let mut l = lengths.clone();
                l[col] += sign * h;
                p.advance_to(1.0, &l).unwrap();
                p
            };
            let (plus, minus) = (moved(1.0), moved(-1.0));
            // Every node, generalized, in actuator rates.
            let mut unit = vec![0.0; 3 * bays];
            unit[col] = 1.0;
            let mut d_rates = vec![0.0; 3 * bays];
            free.governing_rates(&unit, &mut d_rates);
            for n in 0..chain.nodes().len() {
                let fd = (plus.nodes()[n] - minus.nodes()[n]) / (2.0 * h);
                let analytic = free.node(&chain, n).apply(&d_rates);
                for r in 0..3 {
                    assert_close("generalized node", analytic[r], fd[r], 1.0);
                }
            }
            // The docking task (Eqs. 8-8c) in actuator rates.
            let sp = port.state(
                plus.chain().plane_origin(bays),
                &plus.chain().outward_normal(bays),
            );
            let sm = port.state(
                minus.chain().plane_origin(bays),
                &minus.chain().outward_normal(bays),
            );
            for r in 0..5 {
                let fd = (sp.control[r] - sm.control[r]) / (2.0 * h);
                assert_close("docking task", task_l[(r, col)], fd, 1.0);
            }
            // The free endplane (Eq. 15): centroid velocity and angular velocity.
            let fd_v = (plus.chain().plane_origin(0) - minus.chain().plane_origin(0)) / (2.0 * h);
            let rot_rate =
                (plus.chain().plane_rotation(0) - minus.chain().plane_rotation(0)) / (2.0 * h);
            let w = rot_rate * chain.plane_rotation(0).transpose();
            let fd_w = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
            for r in 0..3 {
                let a_v: f64 = (0..3 * bays).map(|c| free_end[(r, c)] * d_rates[c]).sum();
                let a_w: f64 = (0..3 * bays)
                    .map(|c| free_end[(3 + r, c)] * d_rates[c])
                    .sum();
                assert_close("free endplane v", a_v, fd_v[r], 1.0);
                assert_close("free endplane ω", a_w, fd_w[r], 1.0);
            }
        }
        assert!(state.position_error_m > 0.0);
    }
}

#[test]
fn lengths_round_trip_over_the_stroke_range() {
    let g = rig().model().geometry;
    let warm = g.straight(0.51, 1).unwrap().d;
    let steps = 12;
    let at = |i: usize| 0.4 + 0.22 * i as f64 / steps as f64;
    for i in 0..=steps {
        for j in 0..=steps {
            for k in 0..=steps {
                let l = Vector3::new(at(i), at(j), at(k));
                let pose = g.solve_lengths(&l, &warm, 1).unwrap();
                assert!((pose.lengths - l).amax() < 1e-12);
                let again = g.pose(&pose.d, 1).unwrap();
                assert!((again.lengths - l).amax() < 1e-12);
            }
        }
    }
}

#[test]
fn lengths_outside_the_workspace_are_a_clear_error() {
    let g = rig().model().geometry;
    let warm = g.straight(0.51, 1).unwrap().d;
    // Longer than the diagonals can ever span, and one that breaks the triangle inequality.
    for l in [Vector3::new(0.9, 0.9, 0.9), Vector3::new(0.1, 0.1, 0.6)] {
        let err = g.solve_lengths(&l, &warm, 2).unwrap_err();
        assert!(
            matches!(
                err,
                ModelError::LengthsUnreachable { bay: 2, .. }
                    | ModelError::OutsideWorkspace { bay: 2, .. }
            ),
            "{err:?}"
        );
        assert!(err.to_string().contains("bay 2"));
    }
    let nan = g.solve_lengths(&Vector3::new(f64::NAN, 0.5, 0.5), &warm, 1);
    assert!(matches!(nan, Err(ModelError::NonFinite { .. })));
}

#[test]
fn chain_frames_are_orthonormal() {
    let rig = rig();
    let mut rng = StdRng::seed_from_u64(6);
    let lengths = random_lengths(&mut rng, &rig, 16);
    let model = model_with(16);
    let chain = random_chain(&mut rng, &model, &lengths);
    for i in 0..=16 {
        let r = chain.plane_rotation(i);
        assert!((r.transpose() * r - Matrix3::identity()).amax() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
    }
}
