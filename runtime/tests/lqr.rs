//! The CARE solver and the LQR gain of Section 4.4 against ERRATA item 4, plus failure modes and
//! random stabilizable systems.

use nalgebra::{Complex, DMatrix};
use proptest::prelude::*;
use runtime::lqr::{LqrError, LqrOptions, lqr, lqr_with, lyapunov, riccati_residual};

/// A, B of (40) with 3g/(4L) = 24.5 (g = 9.8, L = 0.3).
fn paper_system() -> (DMatrix<f64>, DMatrix<f64>) {
    let w2 = 3.0 * 9.8 / (4.0 * 0.3);
    let mut a = DMatrix::<f64>::zeros(8, 8);
    a[(0, 1)] = 1.0;
    a[(2, 3)] = 1.0;
    a[(4, 5)] = 1.0;
    a[(5, 4)] = w2;
    a[(6, 7)] = 1.0;
    a[(7, 6)] = w2;
    let mut b = DMatrix::<f64>::zeros(8, 2);
    b[(1, 0)] = 1.0;
    b[(3, 1)] = 1.0;
    b[(5, 0)] = -0.75;
    b[(7, 1)] = -0.75;
    (a, b)
}

fn paper_weights() -> (DMatrix<f64>, DMatrix<f64>) {
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
        100.0, 20.0, 100.0, 20.0, 100.0, 20.0, 100.0, 20.0,
    ]));
    (q, DMatrix::identity(2, 2))
}

#[test]
fn paper_gain_matches_errata_item_4() {
    let (a, b) = paper_system();
    let (q, r) = paper_weights();
    let sol = lqr(&a, &b, &q, &r).expect("the paper's LQR problem is solvable");
    eprintln!(
        "K = {:.4}relative residual {:e}, ||res||_F / ||Q||_F = {:e}, Newton steps {}, \
         closed-loop eigenvalues {:.4?}",
        sol.k,
        sol.residual,
        sol.residual_norm / q.norm(),
        sol.newton_iterations,
        sol.closed_loop_eigenvalues
    );
    // ERRATA item 4: (41) as printed lost its signs; these are the gains for v = -K z.
    #[rustfmt::skip]
    let expected = DMatrix::from_row_slice(2, 8, &[
        -10.0, -10.433, 0.0, 0.0, -177.785, -36.139, 0.0, 0.0,
        0.0, 0.0, -10.0, -10.433, 0.0, 0.0, -177.785, -36.139,
    ]);
    for i in 0..2 {
        for j in 0..8 {
            assert!(
                (sol.k[(i, j)] - expected[(i, j)]).abs() <= 1e-3,
                "K[{i},{j}] = {} vs {}",
                sol.k[(i, j)],
                expected[(i, j)]
            );
        }
    }
    // The relative residual of Lqr::residual (against the sum of the terms' norms) and the
    // plainer ||res||_F / ||Q||_F both stay at the rounding level.
    assert!(sol.residual <= 1e-9, "relative residual {}", sol.residual);
    assert!(
        sol.residual_norm / q.norm() <= 1e-9,
        "||res|| / ||Q|| = {}",
        sol.residual_norm / q.norm()
    );
    let recomputed = riccati_residual(&a, &b, &q, &r, &sol.p).unwrap();
    assert!(recomputed <= 1e-9);

    // P is symmetric positive definite.
    assert!((&sol.p - sol.p.transpose()).amax() <= 1e-9 * sol.p.amax());
    let p_eig = sol.p.clone().symmetric_eigen().eigenvalues;
    assert!(p_eig.iter().all(|&x| x > 0.0), "P eigenvalues {p_eig}");

    // Closed loop: -7.29 (x2), -3.31 +- 1.11i (x2), -2.75 (x2), as ERRATA item 4 lists.
    let ev = &sol.closed_loop_eigenvalues;
    assert_eq!(ev.len(), 8);
    assert!(ev.iter().all(|l| l.re < 0.0));
    let expected_ev = [
        Complex::new(-7.29, 0.0),
        Complex::new(-7.29, 0.0),
        Complex::new(-3.31, -1.11),
        Complex::new(-3.31, -1.11),
        Complex::new(-3.31, 1.11),
        Complex::new(-3.31, 1.11),
        Complex::new(-2.75, 0.0),
        Complex::new(-2.75, 0.0),
    ];
    for want in expected_ev {
        let nearest = ev
            .iter()
            .map(|l| (l - want).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest <= 0.01,
            "no closed-loop eigenvalue near {want}: {ev:?}"
        );
    }
    // Independently of the reported spectrum: A - B K is Hurwitz.
    let a_cl = &a - &b * &sol.k;
    let direct = a_cl.complex_eigenvalues();
    assert!(direct.iter().all(|l| l.re < -1.0), "{direct}");
}

