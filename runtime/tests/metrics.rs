//! RMS metrics (45), (47)-(50), SNR and transient measures on signals with known values.

use std::f64::consts::PI;

use runtime::metrics::{
    MetricsError, magnitude, max_abs, mean_square, rms, rms_delta_12_22, rms_error_pair, rms_pair,
    snr_db, transient,
};

fn uniform(t0: f64, t1: f64, n: usize) -> Vec<f64> {
    (0..=n)
        .map(|i| t0 + (t1 - t0) * i as f64 / n as f64)
        .collect()
}

#[test]
fn sine_over_whole_periods() {
    // RMS of a sin(w t) over whole periods is a / sqrt(2); the trapezoid rule is exact to
    // rounding for a periodic integrand over whole periods.
    let (a, w) = (0.7, 2.0);
    let t = uniform(0.0, 10.0 * PI, 4000);
    let y: Vec<f64> = t.iter().map(|s| a * (w * s).sin()).collect();
    let r = rms(&t, &y, 0.0, 10.0 * PI).unwrap();
    assert!((r - a / 2f64.sqrt()).abs() < 1e-13, "{r}");
    // (48): (a sin, a cos) has RMS a.
    let z: Vec<f64> = t.iter().map(|s| a * (w * s).cos()).collect();
    let r2 = rms_pair(&t, &y, &z, 0.0, 10.0 * PI).unwrap();
    assert!((r2 - a).abs() < 1e-13, "{r2}");
}

#[test]
fn constant_and_linear_signals() {
    let t = uniform(0.0, 2.0, 10);
    let c = vec![-3.0; t.len()];
    assert!((rms(&t, &c, 0.0, 2.0).unwrap() - 3.0).abs() < 1e-14);
    // A window that cuts intervals: still exact for a constant.
    assert!((rms(&t, &c, 0.13, 1.77).unwrap() - 3.0).abs() < 1e-14);

    // y = t on a non-uniform grid, window [0.25, 0.75] off the grid:
    // ms = (0.75^3 - 0.25^3) / 3 / 0.5; the trapezoid error is O(h^2).
    let t: Vec<f64> = (0..=2000).map(|i| (i as f64 / 2000.0).powi(2)).collect();
    let ms = mean_square(&t, &t, 0.25, 0.75).unwrap();
    let exact = (0.75f64.powi(3) - 0.25f64.powi(3)) / 3.0 / 0.5;
    assert!((ms - exact).abs() < 1e-6 * exact, "{ms} vs {exact}");
}

#[test]
fn tracking_errors_and_snr() {
    // (49): x - x_d = 0.01 sin t, y - y_d = 0.02 over whole periods:
    // RMS = sqrt(0.01^2 / 2 + 0.02^2).
    let t = uniform(0.0, 4.0 * PI, 2000);
    let x_d: Vec<f64> = t.iter().map(|s| 2.0 * (1.0 - (0.5 * s).cos())).collect();
    let x: Vec<f64> = t
        .iter()
        .zip(&x_d)
        .map(|(s, d)| d + 0.01 * s.sin())
        .collect();
    let y_d: Vec<f64> = t.iter().map(|s| 4.0 * (0.5 * s).sin()).collect();
    let y: Vec<f64> = y_d.iter().map(|d| d + 0.02).collect();
    let r = rms_error_pair(&t, &x, &x_d, &y, &y_d, 0.0, 4.0 * PI).unwrap();
    let exact = (0.01f64.powi(2) / 2.0 + 0.02f64.powi(2)).sqrt();
    assert!((r - exact).abs() < 1e-12, "{r} vs {exact}");

    // (47) and the SNR of Section 5.3.
    assert!((rms_delta_12_22(0.3, 0.4) - 0.5).abs() < 1e-15);
    assert!((snr_db(5.0, 0.5).unwrap() - 20.0).abs() < 1e-12);
    assert!((snr_db(0.5, 0.5).unwrap()).abs() < 1e-12);
    assert!(matches!(
        snr_db(0.0, 0.5),
        Err(MetricsError::NotPositive {
            argument: "rms_control",
            ..
        })
    ));
    assert!(matches!(
        snr_db(1.0, f64::NAN),
        Err(MetricsError::NotPositive { .. })
    ));
}

