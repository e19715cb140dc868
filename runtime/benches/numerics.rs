//! The numerics under the simulations: the CARE solve of (40)-(41), DOP853 on the spherical
//! pendulum's free motion (gravity reversed, so that it stays in U), and a 70 s closed loop of
//! the paper's length (LQR regulation of the upright pendulum under the Case 2 disturbances).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector};
use runtime::MechanicalModel;
use runtime::disturbance::Disturbances;
use runtime::integrate::{Control, Settings, integrate};
use runtime::lqr::lqr;

fn paper_lqr_problem() -> [DMatrix<f64>; 4] {
    let w2 = 3.0 * 9.8 / (4.0 * 0.3);
    let mut a = DMatrix::<f64>::zeros(8, 8);
    for (i, j, v) in [
        (0, 1, 1.0),
        (2, 3, 1.0),
        (4, 5, 1.0),
        (5, 4, w2),
        (6, 7, 1.0),
        (7, 6, w2),
    ] {
        a[(i, j)] = v;
    }
    let mut b = DMatrix::<f64>::zeros(8, 2);
    for (i, j, v) in [(1, 0, 1.0), (3, 1, 1.0), (5, 0, -0.75), (7, 1, -0.75)] {
        b[(i, j)] = v;
    }
    let q = DMatrix::from_diagonal(&DVector::from_vec(vec![
        100.0, 20.0, 100.0, 20.0, 100.0, 20.0, 100.0, 20.0,
    ]));
    [a, b, q, DMatrix::identity(2, 2)]
}

fn care(c: &mut Criterion) {
    let [a, b, q, r] = paper_lqr_problem();
    c.bench_function("care_paper_40", |bench| {
        bench.iter(|| lqr(black_box(&a), black_box(&b), black_box(&q), black_box(&r)).unwrap())
    });
}

fn free_motion(c: &mut Criterion) {
    let mut model = generated::spherical_pendulum::Model::default();
    model.set_parameter("g", -9.8).unwrap();
    for p in ["Cx", "Cy", "CX", "CY"] {
        model.set_parameter(p, 0.0).unwrap();
    }
    let z0 = [0.1, -0.2, 0.12, -0.05, 0.3, 0.1, -0.4, 0.5];
    let settings = Settings::with_tolerances(1e-9, 1e-11);
    let rhs = |_t: f64, z: &[f64], dz: &mut [f64]| {
        let (q, qd) = z.split_at(4);
        let (dq, dqd) = dz.split_at_mut(4);
        dq.copy_from_slice(qd);
        model.accelerations(q, qd, &[0.0, 0.0], &[0.0; 4], dqd)
    };
    let stats = integrate(rhs, 0.0, &z0, 10.0, &settings, |_| Control::Continue)
        .unwrap()
        .stats;
    eprintln!("free motion 10 s at rtol 1e-9: {stats:?}");
    c.bench_function("dop853_pendulum_free_10s_rtol1e-9", |bench| {
        bench.iter(|| {
            integrate(rhs, 0.0, black_box(&z0), 10.0, &settings, |_| {
                Control::Continue
            })
            .unwrap()
        })
    });
}

fn closed_loop(c: &mut Criterion) {
    // Regulation of the upright pendulum at the origin by (42) with z_d = 0 and the LQR gain of
    // (41), under the Case 2 disturbances (44) and the model's friction, from a 2 cm offset of the
    // pivot: the cost of one 70 s simulation of Section 5 without the stable-inversion feedforward.
    let model = generated::spherical_pendulum::Model::default();
    let [a, b, q, r] = paper_lqr_problem();
    let k = lqr(&a, &b, &q, &r).unwrap().k;
    let k: Vec<f64> = k.iter().copied().collect::<Vec<_>>();
    // nalgebra stores column-major: k[i + 2 j] is K[i, j].
    let dist = Disturbances::paper(0.05, 0.1, 0).unwrap();
    let settings = Settings::with_tolerances(1e-9, 1e-11);
    let rhs = |t: f64, s: &[f64], ds: &mut [f64]| -> Result<(), runtime::EvalError> {
        let (q, qd) = s.split_at(4);
        let z = [q[0], qd[0], q[1], qd[1], q[2], qd[2], q[3], qd[3]];
        let mut v = [0.0; 2];
        for (i, vi) in v.iter_mut().enumerate() {
            *vi = -(0..8).map(|j| k[i + 2 * j] * z[j]).sum::<f64>();
        }
        let mut vf = [0.0; 4];
        dist.generalized_forces_into(t, qd, &mut vf).map_err(|_| {
            runtime::EvalError::Dimension {
                argument: "qd",
                expected: 4,
                got: qd.len(),
            }
        })?;
        let mut u = [0.0; 2];
        // The design model (20) has no disturbance: the controller does not see vf.
        model.input_for(q, qd, &v, &[0.0; 4], &mut u)?;
        let (dq, dqd) = ds.split_at_mut(4);
        dq.copy_from_slice(qd);
        model.accelerations(q, qd, &u, &vf, dqd)
    };
    let s0 = [0.02, -0.02, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let sol = integrate(rhs, 0.0, &s0, 70.0, &settings, |_| Control::Continue).unwrap();
    eprintln!(
        "closed loop 70 s at rtol 1e-9: {:?}, final |(x, y)| = {:.2e}",
        sol.stats,
        sol.y[0].hypot(sol.y[1])
    );
    let mut g = c.benchmark_group("closed_loop");
    // The parts of the right-hand side, to separate its cost from the integrator's.
    let mut ds = [0.0; 8];
    let s_mid = [0.3, -0.2, 0.01, -0.02, 0.4, 0.1, -0.05, 0.03];
    g.bench_function("rhs_one_evaluation", |bench| {
        bench.iter(|| rhs(black_box(12.3), black_box(&s_mid), &mut ds).unwrap())
    });
    let mut vf = [0.0; 4];
    g.bench_function("disturbance_forces_one_evaluation", |bench| {
        bench.iter(|| {
            dist.generalized_forces_into(black_box(12.3), black_box(&s_mid[4..]), &mut vf)
                .unwrap()
        })
    });
    g.sample_size(20);
    g.bench_function("dop853_pendulum_lqr_case2_70s_rtol1e-9", |bench| {
        bench.iter(|| {
            integrate(rhs, 0.0, black_box(&s0), 70.0, &settings, |_| {
                Control::Continue
            })
            .unwrap()
        })
    });
    let no_dense = Settings {
        dense_output: false,
        ..settings
    };
    g.bench_function("dop853_pendulum_lqr_case2_70s_rtol1e-9_no_dense", |bench| {
        bench.iter(|| {
            integrate(rhs, 0.0, black_box(&s0), 70.0, &no_dense, |_| {
                Control::Continue
            })
            .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, care, free_motion, closed_loop);
criterion_main!(benches);
