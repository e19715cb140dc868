//! Trajectories: the paper's ellipse (35)-(37) and its breakpoints, the smooth variant, circles,
//! lines, minimum-snap profiles and the typed errors.

use std::f64::consts::PI;

use approx::assert_abs_diff_eq;
use proptest::prelude::*;
use runtime::trajectory::{
    AccelerationBound, BoundNorm, Ease, Extension, MAX_ORDER, MinimumSnap, Piece, Side, Trajectory,
    TrajectoryError,
};

fn derivs(traj: &Trajectory, t: f64, side: Side) -> Vec<f64> {
    let mut out = vec![0.0; (MAX_ORDER + 1) * traj.dim()];
    traj.eval_into(t, side, MAX_ORDER, &mut out).unwrap();
    out
}

/// Checks derivative `r + 1` against a central difference of derivative `r` at `t`.
fn assert_consistent(traj: &Trajectory, t: f64, tol: f64) {
    let m = traj.dim();
    let e = 1e-5;
    let (lo, hi) = (
        derivs(traj, t - e, Side::After),
        derivs(traj, t + e, Side::After),
    );
    let mid = derivs(traj, t, Side::After);
    for r in 0..MAX_ORDER {
        for i in 0..m {
            let fd = (hi[r * m + i] - lo[r * m + i]) / (2.0 * e);
            let exact = mid[(r + 1) * m + i];
            assert!(
                (fd - exact).abs() <= tol * (1.0 + exact.abs()),
                "t = {t}, order {r}, output {i}: fd {fd} vs {exact}"
            );
        }
    }
}

#[test]
fn paper_ellipse_matches_35_to_37() {
    let traj = Trajectory::paper_ellipse();
    let (a, b, w) = (2.0, 4.0, 0.5);
    for &t in &[0.3, 1.0, 7.7, 25.0, 50.0] {
        let s = traj.sample(t, Side::After).unwrap();
        assert_abs_diff_eq!(s.position[0], a * (1.0 - (w * t).cos()), epsilon = 1e-13);
        assert_abs_diff_eq!(s.position[1], b * (w * t).sin(), epsilon = 1e-13);
        assert_abs_diff_eq!(s.velocity[0], a * w * (w * t).sin(), epsilon = 1e-13);
        assert_abs_diff_eq!(s.velocity[1], b * w * (w * t).cos(), epsilon = 1e-13);
        assert_abs_diff_eq!(
            s.acceleration[0],
            a * w * w * (w * t).cos(),
            epsilon = 1e-13
        );
        assert_abs_diff_eq!(
            s.acceleration[1],
            -b * w * w * (w * t).sin(),
            epsilon = 1e-13
        );
    }
    // At rest outside [0, 16 pi].
    for &t in &[-3.0, 16.0 * PI + 0.1, 1e3] {
        assert!(
            derivs(&traj, t, Side::After)
                .iter()
                .all(|&v| v.abs() < 1e-12)
        );
    }
}

