//! The robustness study of Section 5.3 (Figure 12): the tracking law (42) under growing additive
//! disturbances `RMS Delta_12 = RMS Delta_22`, several disturbance seeds per level, in parallel.

use rayon::prelude::*;
use runtime::control::Law;
use runtime::inversion::Inversion;
use runtime::metrics;

use super::StudyError;
use super::tracked::Tracked;
use crate::progress::Progress;
use crate::scenario::Setup;

/// One run of the sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPoint {
    /// The additive disturbance level `RMS Delta_12 = RMS Delta_22` (N).
    pub level: f64,
    /// `RMS_Delta12,22` of (47), `sqrt(2)` times `level`: the paper's abscissa in Figure 12.
    pub rms_delta: f64,
    /// The disturbance seed.
    pub seed: u64,
    /// `RMS_xe_ye` of (49) over the metrics window (m); `None` if the pendulum fell.
    pub rms_outputs: Option<f64>,
    /// `RMS_Xe_Ye` of (50) (m); `None` if the pendulum fell.
    pub rms_tilt: Option<f64>,
    /// `RMS_FxFy` of (48) (N); `None` if the pendulum fell.
    pub rms_inputs: Option<f64>,
    /// `SNR = 20 log10(RMS_FxFy / RMS_Delta12,22)` (dB) with `RMS_Delta12,22` of (47).
    pub snr_db: Option<f64>,
    /// When the pendulum fell, if it did: a data point, not a failure.
    pub fell_at: Option<f64>,
}

/// The whole sweep with the summary numbers the report quotes.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// Every run, ordered by level, then seed.
    pub points: Vec<SweepPoint>,
    /// Least-squares slope of `RMS_xe_ye` against `RMS_Delta12,22` (47), over the levels with
    /// `RMS_Delta12,22` below [`Sweep::LINEAR_RANGE`] at which no seed fell (m/N); the paper
    /// reads about 0.75.
    pub slope_outputs: Option<f64>,
    /// The same for `RMS_Xe_Ye` (m/N); the paper reads about 0.046.
    pub slope_tilt: Option<f64>,
    /// The lowest `RMS_Delta12,22` (47) at which some seed fell (N); the paper: about 1.6 N.
    pub first_fall: Option<f64>,
    /// The lowest `RMS_Delta12,22` from which on every seed fell at every level (N).
    pub all_fall: Option<f64>,
    /// The largest `RMS_Xe_Ye` of a run that stayed up (m): how far the tilt can be shaken
    /// before the pendulum falls.
    pub largest_tilt_standing: Option<f64>,
}

impl Sweep {
    /// The upper end (N) of the range of `RMS_Delta12,22` over which the paper reads its linear
    /// gains.
    pub const LINEAR_RANGE: f64 = 0.9;
}

/// Runs every `(level, seed)` of `setup`'s sweep under the tracking law (42).
pub fn run(
    setup: &Setup,
    inversion: &Inversion,
    levels: &[f64],
    seeds: &[u64],
    progress: &Progress,
) -> Result<Sweep, StudyError> {
    let jobs: Vec<(f64, u64)> = levels
        .iter()
        .flat_map(|&level| seeds.iter().map(move |&seed| (level, seed)))
        .collect();
    let bar = progress.bar("sweep", jobs.len());
    let points = jobs
        .par_iter()
        .map(|&(level, seed)| {
            let point = one(setup, inversion, level, seed);
            bar.tick(&match &point {
                Ok(p) => describe(p),
                Err(e) => format!("level {level} seed {seed}: {e}"),
            });
            point
        })
        .collect::<Result<Vec<_>, _>>()?;
    bar.finish();
    Ok(summarize(points))
}

fn one(
    setup: &Setup,
    inversion: &Inversion,
    level: f64,
    seed: u64,
) -> Result<SweepPoint, StudyError> {
    let disturbances = setup.disturbances_with(level, seed)?;
    let run = setup.simulate(inversion, Law::Tracking, &disturbances)?;
    let tracked = Tracked::new("sweep", setup.plant.as_ref(), run, inversion)?;
    let window = setup.window;
    let rms_inputs = tracked.rms_inputs(window);
    let nominal = metrics::rms_delta_12_22(level, level);
    Ok(SweepPoint {
        level,
        rms_delta: nominal,
        seed,
        rms_outputs: tracked.rms_actuated(window),
        rms_tilt: tracked.rms_unactuated(window),
        rms_inputs,
        snr_db: rms_inputs.and_then(|f| metrics::snr_db(f, nominal).ok()),
        fell_at: tracked.fell_at(),
    })
}

