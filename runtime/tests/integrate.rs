//! DOP853: order of the step and of the dense output, tolerance proportionality, standard test
//! problems, events, typed errors, and energy conservation on the generated spherical pendulum.

use std::convert::Infallible;

use runtime::MechanicalModel;
use runtime::integrate::{
    Control, DenseError, GridSampler, IntegrateError, Settings, SettingsError, integrate,
    solve_on_grid,
};

fn decay(_t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), Infallible> {
    dy[0] = -y[0];
    Ok(())
}

/// Fixed steps of size h: a tolerance so loose that every step passes, and h_max = h_init = h.
fn fixed_step(h: f64) -> Settings {
    Settings {
        rtol: 1e3,
        atol: 1e3,
        h_init: Some(h),
        h_max: h,
        ..Settings::default()
    }
}

fn observed_order(errors: &[f64], ratio: f64) -> Vec<f64> {
    errors
        .windows(2)
        .map(|w| (w[0] / w[1]).ln() / ratio.ln())
        .collect()
}

#[test]
fn step_is_eighth_order_on_decay() {
    // Step sizes large enough that the errors stay well above rounding.
    let hs = [1.0, 0.5, 0.25];
    let errors: Vec<f64> = hs
        .iter()
        .map(|&h| {
            let sol = integrate(decay, 0.0, &[1.0], 4.0, &fixed_step(h), |_| {
                Control::Continue
            })
            .unwrap();
            assert_eq!(sol.stats.accepted_steps, (4.0 / h).round() as usize);
            (sol.y[0] - (-4.0f64).exp()).abs()
        })
        .collect();
    let orders = observed_order(&errors, 2.0);
    eprintln!("decay: errors {errors:?}, observed orders {orders:.2?}");
    for p in orders {
        assert!((7.5..=8.8).contains(&p), "observed order {p}");
    }
}

fn oscillator(omega: f64) -> impl FnMut(f64, &[f64], &mut [f64]) -> Result<(), Infallible> {
    move |_t, y, dy| {
        dy[0] = y[1];
        dy[1] = -omega * omega * y[0];
        Ok(())
    }
}

#[test]
fn step_is_eighth_order_on_harmonic_oscillator() {
    let omega = 2.0;
    let t_end = 4.0;
    let hs = [0.4, 0.2, 0.1];
    let mut phase_errors = Vec::new();
    let mut energy_errors = Vec::new();
    for &h in &hs {
        let sol = integrate(
            oscillator(omega),
            0.0,
            &[1.0, 0.0],
            t_end,
            &fixed_step(h),
            |_| Control::Continue,
        )
        .unwrap();
        let (x, v) = (sol.y[0], sol.y[1]);
        // Exact: x = cos(wt), v = -w sin(wt); the phase of (x, -v/w) against wt.
        let phase = (-v / omega).atan2(x);
        let exact_phase = (omega * t_end).rem_euclid(2.0 * std::f64::consts::PI);
        let mut dphi = (phase - exact_phase).abs();
        dphi = dphi.min(2.0 * std::f64::consts::PI - dphi);
        phase_errors.push(dphi);
        let energy = 0.5 * v * v + 0.5 * omega * omega * x * x;
        energy_errors.push((energy - 0.5 * omega * omega).abs() / (0.5 * omega * omega));
    }
    let p_phase = observed_order(&phase_errors, 2.0);
    let p_energy = observed_order(&energy_errors, 2.0);
    eprintln!(
        "oscillator: phase errors {phase_errors:?} (orders {p_phase:.2?}), energy errors \
         {energy_errors:?} (orders {p_energy:.2?})"
    );
    for p in p_phase {
        assert!((7.5..=8.8).contains(&p), "observed phase order {p}");
    }
    // The energy error of this linear problem is one order better than the phase error (the
    // 8th-order stability function's modulus error is O(h^10) per step).
    for p in p_energy {
        assert!((7.5..=9.8).contains(&p), "observed energy order {p}");
    }
}

