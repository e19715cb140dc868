//! Stable inversion on the generated models: the paper's ellipse on the spherical pendulum
//! (Sections 4.3 and 5.1), the split (28)-(29), the typed failures, and the cart-pole on a line.

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};
use runtime::MechanicalModel;
use runtime::inversion::{HyperbolicSplit, InversionError, InversionSettings, invert};
use runtime::trajectory::{Ease, Side, Trajectory};

/// The design model (20): the pendulum without friction.
fn pendulum() -> generated::spherical_pendulum::Model {
    let mut m = generated::spherical_pendulum::Model::default();
    for p in ["Cx", "Cy", "CX", "CY"] {
        m.set_parameter(p, 0.0).unwrap();
    }
    m
}

fn sup(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

#[test]
fn paper_ellipse_residual_and_decay() {
    let model = pendulum();
    let traj = Trajectory::paper_ellipse();
    let inv = invert(&model, &traj, &InversionSettings::default()).unwrap();
    let r = inv.report();
    println!("{r:?}");
    // The internal dynamics hold along the result, between the nodes too.
    assert!(
        r.residual <= 1e-6,
        "residual {} at t = {}",
        r.residual,
        r.residual_t
    );
    assert!(r.error_estimate <= 1e-9);
    assert!(
        r.rate.is_some_and(|rho| rho < 0.05),
        "contraction rate {:?}",
        r.rate
    );
    // The window is [-10, 16 pi + 10]; zeta_d decays to 0 at both ends...
    let (t0, t1) = inv.window();
    assert_eq!(t0, -10.0);
    assert!((t1 - (16.0 * PI + 10.0)).abs() < 1e-12);
    assert!(
        r.boundary.0 < 1e-12 && r.boundary.1 < 1e-12,
        "{:?}",
        r.boundary
    );
    // ... but moves before t = 0: the answer is non-causal (Remark 1), and decays backwards like
    // e^(4.95 t).
    let (z_early, _) = inv.desired(-2.0, Side::After).unwrap();
    let (z_pre, _) = inv.desired(-0.5, Side::After).unwrap();
    let pre = sup(&z_pre[4..]);
    assert!(pre > 1e-3, "zeta_d(-0.5) = {:?}", &z_pre[4..]);
    let ratio = sup(&z_early[4..]) / pre;
    assert!(
        (ratio - (-4.95f64 * 1.5).exp()).abs() < 0.2 * ratio,
        "decay ratio {ratio}"
    );
    // The pendulum leans well inside U.
    let mut worst: f64 = 0.0;
    for &t in inv.nodes().iter().step_by(50) {
        let (z, _) = inv.desired(t, Side::After).unwrap();
        worst = worst.max(z[4].hypot(z[6]));
    }
    assert!(worst < 0.1, "max |(X, Y)| = {worst}");
}

#[test]
fn halving_the_step_changes_little() {
    let model = pendulum();
    let traj = Trajectory::paper_ellipse();
    let base = InversionSettings {
        pre_window: 6.0,
        post_window: 6.0,
        ..InversionSettings::default()
    };
    let coarse = invert(&model, &traj, &base).unwrap();
    let fine = invert(
        &model,
        &traj,
        &InversionSettings {
            step: base.step / 2.0,
            ..base
        },
    )
    .unwrap();
    let mut worst: f64 = 0.0;
    let (mut a, mut b) = (vec![0.0; 8], vec![0.0; 8]);
    let (mut va, mut vb) = (vec![0.0; 2], vec![0.0; 2]);
    // At the coarse nodes and halfway between them (where the interpolant works).
    for w in coarse.nodes().windows(2).step_by(7) {
        for t in [w[0], 0.5 * (w[0] + w[1])] {
            coarse
                .desired_into(t, Side::After, &mut a, &mut va)
                .unwrap();
            fine.desired_into(t, Side::After, &mut b, &mut vb).unwrap();
            for (x, y) in a.iter().zip(&b) {
                worst = worst.max((x - y).abs());
            }
        }
    }
    println!("halving the step changes z_d by {worst:.3e}");
    assert!(worst < 1e-6, "halving the step changes z_d by {worst}");
}

#[test]
fn the_split_reproduces_28_and_29() {
    let model = pendulum();
    let split = HyperbolicSplit::of_model(&model, 1e-6).unwrap();
    let alpha = (3.0 * 9.8 / (4.0 * 0.3f64)).sqrt();
    // A_zeta of (27).
    let mut a = DMatrix::<f64>::zeros(4, 4);
    a[(0, 1)] = 1.0;
    a[(1, 0)] = alpha * alpha;
    a[(2, 3)] = 1.0;
    a[(3, 2)] = alpha * alpha;
    assert!((&split.a_zeta - &a).amax() < 1e-12, "{}", split.a_zeta);
    // P^-1 A_zeta P is diagonal: -alpha twice, then +alpha twice (29).
    let d = &split.p_inv * &split.a_zeta * &split.p;
    let expected = [-alpha, -alpha, alpha, alpha];
    for i in 0..4 {
        for j in 0..4 {
            let want = if i == j { expected[i] } else { 0.0 };
            assert!((d[(i, j)] - want).abs() < 1e-10, "P^-1 A P =\n{d}");
        }
    }
    assert_eq!((split.stable_dim(), split.unstable_dim()), (2, 2));
    assert!((&split.a_eta() - &d).amax() < 1e-10);
    // Every column of P is parallel to a column of (28) (eigenvectors are unique up to scale
    // here, and up to mixing within each eigenspace in general; the pivoted choice happens to
    // give (28) exactly).
    let paper = [
        [1.0, -alpha, 0.0, 0.0],
        [0.0, 0.0, 1.0, -alpha],
        [1.0, alpha, 0.0, 0.0],
        [0.0, 0.0, 1.0, alpha],
    ];
    for (j, col) in paper.iter().enumerate() {
        let c = DVector::from_column_slice(col);
        let pj = split.p.column(j).into_owned();
        let cos = pj.dot(&c) / (pj.norm() * c.norm());
        assert!((cos.abs() - 1.0).abs() < 1e-12, "column {j}: {pj} vs {c}");
        assert!((&pj - &c).amax() < 1e-12, "column {j}: {pj}");
    }
    // P^-1 of (28).
    let k = 0.5 / alpha;
    let paper_inv = DMatrix::from_row_slice(
        4,
        4,
        &[
            0.5, -k, 0.0, 0.0, 0.0, 0.0, 0.5, -k, 0.5, k, 0.0, 0.0, 0.0, 0.0, 0.5, k,
        ],
    );
    assert!((&split.p_inv - &paper_inv).amax() < 1e-12);
}

#[test]
fn a_pendulum_without_gravity_is_not_hyperbolic() {
    let mut model = pendulum();
    model.set_parameter("g", 0.0).unwrap();
    let err = HyperbolicSplit::of_model(&model, 1e-6).unwrap_err();
    assert!(
        matches!(err, InversionError::NotHyperbolic { re, .. } if re.abs() < 1e-6),
        "{err}"
    );
    let err = invert(
        &model,
        &Trajectory::paper_ellipse(),
        &InversionSettings::default(),
    )
    .unwrap_err();
    assert!(matches!(err, InversionError::NotHyperbolic { .. }), "{err}");
    println!("{err}");
}

#[test]
fn a_too_aggressive_trajectory_is_a_typed_error() {
    let model = pendulum();
    // The ellipse 20 times faster (the same four laps): v_ff reaches 400 m/s^2.
    let fast = Trajectory::ellipse(2.0, 4.0, 10.0, 0.0, 16.0 * PI / 20.0, Ease::Abrupt).unwrap();
    let err = invert(&model, &fast, &InversionSettings::default()).unwrap_err();
    println!("{err}");
    match err {
        InversionError::OutOfDomain { t, iteration, .. } => {
            assert!(t.is_finite() && iteration >= 1)
        }
        InversionError::Diverged {
            iteration, change, ..
        } => assert!(iteration >= 1 && !change.is_nan()),
        InversionError::Stalled { iteration, .. } => assert!(iteration >= 1),
        other => panic!("unexpected error {other:?}"),
    }
    // Without the coarse grid the fine iteration fails the same way.
    let err = invert(
        &model,
        &fast,
        &InversionSettings {
            coarsening: 1,
            ..InversionSettings::default()
        },
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            InversionError::OutOfDomain { .. }
                | InversionError::Diverged { .. }
                | InversionError::Stalled { .. }
        ),
        "{err}"
    );
}

