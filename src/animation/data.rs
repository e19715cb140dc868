//! The data the page embeds: frames picked from the samples, written as compact JSON.
//!
//! A browser redraws about 60 times a second, and a simulation logs far more samples than a
//! viewer can follow, so the page carries at most [`FRAMES_PER_SECOND`] frames per simulated
//! second, each number with about four significant digits: small enough to open instantly,
//! precise far beyond what a screen pixel shows.

use std::fmt::Write;

use super::Animation;

/// The most frames kept per second of simulated time.
pub(super) const FRAMES_PER_SECOND: f64 = 30.0;

/// The indices of the samples kept as frames: the first sample in each `1 / FRAMES_PER_SECOND`
/// interval of simulated time, and the last sample.
pub(super) fn frames(t: &[f64]) -> Vec<usize> {
    let mut keep = Vec::new();
    let Some(&first) = t.first() else {
        return keep;
    };
    // The factor a hair above 1 keeps samples exactly 1/30 s apart from rounding into one bin.
    let bin = |ti: f64| ((ti - first) * FRAMES_PER_SECOND * (1.0 + 1e-9)).floor();
    let mut last = f64::NEG_INFINITY;
    for (i, &ti) in t.iter().enumerate() {
        let b = bin(ti);
        if b > last {
            keep.push(i);
            last = b;
        }
    }
    if keep.last() != Some(&(t.len() - 1)) {
        keep.push(t.len() - 1);
    }
    keep
}

/// `v` with four significant digits (at most seven decimals), without trailing zeros.
pub(super) fn sig4(v: f64) -> String {
    if !v.is_finite() || v == 0.0 {
        return "0".into();
    }
    let e = v.abs().log10().floor() as i32;
    let decimals = (3 - e).clamp(0, 7) as usize;
    trim(format!("{v:.decimals$}"))
}

/// `v` to the millisecond, without trailing zeros.
pub(super) fn millis(v: f64) -> String {
    trim(format!("{v:.3}"))
}

fn trim(mut s: String) -> String {
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" { "0".into() } else { s }
}

/// A JSON string literal that is also safe inside an HTML `<script>` element.
pub(super) fn json_string(s: &str) -> String {
    serde_json::Value::from(s)
        .to_string()
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026")
}

/// Appends the flat array `[a0, b0, a1, b1, ...]` of the frames `idx` of `pairs`, holding the
/// last finite pair over non-finite ones (the first finite one, or zeros, before any).
fn push_pairs(out: &mut String, pairs: &[[f64; 2]], idx: &[usize]) {
    let mut held = pairs
        .iter()
        .find(|p| p.iter().all(|v| v.is_finite()))
        .copied()
        .unwrap_or([0.0, 0.0]);
    out.push('[');
    for (k, &i) in idx.iter().enumerate() {
        if let Some(p) = pairs.get(i)
            && p.iter().all(|v| v.is_finite())
        {
            held = *p;
        }
        if k > 0 {
            out.push(',');
        }
        let _ = write!(out, "{},{}", sig4(held[0]), sig4(held[1]));
    }
    out.push(']');
}

/// The page's data object: title, L, frame times, cursor, and per run its name, fall time,
/// pivot and tilt.
pub(super) fn json(anim: &Animation) -> String {
    let idx = frames(&anim.t);
    let mut out = String::new();
    let _ = write!(
        out,
        "{{\"title\":{},\"L\":{},\"t\":[",
        json_string(&anim.title),
        sig4(anim.half_length)
    );
    for (k, &i) in idx.iter().enumerate() {
        if k > 0 {
            out.push(',');
        }
        out.push_str(&millis(anim.t[i]));
    }
    out.push_str("],\"cursor\":");
    push_pairs(&mut out, &anim.cursor, &idx);
    out.push_str(",\"runs\":[");
    for (k, run) in anim.runs.iter().enumerate() {
        if k > 0 {
            out.push(',');
        }
        let fell = run.fell_at.map_or("null".to_string(), millis);
        let _ = write!(
            out,
            "{{\"name\":{},\"fell\":{fell},\"pivot\":",
            json_string(&run.name)
        );
        push_pairs(&mut out, &run.pivot, &idx);
        out.push_str(",\"tilt\":");
        push_pairs(&mut out, &run.tilt, &idx);
        out.push('}');
    }
    out.push_str("]}");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short() {
        assert_eq!(sig4(0.0), "0");
        assert_eq!(sig4(1.23456), "1.235");
        assert_eq!(sig4(-0.000123456), "-0.0001235");
        assert_eq!(sig4(1234.56), "1235");
        assert_eq!(sig4(0.5), "0.5");
        assert_eq!(sig4(-1e-12), "0");
        assert_eq!(millis(50.26548), "50.265");
        assert_eq!(millis(2.0), "2");
    }

    #[test]
    fn frames_are_capped_per_second() {
        let t: Vec<f64> = (0..=10_000).map(|i| i as f64 * 1e-3).collect();
        let f = frames(&t);
        assert_eq!(f.first(), Some(&0));
        assert_eq!(f.last(), Some(&10_000));
        assert!(f.len() <= 10 * 30 + 2, "{} frames", f.len());
        assert!(f.len() >= 10 * 30 - 2, "{} frames", f.len());
        // Coarse samples are all kept.
        let coarse: Vec<f64> = (0..10).map(|i| i as f64 * 0.1).collect();
        assert_eq!(frames(&coarse).len(), 10);
    }

    #[test]
    fn strings_cannot_close_the_script() {
        let s = json_string("a</script><b>&\"");
        assert!(!s.contains('<') && !s.contains('>') && !s.contains('&'));
        assert_eq!(
            serde_json::from_str::<String>(&s).ok().as_deref(),
            Some("a</script><b>&\"")
        );
    }
}
