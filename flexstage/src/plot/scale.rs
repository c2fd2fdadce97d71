//! Axis ranges and tick labels, in a panel's display units: the data extent padded into a
//! range (a flat one widened so its ticks are distinct), the y range that leaves a start-up
//! transient out ([`CLIP_RATIO`]) and what it clips, the equal-aspect widening, and the
//! decimals and significant digits the labels and notes are written with.

use plotters::coord::ranged1d::{BoldPoints, Ranged};
use plotters::coord::types::RangedCoordf64;

use super::Panel;

/// Tick labels per axis (at most).
pub(crate) const N_X_LABELS: usize = 10;
pub(crate) const N_Y_LABELS: usize = 8;

/// The excluded stretch of [`Panel::y_scale_from`] is clipped only when including it would
/// make the y span more than this many times wider.
pub const CLIP_RATIO: f64 = 1.5;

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
pub(crate) fn tick_decimals(range: (f64, f64), n: usize) -> usize {
    let ticks = RangedCoordf64::from(range.0..range.1).key_points(BoldPoints(n));
    ticks
        .windows(2)
        .map(|w| decimals_for_step(w[1] - w[0]))
        .max()
        .unwrap_or(0)
}

/// `v` with `decimals` decimals; never "-0".
pub(crate) fn format_tick(v: f64, decimals: usize) -> String {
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

/// What was clipped on one panel: the extremes of the points outside the y range, and the
/// largest x at which a point lies outside it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Clipped {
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
pub(crate) fn y_range(panel: &Panel) -> ((f64, f64), Option<Clipped>) {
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

/// The padded x range of a panel's points (those with a finite y).
pub(crate) fn x_range(panel: &Panel) -> (f64, f64) {
    pad_range(extent(
        panel
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.1.is_finite())
            .map(|p| p.0),
    ))
}

/// The note for a clipped panel, e.g. "start-up transient clipped (until t = 0.0125 s):
/// peak +9871 nm".
pub(crate) fn clip_note(panel: &Panel, c: &Clipped) -> String {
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

/// The x of the farthest point above (`above`) or below the y range `yr`, if any lies there.
pub(crate) fn clipped_extreme_x(points: &[(f64, f64)], above: bool, yr: (f64, f64)) -> Option<f64> {
    points
        .iter()
        .filter(|p| p.0.is_finite() && if above { p.1 > yr.1 } else { p.1 < yr.0 })
        .max_by(|a, b| {
            let (ea, eb) = if above { (a.1, b.1) } else { (-a.1, -b.1) };
            ea.total_cmp(&eb)
        })
        .map(|&(x, _)| x)
}

/// Widens `xr` × `yr` so one unit spans as many pixels on both axes of a `plot_px` area.
pub(crate) fn equalize(
    xr: (f64, f64),
    yr: (f64, f64),
    plot_px: (f64, f64),
) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (plot_px.0.max(1.0), plot_px.1.max(1.0));
    let per_px = ((xr.1 - xr.0) / w).max((yr.1 - yr.0) / h);
    let (cx, cy) = (0.5 * (xr.0 + xr.1), 0.5 * (yr.0 + yr.1));
    (
        (cx - 0.5 * per_px * w, cx + 0.5 * per_px * w),
        (cy - 0.5 * per_px * h, cy + 0.5 * per_px * h),
    )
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
}
