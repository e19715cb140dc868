//! The generated planar VTOL aircraft (Hauser, Sastry & Meyer 1992) against its equations written
//! out by hand here, and the stable inversion run on it end to end. The aircraft is a rigid body
//! of mass m and roll inertia J in the vertical plane, q = (x, y, theta), with a thrust T along its
//! body axis and a rolling moment tau whose thrusters also push sideways by (m eps / J) tau:
//!
//!   m x''     = -sin(theta) T + (m eps / J) cos(theta) tau - cx x' + v_x
//!   m y''     =  cos(theta) T + (m eps / J) sin(theta) tau - m g - cy y' + v_y
//!   J theta'' =  tau - ctheta theta' + v_theta
//!
//! Neither input drives one coordinate only, so the generator linearizes through H11 of (21). The
//! input that realizes (x'', y'') = (a, b - g) follows from the first two rows turned by theta,
//! with f_x = v_x - cx x', f_y = v_y - cy y':
//!
//!   T   = m (-sin(theta) a + cos(theta) b) + sin(theta) f_x - cos(theta) f_y
//!   tau = (J / (m eps)) (m (cos(theta) a + sin(theta) b) - cos(theta) f_x - sin(theta) f_y)
//!
//! and the internal dynamics are theta'' = (tau - ctheta theta' + v_theta) / J: without drag,
//! theta'' = (cos(theta) a + sin(theta) b) / eps, a saddle of rate sqrt(g / eps) at hover, the
//! non-minimum-phase roll of the aircraft.

mod common;

use common::{Rng, rel_err};
use generated::pvtol as pv;
use runtime::control::Law;
use runtime::inversion::InversionSettings;
use runtime::simulate::Termination;
use runtime::trajectory::Trajectory;

/// The accelerations of the three equations above.
fn by_hand(p: &pv::Params, q: [f64; 3], qd: [f64; 3], u: [f64; 2], vf: [f64; 3]) -> [f64; 3] {
    let (s, c) = q[2].sin_cos();
    let side = p.m * p.eps / p.J;
    [
        (-s * u[0] + side * c * u[1] - p.cx * qd[0] + vf[0]) / p.m,
        (c * u[0] + side * s * u[1] - p.m * p.g - p.cy * qd[1] + vf[1]) / p.m,
        (u[1] - p.ctheta * qd[2] + vf[2]) / p.J,
    ]
}

/// The input `(T, tau)` that realizes `(x'', y'') = v`, and the roll acceleration it causes.
fn linearizing_input(
    p: &pv::Params,
    q: [f64; 3],
    qd: [f64; 3],
    v: [f64; 2],
    vf: [f64; 3],
) -> ([f64; 2], f64) {
    let (s, c) = q[2].sin_cos();
    let (a, b) = (v[0], v[1] + p.g);
    let (fx, fy) = (vf[0] - p.cx * qd[0], vf[1] - p.cy * qd[1]);
    let thrust = p.m * (-s * a + c * b) + s * fx - c * fy;
    let tau = p.J / (p.m * p.eps) * (p.m * (c * a + s * b) - c * fx - s * fy);
    ([thrust, tau], (tau - p.ctheta * qd[2] + vf[2]) / p.J)
}

#[allow(clippy::type_complexity)]
fn random_point(rng: &mut Rng, trial: usize) -> (pv::Params, [f64; 3], [f64; 3], [f64; 3]) {
    let mut p = pv::Params::default();
    if trial % 2 == 1 {
        p.m = rng.uniform(0.1, 5.0);
        p.J = rng.uniform(0.001, 0.5);
        p.eps = rng.uniform(0.01, 1.0);
        p.cx = rng.uniform(0.0, 0.5);
        p.cy = rng.uniform(0.0, 0.5);
        p.ctheta = rng.uniform(0.0, 0.01);
    }
    let q = [
        rng.uniform(-5.0, 5.0),
        rng.uniform(-5.0, 5.0),
        rng.uniform(-1.5, 1.5),
    ];
    let qd = [
        rng.uniform(-3.0, 3.0),
        rng.uniform(-3.0, 3.0),
        rng.uniform(-5.0, 5.0),
    ];
    let vf = [
        rng.uniform(-0.5, 0.5),
        rng.uniform(-0.5, 0.5),
        rng.uniform(-0.05, 0.05),
    ];
    (p, q, qd, vf)
}

fn close(got: f64, want: f64, scale: f64, what: &str) {
    assert!(
        rel_err(got, want, scale) <= 1e-12,
        "{what}: {got} vs {want}"
    );
}

#[test]
fn accelerations_match_the_equations_of_motion() {
    let mut rng = Rng::new(51);
    for trial in 0..300 {
        let (p, q, qd, vf) = random_point(&mut rng, trial);
        let u = [rng.uniform(0.0, 40.0), rng.uniform(-0.5, 0.5)];
        let got = pv::accelerations(&p, &q, &qd, &u, &vf).unwrap();
        let want = by_hand(&p, q, qd, u, vf);
        for i in 0..3 {
            close(got[i], want[i], 1.0, &format!("trial {trial}: q''[{i}]"));
        }
    }
}

