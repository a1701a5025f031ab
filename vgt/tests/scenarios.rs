//! Every shipped scenario end to end through the real `vgt simulate` binary: it must end
//! docked (or complete its pattern) inside the stroke range and under the rated speed, and
//! its log must pass an independent momentum audit built from the node columns alone.
//! Each scenario's own claim is then checked from the log, not from the controller.

use controller::audit::audit;
use controller::record::Log;
use controller::rig::Rig;
use controller::scenario::Scenario;
use nalgebra::{Matrix3, Vector3};
use std::path::PathBuf;
use std::process::Command;

struct Run {
    status: i32,
    stdout: String,
    stderr: String,
    log: Option<Log>,
}

fn temp_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("vgt-{}-{name}.csv", std::process::id()))
}

fn simulate(args: &[&str], record: Option<&str>) -> Run {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_vgt"));
    cmd.arg("simulate").args(args);
    let path = record.map(temp_path);
    if let Some(p) = &path {
        cmd.arg("--record").arg(p);
    }
    let out = cmd.env("RUST_LOG", "warn").output().expect("vgt runs");
    let log = path.map(|p| {
        let text = std::fs::read_to_string(&p).expect("log written");
        let _ = std::fs::remove_file(&p);
        Log::parse(&text).expect("log parses")
    });
    Run {
        status: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        log,
    }
}

fn centroid(nodes: &[Vector3<f64>], plane: usize) -> Vector3<f64> {
    (nodes[3 * plane] + nodes[3 * plane + 1] + nodes[3 * plane + 2]) / 3.0
}

/// The rotation of a passive plane's triangle (columns: node 0 direction, in-plane normal
/// to it, plane normal up the chain).
fn frame(nodes: &[Vector3<f64>], plane: usize) -> Matrix3<f64> {
    let c = centroid(nodes, plane);
    let x = (nodes[3 * plane] - c).normalize();
    let z = (nodes[3 * plane + 1] - nodes[3 * plane])
        .cross(&(nodes[3 * plane + 2] - nodes[3 * plane]))
        .normalize();
    Matrix3::from_columns(&[x, z.cross(&x), z])
}

/// The checks every scenario's log must pass; returns the log.
fn run_and_check_common(name: &str) -> Log {
    let rig = Rig::paper_default();
    let run = simulate(&["--scenario", name], Some(name));
    assert_eq!(
        run.status, 0,
        "{name}: exit {}\n{}\n{}",
        run.status, run.stdout, run.stderr
    );
    assert!(
        run.stdout.contains(&format!("scenario {name}:")),
        "{}",
        run.stdout
    );
    let log = run.log.unwrap();
    // The log describes itself.
    assert_eq!(log.meta("writer"), Some("vgt simulate"));
    assert_eq!(log.meta("scenario"), Some(name));
    assert_eq!(log.meta("rig"), Some("embedded paper rig"));
    assert_eq!(log.meta("rig_sha256").map(str::len), Some(64));
    assert!(log.meta("started_utc").is_some_and(|t| t.ends_with('Z')));
    for column in [
        "t_s",
        "stage",
        "len_4_2_m",
        "rate_1_0_m_per_s",
        "node_8_2_z_m",
        "port_axis_z",
        "pos_err_m",
        "angle_err_rad",
        "sigma_min",
    ] {
        log.column(column).unwrap();
    }
    let (lo, hi) = (
        rig.actuator.soft_min_length_m,
        rig.actuator.soft_max_length_m,
    );
    let rated = rig.rated_actuator_speed_m_per_s();
    for k in 1..=4 {
        for j in 0..3 {
            for l in log.values(&format!("len_{k}_{j}_m")).unwrap() {
                assert!(
                    (lo - 1e-12..=hi + 1e-12).contains(&l),
                    "{name}: length {l} outside the soft range"
                );
            }
            for r in log.values(&format!("rate_{k}_{j}_m_per_s")).unwrap() {
                assert!(
                    r.abs() <= rated * (1.0 + 1e-9),
                    "{name}: rate {r} above rated {rated}"
                );
            }
        }
    }
    let times = log.values("t_s").unwrap();
    let nodes = log.nodes().unwrap();
    let a = audit(&rig.model().mass, &times, &nodes);
    assert!(
        a.intervals > 100,
        "{name}: only {} intervals with motion",
        a.intervals
    );
    assert!(
        a.p_residual < 1e-6 && a.l_residual < 1e-6,
        "{name}: momentum audit {a:?}"
    );
    assert!(
        a.centre_drift_m < 1e-9,
        "{name}: centre of mass moved {} m",
        a.centre_drift_m
    );
    log
}

