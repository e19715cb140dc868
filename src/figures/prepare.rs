//! From a [`Figure`] to what gets drawn: validation, axis ranges, and each series cut into
//! finite, clipped, thinned pieces.
//!
//! All of this works in *axis space*: the value on a linear axis, its log10 on a log axis. There
//! fitting, clipping and thinning are plain affine geometry; values go back to data space only
//! when handed to plotters.

use super::clip::{Rect, clip_polyline};
use super::decimate::{PixelMap, thin_by_distance, thin_line};
use super::{Axis, Figure, FigureError, Panel, Scale, Series, Style};

/// Unbroken polylines (or one set of marker positions) in axis space.
pub(super) type Pieces = Vec<Vec<(f64, f64)>>;

/// Markers closer than this (in pixels) to the last one drawn would only overdraw it.
const MARKER_SPACING_PX: f64 = 2.0;

/// A value's position in axis space, NaN where the axis cannot show it (non-finite, or not
/// positive on a log axis).
pub(super) fn to_axis(v: f64, scale: Scale) -> f64 {
    match scale {
        Scale::Linear if v.is_finite() => v,
        Scale::Log10 if v.is_finite() && v > 0.0 => v.log10(),
        _ => f64::NAN,
    }
}

/// The data value at an axis-space position.
pub(super) fn from_axis(u: f64, scale: Scale) -> f64 {
    match scale {
        Scale::Linear => u,
        Scale::Log10 => 10f64.powf(u),
    }
}

/// How errors name a panel: its number from 1, and its title when it has one.
pub(super) fn panel_label(index: usize, panel: &Panel) -> String {
    if panel.title.is_empty() {
        format!("{}", index + 1)
    } else {
        format!("{} (`{}`)", index + 1, panel.title)
    }
}

/// Checks what does not depend on the axes: the figure's shape and every series' data.
pub(super) fn validate(fig: &Figure) -> Result<(), FigureError> {
    let invalid = |problem: &str| FigureError::Invalid {
        figure: fig.stem.clone(),
        problem: problem.to_string(),
    };
    if fig.stem.is_empty() {
        return Err(invalid("the file stem is empty"));
    }
    if fig.stem.contains(['/', '\\']) || fig.stem == "." || fig.stem == ".." {
        return Err(invalid("the file stem must be a plain file name"));
    }
    if fig.panels.is_empty() {
        return Err(invalid("it has no panels"));
    }
    if fig.columns == 0 {
        return Err(invalid("it has zero columns"));
    }
    for (i, panel) in fig.panels.iter().enumerate() {
        for s in &panel.series {
            let who = || (fig.stem.clone(), panel_label(i, panel), s.name.clone());
            if s.x.len() != s.y.len() {
                let (figure, panel, series) = who();
                return Err(FigureError::LengthMismatch {
                    figure,
                    panel,
                    series,
                    x_len: s.x.len(),
                    y_len: s.y.len(),
                });
            }
            if s.x.is_empty() {
                let (figure, panel, series) = who();
                return Err(FigureError::EmptySeries {
                    figure,
                    panel,
                    series,
                });
            }
            if !s
                .x
                .iter()
                .zip(&s.y)
                .any(|(x, y)| x.is_finite() && y.is_finite())
            {
                let (figure, panel, series) = who();
                return Err(FigureError::NoFiniteData {
                    figure,
                    panel,
                    series,
                });
            }
        }
    }
    Ok(())
}

/// A panel's shown ranges in axis space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Ranges {
    /// `(low, high)` of the x axis.
    pub x: (f64, f64),
    /// `(low, high)` of the y axis.
    pub y: (f64, f64),
}

impl Ranges {
    /// The shown rectangle.
    pub fn rect(&self) -> Rect {
        Rect {
            x0: self.x.0,
            x1: self.x.1,
            y0: self.y.0,
            y1: self.y.1,
        }
    }

    /// The map onto a plotting area of `w` by `h` pixels.
    pub fn pixel_map(&self, w: f64, h: f64) -> PixelMap {
        PixelMap {
            x0: self.x.0,
            y0: self.y.0,
            sx: w / (self.x.1 - self.x.0),
            sy: h / (self.y.1 - self.y.0),
        }
    }

    /// Widens the range with more units per pixel about its centre, so that both axes have the
    /// same scale on a `w` by `h` pixel plotting area.
    pub fn equalize(&mut self, w: f64, h: f64) {
        if !(w > 0.0 && h > 0.0) {
            return;
        }
        let per_px = ((self.x.1 - self.x.0) / w).max((self.y.1 - self.y.0) / h);
        let widen = |r: &mut (f64, f64), px: f64| {
            let (mid, half) = ((r.0 + r.1) / 2.0, per_px * px / 2.0);
            *r = (mid - half, mid + half);
        };
        widen(&mut self.x, w);
        widen(&mut self.y, h);
    }

    /// Raises the top of the y range so that the data ends `px` pixels below the top of a
    /// plotting area `h` pixels high (room for a legend that would cover it).
    pub fn add_headroom(&mut self, px: f64, h: f64) {
        if px > 0.0 && px < h {
            self.y.1 = self.y.0 + (self.y.1 - self.y.0) * h / (h - px);
        }
    }
}

