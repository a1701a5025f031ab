//! Momentum conservation of the plant, checked independently: integrate smooth actuator-rate
//! histories, then rebuild P and L from the nodes' trajectories alone (fourth-order central
//! differences of positions, `docs/model.md`'s member formulas).

use controller::model::momentum::{member_momentum, momentum_scale, MassProperties};
use controller::model::plant::Plant;
use controller::rig::Rig;
use nalgebra::Vector3;

/// Smooth rates, ~10× the rated speed so the structure turns visibly within the test.
fn rates(t: f64, out: &mut [f64]) {
    for (i, r) in out.iter_mut().enumerate() {
        let f = i as f64;
        *r = 0.01 * (0.3 * t * (1.0 + 0.1 * f) + 0.7 * f).sin();
    }
}

struct Audit {
    /// Largest |P| / P-scale and |L| / L-scale over the run.
    p_residual: f64,
    l_residual: f64,
    /// Largest drift of the centre of mass, m.
    centre_drift_m: f64,
    /// How far the free endplane turned, rad.
    turned_rad: f64,
}

fn audit(bays: usize, h: f64, duration_s: f64) -> Audit {
    let mut rig = Rig::paper_default();
    rig.bays = bays;
    let model = rig.model();
    let mut plant = Plant::new(&model, &vec![0.51; 3 * bays]).unwrap();
    let steps = (duration_s / h).round() as usize;
    let mut trajectory: Vec<Vec<Vector3<f64>>> = vec![plant.nodes().to_vec()];
    for _ in 0..steps {
        plant.advance(h, rates).unwrap();
        trajectory.push(plant.nodes().to_vec());
    }
    let c0 = MassProperties::new(&model.mass, &trajectory[0]).centre;
    let mut out = Audit {
        p_residual: 0.0,
        l_residual: 0.0,
        centre_drift_m: 0.0,
        turned_rad: plant.attitude().angle(),
    };
    for s in 2..trajectory.len() - 2 {
        let x = &trajectory[s];
        let v: Vec<Vector3<f64>> = (0..x.len())
            .map(|n| {
                (trajectory[s - 2][n] - 8.0 * trajectory[s - 1][n] + 8.0 * trajectory[s + 1][n]
                    - trajectory[s + 2][n])
                    / (12.0 * h)
            })
            .collect();
        let props = MassProperties::new(&model.mass, x);
        let (p, l) = member_momentum(&model.mass, x, &v);
        let (ps, ls) = momentum_scale(&props, x, &v);
        // L about the origin = L about c + c × P; judge L about c.
        let lc = l - props.centre.cross(&p);
        out.p_residual = out.p_residual.max(p.norm() / ps);
        out.l_residual = out.l_residual.max(lc.norm() / ls);
        out.centre_drift_m = out.centre_drift_m.max((props.centre - c0).norm());
    }
    out
}

#[test]
fn momentum_rebuilt_from_node_trajectories_stays_zero() {
    for bays in [1, 4] {
        let a = audit(bays, 0.05, 20.0);
        eprintln!(
            "bays {bays}: P {:.2e}, L {:.2e}, centre drift {:.2e} m, turned {:.4} rad",
            a.p_residual, a.l_residual, a.centre_drift_m, a.turned_rad
        );
        assert!(
            a.turned_rad > 0.01,
            "the structure must really turn: {}",
            a.turned_rad
        );
        assert!(
            a.p_residual < 1e-6,
            "bays {bays}: P residual {:.3e}",
            a.p_residual
        );
        assert!(
            a.l_residual < 1e-6,
            "bays {bays}: L residual {:.3e}",
            a.l_residual
        );
        assert!(
            a.centre_drift_m < 1e-12,
            "centre moved {:.3e} m",
            a.centre_drift_m
        );
    }
}

#[test]
fn the_residual_shrinks_at_fourth_order() {
    let coarse = audit(4, 0.4, 20.0);
    let fine = audit(4, 0.2, 20.0);
    let order = (coarse.l_residual / fine.l_residual).log2();
    eprintln!(
        "L residual {:.3e} -> {:.3e}: order {order:.2}",
        coarse.l_residual, fine.l_residual
    );
    assert!(
        (3.3..5.0).contains(&order),
        "observed order {order:.2} (L residual {:.3e} -> {:.3e})",
        coarse.l_residual,
        fine.l_residual
    );
    assert!(
        fine.p_residual < 1e-9,
        "P is held exactly: {:.3e}",
        fine.p_residual
    );
}
