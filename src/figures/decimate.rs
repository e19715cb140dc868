//! Thinning long series down to what the pixels can show.
//!
//! A simulation logs thousands of samples per state and a panel is a few hundred pixels wide;
//! drawing every sample costs time (and SVG bytes) without changing the picture. Time series keep
//! the lowest and highest sample of every pixel column, so spikes survive; curves that double
//! back (top views) keep a point only once it has moved by about half a pixel.

/// The affine map from axis space to pixels of the plotting area (y growing upwards).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PixelMap {
    /// The axis-space x at the left edge.
    pub x0: f64,
    /// The axis-space y at the bottom edge.
    pub y0: f64,
    /// Pixels per axis-space unit horizontally.
    pub sx: f64,
    /// Pixels per axis-space unit vertically.
    pub sy: f64,
}

impl PixelMap {
    /// The pixel position of an axis-space point.
    pub fn px(&self, p: (f64, f64)) -> (f64, f64) {
        ((p.0 - self.x0) * self.sx, (p.1 - self.y0) * self.sy)
    }
}

/// Thins one unbroken piece of a line: min/max per pixel column when x never decreases (time
/// series), otherwise by distance.
pub(super) fn thin_line(points: Vec<(f64, f64)>, map: &PixelMap, width_px: f64) -> Vec<(f64, f64)> {
    if (points.len() as f64) <= 2.0 * width_px {
        return points;
    }
    if points.windows(2).all(|w| w[1].0 >= w[0].0) {
        min_max_per_column(&points, map)
    } else {
        thin_by_distance(&points, map, 0.5)
    }
}

/// For every run of points in one pixel column, keeps its lowest and highest point (in their
/// order), plus the piece's first and last point so that it starts and ends where it should.
pub(super) fn min_max_per_column(points: &[(f64, f64)], map: &PixelMap) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let Some((&first, rest)) = points.split_first() else {
        return out;
    };
    out.push(first);
    let column = |p: (f64, f64)| map.px(p).0.floor();
    // (column, index of the lowest, index of the highest) of the run being collected.
    let mut run = (column(first), 0, 0);
    let emit = |out: &mut Vec<(f64, f64)>, (_, lo, hi): (f64, usize, usize)| {
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        for i in [a, b] {
            if out.last() != Some(&points[i]) {
                out.push(points[i]);
            }
        }
    };
    for (k, &p) in rest.iter().enumerate() {
        let i = k + 1;
        let c = column(p);
        if c != run.0 {
            emit(&mut out, run);
            run = (c, i, i);
        } else {
            if p.1 < points[run.1].1 {
                run.1 = i;
            }
            if p.1 > points[run.2].1 {
                run.2 = i;
            }
        }
    }
    emit(&mut out, run);
    let last = points[points.len() - 1];
    if out.last() != Some(&last) {
        out.push(last);
    }
    out
}

/// Keeps a point once it is at least `min_px` pixels (in x or in y) from the last kept one, and
/// always the last point.
pub(super) fn thin_by_distance(
    points: &[(f64, f64)],
    map: &PixelMap,
    min_px: f64,
) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let Some((&first, rest)) = points.split_first() else {
        return out;
    };
    out.push(first);
    let mut kept = map.px(first);
    for &p in rest {
        let q = map.px(p);
        if (q.0 - kept.0).abs() >= min_px || (q.1 - kept.1).abs() >= min_px {
            out.push(p);
            kept = q;
        }
    }
    let last = points[points.len() - 1];
    if out.len() > 1 && out.last() != Some(&last) {
        out.push(last);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAP: PixelMap = PixelMap {
        x0: 0.0,
        y0: 0.0,
        sx: 100.0,
        sy: 100.0,
    };

    #[test]
    fn min_max_keeps_a_spike_and_bounds_the_count() {
        // 10000 points over 100 pixel columns, a one-sample spike in the middle.
        let n = 10_000;
        let mut pts: Vec<(f64, f64)> = (0..n)
            .map(|i| (i as f64 / n as f64, (i as f64 * 0.01).sin() * 0.1))
            .collect();
        pts[5003].1 = 5.0;
        let out = thin_line(pts, &MAP, 100.0);
        assert!(out.len() <= 2 * 100 + 2, "{} points", out.len());
        assert!(out.contains(&(5003.0 / n as f64, 5.0)));
        assert!(out.windows(2).all(|w| w[1].0 >= w[0].0));
    }

    #[test]
    fn a_circle_is_thinned_by_distance() {
        let n = 20_000;
        let pts: Vec<(f64, f64)> = (0..=n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                (0.5 + 0.4 * a.cos(), 0.5 + 0.4 * a.sin())
            })
            .collect();
        let out = thin_line(pts.clone(), &MAP, 100.0);
        // The circumference is about 250 px; half-pixel steps give at most ~500 points.
        assert!(out.len() < 600, "{} points", out.len());
        assert_eq!(out.first(), pts.first());
        assert_eq!(out.last(), pts.last());
    }

    #[test]
    fn short_series_are_untouched() {
        let pts = vec![(0.0, 0.0), (0.5, 1.0), (1.0, 0.0)];
        assert_eq!(thin_line(pts.clone(), &MAP, 100.0), pts);
    }
}