fn describe(p: &SweepPoint) -> String {
    match (p.fell_at, p.rms_outputs) {
        (Some(t), _) => format!(
            "level {:.3} N seed {}: fell at t = {t:.2} s",
            p.level, p.seed
        ),
        (None, Some(r)) => format!(
            "level {:.3} N seed {}: RMS_xe_ye {r:.3e} m",
            p.level, p.seed
        ),
        (None, None) => format!("level {:.3} N seed {}: ended early", p.level, p.seed),
    }
}

/// The slopes and fall levels of a finished sweep.
pub fn summarize(points: Vec<SweepPoint>) -> Sweep {
    let mut levels: Vec<f64> = points.iter().map(|p| p.rms_delta).collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    let at = |level: f64| points.iter().filter(move |p| p.rms_delta == level);
    let falls = |level: f64| at(level).filter(|p| p.fell_at.is_some()).count();
    let first_fall = levels.iter().copied().find(|&l| falls(l) > 0);
    let all_fall = (0..levels.len())
        .find(|&i| levels[i..].iter().all(|&l| falls(l) == at(l).count()))
        .map(|i| levels[i]);
    let linear: Vec<&SweepPoint> = points
        .iter()
        .filter(|p| p.rms_delta < Sweep::LINEAR_RANGE && falls(p.rms_delta) == 0)
        .collect();
    let fit = |f: fn(&SweepPoint) -> Option<f64>| {
        let xy: Vec<(f64, f64)> = linear
            .iter()
            .filter_map(|p| f(p).map(|y| (p.rms_delta, y)))
            .collect();
        slope(&xy)
    };
    let largest_tilt_standing = points
        .iter()
        .filter_map(|p| p.rms_tilt)
        .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))));
    Sweep {
        slope_outputs: fit(|p| p.rms_outputs),
        slope_tilt: fit(|p| p.rms_tilt),
        first_fall,
        all_fall,
        largest_tilt_standing,
        points,
    }
}

/// The least-squares slope of `y = a + b x`, if at least two distinct `x` are given.
fn slope(xy: &[(f64, f64)]) -> Option<f64> {
    let n = xy.len() as f64;
    let mx = xy.iter().map(|p| p.0).sum::<f64>() / n;
    let my = xy.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = xy.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (xy.len() >= 2 && sxx > 0.0).then(|| sxy / sxx)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(level: f64, seed: u64, rms: Option<f64>) -> SweepPoint {
        SweepPoint {
            level,
            rms_delta: level,
            seed,
            rms_outputs: rms,
            rms_tilt: rms.map(|r| r / 10.0),
            rms_inputs: rms,
            snr_db: None,
            fell_at: if rms.is_none() { Some(10.0) } else { None },
        }
    }

    #[test]
    fn slopes_and_fall_levels() {
        let mut points = Vec::new();
        for i in 0..20 {
            let l = 0.1 + 0.1 * i as f64;
            for seed in 0..2 {
                let fell = l > 1.5 || (l > 1.2 && seed == 1);
                points.push(point(
                    l,
                    seed,
                    (!fell).then_some(0.01 + 0.5 * l + 1e-3 * i as f64),
                ));
            }
        }
        let s = summarize(points);
        let b = s.slope_outputs.unwrap();
        assert!((b - 0.5).abs() < 0.02, "{b}");
        assert!((s.slope_tilt.unwrap() - b / 10.0).abs() < 1e-12);
        assert!(s.first_fall.unwrap() > 1.2 && s.first_fall.unwrap() < 1.35);
        assert!(s.all_fall.unwrap() > 1.5 && s.all_fall.unwrap() < 1.65);
    }

    #[test]
    fn nothing_falls() {
        let s = summarize(vec![point(0.1, 0, Some(0.1)), point(0.2, 0, Some(0.2))]);
        assert_eq!((s.first_fall, s.all_fall), (None, None));
        assert!((s.slope_outputs.unwrap() - 1.0).abs() < 1e-12);
    }
}