#[test]
fn printed_positive_gain_is_unstable() {
    // ERRATA item 4: the positive kappa printed in (41) destabilizes (40) in closed loop.
    let (a, b) = paper_system();
    #[rustfmt::skip]
    let printed = DMatrix::from_row_slice(2, 8, &[
        10.0, 10.4, 0.0, 0.0, 177.5, 36.11, 0.0, 0.0,
        0.0, 0.0, 10.0, 10.4, 0.0, 0.0, 177.5, 36.11,
    ]);
    let ev = (&a - &b * printed).complex_eigenvalues();
    assert!(ev.iter().any(|l| l.re > 0.0));
}

#[test]
fn uncontrollable_unstable_mode_is_an_error() {
    // The second state is unstable and B does not reach it.
    let a = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, 2.0]);
    let b = DMatrix::from_row_slice(2, 1, &[1.0, 0.0]);
    let q = DMatrix::identity(2, 2);
    let r = DMatrix::identity(1, 1);
    match lqr(&a, &b, &q, &r) {
        Err(LqrError::NotStabilizable { eigenvalue }) => {
            assert!((eigenvalue.re - 2.0).abs() < 1e-9)
        }
        other => panic!("expected NotStabilizable, got {other:?}"),
    }
    // The paper's system with the coupling to the pendulum removed: X, Y cannot be balanced.
    let (a, mut b) = paper_system();
    b[(5, 0)] = 0.0;
    b[(7, 1)] = 0.0;
    let (q, r) = paper_weights();
    assert!(matches!(
        lqr(&a, &b, &q, &r),
        Err(LqrError::NotStabilizable { .. })
    ));
}

#[test]
fn unobservable_mode_on_the_axis_is_an_error() {
    // A double integrator whose position is not weighted: the mode at 0 is invisible to Q, so
    // the Hamiltonian has eigenvalues on the imaginary axis.
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    let q = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
    let r = DMatrix::identity(1, 1);
    assert!(matches!(
        lqr(&a, &b, &q, &r),
        Err(LqrError::NotDetectable { .. })
    ));
    // An oscillator whose weight sees nothing.
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, 0.0]);
    let q = DMatrix::zeros(2, 2);
    assert!(matches!(
        lqr(&a, &b, &q, &r),
        Err(LqrError::NotDetectable { .. })
    ));
}

#[test]
fn unobservable_unstable_mode_is_fine() {
    // Q = 0 with an unstable A: the stabilizing solution exists (it mirrors the unstable pole).
    let a = DMatrix::from_row_slice(1, 1, &[1.0]);
    let b = DMatrix::from_row_slice(1, 1, &[1.0]);
    let q = DMatrix::zeros(1, 1);
    let r = DMatrix::identity(1, 1);
    let sol = lqr(&a, &b, &q, &r).unwrap();
    assert!((sol.p[(0, 0)] - 2.0).abs() < 1e-12);
    assert!((sol.closed_loop_eigenvalues[0].re + 1.0).abs() < 1e-12);
}

