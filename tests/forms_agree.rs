//! The spherical pendulum written in form (b) (bodies, `spherical_pendulum.model`) and in form (a)
//! (T and V of (15)-(16) written out, `spherical_pendulum_direct.model`) give the same equations.

mod common;

use common::{Rng, rel_err};
use generated::{spherical_pendulum as b, spherical_pendulum_direct as a};

#[test]
fn both_forms_give_the_same_generated_equations() {
    let mut rng = Rng::new(31);
    let (pa, pb) = (a::Params::default(), b::Params::default());
    for _ in 0..300 {
        let (q, qd, u, vf) = rng.pendulum_point(pb.L);
        let close = |p: &[f64], r: &[f64], what: &str| {
            let scale = r.iter().fold(1e-6_f64, |m, v| m.max(v.abs()));
            for (i, (x, w)) in p.iter().zip(r).enumerate() {
                assert!(
                    rel_err(*x, *w, scale) <= 1e-12,
                    "{what}[{i}]: form (a) {x} vs form (b) {w}"
                );
            }
        };
        close(
            &a::accelerations(&pa, &q, &qd, &u, &vf).unwrap(),
            &b::accelerations(&pb, &q, &qd, &u, &vf).unwrap(),
            "q''",
        );
        let (ma, mb) = (
            a::mass_matrix(&pa, &q).unwrap(),
            b::mass_matrix(&pb, &q).unwrap(),
        );
        close(ma.as_flattened(), mb.as_flattened(), "D");
        close(
            &a::coriolis(&pa, &q, &qd).unwrap(),
            &b::coriolis(&pb, &q, &qd).unwrap(),
            "C q'",
        );
        close(
            &a::gravity(&pa, &q).unwrap(),
            &b::gravity(&pb, &q).unwrap(),
            "G",
        );
        let (zeta, xi, v) = (
            [q[2], qd[2], q[3], qd[3]],
            [q[0], qd[0], q[1], qd[1]],
            [u[0] / 3.0, u[1] / 3.0],
        );
        close(
            &a::internal_dynamics(&pa, &zeta, &xi, &v, &vf).unwrap(),
            &b::internal_dynamics(&pb, &zeta, &xi, &v, &vf).unwrap(),
            "s",
        );
        let ta = a::kinetic_energy(&pa, &q, &qd).unwrap();
        let tb = b::kinetic_energy(&pb, &q, &qd).unwrap();
        assert!(rel_err(ta, tb, 1e-9) <= 1e-12);
        // V differs by the reference level only: (16) puts V = 0 upright, the bodies at the pivot.
        let dv = a::potential_energy(&pa, &q).unwrap() - b::potential_energy(&pb, &q).unwrap();
        assert!((dv + pa.m * pa.g * pa.L).abs() <= 1e-12);
    }
}
