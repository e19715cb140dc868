//! The closed loop through the generic runtime: linearization, LQR, controller and plant.

use nalgebra::DMatrix;
use runtime::MechanicalModel;
use runtime::control::{Controller, Law, Rest, linearize};
use runtime::simulate::{SimSettings, Termination, simulate};

fn design_model() -> Box<dyn MechanicalModel> {
    let mut m = generated::by_name("spherical_pendulum").unwrap();
    for c in ["Cx", "Cy", "CX", "CY"] {
        m.set_parameter(c, 0.0).unwrap();
    }
    m
}

fn paper_gain(model: &dyn MechanicalModel) -> DMatrix<f64> {
    let (a, b) = linearize(model).unwrap();
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
        100.0, 20.0, 100.0, 20.0, 100.0, 20.0, 100.0, 20.0,
    ]));
    let r = DMatrix::identity(2, 2);
    runtime::lqr::lqr(&a, &b, &q, &r).unwrap().k
}

fn pendulum_margin(q: &[f64]) -> f64 {
    0.99 * 0.3 - (q[2] * q[2] + q[3] * q[3]).sqrt()
}

#[test]
fn linearization_is_40_and_the_gain_is_errata_item_4() {
    let design = design_model();
    let (a, b) = linearize(design.as_ref()).unwrap();
    let w2 = 3.0 * 9.8 / (4.0 * 0.3);
    for (i, j, v) in [
        (0, 1, 1.0),
        (2, 3, 1.0),
        (4, 5, 1.0),
        (6, 7, 1.0),
        (5, 4, w2),
        (7, 6, w2),
    ] {
        assert!((a[(i, j)] - v).abs() < 1e-12, "A[{i}][{j}] = {}", a[(i, j)]);
    }
    assert!((a.sum() - (4.0 + 2.0 * w2)).abs() < 1e-9);
    for (i, j, v) in [(1, 0, 1.0), (3, 1, 1.0), (5, 0, -0.75), (7, 1, -0.75)] {
        assert!((b[(i, j)] - v).abs() < 1e-12, "B[{i}][{j}] = {}", b[(i, j)]);
    }
    let k = paper_gain(design.as_ref());
    let want = [-10.0, -10.433, 0.0, 0.0, -177.785, -36.139, 0.0, 0.0];
    for (j, w) in want.iter().enumerate() {
        assert!((k[(0, j)] - w).abs() < 1e-3, "K[0][{j}] = {}", k[(0, j)]);
    }
}

#[test]
fn lqr_regulates_a_tilted_pendulum_to_rest() {
    let design = design_model();
    let k = paper_gain(design.as_ref());
    let plant = generated::by_name("spherical_pendulum").unwrap();
    let mut controller = Controller::new(design, k, Law::Tracking).unwrap();
    let settings = SimSettings {
        t0: 0.0,
        t_end: 10.0,
        ..SimSettings::default()
    };
    let none =
        |_: f64, _: &[f64], _: &[f64], out: &mut [f64]| out.iter_mut().for_each(|x| *x = 0.0);
    let run = simulate(
        plant.as_ref(),
        &mut controller,
        &Rest,
        &none,
        &pendulum_margin,
        &[0.2, -0.1, 0.05, -0.03],
        &[0.0; 4],
        &settings,
    )
    .unwrap();
    assert_eq!(run.termination, Termination::Completed);
    let last = run.t.len() - 1;
    for i in 0..4 {
        assert!(
            run.q[last * 4 + i].abs() < 1e-3,
            "q[{i}] = {}",
            run.q[last * 4 + i]
        );
    }
}