#[test]
fn peak_and_time_below_a_threshold() {
    // e(t) = 0.1 exp(-t): peak 0.1 at t = 0; below 1 mm from t = ln 100.
    let t = uniform(0.0, 10.0, 20_000);
    let e: Vec<f64> = t.iter().map(|s| 0.1 * (-s).exp()).collect();
    let (peak, at) = max_abs(&t, &e, 0.0, 10.0).unwrap();
    assert_eq!((peak, at), (0.1, 0.0));
    let tr = transient(&t, &e, 0.0, 10.0, 1e-3).unwrap();
    let want = 100f64.ln();
    assert!((tr.below_after_peak.unwrap() - want).abs() < 1e-6);
    assert!((tr.settled.unwrap() - want).abs() < 1e-6);
    assert!((tr.settling_duration(0.0).unwrap() - want).abs() < 1e-6);

    // e(t) = -t exp(-t) (negative, rising then decaying): peak e^-1 at t = 1; |e| < 1e-3 from
    // the root of t e^-t = 1e-3 beyond the peak.
    let e: Vec<f64> = t.iter().map(|s| -s * (-s).exp()).collect();
    let tr = transient(&t, &e, 0.0, 10.0, 1e-3).unwrap();
    assert!((tr.peak - (-1f64).exp()).abs() < 1e-8);
    assert!((tr.peak_time - 1.0).abs() < 1e-3);
    let mut root = 9.0_f64;
    for _ in 0..50 {
        root -= (root * (-root).exp() - 1e-3) / ((1.0 - root) * (-root).exp());
    }
    assert!(
        (tr.below_after_peak.unwrap() - root).abs() < 1e-6,
        "{tr:?} vs {root}"
    );
    assert!((tr.settled.unwrap() - root).abs() < 1e-6);
    // A window that ends before the error settles.
    let tr = transient(&t, &e, 0.0, 5.0, 1e-3).unwrap();
    assert_eq!((tr.below_after_peak, tr.settled), (None, None));
    // Always below: settled from the start.
    let small = vec![1e-4; t.len()];
    let tr = transient(&t, &small, 2.0, 8.0, 1e-3).unwrap();
    assert_eq!(tr.settled, Some(2.0));
    assert_eq!(tr.below_after_peak, Some(tr.peak_time));
    // A brief excursion above the threshold after settling once: `settled` is the last
    // crossing, `below_after_peak` the first after the peak.
    let bump: Vec<f64> = t
        .iter()
        .map(|&s| 0.1 * (-s).exp() + if (7.0..7.5).contains(&s) { 2e-3 } else { 0.0 })
        .collect();
    let tr = transient(&t, &bump, 0.0, 10.0, 1e-3).unwrap();
    assert!((tr.below_after_peak.unwrap() - want).abs() < 1e-6);
    assert!((tr.settled.unwrap() - 7.5).abs() < 1e-3);
    // The magnitude of a two-component error.
    assert_eq!(
        magnitude(&[3.0, 0.0], &[4.0, -2.0]).unwrap(),
        vec![5.0, 2.0]
    );
}

#[test]
fn bad_inputs_are_typed_errors() {
    let t = uniform(0.0, 1.0, 10);
    let y = vec![1.0; t.len()];
    assert!(matches!(
        rms(&[0.0], &[1.0], 0.0, 1.0),
        Err(MetricsError::TooFewSamples(1))
    ));
    assert!(matches!(
        rms(&[], &[], 0.0, 1.0),
        Err(MetricsError::TooFewSamples(0))
    ));
    assert!(matches!(
        rms(&t, &y[..5], 0.0, 1.0),
        Err(MetricsError::Length { argument: "y", .. })
    ));
    assert!(matches!(
        rms_pair(&t, &y, &y[1..], 0.0, 1.0),
        Err(MetricsError::Length { argument: "b", .. })
    ));
    // Empty, reversed and non-finite windows.
    for (a, b) in [(0.5, 0.5), (0.7, 0.2), (f64::NAN, 1.0)] {
        assert!(matches!(
            rms(&t, &y, a, b),
            Err(MetricsError::InvalidWindow { .. })
        ));
    }
    assert!(matches!(
        rms(&t, &y, -0.5, 1.0),
        Err(MetricsError::WindowOutsideSamples { .. })
    ));
    // A rounding overhang is tolerated.
    assert!(rms(&t, &y, 0.0, 1.0 + 1e-12).is_ok());
    let mut unsorted = t.clone();
    unsorted.swap(3, 4);
    assert!(matches!(
        rms(&unsorted, &y, 0.0, 1.0),
        Err(MetricsError::NotSorted { index: 4 })
    ));
    let mut nan = y.clone();
    nan[2] = f64::NAN;
    assert!(matches!(
        rms(&t, &nan, 0.0, 1.0),
        Err(MetricsError::NonFinite {
            argument: "y",
            index: 2
        })
    ));
    assert!(matches!(
        transient(&t, &y, 0.0, 1.0, 0.0),
        Err(MetricsError::NotPositive {
            argument: "threshold",
            ..
        })
    ));
    assert!(matches!(
        magnitude(&[1.0], &[1.0, 2.0]),
        Err(MetricsError::Length { .. })
    ));
    // A repeated time (a jump) is allowed: a unit step at t = 0.5 has mean square 1/2 on [0, 1].
    let tj = [0.0, 0.5, 0.5, 1.0];
    let yj = [0.0, 0.0, 1.0, 1.0];
    assert!((mean_square(&tj, &yj, 0.0, 1.0).unwrap() - 0.5).abs() < 1e-15);
}
