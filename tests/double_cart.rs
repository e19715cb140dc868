//! The generated double inverted pendulum on a cart against its equations written out by hand,
//! and exact tracking with four coupled internal states. With the lower rod's moment c = (m1 +
//! 2 m2) l1 about its hinge, d = m2 l2 and e = 2 m2 l1 l2, and the inertias Ja = (4/3) m1 l1^2 +
//! 4 m2 l1^2, Jb = (4/3) m2 l2^2 (uniform rods, angles from upright):
//!
//!   D = [[M + m1 + m2, c cos a,      d cos b     ],
//!        [c cos a,     Ja,           e cos(a - b)],
//!        [d cos b,     e cos(a - b), Jb          ]]
//!
//!   D q'' + [-c sin(a) a'^2 - d sin(b) b'^2,
//!            e sin(a - b) b'^2 - c g sin(a),
//!            -e sin(a - b) a'^2 - d g sin(b)] = Q
//!
//! from T and V = c g cos(a) + d g cos(b), with Q = [F - bx x' + v_x, -ba a' + bb (b' - a') + v_a,
//! -bb (b' - a') + v_b] (the upper hinge's friction acts on the relative angle).

mod common;

use common::{Rng, rel_err};
use generated::double_cart as dc;
use nalgebra::{Matrix3, Vector3};
use runtime::inversion::InversionSettings;
use runtime::trajectory::Trajectory;

fn by_hand(p: &dc::Params, q: [f64; 3], qd: [f64; 3], f: f64, vf: [f64; 3]) -> [f64; 3] {
    let [_, a, b] = q;
    let [xd, ad, bd] = qd;
    let c = (p.m1 + 2.0 * p.m2) * p.l1;
    let d = p.m2 * p.l2;
    let e = 2.0 * p.m2 * p.l1 * p.l2;
    let ja = 4.0 / 3.0 * p.m1 * p.l1 * p.l1 + 4.0 * p.m2 * p.l1 * p.l1;
    let jb = 4.0 / 3.0 * p.m2 * p.l2 * p.l2;
    let mass = Matrix3::new(
        p.M + p.m1 + p.m2,
        c * a.cos(),
        d * b.cos(),
        c * a.cos(),
        ja,
        e * (a - b).cos(),
        d * b.cos(),
        e * (a - b).cos(),
        jb,
    );
    let bias = Vector3::new(
        -c * a.sin() * ad * ad - d * b.sin() * bd * bd,
        e * (a - b).sin() * bd * bd - c * p.g * a.sin(),
        -e * (a - b).sin() * ad * ad - d * p.g * b.sin(),
    );
    let forces = Vector3::new(
        f - p.bx * xd + vf[0],
        -p.ba * ad + p.bb * (bd - ad) + vf[1],
        -p.bb * (bd - ad) + vf[2],
    );
    let qdd = mass
        .lu()
        .solve(&(forces - bias))
        .expect("D is positive definite");
    [qdd[0], qdd[1], qdd[2]]
}

#[test]
fn accelerations_match_the_equations_of_motion() {
    let mut rng = Rng::new(61);
    for trial in 0..300 {
        let mut p = dc::Params::default();
        if trial % 2 == 1 {
            p.M = rng.uniform(0.1, 5.0);
            p.m1 = rng.uniform(0.01, 1.0);
            p.l1 = rng.uniform(0.05, 1.0);
            p.m2 = rng.uniform(0.01, 1.0);
            p.l2 = rng.uniform(0.05, 1.0);
            p.bx = rng.uniform(0.0, 0.5);
            p.ba = rng.uniform(0.0, 0.01);
            p.bb = rng.uniform(0.0, 0.01);
        }
        let q = [
            rng.uniform(-2.0, 2.0),
            rng.uniform(-3.1, 3.1),
            rng.uniform(-3.1, 3.1),
        ];
        let qd = [
            rng.uniform(-2.0, 2.0),
            rng.uniform(-5.0, 5.0),
            rng.uniform(-5.0, 5.0),
        ];
        let f = rng.uniform(-10.0, 10.0);
        let vf = [
            rng.uniform(-0.5, 0.5),
            rng.uniform(-0.05, 0.05),
            rng.uniform(-0.05, 0.05),
        ];
        let got = dc::accelerations(&p, &q, &qd, &[f], &vf).unwrap();
        let want = by_hand(&p, q, qd, f, vf);
        let scale = want.iter().fold(1.0f64, |m, w| m.max(w.abs()));
        for i in 0..3 {
            assert!(
                rel_err(got[i], want[i], scale) <= 1e-11,
                "trial {trial}: q''[{i}] = {} vs {}",
                got[i],
                want[i]
            );
        }
    }
}

#[test]
fn four_coupled_internal_states_are_inverted_and_tracked_exactly() {
    let trajectory =
        Trajectory::minimum_snap(&[0.0, 3.0], &[vec![0.0], vec![1.0]], &Default::default())
            .unwrap();
    // Half-millisecond steps: on the default 1 ms the midpoint residual is 2.2e-6.
    let settings = InversionSettings {
        step: 5e-4,
        pre_window: 5.0,
        post_window: 5.0,
        ..InversionSettings::default()
    };
    let fall = |q: &[f64]| 1.0 - q[1].abs().max(q[2].abs());
    let run = common::track_exactly("double_cart", &trajectory, &settings, &fall);
    assert!(
        run.worst_output < 1e-6,
        "max output error {:e} m",
        run.worst_output
    );
    assert!(
        run.early_unactuated > 1e-4,
        "the rods lean by only {:e} rad before t = 0",
        run.early_unactuated
    );
}
