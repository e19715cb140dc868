//! The paper's Figures 3-12 as [`Figure`] descriptions, each with the table of the data it
//! shows (written beside it as CSV).

use std::f64::consts::PI;

use runtime::MechanicalModel;
use runtime::disturbance::Disturbances;
use runtime::inversion::Inversion;
use runtime::trajectory::Side;

use super::StudyError;
use super::sweep::Sweep;
use super::tracked::Tracked;
use crate::figures::{Axis, Figure, Panel, Scale, Series, Style};
use crate::table::Table;

/// A figure and the data behind it.
pub struct Plate {
    /// What to draw.
    pub figure: Figure,
    /// What to write as `<stem>.csv`.
    pub table: Table,
}

/// Labels for any model's state `z = (xi, zeta)`: coordinate names, primed for velocities,
/// with the units the model file gives (`coords { x [m] }`; "SI" where it gives none).
pub fn generic_labels(info: &runtime::ModelInfo) -> Vec<(String, String)> {
    info.actuated
        .iter()
        .chain(info.unactuated)
        .flat_map(|&c| {
            let name = info.coordinates[c];
            let unit = match info.coordinate_units.get(c).copied().unwrap_or("") {
                "" => "SI",
                u => u,
            };
            [
                (name.to_string(), unit.to_string()),
                (format!("{name}'"), format!("{unit}/s")),
            ]
        })
        .collect()
}

/// When the paper's profile (36) stops: its second kink.
pub const KINK: f64 = 16.0 * PI;

fn axis(label: &str) -> Axis {
    Axis {
        label: label.to_string(),
        scale: Scale::Linear,
        range: None,
    }
}

fn series(name: &str, x: &[f64], y: Vec<f64>, style: Style, color: usize) -> Series {
    Series {
        name: name.to_string(),
        x: x.to_vec(),
        y,
        style,
        color: Some(color),
    }
}

fn panel(title: &str, x: &str, y: &str, series: Vec<Series>) -> Panel {
    Panel {
        title: title.to_string(),
        x: axis(x),
        y: axis(y),
        series,
        equal_aspect: false,
        vlines: vec![0.0, KINK],
    }
}

/// Times from `t0` to `t1` with spacing (close to) `dt`, both ends included.
pub fn times(t0: f64, t1: f64, dt: f64) -> Vec<f64> {
    let n = (((t1 - t0) / dt).round() as usize).max(1);
    (0..=n)
        .map(|i| t0 + (t1 - t0) * i as f64 / n as f64)
        .collect()
}

/// Figure 3: the desired outputs (35)-(36) and their first two derivatives.
pub fn fig03(inversion: &Inversion, t_end: f64) -> Result<Plate, StudyError> {
    let (t0, _) = inversion.window();
    let t = times(t0.min(-5.0), t_end, 0.01);
    let traj = inversion.trajectory();
    let m = traj.dim();
    let mut rows = vec![vec![Vec::with_capacity(t.len()); m]; 3];
    let mut y = vec![0.0; 3 * m];
    for &s in &t {
        traj.eval_into(s, Side::After, 2, &mut y)
            .map_err(|e| StudyError::Numerics(format!("desired outputs at t = {s}: {e}")))?;
        for (order, row) in rows.iter_mut().enumerate() {
            for (c, col) in row.iter_mut().enumerate() {
                col.push(y[order * m + c]);
            }
        }
    }
    let names = ["x_d", "y_d"];
    let units = ["m", "m/s", "m/s^2"];
    let primes = ["", "'", "''"];
    let titles = ["desired outputs", "their velocities", "their accelerations"];
    let mut table = Table::new().col("t (s)", t.clone());
    let mut panels = Vec::new();
    for order in 0..3 {
        let mut s = Vec::new();
        for (c, values) in rows[order].iter().enumerate() {
            let name = format!("{}{}", names.get(c).unwrap_or(&"y_d"), primes[order]);
            table = table.col(&format!("{name} ({})", units[order]), values.clone());
            s.push(series(&name, &t, values.clone(), Style::Solid, c));
        }
        panels.push(panel(
            titles[order],
            "t (s)",
            &format!("({})", units[order]),
            s,
        ));
    }
    Ok(Plate {
        figure: Figure {
            stem: "fig03_desired_outputs".into(),
            title: "Figure 3: desired outputs (35)-(36) and their derivatives".into(),
            panels,
            columns: 1,
        },
        table,
    })
}

