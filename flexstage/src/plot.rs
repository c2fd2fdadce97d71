//! PNG figures: stacked panels of line series, drawn with plotters.
//!
//! The font is embedded (`assets/DejaVuSans.ttf`) and registered once under the family name
//! `"sans-serif"`, so plots render the same on a workstation and inside the busybox test VM.
//!
//! Every panel is laid out the same way: the title, the chart, and below the chart a strip with
//! the legend and any notes, so no legend covers a curve. Axis labels are written
//! `name [unit]` ([`Quantity`]). Points are given in the panel's display units (µm, nm, V, s,
//! …), so values are of a size a person reads; tick labels get as many decimals as the tick
//! step needs, and a flat series gets a padded range instead of a zero-width one.
//!
//! A panel may take its y range from the points at and after an x ([`Panel::y_scale_from`]),
//! so that a start-up transient does not set the scale and hide the rest of the run. If the
//! excluded stretch would widen the range by more than [`CLIP_RATIO`], it is clipped at the
//! chart's edge, marked there with a triangle, and the legend strip says what was clipped and
//! how far it went.

use std::path::Path;
use std::sync::Once;

use plotters::coord::ranged1d::{BoldPoints, Ranged};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The embedded font's bytes (DejaVu Sans, see `assets/README.md`).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the embedded font under `"sans-serif"` (idempotent).
pub fn ensure_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a fixed, known-good TTF, so this cannot fail at run time; a failure
        // would only mean text is missing from the plot, never a wrong number.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// A plotted quantity: a name and its unit, written `name [unit]` on the axis.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Quantity {
    /// Symbol or name, e.g. `t` or `x_d`.
    pub name: String,
    /// Unit with its SI prefix, e.g. `s`, `µm`, `nm`, `V`, `mrad`.
    pub unit: String,
}

impl Quantity {
    /// A quantity `name` measured in `unit`.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            unit: unit.into(),
        }
    }

    /// The axis label, `name [unit]`.
    pub fn label(&self) -> String {
        format!("{} [{}]", self.name, self.unit)
    }
}

impl From<(&str, &str)> for Quantity {
    fn from((name, unit): (&str, &str)) -> Self {
        Self::new(name, unit)
    }
}

/// How a line is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineStyle {
    /// A solid line.
    Solid,
    /// A dashed line, drawn after the solid ones so it stays visible on top of them (for
    /// references that a measured curve follows closely).
    Dashed,
}

/// One line on a panel.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points in the panel's units.
    pub points: Vec<(f64, f64)>,
    /// Solid or dashed.
    pub style: LineStyle,
}

impl Series {
    /// A solid series from a label and its points.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            style: LineStyle::Solid,
        }
    }
}

/// The y range of a panel is taken from the points with x ≥ `from_x`; see
/// [`Panel::y_scale_from`].
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleFrom {
    /// First x whose points set the y range.
    pub from_x: f64,
    /// What the excluded stretch is, for the note (e.g. `"start-up transient"`).
    pub excluded: String,
}

/// One chart of a figure.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title above the chart.
    pub title: String,
    /// The horizontal axis.
    pub x: Quantity,
    /// The vertical axis.
    pub y: Quantity,
    /// The lines; drawn in order (dashed ones last), listed in the legend below the chart.
    pub series: Vec<Series>,
    /// Same scale on both axes (for paths in a plane).
    pub equal_aspect: bool,
    /// Take the y range from the points at and after an x (not with `equal_aspect`).
    pub scale_from: Option<ScaleFrom>,
}

impl Panel {
    /// A panel with the given title and axes, and no series yet.
    pub fn new(title: impl Into<String>, x: impl Into<Quantity>, y: impl Into<Quantity>) -> Self {
        Self {
            title: title.into(),
            x: x.into(),
            y: y.into(),
            series: Vec::new(),
            equal_aspect: false,
            scale_from: None,
        }
    }

    /// Adds a solid series.
    pub fn with(mut self, label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        self.series.push(Series::new(label, points));
        self
    }

