//! The drawing, with plotters: a PNG of stacked panels, each with its title, its chart (the
//! mesh, the curves stroked 2 px wide, solid or dashed, and the clip marks) and the legend
//! strip below the chart. The layout's sizes, in pixels, are the constants here.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::polyline::{clip_polyline, coincides, dashes};
use super::scale::{
    Clipped, N_X_LABELS, N_Y_LABELS, clip_note, clipped_extreme_x, equalize, format_tick,
    tick_decimals, x_range, y_range,
};
use super::{LineStyle, Panel, PlotError, ensure_font};

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Layout of a panel, pixels.
const MARGIN: u32 = 12;
/// Below the x labels, above the legend strip.
const MARGIN_BOTTOM: u32 = 2;
const X_LABELS: u32 = 42;
const Y_LABELS: u32 = 84;
/// One row of the legend strip below the chart.
const LEGEND_ROW: u32 = 22;
/// Length of the line sample in a legend entry, and the gaps around it.
const LEGEND_SAMPLE: i32 = 28;
const LEGEND_GAP: i32 = 8;
const LEGEND_ITEM_GAP: i32 = 28;
/// Fonts.
const TITLE_FONT: u32 = 20;
const TEXT_FONT: u32 = 14;
const DESC_FONT: u32 = 15;

/// Curves that stay within this fraction of the axis spans of an earlier curve are drawn
/// dashed and named in the legend as coinciding with it (about a pixel on a 400 px axis).
const COINCIDE: f64 = 1.0 / 400.0;

/// Dash and gap lengths of a dashed line, pixels.
const DASH: (f64, f64) = (9.0, 6.0);

