//! The generated spherical pendulum against the paper's own formulas, transcribed by hand in
//! `common/mod.rs`: Appendix A (corrected by ERRATA items 1-2), Appendix B (corrected by ERRATA
//! item 1), f6 and f8 of (25), A_zeta of (27) and the B column of (40).
// The paper's names (X, Y, L) read better here than snake case.
#![allow(non_snake_case, clippy::needless_range_loop)]

mod common;

use common::{Pendulum, Rng, rel_err};
use generated::spherical_pendulum as sp;

const POINTS: usize = 250;
const TOL: f64 = 1e-12;

fn random_point(rng: &mut Rng, p: &sp::Params) -> ([f64; 4], [f64; 4], [f64; 2], [f64; 4]) {
    rng.pendulum_point(p.L)
}

fn paper(p: &sp::Params) -> Pendulum {
    Pendulum {
        m: p.m,
        L: p.L,
        g: p.g,
    }
}

/// Friction enters the paper's Appendix A through v_f (44): v_f,i = -C_i q'_i + disturbance.
fn with_friction(p: &sp::Params, qd: [f64; 4], vf: [f64; 4]) -> [f64; 4] {
    [
        vf[0] - p.Cx * qd[0],
        vf[1] - p.Cy * qd[1],
        vf[2] - p.CX * qd[2],
        vf[3] - p.CY * qd[3],
    ]
}

#[test]
fn accelerations_match_appendix_a() {
    let mut rng = Rng::new(1);
    for trial in 0..POINTS {
        let mut p = sp::Params::default();
        // Vary the parameters too, so that no default value hides a wrong power.
        if trial % 2 == 1 {
            p.m = rng.uniform(0.1, 2.0);
            p.L = rng.uniform(0.1, 1.0);
            p.g = rng.uniform(1.0, 20.0);
            p.Cx = rng.uniform(0.0, 0.1);
            p.CY = rng.uniform(0.0, 0.1);
        }
        let (q, qd, u, vf) = random_point(&mut rng, &p);
        let got = sp::accelerations(&p, &q, &qd, &u, &vf).expect("inside U");
        let want = paper(&p).appendix_a(q, qd, u, with_friction(&p, qd, vf));
        // Normwise relative error: an entry that nearly cancels is judged against the vector's size.
        let scale = want.iter().fold(1e-6_f64, |a, w| a.max(w.abs()));
        for i in 0..4 {
            assert!(
                rel_err(got[i], want[i], scale) <= TOL,
                "q''[{i}] at {q:?} {qd:?}: {} vs {}",
                got[i],
                want[i]
            );
        }
    }
}

#[test]
fn h_blocks_match_appendix_b_corrected() {
    let mut rng = Rng::new(2);
    for _ in 0..POINTS {
        let p = sp::Params {
            Cx: 0.0,
            Cy: 0.0,
            CX: 0.0,
            CY: 0.0,
            ..sp::Params::default()
        };
        let (q, qd, _, _) = random_point(&mut rng, &p);
        let (h11, h12, h21, h22) = sp::h_blocks(&p, &q, &qd, &[0.0; 4]).expect("inside U");
        let (w11, w12, w21, w22) = paper(&p).appendix_b(q, qd);
        for i in 0..2 {
            for j in 0..2 {
                assert!(rel_err(h11[i][j], w11[i][j], 1e-6) <= TOL, "H11[{i}][{j}]");
                assert!(rel_err(h21[i][j], w21[i][j], 1e-6) <= TOL, "H21[{i}][{j}]");
            }
            assert!(
                rel_err(h12[i], w12[i], 1e-6) <= TOL,
                "H12[{i}]: {} vs {}",
                h12[i],
                w12[i]
            );
            assert!(
                rel_err(h22[i], w22[i], 1e-6) <= TOL,
                "H22[{i}]: {} vs {}",
                h22[i],
                w22[i]
            );
        }
    }
}

#[test]
fn h_blocks_are_the_accelerations_split_by_input() {
    // (21): q'' = [H11; H21] F + [H12; H22], with friction and disturbances in H12, H22.
    let mut rng = Rng::new(3);
    let p = sp::Params::default();
    for _ in 0..POINTS {
        let (q, qd, u, vf) = random_point(&mut rng, &p);
        let acc = sp::accelerations(&p, &q, &qd, &u, &vf).unwrap();
        let (h11, h12, h21, h22) = sp::h_blocks(&p, &q, &qd, &vf).unwrap();
        let a = [
            h11[0][0] * u[0] + h11[0][1] * u[1] + h12[0],
            h11[1][0] * u[0] + h11[1][1] * u[1] + h12[1],
        ];
        let b = [
            h21[0][0] * u[0] + h21[0][1] * u[1] + h22[0],
            h21[1][0] * u[0] + h21[1][1] * u[1] + h22[1],
        ];
        for (got, want) in [a[0], a[1], b[0], b[1]].into_iter().zip(acc) {
            assert!(rel_err(got, want, 1e-6) <= 1e-11);
        }
    }
}