#[test]
fn harmonic_oscillator_long_run_at_tight_tolerance() {
    // 100 periods at rtol 1e-10: phase and energy errors stay at the tolerance's scale.
    let omega = 3.0;
    let t_end = 100.0 * 2.0 * std::f64::consts::PI / omega;
    let settings = Settings::with_tolerances(1e-10, 1e-12);
    let sol = integrate(
        oscillator(omega),
        0.0,
        &[1.0, 0.0],
        t_end,
        &settings,
        |_| Control::Continue,
    )
    .unwrap();
    let err = ((sol.y[0] - 1.0).powi(2) + (sol.y[1] / omega).powi(2)).sqrt();
    let energy = 0.5 * sol.y[1].powi(2) + 0.5 * omega * omega * sol.y[0].powi(2);
    let energy_err = (energy / (0.5 * omega * omega) - 1.0).abs();
    eprintln!(
        "oscillator 100 periods: error {err:e}, energy {energy_err:e}, {:?}",
        sol.stats
    );
    assert!(err < 1e-8, "{err}");
    assert!(energy_err < 1e-8, "{energy_err}");
}

#[test]
fn dense_output_is_accurate_and_of_order_seven() {
    // Interior points of fixed steps: the continuous extension's local error is O(h^8).
    let hs = [0.5, 0.25, 0.125];
    let mut errors = Vec::new();
    for &h in &hs {
        let mut worst = 0.0_f64;
        integrate(decay, 0.0, &[1.0], 2.0, &fixed_step(h), |step| {
            for frac in [0.1, 0.3, 0.5, 0.7, 0.9] {
                let t = step.t_start() + frac * step.h();
                let y = step.state_at(t).unwrap();
                // Against the exact solution through the step's start, so that only the
                // interpolation error counts.
                let exact = step.y_start()[0] * (-(t - step.t_start())).exp();
                worst = worst.max((y[0] - exact).abs());
            }
            Control::Continue
        })
        .unwrap();
        errors.push(worst);
    }
    let orders = observed_order(&errors, 2.0);
    eprintln!("dense output: errors {errors:?}, local orders {orders:.2?}");
    for p in orders {
        assert!(p >= 7.5, "local order {p} (expected 8 = 7 + 1)");
    }
    // At production tolerances the interpolant is as good as the steps.
    let grid: Vec<f64> = (0..=200).map(|i| i as f64 * 0.05).collect();
    let sol = solve_on_grid(
        decay,
        &grid,
        &[1.0],
        &Settings::with_tolerances(1e-10, 1e-14),
    )
    .unwrap();
    let worst = grid
        .iter()
        .zip(&sol.y)
        .map(|(t, y)| ((y[0] - (-t).exp()) / (-t).exp()).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "grid output at rtol 1e-10: worst relative error {worst:e}, {:?}",
        sol.stats
    );
    assert!(worst < 1e-9, "{worst}");
}

/// The Arenstorf orbit (Hairer, Norsett and Wanner I, II.0): a periodic restricted three-body
/// orbit, a standard hard test for step-size control.
fn arenstorf(_t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), Infallible> {
    const MU: f64 = 0.012277471;
    let mu1 = 1.0 - MU;
    let (y1, y2, y1d, y2d) = (y[0], y[1], y[2], y[3]);
    let d1 = ((y1 + MU).powi(2) + y2 * y2).powf(1.5);
    let d2 = ((y1 - mu1).powi(2) + y2 * y2).powf(1.5);
    dy[0] = y1d;
    dy[1] = y2d;
    dy[2] = y1 + 2.0 * y2d - mu1 * (y1 + MU) / d1 - MU * (y1 - mu1) / d2;
    dy[3] = y2 - 2.0 * y1d - mu1 * y2 / d1 - MU * y2 / d2;
    Ok(())
}