#[test]
fn scalar_case_matches_closed_form() {
    // a p * 2 - p^2 b^2 / r + q = 0 => p = r (a + sqrt(a^2 + b^2 q / r)) / b^2.
    let (a0, b0, q0, r0): (f64, f64, f64, f64) = (3.0, 0.5, 7.0, 2.0);
    let p = r0 * (a0 + (a0 * a0 + b0 * b0 * q0 / r0).sqrt()) / (b0 * b0);
    let sol = lqr(
        &DMatrix::from_element(1, 1, a0),
        &DMatrix::from_element(1, 1, b0),
        &DMatrix::from_element(1, 1, q0),
        &DMatrix::from_element(1, 1, r0),
    )
    .unwrap();
    assert!((sol.p[(0, 0)] - p).abs() <= 1e-12 * p);
    assert!((sol.k[(0, 0)] - b0 * p / r0).abs() <= 1e-12 * p);
}

#[test]
fn bad_inputs_are_typed_errors() {
    let (a, b) = paper_system();
    let (q, r) = paper_weights();
    // Mismatched shapes.
    let b_bad = DMatrix::<f64>::zeros(7, 2);
    assert!(matches!(
        lqr(&a, &b_bad, &q, &r),
        Err(LqrError::Dimension { matrix: "B", .. })
    ));
    let a_bad = DMatrix::<f64>::zeros(8, 7);
    assert!(matches!(
        lqr(&a_bad, &b, &q, &r),
        Err(LqrError::Dimension { matrix: "A", .. })
    ));
    let r_bad = DMatrix::<f64>::identity(3, 3);
    assert!(matches!(
        lqr(&a, &b, &q, &r_bad),
        Err(LqrError::Dimension { matrix: "R", .. })
    ));
    let q_bad = DMatrix::<f64>::identity(7, 7);
    assert!(matches!(
        lqr(&a, &b, &q_bad, &r),
        Err(LqrError::Dimension { matrix: "Q", .. })
    ));
    assert!(matches!(
        lqr(&DMatrix::zeros(0, 0), &b, &q, &r),
        Err(LqrError::Empty { .. })
    ));
    // Non-finite.
    let mut a_nan = a.clone();
    a_nan[(3, 3)] = f64::NAN;
    assert!(matches!(
        lqr(&a_nan, &b, &q, &r),
        Err(LqrError::NonFinite { matrix: "A" })
    ));
    // Q not symmetric, Q indefinite.
    let mut q_asym = q.clone();
    q_asym[(0, 1)] = 1.0;
    assert!(matches!(
        lqr(&a, &b, &q_asym, &r),
        Err(LqrError::NotSymmetric { matrix: "Q", .. })
    ));
    let mut q_neg = q.clone();
    q_neg[(2, 2)] = -1.0;
    assert!(matches!(
        lqr(&a, &b, &q_neg, &r),
        Err(LqrError::QNotPositiveSemidefinite { .. })
    ));
    // R singular, R indefinite, R not symmetric.
    let r_sing = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
    assert!(matches!(
        lqr(&a, &b, &q, &r_sing),
        Err(LqrError::RNotPositiveDefinite { .. })
    ));
    let r_neg = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    assert!(matches!(
        lqr(&a, &b, &q, &r_neg),
        Err(LqrError::RNotPositiveDefinite { .. })
    ));
    let r_asym = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.0, 1.0]);
    assert!(matches!(
        lqr(&a, &b, &q, &r_asym),
        Err(LqrError::NotSymmetric { matrix: "R", .. })
    ));
}

#[test]
fn lyapunov_solves_its_equation() {
    let a = DMatrix::from_row_slice(3, 3, &[-1.0, 2.0, 0.0, -3.0, -1.0, 1.0, 0.0, 0.5, -2.0]);
    let c = DMatrix::from_row_slice(3, 3, &[2.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 1.0]);
    let x = lyapunov(&a, &c).unwrap();
    let res = a.transpose() * &x + &x * &a + &c;
    assert!(res.amax() <= 1e-12 * x.amax(), "{res}");
    // An unstable A is refused.
    let a_bad = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    assert!(lyapunov(&a_bad, &DMatrix::identity(2, 2)).is_err());
}

