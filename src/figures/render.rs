//! Drawing a [`Figure`] with plotters, once onto an SVG and once onto a PNG, by the same code.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::legend::{INSET, Legend, Look, sample_pixels};
use super::prepare::{self, Pieces, Ranges, from_axis, to_axis};
use super::ticks::{Ticks, label_count};
use super::{Figure, FigureError, Panel, Scale, Style};

/// The width of every figure, in pixels (PNG) and user units (SVG).
pub const WIDTH: u32 = 1200;
/// The height of one row of panels; a figure is this times its rows, plus its title.
pub const ROW_HEIGHT: u32 = 380;
/// The height of the figure title band.
const TITLE_HEIGHT: u32 = 44;
/// The height of a panel's title band.
const PANEL_TITLE_HEIGHT: u32 = 30;
/// The font family of all text; registered once from an embedded font so that PNG text does
/// not depend on the fonts installed.
const FONT: &str = "sans-serif";
const TITLE_SIZE: f64 = 24.0;
const PANEL_TITLE_SIZE: f64 = 19.0;
const TICK_SIZE: f64 = 15.0;
const DESC_SIZE: f64 = 17.0;
const LEGEND_SIZE: f64 = 15.0;
const LINE_WIDTH: u32 = 2;
/// Below this many pixels a side a plotting area is left empty.
const MIN_PLOT_PX: u32 = 40;
const MARKER_RADIUS: i32 = 3;
/// The height of the x tick labels and the x axis title under a plot.
const X_LABEL_AREA: u32 = 50;
/// Room for a tick mark, the rotated y axis title and the gaps beside the widest y tick label.
const Y_LABEL_EXTRA: u32 = 44;

/// The colour-blind-safe Okabe-Ito palette as RGB, reordered so that the first colours are the
/// most distinct on white and the pale yellow comes last. [`Series::color`](super::Series)
/// indexes it.
pub const PALETTE: [(u8, u8, u8); 8] = [
    (0, 114, 178),   // blue
    (213, 94, 0),    // vermillion
    (0, 158, 115),   // bluish green
    (204, 121, 167), // reddish purple
    (230, 159, 0),   // orange
    (86, 180, 233),  // sky blue
    (0, 0, 0),       // black
    (240, 228, 66),  // yellow
];

/// The figure's height: its rows of panels plus the title band. Rows holding equal-aspect
/// panels (top views) are as tall as a panel is wide, so that the paths are not squeezed.
fn height(fig: &Figure) -> u32 {
    let columns = fig.columns.max(1);
    let rows = fig.panels.len().div_ceil(columns) as u32;
    let row = if fig.panels.iter().any(|p| p.equal_aspect) {
        (WIDTH / columns as u32).max(ROW_HEIGHT)
    } else {
        ROW_HEIGHT
    };
    let title = if fig.title.is_empty() {
        0
    } else {
        TITLE_HEIGHT
    };
    title + rows * row
}

fn ensure_font() -> Result<(), FigureError> {
    static LOADED: OnceLock<Result<(), String>> = OnceLock::new();
    LOADED
        .get_or_init(|| {
            plotters::style::register_font(
                FONT,
                FontStyle::Normal,
                epaint_default_fonts::UBUNTU_LIGHT,
            )
            .map_err(|_| "the embedded Ubuntu Light font was rejected".to_string())
        })
        .clone()
        .map_err(FigureError::Font)
}

