//! Tests of [`write_html`]: the page, its determinism and the input checks.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::*;

/// A fresh file path per test, so that tests running in parallel never share files.
fn temp_file(tag: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    std::env::temp_dir().join(format!(
        "upright-animation-{}-{tag}-{n}.html",
        std::process::id()
    ))
}

/// Two runs following a figure-eight cursor over 20 s at 1 kHz; the second falls at 12 s.
pub(super) fn example() -> Animation {
    let t: Vec<f64> = (0..=20_000).map(|i| i as f64 * 1e-3).collect();
    let cursor: Vec<[f64; 2]> = t
        .iter()
        .map(|&t| [0.5 * (0.4 * t).sin(), 0.25 * (0.8 * t).sin()])
        .collect();
    let run = |name: &str, lag: f64, fell_at: Option<f64>| AnimatedRun {
        name: name.to_string(),
        pivot: t
            .iter()
            .map(|&t| {
                [
                    0.5 * (0.4 * (t - lag)).sin(),
                    0.25 * (0.8 * (t - lag)).sin(),
                ]
            })
            .collect(),
        tilt: t
            .iter()
            .map(|&t| match fell_at {
                Some(f) if t > f => [0.3, 0.0],
                _ => [0.02 * (0.4 * t).cos(), 0.01 * (0.8 * t).cos()],
            })
            .collect(),
        fell_at,
    };
    Animation {
        title: "Case 1: the pendulum <following> the cursor".into(),
        half_length: 0.5,
        t: t.clone(),
        cursor,
        runs: vec![
            run("tracking (42)", 0.0, None),
            run("feedback (43)", 0.3, Some(12.0)),
        ],
    }
}

#[test]
fn page_is_written_with_names_controls_and_no_external_resources() {
    let path = temp_file("page");
    write_html(&example(), &path).expect("writes");
    let html = std::fs::read_to_string(&path).expect("page exists");
    for needle in [
        "tracking (42)",
        "feedback (43)",
        "\"fell\":12",
        "id=\"play\"",
        "id=\"slider\"",
        "id=\"speed\"",
        "4x",
        "&lt;following&gt;",
    ] {
        assert!(html.contains(needle), "page lacks {needle:?}");
    }
    for external in ["src=", "href=", "http://", "https://", "@import"] {
        assert!(!html.contains(external), "page references {external:?}");
    }
    // 20 s at 30 frames per second, not 20 000 samples.
    assert!(html.len() < 120_000, "{} bytes", html.len());
    let _ = std::fs::remove_file(&path);
}

#[test]
fn page_is_deterministic() {
    let (a, b) = (temp_file("det-a"), temp_file("det-b"));
    write_html(&example(), &a).expect("first");
    write_html(&example(), &b).expect("second");
    let (x, y) = (std::fs::read(&a).expect("a"), std::fs::read(&b).expect("b"));
    assert!(x == y, "two writes differ");
    let _ = std::fs::remove_file(&a);
    let _ = std::fs::remove_file(&b);
}

#[test]
fn bad_input_is_rejected_with_a_clear_error() {
    let path = temp_file("bad");
    let mut a = example();
    a.runs[1].tilt.pop();
    let err = write_html(&a, &path).expect_err("mismatch");
    assert!(
        matches!(err, AnimationError::LengthMismatch { .. }),
        "{err}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("feedback (43)") && msg.contains("tilt"),
        "{msg}"
    );

    let mut a = example();
    a.cursor.truncate(3);
    assert!(matches!(
        write_html(&a, &path),
        Err(AnimationError::LengthMismatch { .. })
    ));

    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let mut a = example();
        a.half_length = bad;
        assert!(matches!(
            write_html(&a, &path),
            Err(AnimationError::BadLength { .. })
        ));
    }

    let mut a = example();
    a.runs.clear();
    assert!(matches!(
        write_html(&a, &path),
        Err(AnimationError::Empty { .. })
    ));

    let mut a = example();
    a.t.clear();
    assert!(matches!(
        write_html(&a, &path),
        Err(AnimationError::Empty { .. })
    ));

    let mut a = example();
    a.t[10] = 0.0;
    assert!(matches!(
        write_html(&a, &path),
        Err(AnimationError::BadTime { .. })
    ));
    assert!(!path.exists(), "nothing is written for bad input");
}

#[test]
fn non_finite_samples_hold_the_last_pose() {
    let mut a = example();
    a.runs[0].tilt[5000] = [f64::NAN, 0.0];
    a.runs[0].pivot[0] = [f64::INFINITY, f64::NAN];
    let json = data::json(&a);
    assert!(!json.contains("NaN") && !json.contains("inf"));
    let parsed: serde_json::Value = serde_json::from_str(&json).expect("valid JSON");
    assert_eq!(parsed["runs"][0]["name"], "tracking (42)");
    let frames = parsed["t"].as_array().map_or(0, Vec::len);
    assert_eq!(
        parsed["runs"][1]["pivot"].as_array().map_or(0, Vec::len),
        2 * frames
    );
}