#[test]
fn paper_ellipse_breakpoints_are_honest() {
    // ERRATA item 5: with omega = 0.5 rad/s the ellipse closes at 16 pi, and y_d' jumps by
    // b omega = 2 at both ends.
    let traj = Trajectory::paper_ellipse();
    let bps = traj.breakpoints();
    assert_eq!(bps.len(), 2);
    assert_eq!(bps[0].t, 0.0);
    assert_abs_diff_eq!(bps[1].t, 16.0 * PI);
    for bp in bps {
        assert_eq!(bp.jump_order, Some(1));
        assert_abs_diff_eq!(bp.jump, 2.0, epsilon = 1e-12);
        let (l, r) = (
            traj.sample(bp.t, Side::Before).unwrap(),
            traj.sample(bp.t, Side::After).unwrap(),
        );
        assert_abs_diff_eq!(l.position[0], r.position[0], epsilon = 1e-12);
        assert_abs_diff_eq!(l.position[1], r.position[1], epsilon = 1e-12);
        assert_abs_diff_eq!((l.velocity[1] - r.velocity[1]).abs(), 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(
            (l.acceleration[0] - r.acceleration[0]).abs(),
            0.5,
            epsilon = 1e-12
        );
    }
    assert_eq!(traj.continuity(), Some(0));
    // ERRATA item 10: sup |y_d''|_inf is 1.0.
    let (peak, _) = traj.peak_acceleration(1e-3).unwrap();
    assert_abs_diff_eq!(peak, 1.0, epsilon = 1e-6);
}

#[test]
fn smooth_ellipse_is_c4_and_the_same_size() {
    let traj = Trajectory::paper_ellipse_smooth();
    assert_eq!(traj.continuity(), Some(MAX_ORDER));
    assert!(traj.breakpoints().iter().all(|b| b.jump_order.is_none()));
    assert_abs_diff_eq!(traj.end(), 20.0 * PI, epsilon = 1e-12);
    let (mut xmax, mut ymax, mut ymin): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let mut t = 0.0;
    while t <= traj.end() {
        let s = traj.sample(t, Side::After).unwrap();
        xmax = xmax.max(s.position[0]);
        ymax = ymax.max(s.position[1]);
        ymin = ymin.min(s.position[1]);
        t += 1e-2;
    }
    assert_abs_diff_eq!(xmax, 4.0, epsilon = 1e-3);
    assert_abs_diff_eq!(ymax, 4.0, epsilon = 1e-3);
    assert_abs_diff_eq!(ymin, -4.0, epsilon = 1e-3);
    // Back at the origin at rest.
    let end = traj.sample(traj.end(), Side::Before).unwrap();
    assert!(
        end.position
            .iter()
            .chain(&end.velocity)
            .all(|v| v.abs() < 1e-12)
    );
    for bp in traj.breakpoints() {
        assert_consistent(&traj, bp.t + 1e-3, 1e-5);
    }
}

#[test]
fn uniform_sampling_matches_pointwise_evaluation() {
    // The paper's ellipse is one constant-speed harmonic (rotation recurrence, order-2 fast
    // path); the smooth one adds polynomial phases (the general formulas) at both ends.
    for traj in [
        Trajectory::paper_ellipse(),
        Trajectory::paper_ellipse_smooth(),
    ] {
        for order in [2, MAX_ORDER] {
            let (t0, h, n) = (-1.0, 1e-3, 70_000);
            let m = traj.dim();
            let stride = (order + 1) * m;
            let mut grid = vec![0.0; n * stride];
            traj.eval_uniform(t0, h, n, Side::After, order, &mut grid)
                .unwrap();
            let mut one = vec![0.0; stride];
            let mut worst: f64 = 0.0;
            for j in (0..n).step_by(7) {
                traj.eval_into(t0 + j as f64 * h, Side::After, order, &mut one)
                    .unwrap();
                for (a, b) in one.iter().zip(&grid[j * stride..(j + 1) * stride]) {
                    worst = worst.max((a - b).abs());
                }
            }
            assert!(
                worst < 1e-12,
                "order {order}: uniform sampling drifts by {worst}"
            );
        }
    }
}

#[test]
fn the_order_two_fast_path_is_the_general_formula() {
    // eval_into with order 2 takes a shortcut for constant-speed harmonics; the first three
    // rows of the order-4 evaluation go through the general Faa di Bruno formulas.
    let mut rng = 0x2545_f491_4f6c_dd1d_u64;
    for traj in [
        Trajectory::paper_ellipse(),
        Trajectory::paper_ellipse_smooth(),
        Trajectory::circle([0.5, -0.2], 0.7, 1.3, 0.4, 0.0, 10.0, Ease::Abrupt).unwrap(),
    ] {
        let m = traj.dim();
        let (mut two, mut four) = (vec![0.0; 3 * m], vec![0.0; 5 * m]);
        for _ in 0..2000 {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            let u = (rng >> 11) as f64 / (1u64 << 53) as f64;
            let t = traj.start() - 1.0 + u * (traj.end() - traj.start() + 2.0);
            traj.eval_into(t, Side::After, 2, &mut two).unwrap();
            traj.eval_into(t, Side::After, MAX_ORDER, &mut four)
                .unwrap();
            for (a, b) in two.iter().zip(&four[..3 * m]) {
                assert!(
                    (a - b).abs() <= 1e-14 * (1.0 + b.abs()),
                    "t = {t}: {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn circle_line_and_ramp() {
    let c = Trajectory::circle([1.0, -2.0], 0.5, 2.0, 0.3, 1.0, PI, Ease::Abrupt).unwrap();
    for &t in &[1.2, 2.0, 3.5] {
        let s = c.sample(t, Side::After).unwrap();
        let (dx, dy) = (s.position[0] - 1.0, s.position[1] + 2.0);
        assert_abs_diff_eq!(dx.hypot(dy), 0.5, epsilon = 1e-13);
        // Centripetal acceleration r omega^2, towards the center.
        assert_abs_diff_eq!(s.acceleration[0], -4.0 * dx, epsilon = 1e-12);
    }
    let cs = Trajectory::circle(
        [0.0, 0.0],
        1.0,
        -1.0,
        0.0,
        0.0,
        2.0 * PI,
        Ease::Smooth { ramp: 1.0 },
    )
    .unwrap();
    assert_eq!(cs.continuity(), Some(MAX_ORDER));
    assert_consistent(&cs, 0.5, 1e-5);

    let line = Trajectory::line(&[0.0], &[1.5], 0.0, 10.0, Ease::Smooth { ramp: 2.0 }).unwrap();
    assert_eq!(line.continuity(), Some(MAX_ORDER));
    let s = line.sample(20.0, Side::After).unwrap();
    assert_abs_diff_eq!(s.velocity[0], 1.5, epsilon = 1e-13);
    assert_abs_diff_eq!(s.position[0], 1.5 * (20.0 - 1.0), epsilon = 1e-12);
    assert_abs_diff_eq!(line.sample(-5.0, Side::After).unwrap().position[0], 0.0);
    assert_consistent(&line, 0.7, 1e-5);

    let abrupt = Trajectory::line(&[1.0], &[2.0], 0.0, 10.0, Ease::Abrupt).unwrap();
    assert_eq!(abrupt.breakpoints()[0].jump_order, Some(1));

    let ramp = Trajectory::ramp(&[0.0, 1.0], &[1.0, -1.0], 0.0, 5.0).unwrap();
    let s = ramp.sample(-100.0, Side::After).unwrap();
    assert_eq!(s.position, vec![-100.0, 101.0]);
    assert_eq!(ramp.continuity(), Some(MAX_ORDER));
}

fn snap_energy(traj: &Trajectory) -> f64 {
    let n = 20_000;
    let (a, b) = (traj.start(), traj.end());
    let h = (b - a) / n as f64;
    let mut e = 0.0;
    for j in 0..n {
        let s = traj.sample(a + (j as f64 + 0.5) * h, Side::After).unwrap();
        e += s.snap.iter().map(|v| v * v).sum::<f64>() * h;
    }
    e
}

#[test]
fn minimum_snap_through_waypoints() {
    let times = [0.0, 2.0, 3.0, 6.0];
    let points = vec![
        vec![0.0, 0.0],
        vec![1.0, 2.0],
        vec![2.0, 1.5],
        vec![0.0, -1.0],
    ];
    let traj = Trajectory::minimum_snap(&times, &points, &MinimumSnap::default()).unwrap();
    assert_eq!(traj.dim(), 2);
    for (t, p) in times.iter().zip(&points) {
        for side in [Side::Before, Side::After] {
            let s = traj.sample(*t, side).unwrap();
            assert_abs_diff_eq!(s.position[0], p[0], epsilon = 1e-10);
            assert_abs_diff_eq!(s.position[1], p[1], epsilon = 1e-10);
        }
    }
    // C^4 everywhere, at rest at both ends.
    assert_eq!(traj.continuity(), Some(MAX_ORDER));
    for t in [0.0, 6.0] {
        let d = derivs(&traj, t, Side::After);
        assert!(d[2..].iter().all(|v| v.abs() < 1e-9), "{d:?}");
    }
    assert_consistent(&traj, 2.5, 1e-4);
    // More freedom (degree 11) can only lower the snap energy.
    let t11 = Trajectory::minimum_snap(
        &times,
        &points,
        &MinimumSnap {
            degree: 11,
            ..MinimumSnap::default()
        },
    )
    .unwrap();
    assert!(snap_energy(&t11) <= snap_energy(&traj) * (1.0 + 1e-6));
}

#[test]
fn minimum_snap_single_piece_is_the_smoothstep() {
    let traj = Trajectory::minimum_snap(
        &[1.0, 3.0],
        &[vec![2.0], vec![5.0]],
        &MinimumSnap::default(),
    )
    .unwrap();
    for &t in &[1.3, 2.0, 2.9] {
        let u: f64 = (t - 1.0) / 2.0;
        let smooth = 126.0 * u.powi(5) - 420.0 * u.powi(6) + 540.0 * u.powi(7) - 315.0 * u.powi(8)
            + 70.0 * u.powi(9);
        assert_abs_diff_eq!(
            traj.sample(t, Side::After).unwrap().position[0],
            2.0 + 3.0 * smooth,
            epsilon = 1e-8
        );
    }
}

#[test]
fn minimum_snap_acceleration_bound() {
    let times = [0.0, 3.0, 5.0, 9.0];
    let points = vec![
        vec![0.0, 0.0],
        vec![3.0, 1.0],
        vec![4.0, 3.0],
        vec![0.0, 0.0],
    ];
    let free = Trajectory::minimum_snap(&times, &points, &MinimumSnap::default()).unwrap();
    let (free_peak, _) = free.peak_acceleration(1e-3).unwrap();
    // The Euclidean norm is the stricter bound, hence the milder factor.
    for (norm, factor) in [(BoundNorm::Max, 0.8), (BoundNorm::Euclidean, 0.95)] {
        let r_v = factor * free_peak;
        let opts = MinimumSnap {
            acceleration_bound: Some(AccelerationBound {
                r_v,
                norm,
                samples_per_piece: 65,
            }),
            ..MinimumSnap::default()
        };
        let bounded = Trajectory::minimum_snap(&times, &points, &opts).unwrap();
        assert_eq!(bounded.continuity(), Some(MAX_ORDER));
        let mut peak: f64 = 0.0;
        let mut t = 0.0;
        while t <= 9.0 {
            let a = bounded.sample(t, Side::After).unwrap().acceleration;
            peak = peak.max(match norm {
                BoundNorm::Max => a[0].abs().max(a[1].abs()),
                BoundNorm::Euclidean => a[0].hypot(a[1]),
            });
            t += 1e-3;
        }
        // Imposed at 65 points per piece; between them it may be exceeded a little.
        assert!(peak <= r_v * 1.01, "{norm:?}: peak {peak} vs r_v {r_v}");
        assert!(snap_energy(&bounded) >= snap_energy(&free) * (1.0 - 1e-6));
    }
    // Too tight: 4 m in 1.5 s needs more than 1 m/s^2.
    let err = Trajectory::minimum_snap(
        &[0.0, 1.5],
        &[vec![0.0], vec![4.0]],
        &MinimumSnap {
            acceleration_bound: Some(AccelerationBound::max_norm(1.0)),
            ..MinimumSnap::default()
        },
    )
    .unwrap_err();
    match err {
        TrajectoryError::Infeasible {
            start,
            end,
            r_v,
            peak,
            worst_t,
        } => {
            assert_eq!((start, end, r_v), (0.0, 1.5, 1.0));
            assert!(peak > 1.0 && (0.0..=1.5).contains(&worst_t));
        }
        other => panic!("expected Infeasible, got {other:?}"),
    }
}

#[test]
fn typed_errors_name_the_time() {
    let opts = MinimumSnap::default();
    let err = Trajectory::minimum_snap(&[0.0, 2.0, 1.0], &[vec![0.0], vec![1.0], vec![2.0]], &opts)
        .unwrap_err();
    assert_eq!(
        err,
        TrajectoryError::NotIncreasing {
            index: 2,
            previous: 2.0,
            t: 1.0
        }
    );
    let err =
        Trajectory::minimum_snap(&[0.0, 2.0], &[vec![0.0], vec![f64::NAN]], &opts).unwrap_err();
    assert!(
        matches!(err, TrajectoryError::NotFinite { t, .. } if t == 2.0),
        "{err:?}"
    );
    let err = Trajectory::ellipse(2.0, f64::NAN, 0.5, 0.0, 1.0, Ease::Abrupt).unwrap_err();
    assert!(matches!(err, TrajectoryError::NotFinite { .. }));
    let traj = Trajectory::paper_ellipse();
    let mut out = [0.0; 6];
    assert!(matches!(
        traj.eval_into(f64::NAN, Side::After, 2, &mut out),
        Err(TrajectoryError::NotFinite { .. })
    ));
    assert!(matches!(
        traj.eval_into(1.0, Side::After, 5, &mut [0.0; 12]),
        Err(TrajectoryError::Order { order: 5, .. })
    ));

    // Pieces that do not join where they must.
    let a = Piece::polynomial(0.0, 1.0, 0.0, 1.0, &[vec![0.0, 1.0]]).unwrap();
    let b = Piece::polynomial(1.0, 2.0, 1.0, 1.0, &[vec![1.0, 2.0]]).unwrap();
    let err = Trajectory::from_pieces(
        vec![a.clone(), b.clone()],
        Extension::Continue,
        Extension::Continue,
        Some(1),
    )
    .unwrap_err();
    assert!(
        matches!(err, TrajectoryError::Discontinuous { t, order: 1, .. } if t == 1.0),
        "{err:?}"
    );
    let ok = Trajectory::from_pieces(
        vec![a.clone(), b],
        Extension::Continue,
        Extension::Continue,
        Some(0),
    )
    .unwrap();
    assert_eq!(ok.breakpoints()[1].jump_order, Some(1));
    let c = Piece::hold(1.5, 2.0, &[1.0]).unwrap();
    let err =
        Trajectory::from_pieces(vec![a, c], Extension::Rest, Extension::Rest, None).unwrap_err();
    assert!(
        matches!(err, TrajectoryError::Gap { end, next_start, .. } if end == 1.0 && next_start == 1.5)
    );
}

proptest! {
    #[test]
    fn derivatives_are_consistent(t in -1.0f64..65.0, ramp in 0.5f64..6.0) {
        let traj = Trajectory::ellipse(2.0, 4.0, 0.5, 0.0, 16.0 * PI, Ease::Smooth { ramp }).unwrap();
        assert_consistent(&traj, t, 1e-5);
    }

    #[test]
    fn one_sided_limits_agree_away_from_breakpoints(t in -10.0f64..70.0) {
        let traj = Trajectory::paper_ellipse();
        prop_assume!(traj.breakpoints().iter().all(|b| b.t != t));
        prop_assert_eq!(derivs(&traj, t, Side::Before), derivs(&traj, t, Side::After));
    }
}