// The published digits (Hairer, Norsett and Wanner I, (0.2)), beyond f64's precision.
#[allow(clippy::excessive_precision)]
const ARENSTORF_Y0: [f64; 4] = [0.994, 0.0, 0.0, -2.00158510637908252240537862224];
#[allow(clippy::excessive_precision)]
const ARENSTORF_PERIOD: f64 = 17.0652165601579625588917206249;

fn arenstorf_error(rtol: f64) -> (f64, usize) {
    let settings = Settings::with_tolerances(rtol, rtol);
    let sol = integrate(
        arenstorf,
        0.0,
        &ARENSTORF_Y0,
        ARENSTORF_PERIOD,
        &settings,
        |_| Control::Continue,
    )
    .unwrap();
    let err = sol
        .y
        .iter()
        .zip(&ARENSTORF_Y0)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    (err, sol.stats.rhs_evaluations)
}

#[test]
fn arenstorf_orbit_closes() {
    let (err, nfev) = arenstorf_error(1e-12);
    eprintln!("Arenstorf at tol 1e-12: error {err:e} after {nfev} evaluations");
    assert!(err < 1e-8, "{err}");
}

/// The least-squares slope of log(error) against log(tolerance).
fn log_log_slope(tols: &[f64], errs: &[f64]) -> f64 {
    let xs: Vec<f64> = tols.iter().map(|t| t.ln()).collect();
    let ys: Vec<f64> = errs.iter().map(|e| e.ln()).collect();
    let mx = xs.iter().sum::<f64>() / xs.len() as f64;
    let my = ys.iter().sum::<f64>() / ys.len() as f64;
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

#[test]
fn tighter_tolerance_gives_proportionally_smaller_error() {
    // Tolerance proportionality: the global error follows the tolerance. Per-step control makes
    // err ~ C tol^alpha with alpha near 1 (8/9 in the asymptotic theory, more in practice);
    // every tightening by 100 must cut the error by at least 20, and the fitted exponent must
    // lie in [0.8, 1.3].
    let tols = [1e-6, 1e-8, 1e-10, 1e-12];
    let errs: Vec<f64> = tols.iter().map(|&t| arenstorf_error(t).0).collect();
    let slope = log_log_slope(&tols, &errs);
    eprintln!("Arenstorf errors for tolerances {tols:?}: {errs:?}, exponent {slope:.2}");
    for w in errs.windows(2) {
        assert!(w[0] / w[1] >= 20.0, "ratio {}", w[0] / w[1]);
    }
    assert!((0.8..=1.3).contains(&slope), "exponent {slope}");

    // The oscillator over 10 periods (absolute error in the phase plane).
    let tols = [1e-5, 1e-7, 1e-9, 1e-11];
    let errs: Vec<f64> = tols
        .iter()
        .map(|&tol| {
            let t_end = 20.0 * std::f64::consts::PI;
            let sol = integrate(
                oscillator(1.0),
                0.0,
                &[1.0, 0.0],
                t_end,
                &Settings::with_tolerances(tol, tol),
                |_| Control::Continue,
            )
            .unwrap();
            ((sol.y[0] - 1.0).powi(2) + sol.y[1].powi(2)).sqrt()
        })
        .collect();
    let slope = log_log_slope(&tols, &errs);
    eprintln!("oscillator errors for tolerances {tols:?}: {errs:?}, exponent {slope:.2}");
    for w in errs.windows(2) {
        assert!(w[0] / w[1] >= 20.0, "ratio {}", w[0] / w[1]);
    }
    assert!((0.8..=1.3).contains(&slope), "exponent {slope}");
}

#[test]
fn backward_integration() {
    // y' = y from t = 2 back to t = 0.
    let rhs = |_t: f64, y: &[f64], dy: &mut [f64]| -> Result<(), Infallible> {
        dy[0] = y[0];
        Ok(())
    };
    let e2 = 2.0f64.exp();
    let mut last_t = 2.0;
    let sol = integrate(rhs, 2.0, &[e2], 0.0, &Settings::default(), |step| {
        assert!(step.t_end() < step.t_start());
        assert_eq!(step.t_start(), last_t);
        last_t = step.t_end();
        Control::Continue
    })
    .unwrap();
    assert_eq!(sol.t, 0.0);
    assert!((sol.y[0] - 1.0).abs() < 1e-9);
    // A decreasing grid.
    let grid = [2.0, 1.5, 1.0, 0.5, 0.0];
    let gs = solve_on_grid(rhs, &grid, &[e2], &Settings::default()).unwrap();
    for (t, y) in grid.iter().zip(&gs.y) {
        assert!((y[0] - t.exp()).abs() < 1e-8 * t.exp());
    }
}

#[test]
fn event_is_located_on_the_dense_output() {
    // x = cos(2t) crosses zero first at t = pi / 4; stop there.
    let omega = 2.0;
    let mut found = None;
    let sol = integrate(
        oscillator(omega),
        0.0,
        &[1.0, 0.0],
        10.0,
        &Settings::default(),
        |step| match step.find_event(|_t, y| y[0], 4, 1e-13).unwrap() {
            Some(te) => {
                found = Some(te);
                Control::StopAt(te)
            }
            None => Control::Continue,
        },
    )
    .unwrap();
    let te = found.expect("the crossing is found");
    let exact = std::f64::consts::PI / 4.0;
    eprintln!("event at {te} (error {:e})", te - exact);
    assert!((te - exact).abs() < 1e-9);
    assert!(sol.stopped);
    assert_eq!(sol.t, te);
    assert!(sol.y[0].abs() < 1e-9);
    assert!((sol.y[1] + omega).abs() < 1e-8);
}

#[test]
fn grid_sampler_inside_an_observer() {
    let grid: Vec<f64> = (0..=10).map(|i| i as f64 * 0.3).collect();
    let mut sampler = GridSampler::new(&grid, 2).unwrap();
    integrate(
        oscillator(1.0),
        0.0,
        &[1.0, 0.0],
        3.0,
        &Settings::default(),
        |step| {
            sampler.observe(step).unwrap();
            Control::Continue
        },
    )
    .unwrap();
    assert_eq!(sampler.len(), grid.len());
    for (t, y) in grid.iter().zip(sampler.rows()) {
        assert!((y[0] - t.cos()).abs() < 1e-8 && (y[1] + t.sin()).abs() < 1e-8);
    }
    assert!(GridSampler::new(&[0.0, 1.0, 0.5], 2).is_err());
    assert!(GridSampler::new(&[], 2).is_err());
}

#[test]
fn observer_stop_ends_the_run() {
    let mut steps = 0;
    let sol = integrate(decay, 0.0, &[1.0], 100.0, &Settings::default(), |_| {
        steps += 1;
        if steps == 3 {
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .unwrap();
    assert!(sol.stopped);
    assert_eq!(sol.stats.accepted_steps, 3);
    assert!(sol.t < 100.0);
    // A stop time outside the step is an error.
    let err = integrate(decay, 0.0, &[1.0], 1.0, &Settings::default(), |step| {
        Control::StopAt(step.t_end() + 1.0)
    })
    .unwrap_err();
    assert!(matches!(err, IntegrateError::StopOutsideStep { .. }));
}

#[derive(Debug, Clone, PartialEq)]
struct Boom;

impl std::fmt::Display for Boom {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("boom")
    }
}

#[test]
fn rhs_errors_and_nan_are_typed_errors() {
    // The right-hand side fails beyond t = 0.5: the error carries the evaluation time.
    let failing = |t: f64, y: &[f64], dy: &mut [f64]| {
        if t > 0.5 {
            return Err(Boom);
        }
        dy[0] = -y[0];
        Ok(())
    };
    match integrate(failing, 0.0, &[1.0], 1.0, &Settings::default(), |_| {
        Control::Continue
    }) {
        Err(IntegrateError::Rhs { t, source }) => {
            assert!(t > 0.5 && t <= 1.0);
            assert_eq!(source, Boom);
        }
        other => panic!("expected an RHS error, got {other:?}"),
    }
    // A NaN derivative.
    let nan = |t: f64, y: &[f64], dy: &mut [f64]| -> Result<(), Infallible> {
        dy[0] = if t > 0.25 { f64::NAN } else { -y[0] };
        Ok(())
    };
    match integrate(nan, 0.0, &[1.0], 1.0, &Settings::default(), |_| {
        Control::Continue
    }) {
        Err(IntegrateError::NonFinite { t }) => assert!(t > 0.25),
        other => panic!("expected NonFinite, got {other:?}"),
    }
    // The message names the time.
    let e: IntegrateError<Boom> = IntegrateError::Rhs {
        t: 0.75,
        source: Boom,
    };
    assert_eq!(
        e.to_string(),
        "the right-hand side failed at t = 0.75: boom"
    );
}

#[test]
fn blow_up_is_a_step_size_underflow() {
    // y' = y^2, y(0) = 1: y = 1 / (1 - t) blows up at t = 1.
    let rhs = |_t: f64, y: &[f64], dy: &mut [f64]| -> Result<(), Infallible> {
        dy[0] = y[0] * y[0];
        Ok(())
    };
    match integrate(rhs, 0.0, &[1.0], 2.0, &Settings::default(), |_| {
        Control::Continue
    }) {
        Err(IntegrateError::StepSizeUnderflow { t, .. }) => assert!((t - 1.0).abs() < 1e-6),
        Err(IntegrateError::NonFinite { t }) => assert!((t - 1.0).abs() < 1e-6),
        other => panic!("expected a step size underflow, got {other:?}"),
    }
}

#[test]
fn too_many_steps_and_bad_settings() {
    let settings = Settings {
        max_steps: 5,
        ..Settings::default()
    };
    assert!(matches!(
        integrate(oscillator(1.0), 0.0, &[1.0, 0.0], 100.0, &settings, |_| {
            Control::Continue
        }),
        Err(IntegrateError::TooManySteps { steps: 5, .. })
    ));
    let run =
        |s: Settings| integrate(decay, 0.0, &[1.0], 1.0, &s, |_| Control::Continue).map(|_| ());
    let d = Settings::default();
    assert_eq!(
        run(Settings { rtol: -1.0, ..d }),
        Err(IntegrateError::Settings(SettingsError::Rtol(-1.0)))
    );
    assert!(matches!(
        run(Settings {
            rtol: 0.0,
            atol: 0.0,
            ..d
        }),
        Err(IntegrateError::Settings(SettingsError::Rtol(_)))
    ));
    assert!(matches!(
        run(Settings {
            atol: f64::NAN,
            ..d
        }),
        Err(IntegrateError::Settings(SettingsError::Atol(_)))
    ));
    assert!(matches!(
        run(Settings {
            h_init: Some(0.0),
            ..d
        }),
        Err(IntegrateError::Settings(SettingsError::HInit(_)))
    ));
    assert!(matches!(
        run(Settings { h_max: 0.0, ..d }),
        Err(IntegrateError::Settings(SettingsError::HMax(_)))
    ));
    assert!(matches!(
        run(Settings { max_steps: 0, ..d }),
        Err(IntegrateError::Settings(SettingsError::MaxSteps))
    ));
    // Bad initial data.
    assert!(matches!(
        integrate(decay, 0.0, &[], 1.0, &d, |_| Control::Continue),
        Err(IntegrateError::InvalidInput(_))
    ));
    assert!(matches!(
        integrate(decay, 0.0, &[f64::NAN], 1.0, &d, |_| Control::Continue),
        Err(IntegrateError::InvalidInput(_))
    ));
    assert!(matches!(
        integrate(decay, 0.0, &[1.0], f64::INFINITY, &d, |_| Control::Continue),
        Err(IntegrateError::InvalidInput(_))
    ));
    // Zero-length interval: the initial state back, no steps.
    let sol = integrate(decay, 1.0, &[2.0], 1.0, &d, |_| Control::Continue).unwrap();
    assert_eq!(
        (sol.t, sol.y.as_slice(), sol.stats.accepted_steps),
        (1.0, &[2.0][..], 0)
    );
}

#[test]
fn interpolation_errors_are_typed() {
    let no_dense = Settings {
        dense_output: false,
        ..Settings::default()
    };
    let mut seen = false;
    let sol = integrate(decay, 0.0, &[1.0], 1.0, &no_dense, |step| {
        let mid = step.t_start() + 0.5 * step.h();
        assert_eq!(step.state_at(mid), Err(DenseError::Unavailable));
        // The end points stay available.
        assert_eq!(step.state_at(step.t_end()).unwrap(), step.y_end());
        assert!(matches!(
            step.state_at(step.t_end() + 1.0),
            Err(DenseError::OutsideStep { .. })
        ));
        let mut wrong = [0.0; 2];
        assert!(matches!(
            step.interpolate(mid, &mut wrong),
            Err(DenseError::Dimension {
                expected: 1,
                got: 2
            })
        ));
        seen = true;
        Control::Continue
    })
    .unwrap();
    assert!(seen);
    // Without dense output, 12 evaluations per accepted step (plus the start and HINIT's).
    let dense = integrate(decay, 0.0, &[1.0], 1.0, &Settings::default(), |_| {
        Control::Continue
    })
    .unwrap();
    assert!(sol.stats.rhs_evaluations < dense.stats.rhs_evaluations);
}

/// The spherical pendulum with gravity reversed and no friction hangs stably in U; free motion
/// conserves T + V.
#[test]
fn reversed_gravity_pendulum_conserves_energy() {
    let mut model = generated::spherical_pendulum::Model::default();
    model.set_parameter("g", -9.8).unwrap();
    for c in ["Cx", "Cy", "CX", "CY"] {
        model.set_parameter(c, 0.0).unwrap();
    }
    let n = model.info().n();
    let rhs = |_t: f64, z: &[f64], dz: &mut [f64]| {
        let (q, qd) = z.split_at(n);
        let (dq, dqd) = dz.split_at_mut(n);
        dq.copy_from_slice(qd);
        model.accelerations(q, qd, &[0.0, 0.0], &[0.0; 4], dqd)
    };
    // q = (x, y, X, Y), q' : a swinging, rotating beam, well inside U (L = 0.3).
    let z0 = [0.1, -0.2, 0.12, -0.05, 0.3, 0.1, -0.4, 0.5];
    let energy = |z: &[f64]| {
        let (t, v) = model.energy(&z[..n], &z[n..]).unwrap();
        t + v
    };
    let e0 = energy(&z0);
    let grid: Vec<f64> = (0..=1000).map(|i| i as f64 * 0.01).collect();
    let settings = Settings::with_tolerances(1e-11, 1e-13);
    let sol = solve_on_grid(rhs, &grid, &z0, &settings).unwrap();
    let worst = sol
        .y
        .iter()
        .map(|z| ((energy(z) - e0) / e0).abs())
        .fold(0.0, f64::max);
    let max_angle = sol
        .y
        .iter()
        .map(|z| (z[2] * z[2] + z[3] * z[3]).sqrt())
        .fold(0.0, f64::max);
    eprintln!(
        "pendulum (g reversed), 10 s at rtol 1e-11: worst relative energy drift {worst:e}, \
         max sqrt(X^2+Y^2) = {max_angle:.3}, {:?}",
        sol.stats
    );
    assert!(max_angle < 0.3, "the motion must stay in U");
    assert!(worst <= 1e-9, "{worst}");
}
