//! Polylines as numbers: a series clipped to the chart's rectangle (Liang–Barsky, split at
//! non-finite points), a pixel path cut into dashes measured along it, and whether one series
//! coincides with another within a tolerance.

/// Splits a polyline at non-finite points and clips it to the rectangle `xr` × `yr`
/// (Liang–Barsky per segment), so nothing is drawn outside the chart.
pub(crate) fn clip_polyline(
    points: &[(f64, f64)],
    xr: (f64, f64),
    yr: (f64, f64),
) -> Vec<Vec<(f64, f64)>> {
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

/// Splits a pixel path into dashes of `on` pixels separated by gaps of `off` pixels, measured
/// along the path.
pub(crate) fn dashes(path: &[(i32, i32)], (on, off): (f64, f64)) -> Vec<Vec<(i32, i32)>> {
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
pub(crate) fn coincides(a: &[(f64, f64)], b: &[(f64, f64)], tol: (f64, f64)) -> bool {
    a.len() == b.len()
        && !a.is_empty()
        && a.iter()
            .zip(b)
            .all(|(p, q)| (p.0 - q.0).abs() <= tol.0 && (p.1 - q.1).abs() <= tol.1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(v: &[(f64, f64)]) -> Vec<(f64, f64)> {
        v.to_vec()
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
}
