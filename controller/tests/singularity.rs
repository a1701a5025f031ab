//! The singularities of §IV on the model: a dynamic singularity found by the search and
//! classified, a kinematic one, a regular configuration, and how the generalized, the
//! fixed-base and the pseudokinematic Jacobians depend on the masses (§IV.A point 1, §IV.B).
//!
//! Each property is checked next to a case where it does not hold (a regular configuration,
//! other masses, a generic configuration), so the assertions discriminate.

use controller::analysis::singularity::*;
use controller::ik::singularity::SingularityClass;
use controller::linalg::{Svd, TaskMatrix};
use controller::model::jacobian::FreeFloating;
use controller::model::mass::ComponentMasses;
use controller::model::plant::Plant;
use controller::model::VgtModel;
use controller::rig::Rig;
use nalgebra::{Rotation3, Vector3};
use std::sync::OnceLock;

const TOL: f64 = 1e-8;

fn rig(bays: usize) -> Rig {
    let mut r = Rig::paper_default();
    r.bays = bays;
    r
}

fn paper_masses() -> ComponentMasses {
    rig_masses(&Rig::paper_default())
}

/// Another `[mass]` section a rig file could carry: motors with encoders of 1 kg.
fn heavy_motors() -> ComponentMasses {
    ComponentMasses {
        active_actuator_unit_kg: 1.0,
        ..paper_masses()
    }
}

/// The dynamic-singularity search on 3 bays, full-pose task, paper masses (run once).
fn pose_search() -> &'static (VgtModel, SearchOutcome) {
    static OUT: OnceLock<(VgtModel, SearchOutcome)> = OnceLock::new();
    OUT.get_or_init(|| {
        let rig = rig(3);
        let model = rig.model();
        let out = search(&model, &SearchConfig::dynamic(&rig, Task::Pose)).unwrap();
        (model, out)
    })
}

fn max_rel_diff(a: &TaskMatrix, b: &TaskMatrix) -> f64 {
    assert_eq!((a.rows(), a.cols()), (b.rows(), b.cols()));
    let scale = a.max_abs().max(b.max_abs());
    let mut worst: f64 = 0.0;
    for r in 0..a.rows() {
        for c in 0..a.cols() {
            worst = worst.max((a[(r, c)] - b[(r, c)]).abs() / scale);
        }
    }
    worst
}

#[test]
fn search_finds_a_dynamic_singularity_inside_the_stroke_range() {
    let (model, out) = pose_search();
    let rig = rig(3);
    let f = out
        .found
        .first()
        .unwrap_or_else(|| panic!("no dynamic singularity found: {:?}", out.attempts));
    let a = &f.analysis;
    let [gen, fix, pk] = a.inverse_conditions();
    assert_eq!(
        a.report.class,
        SingularityClass::DynamicallySingular,
        "{a:?}"
    );
    assert_eq!(
        a.pseudokinematic_report.class,
        SingularityClass::DynamicallySingular
    );
    assert!(gen < 1e-12, "σ_min/σ_max of J_gen {gen:e}");
    assert!(fix > 1e-2 && pk > 1e-2, "J_fix {fix:e}, J_pk {pk:e}");
    // A simple rank loss: one singular value vanishes, the next one does not.
    let s = &a.generalized_sv;
    assert_eq!(s.len(), 6);
    assert!(
        s[4] > 1e-3 * s[0],
        "second smallest {:e} of {:e}",
        s[4],
        s[0]
    );
    assert_eq!(a.report.generalized.rank, 5);
    assert_eq!(a.report.pseudokinematic.rank, 6);
    for l in &a.lengths {
        assert!(
            (rig.actuator.soft_min_length_m + 0.005..=rig.actuator.soft_max_length_m - 0.005)
                .contains(l),
            "length {l} not 5 mm inside the soft range"
        );
    }
    assert!(f.clearance_m >= 0.005);
    // The printed lengths reproduce it (the `vgt singularity --lengths` path: Newton l -> d).
    let again = analyse_lengths(model, &a.lengths, Task::Pose, TOL).unwrap();
    assert_eq!(again.class(), SingularityClass::DynamicallySingular);
    assert!(again.inverse_conditions()[0] < 1e-10);
    // Away from it, the same task is regular: the start sample was not singular.
    let start = out
        .attempts
        .iter()
        .find(|t| t.start_sample == f.start_sample && t.kind == StartKind::Sample)
        .unwrap();
    assert!(start.start_inverse_condition > 1e-6, "{start:?}");
}

