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
//!
//! Here: the figure as data ([`Panel`], its [`Series`], their [`Quantity`]s), the font and
//! [`write_png`]. The axis ranges, the clipped y range and the tick labels are in `scale.rs`,
//! the clipping and dashing of polylines in `polyline.rs`, the drawing with plotters (layout,
//! curves, clip marks, legend strip) in `render.rs`.

mod polyline;
mod render;
mod scale;

use std::path::Path;
use std::sync::Once;

use plotters::style::FontStyle;

pub use scale::CLIP_RATIO;

/// The embedded font's bytes (DejaVu Sans, see `assets/README.md`).
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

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

/// Draws `panels` stacked vertically into a PNG of `width` × (`panel_height` · panels) pixels.
/// The error names `path`.
pub fn write_png(
    path: &Path,
    width: u32,
    panel_height: u32,
    panels: &[Panel],
) -> Result<(), PlotError> {
    render::draw_png(path, width, panel_height, panels)
        .map_err(|PlotError(e)| PlotError(format!("writing {}: {e}", path.display())))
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
