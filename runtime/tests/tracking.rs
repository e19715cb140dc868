//! The point of the method: exact output tracking through stable inversion and the law (42),
//! through the generic runtime only (the models come from `generated`, the code never names them).

use nalgebra::{DMatrix, DVector};
use runtime::MechanicalModel;
use runtime::control::{Controller, Law, linearize};
use runtime::inversion::{InversionSettings, invert};
use runtime::simulate::{SimSettings, Termination, simulate};
use runtime::trajectory::{Ease, Trajectory};

fn without_friction(name: &str) -> Box<dyn MechanicalModel> {
    let mut m = generated::by_name(name).unwrap();
    let info = m.info();
    for p in info.parameters {
        if ["Cx", "Cy", "CX", "CY", "bx", "btheta"].contains(&p.name) {
            m.set_parameter(p.name, 0.0).unwrap();
        }
    }
    m
}

fn lqr_gain(model: &dyn MechanicalModel, q_diag: &[f64]) -> DMatrix<f64> {
    let (a, b) = linearize(model).unwrap();
    let q = DMatrix::from_diagonal(&DVector::from_column_slice(q_diag));
    runtime::lqr::lqr(&a, &b, &q, &DMatrix::identity(b.ncols(), b.ncols()))
        .unwrap()
        .k
}

fn no_disturbance(_: f64, _: &[f64], _: &[f64], out: &mut [f64]) {
    out.fill(0.0);
}

fn pendulum_margin(q: &[f64]) -> f64 {
    0.99 * 0.3 - (q[2] * q[2] + q[3] * q[3]).sqrt()
}

#[test]
fn the_pendulum_tracks_a_smooth_ellipse_exactly() {
    let design = without_friction("spherical_pendulum");
    let trajectory = Trajectory::paper_ellipse_smooth();
    let inversion = invert(design.as_ref(), &trajectory, &InversionSettings::default()).unwrap();
    let (t0, t1) = inversion.window();
    let k = lqr_gain(
        design.as_ref(),
        &[100.0, 20.0, 100.0, 20.0, 100.0, 20.0, 100.0, 20.0],
    );
    let plant = without_friction("spherical_pendulum");
    let mut controller = Controller::new(design, k, Law::Tracking).unwrap();
    let settings = SimSettings {
        t0,
        t_end: t1,
        sample_dt: 0.01,
        integrator: runtime::integrate::Settings::with_tolerances(1e-11, 1e-13),
    };
    // At rest at the origin at the start of the pre-actuation window.
    let run = simulate(
        plant.as_ref(),
        &mut controller,
        &inversion,
        &no_disturbance,
        &pendulum_margin,
        &[0.0; 4],
        &[0.0; 4],
        &settings,
    )
    .unwrap();
    assert_eq!(run.termination, Termination::Completed);
    let (mut worst, mut moved_before, mut shape_before) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut z = vec![0.0; 8];
    let mut v = vec![0.0; 2];
    for (i, &t) in run.t.iter().enumerate() {
        inversion
            .desired_into(t, runtime::trajectory::Side::After, &mut z, &mut v)
            .unwrap();
        let q = &run.q[4 * i..4 * i + 4];
        worst = worst.max((q[0] - z[0]).abs()).max((q[1] - z[2]).abs());
        if t < 0.0 {
            moved_before = moved_before.max(q[2].abs().max(q[3].abs()));
            shape_before = shape_before.max((q[2] - z[4]).abs().max((q[3] - z[6]).abs()));
        }
    }
    assert!(worst < 1e-6, "max output error {worst:e} m");
    // Non-causal: the beam tilts before the pivot starts to move, as the inversion predicted. The
    // smooth start makes the precursor small (the path accelerates gently), but it is the
    // inversion's, not noise: the plant follows X_d, Y_d there a hundred times closer than it moves.
    assert!(
        moved_before > 1e-7,
        "max tilt before t = 0: {moved_before:e} m"
    );
    assert!(
        shape_before < moved_before / 100.0,
        "shape error before t = 0: {shape_before:e} m"
    );
    println!(
        "smooth ellipse: max |x - x_d|, |y - y_d| = {worst:e} m; tilt before t = 0 up to {moved_before:e} m"
    );
}

#[test]
fn the_same_code_tracks_a_line_with_the_cart_pole() {
    let design = without_friction("cart_pole");
    let trajectory =
        Trajectory::line(&[0.0], &[1.0], 0.0, 20.0, Ease::Smooth { ramp: 4.0 }).unwrap();
    let inversion = invert(design.as_ref(), &trajectory, &InversionSettings::default()).unwrap();
    let (t0, t1) = inversion.window();
    let k = lqr_gain(design.as_ref(), &[100.0, 20.0, 100.0, 20.0]);
    let plant = without_friction("cart_pole");
    let mut controller = Controller::new(design, k, Law::Tracking).unwrap();
    let settings = SimSettings {
        t0,
        t_end: t1.min(25.0),
        sample_dt: 0.01,
        integrator: runtime::integrate::Settings::with_tolerances(1e-11, 1e-13),
    };
    let margin = |q: &[f64]| 1.2 - q[1].abs();
    let run = simulate(
        plant.as_ref(),
        &mut controller,
        &inversion,
        &no_disturbance,
        &margin,
        &[0.0; 2],
        &[0.0; 2],
        &settings,
    )
    .unwrap();
    assert_eq!(run.termination, Termination::Completed);
    let mut z = vec![0.0; 4];
    let mut v = vec![0.0; 1];
    let mut worst = 0.0_f64;
    for (i, &t) in run.t.iter().enumerate() {
        inversion
            .desired_into(t, runtime::trajectory::Side::After, &mut z, &mut v)
            .unwrap();
        worst = worst.max((run.q[2 * i] - z[0]).abs());
    }
    assert!(worst < 1e-6, "cart-pole max output error {worst:e} m");
}