#[test]
fn leaving_the_domain_is_a_typed_error_naming_t_and_the_constraint() {
    // Stable inversion checks the domain only through the model's own evaluations (the contract
    // of `MechanicalModel::internal_dynamics`): a run that leaves U must still say where, in
    // which iteration and which constraint, the same with any thread count and with or without
    // the residual check.
    let model = pendulum();
    let fast = Trajectory::ellipse(2.0, 4.0, 10.0, 0.0, 16.0 * PI / 20.0, Ease::Abrupt).unwrap();
    // Without the coarse grid every pass runs on the fine one, whose 22.5k nodes are enough for
    // the threaded passes: the thread counts then take different code.
    let run = |threads, check_residual| {
        let settings = InversionSettings {
            threads,
            check_residual,
            coarsening: 1,
            ..InversionSettings::default()
        };
        invert(&model, &fast, &settings).unwrap_err()
    };
    let err = run(1, true);
    match &err {
        InversionError::OutOfDomain {
            t,
            iteration,
            constraint,
        } => {
            assert!(*t > -10.0 && *t < fast.end() + 10.0, "t = {t}");
            assert!(*iteration >= 1);
            assert_eq!(*constraint, "sqrt(L^2 - X^2 - Y^2) > 0");
        }
        other => panic!("expected OutOfDomain, got {other:?}"),
    }
    assert_eq!(run(2, true), err);
    assert_eq!(run(1, false), err);
}

