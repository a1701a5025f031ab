use controller::rig::Rig;
use controller::singularity_search::*;

#[test]
#[ignore]
fn explore() {
    for bays in [2usize, 3, 4] {
        for task in [Task::Docking, Task::Centroid] {
            for target in [JacobianKind::Generalized, JacobianKind::FixedBase] {
                let mut rig = Rig::paper_default();
                rig.bays = bays;
                let model = rig.model();
                let mut cfg = SearchConfig::dynamic(&rig, task);
                cfg.target = target;
                let t = std::time::Instant::now();
                let out = search(&model, &cfg).unwrap();
                println!("bays {bays} {:?} {:?}: evaluated {} refined {} best sample {:?} found {} ({:.2}s)", task, target, out.samples_evaluated, out.starts_refined, out.best_sample.as_ref().map(|b| b.0), out.found.len(), t.elapsed().as_secs_f64());
                for f in out.found.iter().take(3) {
                    println!("   clearance {:.4} iters {} start {:.3e} conds {:?} class {:?} lengths {:?}", f.clearance_m, f.iterations, f.start_inverse_condition, f.analysis.inverse_conditions(), f.analysis.class(), f.analysis.lengths);
                }
            }
        }
    }
}
#[test]
#[ignore]
fn explore_attempts() {
    for bays in [2usize, 4] {
        for task in [Task::Docking, Task::Centroid] {
            for target in [JacobianKind::Generalized, JacobianKind::FixedBase] {
                let mut rig = Rig::paper_default();
                rig.bays = bays;
                let model = rig.model();
                let mut cfg = SearchConfig::dynamic(&rig, task);
                cfg.target = target;
                cfg.starts = 5;
                let out = search(&model, &cfg).unwrap();
                println!("bays {bays} {:?} {:?}", task, target);
                for a in &out.attempts {
                    println!("   {:.3e} {:?}", a.start_inverse_condition, a.result);
                }
            }
        }
    }
}
#[test]
#[ignore]
fn explore_masses() {
    let base = rig_masses(&Rig::paper_default());
    let variants: Vec<(&str, controller::model::mass::ComponentMasses)> = vec![
        ("paper", base),
        ("passive units 5kg", controller::model::mass::ComponentMasses { passive_actuator_unit_kg: 5.0, ..base }),
        ("active units 5kg", controller::model::mass::ComponentMasses { active_actuator_unit_kg: 5.0, ..base }),
        ("hinges 2kg", controller::model::mass::ComponentMasses { hinge_kg: 2.0, ..base }),
        ("diagonals 2kg", controller::model::mass::ComponentMasses { diagonal_kg: 2.0, ..base }),
        ("battens 0.01", controller::model::mass::ComponentMasses { batten_kg: 0.01, ..base }),
    ];
    for (name, masses) in &variants {
        for (bays, task) in [(1usize, Task::Centroid), (1, Task::Docking), (2, Task::Docking), (2, Task::Centroid), (3, Task::Docking), (4, Task::Docking)] {
            let mut rig = Rig::paper_default();
            rig.bays = bays;
            let model = with_masses(&rig.model(), masses).unwrap();
            let mut cfg = SearchConfig::dynamic(&rig, task);
            cfg.starts = 8;
            cfg.samples = 2000;
            let out = search(&model, &cfg).unwrap();
            let mut best_out = f64::NEG_INFINITY;
            let mut nd = 0;
            let mut nc = 0;
            for a in &out.attempts {
                match &a.result {
                    AttemptResult::OutsideStroke { clearance_m, .. } => best_out = best_out.max(*clearance_m),
                    AttemptResult::NotDynamic { .. } => nd += 1,
                    AttemptResult::NotConverged => nc += 1,
                    _ => {}
                }
            }
            println!("{name:20} N={bays} {:?}: best sample {:.3e} found {} best outside clearance {:.3} notdynamic {nd} notconv {nc}", task, out.best_sample.as_ref().unwrap().0, out.found.len(), best_out);
            if let Some(f) = out.found.first() {
                println!("      found clearance {:.4} conds {:?} lengths {:?}", f.clearance_m, f.analysis.inverse_conditions(), f.analysis.lengths);
            }
        }
    }
}
fn compass(model: &controller::model::VgtModel, task: Task, lo: f64, hi: f64, start: &[f64]) -> (f64, Vec<f64>) {
    let f = |l: &[f64]| -> f64 {
        match analyse_lengths(model, l, task, 1e-8) {
            Ok(a) => {
                let c = a.inverse_conditions();
                if c[1] < 1e-3 || c[2] < 1e-3 { 1.0 } else { c[0] }
            }
            Err(_) => 1.0,
        }
    };
    let mut x = start.to_vec();
    let mut fx = f(&x);
    let mut step = 0.04;
    while step > 1e-7 {
        let mut improved = false;
        for i in 0..x.len() {
            for s in [-1.0, 1.0] {
                let mut y = x.clone();
                y[i] = (y[i] + s * step).clamp(lo, hi);
                let fy = f(&y);
                if fy < fx { x = y; fx = fy; improved = true; }
            }
        }
        if !improved { step /= 2.0; }
    }
    (fx, x)
}