    /// Adds a dashed series (drawn on top of the solid ones).
    pub fn with_dashed(mut self, label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        self.series.push(Series {
            style: LineStyle::Dashed,
            ..Series::new(label, points)
        });
        self
    }

    /// Same scale on both axes.
    pub fn equal_aspect(mut self) -> Self {
        self.equal_aspect = true;
        self
    }

    /// Takes the y range from the points with x ≥ `from_x`, so that what comes before
    /// (`excluded`, e.g. a start-up transient) does not set the scale. Points before `from_x`
    /// are clipped only if they would widen the y span by more than [`CLIP_RATIO`]; then the
    /// chart marks where they leave it and the legend strip gives their extremes.
    pub fn y_scale_from(mut self, from_x: f64, excluded: impl Into<String>) -> Self {
        self.scale_from = Some(ScaleFrom {
            from_x,
            excluded: excluded.into(),
        });
        self
    }
}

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
/// Tick labels per axis (at most).
const N_X_LABELS: usize = 10;
const N_Y_LABELS: usize = 8;
/// Fonts.
const TITLE_FONT: u32 = 20;
const TEXT_FONT: u32 = 14;
const DESC_FONT: u32 = 15;

/// The excluded stretch of [`Panel::y_scale_from`] is clipped only when including it would
/// make the y span more than this many times wider.
pub const CLIP_RATIO: f64 = 1.5;

/// Curves that stay within this fraction of the axis spans of an earlier curve are drawn
/// dashed and named in the legend as coinciding with it (about a pixel on a 400 px axis).
const COINCIDE: f64 = 1.0 / 400.0;

/// Smallest and largest of the finite `values`, or `None`.
fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// A data extent widened into an axis range: 5 % padding on each side, and a degenerate
/// (flat) extent widened so the axis has distinct ticks. A flat extent is one whose span is at
/// most 1e-9 of its magnitude or below 1e-12 (values are in display units, where 1e-12 is far
/// below anything read off a plot). A flat extent at zero becomes [−1, 1]; a flat extent at
/// c ≠ 0 becomes c ± 0.1·|c|. No data gives [0, 1].
fn pad_range(extent: Option<(f64, f64)>) -> (f64, f64) {
    let Some((lo, hi)) = extent else {
        return (0.0, 1.0);
    };
    let span = hi - lo;
    let mag = lo.abs().max(hi.abs());
    if span <= 1e-9 * mag || span < 1e-12 {
        let c = 0.5 * (lo + hi);
        if c.abs() < 1e-12 {
            return (-1.0, 1.0);
        }
        let half = 0.1 * c.abs();
        return (c - half, c + half);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// Decimals a tick step needs: the smallest count (at most 12) that writes `step` exactly.
fn decimals_for_step(step: f64) -> usize {
    let step = step.abs();
    if !step.is_finite() || step == 0.0 {
        return 0;
    }
    (0..12)
        .find(|&d| {
            let s = step * 10f64.powi(d as i32);
            (s - s.round()).abs() <= 1e-6 * s.max(1.0)
        })
        .unwrap_or(12)
}

/// Decimals for the tick labels plotters puts on `range` with at most `n` labels.
fn tick_decimals(range: (f64, f64), n: usize) -> usize {
    let ticks = RangedCoordf64::from(range.0..range.1).key_points(BoldPoints(n));
    ticks
        .windows(2)
        .map(|w| decimals_for_step(w[1] - w[0]))
        .max()
        .unwrap_or(0)
}

/// `v` with `decimals` decimals; never "-0".
fn format_tick(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// `v` with at least `sig` significant digits (all integer digits are kept), signed.
fn format_sig(v: f64, sig: usize) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let order = v.abs().log10().floor() as i64;
    let decimals = (sig as i64 - 1 - order).max(0) as usize;
    format!("{v:+.decimals$}")
}

/// Writes the unit "um" as "µm" in free text (e.g. a plan's name in a title): every "um" that
/// is not part of a longer word ("20um", "20 um" and "um" alone, not "sum" or "umbra").
pub fn si_text(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len() + 2);
    let mut i = 0;
    while i < chars.len() {
        let is_um = chars[i] == 'u'
            && chars.get(i + 1) == Some(&'m')
            && (i == 0 || !chars[i - 1].is_alphabetic())
            && !chars.get(i + 2).is_some_and(|c| c.is_alphanumeric());
        if is_um {
            out.push_str("µm");
            i += 2;
        } else {
            out.push(chars[i]);
            i += 1;
        }
    }
    out
}

/// What was clipped on one panel: the extremes of the points outside the y range, and the
/// largest x at which a point lies outside it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Clipped {
    /// Lowest clipped value, if any lies below the range.
    below: Option<f64>,
    /// Highest clipped value, if any lies above the range.
    above: Option<f64>,
    /// Last x with a clipped point.
    until_x: f64,
}

