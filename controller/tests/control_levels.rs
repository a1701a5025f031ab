//! The lower priority levels do what the paper says they do, step by step: holding the
//! free endplane (second order, Eq. 18) never makes it move faster than it would without
//! the hold, and it never changes the docking plane's motion (the higher level).

use controller::control::Controller;
use controller::linalg::TaskMatrix;
use controller::model::jacobian::FreeFloating;
use controller::model::port::Reference;
use controller::rig::Rig;
use controller::scenario::Scenario;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn one_step(scenario: &Scenario, rig: &Rig, lengths: &[f64]) -> Vec<f64> {
    let mut c = Controller::new(rig, scenario, lengths).unwrap();
    let cmd = c.step(lengths).unwrap();
    cmd.rates[..cmd.joints].to_vec()
}

#[test]
fn holding_the_free_endplane_slows_it_and_leaves_the_docking_alone() {
    let rig = Rig::paper_default();
    let mut held = Scenario::load("docking-obstacle", &rig).unwrap();
    held.approach = None; // straight to stage 2
    held.obstacles[0].centre_m = [5.0, 5.0, 5.0]; // out of the way: levels = docking, hold
    let mut free_run = held.clone();
    free_run.hold_free_endplane = false;
    let model = rig.model();
    let mut rng = StdRng::seed_from_u64(7);
    let mut slower = 0;
    for _ in 0..20 {
        let lengths: Vec<f64> = (0..12).map(|_| rng.random_range(0.45..0.57)).collect();
        let with = one_step(&held, &rig, &lengths);
        let without = one_step(&free_run, &rig, &lengths);
        let plant = controller::model::plant::Plant::new(&model, &lengths).unwrap();
        let chain = plant.chain();
        let free = FreeFloating::new(&model.mass, chain).unwrap();
        let twist = |rates: &[f64]| {
            let mut d = vec![0.0; 12];
            free.governing_rates(rates, &mut d);
            (
                free.point(chain, 0, chain.plane_origin(0)).apply(&d),
                free.reaction_angular.apply(&d),
            )
        };
        let (v_with, w_with) = twist(&with);
        let (v_without, w_without) = twist(&without);
        let hold_with = (v_with.norm_squared() + w_with.norm_squared()).sqrt();
        let hold_without = (v_without.norm_squared() + w_without.norm_squared()).sqrt();
        assert!(
            hold_with <= hold_without * (1.0 + 1e-9),
            "hold {hold_with} > {hold_without}"
        );
        if hold_with < 0.9 * hold_without {
            slower += 1;
        }
        // The docking plane's 5-DOF motion per unit of main-task speed is unchanged: the two
        // docking rates are parallel (the hold lives in the docking task's null space).
        let port = held.docking_port.unwrap().port();
        let mut j = TaskMatrix::zeros(5, 12);
        port.task_jacobian(chain, &free, 4, Reference::FreeFloating, &mut j, 0);
        free.columns_to_actuator_rates(&mut j);
        let x = |r: &[f64]| -> Vec<f64> {
            (0..5)
                .map(|i| (0..12).map(|c| j[(i, c)] * r[c]).sum())
                .collect()
        };
        let (a, b) = (x(&with), x(&without));
        let dot: f64 = a.iter().zip(&b).map(|(p, q)| p * q).sum();
        let na: f64 = a.iter().map(|p| p * p).sum::<f64>().sqrt();
        let nb: f64 = b.iter().map(|p| p * p).sum::<f64>().sqrt();
        assert!(
            dot / (na * nb) > 1.0 - 1e-9,
            "docking direction changed: cos {}",
            dot / (na * nb)
        );
    }
    assert!(
        slower >= 10,
        "the hold slowed the free endplane by 10% in only {slower} of 20 steps"
    );
}

/// The J_d monitor only reports: the control law gives the same rates without it, and the
/// monitored σ_min is that of the fixed-base docking Jacobian, computed here afresh.
#[test]
fn the_jd_monitor_changes_no_rate() {
    let rig = Rig::paper_default();
    let mut scenario = Scenario::load("docking", &rig).unwrap();
    scenario.approach = None;
    let model = rig.model();
    let start = vec![0.51; 12];
    let mut monitored = Controller::new(&rig, &scenario, &start).unwrap();
    let mut plain = monitored.clone();
    let mut plant = controller::model::plant::Plant::new(&model, &start).unwrap();
    let port = scenario.docking_port.unwrap().port();
    for _ in 0..200 {
        let l = plant.lengths().to_vec();
        let a = monitored.step(&l).unwrap();
        let b = plain.step_unmonitored(&l).unwrap();
        assert_eq!(a.rates, b.rates);
        assert!(b.sigma_min_fixed.is_infinite());
        let chain = monitored.model().chain();
        let free = FreeFloating::new(&model.mass, chain).unwrap();
        let mut j_d = TaskMatrix::zeros(5, 12);
        port.task_jacobian(chain, &free, 4, Reference::FixedBase, &mut j_d, 0);
        free.columns_to_actuator_rates(&mut j_d);
        let sigma = controller::linalg::Svd::new(&j_d).unwrap().sigma_min();
        assert!(
            (a.sigma_min_fixed - sigma).abs() < 1e-12,
            "{} vs {sigma}",
            a.sigma_min_fixed
        );
        let rates = a.rates;
        plant
            .advance(0.25, |_, out: &mut [f64]| out.copy_from_slice(&rates[..12]))
            .unwrap();
    }
}