/// Strokes a pixel path 2 px wide: a 2 × 2 brush moved along each segment (Bresenham). No
/// joins are computed, so sharp turns cannot throw spikes, and every segment, however short,
/// is drawn at full strength. (Plotters' own wide lines are polygons with mitred joins that
/// throw long spikes at the sharp turns of a noisy or clipped curve; its 1 px lines are
/// antialiased and fade on the short segments of a dense curve.)
fn stroke(area: &Area<'_>, path: &[(i32, i32)], color: RGBColor) -> Result<(), PlotError> {
    let dot = |x: i32, y: i32| -> Result<(), PlotError> {
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            area.draw_pixel((x + dx, y + dy), &color)
                .map_err(PlotError::draw)?;
        }
        Ok(())
    };
    if let [p] = path {
        return dot(p.0, p.1);
    }
    for w in path.windows(2) {
        let ((mut x, mut y), (x1, y1)) = (w[0], w[1]);
        let (dx, dy) = ((x1 - x).abs(), -(y1 - y).abs());
        let (sx, sy) = ((x1 - x).signum(), (y1 - y).signum());
        let mut err = dx + dy;
        loop {
            dot(x, y)?;
            if x == x1 && y == y1 {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }
    Ok(())
}

/// One entry of the legend strip.
struct LegendEntry {
    text: String,
    mark: Mark,
}

enum Mark {
    Line(RGBColor, LineStyle),
    Clip,
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// Places `entries` in rows no wider than `width`, starting at `x0`; returns (x, row) per entry.
fn legend_layout(
    area: &Area<'_>,
    entries: &[LegendEntry],
    x0: i32,
    width: i32,
) -> Result<Vec<(i32, u32)>, PlotError> {
    let font = ("sans-serif", TEXT_FONT).into_text_style(area);
    let mut at = Vec::with_capacity(entries.len());
    let (mut x, mut row) = (x0, 0u32);
    for e in entries {
        let (tw, _) = area
            .estimate_text_size(&e.text, &font)
            .map_err(PlotError::draw)?;
        let w = LEGEND_SAMPLE + LEGEND_GAP + tw as i32;
        // A clip note always starts a row of its own.
        let new_row = x > x0 && (x + w > width || matches!(e.mark, Mark::Clip));
        if new_row {
            x = x0;
            row += 1;
        }
        at.push((x, row));
        x += w + LEGEND_ITEM_GAP;
    }
    Ok(at)
}

pub(crate) fn draw_png(
    path: &Path,
    width: u32,
    panel_height: u32,
    panels: &[Panel],
) -> Result<(), PlotError> {
    ensure_font();
    let rows = panels.len().max(1);
    let height = panel_height * u32::try_from(rows).unwrap_or(1);
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE).map_err(PlotError::draw)?;
    for (area, panel) in root.split_evenly((rows, 1)).iter().zip(panels) {
        draw_panel(area, panel)?;
    }
    root.present().map_err(PlotError::draw)?;
    Ok(())
}

/// The chart of a panel, in the panel's display units.
type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws one panel: the title, the chart with its mesh, the curves and any clip marks, and the
/// legend strip below the chart.
fn draw_panel(area: &Area<'_>, panel: &Panel) -> Result<(), PlotError> {
    let body = area
        .titled(&panel.title, ("sans-serif", TITLE_FONT))
        .map_err(PlotError::draw)?;
    let (bw, bh) = body.dim_in_pixel();

    // Ranges before the equal-aspect widening (which needs the chart's size in pixels).
    let xr0 = x_range(panel);
    let (yr0, clipped) = y_range(panel);
    let legend = Legend::for_panel(panel, xr0, yr0, clipped.as_ref());
    let left = (MARGIN + Y_LABELS) as i32;
    let layout = legend_layout(&body, &legend.entries, left, bw as i32 - MARGIN as i32)?;
    let legend_rows = layout.last().map_or(0, |&(_, r)| r + 1);
    let legend_h = legend_rows * LEGEND_ROW + if legend_rows > 0 { 4 } else { 0 };
    let (chart_area, legend_area) = body.split_vertically(bh.saturating_sub(legend_h));

    let (xr, yr) = if panel.equal_aspect {
        // Building a chart draws nothing; this one only measures the plotting area.
        let (pw, ph) = build_chart(&chart_area, xr0, yr0)?
            .plotting_area()
            .dim_in_pixel();
        equalize(xr0, yr0, (f64::from(pw), f64::from(ph)))
    } else {
        (xr0, yr0)
    };
    let mut chart = build_chart(&chart_area, xr, yr)?;
    draw_mesh(&mut chart, panel, xr, yr)?;

    // Lines are mapped to pixels here and drawn by [`stroke`].
    let plot = chart.plotting_area().strip_coord_spec();
    let base = chart.plotting_area().get_base_pixel();
    let to_px = |p: (f64, f64)| {
        let q = chart.backend_coord(&p);
        (q.0 - base.0, q.1 - base.1)
    };
    // Solid lines first, dashed on top.
    let styles = &legend.styles;
    let order = (0..panel.series.len())
        .filter(|&i| styles[i] == LineStyle::Solid)
        .chain((0..panel.series.len()).filter(|&i| styles[i] == LineStyle::Dashed));
    for i in order {
        let curve = Curve {
            points: &panel.series[i].points,
            color: PALETTE[i % PALETTE.len()],
            style: styles[i],
        };
        curve.draw(&plot, &to_px, xr, yr)?;
    }
    if clipped.is_some() {
        draw_clip_marks(&plot, panel, xr, yr)?;
    }
    draw_legend(&legend_area, &legend.entries, &layout)
}

/// A chart over `xr` × `yr` in `area`, with the panel layout's margins and label areas.
fn build_chart<'a, 'b>(
    area: &'a Area<'b>,
    xr: (f64, f64),
    yr: (f64, f64),
) -> Result<Chart<'a, 'b>, PlotError> {
    ChartBuilder::on(area)
        .margin(MARGIN)
        .margin_bottom(MARGIN_BOTTOM)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(PlotError::draw)
}

/// The grid, the tick labels (as many decimals as the step needs) and the axis labels.
fn draw_mesh(
    chart: &mut Chart<'_, '_>,
    panel: &Panel,
    xr: (f64, f64),
    yr: (f64, f64),
) -> Result<(), PlotError> {
    let (xd, yd) = (tick_decimals(xr, N_X_LABELS), tick_decimals(yr, N_Y_LABELS));
    let x_fmt = move |v: &f64| format_tick(*v, xd);
    let y_fmt = move |v: &f64| format_tick(*v, yd);
    let (x_desc, y_desc) = (panel.x.label(), panel.y.label());
    chart
        .configure_mesh()
        .x_labels(N_X_LABELS)
        .y_labels(N_Y_LABELS)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .max_light_lines(4)
        .bold_line_style(RGBColor(200, 200, 200))
        .light_line_style(RGBColor(236, 236, 236))
        .x_desc(x_desc.as_str())
        .y_desc(y_desc.as_str())
        .label_style(("sans-serif", TEXT_FONT))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .draw()
        .map_err(PlotError::draw)
}

/// A panel's legend entries, and the style each curve is drawn in: a curve that coincides with
/// an earlier one is drawn dashed, and its entry says so.
struct Legend {
    entries: Vec<LegendEntry>,
    /// One per series of the panel.
    styles: Vec<LineStyle>,
}

impl Legend {
    /// The legend of `panel` with the ranges `xr` × `yr` (which set the coincidence tolerance,
    /// [`COINCIDE`]), and the clip note last.
    fn for_panel(panel: &Panel, xr: (f64, f64), yr: (f64, f64), clipped: Option<&Clipped>) -> Self {
        let tol = (COINCIDE * (xr.1 - xr.0), COINCIDE * (yr.1 - yr.0));
        let mut styles: Vec<LineStyle> = panel.series.iter().map(|s| s.style).collect();
        let mut entries: Vec<LegendEntry> = Vec::with_capacity(panel.series.len() + 1);
        for (j, s) in panel.series.iter().enumerate() {
            let same = (0..j).find(|&i| coincides(&panel.series[i].points, &s.points, tol));
            let text = match same {
                Some(i) => {
                    styles[j] = LineStyle::Dashed;
                    format!("{} (coincides with {})", s.label, panel.series[i].label)
                }
                None => s.label.clone(),
            };
            entries.push(LegendEntry {
                text,
                mark: Mark::Line(PALETTE[j % PALETTE.len()], styles[j]),
            });
        }
        if let Some(c) = clipped {
            entries.push(LegendEntry {
                text: clip_note(panel, c),
                mark: Mark::Clip,
            });
        }
        Self { entries, styles }
    }
}

/// One series as it is drawn.
struct Curve<'a> {
    points: &'a [(f64, f64)],
    color: RGBColor,
    style: LineStyle,
}