/// The y range of a panel: padded data range, or with [`Panel::y_scale_from`] the padded range
/// of the points at and after `from_x` if the earlier ones would widen it by more than
/// [`CLIP_RATIO`]. Returns the range and what falls outside it.
fn y_range(panel: &Panel) -> ((f64, f64), Option<Clipped>) {
    let all = || panel.series.iter().flat_map(|s| s.points.iter());
    let full = extent(all().filter(|p| p.0.is_finite()).map(|p| p.1));
    let Some(sf) = panel.scale_from.as_ref().filter(|_| !panel.equal_aspect) else {
        return (pad_range(full), None);
    };
    let after = extent(all().filter(|p| p.0 >= sf.from_x).map(|p| p.1));
    let (Some(f), Some(a)) = (full, after) else {
        return (pad_range(full), None);
    };
    if f.1 - f.0 <= CLIP_RATIO * (a.1 - a.0) {
        return (pad_range(full), None);
    }
    let r = pad_range(after);
    let mut c = Clipped {
        below: None,
        above: None,
        until_x: f64::NEG_INFINITY,
    };
    for &(x, y) in all() {
        if !(x.is_finite() && y.is_finite()) {
            continue;
        }
        if y < r.0 {
            c.below = Some(c.below.map_or(y, |b: f64| b.min(y)));
        } else if y > r.1 {
            c.above = Some(c.above.map_or(y, |b: f64| b.max(y)));
        } else {
            continue;
        }
        c.until_x = c.until_x.max(x);
    }
    let clipped = (c.below.is_some() || c.above.is_some()).then_some(c);
    (r, clipped)
}

/// The note for a clipped panel, e.g. "start-up transient clipped (until t = 0.0125 s):
/// peak +9871 nm".
fn clip_note(panel: &Panel, c: &Clipped) -> String {
    let what = panel
        .scale_from
        .as_ref()
        .map_or("", |s| s.excluded.as_str());
    let u = &panel.y.unit;
    let extremes = match (c.below, c.above) {
        (Some(lo), Some(hi)) => format!(
            "extremes {} {u}, {} {u}",
            format_sig(lo, 3),
            format_sig(hi, 3)
        ),
        (Some(v), None) | (None, Some(v)) => format!("peak {} {u}", format_sig(v, 3)),
        (None, None) => String::new(),
    };
    format!(
        "{what} clipped (until {} = {} {}): {extremes}",
        panel.x.name,
        format_sig(c.until_x, 3).trim_start_matches('+'),
        panel.x.unit
    )
}

