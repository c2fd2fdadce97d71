//! PNG figures: stacked panels of line series, drawn with plotters.
//!
//! The font is embedded (`assets/DejaVuSans.ttf`) and registered once under the family name
//! `"sans-serif"`, so plots render the same on a workstation and inside the busybox test VM.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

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

/// One line on a panel.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points in the panel's units.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from a label and its points.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
        }
    }
}

/// One chart of a figure.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title above the chart.
    pub title: String,
    /// Label of the horizontal axis (with unit).
    pub x_label: String,
    /// Label of the vertical axis (with unit).
    pub y_label: String,
    /// The lines; drawn in order, with a legend.
    pub series: Vec<Series>,
    /// Same scale on both axes (for paths in a plane).
    pub equal_aspect: bool,
}

impl Panel {
    /// A panel with the given title and axis labels, and no series yet.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            equal_aspect: false,
        }
    }

    /// Adds a series.
    pub fn with(mut self, label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        self.series.push(Series::new(label, points));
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
const MARGIN: f64 = 12.0;
const X_LABELS: f64 = 40.0;
const Y_LABELS: f64 = 80.0;
/// Height of a 20-pixel caption with its gap.
const CAPTION: f64 = 30.0;

/// Data range of all series, padded by 5 % (and widened when flat). With `equal_aspect` the
/// ranges are widened so one data unit spans as many pixels on both axes of a plotting area of
/// `plot_px` (width, height) pixels.
fn range(panel: &Panel, plot_px: (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let mut xr = (f64::INFINITY, f64::NEG_INFINITY);
    let mut yr = (f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in panel.series.iter().flat_map(|s| s.points.iter()) {
        if x.is_finite() && y.is_finite() {
            xr = (xr.0.min(*x), xr.1.max(*x));
            yr = (yr.0.min(*y), yr.1.max(*y));
        }
    }
    let pad = |(lo, hi): (f64, f64)| {
        if !lo.is_finite() {
            return (0.0, 1.0);
        }
        let span = hi - lo;
        let span = if span > 0.0 {
            span
        } else {
            lo.abs().max(1e-12)
        };
        (lo - 0.05 * span, hi + 0.05 * span)
    };
    let (mut xr, mut yr) = (pad(xr), pad(yr));
    if panel.equal_aspect {
        let (w, h) = (plot_px.0.max(1.0), plot_px.1.max(1.0));
        let per_px = ((xr.1 - xr.0) / w).max((yr.1 - yr.0) / h);
        let (cx, cy) = (0.5 * (xr.0 + xr.1), 0.5 * (yr.0 + yr.1));
        xr = (cx - 0.5 * per_px * w, cx + 0.5 * per_px * w);
        yr = (cy - 0.5 * per_px * h, cy + 0.5 * per_px * h);
    }
    (xr, yr)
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
        let (aw, ah) = area.dim_in_pixel();
        // Plotting area: less the margins, the y-label column, the x-label row and the caption.
        let plot_px = (
            f64::from(aw) - 2.0 * MARGIN - Y_LABELS,
            f64::from(ah) - 2.0 * MARGIN - X_LABELS - CAPTION,
        );
        let ((x0, x1), (y0, y1)) = range(panel, plot_px);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 20))
            .margin(MARGIN as u32)
            .x_label_area_size(X_LABELS as u32)
            .y_label_area_size(Y_LABELS as u32)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(PlotError::draw)?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(PlotError::draw)?;
        for (i, s) in panel.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    color.stroke_width(2),
                ))
                .map_err(PlotError::draw)?
                .label(s.label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(PlotError::draw)?;
    }
    root.present().map_err(PlotError::draw)?;
    Ok(())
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