fn scenario(name: &str) -> Scenario {
    Scenario::load(name, &Rig::paper_default()).unwrap()
}

/// Docked as the log itself shows it, with margin: the plane's centroid and outward normal
/// from its nodes (the plant's truth) against the port, inside half of `[tolerance]`
/// (0.5 mm and 0.05 degree for the shipped scenarios), the margin the final docking
/// treatment exists for.
fn assert_docked(
    name: &str,
    nodes: &[Vector3<f64>],
    plane: usize,
    port: &controller::scenario::PortSpec,
    tol: &controller::scenario::Tolerance,
) {
    let c = centroid(nodes, plane);
    let mut n = frame(nodes, plane).column(2).into_owned();
    if plane == 0 {
        n = -n;
    }
    let axis = Vector3::from(port.axis).normalize();
    let pos = (c - Vector3::from(port.centre_m)).norm();
    let ang = n.angle(&axis);
    assert!(
        pos <= tol.position_m / 2.0,
        "{name}: plane {plane} {pos} m from its port"
    );
    assert!(
        ang <= tol.angle_rad / 2.0,
        "{name}: plane {plane} {ang} rad off its port's axis"
    );
}

#[test]
fn docking_reaches_a_far_tilted_port_in_two_stages() {
    let log = run_and_check_common("docking");
    let s = scenario("docking");
    let nodes = log.nodes().unwrap();
    let port = s.docking_port.unwrap();
    let start = centroid(&nodes[0], 8);
    let start_normal = frame(&nodes[0], 8).column(2).into_owned();
    assert!((Vector3::from(port.centre_m) - start).norm() >= 0.15);
    assert!(start_normal.angle(&Vector3::from(port.axis)) >= 10f64.to_radians());
    assert_docked("docking", nodes.last().unwrap(), 8, &port, &s.tolerance);

    // Stage 1 first, then stage 2 to the last row, which says docked (the contract's
    // stage codes: 2 approach, 3 docking, 4 docked).
    let stage = log.values("stage").unwrap();
    let first_ik = stage
        .iter()
        .position(|&s| s == 3.0)
        .expect("stage 2 happens");
    assert!(first_ik > 10 && stage[..first_ik].iter().all(|&s| s == 2.0));
    let (last, ik) = stage[first_ik..].split_last().unwrap();
    assert!(ik.iter().all(|&s| s == 3.0));
    assert_eq!(*last, 4.0);
    // Offline: no supervisor, so no verdict in any row.
    assert!(log.values("verdict").unwrap().iter().all(|&v| v == 0.0));
    // In stage 2 the centroid's velocity points at the port's centre.
    let mut angles: Vec<f64> = (first_ik..nodes.len() - 1)
        .map(|i| {
            let v = centroid(&nodes[i + 1], 8) - centroid(&nodes[i], 8);
            v.angle(&(Vector3::from(port.centre_m) - centroid(&nodes[i], 8)))
        })
        .collect();
    angles.sort_by(f64::total_cmp);
    let median = angles[angles.len() / 2];
    assert!(
        median < 2f64.to_radians(),
        "median heading error {} deg",
        median.to_degrees()
    );
}