#[test]
fn the_singular_direction_leaves_the_docking_plane_still_on_the_plant() {
    let (model, out) = pose_search();
    let lengths = &out.found[0].analysis.lengths;
    let n = model.bays();
    let chain = chain_from_lengths(model, lengths).unwrap();
    let j = TaskJacobians::new(model, &chain, Task::Pose).unwrap();
    let svd = Svd::new(&j.generalized).unwrap();
    let column = |k: usize| -> Vec<f64> { (0..3 * n).map(|r| svd.v()[(r, k)]).collect() };
    // Docking-plane displacement and rotation per metre of actuator motion along `dir`.
    let eps = 1e-5;
    let moved = |dir: &[f64], free_floating: bool| -> f64 {
        let target: Vec<f64> = lengths.iter().zip(dir).map(|(l, v)| l + eps * v).collect();
        let (before, after) = if free_floating {
            let mut plant = Plant::new(model, lengths).unwrap();
            let before = plant.chain().clone();
            plant.advance_to(1.0, &target).unwrap();
            (before, plant.chain().clone())
        } else {
            (chain.clone(), chain_from_lengths(model, &target).unwrap())
        };
        let dr = after.plane_origin(n) - before.plane_origin(n);
        let rot = Rotation3::from_matrix(
            &(after.plane_rotation(n) * before.plane_rotation(n).transpose()),
        );
        (dr.norm_squared() + rot.scaled_axis().norm_squared()).sqrt() / eps
    };
    let null = column(5);
    let strong = column(0);
    let free_null = moved(&null, true);
    let free_strong = moved(&strong, true);
    let fixed_null = moved(&null, false);
    assert!(
        free_null < 1e-3,
        "free-floating, null direction: {free_null:e}"
    );
    assert!(
        (free_strong - svd.sigma_max()).abs() < 1e-3 * svd.sigma_max(),
        "free-floating, strongest direction: {free_strong} vs σ_max {}",
        svd.sigma_max()
    );
    // With the free endplane held, the same actuator motion does move the docking plane.
    assert!(
        fixed_null > 1e-2,
        "fixed base, null direction: {fixed_null:e}"
    );
}

#[test]
fn the_dynamic_singularity_moves_with_the_masses() {
    let (paper, out) = pose_search();
    let at = &out.found[0].analysis;
    let heavy = with_masses(paper, &heavy_motors()).unwrap();
    let there = analyse_chain(&heavy, &at.chain, Task::Pose, TOL).unwrap();
    // Same configuration, other masses: regular, and the fixed-base J_d is the very same.
    assert_eq!(there.class(), SingularityClass::Regular);
    assert!(
        there.inverse_conditions()[0] > 1e-4,
        "J_gen with heavy motors {:e}",
        there.inverse_conditions()[0]
    );
    assert_eq!(there.fixed_base_sv, at.fixed_base_sv);
    // The heavy-motor structure has its own dynamic singularities, where the paper's masses
    // are regular: the singular points move with the dynamic parameters (§IV.A point 1).
    let rig = rig(3);
    let own = search(&heavy, &SearchConfig::dynamic(&rig, Task::Pose)).unwrap();
    let g = own
        .found
        .first()
        .expect("heavy motors: no dynamic singularity found");
    assert_eq!(g.analysis.class(), SingularityClass::DynamicallySingular);
    let back = analyse_chain(paper, &g.analysis.chain, Task::Pose, TOL).unwrap();
    assert_eq!(back.class(), SingularityClass::Regular);
    assert!(back.inverse_conditions()[0] > 1e-4);
    assert_eq!(back.fixed_base_sv, g.analysis.fixed_base_sv);
}

