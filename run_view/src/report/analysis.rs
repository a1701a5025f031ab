//! Numbers the report derives from the log: which rows are drawn as shapes, the free
//! endplane's attitude, the momentum residual, the drawing's extent and the summary table.

use crate::log::{RunLog, Verdict};
use crate::RunContext;

/// A row drawn as a shape figure.
#[derive(Clone, Debug, PartialEq)]
pub struct Moment {
    /// File-name key (`1_start`, `2_moving`, `3_moving`, `4_docked` or `4_end`).
    pub key: String,
    /// Heading (`start`, `moving (1/3)`, ...).
    pub label: String,
    /// The row.
    pub row: usize,
    /// The stage at that row, as words.
    pub stage: String,
}

/// The log's stage codes (the contract's `ScenarioStage`), as words.
pub fn stage_name(stage: u8) -> &'static str {
    match stage {
        1 => "idle",
        2 => "stage 1, approach",
        3 => "stage 2, inverse kinematics",
        4 => "docked",
        5 => "aborted",
        _ => "unknown stage",
    }
}

/// Whether the run docked, as far as the log tells: its metadata says so (`outcome` or
/// `result`), else unknown.
pub fn docked(log: &RunLog) -> Option<bool> {
    let v = log.meta("outcome").or_else(|| log.meta("result"))?;
    Some(v.trim().eq_ignore_ascii_case("docked"))
}

/// What the figures share.
#[derive(Clone, Debug)]
pub struct Derived {
    /// The four rows drawn as shapes.
    pub moments: Vec<Moment>,
    /// The free endplane's attitude relative to its start, per row: roll, pitch, yaw (ZYX
    /// angles of R(t) R(0)ᵀ in the inertial frame) and the total rotation angle, degrees.
    pub attitude_deg: Vec<[f64; 4]>,
    /// The momentum residual per interval (time at the interval's middle, relative value),
    /// if the context has an audit.
    pub momentum: Option<Vec<(f64, f64)>>,
    /// Smallest and largest coordinate of everything drawn (nodes of every row, the port,
    /// the obstacles), m.
    pub bounds: ([f64; 3], [f64; 3]),
}

impl Derived {
    /// Derives everything from the log.
    pub fn of(log: &RunLog, ctx: &RunContext) -> Derived {
        let attitude_deg = attitude(log);
        let momentum = ctx.momentum.as_ref().map(|audit| {
            let r = audit(&log.t_s, &log.nodes_m);
            r.iter()
                .enumerate()
                .filter_map(|(i, &v)| {
                    let t = (log.t_s.get(i)? + log.t_s.get(i + 1)?) / 2.0;
                    Some((t, v))
                })
                .collect()
        });
        Derived {
            moments: moments(log),
            attitude_deg,
            momentum,
            bounds: bounds(log, ctx),
        }
    }
}

fn moments(log: &RunLog) -> Vec<Moment> {
    let last = log.rows() - 1;
    let t0 = log.t_s[0];
    let span = log.t_s[last] - t0;
    let at = |f: f64| -> usize {
        let t = t0 + f * span;
        log.t_s.iter().position(|&x| x >= t).unwrap_or(last)
    };
    let end_label = match docked(log) {
        Some(true) => ("4_docked", "docked".to_string()),
        _ => ("4_end", "end of the run".to_string()),
    };
    let rows = [
        ("1_start", "start".to_string(), 0),
        (
            "2_moving",
            "moving, a third of the way".to_string(),
            at(1.0 / 3.0),
        ),
        (
            "3_moving",
            "moving, two thirds of the way".to_string(),
            at(2.0 / 3.0),
        ),
        (end_label.0, end_label.1, last),
    ];
    rows.into_iter()
        .map(|(key, label, row)| Moment {
            key: key.into(),
            label,
            row,
            stage: stage_name(log.stage[row]).into(),
        })
        .collect()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn unit(a: [f64; 3]) -> Option<[f64; 3]> {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    (n > 1e-12 && n.is_finite()).then(|| [a[0] / n, a[1] / n, a[2] / n])
}

/// A plane's frame (docs/model.md): x toward node 0 from the centroid, z along the normal
/// (node order 0, 1, 2 counter-clockwise about it), y = z × x. Columns x, y, z.
pub fn plane_frame(nodes: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let c = centroid(nodes);
    let x = unit(sub(nodes[0], c))?;
    let z = unit(cross(sub(nodes[1], nodes[0]), sub(nodes[2], nodes[0])))?;
    let y = cross(z, x);
    Some([x, y, z])
}

/// The centroid of a plane's three nodes.
pub fn centroid(nodes: [[f64; 3]; 3]) -> [f64; 3] {
    let mut c = [0.0; 3];
    for n in nodes {
        for (ci, ni) in c.iter_mut().zip(n) {
            *ci += ni / 3.0;
        }
    }
    c
}

/// `R(t) R(0)ᵀ` from frames given as columns.
fn relative(now: [[f64; 3]; 3], start: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    // R = Σ_k now_k start_kᵀ (columns), element (i, j).
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| now[k][i] * start[k][j]).sum();
        }
    }
    r
}