#[test]
fn the_same_code_inverts_the_cart_pole_on_a_line() {
    let mut model = generated::cart_pole::Model::default();
    for p in ["bx", "btheta"] {
        model.set_parameter(p, 0.0).unwrap();
    }
    // x_d = 1.5 t after a 4 s smooth start: theta_d must lean forward before and during the
    // start (non-causally) and return to upright at constant speed.
    let line = Trajectory::line(&[0.0], &[1.5], 0.0, 10.0, Ease::Smooth { ramp: 4.0 }).unwrap();
    let inv = invert(&model, &line, &InversionSettings::default()).unwrap();
    let r = inv.report();
    println!("{r:?}");
    assert!(r.residual <= 1e-6, "residual {}", r.residual);
    assert_eq!(inv.state_dim(), 4);
    assert_eq!(inv.input_dim(), 1);
    let theta = |t: f64| inv.desired(t, Side::After).unwrap().0[2];
    assert!(theta(-0.3).abs() > 1e-4, "theta_d(-0.3) = {}", theta(-0.3));
    assert!(theta(1.0).abs() > 1e-3);
    assert!(theta(8.0).abs() < 1e-6, "theta_d(8) = {}", theta(8.0));
    assert!(r.boundary.0 < 1e-12 && r.boundary.1 < 1e-12);
    // The pure ramp from minus infinity keeps the pole upright exactly.
    let ramp = Trajectory::ramp(&[0.0], &[1.5], 0.0, 10.0).unwrap();
    let inv = invert(&model, &ramp, &InversionSettings::default()).unwrap();
    assert!(inv.nodes().iter().all(|&t| theta_of(&inv, t).abs() < 1e-12));
}

fn theta_of(inv: &runtime::inversion::Inversion, t: f64) -> f64 {
    inv.desired(t, Side::After).unwrap().0[2]
}

