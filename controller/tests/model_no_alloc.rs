//! The model's control-step functions never touch the heap: a counting global allocator
//! (this test binary's own) sees no allocation while they run.

use controller::linalg::BoundedMatrix;
use controller::model::chain::ChainPose;
use controller::model::jacobian::FreeFloating;
use controller::model::port::{Port, Reference};
use controller::model::tracker::Tracker;
use controller::rig::Rig;
use controller::MAX_JOINTS;
use nalgebra::{Matrix3, Vector3};
#[global_allocator]
static ALLOCATOR: test_support::CountingAllocator = test_support::CountingAllocator;
use test_support::counting_allocator::allocations;

#[test]
fn forward_chain_generalized_jacobians_and_tracker_do_not_allocate() {
    for bays in [1, 4, 16] {
        let mut rig = Rig::paper_default();
        rig.bays = bays;
        let model = rig.model();
        let warm = model.straight(0.51).unwrap();
        let lengths: Vec<f64> = (0..3 * bays)
            .map(|i| 0.45 + 0.01 * (i % 7) as f64)
            .collect();
        let d: Vec<Vector3<f64>> = warm.governing_vectors().collect();
        let port = Port::new(Vector3::new(0.2, 0.1, 2.0), &Vector3::z());

        let before = allocations();
        let chain = model
            .chain_from_lengths(&Matrix3::identity(), &Vector3::zeros(), &lengths, &warm)
            .unwrap();
        let from_d = ChainPose::from_governing_vectors(
            &model.geometry,
            &Matrix3::identity(),
            &Vector3::zeros(),
            &d,
        )
        .unwrap();
        let free = FreeFloating::new(&model.mass, &chain).unwrap();
        let mut task = BoundedMatrix::<5, MAX_JOINTS>::zeros(5, 3 * bays);
        let state = port.task_jacobian(&chain, &free, bays, Reference::FreeFloating, &mut task, 0);
        let free_end = free.free_endplane(&chain);
        let mid = free.point(&chain, bays / 2, chain.plane_origin(bays / 2));
        let (h0, hd) = free.momentum_split(&chain);
        let after = allocations();
        let mut tracker = Tracker::new(&model, &lengths).unwrap();
        let moved: Vec<f64> = lengths.iter().map(|l| l + 2e-4).collect();
        let tracking = allocations();
        tracker.advance_to(0.25, &moved).unwrap();
        tracker.advance_to(0.25, &lengths).unwrap();
        assert_eq!(
            allocations(),
            tracking,
            "{bays} bays: the tracker allocates"
        );

        assert_eq!(
            after - before,
            0,
            "{bays} bays: {} allocations",
            after - before
        );
        // Keep the results alive and meaningful.
        assert!(state.position_error_m > 0.0 && free_end.rows() == 6 && hd.cols() == 3 * bays);
        assert!(
            mid.bays() == bays && h0[(0, 0)] > 0.0 && from_d.nodes().len() == 3 * (2 * bays + 1)
        );
    }
}