fn attitude(log: &RunLog) -> Vec<[f64; 4]> {
    let start = plane_frame(log.plane(0, 0));
    (0..log.rows())
        .map(|row| match (start, plane_frame(log.plane(row, 0))) {
            (Some(s), Some(n)) => {
                let r = relative(n, s);
                let yaw = r[1][0].atan2(r[0][0]);
                let pitch = (-r[2][0]).clamp(-1.0, 1.0).asin();
                let roll = r[2][1].atan2(r[2][2]);
                let trace = r[0][0] + r[1][1] + r[2][2];
                let total = ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
                [
                    roll.to_degrees(),
                    pitch.to_degrees(),
                    yaw.to_degrees(),
                    total.to_degrees(),
                ]
            }
            _ => [f64::NAN; 4],
        })
        .collect()
}

fn bounds(log: &RunLog, ctx: &RunContext) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut take = |p: [f64; 3], r: f64| {
        for i in 0..3 {
            lo[i] = lo[i].min(p[i] - r);
            hi[i] = hi[i].max(p[i] + r);
        }
    };
    for row in &log.nodes_m {
        for &n in row {
            take(n, 0.0);
        }
    }
    if let Some((c, _)) = log.port {
        take(c, 0.05);
    }
    for s in &ctx.obstacles {
        take(s.centre_m, s.radius_m);
    }
    (lo, hi)
}

/// The run's summary table.
#[derive(Clone, Debug, Default)]
pub struct Summary {
    /// (quantity, value) rows in page order.
    pub rows: Vec<(String, String)>,
    /// The last row's position error, m.
    pub final_position_error_m: f64,
    /// The last row's angle error, rad.
    pub final_angle_error_rad: f64,
    /// Smallest distance of any actuator from its nearer soft limit, m.
    pub tightest_stroke_margin_m: f64,
    /// Largest |rate|, m/s.
    pub fastest_rate_m_per_s: f64,
    /// Smallest finite σ_min of the task Jacobian.
    pub smallest_sigma: f64,
    /// Largest momentum residual (relative), if audited.
    pub momentum_residual: Option<f64>,
    /// Verdict counts (approved, scaled, held, emergency stop), if recorded.
    pub verdicts: Option<[usize; 4]>,
    /// The truth's last known docking errors (m, rad), where the log has a truth.
    pub final_truth: Option<(f64, f64)>,
    /// The largest model-vs-truth gap of the docking plane, m, where the log has one.
    pub largest_model_gap_m: Option<f64>,
}

fn min_finite(v: &[f64]) -> f64 {
    v.iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(f64::INFINITY, f64::min)
}

