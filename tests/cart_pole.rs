//! The generated cart-pole against the textbook equations, written out by hand here: a cart of
//! mass M on a line driven by F, a uniform rod of mass m and length 2l hinged on it, theta from
//! upright, viscous friction bx and btheta.
//!
//!   (M + m) x'' + m l cos(theta) theta'' - m l sin(theta) theta'^2 = F - bx x' + v_x
//!   m l cos(theta) x'' + (4/3) m l^2 theta'' - m g l sin(theta)     = -btheta theta' + v_theta

mod common;

use common::{Rng, rel_err};
use generated::cart_pole as cp;

fn textbook(p: &cp::Params, q: [f64; 2], qd: [f64; 2], f: f64, vf: [f64; 2]) -> [f64; 2] {
    let (th, xd, thd) = (q[1], qd[0], qd[1]);
    let (s, c) = th.sin_cos();
    let (mt, ml, j) = (p.M + p.m, p.m * p.l, 4.0 / 3.0 * p.m * p.l * p.l);
    let force = f - p.bx * xd + vf[0] + ml * s * thd * thd;
    let torque = -p.btheta * thd + vf[1] + ml * p.g * s;
    let det = mt * j - (ml * c).powi(2);
    [
        (j * force - ml * c * torque) / det,
        (mt * torque - ml * c * force) / det,
    ]
}

#[test]
fn accelerations_match_the_textbook() {
    let mut rng = Rng::new(21);
    for trial in 0..250 {
        let mut p = cp::Params::default();
        if trial % 2 == 1 {
            p.M = rng.uniform(0.2, 5.0);
            p.m = rng.uniform(0.05, 1.0);
            p.l = rng.uniform(0.1, 1.0);
        }
        let q = [rng.uniform(-2.0, 2.0), rng.uniform(-3.1, 3.1)];
        let qd = [rng.uniform(-2.0, 2.0), rng.uniform(-3.0, 3.0)];
        let (f, vf) = (
            rng.uniform(-10.0, 10.0),
            [rng.uniform(-1.0, 1.0), rng.uniform(-0.2, 0.2)],
        );
        let got = cp::accelerations(&p, &q, &qd, &[f], &vf).unwrap();
        let want = textbook(&p, q, qd, f, vf);
        let scale = want[0].abs().max(want[1].abs()).max(1e-6);
        for i in 0..2 {
            assert!(
                rel_err(got[i], want[i], scale) <= 1e-12,
                "q''[{i}]: {} vs {}",
                got[i],
                want[i]
            );
        }
        // The partial feedback linearization realizes a commanded cart acceleration exactly.
        let v = rng.uniform(-3.0, 3.0);
        let u = cp::input_for(&p, &q, &qd, &[v], &vf).unwrap();
        let a = cp::accelerations(&p, &q, &qd, &u, &vf).unwrap();
        assert!(
            (a[0] - v).abs() <= 1e-11 * (1.0 + v.abs()),
            "{} vs {v}",
            a[0]
        );
    }
}

#[test]
fn internal_dynamics_linearize_to_the_inverted_pendulum() {
    // With x'' = v imposed: theta'' = (3 / 4l) (g sin(theta) - v cos(theta)) without friction, so
    // A_zeta = [[0, 1], [3g/4l, 0]] and ds/dv = [0, -3/4l] at the upright equilibrium.
    let p = cp::Params {
        bx: 0.0,
        btheta: 0.0,
        ..cp::Params::default()
    };
    let (jz, jx, jv) = cp::internal_jacobian(&p, &[0.0; 2], &[0.0; 2], &[0.0], &[0.0; 2]).unwrap();
    let w2 = 3.0 * p.g / (4.0 * p.l);
    assert!((jz[0][1] - 1.0).abs() < 1e-14 && jz[0][0].abs() < 1e-14);
    assert!((jz[1][0] - w2).abs() < 1e-12 && jz[1][1].abs() < 1e-14);
    assert!((jv[1][0] + 3.0 / (4.0 * p.l)).abs() < 1e-12);
    assert!(jx.iter().flatten().all(|&d| d == 0.0));
}
