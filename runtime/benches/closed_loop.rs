//! The 70 s closed-loop simulation of Case 1 (Section 5.2) at relative tolerance 1e-9, and the
//! inversion it tracks, as the default job runs them.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector};
use runtime::MechanicalModel;
use runtime::control::{Controller, Law, linearize};
use runtime::disturbance::Disturbances;
use runtime::inversion::{InversionSettings, invert};
use runtime::simulate::{SimSettings, simulate};
use runtime::trajectory::Trajectory;

fn design() -> Box<dyn MechanicalModel> {
    let mut m = generated::by_name("spherical_pendulum").expect("generated");
    for p in ["Cx", "Cy", "CX", "CY"] {
        m.set_parameter(p, 0.0).expect("friction parameters");
    }
    m
}

fn case1(c: &mut Criterion) {
    let d = design();
    let (a, b) = linearize(d.as_ref()).expect("linearization");
    let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[
        100.0, 20.0, 100.0, 20.0, 100.0, 20.0, 100.0, 20.0,
    ]));
    let k = runtime::lqr::lqr(&a, &b, &q, &DMatrix::identity(2, 2))
        .expect("lqr")
        .k;
    let inversion = invert(
        d.as_ref(),
        &Trajectory::paper_ellipse(),
        &InversionSettings::default(),
    )
    .expect("inversion");
    let plant = generated::by_name("spherical_pendulum").expect("generated");
    let dist = Disturbances::paper(0.01, 0.02, 0).expect("disturbances");
    let exogenous = |t: f64, _: &[f64], qd: &[f64], out: &mut [f64]| {
        let _ = dist.generalized_forces_into(t, qd, out);
    };
    let margin = |q: &[f64]| 0.99 * 0.3 - (q[2] * q[2] + q[3] * q[3]).sqrt();
    let settings = SimSettings {
        t0: 0.0,
        t_end: 70.0,
        sample_dt: 0.01,
        // rtol = atol = 1e-9: against a reference at rtol 1e-12, atol 1e-13 the samples of the
        // 70 s run differ by at most 1.3e-9 m in position and 1.7e-8 m/s in velocity, whatever
        // the tolerances' last digits (the run restarts at the reference's breakpoint 16 pi;
        // stepping across it, the error ranged from 1.1e-9 to 1.1e-8 m under perturbations of
        // rtol by 1e-12 to 1e-2 relative). atol 1e-12 costs twice the evaluations for 1e-10 m.
        integrator: runtime::integrate::Settings::with_tolerances(1e-9, 1e-9),
    };
    let mut controller = Controller::new(design(), k, Law::Tracking).expect("controller");
    c.bench_function("case1 70 s closed loop, rtol = atol = 1e-9 (42)", |bench| {
        bench.iter(|| {
            simulate(
                plant.as_ref(),
                &mut controller,
                &inversion,
                &exogenous,
                &margin,
                &[-1.0, -1.0, 0.0, 0.0],
                &[0.0; 4],
                &settings,
            )
            .expect("runs")
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = case1
}
criterion_main!(benches);