/// An explicit range in axis space, checked.
fn explicit(
    fig: &Figure,
    index: usize,
    axis: &Axis,
    name: &'static str,
) -> Result<Option<(f64, f64)>, FigureError> {
    let Some((low, high)) = axis.range else {
        return Ok(None);
    };
    let bad = |why| FigureError::BadRange {
        figure: fig.stem.clone(),
        panel: panel_label(index, &fig.panels[index]),
        axis: name,
        low,
        high,
        why,
    };
    if !(low.is_finite() && high.is_finite()) {
        return Err(bad("both ends must be finite"));
    }
    if low >= high {
        return Err(bad("the low end must be below the high end"));
    }
    if axis.scale == Scale::Log10 && low <= 0.0 {
        return Err(bad("a log axis needs a positive range"));
    }
    Ok(Some((to_axis(low, axis.scale), to_axis(high, axis.scale))))
}

/// Pads the data interval `[lo, hi]` (axis space) into a shown range: 5% each side; on a log
/// axis out to whole decades instead when the padded range would hold no power of ten, which
/// is where plotters puts its tick labels.
fn pad(lo: f64, hi: f64, scale: Scale) -> (f64, f64) {
    match scale {
        Scale::Linear => {
            let span = hi - lo;
            if span > 1e-12 * lo.abs().max(hi.abs()) {
                (lo - 0.05 * span, hi + 0.05 * span)
            } else if lo == 0.0 {
                (-1.0, 1.0)
            } else {
                let d = 0.1 * lo.abs();
                (lo - d, hi + d)
            }
        }
        Scale::Log10 => {
            let margin = 0.05 * (hi - lo);
            let (a, b) = (lo - margin, hi + margin);
            if b.floor() >= a.ceil() && b > a {
                (a, b)
            } else if hi.ceil() > lo.floor() {
                (lo.floor(), hi.ceil())
            } else {
                (lo.floor() - 1.0, hi.ceil() + 1.0)
            }
        }
    }
}

/// The ranges panel `index` shows. An axis without an explicit range fits the points that
/// fall inside the other axis's explicit range, if it has one (a zoom on `t` rescales `y` to
/// what is visible).
pub(super) fn fit(fig: &Figure, index: usize) -> Result<Ranges, FigureError> {
    let panel = &fig.panels[index];
    let ex = explicit(fig, index, &panel.x, "x")?;
    let ey = explicit(fig, index, &panel.y, "y")?;
    if let (Some(x), Some(y)) = (ex, ey) {
        return Ok(Ranges { x, y });
    }
    let within = |v: f64, r: Option<(f64, f64)>| r.is_none_or(|(a, b)| v >= a && v <= b);
    let mut bx = (f64::INFINITY, f64::NEG_INFINITY);
    let mut by = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &panel.series {
        for (&x, &y) in s.x.iter().zip(&s.y) {
            let (u, v) = (to_axis(x, panel.x.scale), to_axis(y, panel.y.scale));
            if u.is_nan() || v.is_nan() || !within(u, ex) || !within(v, ey) {
                continue;
            }
            bx = (bx.0.min(u), bx.1.max(u));
            by = (by.0.min(v), by.1.max(v));
        }
    }
    if bx.0 > bx.1 {
        let axis = if ex.is_none() { "x" } else { "y" };
        let why = if panel.series.is_empty() {
            "the panel has no series and no explicit range".to_string()
        } else {
            let log = [&panel.x, &panel.y].iter().any(|a| a.scale == Scale::Log10);
            let mut why = "no point of any series can be shown".to_string();
            if log {
                why.push_str(" (a log axis drops values <= 0)");
            }
            if ex.is_some() || ey.is_some() {
                why.push_str(" within the explicit range of the other axis");
            }
            why
        };
        return Err(FigureError::NothingToDraw {
            figure: fig.stem.clone(),
            panel: panel_label(index, panel),
            axis,
            why,
        });
    }
    Ok(Ranges {
        x: ex.unwrap_or_else(|| pad(bx.0, bx.1, panel.x.scale)),
        y: ey.unwrap_or_else(|| pad(by.0, by.1, panel.y.scale)),
    })
}

/// A series cut into what gets drawn, in axis space: the pieces of a line (broken at
/// non-finite values, cut at the border, thinned), or one piece of marker positions. Values a
/// log axis cannot show (zero, negative) are skipped, and the line joins their neighbours.
pub(super) fn geometry(s: &Series, panel: &Panel, ranges: &Ranges, plot_px: (f64, f64)) -> Pieces {
    let (xs, ys) = (panel.x.scale, panel.y.scale);
    let rect = ranges.rect();
    let map = ranges.pixel_map(plot_px.0, plot_px.1);
    // `None` marks a break in the line.
    let points = s.x.iter().zip(&s.y).filter_map(|(&x, &y)| {
        if !(x.is_finite() && y.is_finite()) {
            return Some(None);
        }
        let p = (to_axis(x, xs), to_axis(y, ys));
        (!(p.0.is_nan() || p.1.is_nan())).then_some(Some(p))
    });
    if s.style == Style::Markers {
        let inside: Vec<(f64, f64)> = points.flatten().filter(|&p| rect.contains(p)).collect();
        return vec![thin_by_distance(&inside, &map, MARKER_SPACING_PX)];
    }
    let mut run: Vec<(f64, f64)> = Vec::new();
    let mut clipped = Vec::new();
    for p in points.chain(std::iter::once(None)) {
        match p {
            Some(p) => run.push(p),
            None => {
                clip_polyline(&run, &rect, &mut clipped);
                run.clear();
            }
        }
    }
    clipped
        .into_iter()
        .map(|piece| thin_line(piece, &map, plot_px.0))
        .collect()
}
