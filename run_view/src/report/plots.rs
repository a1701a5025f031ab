//! The time plots of a run, one SVG each, every quantity against simulated time.

use super::analysis::{verdict_level, Derived};
use super::Figure;
use crate::log::{RunLog, Verdict};
use crate::RunContext;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::error::Error;

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type Drawn = Result<(), Box<dyn Error>>;
/// A curve's runs of drawable points.
type Segments = Vec<Vec<(f64, f64)>>;
/// A named curve in its colour.
type Series<N> = (N, RGBColor, Segments);

const WIDTH: u32 = 960;
/// Below the held threshold.
const STOP: RGBColor = RGBColor(200, 30, 30);
/// The scaling threshold.
const SLOW: RGBColor = RGBColor(230, 140, 0);
/// A recorded quantity.
const VALUE: RGBColor = RGBColor(30, 80, 180);
const SECOND: RGBColor = RGBColor(20, 150, 90);

/// Renders into an SVG string of `height` pixels.
fn svg(height: u32, draw: impl FnOnce(&Area<'_>) -> Drawn) -> Result<String, String> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        draw(&root).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// Every figure of the time plots.
pub fn all(log: &RunLog, ctx: &RunContext, d: &Derived) -> Vec<(Figure, Result<String, String>)> {
    let fig = |file: &str, title: &str, caption: &str| Figure {
        file: file.into(),
        title: title.into(),
        caption: caption.into(),
    };
    vec![
        (
            fig(
                "errors.svg",
                "Docking error",
                "Distance of the docking plane's centroid from the port and angle of its normal \
                 from the port's approach axis, log scale.",
            ),
            svg(620, |a| errors(a, log)),
        ),
        (
            fig(
                "lengths.svg",
                "Actuator lengths",
                "Every actuator's length against the soft stroke range the controller keeps \
                 to and the member's hard limits.",
            ),
            svg(520, |a| lengths(a, log, ctx)),
        ),
        (
            fig(
                "rates.svg",
                "Actuator rates",
                "Every actuator's commanded rate against the rated speed (the supervisor \
                 scales anything faster).",
            ),
            svg(520, |a| rates(a, log, ctx)),
        ),
        (
            fig(
                "sigma.svg",
                "Singular values the supervisor watches",
                "Smallest singular value of the task Jacobian, of J_d (free endplane held) and \
                 the manipulability, log scale, against the supervisor's thresholds: it \
                 scales the rates below the orange line and holds at the red one.",
            ),
            svg(900, |a| sigma(a, log, ctx)),
        ),
        (
            fig(
                "attitude.svg",
                "Free endplane attitude",
                "The free endplane's rotation from its start in reaction to the actuators \
                 (roll, pitch, yaw about the inertial x, y, z axes, and the total angle).",
            ),
            svg(460, |a| attitude(a, log, d)),
        ),
        (
            fig(
                "momentum.svg",
                "Momentum residual",
                "Linear and angular momentum rebuilt from the node trajectories alone, \
                 relative to the momentum the motion would carry if nothing cancelled; a \
                 free-floating run keeps it near zero.",
            ),
            svg(420, |a| momentum(a, log, d)),
        ),
        (
            fig(
                "verdicts.svg",
                "Supervisor verdicts and stage",
                "The supervisor's verdict on every step (held and emergency stop marked), the \
                 controller's stage and its own speed scale.",
            ),
            svg(620, |a| verdicts(a, log)),
        ),
    ]
}

fn t_range(log: &RunLog) -> std::ops::Range<f64> {
    let t0 = log.t_s.first().copied().unwrap_or(0.0);
    let t1 = log.t_s.last().copied().unwrap_or(1.0);
    if t1 > t0 {
        t0..t1
    } else {
        t0..t0 + 1.0
    }
}

/// Splits (t, v) into runs of finite (and, for log plots, positive) values.
fn segments(t: &[f64], v: impl Iterator<Item = f64>, positive: bool) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur = Vec::new();
    for (&t, v) in t.iter().zip(v) {
        if v.is_finite() && (!positive || v > 0.0) {
            cur.push((t, v));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// The range of the finite (positive, for log) values, padded.
fn value_range(segs: &[&[Vec<(f64, f64)>]], extra: &[f64], log: bool) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in segs.iter().flat_map(|s| s.iter()).flatten() {
        lo = lo.min(s.1);
        hi = hi.max(s.1);
    }
    for &e in extra {
        if e.is_finite() && (!log || e > 0.0) {
            lo = lo.min(e);
            hi = hi.max(e);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    Some(if log {
        (lo / 3.0, hi * 3.0)
    } else if hi > lo {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    } else {
        (lo - 1.0, hi + 1.0)
    })
}

/// A panel saying why there is nothing to draw.
fn message(area: &Area<'_>, title: &str, text: &str) -> Drawn {
    area.draw(&Rectangle::new(
        [
            (10, 10),
            (WIDTH as i32 - 10, area.dim_in_pixel().1 as i32 - 10),
        ],
        BLACK.mix(0.3),
    ))?;
    area.draw_text(
        title,
        &("sans-serif", 18).into_font().color(&BLACK),
        (24, 18),
    )?;
    area.draw_text(
        text,
        &("sans-serif", 16).into_font().color(&BLACK),
        (24, 50),
    )?;
    Ok(())
}

/// One log-scale panel: named series (drawn in their colours), horizontal lines.
fn log_panel(
    area: &Area<'_>,
    log: &RunLog,
    title: &str,
    y_desc: &str,
    series: &[Series<&str>],
    lines: &[(&str, RGBColor, f64)],
) -> Drawn {
    let segs: Vec<&[Vec<(f64, f64)>]> = series.iter().map(|s| s.2.as_slice()).collect();
    let extra: Vec<f64> = lines.iter().map(|l| l.2).collect();
    let Some((lo, hi)) = value_range(&segs, &extra, true) else {
        return message(area, title, "no finite positive value in this log");
    };
    let tr = t_range(log);
    let (plot, side) = area.split_horizontally(WIDTH - LEGEND);
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(tr.clone(), (lo..hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(y_desc)
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style(("sans-serif", 12))
        .draw()?;
    let mut entries = Vec::new();
    for (name, color, segs) in series {
        let c = *color;
        chart.draw_series(
            segs.iter()
                .map(move |s| PathElement::new(s.clone(), c.stroke_width(2))),
        )?;
        entries.push((name.to_string(), c, Mark::Line(2)));
    }
    for (name, color, v) in lines {
        let c = *color;
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(tr.start, *v), (tr.end, *v)],
            c.stroke_width(1),
        )))?;
        entries.push((format!("{name} {v}"), c, Mark::Line(1)));
    }
    side_legend(&side, &entries)
}

/// One linear panel.
fn linear_panel(
    area: &Area<'_>,
    log: &RunLog,
    title: &str,
    y_desc: &str,
    series: &[Series<String>],
    lines: &[(&str, RGBColor, f64)],
) -> Drawn {
    let segs: Vec<&[Vec<(f64, f64)>]> = series.iter().map(|s| s.2.as_slice()).collect();
    let extra: Vec<f64> = lines.iter().map(|l| l.2).collect();
    let Some((lo, hi)) = value_range(&segs, &extra, false) else {
        return message(area, title, "no finite value in this log");
    };
    let tr = t_range(log);
    let (plot, side) = area.split_horizontally(WIDTH - LEGEND);
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(tr.clone(), lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(y_desc)
        .label_style(("sans-serif", 12))
        .draw()?;
    let mut entries = Vec::new();
    for (name, color, segs) in series {
        let c = *color;
        chart.draw_series(
            segs.iter()
                .map(move |s| PathElement::new(s.clone(), c.stroke_width(2))),
        )?;
        entries.push((name.clone(), c, Mark::Line(2)));
    }
    for (name, color, v) in lines {
        let c = *color;
        chart.draw_series(DashedLineSeries::new(
            [(tr.start, *v), (tr.end, *v)],
            8,
            5,
            c.stroke_width(2),
        ))?;
        if !entries.iter().any(|e| e.0 == *name) {
            entries.push((name.to_string(), c, Mark::Dashed));
        }
    }
    side_legend(&side, &entries)
}

/// The width of the legend strip right of every time plot, px.
const LEGEND: u32 = 250;

/// How a legend entry is drawn.
#[derive(Clone, Copy, Debug)]
enum Mark {
    /// A line this wide.
    Line(u32),
    /// A dashed line.
    Dashed,
    /// A dot of this radius.
    Dot(i32),
}

/// A legend in its own strip beside the plot, so it never covers a curve.
fn side_legend(area: &Area<'_>, entries: &[(String, RGBColor, Mark)]) -> Drawn {
    for (i, (name, c, mark)) in entries.iter().enumerate() {
        let y = 46 + 16 * i as i32;
        match *mark {
            Mark::Line(w) => {
                area.draw(&PathElement::new(vec![(4, y), (24, y)], c.stroke_width(w)))?
            }
            Mark::Dashed => {
                area.draw(&PathElement::new(vec![(4, y), (11, y)], c.stroke_width(2)))?;
                area.draw(&PathElement::new(vec![(16, y), (24, y)], c.stroke_width(2)))?;
            }
            Mark::Dot(r) => area.draw(&Circle::new((14, y), r, c.filled()))?,
        }
        area.draw_text(
            name,
            &("sans-serif", 11).into_font().color(&BLACK),
            (30, y - 6),
        )?;
    }
    Ok(())
}

fn errors(area: &Area<'_>, log: &RunLog) -> Drawn {
    let panels = area.split_evenly((2, 1));
    let pos = segments(&log.t_s, log.pos_err_m.iter().map(|v| v * 1e3), true);
    let ang = segments(
        &log.t_s,
        log.angle_err_rad.iter().map(|v| v.to_degrees()),
        true,
    );
    log_panel(
        &panels[0],
        log,
        "Position error to the port",
        "mm",
        &[("docking plane centroid to port centre", VALUE, pos)],
        &[],
    )?;
    log_panel(
        &panels[1],
        log,
        "Angle error to the port",
        "deg",
        &[("docking plane normal to approach axis", SECOND, ang)],
        &[],
    )
}

fn axis_series(log: &RunLog, values: &[Vec<f64>], scale: f64) -> Vec<Series<String>> {
    (0..log.axes())
        .map(|i| {
            let c = Palette99::pick(i).to_rgba();
            (
                format!("bay {} actuator {}", i / 3 + 1, i % 3),
                RGBColor(c.0, c.1, c.2),
                segments(
                    &log.t_s,
                    values
                        .iter()
                        .map(|r| r.get(i).copied().unwrap_or(f64::NAN) * scale),
                    false,
                ),
            )
        })
        .collect()
}

fn lengths(area: &Area<'_>, log: &RunLog, ctx: &RunContext) -> Drawn {
    let l = &ctx.limits;
    let series = axis_series(log, &log.lengths_m, 1.0);
    linear_panel(
        area,
        log,
        "Actuator lengths",
        "m",
        &series,
        &[
            ("soft range", SECOND, l.soft_min_length_m),
            ("soft range", SECOND, l.soft_max_length_m),
            ("fully retracted", STOP, l.min_length_m),
            ("mechanical maximum", STOP, l.mechanical_max_length_m),
        ],
    )
}

fn rates(area: &Area<'_>, log: &RunLog, ctx: &RunContext) -> Drawn {
    let v = ctx.limits.rated_speed_m_per_s * 1e3;
    let series = axis_series(log, &log.rates_m_per_s, 1e3);
    linear_panel(
        area,
        log,
        "Actuator rates",
        "mm/s",
        &series,
        &[("+ rated speed", STOP, v), ("- rated speed", STOP, -v)],
    )
}

fn sigma(area: &Area<'_>, log: &RunLog, ctx: &RunContext) -> Drawn {
    let l = &ctx.limits;
    let panels = area.split_evenly((3, 1));
    log_panel(
        &panels[0],
        log,
        "σ_min of the task Jacobian",
        "σ_min",
        &[(
            "σ_min task",
            VALUE,
            segments(&log.t_s, log.sigma_min.iter().copied(), true),
        )],
        &[
            ("scaled below", SLOW, l.sigma_task_slow),
            ("held at", STOP, l.sigma_task_stop),
        ],
    )?;
    match &log.sigma_min_fixed {
        Some(v) => log_panel(
            &panels[1],
            log,
            "σ_min of J_d (free endplane held)",
            "σ_min",
            &[(
                "σ_min J_d",
                VALUE,
                segments(&log.t_s, v.iter().copied(), true),
            )],
            &[
                ("scaled below", SLOW, l.sigma_jd_slow),
                ("held at", STOP, l.sigma_jd_stop),
            ],
        )?,
        None => message(
            &panels[1],
            "σ_min of J_d",
            "not recorded in this log (no sigma_min_fixed column)",
        )?,
    }
    match &log.manipulability {
        Some(v) => log_panel(
            &panels[2],
            log,
            "Manipulability sqrt(det(J Jᵀ)) of the task Jacobian",
            "manipulability",
            &[(
                "manipulability",
                VALUE,
                segments(&log.t_s, v.iter().copied(), true),
            )],
            &[
                ("scaled below", SLOW, l.manipulability_slow),
                ("held at", STOP, l.manipulability_stop),
            ],
        ),
        None => message(
            &panels[2],
            "Manipulability",
            "not recorded in this log (no manipulability column)",
        ),
    }
}

fn attitude(area: &Area<'_>, log: &RunLog, d: &Derived) -> Drawn {
    let names = [
        "roll (about x)",
        "pitch (about y)",
        "yaw (about z)",
        "total",
    ];
    let colors = [VALUE, SECOND, SLOW, BLACK];
    let series: Vec<_> = (0..4)
        .map(|k| {
            (
                names[k].to_string(),
                colors[k],
                segments(&log.t_s, d.attitude_deg.iter().map(|a| a[k]), false),
            )
        })
        .collect();
    linear_panel(
        area,
        log,
        "Free endplane rotation from its start",
        "deg",
        &series,
        &[],
    )
}

fn momentum(area: &Area<'_>, log: &RunLog, d: &Derived) -> Drawn {
    let Some(m) = &d.momentum else {
        return message(
            area,
            "Momentum residual",
            "not audited: the report was made without the rig's mass model",
        );
    };
    let t: Vec<f64> = m.iter().map(|p| p.0).collect();
    let segs = segments(&t, m.iter().map(|p| p.1), true);
    log_panel(
        area,
        log,
        "Momentum residual of the node trajectory",
        "relative",
        &[("max(|P| / P scale, |L_c| / L scale)", VALUE, segs)],
        &[],
    )
}

fn verdicts(area: &Area<'_>, log: &RunLog) -> Drawn {
    let panels = area.split_evenly((2, 1));
    let tr = t_range(log);
    match &log.verdicts {
        None => message(
            &panels[0],
            "Supervisor verdicts",
            "not recorded in this log (no verdict column)",
        )?,
        Some(v) => {
            let (plot, side) = panels[0].split_horizontally(WIDTH - LEGEND);
            let mut chart = ChartBuilder::on(&plot)
                .caption("Supervisor verdicts", ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(110)
                .build_cartesian_2d(tr.clone(), -0.5f64..3.5f64)?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_labels(4)
                .y_label_formatter(&|y| {
                    match y.round() as i64 {
                        0 => "approved",
                        1 => "scaled",
                        2 => "held",
                        3 => "emergency stop",
                        _ => "",
                    }
                    .to_string()
                })
                .label_style(("sans-serif", 12))
                .draw()?;
            // Held and emergency stops also as vertical marks across the panel.
            let marks: Vec<f64> = log
                .t_s
                .iter()
                .zip(v)
                .filter(|(_, k)| matches!(k, Some(Verdict::Held | Verdict::EmergencyStop)))
                .map(|(&t, _)| t)
                .collect();
            chart.draw_series(marks.into_iter().map(|t| {
                PathElement::new(vec![(t, -0.5), (t, 3.5)], STOP.mix(0.25).stroke_width(1))
            }))?;
            let kinds = [
                (Verdict::Approved, SECOND, 2),
                (Verdict::Scaled, SLOW, 3),
                (Verdict::Held, RGBColor(220, 90, 0), 5),
                (Verdict::EmergencyStop, STOP, 6),
            ];
            let mut entries = Vec::new();
            for (kind, color, size) in kinds {
                let pts: Vec<(f64, f64)> = log
                    .t_s
                    .iter()
                    .zip(v)
                    .filter(|(_, k)| **k == Some(kind))
                    .map(|(&t, _)| (t, verdict_level(kind)))
                    .collect();
                let n = pts.len();
                chart.draw_series(
                    pts.into_iter()
                        .map(|p| Circle::new(p, size, color.filled())),
                )?;
                entries.push((format!("{} ({n})", kind.as_str()), color, Mark::Dot(4)));
            }
            let unreadable = v.iter().filter(|k| k.is_none()).count();
            if unreadable > 0 {
                entries.push((format!("no verdict ({unreadable})"), BLACK, Mark::Dot(1)));
            }
            side_legend(&side, &entries)?;
        }
    }
    let mut series = vec![(
        "stage (1 idle, 2 approach, 3 IK, 4 docked, 5 aborted)".to_string(),
        VALUE,
        segments(&log.t_s, log.stage.iter().map(|&s| f64::from(s)), false),
    )];
    if let Some(s) = &log.speed_scale {
        series.push((
            "controller speed scale".to_string(),
            SECOND,
            segments(&log.t_s, s.iter().copied(), false),
        ));
    }
    linear_panel(
        &panels[1],
        log,
        "Controller stage and speed scale",
        "",
        &series,
        &[],
    )
}