#[test]
fn only_mass_ratios_matter() {
    let (paper, out) = pose_search();
    let at = &out.found[0].analysis;
    for factor in [0.01, 7.0] {
        let scaled = with_masses(paper, &scaled_masses(&paper_masses(), factor)).unwrap();
        let a = analyse_chain(&scaled, &at.chain, Task::Pose, TOL).unwrap();
        assert_eq!(
            a.class(),
            SingularityClass::DynamicallySingular,
            "×{factor}"
        );
        assert!(a.inverse_conditions()[0] < 1e-12);
    }
    // ... while changing one ratio does not keep it (see also the test above).
    let lighter_diagonals = ComponentMasses {
        diagonal_kg: 0.01,
        ..paper_masses()
    };
    let a = analyse_chain(
        &with_masses(paper, &lighter_diagonals).unwrap(),
        &at.chain,
        Task::Pose,
        TOL,
    )
    .unwrap();
    assert_eq!(a.class(), SingularityClass::Regular);
}

#[test]
fn fixed_base_jacobian_does_not_depend_on_any_mass() {
    let paper = rig(4).model();
    let others = [
        heavy_motors(),
        ComponentMasses {
            batten_kg: 2.0,
            active_actuator_unit_kg: 0.0,
            passive_actuator_unit_kg: 3.0,
            diagonal_kg: 0.5,
            hinge_kg: 0.0,
        },
        batten_mass_to_hinges(&paper_masses(), 1.0),
    ];
    let lengths: Vec<f64> = (0..12)
        .map(|i| 0.4 + 0.22 * ((i as f64 * 0.618_034).fract()))
        .collect();
    let chain = chain_from_lengths(&paper, &lengths).unwrap();
    for task in [Task::Docking, Task::Centroid, Task::Pose] {
        let base = TaskJacobians::new(&paper, &chain, task).unwrap();
        for m in &others {
            let j = TaskJacobians::new(&with_masses(&paper, m).unwrap(), &chain, task).unwrap();
            assert_eq!(j.fixed_base, base.fixed_base, "{task:?} fixed base");
            let d = max_rel_diff(&j.generalized, &base.generalized);
            assert!(
                d > 1e-4,
                "{task:?}: J_gen should change with the masses ({d:e})"
            );
        }
    }
}

#[test]
fn pseudokinematic_jacobian_ignores_rotational_inertia_but_not_mass_distribution() {
    let paper = rig(3).model();
    let (_, out) = pose_search();
    let singular = &out.found[0].analysis.chain;
    let bent =
        chain_from_lengths(&paper, &[0.41, 0.6, 0.5, 0.55, 0.45, 0.6, 0.6, 0.43, 0.47]).unwrap();
    let moved = with_masses(&paper, &batten_mass_to_hinges(&paper_masses(), 1.0)).unwrap();
    // Battens' rod mass moved into the hinges: every node mass μ_n is unchanged...
    let (mu_a, mu_b) = (paper.mass.node_masses(), moved.mass.node_masses());
    for (a, b) in mu_a.iter().zip(mu_b) {
        assert!((a - b).abs() < 1e-14, "μ_n {a} vs {b}");
    }
    for chain in [singular, &bent] {
        let fa = FreeFloating::new(&paper.mass, chain).unwrap();
        let fb = FreeFloating::new(&moved.mass, chain).unwrap();
        assert!((fa.mass.centre - fb.mass.centre).norm() < 1e-14);
        // ... but the rotational inertia is not.
        let di = (fa.mass.inertia - fb.mass.inertia).norm() / fa.mass.inertia.norm();
        assert!(di > 0.01, "inertia change {di:e}");
        for task in [Task::Docking, Task::Centroid, Task::Pose] {
            let ja = TaskJacobians::new(&paper, chain, task).unwrap();
            let jb = TaskJacobians::new(&moved, chain, task).unwrap();
            let pk = max_rel_diff(&ja.pseudokinematic, &jb.pseudokinematic);
            assert!(pk < 1e-13, "{task:?}: J_pk changed by {pk:e}");
            if task != Task::Centroid {
                // The generalized Jacobian's angular reaction sees the inertia. (The
                // centroid rows of a symmetric structure can be insensitive to it.)
                let gen = max_rel_diff(&ja.generalized, &jb.generalized);
                assert!(gen > 1e-5, "{task:?}: J_gen changed by only {gen:e}");
            }
        }
    }
    // So the dynamic singularity dissolves under an inertia-only change, while J_pk stays
    // exactly as regular as it was: pseudokinematic singularities do not see the inertia.
    let a = analyse_chain(&moved, singular, Task::Pose, TOL).unwrap();
    assert_eq!(a.class(), SingularityClass::Regular);
    assert!(
        a.inverse_conditions()[0] > 1e-5,
        "{:e}",
        a.inverse_conditions()[0]
    );
    let pk_paper = out.found[0].analysis.pseudokinematic_sv.clone();
    for (x, y) in a.pseudokinematic_sv.iter().zip(&pk_paper) {
        assert!((x - y).abs() < 1e-12 * pk_paper[0]);
    }
    // A change of the mass distribution itself (diagonals: the end planes carry fewer)
    // does change J_pk.
    let heavy_diagonals = ComponentMasses {
        diagonal_kg: 1.0,
        ..paper_masses()
    };
    let hd = with_masses(&paper, &heavy_diagonals).unwrap();
    let ja = TaskJacobians::new(&paper, &bent, Task::Docking).unwrap();
    let jb = TaskJacobians::new(&hd, &bent, Task::Docking).unwrap();
    let pk = max_rel_diff(&ja.pseudokinematic, &jb.pseudokinematic);
    assert!(
        pk > 1e-3,
        "J_pk should follow the mass distribution ({pk:e})"
    );
}

