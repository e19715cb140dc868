//! Section 5.2 through the generic runtime: Case 1 (friction of Table 1, disturbances (44) with
//! RMS Delta_i1 = 0.01 and Delta_i2 = 0.02, initial state (51), RMS over [5, 50]) under the
//! tracking law (42) and the feedback-only law (43), and the transients of the paper's own,
//! non-smooth ellipse.

use nalgebra::{DMatrix, DVector};
use runtime::MechanicalModel;
use runtime::control::{Controller, Law, linearize};
use runtime::disturbance::Disturbances;
use runtime::inversion::{Inversion, InversionSettings, invert};
use runtime::simulate::{Run, SimSettings, Termination, simulate};
use runtime::trajectory::{Side, Trajectory};

fn design() -> Box<dyn MechanicalModel> {
    let mut m = generated::by_name("spherical_pendulum").unwrap();
    for p in ["Cx", "Cy", "CX", "CY"] {
        m.set_parameter(p, 0.0).unwrap();
    }
    m
}

fn gain(model: &dyn MechanicalModel) -> DMatrix<f64> {
    let (a, b) = linearize(model).unwrap();
    let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[
        100.0, 20.0, 100.0, 20.0, 100.0, 20.0, 100.0, 20.0,
    ]));
    runtime::lqr::lqr(&a, &b, &q, &DMatrix::identity(2, 2))
        .unwrap()
        .k
}

fn margin(q: &[f64]) -> f64 {
    0.99 * 0.3 - (q[2] * q[2] + q[3] * q[3]).sqrt()
}

fn run(
    inversion: &Inversion,
    law: Law,
    plant: &dyn MechanicalModel,
    dist: &Disturbances,
    q0: [f64; 4],
) -> Run {
    let d = design();
    let k = gain(d.as_ref());
    let mut controller = Controller::new(d, k, law).unwrap();
    let exogenous = |t: f64, _: &[f64], qd: &[f64], out: &mut [f64]| {
        dist.generalized_forces_into(t, qd, out)
            .expect("4 coordinates");
    };
    let settings = SimSettings {
        t0: 0.0,
        t_end: 70.0,
        sample_dt: 0.01,
        integrator: runtime::integrate::Settings::with_tolerances(1e-9, 1e-12),
    };
    simulate(
        plant,
        &mut controller,
        inversion,
        &exogenous,
        &margin,
        &q0,
        &[0.0; 4],
        &settings,
    )
    .unwrap()
}

/// (49): RMS of (x - x_d, y - y_d) over [5, 50].
fn rms_xy(run: &Run, inversion: &Inversion) -> f64 {
    let (mut ex, mut ey) = (Vec::new(), Vec::new());
    let (mut z, mut v) = (vec![0.0; 8], vec![0.0; 2]);
    for (i, &t) in run.t.iter().enumerate() {
        inversion
            .desired_into(t, Side::After, &mut z, &mut v)
            .unwrap();
        ex.push(run.q[4 * i] - z[0]);
        ey.push(run.q[4 * i + 1] - z[2]);
    }
    runtime::metrics::rms_pair(&run.t, &ex, &ey, 5.0, 50.0).unwrap()
}

#[test]
fn case_1_tracking_beats_feedback_only_and_both_stay_up() {
    let d = design();
    let inversion = invert(
        d.as_ref(),
        &Trajectory::paper_ellipse(),
        &InversionSettings::default(),
    )
    .unwrap();
    let plant = generated::by_name("spherical_pendulum").unwrap();
    let dist = Disturbances::paper(0.01, 0.02, 0).unwrap();
    let q0 = [-1.0, -1.0, 0.0, 0.0];
    let tracking = run(&inversion, Law::Tracking, plant.as_ref(), &dist, q0);
    let feedback = run(&inversion, Law::FeedbackOnly, plant.as_ref(), &dist, q0);
    assert_eq!(
        tracking.termination,
        Termination::Completed,
        "(42) must keep the pendulum in U"
    );
    assert_eq!(
        feedback.termination,
        Termination::Completed,
        "(43) must keep the pendulum in U"
    );
    let (r42, r43) = (rms_xy(&tracking, &inversion), rms_xy(&feedback, &inversion));
    println!("Case 1: RMS_xe_ye over [5, 50]: (42) {r42:.3e} m, (43) {r43:.3e} m");
    assert!(r42 < r43, "(42) {r42} should track better than (43) {r43}");
    assert!(r42 < 0.05, "(42) should track to centimetres: {r42}");
}

#[test]
fn the_paper_ellipse_has_transients_at_its_kinks() {
    // No friction, no disturbance, from rest at the origin: the only errors are the transients
    // that the velocity jumps of (36) at 0 and 16 pi cause (ERRATA item 5).
    let d = design();
    let inversion = invert(
        d.as_ref(),
        &Trajectory::paper_ellipse(),
        &InversionSettings::default(),
    )
    .unwrap();
    let (t0, _) = inversion.window();
    let plant = design();
    let k = gain(plant.as_ref());
    let mut controller = Controller::new(design(), k, Law::Tracking).unwrap();
    let none = |_: f64, _: &[f64], _: &[f64], out: &mut [f64]| out.fill(0.0);
    let settings = SimSettings {
        t0,
        t_end: 70.0,
        sample_dt: 0.002,
        integrator: runtime::integrate::Settings::with_tolerances(1e-10, 1e-12),
    };
    let run = simulate(
        plant.as_ref(),
        &mut controller,
        &inversion,
        &none,
        &margin,
        &[0.0; 4],
        &[0.0; 4],
        &settings,
    )
    .unwrap();
    assert_eq!(run.termination, Termination::Completed);
    let (mut z, mut v) = (vec![0.0; 8], vec![0.0; 2]);
    let err: Vec<f64> = run
        .t
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            inversion
                .desired_into(t, Side::After, &mut z, &mut v)
                .unwrap();
            (run.q[4 * i] - z[0]).hypot(run.q[4 * i + 1] - z[2])
        })
        .collect();
    let end = 16.0 * std::f64::consts::PI;
    let start = runtime::metrics::transient(&run.t, &err, 0.0, 10.0, 1e-3).unwrap();
    let stop = runtime::metrics::transient(&run.t, &err, end, 70.0, 1e-3).unwrap();
    println!(
        "paper ellipse: at t = 0 peak {:.3e} m at {:.3} s, below 1 mm after {:?} s; at 16 pi peak {:.3e} m, below 1 mm after {:?} s",
        start.peak,
        start.peak_time,
        start.settling_duration(0.0),
        stop.peak,
        stop.settling_duration(end)
    );
    // Before the kink the tracking is exact; after each kink the error is a transient that decays.
    let before = runtime::metrics::max_abs(&run.t, &err, t0, -0.01)
        .unwrap()
        .0;
    assert!(before < 1e-6, "error before t = 0: {before:e}");
    assert!(
        start.peak > 1e-3 && stop.peak > 1e-3,
        "the kinks cause visible transients"
    );
    assert!(start.settling_duration(0.0).is_some_and(|d| d < 10.0));
    assert!(stop.settling_duration(end).is_some_and(|d| d < 15.0));
}
