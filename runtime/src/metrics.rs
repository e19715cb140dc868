//! The performance measures of Section 5: RMS values (45), (47)-(50) over a time window, the
//! signal-to-noise ratio of Section 5.3, and transient measures (peak error, time to fall below a
//! threshold).
//!
//! Signals are sampled: `t` is a non-decreasing, finite time grid (uniform or not; a repeated
//! time marks a jump), `y[i]` the value at `t[i]`. Integrals over the window `[t0, t1]` use the
//! trapezoid rule on `y^2`, with the signal interpolated linearly where the window cuts an
//! interval, so that the window need not fall on grid points. A window may overhang the
//! samples by `1e-9` of their span (a grid built as `i * dt` rarely ends exactly on `t1`); more
//! is an error.

/// Why a metric could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MetricsError {
    /// Fewer than two samples.
    #[error("need at least two samples, got {0}")]
    TooFewSamples(usize),
    /// A signal's length differs from the time grid's.
    #[error("`{argument}` has {got} samples, the time grid {expected}")]
    Length {
        /// The signal.
        argument: &'static str,
        /// The grid's length.
        expected: usize,
        /// The signal's length.
        got: usize,
    },
    /// The time grid decreases somewhere.
    #[error("the time grid decreases at index {index}")]
    NotSorted {
        /// The first index `i` with `t[i] < t[i - 1]`.
        index: usize,
    },
    /// A NaN or an infinity in the data.
    #[error("`{argument}` has a non-finite value at index {index}")]
    NonFinite {
        /// The signal (or `t`).
        argument: &'static str,
        /// Where.
        index: usize,
    },
    /// The window is empty or reversed (`t0 >= t1`) or not finite.
    #[error("empty or invalid window [{t0}, {t1}]")]
    InvalidWindow {
        /// The window's start.
        t0: f64,
        /// The window's end.
        t1: f64,
    },
    /// The window is not covered by the samples.
    #[error("window [{t0}, {t1}] is not covered by the samples [{first}, {last}]")]
    WindowOutsideSamples {
        /// The window's start.
        t0: f64,
        /// The window's end.
        t1: f64,
        /// The first sample time.
        first: f64,
        /// The last sample time.
        last: f64,
    },
    /// A quantity that must be positive (an RMS under a logarithm, a threshold) is not.
    #[error("`{argument}` must be positive and finite, got {value}")]
    NotPositive {
        /// The argument.
        argument: &'static str,
        /// Its value.
        value: f64,
    },
}

/// The mean square `1/(t1 - t0) int_{t0}^{t1} y(t)^2 dt` of a sampled signal.
pub fn mean_square(t: &[f64], y: &[f64], t0: f64, t1: f64) -> Result<f64, MetricsError> {
    let (t0, t1) = check(t, &[("y", y)], t0, t1)?;
    Ok(integral_of_square(t, y, t0, t1) / (t1 - t0))
}

/// The RMS value `sqrt(1/(t1 - t0) int_{t0}^{t1} y^2 dt)` of a sampled signal over a window,
/// the finite-window form of (45).
pub fn rms(t: &[f64], y: &[f64], t0: f64, t1: f64) -> Result<f64, MetricsError> {
    mean_square(t, y, t0, t1).map(f64::sqrt)
}

/// The RMS of a pair of signals, `sqrt(ms(a) + ms(b))`: (48) with `(a, b) = (F_x, F_y)`.
pub fn rms_pair(t: &[f64], a: &[f64], b: &[f64], t0: f64, t1: f64) -> Result<f64, MetricsError> {
    let (t0, t1) = check(t, &[("a", a), ("b", b)], t0, t1)?;
    let sum = integral_of_square(t, a, t0, t1) + integral_of_square(t, b, t0, t1);
    Ok((sum / (t1 - t0)).sqrt())
}

/// The RMS of a two-component tracking error, `sqrt(ms(x - x_d) + ms(y - y_d))`: (49) for the
/// translational error `(x_e, y_e)`, (50) for the shape error `(X_e, Y_e)`.
pub fn rms_error_pair(
    t: &[f64],
    x: &[f64],
    x_d: &[f64],
    y: &[f64],
    y_d: &[f64],
    t0: f64,
    t1: f64,
) -> Result<f64, MetricsError> {
    check(t, &[("x", x), ("x_d", x_d), ("y", y), ("y_d", y_d)], t0, t1)?;
    let ex: Vec<f64> = x.iter().zip(x_d).map(|(a, b)| a - b).collect();
    let ey: Vec<f64> = y.iter().zip(y_d).map(|(a, b)| a - b).collect();
    rms_pair(t, &ex, &ey, t0, t1)
}