impl Curve<'_> {
    /// Draws the curve clipped to `xr` × `yr` into `plot`, mapping points to its pixels with
    /// `to_px`; a single point is drawn as a dot.
    fn draw(
        &self,
        plot: &Area<'_>,
        to_px: &impl Fn((f64, f64)) -> (i32, i32),
        xr: (f64, f64),
        yr: (f64, f64),
    ) -> Result<(), PlotError> {
        let pieces = clip_polyline(self.points, xr, yr);
        if let ([], [p]) = (pieces.as_slice(), self.points) {
            // A single point is a dot.
            if p.0.is_finite() && p.1.is_finite() {
                let (x, y) = to_px(*p);
                stroke(
                    plot,
                    &[
                        (x - 1, y - 1),
                        (x + 1, y - 1),
                        (x + 1, y + 1),
                        (x - 1, y + 1),
                        (x - 1, y - 1),
                    ],
                    self.color,
                )?;
            }
        }
        for piece in pieces {
            let mut path: Vec<(i32, i32)> = Vec::with_capacity(piece.len().min(4096));
            for p in piece {
                let q = to_px(p);
                if path.last() != Some(&q) {
                    path.push(q);
                }
            }
            draw_path(plot, &path, self.color, self.style)?;
        }
        Ok(())
    }
}

/// Strokes a pixel path solid or dashed.
fn draw_path(
    area: &Area<'_>,
    path: &[(i32, i32)],
    color: RGBColor,
    style: LineStyle,
) -> Result<(), PlotError> {
    match style {
        LineStyle::Solid => stroke(area, path, color),
        LineStyle::Dashed => {
            for dash in dashes(path, DASH) {
                stroke(area, &dash, color)?;
            }
            Ok(())
        }
    }
}

/// Clip marks: a triangle at the chart's edge above/below each clipped excursion's extreme.
fn draw_clip_marks(
    plot: &Area<'_>,
    panel: &Panel,
    xr: (f64, f64),
    yr: (f64, f64),
) -> Result<(), PlotError> {
    let (pw, ph) = plot.dim_in_pixel();
    let (pw, ph) = (pw as i32, ph as i32);
    let to_px = |x: f64| (((x - xr.0) / (xr.1 - xr.0)) * f64::from(pw)).round() as i32;
    for (i, s) in panel.series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        for (above, side) in [(true, 0), (false, ph - 1)] {
            if let Some(x) = clipped_extreme_x(&s.points, above, yr) {
                let cx = to_px(x).clamp(6, pw - 7);
                let dir = if above { 1 } else { -1 };
                let tri = vec![
                    (cx, side),
                    (cx - 6, side + dir * 10),
                    (cx + 6, side + dir * 10),
                ];
                plot.draw(&Polygon::new(tri, color.filled()))
                    .map_err(PlotError::draw)?;
            }
        }
    }
    Ok(())
}

/// The legend strip: each entry's mark and text at its place in `layout` (x, row).
fn draw_legend(
    area: &Area<'_>,
    entries: &[LegendEntry],
    layout: &[(i32, u32)],
) -> Result<(), PlotError> {
    let font = ("sans-serif", TEXT_FONT).into_text_style(area);
    for (e, &(x, row)) in entries.iter().zip(layout) {
        let yc = (row * LEGEND_ROW + LEGEND_ROW / 2) as i32;
        draw_legend_mark(area, &e.mark, x, yc)?;
        area.draw(&Text::new(
            e.text.as_str(),
            (x + LEGEND_SAMPLE + LEGEND_GAP, yc),
            font.pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(PlotError::draw)?;
    }
    Ok(())
}

/// A legend entry's mark at (`x`, `yc`): a line sample, or for a clip note two triangles.
fn draw_legend_mark(area: &Area<'_>, mark: &Mark, x: i32, yc: i32) -> Result<(), PlotError> {
    match *mark {
        Mark::Line(color, style) => {
            draw_path(area, &[(x, yc), (x + LEGEND_SAMPLE, yc)], color, style)
        }
        Mark::Clip => {
            let m = x + LEGEND_SAMPLE / 2;
            let grey = RGBColor(90, 90, 90).filled();
            area.draw(&Polygon::new(
                vec![(m - 10, yc + 4), (m - 4, yc - 6), (m + 2, yc + 4)],
                grey,
            ))
            .and_then(|()| {
                area.draw(&Polygon::new(
                    vec![(m + 4, yc - 4), (m + 10, yc + 6), (m + 16, yc - 4)],
                    grey,
                ))
            })
            .map_err(PlotError::draw)
        }
    }
}