/// The inversion sampled at `t`: columns `z_d` (`2n`), then `v_ff` (`k`), then
/// `u_ff = H11^-1 (v_ff - H12)` of `design` (`k`), one entry per time. Figure 4 and
/// `upright invert` both show these.
pub fn inversion_columns(
    inversion: &Inversion,
    design: &dyn MechanicalModel,
    t: &[f64],
) -> Result<Vec<Vec<f64>>, StudyError> {
    let dim = inversion.state_dim();
    let k = inversion.input_dim();
    let (mut z, mut v, mut u) = (vec![0.0; dim], vec![0.0; k], vec![0.0; k]);
    let mut cols = vec![Vec::with_capacity(t.len()); dim + 2 * k];
    for &s in t {
        let fail = |e: runtime::inversion::InversionError| {
            StudyError::Numerics(format!("inversion at t = {s}: {e}"))
        };
        inversion
            .desired_into(s, Side::After, &mut z, &mut v)
            .map_err(fail)?;
        inversion
            .feedforward_input(design, s, Side::After, &mut u)
            .map_err(fail)?;
        for (c, x) in z.iter().chain(&v).chain(&u).enumerate() {
            cols[c].push(*x);
        }
    }
    Ok(cols)
}

/// A model's input unit, "SI" where the model file gives none.
pub fn input_unit(info: &runtime::ModelInfo, i: usize) -> &'static str {
    match info.input_units.get(i).copied().unwrap_or("") {
        "" => "SI",
        u => u,
    }
}

/// Figure 4: the feedforward `v_ff`, the input `u_ff = H11^-1 (v_ff - H12)` it takes, and the
/// internal dynamics `zeta_d` from the inversion (34), with the pre-actuation before `t = 0`.
pub fn fig04(inversion: &Inversion, design: &dyn MechanicalModel) -> Result<Plate, StudyError> {
    let (t0, t1) = inversion.window();
    let t = times(t0, t1, 0.01);
    let dim = inversion.state_dim();
    let k = inversion.input_dim();
    let cols = inversion_columns(inversion, design, &t)?;
    let info = design.info();
    let labels = generic_labels(info);
    let mut table = Table::new().col("t (s)", t.clone());
    let mut ff = Vec::new();
    let mut force = Vec::new();
    for a in 0..k {
        let (out, unit) = &labels[2 * a];
        let vname = format!("v_ff,{out}");
        table = table.col(&format!("{vname} ({unit}/s^2)"), cols[dim + a].clone());
        ff.push(series(&vname, &t, cols[dim + a].clone(), Style::Solid, a));
        let uname = format!("{}_ff", info.inputs.get(a).copied().unwrap_or("u"));
        table = table.col(
            &format!("{uname} ({})", input_unit(info, a)),
            cols[dim + k + a].clone(),
        );
        force.push(series(
            &uname,
            &t,
            cols[dim + k + a].clone(),
            Style::Solid,
            a,
        ));
    }
    let mut positions = Vec::new();
    let mut velocities = Vec::new();
    for (j, values) in cols.iter().enumerate().take(dim).skip(2 * k) {
        let (name, unit) = &labels[j];
        let label = format!("{name}_d");
        table = table.col(&format!("{label} ({unit})"), values.clone());
        let s = series(&label, &t, values.clone(), Style::Solid, (j - 2 * k) / 2);
        if j % 2 == 0 {
            positions.push(s);
        } else {
            velocities.push(s);
        }
    }
    Ok(Plate {
        figure: Figure {
            stem: "fig04_inversion".into(),
            title: format!(
                "Figure 4: feedforward and internal dynamics from stable inversion (pre-actuation from t = {t0:.1} s)"
            ),
            panels: vec![
                panel("feedforward v_ff = y_d''", "t (s)", "v_ff (m/s^2)", ff),
                panel(
                    "feedforward force u_ff = H11^-1 (v_ff - H12)",
                    "t (s)",
                    "u_ff (N)",
                    force,
                ),
                panel(
                    "desired tilt (internal dynamics)",
                    "t (s)",
                    "(m)",
                    positions,
                ),
                panel("desired tilt rates", "t (s)", "(m/s)", velocities),
            ],
            columns: 2,
        },
        table,
    })
}

