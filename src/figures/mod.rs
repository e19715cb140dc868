//! Figures: a small, backend-free description of line plots ([`Figure`] of [`Panel`]s of
//! [`Series`]) and [`render`], which draws one as an SVG and a PNG with plotters.
//!
//! The study code builds figures from simulation data without knowing anything about plotters;
//! everything that makes a plot readable (layout, palette, tick labels, legend placement,
//! decimation of long series, clipping to explicit ranges, gaps at non-finite values) lives here.

mod clip;
mod decimate;
mod legend;
mod prepare;
mod render;
#[cfg(test)]
mod tests;
mod ticks;

use std::path::PathBuf;

pub use render::{PALETTE, ROW_HEIGHT, WIDTH, render};

/// A figure: panels laid out on a grid, written to `<stem>.svg` and `<stem>.png`.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The file stem, e.g. `"fig06_tracking_errors"`.
    pub stem: String,
    /// The title above all panels; empty for none.
    pub title: String,
    /// The panels, filled into the grid row by row.
    pub panels: Vec<Panel>,
    /// How many panels go side by side (at least 1).
    pub columns: usize,
}

/// One plot of a figure: its axes and the series drawn against them.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// The title above the plot; empty for none.
    pub title: String,
    /// The horizontal axis.
    pub x: Axis,
    /// The vertical axis.
    pub y: Axis,
    /// The curves and point sets, drawn in order (later ones on top).
    pub series: Vec<Series>,
    /// Whether one metre is as long horizontally as vertically (for top views); the ranges are
    /// widened about their centres until it is. Ignored when either axis is logarithmic.
    pub equal_aspect: bool,
    /// Dashed grey vertical markers at these x values (e.g. `t = 0` and `t = 16 pi`); values
    /// outside the x range are skipped.
    pub vlines: Vec<f64>,
}

/// One axis of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The axis title with its unit, e.g. `"t (s)"`.
    pub label: String,
    /// Linear or logarithmic.
    pub scale: Scale,
    /// The shown interval `(low, high)`; `None` fits the data with a 5% margin (on a log axis:
    /// out to whole decades). Data outside is clipped.
    pub range: Option<(f64, f64)>,
}

/// How values map to positions along an axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Equal steps in value are equal steps on the axis.
    Linear,
    /// Equal ratios are equal steps; non-positive values are not drawn.
    Log10,
}

/// One curve (or point set) of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend text; empty for no legend entry.
    pub name: String,
    /// The abscissae, as many as `y`.
    pub x: Vec<f64>,
    /// The ordinates. A NaN or infinite value (in `x` or `y`) breaks the line there, so a
    /// simulation that stops early just ends its curve.
    pub y: Vec<f64>,
    /// Line or markers.
    pub style: Style,
    /// An index into [`PALETTE`] (taken modulo its length), so that the same quantity has the
    /// same colour across panels; `None` takes the next palette colour no other series of the
    /// panel names explicitly.
    pub color: Option<usize>,
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A continuous line.
    Solid,
    /// A line of long dashes (references, desired values).
    Dashed,
    /// A line of dots.
    Dotted,
    /// A small filled circle at each point, no line.
    Markers,
}

/// Why a figure could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// The figure as a whole is malformed (no panels, zero columns, empty stem).
    #[error("figure `{figure}`: {problem}")]
    Invalid {
        /// The figure's stem.
        figure: String,
        /// What is wrong.
        problem: String,
    },
    /// A series has no points.
    #[error("figure `{figure}`, panel {panel}, series `{series}`: no data points")]
    EmptySeries {
        /// The figure's stem.
        figure: String,
        /// The panel's number (from 1) and title.
        panel: String,
        /// The series' name.
        series: String,
    },
    /// A series has a different number of x and y values.
    #[error(
        "figure `{figure}`, panel {panel}, series `{series}`: {x_len} x values but {y_len} y values"
    )]
    LengthMismatch {
        /// The figure's stem.
        figure: String,
        /// The panel's number (from 1) and title.
        panel: String,
        /// The series' name.
        series: String,
        /// How many x values it has.
        x_len: usize,
        /// How many y values it has.
        y_len: usize,
    },
    /// A series has no point with both coordinates finite.
    #[error("figure `{figure}`, panel {panel}, series `{series}`: no finite (x, y) point")]
    NoFiniteData {
        /// The figure's stem.
        figure: String,
        /// The panel's number (from 1) and title.
        panel: String,
        /// The series' name.
        series: String,
    },
    /// An axis has no range to show: no explicit range and no data that can be drawn on it
    /// (e.g. only non-positive values on a log axis).
    #[error("figure `{figure}`, panel {panel}: nothing to draw on the {axis} axis ({why})")]
    NothingToDraw {
        /// The figure's stem.
        figure: String,
        /// The panel's number (from 1) and title.
        panel: String,
        /// `"x"` or `"y"`.
        axis: &'static str,
        /// Why not.
        why: String,
    },
    /// An explicit axis range is unusable (not finite, empty, or not positive on a log axis).
    #[error("figure `{figure}`, panel {panel}: bad {axis} range ({low}, {high}): {why}")]
    BadRange {
        /// The figure's stem.
        figure: String,
        /// The panel's number (from 1) and title.
        panel: String,
        /// `"x"` or `"y"`.
        axis: &'static str,
        /// The range's low end.
        low: f64,
        /// The range's high end.
        high: f64,
        /// What is wrong with it.
        why: &'static str,
    },
    /// A file or directory could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Plotters failed while drawing or encoding.
    #[error("figure `{figure}`: drawing {}: {message}", path.display())]
    Drawing {
        /// The figure's stem.
        figure: String,
        /// The file being drawn.
        path: PathBuf,
        /// Plotters' error, as text.
        message: String,
    },
    /// The built-in font could not be loaded.
    #[error("loading the figure font: {0}")]
    Font(String),
}