/// Renders `fig` to `dir/<stem>.svg` and `dir/<stem>.png` (creating `dir`), and returns the two
/// paths, SVG first. The same figure always gives the same bytes.
///
/// Everything about the data is checked before any file is written, so a bad figure leaves no
/// partial output behind.
pub fn render(fig: &Figure, dir: &Path) -> Result<Vec<PathBuf>, FigureError> {
    prepare::validate(fig)?;
    let ranges = (0..fig.panels.len())
        .map(|i| prepare::fit(fig, i))
        .collect::<Result<Vec<_>, _>>()?;
    ensure_font()?;
    fs::create_dir_all(dir).map_err(|source| FigureError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let svg_path = dir.join(format!("{}.svg", fig.stem));
    let png_path = dir.join(format!("{}.png", fig.stem));
    let size = (WIDTH, height(fig));
    let drawing = |path: &Path, message: String| FigureError::Drawing {
        figure: fig.stem.clone(),
        path: path.to_path_buf(),
        message,
    };

    // The two backends share nothing, so they draw on two threads.
    let (svg, png) = std::thread::scope(|scope| {
        let svg = scope.spawn(|| -> Result<String, String> {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
                draw(&root, fig, &ranges)?;
                root.present().map_err(|e| e.to_string())?;
            }
            Ok(text)
        });
        let png = (|| -> Result<(), String> {
            let root = BitMapBackend::new(&png_path, size).into_drawing_area();
            draw(&root, fig, &ranges)?;
            root.present().map_err(|e| e.to_string())
        })();
        let svg = svg
            .join()
            .unwrap_or_else(|_| Err("the SVG drawing thread panicked".to_string()));
        (svg, png)
    });
    let svg = svg.map_err(|m| drawing(&svg_path, m))?;
    png.map_err(|m| drawing(&png_path, m))?;
    fs::write(&svg_path, svg).map_err(|source| FigureError::Io {
        path: svg_path.clone(),
        source,
    })?;
    Ok(vec![svg_path, png_path])
}

fn text_style(size: f64) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// The smallest text size shrinking goes to before text is shortened instead.
const MIN_TEXT_SIZE: f64 = 11.0;

/// `text` at the largest size up to `size` (down to [`MIN_TEXT_SIZE`]) at which it fits in
/// `max_w` pixels, cut short with an ellipsis if it does not fit even then.
fn fit_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    size: f64,
    max_w: u32,
) -> Result<(String, f64), String> {
    let width = |t: &str, s: f64| {
        area.estimate_text_size(t, &text_style(s))
            .map(|(w, _)| w)
            .map_err(|e| e.to_string())
    };
    let mut s = size;
    while s > MIN_TEXT_SIZE && width(text, s)? > max_w {
        s -= 1.0;
    }
    let mut chars: Vec<char> = text.chars().collect();
    let mut out = text.to_string();
    while !chars.is_empty() && width(&out, s)? > max_w {
        chars.pop();
        out = chars.iter().collect::<String>() + "\u{2026}";
    }
    Ok((out, s))
}

fn centred_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    size: f64,
) -> Result<(), String> {
    let (w, h) = area.dim_in_pixel();
    let (text, size) = fit_text(area, text, size, w.saturating_sub(20))?;
    let style = text_style(size).pos(Pos::new(HPos::Center, VPos::Center));
    area.draw(&Text::new(text, (w as i32 / 2, h as i32 / 2), style))
        .map_err(|e| e.to_string())
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    ranges: &[Ranges],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let body = if fig.title.is_empty() {
        root.clone()
    } else {
        let (top, body) = root.split_vertically(TITLE_HEIGHT);
        centred_text(&top, &fig.title, TITLE_SIZE)?;
        body
    };
    let rows = fig.panels.len().div_ceil(fig.columns);
    let cells = body.split_evenly((rows, fig.columns));
    for ((panel, cell), r) in fig.panels.iter().zip(&cells).zip(ranges) {
        draw_panel(cell, panel, *r)?;
    }
    Ok(())
}

/// The data-space end points plotters gets for an axis. On a log axis they are nudged outwards
/// by a hair: plotters puts its first tick at `10^ceil(log10(low))`, which rounding would
/// otherwise push a decade too far.
fn data_range(scale: Scale, range: (f64, f64)) -> std::ops::Range<f64> {
    match scale {
        Scale::Linear => range.0..range.1,
        Scale::Log10 => {
            from_axis(range.0, scale) * (1.0 - 1e-9)..from_axis(range.1, scale) * (1.0 + 1e-9)
        }
    }
}

/// The chart builder of a panel; the same settings give the same plotting area.
fn builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    y_area: u32,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.margin_top(8)
        .margin_bottom(4)
        .margin_left(6)
        .margin_right(22)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(y_area);
    b
}

/// A panel ready to draw: final ranges, every series' geometry and look, and the legend with
/// its place.
struct Layout<'p> {
    ranges: Ranges,
    plot_px: (u32, u32),
    series: Vec<(Pieces, Look)>,
    legend: Option<(Legend<'p>, (i32, i32))>,
}

