//! The generated acrobot against its equations of motion, written out by hand here: two links in
//! a vertical plane with point masses m1 at the elbow (link length l1) and m2 at the tip (link
//! length l2), angles q1 of the first link from upright and q2 of the second relative to the
//! first, the torque tau at the elbow only, viscous friction b1 and b2, disturbances v1 and v2.
//! With c2 = cos q2, s2 = sin q2 and h = m2 l1 l2 s2 (Spong's acrobot with the centres of mass at
//! the links' ends and no link inertia about them, angles from upright):
//!
//!   D11 = m1 l1^2 + m2 (l1^2 + l2^2 + 2 l1 l2 c2),   D12 = m2 (l2^2 + l1 l2 c2),   D22 = m2 l2^2,
//!
//!   D11 q1'' + D12 q2'' - h (2 q1' q2' + q2'^2) - (m1 + m2) g l1 sin q1 - m2 g l2 sin(q1 + q2)
//!       = -b1 q1' + v1
//!   D12 q1'' + D22 q2'' + h q1'^2 - m2 g l2 sin(q1 + q2)   = tau - b2 q2' + v2
//!
//! from T = (D11 q1'^2 + 2 D12 q1' q2' + D22 q2'^2) / 2 and
//! V = m1 g l1 cos q1 + m2 g (l1 cos q1 + l2 cos(q1 + q2)). Its input drives the second
//! coordinate, so the H blocks and the internal dynamics are checked with that split.

mod common;

use common::{Rng, rel_err};
use generated::acrobot as ac;

/// `(D11, D12, D22)` of the doc comment.
fn mass_matrix(p: &ac::Params, q2: f64) -> (f64, f64, f64) {
    let c2 = q2.cos();
    (
        p.m1 * p.l1 * p.l1 + p.m2 * (p.l1 * p.l1 + p.l2 * p.l2 + 2.0 * p.l1 * p.l2 * c2),
        p.m2 * (p.l2 * p.l2 + p.l1 * p.l2 * c2),
        p.m2 * p.l2 * p.l2,
    )
}

/// The accelerations `(q1'', q2'')` of the two equations above, by Cramer's rule.
fn literature(p: &ac::Params, q: [f64; 2], qd: [f64; 2], tau: f64, vf: [f64; 2]) -> [f64; 2] {
    let (d11, d12, d22) = mass_matrix(p, q[1]);
    let h = p.m2 * p.l1 * p.l2 * q[1].sin();
    let s12 = (q[0] + q[1]).sin();
    let rhs1 = -p.b1 * qd[0]
        + vf[0]
        + h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1])
        + (p.m1 + p.m2) * p.g * p.l1 * q[0].sin()
        + p.m2 * p.g * p.l2 * s12;
    let rhs2 = tau - p.b2 * qd[1] + vf[1] - h * qd[0] * qd[0] + p.m2 * p.g * p.l2 * s12;
    let det = d11 * d22 - d12 * d12;
    [
        (d22 * rhs1 - d12 * rhs2) / det,
        (d11 * rhs2 - d12 * rhs1) / det,
    ]
}

/// A random state, input and disturbance, with random parameters on every other trial.
#[allow(clippy::type_complexity)]
fn random_point(rng: &mut Rng, trial: usize) -> (ac::Params, [f64; 2], [f64; 2], f64, [f64; 2]) {
    let mut p = ac::Params::default();
    if trial % 2 == 1 {
        p.m1 = rng.uniform(0.1, 3.0);
        p.m2 = rng.uniform(0.1, 3.0);
        p.l1 = rng.uniform(0.2, 2.0);
        p.l2 = rng.uniform(0.2, 2.0);
        p.b1 = rng.uniform(0.0, 0.2);
        p.b2 = rng.uniform(0.0, 0.2);
    }
    // q2 away from 0 and pi, where the mass matrix is singular when m1 is small.
    let q = [
        rng.uniform(-7.0, 7.0),
        rng.uniform(0.1, 3.0) * rng.uniform(-1.0, 1.0).signum(),
    ];
    let qd = [rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0)];
    let tau = rng.uniform(-10.0, 10.0);
    let vf = [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)];
    (p, q, qd, tau, vf)
}