/// Figure 5: the disturbance signals `Delta_ij` (44)-(45) of Case 1 and Case 2.
pub fn fig05(
    cases: &[(&str, &Disturbances)],
    coordinates: &[&str],
    t_end: f64,
) -> Result<Plate, StudyError> {
    let t = times(0.0, t_end, 0.02);
    let mut table = Table::new().col("t (s)", t.clone());
    let mut panels = Vec::new();
    for (case, d) in cases {
        let mut signals = vec![Vec::with_capacity(t.len()); d.channels()];
        for &s in &t {
            let delta = d.delta(s);
            for (c, x) in delta.iter().enumerate() {
                signals[c].push(*x);
            }
        }
        let (mut mult, mut add) = (Vec::new(), Vec::new());
        for (i, map) in d.map().iter().enumerate() {
            let coord = coordinates.get(i).copied().unwrap_or("?");
            if let Some(c) = map.multiplicative {
                let name = format!("Delta_{}1 (on {coord}')", i + 1);
                table = table.col(&format!("{case} {name} (N s/m)"), signals[c].clone());
                mult.push(series(&name, &t, signals[c].clone(), Style::Solid, i));
            }
            if let Some(c) = map.additive {
                let name = format!("Delta_{}2 (on {coord})", i + 1);
                table = table.col(&format!("{case} {name} (N)"), signals[c].clone());
                add.push(series(&name, &t, signals[c].clone(), Style::Solid, i));
            }
        }
        let mut p1 = panel(&format!("{case}: Delta_i1"), "t (s)", "(N s/m)", mult);
        let mut p2 = panel(&format!("{case}: Delta_i2"), "t (s)", "(N)", add);
        p1.vlines.clear();
        p2.vlines.clear();
        panels.push(p1);
        panels.push(p2);
    }
    Ok(Plate {
        figure: Figure {
            stem: "fig05_disturbances".into(),
            title: "Figure 5: exogenous disturbances (44)-(45)".into(),
            panels,
            columns: 2,
        },
        table,
    })
}

/// Figure 6: the output tracking errors of (42) against (43).
pub fn fig06(runs: &[&Tracked], case: &str) -> Plate {
    let mut table = Table::new();
    let mut panels = Vec::new();
    for (p, &(j, name)) in [(0, "x_e"), (2, "y_e")].iter().enumerate() {
        let mut s = Vec::new();
        for (r, run) in runs.iter().enumerate() {
            let e = run.error(j);
            if p == 0 {
                table = table.col(&format!("t {} (s)", run.name), run.t.clone());
            }
            table = table.col(&format!("{name} {} (m)", run.name), e.clone());
            let style = if r == 0 { Style::Solid } else { Style::Dashed };
            s.push(series(&run.name, &run.t, e, style, r));
        }
        panels.push(panel(
            &format!("{name} = {} - {}_d", &name[..1], &name[..1]),
            "t (s)",
            &format!("{name} (m)"),
            s,
        ));
    }
    Plate {
        figure: Figure {
            stem: "fig06_tracking_errors".into(),
            title: format!("Figure 6: output tracking errors in {case}, (42) against (43)"),
            panels,
            columns: 1,
        },
        table: table.padded(),
    }
}

/// Figures 7 and 10: every state against its reference.
pub fn states(run: &Tracked, labels: &[(String, String)], stem: &str, title: &str) -> Plate {
    let mut table = Table::new().col("t (s)", run.t.clone());
    let mut panels = Vec::new();
    for (j, (name, unit)) in labels.iter().enumerate().take(run.dim) {
        let (name, unit) = (name.as_str(), unit.as_str());
        let (z, zd) = (run.state(j), run.desired(j));
        table = table
            .col(&format!("{name} ({unit})"), z.clone())
            .col(&format!("{name}_d ({unit})"), zd.clone());
        panels.push(panel(
            &format!("{name} and {name}_d"),
            "t (s)",
            &format!("{name} ({unit})"),
            vec![
                series(name, &run.t, z, Style::Solid, 0),
                series(&format!("{name}_d"), &run.t, zd, Style::Dashed, 1),
            ],
        ));
    }
    Plate {
        figure: Figure {
            stem: stem.into(),
            title: title.into(),
            panels,
            columns: 2,
        },
        table,
    }
}

