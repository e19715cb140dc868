//! `report.md`, the same as a self-contained `report.html` (figures inlined), and
//! `summary.json`: the study's numbers beside the paper's, with a sentence for each difference.

use std::fmt::Write as _;
use std::path::Path;

use super::figs::Plate;
use super::summary::{ERRATA_GAIN, RunSummary, Summary, TransientSummary};
use super::{StudyError, write_file};
use crate::scenario::Setup;

/// The paper's numbers the report compares against (Section 5.3 and ERRATA items 4, 10).
pub mod paper {
    /// `r_v` under (35), printed as 1.12 (ERRATA item 10: a componentwise bound, in m/s^2).
    pub const R_V: f64 = 1.12;
    /// The slope of `RMS_xe_ye` against `RMS_Delta_j2` below 0.9 N (m/N).
    pub const SLOPE_OUTPUTS: f64 = 0.75;
    /// The slope of `RMS_Xe_Ye` (m/N).
    pub const SLOPE_TILT: f64 = 0.046;
    /// The disturbance level above which the pendulum falls (N).
    pub const FALL: f64 = 1.6;
}

/// Writes `summary.json`, `report.md` and `report.html` into `out`.
pub fn write(
    out: &Path,
    summary: &Summary,
    plates: &[Plate],
    setups: &[&Setup],
) -> Result<(), StudyError> {
    let json = serde_json::to_string_pretty(summary)
        .map_err(|e| StudyError::Numerics(format!("summary as JSON: {e}")))?;
    write_file(&out.join("summary.json"), &(json + "\n"))?;
    let md = markdown(summary, plates, setups);
    write_file(&out.join("report.md"), &md)?;
    let html = html(&md, out, plates)?;
    write_file(&out.join("report.html"), &html)
}

/// Three decimals, with values that round to zero printed as `0.000` (not `-0.000`).
fn fixed3(x: f64) -> String {
    if x.abs() < 5e-4 {
        "0.000".to_string()
    } else {
        format!("{x:.3}")
    }
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map_or("-".into(), |v| format!("{v:.digits$}"))
}

fn sci(x: Option<f64>) -> String {
    x.map_or("-".into(), |v| format!("{v:.3e}"))
}

fn fell(r: &RunSummary) -> String {
    r.fell_at
        .map_or("stayed up".into(), |t| format!("fell at t = {t:.2} s"))
}

fn transient(t: &Option<TransientSummary>) -> String {
    match t {
        None => "-".into(),
        Some(t) => match t.settles_after {
            None => format!(
                "peak {:.3} m at {:.2} s, not back within {:.1} mm before the end",
                t.peak,
                t.peak_time,
                1e3 * t.threshold
            ),
            Some(d) => format!(
                "peak {:.3} m at {:.2} s, back within {:.1} mm (2 RMS) after {d:.2} s",
                t.peak,
                t.peak_time,
                1e3 * t.threshold
            ),
        },
    }
}

/// Whether `ours` is within `tolerance` (relative) of `theirs`.
fn close(ours: Option<f64>, theirs: f64, tolerance: f64) -> bool {
    ours.is_some_and(|o| ((o - theirs) / theirs).abs() <= tolerance)
}