/// Settles a panel's ranges and geometry: equal aspect, then, if every corner would put the
/// legend over data and the y range is automatic, headroom above the data for it.
fn layout<'p>(
    panel: &'p Panel,
    mut ranges: Ranges,
    plot_px: (u32, u32),
) -> Result<Layout<'p>, String> {
    let fpx = (f64::from(plot_px.0), f64::from(plot_px.1));
    let equal =
        panel.equal_aspect && panel.x.scale == Scale::Linear && panel.y.scale == Scale::Linear;
    if equal {
        ranges.equalize(fpx.0, fpx.1);
    }
    let looks: Vec<Look> = panel
        .series
        .iter()
        .zip(colours(panel))
        .map(|(s, colour)| Look {
            style: s.style,
            colour,
            width: LINE_WIDTH,
            radius: MARKER_RADIUS,
        })
        .collect();
    let entries = panel
        .series
        .iter()
        .map(|s| s.name.as_str())
        .zip(looks.iter().copied())
        .collect();
    let legend = Legend::fitting(entries, LEGEND_SIZE, MIN_TEXT_SIZE, plot_px, text_style)?;
    let geometry = |ranges: &Ranges| {
        let map = ranges.pixel_map(fpx.0, fpx.1);
        let mut occupied = Vec::new();
        let pieces: Vec<_> = panel
            .series
            .iter()
            .map(|s| {
                let g = prepare::geometry(s, panel, ranges, fpx);
                sample_pixels(&g, s.style, &map, &mut occupied);
                g
            })
            .collect();
        (pieces, occupied)
    };
    let (mut pieces, mut occupied) = geometry(&ranges);
    let legend = match legend {
        None => None,
        Some(legend) => {
            let (mut at, hits) = legend.corner(&occupied, plot_px);
            if hits > 0 && panel.y.range.is_none() {
                ranges.add_headroom(f64::from(legend.size.1 + 2 * INSET), fpx.1);
                if equal {
                    ranges.equalize(fpx.0, fpx.1);
                }
                (pieces, occupied) = geometry(&ranges);
                at = legend.corner(&occupied, plot_px).0;
            }
            Some((legend, at))
        }
    };
    Ok(Layout {
        ranges,
        plot_px,
        series: pieces.into_iter().zip(looks).collect(),
        legend,
    })
}

fn draw_panel<DB: DrawingBackend>(
    cell: &DrawingArea<DB, Shift>,
    panel: &Panel,
    ranges: Ranges,
) -> Result<(), String> {
    let area = if panel.title.is_empty() {
        cell.clone()
    } else {
        let (top, rest) = cell.split_vertically(PANEL_TITLE_HEIGHT);
        centred_text(&top, &panel.title, PANEL_TITLE_SIZE)?;
        rest
    };
    let y_area = y_label_area(&area, panel.y.scale, ranges.y)?;
    // Building a chart without a caption draws nothing, so a throwaway one measures the
    // plotting area the real one will get, which equal aspect and thinning need beforehand.
    let plot_px = builder(&area, y_area)
        .build_cartesian_2d(0f64..1f64, 0f64..1f64)
        .map_err(|e| e.to_string())?
        .plotting_area()
        .dim_in_pixel();
    if plot_px.0 < MIN_PLOT_PX || plot_px.1 < MIN_PLOT_PX {
        // Too many columns for the width: an empty cell says more than a garbled plot.
        return Ok(());
    }
    let layout = layout(panel, ranges, plot_px)?;
    let xr = data_range(panel.x.scale, layout.ranges.x);
    let yr = data_range(panel.y.scale, layout.ranges.y);
    let mut b = builder(&area, y_area);
    match (panel.x.scale, panel.y.scale) {
        (Scale::Linear, Scale::Linear) => draw_chart(&mut b, panel, &layout, xr, yr),
        (Scale::Linear, Scale::Log10) => draw_chart(&mut b, panel, &layout, xr, yr.log_scale()),
        (Scale::Log10, Scale::Linear) => draw_chart(&mut b, panel, &layout, xr.log_scale(), yr),
        (Scale::Log10, Scale::Log10) => {
            draw_chart(&mut b, panel, &layout, xr.log_scale(), yr.log_scale())
        }
    }
}

/// The width left of a plot for the y tick labels (as wide as the widest, estimated from a
/// sweep over the range) and the y axis title.
fn y_label_area<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scale: Scale,
    range: (f64, f64),
) -> Result<u32, String> {
    let ticks = Ticks::new(scale, range);
    let style = text_style(TICK_SIZE);
    let mut widest = 0;
    for i in 0..=20 {
        let u = range.0 + (range.1 - range.0) * f64::from(i) / 20.0;
        let label = match scale {
            Scale::Linear => ticks.format(u),
            Scale::Log10 => ticks.format(from_axis(u.round(), scale)),
        };
        let (w, _) = area
            .estimate_text_size(&label, &style)
            .map_err(|e| e.to_string())?;
        widest = widest.max(w);
    }
    Ok(widest + Y_LABEL_EXTRA)
}