/// Figures 8 and 11: the transients after `t = 0` and after the kink at `16 pi`, positions
/// against their references.
pub fn transients(run: &Tracked, labels: &[(String, String)], stem: &str, title: &str) -> Plate {
    let mut panels = Vec::new();
    let mut table = Table::new();
    for (w, &(from, to, label)) in [
        (-1.0, 8.0, "after t = 0"),
        (KINK - 1.0, KINK + 9.0, "after t = 16 pi"),
    ]
    .iter()
    .enumerate()
    {
        let range: Vec<usize> = (0..run.t.len())
            .filter(|&i| run.t[i] >= from && run.t[i] <= to)
            .collect();
        // A short or fallen run may not reach the kink: nothing to show there.
        if range.len() < 2 {
            continue;
        }
        let t: Vec<f64> = range.iter().map(|&i| run.t[i]).collect();
        table = table.col(&format!("t {label} (s)"), t.clone());
        for group in [[0usize, 2], [4, 6]] {
            let mut s = Vec::new();
            for (c, &j) in group.iter().enumerate() {
                if j >= run.dim {
                    continue;
                }
                let (name, unit) = (labels[j].0.as_str(), labels[j].1.as_str());
                let z: Vec<f64> = range.iter().map(|&i| run.z[i * run.dim + j]).collect();
                let zd: Vec<f64> = range.iter().map(|&i| run.z_d[i * run.dim + j]).collect();
                table = table
                    .col(&format!("{name} {label} ({unit})"), z.clone())
                    .col(&format!("{name}_d {label} ({unit})"), zd.clone());
                s.push(series(name, &t, z, Style::Solid, c));
                s.push(series(&format!("{name}_d"), &t, zd, Style::Dashed, c));
            }
            let what = if group[0] == 0 { "outputs" } else { "tilt" };
            let mut p = panel(&format!("{what} {label}"), "t (s)", "(m)", s);
            p.vlines = vec![if w == 0 { 0.0 } else { KINK }];
            panels.push(p);
        }
    }
    Plate {
        figure: Figure {
            stem: stem.into(),
            title: title.into(),
            panels,
            columns: 2,
        },
        table: table.padded(),
    }
}

/// Figure 9: a top view of the pivot's and the centre of mass's paths against the cursor, one
/// panel per run, with the pendulum drawn every `every` seconds.
pub fn fig09(runs: &[&Tracked], every: f64) -> Plate {
    let mut panels = Vec::new();
    let mut table = Table::new();
    for run in runs {
        let (x, y) = (run.state(0), run.state(2));
        let (tx, ty) = (run.state(4), run.state(6));
        let com_x: Vec<f64> = x.iter().zip(&tx).map(|(a, b)| a + b).collect();
        let com_y: Vec<f64> = y.iter().zip(&ty).map(|(a, b)| a + b).collect();
        let (xd, yd) = (run.desired(0), run.desired(2));
        let dt = match run.t.as_slice() {
            [a, b, ..] => b - a,
            _ => every,
        };
        let stride = ((every / dt.max(1e-9)).round() as usize).max(1);
        let snap = |v: &[f64]| v.iter().step_by(stride).copied().collect::<Vec<f64>>();
        table = table
            .col(&format!("x {} (m)", run.name), x.clone())
            .col(&format!("y {} (m)", run.name), y.clone())
            .col(&format!("x + X {} (m)", run.name), com_x.clone())
            .col(&format!("y + Y {} (m)", run.name), com_y.clone())
            .col(&format!("x_d {} (m)", run.name), xd.clone())
            .col(&format!("y_d {} (m)", run.name), yd.clone());
        let mut p = panel(
            &format!("{}: top view", run.name),
            "x (m)",
            "y (m)",
            vec![
                series("cursor (x_d, y_d)", &xd, yd.clone(), Style::Dashed, 2),
                series("pivot (x, y)", &x, y.clone(), Style::Solid, 0),
                series(
                    "centre of mass (x + X, y + Y)",
                    &com_x,
                    com_y.clone(),
                    Style::Dotted,
                    1,
                ),
                series(
                    &format!("pivot every {every} s"),
                    &snap(&x),
                    snap(&y),
                    Style::Markers,
                    0,
                ),
                series(
                    &format!("cursor every {every} s"),
                    &snap(&xd),
                    snap(&yd),
                    Style::Markers,
                    2,
                ),
            ],
        );
        p.equal_aspect = true;
        p.vlines.clear();
        panels.push(p);
    }
    Plate {
        figure: Figure {
            stem: "fig09_top_view".into(),
            title: "Figure 9: the pendulum following the cursor, seen from above (Case 1)".into(),
            panels,
            columns: 2,
        },
        table: table.padded(),
    }
}