impl Summary {
    /// Summarises the log.
    pub fn of(log: &RunLog, ctx: &RunContext, derived: &Derived) -> Summary {
        let lim = &ctx.limits;
        let last = log.rows() - 1;
        let mut s = Summary {
            final_position_error_m: log.pos_err_m[last],
            final_angle_error_rad: log.angle_err_rad[last],
            tightest_stroke_margin_m: f64::INFINITY,
            smallest_sigma: min_finite(&log.sigma_min),
            final_truth: log.truth_errors.as_ref().and_then(|t| {
                t.iter()
                    .rev()
                    .find(|(p, a)| p.is_finite() && a.is_finite())
                    .copied()
            }),
            largest_model_gap_m: log
                .model_gap_m
                .as_ref()
                .and_then(|g| g.iter().copied().filter(|v| v.is_finite()).reduce(f64::max)),
            ..Summary::default()
        };
        for row in &log.lengths_m {
            for l in row {
                let m = (l - lim.soft_min_length_m).min(lim.soft_max_length_m - l);
                s.tightest_stroke_margin_m = s.tightest_stroke_margin_m.min(m);
            }
        }
        s.fastest_rate_m_per_s = log
            .rates_m_per_s
            .iter()
            .flatten()
            .fold(0.0, |a: f64, r| a.max(r.abs()));
        s.momentum_residual = derived.momentum.as_ref().map(|m| {
            m.iter()
                .map(|&(_, v)| v)
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max)
        });
        s.verdicts = log.verdicts.as_ref().map(|v| {
            let mut c = [0; 4];
            for k in v.iter().flatten() {
                c[*k as usize] += 1;
            }
            c
        });
        let mut rows = vec![
            ("bays".to_string(), log.bays.to_string()),
            ("rows (control steps logged)".into(), log.rows().to_string()),
            (
                "simulated time".into(),
                format!("{:.2} s to {:.2} s", log.t_s[0], log.t_s[last]),
            ),
            (
                "stage at the end".into(),
                stage_name(log.stage[last]).into(),
            ),
            (
                "outcome".into(),
                log.meta("outcome")
                    .or_else(|| log.meta("result"))
                    .unwrap_or("not recorded")
                    .to_string(),
            ),
            (
                "final position error".into(),
                format!("{:.3} mm", s.final_position_error_m * 1e3),
            ),
            (
                "final angle error".into(),
                format!("{:.4} deg", s.final_angle_error_rad.to_degrees()),
            ),
            (
                "final error in the truth".into(),
                s.final_truth
                    .map_or("no truth in this log".into(), |(p, a)| {
                        format!("{:.3} mm, {:.4} deg", p * 1e3, a.to_degrees())
                    }),
            ),
            (
                "largest model-vs-truth gap (docking plane)".into(),
                s.largest_model_gap_m
                    .map_or("not recorded".into(), |g| format!("{:.4} mm", g * 1e3)),
            ),
            (
                "tightest stroke margin (soft range)".into(),
                format!(
                    "{:.2} mm (range {:.3}..{:.3} m)",
                    s.tightest_stroke_margin_m * 1e3,
                    lim.soft_min_length_m,
                    lim.soft_max_length_m
                ),
            ),
            (
                "fastest actuator".into(),
                format!(
                    "{:.3} mm/s (rated {:.3} mm/s)",
                    s.fastest_rate_m_per_s * 1e3,
                    lim.rated_speed_m_per_s * 1e3
                ),
            ),
            (
                "smallest σ_min, task Jacobian".into(),
                if s.smallest_sigma.is_finite() {
                    format!(
                        "{:.4e} (supervisor scales below {}, holds at {})",
                        s.smallest_sigma, lim.sigma_task_slow, lim.sigma_task_stop
                    )
                } else {
                    "not computed in this run".into()
                },
            ),
        ];
        if let Some(f) = &log.sigma_min_fixed {
            let m = min_finite(f);
            rows.push((
                "smallest σ_min, J_d (free endplane held)".into(),
                if m.is_finite() {
                    format!("{m:.4e}")
                } else {
                    "not computed".into()
                },
            ));
        }
        if let Some(m) = &log.manipulability {
            // 0 is what the controller logs where it computed none (stage 1).
            let positive: Vec<f64> = m.iter().copied().filter(|v| *v > 0.0).collect();
            let m = min_finite(&positive);
            rows.push((
                "smallest manipulability".into(),
                if m.is_finite() {
                    format!(
                        "{m:.4e} (supervisor scales below {}, holds at {})",
                        lim.manipulability_slow, lim.manipulability_stop
                    )
                } else {
                    "not computed".into()
                },
            ));
        }
        let turn = derived
            .attitude_deg
            .iter()
            .map(|a| a[3])
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        rows.push((
            "largest free-endplane rotation from its start".into(),
            format!("{turn:.3} deg"),
        ));
        rows.push((
            "largest momentum residual (relative)".into(),
            match s.momentum_residual {
                Some(r) => format!("{r:.3e}"),
                None => "not audited".into(),
            },
        ));
        rows.push((
            "supervisor verdicts".into(),
            match s.verdicts {
                Some(c) => format!(
                    "{} approved, {} scaled, {} held, {} emergency stop",
                    c[0], c[1], c[2], c[3]
                ),
                None => "not recorded in this log".into(),
            },
        ));
        s.rows = rows;
        s
    }
}

/// The numeric level a verdict is drawn at (0 approved .. 3 emergency stop).
pub fn verdict_level(v: Verdict) -> f64 {
    v as usize as f64
}