#[test]
fn one_sided_at_breakpoints() {
    let model = pendulum();
    let inv = invert(
        &model,
        &Trajectory::paper_ellipse(),
        &InversionSettings::default(),
    )
    .unwrap();
    let (zb, vb) = inv.desired(0.0, Side::Before).unwrap();
    let (za, va) = inv.desired(0.0, Side::After).unwrap();
    // y_d' jumps by b omega = 2, x_d'' by a omega^2 = 0.5; zeta_d is continuous.
    assert!((za[3] - zb[3] - 2.0).abs() < 1e-12);
    assert!((va[0] - vb[0] - 0.5).abs() < 1e-12);
    for i in 4..8 {
        assert!((za[i] - zb[i]).abs() < 1e-12);
    }
    // zeta_d' = s jumps with v_ff: X_d'' changes by -3/4 * 0.5 at the equilibrium.
    let (mut z, mut zd_b, mut zd_a) = (vec![0.0; 4], vec![0.0; 4], vec![0.0; 4]);
    inv.zeta_into(0.0, Side::Before, &mut z, &mut zd_b).unwrap();
    inv.zeta_into(0.0, Side::After, &mut z, &mut zd_a).unwrap();
    assert!(
        ((zd_a[1] - zd_b[1]) + 0.375).abs() < 1e-3,
        "{zd_b:?} {zd_a:?}"
    );
    // A node sits exactly on each breakpoint.
    assert!(inv.nodes().contains(&0.0));
    assert!(inv.nodes().contains(&(16.0 * PI)));
}

