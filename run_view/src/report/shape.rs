//! The truss at one moment, drawn from the node columns: front (x-z), side (y-z), top (x-y)
//! and an isometric view, all four at the same scale (metres per pixel) and with the same
//! extent for every moment, so the figures compare side by side.

use super::analysis::{Derived, Moment};
use crate::log::RunLog;
use crate::RunContext;
use plotters::prelude::*;

/// Actuators (active battens).
pub const ACTIVE: RGBColor = RGBColor(230, 120, 20);
/// Passive battens.
pub const PASSIVE: RGBColor = RGBColor(40, 90, 200);
/// Diagonals.
pub const DIAGONAL: RGBColor = RGBColor(150, 150, 150);
/// The free endplane's fill.
pub const FREE_END: RGBColor = RGBColor(60, 170, 60);
/// The docking plane's fill.
pub const DOCKING: RGBColor = RGBColor(40, 140, 230);
/// The obstacle.
pub const OBSTACLE: RGBColor = RGBColor(200, 40, 40);

/// A view: how a point in metres lands on the panel's two axes.
#[derive(Clone, Copy, Debug)]
enum View {
    Front,
    Side,
    Top,
    Iso,
}

impl View {
    fn title(self) -> &'static str {
        match self {
            View::Front => "front (x-z)",
            View::Side => "side (y-z)",
            View::Top => "top (x-y)",
            View::Iso => "isometric",
        }
    }

    fn axes(self) -> (&'static str, &'static str) {
        match self {
            View::Front => ("x (m)", "z (m)"),
            View::Side => ("y (m)", "z (m)"),
            View::Top => ("x (m)", "y (m)"),
            View::Iso => ("(x - y)/√2 (m)", "(2z - x - y)/√6 (m)"),
        }
    }

    fn project(self, p: [f64; 3]) -> (f64, f64) {
        match self {
            View::Front => (p[0], p[2]),
            View::Side => (p[1], p[2]),
            View::Top => (p[0], p[1]),
            View::Iso => (
                (p[0] - p[1]) / 2f64.sqrt(),
                (2.0 * p[2] - p[0] - p[1]) / 6f64.sqrt(),
            ),
        }
    }
}

/// Every member of the truss as node index pairs, by kind.
pub struct Members {
    /// Actuators: the edges of the active planes.
    pub active: Vec<(usize, usize)>,
    /// The edges of the passive planes.
    pub passive: Vec<(usize, usize)>,
    /// The diagonals (12 per bay).
    pub diagonal: Vec<(usize, usize)>,
}

/// The members of an N-bay truss (docs/model.md): actuator j of bay k joins active nodes j and
/// j+1; active node j joins nodes j and j+1 of the passive planes below and above it.
pub fn members(bays: usize) -> Members {
    let node = |p: usize, j: usize| 3 * p + j % 3;
    let mut m = Members {
        active: Vec::new(),
        passive: Vec::new(),
        diagonal: Vec::new(),
    };
    for p in 0..=2 * bays {
        for j in 0..3 {
            let edge = (node(p, j), node(p, j + 1));
            if p % 2 == 1 {
                m.active.push(edge);
            } else {
                m.passive.push(edge);
            }
        }
    }
    for k in 1..=bays {
        let a = 2 * k - 1;
        for j in 0..3 {
            for q in [a - 1, a + 1] {
                m.diagonal.push((node(a, j), node(q, j)));
                m.diagonal.push((node(a, j), node(q, j + 1)));
            }
        }
    }
    m
}

const PANEL: u32 = 440;
const PANEL_TITLE: u32 = 28;
const HEADER: u32 = 84;