/// Splits a polyline at non-finite points and clips it to the rectangle `xr` × `yr`
/// (Liang–Barsky per segment), so nothing is drawn outside the chart.
fn clip_polyline(points: &[(f64, f64)], xr: (f64, f64), yr: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let inside = |p: (f64, f64)| p.0 >= xr.0 && p.0 <= xr.1 && p.1 >= yr.0 && p.1 <= yr.1;
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let mut prev: Option<(f64, f64)> = None;
    for p in points {
        if !finite(p) {
            if cur.len() > 1 {
                out.push(std::mem::take(&mut cur));
            }
            cur.clear();
            prev = None;
            continue;
        }
        let Some(a) = prev else {
            if inside(*p) {
                cur.push(*p);
            }
            prev = Some(*p);
            continue;
        };
        let b = *p;
        prev = Some(b);
        // Liang–Barsky: the part t ∈ [t0, t1] of a + t (b − a) inside the rectangle.
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut visible = true;
        for (pk, qk) in [
            (-dx, a.0 - xr.0),
            (dx, xr.1 - a.0),
            (-dy, a.1 - yr.0),
            (dy, yr.1 - a.1),
        ] {
            if pk == 0.0 {
                if qk < 0.0 {
                    visible = false;
                    break;
                }
            } else {
                let r = qk / pk;
                if pk < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        if !visible || t0 > t1 {
            if cur.len() > 1 {
                out.push(std::mem::take(&mut cur));
            }
            cur.clear();
            continue;
        }
        let pa = (a.0 + t0 * dx, a.1 + t0 * dy);
        let pb = (a.0 + t1 * dx, a.1 + t1 * dy);
        if t0 > 0.0 || cur.is_empty() {
            if cur.len() > 1 {
                out.push(std::mem::take(&mut cur));
            }
            cur.clear();
            cur.push(pa);
        }
        cur.push(pb);
        if t1 < 1.0 {
            out.push(std::mem::take(&mut cur));
        }
    }
    if cur.len() > 1 {
        out.push(cur);
    }
    out
}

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

/// Splits a pixel path into dashes of `on` pixels separated by gaps of `off` pixels, measured
/// along the path.
fn dashes(path: &[(i32, i32)], (on, off): (f64, f64)) -> Vec<Vec<(i32, i32)>> {
    let mut out = Vec::new();
    let mut cur: Vec<(i32, i32)> = Vec::new();
    let (mut drawing, mut left) = (true, on);
    let f = |p: (i32, i32)| (f64::from(p.0), f64::from(p.1));
    let i = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
    if let Some(&p0) = path.first() {
        cur.push(p0);
    }
    for w in path.windows(2) {
        let (mut a, b) = (f(w[0]), f(w[1]));
        loop {
            let d = (b.0 - a.0).hypot(b.1 - a.1);
            if d <= left {
                left -= d;
                if drawing {
                    cur.push(i(b));
                }
                break;
            }
            let t = left / d;
            a = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            if drawing {
                cur.push(i(a));
                if cur.len() > 1 {
                    out.push(std::mem::take(&mut cur));
                }
                cur.clear();
                left = off;
            } else {
                cur.push(i(a));
                left = on;
            }
            drawing = !drawing;
        }
    }
    if drawing && cur.len() > 1 {
        out.push(cur);
    }
    out
}

/// Whether `b` stays within `tol` (per axis) of `a`, point by point.
fn coincides(a: &[(f64, f64)], b: &[(f64, f64)], tol: (f64, f64)) -> bool {
    a.len() == b.len()
        && !a.is_empty()
        && a.iter()
            .zip(b)
            .all(|(p, q)| (p.0 - q.0).abs() <= tol.0 && (p.1 - q.1).abs() <= tol.1)
}

/// Widens `xr` × `yr` so one unit spans as many pixels on both axes of a `plot_px` area.
fn equalize(xr: (f64, f64), yr: (f64, f64), plot_px: (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (plot_px.0.max(1.0), plot_px.1.max(1.0));
    let per_px = ((xr.1 - xr.0) / w).max((yr.1 - yr.0) / h);
    let (cx, cy) = (0.5 * (xr.0 + xr.1), 0.5 * (yr.0 + yr.1));
    (
        (cx - 0.5 * per_px * w, cx + 0.5 * per_px * w),
        (cy - 0.5 * per_px * h, cy + 0.5 * per_px * h),
    )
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

/// Draws `panels` stacked vertically into a PNG of `width` × (`panel_height` · panels) pixels.
/// The error names `path`.
pub fn write_png(
    path: &Path,
    width: u32,
    panel_height: u32,
    panels: &[Panel],
) -> Result<(), PlotError> {
    draw_png(path, width, panel_height, panels)
        .map_err(|PlotError(e)| PlotError(format!("writing {}: {e}", path.display())))
}

fn draw_png(path: &Path, width: u32, panel_height: u32, panels: &[Panel]) -> Result<(), PlotError> {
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

/// The padded x range of a panel's points (those with a finite y).
fn x_range(panel: &Panel) -> (f64, f64) {
    pad_range(extent(
        panel
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.1.is_finite())
            .map(|p| p.0),
    ))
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

/// The x of the farthest point above (`above`) or below the y range `yr`, if any lies there.
fn clipped_extreme_x(points: &[(f64, f64)], above: bool, yr: (f64, f64)) -> Option<f64> {
    points
        .iter()
        .filter(|p| p.0.is_finite() && if above { p.1 > yr.1 } else { p.1 < yr.0 })
        .max_by(|a, b| {
            let (ea, eb) = if above { (a.1, b.1) } else { (-a.1, -b.1) };
            ea.total_cmp(&eb)
        })
        .map(|&(x, _)| x)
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

/// A figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("plot: {0}")]
pub struct PlotError(String);

impl PlotError {
    fn draw(e: impl std::fmt::Display) -> Self {
        Self(e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(v: &[(f64, f64)]) -> Vec<(f64, f64)> {
        v.to_vec()
    }

    #[test]
    fn flat_and_normal_ranges_are_padded() {
        assert_eq!(pad_range(None), (0.0, 1.0));
        // Flat at zero (θz of a plan without rotation, an axis with zero error).
        assert_eq!(pad_range(Some((0.0, 0.0))), (-1.0, 1.0));
        // Numerical dust around zero counts as flat.
        assert_eq!(pad_range(Some((-1e-16, 1e-16))), (-1.0, 1.0));
        // Flat at 5: ± 0.1 · 5.
        assert_eq!(pad_range(Some((5.0, 5.0))), (4.5, 5.5));
        // Otherwise 5 % of the span on each side: span 20 → ± 1.
        assert_eq!(pad_range(Some((-10.0, 10.0))), (-11.0, 11.0));
    }

    #[test]
    fn tick_decimals_follow_the_step() {
        assert_eq!(decimals_for_step(5.0), 0);
        assert_eq!(decimals_for_step(0.5), 1);
        assert_eq!(decimals_for_step(0.2), 1);
        assert_eq!(decimals_for_step(0.05), 2);
        assert_eq!(decimals_for_step(2.5), 1);
        assert_eq!(decimals_for_step(0.1 + 0.2 - 0.1), 1);
        assert_eq!(format_tick(-1e-17, 1), "0.0");
        assert_eq!(format_tick(-0.5, 1), "-0.5");
        assert_eq!(format_tick(50.0, 0), "50");
    }

    #[test]
    fn a_flat_series_gets_distinct_tick_labels() {
        // The padded range of a series that is 0 everywhere is [−1, 1]; plotters puts at most
        // 8 labels there at a step of 0.5, which needs one decimal.
        let r = pad_range(Some((0.0, 0.0)));
        let d = tick_decimals(r, N_Y_LABELS);
        assert_eq!(d, 1);
        let labels: Vec<String> = RangedCoordf64::from(r.0..r.1)
            .key_points(BoldPoints(N_Y_LABELS))
            .into_iter()
            .map(|v| format_tick(v, d))
            .collect();
        assert_eq!(labels, ["-1.0", "-0.5", "0.0", "0.5", "1.0"]);
    }

    #[test]
    fn significant_digits_keep_integer_digits() {
        assert_eq!(format_sig(9871.3, 3), "+9871");
        assert_eq!(format_sig(-4053.37, 3), "-4053");
        assert_eq!(format_sig(45.127, 3), "+45.1");
        assert_eq!(format_sig(0.012345, 3), "+0.0123");
        assert_eq!(format_sig(0.0, 3), "0");
    }

    #[test]
    fn um_is_written_as_micrometre() {
        assert_eq!(
            si_text("circle r = 20 um with rotation"),
            "circle r = 20 µm with rotation"
        );
        assert_eq!(si_text("quintic 50um"), "quintic 50µm");
        assert_eq!(si_text("sum of umbra"), "sum of umbra");
    }

    #[test]
    fn a_transient_that_would_set_the_scale_is_clipped() {
        // After x = 2 the series spans [−10, 10]; before, it reaches −50 and +100, which would
        // make the span 150 > 1.5 · 20.
        let p = Panel::new("e", ("t", "s"), ("e", "nm"))
            .with(
                "e",
                pts(&[(0.0, 100.0), (1.0, -50.0), (2.0, 10.0), (3.0, -10.0)]),
            )
            .y_scale_from(2.0, "start-up transient");
        let (r, c) = y_range(&p);
        assert_eq!(r, (-11.0, 11.0));
        let c = c.expect("clipped");
        assert_eq!(
            c,
            Clipped {
                below: Some(-50.0),
                above: Some(100.0),
                until_x: 1.0
            }
        );
        assert_eq!(
            clip_note(&p, &c),
            "start-up transient clipped (until t = 1.00 s): extremes -50.0 nm, +100 nm"
        );
    }

    #[test]
    fn a_transient_within_half_the_span_again_is_kept() {
        // Full span 30 = 1.5 · 20: nothing is clipped, the range is the padded full one.
        let p = Panel::new("v", ("t", "s"), ("v", "V"))
            .with(
                "v",
                pts(&[(0.0, 20.0), (1.0, 0.0), (2.0, 10.0), (3.0, -10.0)]),
            )
            .y_scale_from(2.0, "start-up transient");
        assert_eq!(y_range(&p), ((-11.5, 21.5), None));
    }

    #[test]
    fn polylines_are_clipped_to_the_chart() {
        let (xr, yr) = ((0.0, 1.0), (0.0, 1.0));
        // Leaves through the top.
        assert_eq!(
            clip_polyline(&pts(&[(0.5, 0.5), (0.5, 2.5)]), xr, yr),
            vec![pts(&[(0.5, 0.5), (0.5, 1.0)])]
        );
        // Crosses from outside to outside: t from 0.25 to 0.5 of the segment.
        assert_eq!(
            clip_polyline(&pts(&[(-1.0, 0.5), (3.0, 0.5)]), xr, yr),
            vec![pts(&[(0.0, 0.5), (1.0, 0.5)])]
        );
        // Out and back in: two pieces; a NaN splits too.
        assert_eq!(
            clip_polyline(
                &pts(&[
                    (0.25, 0.5),
                    (0.5, 1.5),
                    (0.75, 0.5),
                    (f64::NAN, 0.0),
                    (0.5, 0.25),
                    (0.5, 0.75)
                ]),
                xr,
                yr
            ),
            vec![
                pts(&[(0.25, 0.5), (0.375, 1.0)]),
                pts(&[(0.625, 1.0), (0.75, 0.5)]),
                pts(&[(0.5, 0.25), (0.5, 0.75)]),
            ]
        );
    }

    #[test]
    fn dashes_are_measured_along_the_path() {
        assert_eq!(
            dashes(&[(0, 0), (30, 0)], (9.0, 6.0)),
            vec![vec![(0, 0), (9, 0)], vec![(15, 0), (24, 0)]]
        );
    }

    #[test]
    fn awkward_panels_are_drawn() {
        let dir = std::env::temp_dir().join(format!("flexstage-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let t: Vec<(f64, f64)> = (0..200).map(|k| (f64::from(k) * 1e-3, 0.0)).collect();
        let panels = [
            Panel::new("flat", ("t", "s"), ("θz", "mrad"))
                .with("θz", t.clone())
                .with("same", t.clone()),
            Panel::new("empty", ("t", "s"), ("e", "nm")).with("e", vec![]),
            Panel::new("transient", ("t", "s"), ("e", "nm"))
                .with(
                    "e",
                    t.iter()
                        .map(|&(x, _)| (x, if x < 0.01 { 1e4 } else { x.sin() }))
                        .chain([(f64::NAN, 1.0)])
                        .collect(),
                )
                .y_scale_from(0.05, "start-up transient"),
            Panel::new("path", ("x", "µm"), ("y", "µm"))
                .with_dashed("point", vec![(1.0, 1.0)])
                .equal_aspect(),
        ];
        let path = dir.join("awkward.png");
        write_png(&path, 600, 300, &panels).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