#[test]
fn docking_keeps_clear_of_the_obstacle() {
    let log = run_and_check_common("docking-obstacle");
    let s = scenario("docking-obstacle");
    let nodes = log.nodes().unwrap();
    assert_docked(
        "docking-obstacle",
        nodes.last().unwrap(),
        8,
        &s.docking_port.unwrap(),
        &s.tolerance,
    );
    let o = s.obstacles[0];
    let mut closest = f64::INFINITY;
    for x in &nodes {
        for plane in 0..=4 {
            closest = closest
                .min((centroid(x, 2 * plane) - Vector3::from(o.centre_m)).norm() - o.radius_m);
        }
    }
    assert!(
        closest >= o.clearance_m * 0.95,
        "a plane came within {closest} m of the obstacle"
    );
    // The same run with the sphere far away (no avoidance) takes a plane inside the
    // clearance where the sphere is: the obstacle is in the way.
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/docking-obstacle.toml"
    );
    let text = std::fs::read_to_string(file).unwrap();
    let (head, obstacle) = text.split_once("[[obstacle]]").unwrap();
    let (_, after) = obstacle.split_once("centre_m = [").unwrap();
    let (_, rest) = after.split_once(']').unwrap();
    let away = format!("{head}[[obstacle]]\ncentre_m = [5.0, 5.0, 5.0]{rest}");
    let path = std::env::temp_dir().join(format!("vgt-{}-no-obstacle.toml", std::process::id()));
    std::fs::write(&path, away).unwrap();
    let plain = simulate(
        &["--scenario", path.to_str().unwrap()],
        Some("plain-for-obstacle"),
    );
    let _ = std::fs::remove_file(&path);
    let plain = plain.log.unwrap().nodes().unwrap();
    let plain_closest = plain
        .iter()
        .flat_map(|x| {
            (0..=4).map(|plane| {
                (centroid(x, 2 * plane) - Vector3::from(o.centre_m)).norm() - o.radius_m
            })
        })
        .fold(f64::INFINITY, f64::min);
    assert!(
        plain_closest < o.clearance_m,
        "the obstacle is not in the way: {plain_closest}"
    );
}

#[test]
fn dual_docking_docks_both_endplanes() {
    let log = run_and_check_common("dual-docking");
    let s = scenario("dual-docking");
    let last = log.nodes().unwrap().pop().unwrap();
    assert_docked(
        "dual-docking",
        &last,
        8,
        &s.docking_port.unwrap(),
        &s.tolerance,
    );
    assert_docked(
        "dual-docking",
        &last,
        0,
        &s.free_endplane_port.unwrap(),
        &s.tolerance,
    );
}

#[test]
fn self_motion_moves_the_middle_with_both_endplanes_fixed() {
    let log = run_and_check_common("self-motion");
    let s = scenario("self-motion");
    let p = s.pattern.unwrap();
    let nodes = log.nodes().unwrap();
    let times = log.values("t_s").unwrap();
    assert!(*times.last().unwrap() >= p.duration_s - 1e-9);
    for x in &nodes {
        for plane in [0, 4] {
            let moved = (centroid(x, 2 * plane) - centroid(&nodes[0], 2 * plane)).norm();
            assert!(moved < 1e-4, "end plane {plane} moved {moved} m");
            let turned = nalgebra::Rotation3::from_matrix(
                &(frame(x, 2 * plane) * frame(&nodes[0], 2 * plane).transpose()),
            )
            .angle();
            assert!(turned < 1e-3, "end plane {plane} turned {turned} rad");
        }
    }
    // The middle plane's velocity along the axis follows the pattern.
    let axis = Vector3::from(p.axis).normalize();
    let mut worst: f64 = 0.0;
    for i in 0..nodes.len() - 1 {
        let h = times[i + 1] - times[i];
        let v = (centroid(&nodes[i + 1], 2 * p.plane) - centroid(&nodes[i], 2 * p.plane))
            .dot(&axis)
            / h;
        let want = p.amplitude_m_per_s * (std::f64::consts::TAU * times[i] / p.period_s).sin();
        worst = worst.max((v - want).abs());
    }
    assert!(
        worst < 0.05 * p.amplitude_m_per_s,
        "pattern off by {worst} m/s"
    );
    let travel = nodes
        .iter()
        .map(|x| (centroid(x, 2 * p.plane) - centroid(&nodes[0], 2 * p.plane)).norm())
        .fold(0.0, f64::max);
    assert!(
        travel > 0.5 * p.amplitude_m_per_s * p.period_s / std::f64::consts::PI,
        "middle moved only {travel} m"
    );
}