#[test]
fn det_h11_is_the_corrected_determinant() {
    // ERRATA item 3: det H11 = 16 L^2 / (m^2 (L^2 + 3 X^2 + 3 Y^2)).
    let mut rng = Rng::new(4);
    let p = sp::Params::default();
    for _ in 0..POINTS {
        let (q, qd, _, _) = random_point(&mut rng, &p);
        let (h, ..) = sp::h_blocks(&p, &q, &qd, &[0.0; 4]).unwrap();
        let det = h[0][0] * h[1][1] - h[0][1] * h[1][0];
        let want =
            16.0 * p.L * p.L / (p.m * p.m * (p.L * p.L + 3.0 * q[2] * q[2] + 3.0 * q[3] * q[3]));
        assert!(rel_err(det, want, 1e-9) <= TOL);
    }
}

#[test]
fn internal_dynamics_are_f6_f8_of_25() {
    let mut rng = Rng::new(5);
    let p = sp::Params {
        Cx: 0.0,
        Cy: 0.0,
        CX: 0.0,
        CY: 0.0,
        ..sp::Params::default()
    };
    for _ in 0..POINTS {
        let (q, qd, _, _) = random_point(&mut rng, &p);
        let zeta = [q[2], qd[2], q[3], qd[3]];
        let xi = [q[0], qd[0], q[1], qd[1]];
        let v = [rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0)];
        let s = sp::internal_dynamics(&p, &zeta, &xi, &v, &[0.0; 4]).unwrap();
        let f = paper(&p).f6_f8(zeta, v);
        assert_eq!(s[0], zeta[1]);
        assert_eq!(s[2], zeta[3]);
        assert!(rel_err(s[1], f[0], 1e-6) <= TOL, "f6: {} vs {}", s[1], f[0]);
        assert!(rel_err(s[3], f[1], 1e-6) <= TOL, "f8: {} vs {}", s[3], f[1]);
        // And the same through the accelerations of (19) with the input of (23).
        let u = sp::input_for(&p, &q, &qd, &v, &[0.0; 4]).unwrap();
        let acc = sp::accelerations(&p, &q, &qd, &u, &[0.0; 4]).unwrap();
        assert!(rel_err(acc[0], v[0], 1e-6) <= 1e-11 && rel_err(acc[1], v[1], 1e-6) <= 1e-11);
        assert!(rel_err(acc[2], s[1], 1e-6) <= 1e-11 && rel_err(acc[3], s[3], 1e-6) <= 1e-11);
    }
}

#[test]
fn a_zeta_and_b_at_the_equilibrium_are_27_and_40() {
    // The design model (20): no friction.
    let p = sp::Params {
        Cx: 0.0,
        Cy: 0.0,
        CX: 0.0,
        CY: 0.0,
        ..sp::Params::default()
    };
    let (jz, jx, jv) =
        sp::internal_jacobian(&p, &[0.0; 4], &[0.0; 4], &[0.0; 2], &[0.0; 4]).unwrap();
    let w2 = 3.0 * p.g / (4.0 * p.L);
    let a_zeta = [
        [0.0, 1.0, 0.0, 0.0],
        [w2, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, w2, 0.0],
    ];
    for i in 0..4 {
        for j in 0..4 {
            assert!(
                (jz[i][j] - a_zeta[i][j]).abs() <= 1e-12,
                "A_zeta[{i}][{j}] = {}",
                jz[i][j]
            );
        }
        for j in 0..4 {
            // x and y are cyclic: the internal dynamics do not depend on xi (Section 4.3).
            assert_eq!(jx[i][j], 0.0);
        }
    }
    let b = [[0.0, 0.0], [-0.75, 0.0], [0.0, 0.0], [0.0, -0.75]];
    for i in 0..4 {
        for j in 0..2 {
            assert!(
                (jv[i][j] - b[i][j]).abs() <= 1e-12,
                "B[{i}][{j}] = {}",
                jv[i][j]
            );
        }
    }
    // Eigenvalues +-sqrt(3g/4L) = +-4.950 rad/s, twice.
    assert!((w2.sqrt() - 4.950).abs() < 5e-4);
}

#[test]
fn out_of_domain_is_an_error_not_nan() {
    let p = sp::Params::default();
    let q = [0.0, 0.0, 0.25, 0.2];
    let err = sp::accelerations(&p, &q, &[0.0; 4], &[0.0; 2], &[0.0; 4]).unwrap_err();
    assert!(
        matches!(err, runtime::EvalError::OutOfDomain { .. }),
        "{err}"
    );
}