#[test]
fn straight_chain_is_kinematically_singular_for_the_full_pose() {
    // All bays' relative angular velocities lie in the plane normal to the chain's axis
    // (§IV: "three angular velocities ... in the same plane"): no twist, fixed or floating.
    for (bays, length) in [(3, 0.51), (4, 0.45), (4, 0.6)] {
        let model = rig(bays).model();
        let chain = model.straight(length).unwrap();
        let a = analyse_chain(&model, &chain, Task::Pose, TOL).unwrap();
        assert_eq!(
            a.class(),
            SingularityClass::KinematicallySingular,
            "{bays} bays"
        );
        let [gen, fix, pk] = a.inverse_conditions();
        assert!(
            fix < 1e-14 && pk < 1e-14 && gen < 1e-14,
            "{gen:e} {fix:e} {pk:e}"
        );
        assert_eq!(a.report.pseudokinematic.rank, 5);
        // The lost row is the twist about the axis (z): no column has a z angular rate.
        let j = TaskJacobians::new(&model, &chain, Task::Pose).unwrap();
        let twist: f64 = (0..3 * bays).map(|c| j.fixed_base[(5, c)].abs()).sum();
        assert!(twist < 1e-14, "twist row {twist:e}");
        // The docking task drops that row and is regular at the very same configuration.
        let d = analyse_chain(&model, &chain, Task::Docking, TOL).unwrap();
        assert_eq!(d.class(), SingularityClass::Regular);
        assert!(d.inverse_conditions().iter().all(|&c| c > 1e-2));
    }
}

/// Active plane k (the bisector plane of d_k, through the bay's three active nodes) as
/// (unit normal, a point on it), inertial.
fn active_plane(
    chain: &controller::model::chain::ChainPose,
    k: usize,
) -> (Vector3<f64>, Vector3<f64>) {
    let p = 2 * k - 1;
    let nodes = &chain.nodes()[3 * p..3 * p + 3];
    let centre = (nodes[0] + nodes[1] + nodes[2]) / 3.0;
    (
        (chain.plane_rotation(k - 1) * chain.bay(k).d).normalize(),
        centre,
    )
}