fn markdown(s: &Summary, plates: &[Plate], setups: &[&Setup]) -> String {
    let mut md = String::new();
    let w = &mut md;
    let _ = writeln!(
        w,
        "# Section 5 of the paper, redone by upright\n\n\
         Exact output tracking of a spherical inverted pendulum by nonlinear stable inversion \
         (Devasia-Chen-Paden) plus LQR feedback: the paper's simulation study, recomputed from \
         the model file `{}` through the generated equations. Every figure has its data beside \
         it as CSV; `summary.json` holds the numbers below.\n",
        setups.first().map_or("?", |s| s.plant.info().source)
    );

    let _ = writeln!(w, "## Scenarios\n");
    let _ = writeln!(
        w,
        "| scenario | model | trajectory | runs | Delta_i1 RMS (N s/m) | Delta_i2 RMS (N) | initial q | horizon (s) | RMS window (s) |\n|---|---|---|---|---|---|---|---|---|"
    );
    for setup in setups {
        let sc = &setup.scenario;
        let runs = match &sc.sweep {
            Some(sweep) => format!(
                "(42) at {} levels of Delta_i2 from {} to {} N, {} seed(s) each",
                sweep.levels.count,
                sweep.levels.from,
                sweep.levels.to,
                sweep.seeds.len()
            ),
            None => "(42) and (43)".to_string(),
        };
        let _ = writeln!(
            w,
            "| {} | {} | {} | {runs} | {} | {} | {:?} | {} to {} | {} to {} |",
            sc.name,
            sc.model,
            sc.trajectory.kind_name(),
            sc.disturbances.rms_multiplicative,
            sc.disturbances.rms_additive,
            setup.q0,
            setup.sim.t0,
            setup.sim.t_end,
            setup.window.0,
            setup.window.1,
        );
    }
    if let Some(setup) = setups.first() {
        let _ = writeln!(w, "\n### Parameters (Table 1)\n");
        let _ = writeln!(
            w,
            "| name | plant | design model (20) | unit | description |\n|---|---|---|---|---|"
        );
        for p in setup.plant.info().parameters {
            let plant = setup.plant.parameter(p.name).unwrap_or(f64::NAN);
            let design = setup.design.parameter(p.name).unwrap_or(f64::NAN);
            let _ = writeln!(
                w,
                "| {} | {plant} | {design} | {} | {} |",
                p.name, p.unit, p.description
            );
        }
    }

    let g = &s.gain;
    let _ = writeln!(w, "\n## LQR gain (41)\n");
    let _ = writeln!(
        w,
        "With A, B of (40), Q = diag(100, 20, 100, 20, 100, 20, 100, 20), R = I, `v = -K z`:\n"
    );
    let _ = writeln!(w, "| row | K (ours) | K (ERRATA item 4) |\n|---|---|---|");
    for (i, row) in g.k.iter().enumerate() {
        let ours: Vec<String> = row.iter().map(|&x| fixed3(x)).collect();
        let errata: Vec<String> = ERRATA_GAIN
            .get(i)
            .map(|r| r.iter().map(|&x| fixed3(x)).collect())
            .unwrap_or_default();
        let _ = writeln!(
            w,
            "| {} | {} | {} |",
            i + 1,
            ours.join(", "),
            errata.join(", ")
        );
    }
    let eig: Vec<String> = g
        .closed_loop_eigenvalues
        .iter()
        .map(|(re, im)| {
            if im.abs() < 1e-9 {
                format!("{re:.3}")
            } else {
                format!(
                    "{re:.3} {} {:.3}i",
                    if *im < 0.0 { "-" } else { "+" },
                    im.abs()
                )
            }
        })
        .collect();
    let _ = writeln!(
        w,
        "\nClosed-loop eigenvalues of A - B K: {}. Relative Riccati residual {:.1e}.",
        eig.join(", "),
        g.riccati_residual
    );

    let inv = &s.inversion;
    let _ = writeln!(w, "\n## Stable inversion (34)\n");
    let _ = writeln!(
        w,
        "Picard iteration on {} nodes over [{:.2}, {:.2}] s: {} coarse and {} fine iterations, \
         contraction rate {}, last change {:.1e}, estimated error {:.1e}, largest midpoint \
         residual of the internal dynamics {:.1e}. Internal eigenvalues (27): {}.",
        inv.nodes,
        inv.window.0,
        inv.window.1,
        inv.coarse_iterations,
        inv.iterations,
        opt(inv.rate, 3),
        inv.change,
        inv.error_estimate,
        inv.residual,
        inv.internal_eigenvalues
            .iter()
            .map(|(re, im)| if im.abs() < 1e-12 {
                format!("{re:.3}")
            } else {
                format!("{re:.3}{im:+.3}i")
            })
            .collect::<Vec<_>>()
            .join(", ")
    );

    let _ = writeln!(w, "\n## Headline numbers beside the paper's\n");
    let _ = writeln!(w, "| quantity | ours | paper |\n|---|---|---|");
    let row = |w: &mut String, q: &str, ours: String, theirs: &str| {
        let _ = writeln!(w, "| {q} | {ours} | {theirs} |");
    };
    row(
        w,
        "LQR gain (41): largest difference to ERRATA item 4, relative",
        opt(g.relative_difference_to_errata, 5),
        "printed without signs (ERRATA 4)",
    );
    row(
        w,
        "r_v, componentwise: sqrt(sum_i (sup_t abs(v_ff,i))^2) (m/s^2)",
        format!("{:.4}", s.r_v.componentwise),
        "1.12",
    );
    row(
        w,
        "r_v, sup_t of the norm of v_ff(t) (m/s^2)",
        format!("{:.4}", s.r_v.sup_norm),
        "- (ERRATA 10: 1.0)",
    );
    for (case, c) in [("Case 1", &s.case1), ("Case 2", &s.case2)] {
        for r in [&c.tracking, &c.feedback] {
            row(
                w,
                &format!("{case}, {}: RMS_xe_ye (49) (m)", r.law),
                sci(r.rms_outputs),
                "not stated (figures only)",
            );
            row(
                w,
                &format!("{case}, {}: RMS_Xe_Ye (50) (m)", r.law),
                sci(r.rms_tilt),
                "not stated",
            );
            row(
                w,
                &format!("{case}, {}: RMS_FxFy (48) (N)", r.law),
                sci(r.rms_inputs),
                "not stated",
            );
            row(
                w,
                &format!("{case}, {}: outcome", r.law),
                fell(r),
                "stayed up",
            );
            row(
                w,
                &format!("{case}, {}: transient after t = 0", r.law),
                transient(&r.transient_start),
                "visible (Fig. 8/11)",
            );
            row(
                w,
                &format!("{case}, {}: transient after t = 16 pi", r.law),
                transient(&r.transient_kink),
                "visible (Fig. 8/11)",
            );
        }
    }
    let sw = &s.sweep;
    row(
        w,
        "sweep: slope of RMS_xe_ye against RMS_Delta12,22 (47), below 0.9 N (m/N)",
        opt(sw.slope_outputs, 3),
        "about 0.75",
    );
    row(
        w,
        "sweep: slope of RMS_Xe_Ye against RMS_Delta12,22 (47), below 0.9 N (m/N)",
        opt(sw.slope_tilt, 4),
        "about 0.046",
    );
    row(
        w,
        "sweep: lowest RMS_Delta12,22 at which a run fell (N)",
        opt(sw.first_fall, 3),
        "about 1.6",
    );
    row(
        w,
        "sweep: RMS_Delta12,22 from which every run fell (N)",
        opt(sw.all_fall, 3),
        "-",
    );
    row(
        w,
        "sweep: largest RMS_Xe_Ye of a run that stayed up (m)",
        opt(sw.largest_tilt_standing, 4),
        "about 0.074 (0.046 m/N x 1.6 N)",
    );
    row(
        w,
        "sweep: runs (fell)",
        format!("{} ({})", sw.runs, sw.fell),
        "-",
    );

    let _ = writeln!(w, "\n### Where we differ, and why\n");
    let mut notes = Vec::new();
    if !close(Some(s.r_v.componentwise), paper::R_V, 0.01) {
        notes.push(format!(
            "r_v: our componentwise bound is {:.3}, not 1.12, because the trajectory in the scenario is not the paper's (35).",
            s.r_v.componentwise
        ));
    }
    notes.push(format!(
        "r_v: the paper's 1.12 is the componentwise bound sqrt(0.5^2 + 1^2) in m/s^2, not newtons; the true sup of |v_ff| is {:.3} m/s^2 (ERRATA items 5, 10).",
        s.r_v.sup_norm
    ));
    let frequencies = "the paper gives the form (44)-(45) of the disturbances but not their frequencies or phases; ours are fixed in runtime::disturbance (w_ck = 0.4 k + 0.15 c rad/s, k = 1..5, golden-ratio phases), and how much of a disturbance gets through the closed loop depends on its frequency";
    if !close(sw.slope_outputs, paper::SLOPE_OUTPUTS, 0.15)
        || !close(sw.slope_tilt, paper::SLOPE_TILT, 0.15)
    {
        notes.push(format!(
            "Slopes ({} and {} m/N against the paper's 0.75 and 0.046, both against RMS_Delta12,22 of (47), which is sqrt(2) times the per-channel level): {frequencies}.",
            opt(sw.slope_outputs, 3),
            opt(sw.slope_tilt, 4)
        ));
    }
    if !close(sw.first_fall, paper::FALL, 0.15) {
        notes.push(format!(
            "Falling level ({} N of RMS_Delta12,22 against about 1.6 N): {frequencies}. The pendulum falls once the tilt is shaken too hard: the largest RMS_Xe_Ye of a run that stayed up is {} m, while the paper's numbers put its fall at about 0.046 m/N x 1.6 N = {:.3} m, so both fall at a similar tilt; with {} seed(s) per level the boundary is a range, not a point.",
            opt(sw.first_fall, 2),
            opt(sw.largest_tilt_standing, 3),
            paper::SLOPE_TILT * paper::FALL,
            sw.seeds,
        ));
    }
    notes.push(
        "Case RMS values: the paper shows Figures 6-11 but quotes no RMS for Case 1 or 2; the comparison there is by eye (transients at 0 and 16 pi, (42) well below (43)).".to_string(),
    );
    for n in notes {
        let _ = writeln!(w, "- {n}");
    }

    let _ = writeln!(w, "\n## Figures\n");
    for p in plates {
        let _ = writeln!(
            w,
            "### {}\n\n![{}]({}.svg)\n\nData: [{}.csv]({}.csv), picture also as [PNG]({}.png).\n",
            p.figure.title,
            p.figure.title,
            p.figure.stem,
            p.figure.stem,
            p.figure.stem,
            p.figure.stem
        );
    }
    let _ = writeln!(
        w,
        "An animation of Case 1, (42) beside (43), from above and in perspective: [animation.html](animation.html).\n"
    );

    let t = &s.timings;
    let _ = writeln!(w, "## Wall time\n");
    let _ = writeln!(
        w,
        "inversion {:.3} s, Case 1 and 2 simulations {:.3} s, sweep {:.3} s, figures/tables/animation {:.3} s; whole job {:.3} s.",
        t.inversion_s, t.simulations_s, t.sweep_s, t.figures_s, t.total_s
    );
    md
}