#[test]
fn exact_tracking_of_the_smooth_ellipse_open_loop() {
    // Feeding u_ff of (42) (no feedback) to the design model from z_d(t0) must reproduce z_d:
    // this checks zeta_d, v_ff and their consistency end to end. The open loop (the force held
    // at u_ff, the pivot free) is unstable: the beam falls about its centre of mass at
    // sqrt(3 g / L) = 9.9 1/s, so any discrepancy grows 20-fold per 0.3 s; hence the short
    // horizon.
    let model = pendulum();
    let inv = invert(
        &model,
        &Trajectory::paper_ellipse_smooth(),
        &InversionSettings::default(),
    )
    .unwrap();
    let (t0, dt, steps) = (3.0, 1e-3, 800);
    let (mut z, _) = inv.desired(t0, Side::After).unwrap();
    let f = |t: f64, z: &[f64]| -> Vec<f64> {
        let mut u = [0.0; 2];
        inv.feedforward_input(&model, t, Side::After, &mut u)
            .unwrap();
        let q = [z[0], z[2], z[4], z[6]];
        let qd = [z[1], z[3], z[5], z[7]];
        let mut a = [0.0; 4];
        model.accelerations(&q, &qd, &u, &[0.0; 4], &mut a).unwrap();
        vec![z[1], a[0], z[3], a[1], z[5], a[2], z[7], a[3]]
    };
    let mut worst: f64 = 0.0;
    for i in 0..steps {
        let t = t0 + i as f64 * dt;
        let k1 = f(t, &z);
        let y: Vec<f64> = z.iter().zip(&k1).map(|(a, b)| a + 0.5 * dt * b).collect();
        let k2 = f(t + 0.5 * dt, &y);
        let y: Vec<f64> = z.iter().zip(&k2).map(|(a, b)| a + 0.5 * dt * b).collect();
        let k3 = f(t + 0.5 * dt, &y);
        let y: Vec<f64> = z.iter().zip(&k3).map(|(a, b)| a + dt * b).collect();
        let k4 = f(t + dt, &y);
        for j in 0..8 {
            z[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
        let (zd, _) = inv.desired(t + dt, Side::After).unwrap();
        let dev = z
            .iter()
            .zip(&zd)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if i == 199 {
            assert!(dev < 1e-8, "deviation {dev} after 0.2 s");
        }
        worst = worst.max(dev);
    }
    println!("open-loop deviation from z_d over 0.8 s: {worst:.2e}");
    assert!(worst < 1e-6, "open-loop deviation {worst}");
}

#[test]
fn results_do_not_depend_on_threads_or_dispatch() {
    let model = pendulum();
    let traj = Trajectory::paper_ellipse();
    let one = InversionSettings {
        threads: 1,
        ..InversionSettings::default()
    };
    let a = invert(&model, &traj, &one).unwrap();
    let b = invert(&model, &traj, &InversionSettings { threads: 3, ..one }).unwrap();
    let boxed = generated::by_name("spherical_pendulum").unwrap();
    let mut boxed = boxed;
    for p in ["Cx", "Cy", "CX", "CY"] {
        boxed.set_parameter(p, 0.0).unwrap();
    }
    let c = invert(boxed.as_ref(), &traj, &one).unwrap();
    assert_eq!(a.report(), b.report());
    assert_eq!(a.report(), c.report());
    for j in (0..a.nodes().len()).step_by(97) {
        assert_eq!(a.node_zeta(j), b.node_zeta(j));
        assert_eq!(a.node_zeta(j), c.node_zeta(j));
    }
}

#[test]
fn a_cart_pole_asked_too_much_fails_typed() {
    let mut model = generated::cart_pole::Model::default();
    for p in ["bx", "btheta"] {
        model.set_parameter(p, 0.0).unwrap();
    }
    // 40 m/s reached within 0.5 s: accelerations near 150 m/s^2 tip the pole past horizontal.
    let line = Trajectory::line(&[0.0], &[40.0], 0.0, 5.0, Ease::Smooth { ramp: 0.5 }).unwrap();
    let err = invert(&model, &line, &InversionSettings::default()).unwrap_err();
    println!("{err}");
    assert!(
        matches!(
            err,
            InversionError::Diverged { .. }
                | InversionError::Stalled { .. }
                | InversionError::NotConverged { .. }
                | InversionError::Model { .. }
        ),
        "{err:?}"
    );
}

#[test]
fn bad_input_is_a_typed_error() {
    let model = pendulum();
    let traj = Trajectory::paper_ellipse();
    for (settings, field) in [
        (
            InversionSettings {
                step: 0.0,
                ..InversionSettings::default()
            },
            "step",
        ),
        (
            InversionSettings {
                step: f64::NAN,
                ..InversionSettings::default()
            },
            "step",
        ),
        (
            InversionSettings {
                tolerance: -1.0,
                ..InversionSettings::default()
            },
            "tolerance",
        ),
        (
            InversionSettings {
                max_iterations: 0,
                ..InversionSettings::default()
            },
            "max_iterations",
        ),
        (
            InversionSettings {
                pre_window: f64::INFINITY,
                ..InversionSettings::default()
            },
            "pre_window",
        ),
        (
            InversionSettings {
                coarsening: 0,
                ..InversionSettings::default()
            },
            "coarsening",
        ),
    ] {
        let err = invert(&model, &traj, &settings).unwrap_err();
        assert!(
            matches!(err, InversionError::Settings { field: f, .. } if f == field),
            "{err}"
        );
    }
    // A one-output trajectory for a two-output model.
    let line = Trajectory::line(&[0.0], &[1.0], 0.0, 5.0, Ease::Abrupt).unwrap();
    assert!(matches!(
        invert(&model, &line, &InversionSettings::default()),
        Err(InversionError::Outputs { .. })
    ));
    // A grid too large to allocate is refused before allocating.
    let huge = InversionSettings {
        step: 1e-9,
        ..InversionSettings::default()
    };
    assert!(matches!(
        invert(&model, &traj, &huge),
        Err(InversionError::Settings { field: "step", .. })
    ));
    // Too few iterations: typed, with the count.
    let err = invert(
        &model,
        &traj,
        &InversionSettings {
            max_iterations: 1,
            coarsening: 1,
            ..InversionSettings::default()
        },
    )
    .unwrap_err();
    assert!(
        matches!(err, InversionError::NotConverged { iterations: 1, .. }),
        "{err}"
    );
    let inv = invert(&model, &traj, &InversionSettings::default()).unwrap();
    assert!(inv.desired(f64::NAN, Side::After).is_err());
    assert!(
        inv.desired_into(1.0, Side::After, &mut [0.0; 3], &mut [0.0; 2])
            .is_err()
    );
    // Outside the window: the end values.
    let (z, v) = inv.desired(-100.0, Side::After).unwrap();
    assert!(z.iter().chain(&v).all(|x| x.abs() < 1e-12));
}