#[test]
#[ignore]
fn explore_box() {
    use controller::model::mass::ComponentMasses;
    let base = rig_masses(&Rig::paper_default());
    let variants: Vec<(&str, ComponentMasses)> = vec![
        ("paper", base),
        ("passive units 20kg", ComponentMasses { passive_actuator_unit_kg: 20.0, ..base }),
        ("active units 20kg", ComponentMasses { active_actuator_unit_kg: 20.0, ..base }),
        ("hinges 20kg", ComponentMasses { hinge_kg: 20.0, ..base }),
        ("diagonals 20kg", ComponentMasses { diagonal_kg: 20.0, ..base }),
        ("battens 0.001", ComponentMasses { batten_kg: 0.001, ..base }),
    ];
    for (name, masses) in &variants {
        for (bays, task) in [(2usize, Task::Docking), (3, Task::Docking), (2, Task::Centroid)] {
            let mut rig = Rig::paper_default();
            rig.bays = bays;
            let model = with_masses(&rig.model(), masses).unwrap();
            let mut cfg = SearchConfig::dynamic(&rig, task);
            cfg.starts = 6;
            cfg.samples = 2000;
            let out = search(&model, &cfg).unwrap();
            let mut best = (1.0, vec![]);
            // starts: re-sample the best ones via attempts' start index not available; use best_sample
            let (c0, l0) = out.best_sample.clone().unwrap();
            let r = compass(&model, task, 0.4, 0.62, &l0);
            if r.0 < best.0 { best = r; }
            let mid = vec![0.51; 3 * bays];
            let r = compass(&model, task, 0.4, 0.62, &mid);
            if r.0 < best.0 { best = r; }
            println!("{name:20} N={bays} {:?}: sample {c0:.3e} box-min {:.3e} at {:?}", task, best.0, best.1.iter().map(|x| (x*1e4).round()/1e4).collect::<Vec<_>>());
        }
    }
}
#[test]
#[ignore]
fn explore_extreme() {
    use controller::model::mass::ComponentMasses;
    let e = 1e-3;
    let variants: Vec<(&str, ComponentMasses)> = vec![
        ("battens", ComponentMasses { batten_kg: 1.0, active_actuator_unit_kg: e, passive_actuator_unit_kg: e, diagonal_kg: e, hinge_kg: e }),
        ("active", ComponentMasses { batten_kg: e, active_actuator_unit_kg: 1.0, passive_actuator_unit_kg: e, diagonal_kg: e, hinge_kg: e }),
        ("passive", ComponentMasses { batten_kg: e, active_actuator_unit_kg: e, passive_actuator_unit_kg: 1.0, diagonal_kg: e, hinge_kg: e }),
        ("diag", ComponentMasses { batten_kg: e, active_actuator_unit_kg: e, passive_actuator_unit_kg: e, diagonal_kg: 1.0, hinge_kg: e }),
        ("hinge", ComponentMasses { batten_kg: e, active_actuator_unit_kg: e, passive_actuator_unit_kg: e, diagonal_kg: e, hinge_kg: 1.0 }),
    ];
    for (name, masses) in &variants {
        for (bays, task) in [(1usize, Task::Centroid), (2usize, Task::Docking), (3, Task::Docking), (4, Task::Docking)] {
            let mut rig = Rig::paper_default();
            rig.bays = bays;
            let model = with_masses(&rig.model(), masses).unwrap();
            let mut cfg = SearchConfig::dynamic(&rig, task);
            cfg.starts = 8;
            cfg.samples = 3000;
            let out = search(&model, &cfg).unwrap();
            let (c0, l0) = out.best_sample.clone().unwrap();
            let r = compass(&model, task, 0.4, 0.62, &l0);
            let mut best_out = f64::NEG_INFINITY;
            for a in &out.attempts {
                if let AttemptResult::OutsideStroke { clearance_m, .. } = &a.result { best_out = best_out.max(*clearance_m) }
            }
            println!("{name:10} N={bays} {:?}: sample {c0:.3e} box-min {:.3e} found {} (best clr {:?}) outside best {best_out:.3} at {:?}", task, r.0, out.found.len(), out.found.first().map(|f| f.clearance_m), r.1.iter().map(|x| (x*1e4).round()/1e4).collect::<Vec<_>>());
        }
    }
}
#[test]
#[ignore]
fn explore_n1() {
    use controller::model::mass::ComponentMasses;
    let rig = { let mut r = Rig::paper_default(); r.bays = 1; r };
    let paper = rig.model();
    let cfg = SearchConfig { samples: 20000, starts: 200, ..SearchConfig::dynamic(&rig, Task::Centroid) };
    let out = search(&paper, &cfg).unwrap();
    println!("found {}", out.found.len());
    for f in out.found.iter().take(5) { println!("{:.4} {:?} {:?}", f.clearance_m, f.analysis.lengths, f.analysis.inverse_conditions()); }
    let l = out.found[0].analysis.lengths.clone();
    let base = rig_masses(&rig);
    for (name, m) in [("active 5", ComponentMasses { active_actuator_unit_kg: 5.0, ..base }), ("hinge-moved", batten_mass_to_hinges(&base, 1.0)), ("x10", scaled_masses(&base, 10.0)), ("passive 5", ComponentMasses { passive_actuator_unit_kg: 5.0, ..base })] {
        let model = with_masses(&paper, &m).unwrap();
        let a = analyse_lengths(&model, &l, Task::Centroid, 1e-8).unwrap();
        println!("{name}: {:?} {:?}", a.inverse_conditions(), a.class());
    }
}
#[test]
#[ignore]
fn explore_n1_structure() {
    use controller::model::jacobian::FreeFloating;
    use controller::linalg::Svd;
    let rig = { let mut r = Rig::paper_default(); r.bays = 1; r };
    let paper = rig.model();
    let l = [0.5935009513655387, 0.419560426954521, 0.42144893107883896];
    let chain = chain_from_lengths(&paper, &l).unwrap();
    let free = FreeFloating::new(&paper.mass, &chain).unwrap();
    let port = port_at_docking_plane(&chain);
    let j = task_jacobian_d(&chain, &free, &port, Task::Centroid, JacobianKind::Generalized);
    let svd = Svd::new(&j).unwrap();
    println!("sv {:?}", svd.singular_values());
    let v: Vec<f64> = (0..3).map(|r| svd.v()[(r, 2)]).collect();
    let d = chain.bay(1).d;
    let n = d.normalize();
    let e = free.mass.centre - d / 2.0;
    println!("d {d:?} |d| {} e {e:?} e.n {}", d.norm(), e.dot(&n));
    let vv = nalgebra::Vector3::from_column_slice(&v);
    println!("null ddot {vv:?} along n {}", vv.dot(&n));
    println!("reaction_angular*v {:?}", free.reaction_angular.apply(&v));
    println!("reaction_linear*v {:?}", free.reaction_linear.apply(&v));
    // inertia
    println!("inertia {}", free.mass.inertia);
    // straight config
    for len in [0.4, 0.45, 0.51, 0.6] {
        let ch = paper.straight(len).unwrap();
        let fr = FreeFloating::new(&paper.mass, &ch).unwrap();
        let p = port_at_docking_plane(&ch);
        let j = task_jacobian_d(&ch, &fr, &p, Task::Centroid, JacobianKind::Generalized);
        println!("straight {len}: sv {:?}", Svd::new(&j).unwrap().singular_values());
    }
}
#[test]
#[ignore]
fn explore_n1_straight_masses() {
    use controller::model::mass::ComponentMasses;
    let rig = { let mut r = Rig::paper_default(); r.bays = 1; r };
    let base = rig_masses(&rig);
    for (name, m) in [("paper", base), ("active 5", ComponentMasses { active_actuator_unit_kg: 5.0, ..base }), ("passive 5", ComponentMasses { passive_actuator_unit_kg: 5.0, ..base }), ("hinge-moved", batten_mass_to_hinges(&base, 1.0)), ("diag 5", ComponentMasses { diagonal_kg: 5.0, ..base })] {
        let model = with_masses(&rig.model(), &m).unwrap();
        for len in [0.4, 0.41, 0.45, 0.51, 0.6] {
            let a = analyse_chain(&model, &model.straight(len).unwrap(), Task::Centroid, 1e-8).unwrap();
            let ad = analyse_chain(&model, &model.straight(len).unwrap(), Task::Docking, 1e-8).unwrap();
            println!("{name} {len}: cent gen {:?} fix {:?} pk {:?} | dock gen {:?}", a.generalized_sv, a.fixed_base_sv, a.pseudokinematic_sv, ad.generalized_sv);
        }
    }
}