/// The nominal `RMS_Delta12,22 = sqrt(RMS_Delta12^2 + RMS_Delta22^2)` of (47), from the two
/// channels' RMS values (45).
pub fn rms_delta_12_22(rms_delta_12: f64, rms_delta_22: f64) -> f64 {
    rms_delta_12.hypot(rms_delta_22)
}

/// The signal-to-noise ratio of Section 5.3, `SNR = 20 log10(RMS_FxFy / RMS_Delta12,22)` (in dB).
pub fn snr_db(rms_control: f64, rms_disturbance: f64) -> Result<f64, MetricsError> {
    for (argument, value) in [
        ("rms_control", rms_control),
        ("rms_disturbance", rms_disturbance),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(MetricsError::NotPositive { argument, value });
        }
    }
    Ok(20.0 * (rms_control / rms_disturbance).log10())
}

/// The pointwise magnitude `sqrt(a_i^2 + b_i^2)` of a two-component signal (the distance to the
/// desired path from `(x_e, y_e)`), for [`max_abs`] and [`transient`].
pub fn magnitude(a: &[f64], b: &[f64]) -> Result<Vec<f64>, MetricsError> {
    if a.len() != b.len() {
        return Err(MetricsError::Length {
            argument: "b",
            expected: a.len(),
            got: b.len(),
        });
    }
    Ok(a.iter().zip(b).map(|(x, y)| x.hypot(*y)).collect())
}

/// The largest `|y|` over the window and where it occurs, `(value, time)`, over the samples
/// inside the window and the interpolated values at its ends.
pub fn max_abs(t: &[f64], y: &[f64], t0: f64, t1: f64) -> Result<(f64, f64), MetricsError> {
    let (t0, t1) = check(t, &[("y", y)], t0, t1)?;
    Ok(peak(t, y, t0, t1))
}

/// A transient after an instant (the start, or the profile's kink at `16 pi`): how large the
/// error gets and how long it takes to come back below a threshold (1 mm in the project).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transient {
    /// The largest `|y|` in `[after, until]`.
    pub peak: f64,
    /// When it occurs.
    pub peak_time: f64,
    /// The first time at or after the peak with `|y| < threshold` (linear interpolation
    /// between samples), if any.
    pub below_after_peak: Option<f64>,
    /// The time from which `|y| < threshold` holds until `until` (`after` itself if it holds
    /// throughout), if it does before `until`.
    pub settled: Option<f64>,
}

impl Transient {
    /// How long after `after` the signal settles below the threshold for good.
    pub fn settling_duration(&self, after: f64) -> Option<f64> {
        self.settled.map(|t| t - after)
    }
}

/// The peak of `|y|` on `[after, until]`, and when `|y|` falls below `threshold` after it
/// (see [`Transient`]).
pub fn transient(
    t: &[f64],
    y: &[f64],
    after: f64,
    until: f64,
    threshold: f64,
) -> Result<Transient, MetricsError> {
    if !(threshold.is_finite() && threshold > 0.0) {
        return Err(MetricsError::NotPositive {
            argument: "threshold",
            value: threshold,
        });
    }
    let (t0, t1) = check(t, &[("y", y)], after, until)?;

    // The window's samples, with interpolated end points, as one piecewise-linear signal.
    let mut ts = vec![t0];
    let mut ys = vec![interpolate(t, y, t0)];
    let start = t.partition_point(|&s| s <= t0);
    for i in start..t.len() {
        if t[i] >= t1 {
            break;
        }
        ts.push(t[i]);
        ys.push(y[i]);
    }
    ts.push(t1);
    ys.push(interpolate(t, y, t1));

    let mut j = 0;
    for (i, v) in ys.iter().enumerate() {
        if v.abs() > ys[j].abs() {
            j = i;
        }
    }
    let (peak, peak_time) = (ys[j].abs(), ts[j]);
    let below_after_peak = if peak < threshold {
        Some(peak_time)
    } else {
        // |y| >= threshold at j, so the first point below it after j ends an interval that
        // starts at or above the threshold.
        (j + 1..ys.len())
            .find(|&i| ys[i].abs() < threshold)
            .map(|i| crossing(ts[i - 1], ys[i - 1], ts[i], ys[i], threshold))
    };
    let settled = match ys.iter().rposition(|v| v.abs() >= threshold) {
        None => Some(t0),
        Some(last) if last + 1 == ys.len() => None,
        Some(last) => Some(crossing(
            ts[last],
            ys[last],
            ts[last + 1],
            ys[last + 1],
            threshold,
        )),
    };
    Ok(Transient {
        peak,
        peak_time,
        below_after_peak,
        settled,
    })
}