/// Figure 12: RMS errors and SNR against the disturbance level.
pub fn fig12(sweep: &Sweep) -> Plate {
    let pts = &sweep.points;
    let get = |f: fn(&super::sweep::SweepPoint) -> Option<f64>| -> Vec<f64> {
        pts.iter().map(|p| f(p).unwrap_or(f64::NAN)).collect()
    };
    let level: Vec<f64> = pts.iter().map(|p| p.rms_delta).collect();
    let (rx, rt, rf, snr) = (
        get(|p| p.rms_outputs),
        get(|p| p.rms_tilt),
        get(|p| p.rms_inputs),
        get(|p| p.snr_db),
    );
    let fell: Vec<f64> = get(|p| p.fell_at);
    let table = Table::new()
        .col(
            "RMS Delta_12 = RMS Delta_22 (N)",
            pts.iter().map(|p| p.level).collect(),
        )
        .col("RMS_Delta12,22 (47) (N)", level.clone())
        .col("seed", pts.iter().map(|p| p.seed as f64).collect())
        .col("RMS_xe_ye (m)", rx.clone())
        .col("RMS_Xe_Ye (m)", rt.clone())
        .col("RMS_FxFy (N)", rf)
        .col("SNR (dB)", snr.clone())
        .col("fell at (s)", fell.clone());
    // Means over the seeds that stayed up, for the lines; every run is also a marker.
    let mut levels: Vec<f64> = level.clone();
    levels.dedup();
    let mean = |v: &[f64]| -> Vec<f64> {
        levels
            .iter()
            .map(|&l| {
                let vals: Vec<f64> = (0..pts.len())
                    .filter(|&i| level[i] == l && v[i].is_finite())
                    .map(|i| v[i])
                    .collect();
                if vals.is_empty() {
                    f64::NAN
                } else {
                    vals.iter().sum::<f64>() / vals.len() as f64
                }
            })
            .collect()
    };
    let fell_levels: Vec<f64> = (0..pts.len())
        .filter(|&i| fell[i].is_finite())
        .map(|i| level[i])
        .collect();
    let mut a = panel(
        "(a) RMS tracking errors over [5, 50] s",
        "RMS_Delta12,22 of (47) = sqrt(2) RMS Delta_12 (N)",
        "RMS (m)",
        vec![
            series(
                "RMS_xe_ye (mean over seeds)",
                &levels,
                mean(&rx),
                Style::Solid,
                0,
            ),
            series(
                "RMS_xe_ye (each seed)",
                &level,
                rx.clone(),
                Style::Markers,
                0,
            ),
            series(
                "RMS_Xe_Ye (mean over seeds)",
                &levels,
                mean(&rt),
                Style::Solid,
                1,
            ),
            series("RMS_Xe_Ye (each seed)", &level, rt, Style::Markers, 1),
        ],
    );
    a.vlines = sweep.first_fall.into_iter().collect();
    if !fell_levels.is_empty() {
        a.series.push(series(
            "fell (RMS undefined)",
            &fell_levels,
            vec![0.0; fell_levels.len()],
            Style::Markers,
            5,
        ));
    }
    let mut b = panel(
        "(b) control signal-to-noise ratio",
        "RMS_Delta12,22 of (47) (N, log scale)",
        "SNR (dB)",
        vec![
            series(
                "SNR (mean over seeds)",
                &levels,
                mean(&snr),
                Style::Solid,
                3,
            ),
            series("SNR (each seed)", &level, snr, Style::Markers, 3),
        ],
    );
    b.x.scale = Scale::Log10;
    b.vlines = sweep.first_fall.into_iter().collect();
    Plate {
        figure: Figure {
            stem: "fig12_robustness".into(),
            title: "Figure 12: robustness against additive disturbances (initial state (52))"
                .into(),
            panels: vec![a, b],
            columns: 2,
        },
        table,
    }
}