/// The markdown as one self-contained HTML page: the figures' SVG inlined where the markdown
/// links them.
fn html(md: &str, out: &Path, plates: &[Plate]) -> Result<String, StudyError> {
    let parser = pulldown_cmark::Parser::new_ext(md, pulldown_cmark::Options::ENABLE_TABLES);
    let mut body = String::new();
    pulldown_cmark::html::push_html(&mut body, parser);
    for p in plates {
        let needle = format!("<img src=\"{}.svg\"", p.figure.stem);
        let Some(start) = body.find(&needle) else {
            continue;
        };
        let Some(len) = body[start..].find("/>") else {
            continue;
        };
        let path = out.join(format!("{}.svg", p.figure.stem));
        let svg =
            std::fs::read_to_string(&path).map_err(|source| StudyError::Io { path, source })?;
        let svg = match svg.find("<svg") {
            Some(i) => &svg[i..],
            None => &svg[..],
        };
        body.replace_range(
            start..start + len + 2,
            &format!("<div class=\"figure\">{svg}</div>"),
        );
    }
    Ok(format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>upright: Section 5 redone</title>\n<style>\n\
         body {{ font-family: sans-serif; max-width: 1250px; margin: 2em auto; padding: 0 1em; line-height: 1.45; }}\n\
         table {{ border-collapse: collapse; margin: 1em 0; font-size: 0.92em; }}\n\
         th, td {{ border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: left; }}\n\
         th {{ background: #eee; }}\n\
         .figure svg {{ max-width: 100%; height: auto; }}\n\
         code {{ background: #f3f3f3; padding: 0 0.2em; }}\n\
         </style>\n</head>\n<body>\n{body}</body>\n</html>\n"
    ))
}