#[test]
fn two_bays_never_control_the_full_pose() {
    // About its midpoint, bay k can only translate along d_k and rotate about axes in its
    // active plane Π_k; every such twist is reciprocal to a force along any line in Π_k.
    // Two planes always share a line, so a force along Π_1 ∩ Π_2 is reciprocal to every
    // twist two bays can give the docking plane: the fixed-base 6-DOF Jacobian has rank 5
    // in every configuration, with that wrench as its left null vector.
    let model = rig(2).model();
    for (i, lengths) in [
        [0.45, 0.45, 0.6, 0.5, 0.5, 0.42],
        [0.41, 0.58, 0.5, 0.6, 0.47, 0.52],
        [0.62, 0.4, 0.55, 0.43, 0.61, 0.5],
    ]
    .iter()
    .enumerate()
    {
        let chain = chain_from_lengths(&model, lengths).unwrap();
        let a = analyse_chain(&model, &chain, Task::Pose, TOL).unwrap();
        assert_eq!(
            a.class(),
            SingularityClass::KinematicallySingular,
            "case {i}"
        );
        assert_eq!(a.report.pseudokinematic.rank, 5, "case {i}");
        let ((n1, p1), (n2, p2)) = (active_plane(&chain, 1), active_plane(&chain, 2));
        let dir = n1.cross(&n2).normalize();
        let m = nalgebra::Matrix3::from_rows(&[n1.transpose(), n2.transpose(), dir.transpose()]);
        let point = m
            .lu()
            .solve(&Vector3::new(n1.dot(&p1), n2.dot(&p2), 0.0))
            .unwrap();
        // Wrench (force dir along the line, its moment about the docking centroid).
        let moment = (point - chain.plane_origin(2)).cross(&dir);
        let u = [dir.x, dir.y, dir.z, moment.x, moment.y, moment.z];
        let j = TaskJacobians::new(&model, &chain, Task::Pose).unwrap();
        let scale = j.fixed_base.max_abs() * (1.0 + moment.norm());
        for c in 0..6 {
            let power: f64 = (0..6).map(|r| u[r] * j.fixed_base[(r, c)]).sum();
            assert!(
                power.abs() < 1e-12 * scale,
                "case {i} column {c}: {power:e}"
            );
        }
        // The free-floating structure is not bound by that wrench.
        let free_power: f64 = (0..6)
            .map(|c| {
                (0..6)
                    .map(|r| u[r] * j.generalized[(r, c)])
                    .sum::<f64>()
                    .abs()
            })
            .sum();
        assert!(
            free_power > 1e-6 * scale,
            "case {i}: J_gen also annihilated ({free_power:e})"
        );
    }
}

#[test]
fn mid_stroke_docking_is_regular() {
    let rig = Rig::paper_default();
    let model = rig.model();
    let chain = model.straight(rig.mid_stroke_m()).unwrap();
    let a = analyse_chain(&model, &chain, Task::Docking, TOL).unwrap();
    assert_eq!(a.class(), SingularityClass::Regular);
    assert_eq!(a.pseudokinematic_report.class, SingularityClass::Regular);
    for (what, c) in ["J_gen", "J_fix", "J_pk"]
        .iter()
        .zip(a.inverse_conditions())
    {
        assert!(c > 1e-2, "{what}: {c:e}");
    }
    assert_eq!(a.report.generalized.rank, 5);
    // A tolerance above σ_min/σ_max calls the same configuration singular: the class
    // follows the numbers.
    let loose = a.inverse_conditions()[0] * 1.01;
    let b = analyse_chain(&model, &chain, Task::Docking, loose).unwrap();
    assert_ne!(b.class(), SingularityClass::Regular);
}

#[test]
fn docking_task_meets_no_dynamic_singularity_inside_the_stroke_range() {
    // The paper's 5-DOF docking task on 2 bays: the singular set of J_gen exists, but the
    // nearest points the search reaches need lengths far outside the soft range, and
    // inside it σ_min/σ_max stays above 1 %.
    let rig = rig(2);
    let out = search(&rig.model(), &SearchConfig::dynamic(&rig, Task::Docking)).unwrap();
    assert!(out.found.is_empty(), "{:?}", out.found[0].analysis.lengths);
    let (min, at) = out.box_minimum.clone().unwrap();
    assert!(min > 1e-2, "box minimum {min:e} at {at:?}");
    let (_, clearance) = out.nearest_outside().expect("no singular point at all");
    assert!(clearance < -0.05, "nearest outside only {clearance} m out");
}