#[test]
fn accelerations_and_energies_match_the_literature() {
    let mut rng = Rng::new(51);
    for trial in 0..300 {
        let (p, q, qd, tau, vf) = random_point(&mut rng, trial);
        let got = ac::accelerations(&p, &q, &qd, &[tau], &vf).unwrap();
        let want = literature(&p, q, qd, tau, vf);
        let scale = want[0].abs().max(want[1].abs()).max(1e-6);
        for i in 0..2 {
            assert!(
                rel_err(got[i], want[i], scale) <= 1e-12,
                "trial {trial}: q''[{i}]: {} vs {}",
                got[i],
                want[i]
            );
        }

        let (d11, d12, d22) = mass_matrix(&p, q[1]);
        let t = (d11 * qd[0] * qd[0] + 2.0 * d12 * qd[0] * qd[1] + d22 * qd[1] * qd[1]) / 2.0;
        let got_t = ac::kinetic_energy(&p, &q, &qd).unwrap();
        assert!(
            rel_err(got_t, t, t.abs().max(1e-9)) <= 1e-12,
            "T: {got_t} vs {t}"
        );
        let v = p.g
            * (p.m1 * p.l1 * q[0].cos() + p.m2 * (p.l1 * q[0].cos() + p.l2 * (q[0] + q[1]).cos()));
        let got_v = ac::potential_energy(&p, &q).unwrap();
        let v_scale = p.g * (p.m1 + p.m2) * (p.l1 + p.l2);
        assert!((got_v - v).abs() <= 1e-13 * v_scale, "V: {got_v} vs {v}");
    }
}

#[test]
fn the_blocks_and_the_internal_dynamics_take_the_elbow_as_the_actuated_coordinate() {
    let mut rng = Rng::new(52);
    for trial in 0..200 {
        let (p, q, qd, tau, vf) = random_point(&mut rng, trial);
        let a = ac::accelerations(&p, &q, &qd, &[tau], &vf).unwrap();
        let scale = a[0].abs().max(a[1].abs()).max(1.0);
        let close = |x: f64, y: f64, what: &str| {
            assert!(
                (x - y).abs() <= 1e-11 * scale,
                "trial {trial}: {what}: {x} vs {y}"
            );
        };
        // (21) with q_a = q2 and q_u = q1.
        let (h11, h12, h21, h22) = ac::h_blocks(&p, &q, &qd, &vf).unwrap();
        close(h11[0][0] * tau + h12[0], a[1], "H11 u + H12 = q2''");
        close(h21[0][0] * tau + h22[0], a[0], "H21 u + H22 = q1''");

        // (23) and (7): the input for a commanded elbow acceleration v realizes it, and the
        // internal dynamics, zeta = (q1, q1'), xi = (q2, q2'), give q1'' under that input.
        let v = rng.uniform(-50.0, 50.0);
        let u = ac::input_for(&p, &q, &qd, &[v], &vf).unwrap();
        let b = ac::accelerations(&p, &q, &qd, &u, &vf).unwrap();
        let scale = scale.max(v.abs()).max(b[0].abs());
        assert!(
            (b[1] - v).abs() <= 1e-11 * scale,
            "trial {trial}: {} vs {v}",
            b[1]
        );
        let s = ac::internal_dynamics(&p, &[q[0], qd[0]], &[q[1], qd[1]], &[v], &vf).unwrap();
        assert_eq!(s[0], qd[0]);
        assert!(
            (s[1] - b[0]).abs() <= 1e-11 * scale,
            "trial {trial}: s = {} vs q1'' = {}",
            s[1],
            b[0]
        );
    }
}

#[test]
fn upright_the_internal_dynamics_are_hyperbolic() {
    // Held at q2 = 0 (v = 0), the acrobot is one rigid pendulum, m1 at l1 and m2 at l1 + l2:
    // D11 q1'' = g (m1 l1 + m2 (l1 + l2)) sin q1 - b1 q1', with D11 = m1 l1^2 + m2 (l1 + l2)^2.
    let p = ac::Params::default();
    let (jz, jx, jv) = ac::internal_jacobian(&p, &[0.0; 2], &[0.0; 2], &[0.0], &[0.0; 2]).unwrap();
    let l12 = p.l1 + p.l2;
    let d11 = p.m1 * p.l1 * p.l1 + p.m2 * l12 * l12;
    let gravity = p.g * (p.m1 * p.l1 + p.m2 * l12) / d11;
    assert_eq!(jz[0], [0.0, 1.0]);
    assert!(
        rel_err(jz[1][0], gravity, gravity) <= 1e-12,
        "{} vs {gravity}",
        jz[1][0]
    );
    assert!(
        rel_err(jz[1][1], -p.b1 / d11, 1e-3) <= 1e-12,
        "{}",
        jz[1][1]
    );
    // The elbow's acceleration drives the first link through the coupling -D12 / D11.
    let d12 = p.m2 * (p.l2 * p.l2 + p.l1 * p.l2);
    assert!(rel_err(jv[1][0], -d12 / d11, 1.0) <= 1e-12, "{}", jv[1][0]);
    assert_eq!(jx[0], [0.0, 0.0]);
}