/// A random system made stabilizable by construction: random (A, B) with full-rank random B
/// columns is controllable almost surely; Q = C^T C + eps I keeps it detectable.
fn random_system(
    seed: &[f64],
    n: usize,
    m: usize,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let mut it = seed.iter().copied().cycle();
    let mut next = move || it.next().unwrap_or(0.0);
    let a = DMatrix::from_fn(n, n, |_, _| 3.0 * next());
    let b = DMatrix::from_fn(n, m, |_, _| next());
    let c = DMatrix::from_fn(n, n, |_, _| next());
    let q = c.transpose() * &c + DMatrix::identity(n, n) * 1e-3;
    let l = DMatrix::from_fn(m, m, |_, _| next());
    let r = &l * l.transpose() + DMatrix::identity(m, m) * 0.1;
    (a, b, q, r)
}

/// A fixed seed, so that CI runs the same cases every time; `PROPTEST_RNG_SEED=<u64>` explores
/// others.
fn fixed_seed() -> proptest::test_runner::RngSeed {
    match proptest::test_runner::Config::default().rng_seed {
        proptest::test_runner::RngSeed::Random => {
            proptest::test_runner::RngSeed::Fixed(0x5eed_1996)
        }
        chosen => chosen,
    }
}

proptest! {
    // Modest case count; failures are reported, not persisted into the source tree.
    #![proptest_config(ProptestConfig {
        cases: 48,
        failure_persistence: None,
        rng_seed: fixed_seed(),
        ..ProptestConfig::default()
    })]

    /// Random systems of moderate size: the solution must meet the default 1e-9 residual bound
    /// (in practice they reach 1e-13 or better).
    #[test]
    fn random_stabilizable_systems(
        n in 1usize..=6,
        m in 1usize..=3,
        seed in prop::collection::vec(-1.0f64..1.0, 64..=256),
    ) {
        let (a, b, q, r) = random_system(&seed, n, m);
        match lqr(&a, &b, &q, &r) {
            Ok(sol) => check_solution(&a, &b, &q, &r, &sol, 1e-9)?,
            // A random draw can be (numerically) uncontrollable; that must be reported as such,
            // never as a numerical failure.
            Err(LqrError::NotStabilizable { .. }) => {}
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }

    /// Larger single-input systems are often nearly uncontrollable (||P|| up to 1e11 with
    /// Q ~ I); their attainable residual is about eps * ||P|| (over 20,000 draws the worst was
    /// 3.7e-16 * ||P||), so the solver's tolerance is opened and the bound follows ||P||, but the
    /// gain must still stabilize.
    #[test]
    fn random_single_input_systems(
        n in 7usize..=10,
        seed in prop::collection::vec(-1.0f64..1.0, 64..=256),
    ) {
        let (a, b, q, r) = random_system(&seed, n, 1);
        let options = LqrOptions { residual_tolerance: 1e-3, ..LqrOptions::default() };
        match lqr_with(&a, &b, &q, &r, &options) {
            Ok(sol) => {
                let bound = 1e-9_f64.max(1e-14 * sol.p.amax());
                check_solution(&a, &b, &q, &r, &sol, bound)?
            }
            Err(LqrError::NotStabilizable { .. }) => {}
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }
}

fn check_solution(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    sol: &runtime::lqr::Lqr,
    bound: f64,
) -> Result<(), TestCaseError> {
    prop_assert!(sol.residual <= bound, "residual {} > {bound}", sol.residual);
    let recomputed = riccati_residual(a, b, q, r, &sol.p).unwrap();
    prop_assert!(recomputed <= bound, "recomputed residual {recomputed}");
    prop_assert!(sol.closed_loop_eigenvalues.iter().all(|l| l.re < 0.0));
    let direct = (a - b * &sol.k).complex_eigenvalues();
    prop_assert!(direct.iter().all(|l| l.re < 0.0), "{direct}");
    let p_eig = sol.p.clone().symmetric_eigen().eigenvalues;
    prop_assert!(p_eig.iter().all(|&x| x > -1e-9 * sol.p.amax()), "{p_eig}");
    // K = R^-1 B^T P.
    let k = r.clone().lu().solve(&(b.transpose() * &sol.p)).unwrap();
    prop_assert!((&k - &sol.k).amax() <= 1e-9 * (1.0 + k.amax()));
    Ok(())
}