/// The colour of every series: its explicit palette index, or else the next palette colour no
/// series of the panel names explicitly.
fn colours(panel: &Panel) -> Vec<RGBColor> {
    let taken: Vec<usize> = panel
        .series
        .iter()
        .filter_map(|s| s.color.map(|c| c % PALETTE.len()))
        .collect();
    let free: Vec<usize> = (0..PALETTE.len()).filter(|c| !taken.contains(c)).collect();
    let mut free = free.iter().copied().cycle();
    panel
        .series
        .iter()
        .map(|s| {
            let c = s
                .color
                .map(|c| c % PALETTE.len())
                .or_else(|| free.next())
                .unwrap_or(0);
            let (r, g, b) = PALETTE[c];
            RGBColor(r, g, b)
        })
        .collect()
}

fn draw_chart<DB, XR, YR>(
    builder: &mut ChartBuilder<'_, '_, DB>,
    panel: &Panel,
    layout: &Layout<'_>,
    xr: XR,
    yr: YR,
) -> Result<(), String>
where
    DB: DrawingBackend,
    XR: AsRangedCoord<Value = f64>,
    YR: AsRangedCoord<Value = f64>,
    XR::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
    YR::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let mut chart = builder.build_cartesian_2d(xr, yr).map_err(e)?;
    let (xs, ys) = (panel.x.scale, panel.y.scale);
    let Layout {
        ranges, plot_px, ..
    } = *layout;
    let (xt, yt) = (Ticks::new(xs, ranges.x), Ticks::new(ys, ranges.y));
    let (xf, yf) = (|v: &f64| xt.format(*v), |v: &f64| yt.format(*v));
    chart
        .configure_mesh()
        .x_desc(panel.x.label.as_str())
        .y_desc(panel.y.label.as_str())
        .x_labels(label_count(xs, ranges.x, plot_px.0, 95, 12))
        .y_labels(label_count(ys, ranges.y, plot_px.1, 45, 10))
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .label_style(text_style(TICK_SIZE))
        .axis_desc_style(text_style(DESC_SIZE))
        .bold_line_style(BLACK.mix(0.14))
        .light_line_style(BLACK.mix(0.05))
        .axis_style(BLACK.mix(0.7))
        .draw()
        .map_err(e)?;

    let (ylo, yhi) = (from_axis(ranges.y.0, ys), from_axis(ranges.y.1, ys));
    let grey = RGBColor(110, 110, 110).stroke_width(1);
    let vlines = panel.vlines.iter().copied().filter(|&x| {
        let u = to_axis(x, xs);
        u >= ranges.x.0 && u <= ranges.x.1
    });
    chart
        .draw_series(vlines.map(|x| DashedPathElement::new(vec![(x, ylo), (x, yhi)], 6, 5, grey)))
        .map_err(e)?;

    let data = |piece: &Vec<(f64, f64)>| -> Vec<(f64, f64)> {
        piece
            .iter()
            .map(|&(u, v)| (from_axis(u, xs), from_axis(v, ys)))
            .collect()
    };
    for (pieces, look) in &layout.series {
        let line = look.colour.stroke_width(look.width);
        match look.style {
            Style::Solid => {
                chart.draw_series(pieces.iter().map(|p| PathElement::new(data(p), line)))
            }
            Style::Dashed => chart.draw_series(
                pieces
                    .iter()
                    .map(|p| DashedPathElement::new(data(p), 10, 6, line)),
            ),
            Style::Dotted => chart.draw_series(
                pieces
                    .iter()
                    .map(|p| DashedPathElement::new(data(p), 2, 4, line)),
            ),
            Style::Markers => chart.draw_series(
                pieces
                    .iter()
                    .flat_map(data)
                    .map(|p| Circle::new(p, look.radius, look.colour.filled())),
            ),
        }
        .map_err(e)?;
    }
    if let Some((legend, at)) = &layout.legend {
        legend.draw(&chart.plotting_area().strip_coord_spec(), *at)?;
    }
    Ok(())
}