#[test]
fn input_and_internal_dynamics_match_the_hand_solved_linearization() {
    let mut rng = Rng::new(52);
    for trial in 0..300 {
        let (p, q, qd, vf) = random_point(&mut rng, trial);
        let v = [rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0)];
        let (u_want, roll_want) = linearizing_input(&p, q, qd, v, vf);
        let u = pv::input_for(&p, &q, &qd, &v, &vf).unwrap();
        close(u[0], u_want[0], 1.0, &format!("trial {trial}: T"));
        close(u[1], u_want[1], 1e-3, &format!("trial {trial}: tau"));
        // (23) realizes v exactly, and the internal dynamics (7) give the roll under it.
        let a = by_hand(&p, q, qd, u, vf);
        close(a[0], v[0], 1.0, &format!("trial {trial}: x''"));
        close(a[1], v[1], 1.0, &format!("trial {trial}: y''"));
        let s = pv::internal_dynamics(&p, &[q[2], qd[2]], &[q[0], qd[0], q[1], qd[1]], &v, &vf)
            .unwrap();
        assert_eq!(s[0], qd[2]);
        close(s[1], roll_want, 1.0, &format!("trial {trial}: theta''"));
        // (21): the blocks reproduce the accelerations at that input.
        let (h11, h12, h21, h22) = pv::h_blocks(&p, &q, &qd, &vf).unwrap();
        for i in 0..2 {
            let x = h11[i][0] * u[0] + h11[i][1] * u[1] + h12[i];
            close(x, a[i], 1.0, &format!("trial {trial}: H11 u + H12 [{i}]"));
        }
        let roll = h21[0][0] * u[0] + h21[0][1] * u[1] + h22[0];
        close(roll, a[2], 1.0, &format!("trial {trial}: H21 u + H22"));
    }
}

#[test]
fn the_roll_is_a_saddle_of_rate_sqrt_g_over_eps_at_hover() {
    let p = pv::Params {
        cx: 0.0,
        cy: 0.0,
        ctheta: 0.0,
        ..pv::Params::default()
    };
    // theta'' = (cos(theta) v_x + sin(theta) (v_y + g)) / eps: A_zeta = [[0, 1], [g / eps, 0]],
    // ds/dv = [[0, 0], [1 / eps, 0]] and nothing of xi.
    let (jz, jx, jv) =
        pv::internal_jacobian(&p, &[0.0; 2], &[0.0; 4], &[0.0; 2], &[0.0; 3]).unwrap();
    let w2 = p.g / p.eps;
    assert!(jz[0][0].abs() < 1e-15 && (jz[0][1] - 1.0).abs() < 1e-15);
    assert!((jz[1][0] - w2).abs() < 1e-12 * w2 && jz[1][1].abs() < 1e-15);
    assert!((jv[1][0] - 1.0 / p.eps).abs() < 1e-12 / p.eps && jv[1][1].abs() < 1e-15);
    assert!(jx.iter().flatten().all(|&d| d == 0.0));
    // Upside down the thrust cannot hold the aircraft: outside the domain, an error.
    let err = pv::internal_dynamics(&p, &[3.0, 0.0], &[0.0; 4], &[0.0; 2], &[0.0; 3]).unwrap_err();
    assert!(
        matches!(err, runtime::EvalError::OutOfDomain { .. }),
        "{err}"
    );
}

#[test]
fn the_same_runtime_tracks_a_smooth_move_exactly() {
    // No drag, no disturbance: (42) on the inversion of a C^4 move tracks it to integration
    // accuracy, and the aircraft rolls before the move starts (the inversion is non-causal).
    let trajectory = Trajectory::minimum_snap(
        &[0.0, 3.0],
        &[vec![0.0, 0.0], vec![2.0, 1.0]],
        &Default::default(),
    )
    .unwrap();
    // A quarter-millisecond grid: the move's accelerations are large for its 3 s, and the
    // interpolant's midpoint residual (third order in the step) is 8.8e-6 on the default 1 ms.
    let settings = InversionSettings {
        step: 2.5e-4,
        pre_window: 5.0,
        post_window: 5.0,
        ..InversionSettings::default()
    };
    let run = common::track_exactly("pvtol", &trajectory, &settings, &|q| 1.2 - q[2].abs());
    assert!(
        run.worst_output < 1e-6,
        "PVTOL max output error {:e} m",
        run.worst_output
    );
    assert!(
        run.early_unactuated > 1e-4,
        "the roll before t = 0 is only {:e} rad",
        run.early_unactuated
    );
}

#[test]
fn the_scenario_moves_the_aircraft_and_keeps_it_level() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/pvtol.toml");
    let setup = upright::scenario::Scenario::load(path.as_ref())
        .unwrap_or_else(|e| panic!("{e}"))
        .build()
        .unwrap_or_else(|e| panic!("{e}"));
    let inversion = setup.invert().unwrap();
    let run = setup
        .simulate(&inversion, Law::Tracking, &setup.disturbances)
        .unwrap();
    assert_eq!(run.termination, Termination::Completed);
    let last = &run.q[run.q.len() - 3..];
    assert!(
        (last[0] - 2.0).abs() < 0.05 && (last[1] - 1.0).abs() < 0.05,
        "ends at {last:?}"
    );
    let roll = run
        .q
        .iter()
        .skip(2)
        .step_by(3)
        .fold(0.0f64, |m, r| m.max(r.abs()));
    assert!(roll > 0.1 && roll < 0.5, "largest roll {roll} rad");
}
