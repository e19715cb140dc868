//! The legend box: its size, the corner where it hides the least data, and its drawing.
//!
//! Drawn by hand rather than with plotters' series labels: those take the sample glyph as a
//! `DynElement`, which plotters accepts only when `'static`, and the SVG and bitmap backends
//! borrow their output.

use plotters::coord::Shift;
use plotters::element::{DashedPathElement, MultiLineText};
use plotters::prelude::*;

use super::Style;
use super::decimate::PixelMap;

/// The gap between the box and the plotting area's border.
pub(super) const INSET: i32 = 6;
const MARGIN: i32 = 6;
/// The width of the sample line before each entry's text.
const GLYPH_AREA: i32 = 34;

/// How one series is drawn, for its legend entry.
#[derive(Debug, Clone, Copy)]
pub(super) struct Look {
    /// Line or markers.
    pub style: Style,
    /// Its colour.
    pub colour: RGBColor,
    /// Line width in pixels.
    pub width: u32,
    /// Marker radius in pixels.
    pub radius: i32,
}

/// A legend's entries and its size in pixels.
pub(super) struct Legend<'a> {
    entries: Vec<(&'a str, Look)>,
    font: TextStyle<'static>,
    /// Width and height of the box.
    pub size: (i32, i32),
}

impl<'a> Legend<'a> {
    /// The legend of the named entries at the largest font size from `size` down to
    /// `min_size` at which it fits in the plotting area; `None` when no entry has a name or it
    /// does not fit even at `min_size` (a legend spilling over the neighbouring panels would
    /// hide more than it tells).
    pub fn fitting(
        entries: Vec<(&'a str, Look)>,
        size: f64,
        min_size: f64,
        plot_px: (u32, u32),
        font: impl Fn(f64) -> TextStyle<'static>,
    ) -> Result<Option<Self>, String> {
        let entries: Vec<_> = entries.into_iter().filter(|(n, _)| !n.is_empty()).collect();
        if entries.is_empty() {
            return Ok(None);
        }
        let (pw, ph) = (plot_px.0 as i32 - 2 * INSET, plot_px.1 as i32 - 2 * INSET);
        let mut s = size;
        while s >= min_size {
            let font = font(s);
            let (w, h) = text(&entries, &font)
                .estimate_dimension()
                .map_err(|e| e.to_string())?;
            let size = (w + GLYPH_AREA + 2 * MARGIN, h + 2 * MARGIN);
            if size.0 <= pw && size.1 <= ph {
                return Ok(Some(Legend {
                    entries,
                    font,
                    size,
                }));
            }
            s -= 1.0;
        }
        Ok(None)
    }

    /// The top-left pixel (y down) in the corner of a `plot_px` plotting area where the box
    /// covers the fewest `occupied` pixels (y up), and how many it covers there. Ties go to the
    /// upper right, then upper left, lower right, lower left.
    pub fn corner(&self, occupied: &[(f64, f64)], plot_px: (u32, u32)) -> ((i32, i32), usize) {
        let (w, h) = self.size;
        let (pw, ph) = (plot_px.0 as i32, plot_px.1 as i32);
        let (left, right) = (INSET, pw - w - INSET);
        let (top, bottom) = (INSET, ph - h - INSET);
        let mut best = ((right, top), usize::MAX);
        for (x0, y0) in [(right, top), (left, top), (right, bottom), (left, bottom)] {
            let (fx0, fx1) = (f64::from(x0), f64::from(x0 + w));
            let (fy0, fy1) = (f64::from(ph - y0 - h), f64::from(ph - y0));
            let hits = occupied
                .iter()
                .filter(|p| p.0 >= fx0 && p.0 <= fx1 && p.1 >= fy0 && p.1 <= fy1)
                .count();
            if hits < best.1 {
                best = ((x0, y0), hits);
            }
        }
        best
    }

    /// Draws the box with its top-left corner at `at` on the plotting area `area`.
    pub fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        at: (i32, i32),
    ) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let (x0, y0) = at;
        let corners = [(x0, y0), (x0 + self.size.0, y0 + self.size.1)];
        area.draw(&Rectangle::new(corners, WHITE.mix(0.9).filled()))
            .map_err(e)?;
        area.draw(&Rectangle::new(corners, BLACK.mix(0.35)))
            .map_err(e)?;
        let mut lines = text(&self.entries, &self.font);
        lines.relocate((x0 + MARGIN + GLYPH_AREA, y0 + MARGIN));
        area.draw(&lines).map_err(e)?;
        let rows = lines.compute_line_layout().map_err(|e| e.to_string())?;
        for (((_, ya), (_, yb)), (_, look)) in rows.into_iter().zip(&self.entries) {
            let y = (ya + yb) / 2;
            let (a, b) = ((x0 + MARGIN, y), (x0 + MARGIN + GLYPH_AREA - 8, y));
            let line = look.colour.stroke_width(look.width);
            match look.style {
                Style::Solid => area.draw(&PathElement::new(vec![a, b], line)),
                Style::Dashed => area.draw(&DashedPathElement::new(vec![a, b], 8, 4, line)),
                Style::Dotted => area.draw(&DashedPathElement::new(vec![a, b], 2, 4, line)),
                Style::Markers => area.draw(&Circle::new(
                    ((a.0 + b.0) / 2, y),
                    look.radius,
                    look.colour.filled(),
                )),
            }
            .map_err(e)?;
        }
        Ok(())
    }
}

fn text<'b>(
    entries: &[(&'b str, Look)],
    font: &'b TextStyle<'static>,
) -> MultiLineText<'b, (i32, i32), &'b str> {
    let mut lines = MultiLineText::new((0, 0), font);
    for (name, _) in entries {
        lines.push_line(*name);
    }
    lines
}

/// Appends pixel positions (y up) along axis-space geometry, at most a few pixels apart, so
/// that the legend can avoid the data.
pub(super) fn sample_pixels(
    pieces: &[Vec<(f64, f64)>],
    style: Style,
    map: &PixelMap,
    out: &mut Vec<(f64, f64)>,
) {
    const STEP_PX: f64 = 4.0;
    for piece in pieces {
        let px: Vec<(f64, f64)> = piece.iter().map(|&p| map.px(p)).collect();
        if style == Style::Markers {
            out.extend(&px);
            continue;
        }
        for w in px.windows(2) {
            let (a, b) = (w[0], w[1]);
            let n = ((b.0 - a.0).hypot(b.1 - a.1) / STEP_PX).ceil().max(1.0);
            for k in 0..n as usize {
                let t = k as f64 / n;
                out.push((a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t));
            }
        }
        out.extend(px.last());
    }
}