#[test]
fn one_bay_centroid_singularity_is_pinned_by_the_bay_symmetry() {
    // One bay, 3-DOF centroid task: J_fix = (∂l/∂d)⁻¹ is regular everywhere, J_gen loses
    // rank on a surface. Straight at l = s_p = 0.4 m the loss is double and there for any
    // masses: in a straight bay the reaction splits the bending rotation half and half by
    // mirror symmetry, and at l = s_p the active nodes move sideways on average exactly
    // with the bay's midpoint, so the centre-of-mass reaction cancels the top's motion
    // whatever the masses. Away from l = s_p the lateral σ depends on the masses.
    let rig = rig(1);
    let paper = rig.model();
    let sets = [
        paper_masses(),
        heavy_motors(),
        ComponentMasses {
            passive_actuator_unit_kg: 3.0,
            ..paper_masses()
        },
    ];
    let mut lateral = Vec::new();
    for m in &sets {
        let model = with_masses(&paper, m).unwrap();
        let at = analyse_chain(&model, &model.straight(0.4).unwrap(), Task::Centroid, TOL).unwrap();
        assert_eq!(at.class(), SingularityClass::DynamicallySingular);
        assert_eq!(at.report.generalized.rank, 1);
        let off =
            analyse_chain(&model, &model.straight(0.5).unwrap(), Task::Centroid, TOL).unwrap();
        assert_eq!(off.class(), SingularityClass::Regular);
        lateral.push(off.generalized_sv[2]);
    }
    assert!(
        lateral[1] > 1.2 * lateral[0] && lateral[2] < 0.5 * lateral[0],
        "{lateral:?}"
    );
    // The search finds the surface inside the stroke range with the paper's masses.
    let out = search(&paper, &SearchConfig::dynamic(&rig, Task::Centroid)).unwrap();
    let f = out.found.first().expect("no one-bay centroid singularity");
    assert_eq!(f.analysis.class(), SingularityClass::DynamicallySingular);
    assert!(f.analysis.inverse_conditions()[0] < 1e-12);
}

#[test]
fn search_is_deterministic_and_finds_kinematic_singularities_too() {
    let rig = rig(1);
    let model = rig.model();
    let cfg = SearchConfig {
        samples: 500,
        starts: 6,
        ..SearchConfig::dynamic(&rig, Task::Centroid)
    };
    let a = search(&model, &cfg).unwrap();
    let b = search(&model, &cfg).unwrap();
    assert!(!a.found.is_empty());
    assert_eq!(a.attempts, b.attempts);
    // With the fixed-base Jacobian as target the same machinery converges onto J_fix's
    // singular set. Three bays, full pose: the reciprocal-wrench argument above says J_fix
    // is singular exactly where the three active planes share a line (their normals, the
    // d_k, coplanar: §IV's "three d vectors in the same plane"); check that at every point.
    let rig3 = self::rig(3);
    let k = search(&rig3.model(), &SearchConfig::kinematic(&rig3, Task::Pose)).unwrap();
    assert!(!k.found.is_empty(), "no kinematic singularity found");
    for f in &k.found {
        assert_eq!(f.analysis.class(), SingularityClass::KinematicallySingular);
        assert!(f.analysis.inverse_conditions()[1] < 1e-8);
        let planes = nalgebra::Matrix3x4::from_fn(|r, c| {
            let (n, p) = active_plane(&f.analysis.chain, r + 1);
            if c < 3 {
                n[c]
            } else {
                -n.dot(&p)
            }
        });
        let sv = planes.singular_values();
        assert!(
            sv.min() < 1e-9 * sv.max(),
            "active planes share no line: {sv:?}"
        );
    }
    // ... and a generic configuration's three planes do not.
    let chain = chain_from_lengths(
        &rig3.model(),
        &[0.41, 0.6, 0.5, 0.55, 0.45, 0.6, 0.6, 0.43, 0.47],
    )
    .unwrap();
    let planes = nalgebra::Matrix3x4::from_fn(|r, c| {
        let (n, p) = active_plane(&chain, r + 1);
        if c < 3 {
            n[c]
        } else {
            -n.dot(&p)
        }
    });
    assert!(planes.singular_values().min() > 1e-3);
    assert!(search(&model, &SearchConfig { starts: 0, ..cfg }).is_err());
}