#[test]
fn pseudokinematic_docking_turns_the_free_endplane_as_prescribed() {
    let log = run_and_check_common("pseudokinematic");
    let s = scenario("pseudokinematic");
    let nodes = log.nodes().unwrap();
    let times = log.values("t_s").unwrap();
    assert_docked(
        "pseudokinematic",
        nodes.last().unwrap(),
        8,
        &s.docking_port.unwrap(),
        &s.tolerance,
    );
    let stage = log.values("stage").unwrap();
    let first_ik = stage.iter().position(|&s| s == 3.0).unwrap();
    // Over stage 2 the free endplane's angular velocity (from its nodes) matches the pattern.
    let rot = s.free_endplane_rotation.unwrap();
    let axis = Vector3::from(rot.axis).normalize();
    let mut worst: f64 = 0.0;
    // The turn about the axis so far, and its largest excursion (the sine's cycles cancel
    // in the net turn, depending on when the run ends).
    let (mut turned, mut widest) = (0.0f64, 0.0f64);
    for i in first_ik..nodes.len() - 2 {
        let h = times[i + 1] - times[i];
        let dr = frame(&nodes[i + 1], 0) * frame(&nodes[i], 0).transpose();
        let w = nalgebra::Rotation3::from_matrix(&dr).scaled_axis() / h;
        let want = axis
            * rot.amplitude_rad_per_s
            * (std::f64::consts::TAU * times[i] / rot.period_s).sin();
        worst = worst.max((w - want).norm());
        turned += w.dot(&axis) * h;
        widest = widest.max(turned.abs());
    }
    assert!(
        worst < 0.1 * rot.amplitude_rad_per_s,
        "free endplane ω off by {worst} rad/s"
    );
    assert!(
        widest > 1e-3,
        "the free endplane barely turned: at most {widest} rad"
    );
}

#[test]
fn an_unreachable_port_stops_with_a_reason_and_a_failing_status() {
    let text = controller::scenario::SHIPPED[0].1.replace(
        "centre_m = [0.30, 0.0, 2.2781]",
        "centre_m = [1.5, 0.0, 1.0]",
    );
    assert_ne!(text, controller::scenario::SHIPPED[0].1);
    let path = temp_path("unreachable").with_extension("toml");
    std::fs::write(&path, text).unwrap();
    let run = simulate(&["--scenario", path.to_str().unwrap()], None);
    let _ = std::fs::remove_file(&path);
    assert_eq!(run.status, 1, "{}\n{}", run.stdout, run.stderr);
    assert!(
        ["unreachable", "limit", "singular"]
            .iter()
            .any(|r| run.stdout.contains(&format!("docking: {r}"))),
        "{}",
        run.stdout
    );
}

#[test]
fn bad_scenario_input_is_a_clear_error() {
    let run = simulate(&["--scenario", "no-such-scenario"], None);
    assert_eq!(run.status, 2);
    assert!(
        run.stderr.contains("no-such-scenario") && run.stderr.contains("docking-obstacle"),
        "{}",
        run.stderr
    );
    let text = controller::scenario::SHIPPED[0]
        .1
        .replace("gain_per_s = 0.3", "gain_per_s = -0.3");
    let path = temp_path("bad").with_extension("toml");
    std::fs::write(&path, text).unwrap();
    let run = simulate(&["--scenario", path.to_str().unwrap()], None);
    let _ = std::fs::remove_file(&path);
    assert_eq!(run.status, 2);
    assert!(run.stderr.contains("ik.gain_per_s"), "{}", run.stderr);
    let run = simulate(&["--every", "0"], None);
    assert_eq!(run.status, 2, "{}", run.stderr);
}