/// Where the linear interpolant from `(ta, ya)` (`|ya| >= thr`) to `(tb, yb)` (`|yb| < thr`)
/// reaches `|y| = thr`: at `y = sign(ya) thr`, which lies between `ya` and `yb`.
fn crossing(ta: f64, ya: f64, tb: f64, yb: f64, thr: f64) -> f64 {
    if tb <= ta || ya == yb {
        return tb;
    }
    let target = thr.copysign(ya);
    let s = ((target - ya) / (yb - ya)).clamp(0.0, 1.0);
    ta + s * (tb - ta)
}

/// Validates the grid, the signals and the window; returns the window clamped to the samples.
fn check(
    t: &[f64],
    signals: &[(&'static str, &[f64])],
    t0: f64,
    t1: f64,
) -> Result<(f64, f64), MetricsError> {
    if t.len() < 2 {
        return Err(MetricsError::TooFewSamples(t.len()));
    }
    for &(argument, y) in signals {
        if y.len() != t.len() {
            return Err(MetricsError::Length {
                argument,
                expected: t.len(),
                got: y.len(),
            });
        }
        if let Some(index) = y.iter().position(|v| !v.is_finite()) {
            return Err(MetricsError::NonFinite { argument, index });
        }
    }
    if let Some(index) = t.iter().position(|v| !v.is_finite()) {
        return Err(MetricsError::NonFinite {
            argument: "t",
            index,
        });
    }
    if let Some(index) = (1..t.len()).find(|&i| t[i] < t[i - 1]) {
        return Err(MetricsError::NotSorted { index });
    }
    if !(t0.is_finite() && t1.is_finite() && t0 < t1) {
        return Err(MetricsError::InvalidWindow { t0, t1 });
    }
    let (first, last) = (t[0], t[t.len() - 1]);
    let slack = 1e-9 * (last - first);
    if t0 < first - slack || t1 > last + slack {
        return Err(MetricsError::WindowOutsideSamples {
            t0,
            t1,
            first,
            last,
        });
    }
    let (c0, c1) = (t0.max(first), t1.min(last));
    if c0 >= c1 {
        return Err(MetricsError::InvalidWindow { t0, t1 });
    }
    Ok((c0, c1))
}

/// Linear interpolation of the samples at `s` (inside the grid); at a repeated time, the value
/// after the jump.
fn interpolate(t: &[f64], y: &[f64], s: f64) -> f64 {
    let i = t.partition_point(|&ti| ti <= s);
    if i == 0 {
        return y[0];
    }
    if i >= t.len() {
        return y[t.len() - 1];
    }
    let (ta, tb) = (t[i - 1], t[i]);
    if tb <= ta {
        return y[i];
    }
    let w = (s - ta) / (tb - ta);
    y[i - 1] + w * (y[i] - y[i - 1])
}

/// `int_{t0}^{t1} y^2 dt` by the trapezoid rule, for a window inside the grid.
fn integral_of_square(t: &[f64], y: &[f64], t0: f64, t1: f64) -> f64 {
    let start = t.partition_point(|&s| s <= t0).max(1);
    let mut sum = 0.0;
    for i in start..t.len() {
        let (ta, tb) = (t[i - 1], t[i]);
        let a = ta.max(t0);
        let b = tb.min(t1);
        if b > a {
            let value = |s: f64| {
                if tb > ta {
                    y[i - 1] + (s - ta) / (tb - ta) * (y[i] - y[i - 1])
                } else {
                    y[i]
                }
            };
            let (ya, yb) = (value(a), value(b));
            sum += 0.5 * (b - a) * (ya * ya + yb * yb);
        }
        if tb >= t1 {
            break;
        }
    }
    sum
}

fn peak(t: &[f64], y: &[f64], t0: f64, t1: f64) -> (f64, f64) {
    let mut best = (interpolate(t, y, t0).abs(), t0);
    let start = t.partition_point(|&s| s < t0);
    for i in start..t.len() {
        if t[i] > t1 {
            break;
        }
        if y[i].abs() > best.0 {
            best = (y[i].abs(), t[i]);
        }
    }
    let end = interpolate(t, y, t1).abs();
    if end > best.0 {
        best = (end, t1);
    }
    best
}