#[test]
fn an_uncontrolled_pendulum_falls_and_says_when() {
    let design = design_model();
    let plant = generated::by_name("spherical_pendulum").unwrap();
    let mut controller = Controller::new(design, DMatrix::zeros(2, 8), Law::FeedbackOnly).unwrap();
    let settings = SimSettings {
        t0: 0.0,
        t_end: 10.0,
        ..SimSettings::default()
    };
    let none =
        |_: f64, _: &[f64], _: &[f64], out: &mut [f64]| out.iter_mut().for_each(|x| *x = 0.0);
    let run = simulate(
        plant.as_ref(),
        &mut controller,
        &Rest,
        &none,
        &pendulum_margin,
        &[0.0, 0.0, 0.01, 0.0],
        &[0.0; 4],
        &settings,
    )
    .unwrap();
    match &run.termination {
        Termination::Fell { t, q, .. } => {
            assert!(*t > 0.1 && *t < 5.0, "fell at {t}");
            assert!(
                pendulum_margin(q).abs() < 1e-6,
                "located on the boundary: {q:?}"
            );
        }
        other => panic!("expected a fall, got {other}"),
    }
    assert!(run.q.iter().all(|x| x.is_finite()));
}

#[test]
fn a_run_across_a_breakpoint_restarts_and_stays_accurate() {
    use runtime::control::{Reference, coordinates_from};
    use runtime::inversion::{InversionSettings, invert};
    use runtime::trajectory::Trajectory;
    // The paper's ellipse stops abruptly at 16 pi: y_d' and v_ff jump there. The inversion
    // reports the jump, the reference has both one-sided values, and a simulation across it
    // (restarted there) is as accurate as its tolerance says, whatever the tolerance's last digits
    // (stepping across the jump made the error a matter of where the steps happened to fall).
    let design = design_model();
    let k = paper_gain(design.as_ref());
    let settings = InversionSettings {
        step: 4e-3,
        pre_window: 5.0,
        post_window: 5.0,
        ..InversionSettings::default()
    };
    let inversion = invert(design.as_ref(), &Trajectory::paper_ellipse(), &settings).unwrap();
    let stop = 16.0 * std::f64::consts::PI;
    let breaks = Reference::breakpoints(&inversion);
    assert_eq!(breaks.len(), 2);
    assert!(breaks[0].abs() < 1e-12 && (breaks[1] - stop).abs() < 1e-12);
    let (mut z, mut v) = (vec![0.0; 8], vec![0.0; 2]);
    let (mut zb, mut vb) = (vec![0.0; 8], vec![0.0; 2]);
    Reference::desired(&inversion, stop, &mut z, &mut v).unwrap();
    Reference::desired_before(&inversion, stop, &mut zb, &mut vb).unwrap();
    // x_d'' = a omega^2 cos(omega t) jumps by a omega^2 = 0.5 to rest.
    assert!((vb[0] - v[0] - 0.5).abs() < 1e-9, "{vb:?} vs {v:?}");

    let plant = generated::by_name("spherical_pendulum").unwrap();
    let mut controller = Controller::new(design, k, Law::Tracking).unwrap();
    let none =
        |_: f64, _: &[f64], _: &[f64], out: &mut [f64]| out.iter_mut().for_each(|x| *x = 0.0);
    // Start near the desired state a few seconds before the stop.
    let t0 = stop - 3.0;
    Reference::desired(&inversion, t0, &mut z, &mut v).unwrap();
    let (mut q0, mut qd0) = (vec![0.0; 4], vec![0.0; 4]);
    coordinates_from(controller.design(), &z, &mut q0, &mut qd0);
    q0[0] += 0.01;
    let mut run = |rtol: f64, atol: f64| {
        let settings = SimSettings {
            t0,
            t_end: stop + 3.0,
            sample_dt: 0.01,
            integrator: runtime::integrate::Settings::with_tolerances(rtol, atol),
        };
        simulate(
            plant.as_ref(),
            &mut controller,
            &inversion,
            &none,
            &pendulum_margin,
            &q0,
            &qd0,
            &settings,
        )
        .unwrap()
    };
    let tight = run(1e-12, 1e-13);
    for rtol in [1e-9, 1e-9 * (1.0 + 1e-10), 1e-9 * (1.0 + 1e-6), 1.003e-9] {
        let r = run(rtol, 1e-9);
        assert_eq!(r.termination, Termination::Completed);
        assert_eq!(r.t.len(), tight.t.len());
        let err =
            r.q.iter()
                .zip(&tight.q)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
        assert!(
            err < 3e-9,
            "rtol {rtol:e}: error {err:e} against the tight run"
        );
    }
}