#[test]
fn a_model_error_is_reported_as_not_docked() {
    // The structure (the plant, the truth) heavier at its hinges and motors than the
    // controller's rig file says: the free endplane turns differently from the model, and
    // the model's docking is not the truth's.
    let path = test_support::rigs::written(&test_support::rigs::heavier_structure(
        controller::rig::PAPER_RIG_TOML,
    ));
    let run = simulate(
        &[
            "--scenario",
            "docking",
            "--plant-rig",
            path.to_str().unwrap(),
        ],
        Some("heavy"),
    );
    assert_eq!(run.status, 1, "{}\n{}", run.stdout, run.stderr);
    assert!(
        run.stdout.contains("scenario docking: not docked"),
        "{}",
        run.stdout
    );
    // The log says why: the estimate inside the final tolerance, the truth outside.
    let log = run.log.unwrap();
    let s = scenario("docking");
    let last = |c: &str| *log.values(c).unwrap().last().unwrap();
    assert!(last("pos_err_m") <= s.final_docking.unwrap().position_m);
    assert!(
        last("true_pos_err_m") > s.tolerance.position_m,
        "{}",
        last("true_pos_err_m")
    );
    // The same model against its own truth docks.
    let own = simulate(&["--scenario", "docking"], None);
    assert_eq!(own.status, 0, "{}", own.stdout);
    assert!(own.stdout.contains("scenario docking: docked"));
}

/// The word docs/reach.md's map shows for the cell (`offset`, `tilt`), e.g. "0.30", "30°".
fn shipped_cell(offset: &str, tilt: &str) -> String {
    let doc = include_str!("../../docs/reach.md");
    let map = &doc[doc.find("```text\n").unwrap()..];
    let header = map.lines().nth(2).unwrap();
    let column = header
        .split_whitespace()
        .skip(2)
        .position(|t| t == tilt)
        .unwrap();
    let row = map
        .lines()
        .find(|l| l.split_whitespace().next() == Some(offset))
        .unwrap();
    // Every cell is two words ("108 s", "limit R").
    let words: Vec<&str> = row.split_whitespace().skip(1).collect();
    format!("{} {}", words[2 * column], words[2 * column + 1])
}

#[test]
fn reach_runs_named_cells_as_the_shipped_map_shows_them_and_writes_a_document() {
    // Docked by the approach alone, docked after a swimming loop, not docked (R).
    let out = Command::new(env!("CARGO_BIN_EXE_vgt"))
        .args(["reach", "--cells", "0.10:5,0.30:30,0.40:5"])
        .env("RUST_LOG", "warn")
        .output()
        .expect("vgt runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    for (line, (offset, tilt)) in
        lines
            .iter()
            .zip([("0.10", "5°"), ("0.30", "30°"), ("0.40", "5°")])
    {
        let word = shipped_cell(offset, tilt);
        assert!(
            line.starts_with(&format!("cell {offset} m {tilt}: {word};")),
            "docs/reach.md shows {word} for {offset} m {tilt}, vgt reach: {line}"
        );
    }
    assert!(
        lines[0].contains(" s;") && lines[1].contains(" s;"),
        "{text}"
    );
    assert!(lines[2].contains("limit R"), "{text}");
    let bad = Command::new(env!("CARGO_BIN_EXE_vgt"))
        .args(["reach", "--cells", "0.10"])
        .output()
        .expect("vgt runs");
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("OFFSET_M:TILT_DEG"));
    // --write replaces the document's text block and keeps the rest.
    let dir = tempfile::tempdir().unwrap();
    let doc = dir.path().join("reach.md");
    std::fs::write(
        &doc,
        "# Reach\n\nbefore\n\n```text\nold map\n```\n\nafter\n",
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_vgt"))
        .args([
            "reach",
            "--cells",
            "0.10:5",
            "--write",
            doc.to_str().unwrap(),
        ])
        .env("RUST_LOG", "warn")
        .output()
        .expect("vgt runs");
    let written = std::fs::read_to_string(&doc).unwrap();
    assert!(out.status.success());
    assert_eq!(
        written,
        format!(
            "# Reach\n\nbefore\n\n```text\n{}```\n\nafter\n",
            String::from_utf8_lossy(&out.stdout)
        )
    );
}
