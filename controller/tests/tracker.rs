//! The controller's tracker against the truth: the same length history fed step by step to
//! the tracker (trapezoidal rule on the reaction, body frame placed rigidly) and to the
//! plant (RK4) must give the same attitude and nodes; the reaction the tracker places in
//! the inertial frame must equal the one computed there from scratch; bad lengths must
//! leave it as it was.

use controller::model::jacobian::FreeFloating;
use controller::model::plant::Plant;
use controller::model::tracker::Tracker;
use controller::model::ModelError;
use controller::rig::Rig;

/// Lengths along a smooth path inside the stroke, every actuator near its rated speed.
fn lengths_at(t: f64, joints: usize) -> Vec<f64> {
    (0..joints)
        .map(|i| {
            let f = i as f64;
            0.51 + 0.05 * (1.6e-2 * t * (1.0 + 0.13 * f) + 0.9 * f).sin()
        })
        .collect()
}

/// Largest attitude and node differences over a run of `steps` steps of `dt` seconds.
fn run(bays: usize, dt: f64, steps: usize) -> (f64, f64, f64) {
    let mut rig = Rig::paper_default();
    rig.bays = bays;
    let model = rig.model();
    let joints = 3 * bays;
    let mut tracker = Tracker::new(&model, &lengths_at(0.0, joints)).unwrap();
    let mut plant = Plant::new(&model, &lengths_at(0.0, joints)).unwrap();
    let (mut angle, mut node) = (0.0f64, 0.0f64);
    for s in 1..=steps {
        let l = lengths_at(s as f64 * dt, joints);
        tracker.advance_to(dt, &l).unwrap();
        plant.advance_to(dt, &l).unwrap();
        angle = angle.max(tracker.attitude().angle_to(plant.attitude()));
        for (a, b) in tracker.chain().nodes().iter().zip(plant.nodes()) {
            node = node.max((a - b).norm());
        }
    }
    (angle, node, plant.attitude().angle())
}

#[test]
fn tracker_follows_the_truth() {
    // What the encoders resolve: the tracker's own error must stay far below it.
    let pulse = Rig::paper_default().metres_per_pulse();
    for bays in [1, 4, 8] {
        // The rig's step (0.25 s) for 200 s near rated speed: the structure turns ~0.15
        // rad, several times what a docking turns it.
        let (angle, node, turned) = run(bays, 0.25, 800);
        eprintln!("{bays} bays: turned {turned:.3e} rad, off by {angle:.3e} rad, {node:.3e} m");
        assert!(turned > 0.1, "{bays} bays turned only {turned} rad");
        assert!(
            angle < 1e-5 * turned,
            "{bays} bays: attitude off by {angle} rad"
        );
        assert!(node < pulse / 20.0, "{bays} bays: nodes off by {node} m");
    }
}

#[test]
fn trapezoidal_error_falls_with_the_step_squared() {
    // Long steps make the tracker's own error visible above RK4's.
    let coarse = run(4, 8.0, 25).0;
    let fine = run(4, 4.0, 50).0;
    assert!(
        coarse > 1e-12,
        "error {coarse} too small to measure an order"
    );
    let order = (coarse / fine).log2();
    eprintln!("coarse {coarse:.3e} fine {fine:.3e} order {order:.2}");
    assert!(
        (1.7..2.4).contains(&order),
        "order {order} ({coarse} vs {fine})"
    );
}

#[test]
fn placed_reaction_equals_the_inertial_one() {
    let rig = Rig::paper_default();
    let model = rig.model();
    let mut tracker = Tracker::new(&model, &lengths_at(0.0, 12)).unwrap();
    for s in 1..=400 {
        tracker
            .advance_to(0.25, &lengths_at(f64::from(s), 12))
            .unwrap();
    }
    assert!(tracker.attitude().angle() > 1e-3);
    let placed = tracker.free_floating();
    let fresh = FreeFloating::new(&model.mass, tracker.chain()).unwrap();
    let close = |a: &nalgebra::Matrix3<f64>, b: &nalgebra::Matrix3<f64>| {
        (a - b).amax() <= 1e-12 * b.amax().max(1.0)
    };
    assert!((placed.mass.centre - fresh.mass.centre).norm() < 1e-13);
    assert!(close(&placed.mass.inertia, &fresh.mass.inertia));
    for k in 1..=4 {
        for (a, b) in [
            (&placed.reaction_angular, &fresh.reaction_angular),
            (&placed.reaction_linear, &fresh.reaction_linear),
            (&placed.angular_momentum, &fresh.angular_momentum),
            (&placed.linear_momentum, &fresh.linear_momentum),
        ] {
            assert!(close(a.block(k), b.block(k)), "bay {k}");
        }
    }
}

#[test]
fn bad_lengths_leave_the_tracker_unchanged() {
    let rig = Rig::paper_default();
    let model = rig.model();
    let mut tracker = Tracker::new(&model, &lengths_at(0.0, 12)).unwrap();
    tracker.advance_to(0.25, &lengths_at(10.0, 12)).unwrap();
    let before = tracker.clone();
    let mut nan = lengths_at(20.0, 12);
    nan[7] = f64::NAN;
    let mut unreachable = lengths_at(20.0, 12);
    unreachable[9] = 5.0;
    for bad in [nan, unreachable, vec![0.5; 11]] {
        let e = tracker.advance_to(0.25, &bad).unwrap_err();
        assert!(
            matches!(
                e,
                ModelError::NonFinite { .. }
                    | ModelError::LengthsUnreachable { .. }
                    | ModelError::OutsideWorkspace { .. }
                    | ModelError::WrongLength { .. }
            ),
            "{e}"
        );
        assert_eq!(tracker.lengths(), before.lengths());
        assert_eq!(tracker.attitude(), before.attitude());
        for (a, b) in tracker.chain().nodes().iter().zip(before.chain().nodes()) {
            assert!((a - b).norm() < 1e-12);
        }
    }
    assert!(tracker.advance_to(0.0, &lengths_at(20.0, 12)).is_err());
    tracker.advance_to(0.25, &lengths_at(20.0, 12)).unwrap();
}