/// Draws one moment; returns the SVG text.
pub fn draw(
    log: &RunLog,
    ctx: &RunContext,
    derived: &Derived,
    moment: &Moment,
) -> Result<String, String> {
    let mut svg = String::new();
    {
        let size = (2 * PANEL, HEADER + 2 * (PANEL + PANEL_TITLE));
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_into(&root, log, ctx, derived, moment).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

fn draw_into(
    root: &Area<'_>,
    log: &RunLog,
    ctx: &RunContext,
    derived: &Derived,
    moment: &Moment,
) -> Result<(), Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let (header, body) = root.split_vertically(HEADER);
    let row = moment.row;
    header.draw_text(
        &format!(
            "{}: t = {:.1} s, {}",
            capitalise(&moment.label),
            log.t_s[row],
            moment.stage
        ),
        &("sans-serif", 22).into_font().color(&BLACK),
        (12, 8),
    )?;
    header.draw_text(
        &format!(
            "docking error {:.2} mm, {:.3} deg; free endplane turned {:.3} deg from its start",
            log.pos_err_m[row] * 1e3,
            log.angle_err_rad[row].to_degrees(),
            derived.attitude_deg[row][3]
        ),
        &("sans-serif", 15).into_font().color(&BLACK),
        (12, 34),
    )?;
    legend(&header, !ctx.obstacles.is_empty())?;
    let panels = body.split_evenly((2, 2));
    let views = [View::Front, View::Side, View::Top, View::Iso];
    for (area, view) in panels.iter().zip(views) {
        draw_view(area, view, log, ctx, derived, row)?;
    }
    Ok(())
}

/// One row of legend under the heading, so no legend covers a view.
fn legend(area: &Area<'_>, obstacle: bool) -> Result<(), Box<dyn std::error::Error>> {
    let y = 70;
    let font = ("sans-serif", 13).into_font().color(&BLACK);
    let mut x = 12;
    let mut entry = |text: &str,
                     draw: &dyn Fn(i32) -> Result<(), Box<dyn std::error::Error>>|
     -> Result<(), Box<dyn std::error::Error>> {
        draw(x)?;
        area.draw_text(text, &font, (x + 24, y - 7))?;
        x += 34 + (text.len() as i32) * 6;
        Ok(())
    };
    let line = |c: RGBColor, w: u32| {
        move |x: i32| -> Result<(), Box<dyn std::error::Error>> {
            area.draw(&PathElement::new(
                vec![(x, y), (x + 18, y)],
                c.stroke_width(w),
            ))?;
            Ok(())
        }
    };
    let fill = |c: RGBColor| {
        move |x: i32| -> Result<(), Box<dyn std::error::Error>> {
            area.draw(&Rectangle::new(
                [(x, y - 6), (x + 18, y + 6)],
                c.mix(0.35).filled(),
            ))?;
            Ok(())
        }
    };
    entry("actuator (active plane)", &line(ACTIVE, 4))?;
    entry("passive batten", &line(PASSIVE, 2))?;
    entry("diagonal", &line(DIAGONAL, 1))?;
    entry("free endplane", &fill(FREE_END))?;
    entry("docking plane", &fill(DOCKING))?;
    entry("port, approach axis", &|x| {
        area.draw(&PathElement::new(
            vec![(x + 4, y - 5), (x + 14, y + 5)],
            BLACK.stroke_width(2),
        ))?;
        area.draw(&PathElement::new(
            vec![(x + 4, y + 5), (x + 14, y - 5)],
            BLACK.stroke_width(2),
        ))?;
        Ok(())
    })?;
    if obstacle {
        entry("obstacle", &|x| {
            area.draw(&Circle::new((x + 9, y), 6, OBSTACLE.mix(0.45).filled()))?;
            Ok(())
        })?;
    }
    Ok(())
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}

/// The square extent (centre, half side) of a view covering everything drawn in any row.
fn extent(view: View, derived: &Derived) -> ((f64, f64), f64) {
    let (lo, hi) = derived.bounds;
    let mut u = (f64::INFINITY, f64::NEG_INFINITY);
    let mut v = (f64::INFINITY, f64::NEG_INFINITY);
    for x in [lo[0], hi[0]] {
        for y in [lo[1], hi[1]] {
            for z in [lo[2], hi[2]] {
                let (a, b) = view.project([x, y, z]);
                u = (u.0.min(a), u.1.max(a));
                v = (v.0.min(b), v.1.max(b));
            }
        }
    }
    // One scale for every view: the half side covers the largest extent of the box in any
    // view (its diagonal bounds every projection).
    let d = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let diag = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let half = (diag / 2.0 * 1.04).max(0.1);
    (((u.0 + u.1) / 2.0, (v.0 + v.1) / 2.0), half)
}

fn draw_view(
    area: &Area<'_>,
    view: View,
    log: &RunLog,
    ctx: &RunContext,
    derived: &Derived,
    row: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let (title, plot) = area.split_vertically(PANEL_TITLE);
    title.draw_text(
        view.title(),
        &("sans-serif", 17).into_font().color(&BLACK),
        (50, 6),
    )?;
    let ((cu, cv), half) = extent(view, derived);
    // Equal margins and label areas on both axes of a square panel: a square plot, so one
    // metre is as long across as up.
    let mut chart = ChartBuilder::on(&plot)
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(36)
        .build_cartesian_2d(cu - half..cu + half, cv - half..cv + half)?;
    let (xd, yd) = view.axes();
    chart
        .configure_mesh()
        .x_desc(xd)
        .y_desc(yd)
        .x_labels(6)
        .y_labels(6)
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .label_style(("sans-serif", 12))
        .draw()?;
    let nodes = &log.nodes_m[row];
    let at = |i: usize| -> (f64, f64) {
        nodes
            .get(i)
            .map(|&p| view.project(p))
            .unwrap_or((f64::NAN, f64::NAN))
    };
    let m = members(log.bays);
    // Free endplane and docking plane as filled triangles under the members.
    let planes = [(0, FREE_END), (2 * log.bays, DOCKING)];
    for (p, color) in planes {
        let tri: Vec<(f64, f64)> = (0..3).map(|j| at(3 * p + j)).collect();
        chart.draw_series(std::iter::once(Polygon::new(tri, color.mix(0.35).filled())))?;
    }
    let line =
        |(a, b): (usize, usize), style: ShapeStyle| PathElement::new(vec![at(a), at(b)], style);
    chart
        .draw_series(
            m.diagonal
                .iter()
                .map(|&e| line(e, DIAGONAL.stroke_width(1))),
        )?
        .label("diagonal")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], DIAGONAL.stroke_width(1)));
    chart
        .draw_series(m.passive.iter().map(|&e| line(e, PASSIVE.stroke_width(2))))?
        .label("passive plane batten")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], PASSIVE.stroke_width(2)));
    chart
        .draw_series(m.active.iter().map(|&e| line(e, ACTIVE.stroke_width(4))))?
        .label("actuator (active plane)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], ACTIVE.stroke_width(4)));
    // Plane labels next to the two end planes' centroids.
    for (p, text) in [(0, "free endplane"), (2 * log.bays, "docking plane")] {
        let c = super::analysis::centroid(log.plane(row, p));
        let (u, v) = view.project(c);
        chart.draw_series(std::iter::once(Text::new(
            text.to_string(),
            (u + 0.04 * half, v),
            ("sans-serif", 12).into_font().color(&BLACK),
        )))?;
    }
    // Pixels per metre, for the obstacle's radius and the scale bar.
    let (w, _) = chart.plotting_area().dim_in_pixel();
    let px_per_m = f64::from(w) / (2.0 * half);
    for s in &ctx.obstacles {
        let r = (s.radius_m * px_per_m).round().max(2.0) as i32;
        chart
            .draw_series(std::iter::once(Circle::new(
                view.project(s.centre_m),
                r,
                OBSTACLE.mix(0.45).filled(),
            )))?
            .label("obstacle")
            .legend(|(x, y)| Circle::new((x + 9, y), 5, OBSTACLE.mix(0.45).filled()));
    }
    if let Some((c, axis)) = log.port {
        let (u, v) = view.project(c);
        let tail = view.project([
            c[0] - 0.25 * axis[0],
            c[1] - 0.25 * axis[1],
            c[2] - 0.25 * axis[2],
        ]);
        let d = 0.025 * half;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(u - d, v - d), (u + d, v + d)],
                BLACK.stroke_width(2),
            )))?
            .label("docking port, approach axis")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
        chart.draw_series([
            PathElement::new(vec![(u - d, v + d), (u + d, v - d)], BLACK.stroke_width(2)),
            PathElement::new(vec![tail, (u, v)], BLACK.stroke_width(1)),
        ])?;
        chart.draw_series(std::iter::once(Text::new(
            "port".to_string(),
            (u - 0.11 * half, v + 0.05 * half),
            ("sans-serif", 12).into_font().color(&BLACK),
        )))?;
    }
    // A one-metre scale bar in the lower left corner (10 cm on a view too small for it).
    let (x0, y0) = (cu - 0.92 * half, cv - 0.9 * half);
    let (bar, bar_text) = if half > 0.65 {
        (1.0, "1 m")
    } else {
        (0.1, "10 cm")
    };
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(x0, y0), (x0 + bar, y0)],
        BLACK.stroke_width(3),
    )))?;
    chart.draw_series(std::iter::once(Text::new(
        bar_text.to_string(),
        (x0 + 0.4 * bar, y0 + 0.08 * half),
        ("sans-serif", 12).into_font().color(&BLACK),
    )))?;
    Ok(())
}
