//! End-to-end runs of the binary on short scenarios: the files appear and parse, and the numbers
//! in them are the ones the library computes; broken input gives the promised errors.

use std::path::{Path, PathBuf};
use std::process::Command;

use runtime::control::Law;
use upright::scenario::Scenario;
use upright::study::tracked::{Tracked, law_name};

fn upright(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_upright"))
        .args(args)
        .output()
        .expect("the binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("upright-e2e-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A shipped scenario shortened to a few seconds (debug builds are slow), written into `dir`.
fn short(dir: &Path, shipped: &str, stem: &str) -> PathBuf {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(shipped))
        .unwrap()
        .replace("t_end = 70.0", "t_end = 6.0")
        .replace("t_end = 50.0", "t_end = 6.0")
        .replace("window = [5.0, 50.0]", "window = [1.0, 6.0]")
        .replace("count = 50", "count = 3")
        .replace("seeds = [0, 1, 2]", "seeds = [0]");
    assert!(text.contains("t_end = 6.0"), "{shipped} changed shape");
    let path = dir.join(format!("{stem}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Column `header` of a CSV file, as numbers (empty fields as NaN).
fn csv_column(path: &Path, header: &str) -> Vec<f64> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let headers = reader.headers().unwrap().clone();
    let j = headers
        .iter()
        .position(|h| h == header)
        .unwrap_or_else(|| panic!("{} has no column `{header}`: {headers:?}", path.display()));
    reader
        .records()
        .map(|r| {
            let field = r.unwrap()[j].to_string();
            if field.is_empty() {
                f64::NAN
            } else {
                field.parse().unwrap()
            }
        })
        .collect()
}

fn library_run(path: &Path, law: Law) -> (Tracked, (f64, f64)) {
    let setup = Scenario::load(path).unwrap().build().unwrap();
    let inversion = setup.invert().unwrap();
    let run = setup
        .simulate(&inversion, law, &setup.disturbances)
        .unwrap();
    let tracked = Tracked::new(law_name(law), setup.plant.as_ref(), run, &inversion).unwrap();
    (tracked, setup.window)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + b.abs())
}

const STEMS: [&str; 10] = [
    "fig03_desired_outputs",
    "fig04_inversion",
    "fig05_disturbances",
    "fig06_tracking_errors",
    "fig07_states_case1",
    "fig08_transients_case1",
    "fig09_top_view",
    "fig10_states_case2",
    "fig11_transients_case2",
    "fig12_robustness",
];

#[test]
fn report_writes_every_file_with_the_library_numbers() {
    let dir = temp_dir("report");
    let (c1, c2, sw) = (
        short(&dir, "scenarios/case1.toml", "case1"),
        short(&dir, "scenarios/case2.toml", "case2"),
        short(&dir, "scenarios/sweep.toml", "sweep"),
    );
    let out = dir.join("out");
    let (ok, stdout, stderr) = upright(&[
        "report",
        "--out",
        out.to_str().unwrap(),
        "--case1",
        c1.to_str().unwrap(),
        "--case2",
        c2.to_str().unwrap(),
        "--sweep",
        sw.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(ok, "report failed: {stderr}");
    assert!(stdout.contains("wall time"), "{stdout}");

    for stem in STEMS {
        let svg = std::fs::read_to_string(out.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.contains("<svg"), "{stem}.svg is not SVG");
        let png = std::fs::read(out.join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png is not PNG");
        let mut reader = csv::Reader::from_path(out.join(format!("{stem}.csv"))).unwrap();
        let columns = reader.headers().unwrap().len();
        assert!(columns >= 2, "{stem}.csv has {columns} columns");
        let mut rows = 0;
        for record in reader.records() {
            let record = record.unwrap();
            assert_eq!(record.len(), columns, "{stem}.csv has a ragged row");
            rows += 1;
        }
        assert!(rows >= 3, "{stem}.csv has {rows} rows");
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for needle in [
        "LQR gain (41)",
        "ERRATA item 4",
        "Where we differ",
        "fig12_robustness.svg",
    ] {
        assert!(md.contains(needle), "report.md lacks `{needle}`");
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("<svg") && !html.contains("<img src=\"fig"),
        "figures not inlined"
    );
    let anim = std::fs::read_to_string(out.join("animation.html")).unwrap();
    assert!(anim.contains("tracking (42)") && anim.contains("feedback only (43)"));

    // The summary's numbers are the library's, recomputed here through the same scenarios.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for (case, path) in [("case1", &c1), ("case2", &c2)] {
        for (key, law) in [("tracking", Law::Tracking), ("feedback", Law::FeedbackOnly)] {
            let (run, window) = library_run(path, law);
            let ours = run.rms_actuated(window).unwrap();
            let written = summary[case][key]["rms_outputs"].as_f64().unwrap();
            assert!(close(written, ours), "{case} {key}: {written} vs {ours}");
            let tilt = summary[case][key]["rms_tilt"].as_f64().unwrap();
            assert!(close(tilt, run.rms_unactuated(window).unwrap()));
        }
    }
    // Figure 6's CSV holds the same errors.
    let (run, _) = library_run(&c1, Law::Tracking);
    let written = csv_column(
        &out.join("fig06_tracking_errors.csv"),
        "x_e tracking (42) (m)",
    );
    let ours = run.error(0);
    assert_eq!(written.len(), ours.len());
    assert!(written.iter().zip(&ours).all(|(a, b)| close(*a, *b)));
    let k = &summary["gain"]["k"];
    assert!((k[0][4].as_f64().unwrap() + 177.785).abs() < 0.01, "{k}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn simulate_writes_the_run_the_library_computes() {
    let dir = temp_dir("simulate");
    let case = short(&dir, "scenarios/case1.toml", "case1");
    let out = dir.join("run");
    let (ok, stdout, stderr) = upright(&[
        "simulate",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--law",
        "feedback-only",
    ]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let (run, window) = library_run(&case, Law::FeedbackOnly);
    assert!(close(
        summary["rms_actuated"].as_f64().unwrap(),
        run.rms_actuated(window).unwrap()
    ));
    assert_eq!(summary["termination"], "completed");
    let x = csv_column(&out.join("run.csv"), "x (m)");
    let ours = run.state(0);
    assert_eq!(x.len(), ours.len());
    assert!(x.iter().zip(&ours).all(|(a, b)| close(*a, *b)));
    assert!(out.join("states.svg").is_file() && out.join("states.png").is_file());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn invert_writes_the_desired_state_and_reports_convergence() {
    let dir = temp_dir("invert");
    let case = short(&dir, "scenarios/case1.toml", "case1");
    let out = dir.join("inv");
    let (ok, stdout, stderr) = upright(&[
        "invert",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(report["iterations"].as_u64().unwrap() >= 1);
    let setup = Scenario::load(&case).unwrap().build().unwrap();
    let inversion = setup.invert().unwrap();
    let t = csv_column(&out.join("inversion.csv"), "t (s)");
    let xd = csv_column(&out.join("inversion.csv"), "X_d (m)");
    for (i, &s) in t.iter().enumerate().step_by(97) {
        let (z, _) = inversion
            .desired(s, runtime::trajectory::Side::After)
            .unwrap();
        assert!(close(xd[i], z[4]), "X_d at t = {s}");
    }
    // The pre-actuation: the tilt moves before the outputs do.
    let before: f64 = (0..t.len())
        .filter(|&i| t[i] < -0.5)
        .map(|i| xd[i].abs())
        .fold(0.0, f64::max);
    assert!(before > 1e-4, "no pre-actuation before t = 0: {before}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn sweep_marks_falls_as_data() {
    let dir = temp_dir("sweep");
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/sweep.toml"))
            .unwrap()
            .replace("t_end = 50.0", "t_end = 8.0")
            .replace("t_end = 70.0", "t_end = 8.0")
            .replace("window = [5.0, 50.0]", "window = [1.0, 8.0]")
            .replace(
                "levels = { from = 0.05, to = 2.5, count = 50 }",
                "levels = { from = 0.05, to = 40.0, count = 2 }",
            )
            .replace("seeds = [0, 1, 2]", "seeds = [0]");
    let path = dir.join("sweep.toml");
    std::fs::write(&path, text).unwrap();
    let out = dir.join("out");
    let (ok, stdout, stderr) = upright(&[
        "sweep",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["runs"], 2);
    assert_eq!(
        summary["fell"], 1,
        "40 N of disturbance must topple it: {summary}"
    );
    let fell = csv_column(&out.join("fig12_robustness.csv"), "fell at (s)");
    assert!(
        fell[0].is_nan() && fell[1] > 0.0 && fell[1] < 8.0,
        "{fell:?}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_broken_scenario_names_the_key_and_the_line() {
    let dir = temp_dir("broken");
    let path = dir.join("broken.toml");
    std::fs::write(
        &path,
        "model = \"spherical_pendulum\"\n[trajectory]\nkind = \"paper_ellipse\"\n[controller]\nlaw = \"tracking\"\ngain = 3\n",
    )
    .unwrap();
    let (ok, _, stderr) = upright(&["simulate", path.to_str().unwrap()]);
    assert!(!ok);
    assert!(stderr.contains("broken.toml:6:1"), "{stderr}");
    assert!(stderr.contains("controller.gain"), "{stderr}");

    std::fs::write(&path, "model = \"spherical_pendulum\"\n[trajectory]\nkind = \"paper_ellipse\"\n[disturbances]\nrms_additive = -1\n").unwrap();
    let (ok, _, stderr) = upright(&["invert", path.to_str().unwrap()]);
    assert!(!ok);
    assert!(
        stderr.contains("broken.toml:5:") && stderr.contains("disturbances.rms_additive"),
        "{stderr}"
    );

    let (ok, _, stderr) = upright(&["sweep", path.to_str().unwrap()]);
    assert!(!ok && stderr.contains("error"), "{stderr}");
    let (ok, _, stderr) = upright(&["simulate", dir.join("missing.toml").to_str().unwrap()]);
    assert!(!ok && stderr.contains("missing.toml"), "{stderr}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_report_refuses_a_model_it_cannot_draw() {
    let cart = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/cart_pole.toml");
    let dir = temp_dir("report-cart");
    let (ok, _, stderr) = upright(&[
        "report",
        "--out",
        dir.to_str().unwrap(),
        "--case1",
        cart.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(!ok);
    assert!(
        stderr.contains("cart_pole") && stderr.contains("upright simulate"),
        "{stderr}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn lqr_prints_the_corrected_gain() {
    let (ok, stdout, stderr) = upright(&["lqr", "spherical_pendulum"]);
    assert!(ok, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let expect = [-10.0, -10.433, 0.0, 0.0, -177.785, -36.139, 0.0, 0.0];
    for (j, e) in expect.iter().enumerate() {
        let k = v["K"][0][j].as_f64().unwrap();
        assert!(
            (k - e).abs() < 2e-3 * (1.0 + e.abs()),
            "K[0][{j}] = {k}, ERRATA 4: {e}"
        );
    }
    assert!(
        v["closed_loop_eigenvalues"]
            .as_array()
            .unwrap()
            .iter()
            .all(|l| l[0].as_f64().unwrap() < 0.0)
    );
    let (ok, _, stderr) = upright(&["lqr", "spherical_pendulum", "--q", "1,2,3"]);
    assert!(!ok && stderr.contains("--q has 3 values"), "{stderr}");
    let (ok, stdout, _) = upright(&["lqr", "cart_pole", "--r", "2"]);
    assert!(ok, "{stdout}");
}
