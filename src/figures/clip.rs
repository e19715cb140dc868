//! Clipping polylines to the plotted rectangle.
//!
//! Plotters maps points outside the axis ranges to pixels outside the plotting area and draws
//! them over the tick labels and neighbouring panels, so a series shown on an explicit, narrower
//! range has to be cut at the border first.

/// An axis-aligned rectangle in axis space (log10 of the value on a log axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Rect {
    /// Left edge.
    pub x0: f64,
    /// Right edge.
    pub x1: f64,
    /// Bottom edge.
    pub y0: f64,
    /// Top edge.
    pub y1: f64,
}

impl Rect {
    /// Whether `p` lies inside or on the border.
    pub fn contains(&self, p: (f64, f64)) -> bool {
        p.0 >= self.x0 && p.0 <= self.x1 && p.1 >= self.y0 && p.1 <= self.y1
    }

    /// The part `[t0, t1]` of the segment `a + t (b - a)`, `t` in `[0, 1]`, inside the
    /// rectangle (Liang-Barsky), or `None` if the segment misses it.
    fn clip_segment(&self, a: (f64, f64), b: (f64, f64)) -> Option<(f64, f64)> {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let mut t0 = 0.0_f64;
        let mut t1 = 1.0_f64;
        for (p, q) in [
            (-dx, a.0 - self.x0),
            (dx, self.x1 - a.0),
            (-dy, a.1 - self.y0),
            (dy, self.y1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        (t0 <= t1).then_some((t0, t1))
    }
}

fn lerp(a: (f64, f64), b: (f64, f64), t: f64) -> (f64, f64) {
    (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t)
}

/// Appends to `out` the pieces of the polyline `points` that lie inside `rect`, with the
/// segments that cross the border cut at it. Pieces of a single point are dropped: there is no
/// line to draw.
pub(super) fn clip_polyline(points: &[(f64, f64)], rect: &Rect, out: &mut Vec<Vec<(f64, f64)>>) {
    if points.iter().all(|&p| rect.contains(p)) {
        if points.len() > 1 {
            out.push(points.to_vec());
        }
        return;
    }
    let mut piece: Vec<(f64, f64)> = Vec::new();
    let mut flush = |piece: &mut Vec<(f64, f64)>| {
        if piece.len() > 1 {
            out.push(std::mem::take(piece));
        } else {
            piece.clear();
        }
    };
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        match rect.clip_segment(a, b) {
            None => flush(&mut piece),
            Some((t0, t1)) => {
                if piece.is_empty() || t0 > 0.0 {
                    flush(&mut piece);
                    piece.push(if t0 > 0.0 { lerp(a, b, t0) } else { a });
                }
                piece.push(if t1 < 1.0 { lerp(a, b, t1) } else { b });
                if t1 < 1.0 {
                    flush(&mut piece);
                }
            }
        }
    }
    flush(&mut piece);
}

#[cfg(test)]
mod tests {
    use super::*;

    const UNIT: Rect = Rect {
        x0: 0.0,
        x1: 1.0,
        y0: 0.0,
        y1: 1.0,
    };

    #[test]
    fn inside_polyline_is_kept_whole() {
        let mut out = Vec::new();
        let pts = [(0.1, 0.1), (0.5, 0.9), (0.9, 0.2)];
        clip_polyline(&pts, &UNIT, &mut out);
        assert_eq!(out, vec![pts.to_vec()]);
    }

    #[test]
    fn excursion_outside_splits_the_line_at_the_border() {
        let mut out = Vec::new();
        clip_polyline(&[(0.0, 0.5), (0.5, 1.5), (1.0, 0.5)], &UNIT, &mut out);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0], vec![(0.0, 0.5), (0.25, 1.0)]);
        assert_eq!(out[1], vec![(0.75, 1.0), (1.0, 0.5)]);
    }

    #[test]
    fn segment_crossing_the_whole_rectangle_is_cut_at_both_ends() {
        let mut out = Vec::new();
        clip_polyline(&[(-1.0, 0.5), (2.0, 0.5)], &UNIT, &mut out);
        assert_eq!(out, vec![vec![(0.0, 0.5), (1.0, 0.5)]]);
    }

    #[test]
    fn missing_polyline_gives_nothing() {
        let mut out = Vec::new();
        clip_polyline(&[(2.0, 2.0), (3.0, 2.0)], &UNIT, &mut out);
        assert!(out.is_empty());
    }
}
