//! End-to-end tests of [`render`]: files, their content, errors, determinism.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::*;

/// A fresh directory per test, so that tests running in parallel never share files.
fn temp_dir(tag: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let dir =
        std::env::temp_dir().join(format!("upright-figures-{}-{tag}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn axis(label: &str) -> Axis {
    Axis {
        label: label.to_string(),
        scale: Scale::Linear,
        range: None,
    }
}

fn series(name: &str, x: Vec<f64>, y: Vec<f64>, style: Style) -> Series {
    Series {
        name: name.to_string(),
        x,
        y,
        style,
        color: None,
    }
}

fn panel(title: &str, series: Vec<Series>) -> Panel {
    Panel {
        title: title.to_string(),
        x: axis("t (s)"),
        y: axis("x (m)"),
        series,
        equal_aspect: false,
        vlines: vec![0.0, 16.0 * std::f64::consts::PI],
    }
}

fn times(n: usize, t1: f64) -> Vec<f64> {
    (0..n).map(|i| t1 * i as f64 / (n - 1) as f64).collect()
}

/// A tracking-study-like figure: a time-series panel with a dashed reference, and a top view.
fn example() -> Figure {
    let t = times(7000, 60.0);
    let x: Vec<f64> = t
        .iter()
        .map(|t| (0.5 * t).sin() + 0.02 * (7.0 * t).sin())
        .collect();
    let xd: Vec<f64> = t.iter().map(|t| (0.5 * t).sin()).collect();
    let cx: Vec<f64> = t.iter().map(|t| (0.3 * t).cos()).collect();
    let cy: Vec<f64> = t.iter().map(|t| (0.6 * t).sin() * 0.5).collect();
    let every: Vec<usize> = (0..t.len()).step_by(500).collect();
    let mut top = panel(
        "top view",
        vec![
            series("pivot (x, y)", cx.clone(), cy.clone(), Style::Solid),
            series(
                "centre of mass",
                cx.iter().map(|v| v * 1.05).collect(),
                cy.iter().map(|v| v * 1.05).collect(),
                Style::Dotted,
            ),
            series(
                "pivot every 5 s",
                every.iter().map(|&i| cx[i]).collect(),
                every.iter().map(|&i| cy[i]).collect(),
                Style::Markers,
            ),
        ],
    );
    top.x = axis("x (m)");
    top.y = axis("y (m)");
    top.equal_aspect = true;
    top.vlines.clear();
    Figure {
        stem: "fig_example".into(),
        title: "Example: tracking and a top view".into(),
        panels: vec![
            panel(
                "x against x_d",
                vec![
                    series("x", t.clone(), x, Style::Solid),
                    series("x_d", t, xd, Style::Dashed),
                ],
            ),
            top,
        ],
        columns: 2,
    }
}

fn png_size(bytes: &[u8]) -> (u32, u32) {
    let be = |r: std::ops::Range<usize>| {
        u32::from_be_bytes(bytes[r].try_into().expect("4 header bytes"))
    };
    (be(16..20), be(20..24))
}

#[test]
fn two_panel_figure_renders_svg_and_png() {
    let dir = temp_dir("two-panel");
    let fig = example();
    let paths = render(&fig, &dir).expect("renders");
    assert_eq!(
        paths,
        vec![dir.join("fig_example.svg"), dir.join("fig_example.png")]
    );
    let svg = std::fs::read_to_string(&paths[0]).expect("svg written");
    for text in [
        "Example: tracking and a top view",
        "x against x_d",
        "top view",
        "t (s)",
        "x (m)",
        "y (m)",
        "pivot (x, y)",
        "centre of mass",
        "pivot every 5 s",
        "\nx_d\n",
    ] {
        assert!(svg.contains(text), "SVG lacks {text:?}");
    }
    let png = std::fs::read(&paths[1]).expect("png written");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // One row; it holds a top view, so it is as tall as a panel is wide.
    assert_eq!(png_size(&png), (WIDTH, 44 + (WIDTH / 2).max(ROW_HEIGHT)));
    if let Ok(keep) = std::env::var("UPRIGHT_FIGS_CHECK_DIR") {
        render(&fig, std::path::Path::new(&keep)).expect("renders for a look");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mismatched_lengths_name_the_series() {
    let mut fig = example();
    fig.panels[1].series[1].y.pop();
    let err = render(&fig, &temp_dir("mismatch")).expect_err("must fail");
    assert!(matches!(err, FigureError::LengthMismatch { .. }), "{err}");
    let msg = err.to_string();
    for part in ["fig_example", "top view", "centre of mass", "6999", "7000"] {
        assert!(msg.contains(part), "{msg:?} lacks {part:?}");
    }
}

#[test]
fn empty_and_all_nan_series_are_errors() {
    let mut fig = example();
    fig.panels[0].series[0].x.clear();
    fig.panels[0].series[0].y.clear();
    let err = render(&fig, &temp_dir("empty")).expect_err("empty");
    assert!(matches!(err, FigureError::EmptySeries { .. }), "{err}");

    let mut fig = example();
    fig.panels[0].series[1].y.fill(f64::NAN);
    let err = render(&fig, &temp_dir("nan")).expect_err("all NaN");
    assert!(matches!(err, FigureError::NoFiniteData { .. }), "{err}");
    assert!(err.to_string().contains("x_d"), "{err}");

    let mut fig = example();
    fig.columns = 0;
    assert!(matches!(
        render(&fig, &temp_dir("columns")),
        Err(FigureError::Invalid { .. })
    ));
}

#[test]
fn log_axis_drops_non_positive_values() {
    let dir = temp_dir("log");
    let levels = vec![0.0, 1e-4, 1e-3, 1e-2, 1e-1, -1.0];
    let rms = vec![1e-6, 2e-6, 0.0, 3e-4, 5e-3, 1.0];
    let mut p = panel(
        "RMS against level",
        vec![
            series("RMS", levels.clone(), rms.clone(), Style::Solid),
            series("each seed", levels, rms, Style::Markers),
        ],
    );
    p.x.scale = Scale::Log10;
    p.y.scale = Scale::Log10;
    p.vlines.clear();
    let fig = Figure {
        stem: "fig_log".into(),
        title: String::new(),
        panels: vec![p],
        columns: 1,
    };
    let paths = render(&fig, &dir).expect("log renders");
    let png = std::fs::read(&paths[1]).expect("png");
    assert_eq!(png_size(&png), (WIDTH, ROW_HEIGHT));
    let svg = std::fs::read_to_string(&paths[0]).expect("svg");
    assert!(svg.contains("\n1e-5\n"), "decade labels");

    // Nothing positive at all on the log axis is an error, not an empty plot.
    let mut fig = fig;
    for s in &mut fig.panels[0].series {
        s.y.iter_mut().for_each(|v| *v = -v.abs());
    }
    let err = render(&fig, &dir).expect_err("nothing positive");
    assert!(matches!(err, FigureError::NothingToDraw { .. }), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nan_and_infinity_split_lines() {
    let dir = temp_dir("nan-split");
    let t = times(2000, 10.0);
    let mut y: Vec<f64> = t.iter().map(|t| t.sin()).collect();
    y[500] = f64::NAN;
    y[501] = f64::INFINITY;
    // A run that stops early: the tail is NaN.
    y[1500..].fill(f64::NAN);
    let mut dotted = y.clone();
    dotted[100] = f64::NEG_INFINITY;
    let fig = Figure {
        stem: "fig_nan".into(),
        title: "gaps".into(),
        panels: vec![panel(
            "",
            vec![
                series("", t.clone(), y, Style::Solid),
                series("", t.clone(), dotted.clone(), Style::Dotted),
                series("", t, dotted, Style::Dashed),
            ],
        )],
        columns: 3,
    };
    render(&fig, &dir).expect("renders with gaps");
    let pieces = prepare::geometry(
        &fig.panels[0].series[0],
        &fig.panels[0],
        &prepare::fit(&fig, 0).expect("fits"),
        (1000.0, 300.0),
    );
    assert_eq!(pieces.len(), 2, "broken at the NaN, ended at the tail");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn explicit_range_clips_and_validates() {
    let dir = temp_dir("range");
    let mut fig = example();
    fig.panels[0].x.range = Some((10.0, 20.0));
    render(&fig, &dir).expect("zoomed renders");
    let r = prepare::fit(&fig, 0).expect("fits");
    assert_eq!(r.x, (10.0, 20.0));
    fig.panels[0].y.range = Some((1.0, 1.0));
    assert!(matches!(
        render(&fig, &dir),
        Err(FigureError::BadRange { .. })
    ));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rendering_twice_gives_identical_bytes() {
    let (a, b) = (temp_dir("det-a"), temp_dir("det-b"));
    let fig = example();
    let pa = render(&fig, &a).expect("first");
    let pb = render(&fig, &b).expect("second");
    for (x, y) in pa.iter().zip(&pb) {
        let (bx, by) = (std::fs::read(x).expect("a"), std::fs::read(y).expect("b"));
        assert!(bx == by, "{} differs between renders", x.display());
    }
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}
