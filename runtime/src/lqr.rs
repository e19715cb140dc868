//! The LQR gain of Section 4.4: the stabilizing solution of the continuous-time algebraic Riccati
//! equation (CARE)
//!
//! ```text
//! A^T P + P A - P B R^-1 B^T P + Q = 0
//! ```
//!
//! and the gain `K = R^-1 B^T P` of `v = -K z`, so that `A - B K` is Hurwitz (in (42) the same
//! matrix is called kappa, applied as `kappa (z_d - z)`; see ERRATA item 4 for the signs).
//!
//! nalgebra has no Riccati solver, so this module builds one:
//!
//! 1. the inputs are validated (shapes, finiteness, `Q = Q^T >= 0`, `R = R^T > 0`) and the pair is
//!    checked by the Popov-Belevitch-Hautus test: every mode of `A` that is not strictly stable must
//!    be controllable through `B`, and every mode on the imaginary axis must be observable through
//!    `Q` (otherwise no stabilizing solution exists);
//! 2. the matrix sign function of the Hamiltonian `H = [[A, -G], [-Q, -A^T]]`, `G = B R^-1 B^T`,
//!    is computed by the scaled Newton iteration `Z <- (c Z + (c Z)^-1) / 2` with determinant
//!    scaling `c = |det Z|^(-1/2n)`; the stable invariant subspace `[I; P]` of `H` is the null space
//!    of `sign(H) + I`, which gives `P` by an overdetermined least-squares solve;
//! 3. Newton-Kleinman refinement in correction form, `(A - G P)^T D + D (A - G P) = -Res(P)`,
//!    `P <- P + D`, removes what the sign function left (it is limited by the conditioning of `H`,
//!    the refinement by that of the CARE itself); each Lyapunov equation is solved by
//!    Bartels-Stewart on the complex Schur form of `A - G P` (backward stable, which matters for
//!    the strongly non-normal closed loops of nearly uncontrollable systems), falling back to the
//!    sign function of `[[A_c^T, C], [0, -A_c]]` if the Schur iteration fails;
//! 4. the result is checked: `A - B K` must be Hurwitz and the relative residual (defined at
//!    [`Lqr::residual`]) must be within [`LqrOptions::residual_tolerance`].
//!
//! nalgebra's Schur, symmetric eigen and SVD iterations are always called with an iteration cap,
//! so that a pathological matrix yields [`LqrError::NoConvergence`] instead of a hang (their
//! convenience methods iterate without one).
//!
//! On random systems the relative residual reaches 1e-13 or better when `||P|| / ||Q||` is
//! moderate; it degrades like `eps ||P||` for nearly uncontrollable systems (1e-7 at
//! `||P|| ~ 1e9`), which is the conditioning of the problem, not of the method.

use nalgebra::{Complex, DMatrix, SVD, Schur, SymmetricEigen};

/// Why the LQR problem could not be solved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LqrError {
    /// A matrix has no rows or columns (`n` states and `m` inputs must both be positive).
    #[error("matrix `{matrix}` is empty ({rows} x {cols}); need at least one state and one input")]
    Empty {
        /// Which matrix.
        matrix: &'static str,
        /// Its number of rows.
        rows: usize,
        /// Its number of columns.
        cols: usize,
    },
    /// A matrix has the wrong shape for the others.
    #[error("matrix `{matrix}` is {rows} x {cols}, expected {expected_rows} x {expected_cols}")]
    Dimension {
        /// Which matrix.
        matrix: &'static str,
        /// The rows it must have.
        expected_rows: usize,
        /// The columns it must have.
        expected_cols: usize,
        /// The rows it has.
        rows: usize,
        /// The columns it has.
        cols: usize,
    },
    /// A matrix contains a NaN or an infinity.
    #[error("matrix `{matrix}` has a non-finite entry")]
    NonFinite {
        /// Which matrix.
        matrix: &'static str,
    },
    /// `Q` or `R` is not symmetric (to a relative tolerance of 1e-10 of its largest entry).
    #[error("matrix `{matrix}` is not symmetric (max |M - M^T| = {asymmetry:e})")]
    NotSymmetric {
        /// Which matrix.
        matrix: &'static str,
        /// The largest entry of `|M - M^T|`.
        asymmetry: f64,
    },
    /// `Q` has a negative eigenvalue (beyond rounding: below `-1e-12 ||Q||`).
    #[error("Q is not positive semidefinite (smallest eigenvalue {min_eigenvalue:e})")]
    QNotPositiveSemidefinite {
        /// The smallest eigenvalue of `Q`.
        min_eigenvalue: f64,
    },
    /// `R` is not positive definite (its smallest eigenvalue is not above `1e-14` times its
    /// largest).
    #[error("R is not positive definite (smallest eigenvalue {min_eigenvalue:e})")]
    RNotPositiveDefinite {
        /// The smallest eigenvalue of `R`.
        min_eigenvalue: f64,
    },
    /// A mode of `A` that is not strictly stable cannot be moved by `B`: no gain stabilizes the
    /// system.
    #[error("(A, B) is not stabilizable: the mode {eigenvalue} of A is uncontrollable")]
    NotStabilizable {
        /// The offending eigenvalue of `A` (or of `A - B K` when found after the solve).
        eigenvalue: Complex<f64>,
    },
    /// A mode of `A` on the imaginary axis is invisible to `Q`: `(Q^1/2, A)` is not detectable
    /// there, the Hamiltonian has an eigenvalue on the imaginary axis and no stabilizing solution
    /// exists.
    #[error(
        "(Q, A) is not detectable: the mode {eigenvalue} of A on the imaginary axis is unobservable"
    )]
    NotDetectable {
        /// The offending eigenvalue of `A`.
        eigenvalue: Complex<f64>,
    },
    /// An iteration did not converge (the problem is too close to one without a stabilizing
    /// solution, or too badly scaled).
    #[error("the {stage} did not converge after {iterations} iterations")]
    NoConvergence {
        /// Which iteration: the Hamiltonian sign function, a Lyapunov solve, an eigenvalue
        /// computation, ...
        stage: &'static str,
        /// Iterations spent.
        iterations: usize,
    },
    /// The solution's relative residual is above the tolerance.
    #[error("the Riccati residual {residual:e} (relative) exceeds the tolerance {tolerance:e}")]
    Inaccurate {
        /// The relative residual reached (see [`Lqr::residual`]).
        residual: f64,
        /// The tolerance asked for.
        tolerance: f64,
    },
}

/// Tuning of [`lqr_with`]; the defaults suit every problem of this project.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LqrOptions {
    /// The largest acceptable relative residual (see [`Lqr::residual`]). Default `1e-9`.
    pub residual_tolerance: f64,
    /// Iteration cap of the sign-function iterations (each converges quadratically; 20-30
    /// iterations are typical of hard problems). Default 100.
    pub max_sign_iterations: usize,
    /// Iteration cap of the Newton-Kleinman refinement. Default 20.
    pub max_newton_iterations: usize,
}

impl Default for LqrOptions {
    fn default() -> Self {
        LqrOptions {
            residual_tolerance: 1e-9,
            max_sign_iterations: 100,
            max_newton_iterations: 20,
        }
    }
}

/// The LQR design for `z' = A z + B v`, `v = -K z` minimizing `int z^T Q z + v^T R v dt`
/// (Section 4.4, (40)-(41); ERRATA item 4).
#[derive(Clone, Debug, PartialEq)]
pub struct Lqr {
    /// The gain `K = R^-1 B^T P` (m x n) of `v = -K z`; the paper's kappa in (42).
    pub k: DMatrix<f64>,
    /// The stabilizing solution `P = P^T >= 0` of the CARE (n x n).
    pub p: DMatrix<f64>,
    /// The eigenvalues of `A - B K`, sorted by real part, then imaginary part.
    pub closed_loop_eigenvalues: Vec<Complex<f64>>,
    /// The relative Riccati residual
    /// `||A^T P + P A - P G P + Q||_F / (||A^T P||_F + ||P A||_F + ||P G P||_F + ||Q||_F)`,
    /// `G = B R^-1 B^T`: the residual measured against the size of the terms that cancel in it, so
    /// that it is meaningful whatever the scaling (and when `Q = 0`).
    pub residual: f64,
    /// The absolute residual `||A^T P + P A - P G P + Q||_F`.
    pub residual_norm: f64,
    /// Newton-Kleinman refinement steps taken after the sign function.
    pub newton_iterations: usize,
}

/// The LQR gain for `z' = A z + B v` with weights `Q >= 0` and `R > 0`, with the default
/// [`LqrOptions`]. See [`lqr_with`].
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<Lqr, LqrError> {
    lqr_with(a, b, q, r, &LqrOptions::default())
}

/// The LQR gain for `z' = A z + B v` (A: n x n, B: n x m) with weights `Q` (n x n, symmetric
/// positive semidefinite) and `R` (m x m, symmetric positive definite): the stabilizing solution
/// of the CARE and `K = R^-1 B^T P` (Section 4.4). Never panics: every failure is an [`LqrError`].
pub fn lqr_with(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    options: &LqrOptions,
) -> Result<Lqr, LqrError> {
    let n = a.nrows();
    let m = b.ncols();
    check_shape("A", a, n.max(1), n.max(1))?;
    check_shape("B", b, n, m.max(1))?;
    check_shape("Q", q, n, n)?;
    check_shape("R", r, m, m)?;
    for (name, mat) in [("A", a), ("B", b), ("Q", q), ("R", r)] {
        if mat.iter().any(|x| !x.is_finite()) {
            return Err(LqrError::NonFinite { matrix: name });
        }
    }
    let q = symmetrized("Q", q)?;
    let r = symmetrized("R", r)?;

    let q_eig = symmetric_eigenvalues(&q, "eigenvalues of Q")?;
    let q_scale = q_eig.iter().fold(0.0_f64, |acc, &x| acc.max(x.abs()));
    let q_min = q_eig.iter().copied().fold(f64::INFINITY, f64::min);
    if q_min < -1e-12 * q_scale {
        return Err(LqrError::QNotPositiveSemidefinite {
            min_eigenvalue: q_min,
        });
    }
    let r_eig = symmetric_eigenvalues(&r, "eigenvalues of R")?;
    let r_max = r_eig.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let r_min = r_eig.iter().copied().fold(f64::INFINITY, f64::min);
    if !(r_min > 1e-14 * r_max && r_max > 0.0) {
        return Err(LqrError::RNotPositiveDefinite {
            min_eigenvalue: r_min,
        });
    }

    check_pbh(a, b, &q)?;

    let r_inv = invert(&r, "inverse of R")?;
    let r_inv = (&r_inv + r_inv.transpose()) * 0.5;
    let g = b * &r_inv * b.transpose();
    let g = (&g + g.transpose()) * 0.5;

    let mut p = sign_function_solution(a, &g, &q, options.max_sign_iterations)?;
    let (mut abs_res, mut rel_res) = residual_norms(a, &g, &q, &p);
    let mut newton_iterations = 0;
    // Newton's method converges quadratically from the sign-function start; it stops when the
    // residual no longer shrinks (the rounding floor) or is already at it.
    while newton_iterations < options.max_newton_iterations && rel_res > 4.0 * f64::EPSILON {
        let residual = riccati_residual_matrix(a, &g, &q, &p);
        let a_c = a - &g * &p;
        let Ok(d) = lyapunov_solve(&a_c, &residual, options.max_sign_iterations) else {
            break;
        };
        let candidate = &p + d;
        let candidate = (&candidate + candidate.transpose()) * 0.5;
        if candidate.iter().any(|x| !x.is_finite()) {
            break;
        }
        let (cand_abs, cand_rel) = residual_norms(a, &g, &q, &candidate);
        newton_iterations += 1;
        if cand_abs.is_nan() || cand_abs >= 0.9 * abs_res {
            if cand_abs < abs_res {
                p = candidate;
                abs_res = cand_abs;
                rel_res = cand_rel;
            }
            break;
        }
        p = candidate;
        abs_res = cand_abs;
        rel_res = cand_rel;
    }

    let k = &r_inv * b.transpose() * &p;
    let a_cl = a - b * &k;
    let closed_loop_eigenvalues = eigenvalues(&a_cl, "closed-loop eigenvalues")?;
    if let Some(bad) = closed_loop_eigenvalues
        .iter()
        .find(|l| l.re.is_nan() || l.re >= 0.0)
    {
        return Err(LqrError::NotStabilizable { eigenvalue: *bad });
    }
    if rel_res.is_nan() || rel_res > options.residual_tolerance {
        return Err(LqrError::Inaccurate {
            residual: rel_res,
            tolerance: options.residual_tolerance,
        });
    }
    Ok(Lqr {
        k,
        p,
        closed_loop_eigenvalues,
        residual: rel_res,
        residual_norm: abs_res,
        newton_iterations,
    })
}

/// The relative Riccati residual of a candidate `P`, defined as at [`Lqr::residual`]; for
/// checking a solution obtained elsewhere.
pub fn riccati_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Result<f64, LqrError> {
    let n = a.nrows();
    let m = b.ncols();
    check_shape("A", a, n.max(1), n.max(1))?;
    check_shape("B", b, n, m.max(1))?;
    check_shape("Q", q, n, n)?;
    check_shape("R", r, m, m)?;
    check_shape("P", p, n, n)?;
    let r_inv = invert(r, "inverse of R")?;
    let g = b * r_inv * b.transpose();
    Ok(residual_norms(a, &g, q, p).1)
}

/// Solves the Lyapunov equation `A^T X + X A + C = 0` for a Hurwitz `A` and symmetric `C`
/// (the equation each Newton-Kleinman step of the CARE solves; also the closed-loop
/// cost-to-go `z^T X z` of a stable system).
pub fn lyapunov(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>, LqrError> {
    let n = a.nrows();
    check_shape("A", a, n.max(1), n.max(1))?;
    check_shape("C", c, n, n)?;
    for (name, mat) in [("A", a), ("C", c)] {
        if mat.iter().any(|x| !x.is_finite()) {
            return Err(LqrError::NonFinite { matrix: name });
        }
    }
    let c = symmetrized("C", c)?;
    lyapunov_solve(a, &c, LqrOptions::default().max_sign_iterations)
}

/// Bartels-Stewart on the complex Schur form (backward stable even for the strongly non-normal
/// closed loops of near-uncontrollable systems), with the sign iteration as a fallback should
/// the Schur decomposition fail.
fn lyapunov_solve(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    max_sign_iterations: usize,
) -> Result<DMatrix<f64>, LqrError> {
    match lyapunov_schur(a, c) {
        Some(x) => Ok(x),
        None => lyapunov_sign(a, c, max_sign_iterations),
    }
}

/// `A = U T U^H` with T upper triangular turns `A^T X + X A + C = 0` into
/// `T^H Y + Y T = -U^H C U`, `Y = U^H X U`, solved entry by entry in row-major order.
fn lyapunov_schur(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let ac = a.map(|x| Complex::new(x, 0.0));
    let (u, t) = Schur::try_new(ac, f64::EPSILON, 1000 * n.max(1))?.unpack();
    // nalgebra's complex Schur form should be triangular; refuse anything else rather than
    // silently ignoring a subdiagonal.
    let scale = t.camax().max(f64::MIN_POSITIVE);
    for j in 0..n {
        for i in j + 1..n {
            if t[(i, j)].norm() > 1e-12 * scale {
                return None;
            }
        }
    }
    let cc = c.map(|x| Complex::new(x, 0.0));
    let f = -(u.adjoint() * cc * &u);
    let mut y = DMatrix::<Complex<f64>>::zeros(n, n);
    for i in 0..n {
        for j in 0..n {
            let mut acc = f[(i, j)];
            for k in 0..i {
                acc -= t[(k, i)].conj() * y[(k, j)];
            }
            for l in 0..j {
                acc -= y[(i, l)] * t[(l, j)];
            }
            let denom = t[(i, i)].conj() + t[(j, j)];
            if denom.norm().is_nan() || denom.norm() == 0.0 {
                return None;
            }
            y[(i, j)] = acc / denom;
        }
    }
    let x = (&u * y * u.adjoint()).map(|z| z.re);
    let x = (&x + x.transpose()) * 0.5;
    x.iter().all(|v| v.is_finite()).then_some(x)
}

fn check_shape(
    matrix: &'static str,
    mat: &DMatrix<f64>,
    expected_rows: usize,
    expected_cols: usize,
) -> Result<(), LqrError> {
    if mat.nrows() == 0 || mat.ncols() == 0 {
        return Err(LqrError::Empty {
            matrix,
            rows: mat.nrows(),
            cols: mat.ncols(),
        });
    }
    if mat.shape() != (expected_rows, expected_cols) {
        return Err(LqrError::Dimension {
            matrix,
            expected_rows,
            expected_cols,
            rows: mat.nrows(),
            cols: mat.ncols(),
        });
    }
    Ok(())
}

/// Checks symmetry to a relative tolerance and returns the exactly symmetric part, so that the
/// rounding asymmetry of a `C^T C` built by the caller does not leak into the iterations.
fn symmetrized(matrix: &'static str, mat: &DMatrix<f64>) -> Result<DMatrix<f64>, LqrError> {
    let scale = mat.amax();
    let asymmetry = (mat - mat.transpose()).amax();
    if asymmetry > 1e-10 * scale {
        return Err(LqrError::NotSymmetric { matrix, asymmetry });
    }
    Ok((mat + mat.transpose()) * 0.5)
}

fn symmetric_eigenvalues(mat: &DMatrix<f64>, stage: &'static str) -> Result<Vec<f64>, LqrError> {
    let iterations = 1000 * mat.nrows().max(1);
    SymmetricEigen::try_new(mat.clone(), f64::EPSILON, iterations)
        .map(|e| e.eigenvalues.iter().copied().collect())
        .ok_or(LqrError::NoConvergence { stage, iterations })
}

/// Eigenvalues through a Schur decomposition with an iteration cap (nalgebra's convenience
/// methods iterate without one).
fn eigenvalues(mat: &DMatrix<f64>, stage: &'static str) -> Result<Vec<Complex<f64>>, LqrError> {
    let iterations = 1000 * mat.nrows().max(1);
    let schur = Schur::try_new(mat.clone(), f64::EPSILON, iterations)
        .ok_or(LqrError::NoConvergence { stage, iterations })?;
    let mut values: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    if values
        .iter()
        .any(|l| !(l.re.is_finite() && l.im.is_finite()))
    {
        return Err(LqrError::NoConvergence { stage, iterations });
    }
    values.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
    Ok(values)
}

fn invert(mat: &DMatrix<f64>, stage: &'static str) -> Result<DMatrix<f64>, LqrError> {
    mat.clone()
        .lu()
        .try_inverse()
        .filter(|inv| inv.iter().all(|x| x.is_finite()))
        .ok_or(LqrError::NoConvergence {
            stage,
            iterations: 0,
        })
}

/// The Popov-Belevitch-Hautus tests: `rank [A - l I, B] = n` for every eigenvalue `l` of `A`
/// that is not strictly stable, and `rank [A - l I; Q^1/2] = n` for every `l` on the imaginary
/// axis. The blocks are normalized to unit Frobenius norm so that the rank tolerance does not
/// depend on the units of the states and inputs.
fn check_pbh(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<(), LqrError> {
    const RANK_TOLERANCE: f64 = 1e-8;
    let n = a.nrows();
    let a_scale = a.norm().max(f64::MIN_POSITIVE);
    // Eigenvalues of defective blocks (the double integrators of (40)) come out perturbed by up
    // to ~sqrt(eps) ||A||, so "not strictly stable" and "on the axis" use a generous band; testing
    // a stable mode too is harmless unless it is uncontrollable and this close to the axis.
    let axis_band = 1e-6 * a_scale.max(1.0);
    let spectrum = eigenvalues(a, "eigenvalues of A")?;

    let b_scale = b.norm();
    let q_sqrt = {
        let iterations = 1000 * n;
        let eig = SymmetricEigen::try_new(q.clone(), f64::EPSILON, iterations).ok_or(
            LqrError::NoConvergence {
                stage: "eigenvalues of Q",
                iterations,
            },
        )?;
        let d = DMatrix::from_diagonal(&eig.eigenvalues.map(|x| x.max(0.0).sqrt()));
        &eig.eigenvectors * d * eig.eigenvectors.transpose()
    };
    let q_scale = q_sqrt.norm();

    for &lambda in &spectrum {
        let shifted = DMatrix::from_fn(n, n, |i, j| {
            let diag = if i == j {
                lambda
            } else {
                Complex::new(0.0, 0.0)
            };
            (Complex::new(a[(i, j)], 0.0) - diag) / a_scale
        });
        if lambda.re >= -axis_band {
            let controllable = b_scale > 0.0 && {
                let m = b.ncols();
                let mut pencil = DMatrix::<Complex<f64>>::zeros(n, n + m);
                pencil.view_mut((0, 0), (n, n)).copy_from(&shifted);
                for i in 0..n {
                    for j in 0..m {
                        pencil[(i, n + j)] = Complex::new(b[(i, j)] / b_scale, 0.0);
                    }
                }
                smallest_singular_value(pencil)? > RANK_TOLERANCE
            };
            if !controllable {
                return Err(LqrError::NotStabilizable { eigenvalue: lambda });
            }
        }
        if lambda.re.abs() <= axis_band {
            let observable = q_scale > 0.0 && {
                let mut pencil = DMatrix::<Complex<f64>>::zeros(2 * n, n);
                pencil.view_mut((0, 0), (n, n)).copy_from(&shifted);
                for i in 0..n {
                    for j in 0..n {
                        pencil[(n + i, j)] = Complex::new(q_sqrt[(i, j)] / q_scale, 0.0);
                    }
                }
                smallest_singular_value(pencil)? > RANK_TOLERANCE
            };
            if !observable {
                return Err(LqrError::NotDetectable { eigenvalue: lambda });
            }
        }
    }
    Ok(())
}

fn smallest_singular_value(mat: DMatrix<Complex<f64>>) -> Result<f64, LqrError> {
    let iterations = 1000 * mat.nrows().max(mat.ncols());
    let svd = SVD::try_new(mat, false, false, f64::EPSILON, iterations).ok_or(
        LqrError::NoConvergence {
            stage: "singular values of the PBH pencil",
            iterations,
        },
    )?;
    Ok(svd
        .singular_values
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min))
}

fn riccati_residual_matrix(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> DMatrix<f64> {
    let pa = p * a;
    let pgp = p * g * p;
    let res = &pa + pa.transpose() - pgp + q;
    (&res + res.transpose()) * 0.5
}

/// (absolute, relative) residual, as defined at [`Lqr::residual`].
fn residual_norms(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> (f64, f64) {
    let pa = p * a;
    let pgp = p * g * p;
    let res = &pa + pa.transpose() - &pgp + q;
    let abs = res.norm();
    let scale = 2.0 * pa.norm() + pgp.norm() + q.norm();
    let rel = if scale > 0.0 { abs / scale } else { abs };
    if abs.is_finite() {
        (abs, rel)
    } else {
        (f64::INFINITY, f64::INFINITY)
    }
}

/// One step of the scaled Newton iteration for the sign function: returns `c Z + (c Z)^-1`
/// halved, the inverse (for the caller's coupled updates) and the scale `c`.
fn sign_step(z: &DMatrix<f64>) -> Option<(DMatrix<f64>, DMatrix<f64>, f64)> {
    let lu = z.clone().lu();
    let u = lu.u();
    let dim = z.nrows() as f64;
    let mut log_det = 0.0;
    for i in 0..z.nrows() {
        let d = u[(i, i)].abs();
        if d.is_nan() || d == 0.0 {
            return None;
        }
        log_det += d.ln();
    }
    let inv = lu.try_inverse()?;
    if inv.iter().any(|x| !x.is_finite()) {
        return None;
    }
    // Determinant scaling: makes |det(cZ)| = 1, which brings all eigenvalues towards the unit
    // circle at once and cuts the iteration count from ~log2(|lambda|max / |lambda|min) to ~8.
    let c = (-log_det / dim).exp();
    if !(c.is_finite() && c > 0.0) {
        return None;
    }
    let next = (z * c + &inv * (1.0 / c)) * 0.5;
    Some((next, inv, c))
}

/// P from the sign function of the Hamiltonian.
fn sign_function_solution(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    max_iterations: usize,
) -> Result<DMatrix<f64>, LqrError> {
    let n = a.nrows();
    let mut z = DMatrix::<f64>::zeros(2 * n, 2 * n);
    z.view_mut((0, 0), (n, n)).copy_from(a);
    z.view_mut((0, n), (n, n)).copy_from(&(-g));
    z.view_mut((n, 0), (n, n)).copy_from(&(-q));
    z.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    let z = matrix_sign(z, max_iterations, "sign function of the Hamiltonian")?;

    // (sign(H) + I) [I; P] = 0  <=>  [W12; W22 + I] P = -[W11 + I; W21].
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&z.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(z.view((n, n), (n, n)) + DMatrix::<f64>::identity(n, n)));
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(z.view((0, 0), (n, n)) + DMatrix::<f64>::identity(n, n))));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-z.view((n, 0), (n, n))));
    let qr = lhs.qr();
    let r_factor = qr.r();
    let mut qt_rhs = rhs;
    qr.q_tr_mul(&mut qt_rhs);
    let top = qt_rhs.rows(0, n).into_owned();
    let p = r_factor
        .solve_upper_triangular(&top)
        .filter(|p| p.iter().all(|x| x.is_finite()))
        // A singular R factor means the stable subspace is not a graph over the first n
        // coordinates: the pair is not stabilizable (the PBH test should have said so already).
        .ok_or(LqrError::NoConvergence {
            stage: "stable-subspace solve",
            iterations: 0,
        })?;
    Ok((&p + p.transpose()) * 0.5)
}

/// The matrix sign function by the determinant-scaled Newton iteration.
fn matrix_sign(
    mut z: DMatrix<f64>,
    max_iterations: usize,
    stage: &'static str,
) -> Result<DMatrix<f64>, LqrError> {
    let mut converged_steps = 0;
    for iteration in 0..max_iterations {
        let (next, _, _) = sign_step(&z).ok_or(LqrError::NoConvergence {
            stage,
            iterations: iteration,
        })?;
        let change = (&next - &z).abs().column_sum().amax();
        let size = next.abs().column_sum().amax();
        z = next;
        // Quadratic convergence: once the change is small, two more steps reach the rounding
        // floor; the Newton refinement afterwards does not need more.
        if change <= 1e-10 * size {
            converged_steps += 1;
            if converged_steps >= 2 {
                return Ok(z);
            }
        }
    }
    Err(LqrError::NoConvergence {
        stage,
        iterations: max_iterations,
    })
}

/// Solves `A^T X + X A + C = 0` for Hurwitz `A` by the sign function of
/// `[[A^T, C], [0, -A]]`, whose (1,2) block converges to `2 X`; the (1,1) and (2,2) blocks are
/// transposes of each other, so one inverse per step suffices.
fn lyapunov_sign(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    max_iterations: usize,
) -> Result<DMatrix<f64>, LqrError> {
    const STAGE: &str = "Lyapunov sign iteration";
    let n = a.nrows();
    let identity = DMatrix::<f64>::identity(n, n);
    let mut e = a.clone();
    let mut w = c.clone();
    let mut converged_steps = 0;
    for iteration in 0..max_iterations {
        let (next, inv, scale) = sign_step(&e).ok_or(LqrError::NoConvergence {
            stage: STAGE,
            iterations: iteration,
        })?;
        let w_next = (&w * scale + inv.transpose() * &w * &inv * (1.0 / scale)) * 0.5;
        let w_next = (&w_next + w_next.transpose()) * 0.5;
        let change = (&next - &e).abs().column_sum().amax();
        let size = next.abs().column_sum().amax();
        e = next;
        w = w_next;
        if w.iter().any(|x| !x.is_finite()) {
            break;
        }
        if change <= 1e-12 * size {
            converged_steps += 1;
            if converged_steps >= 2 {
                // The iterate must have converged to sign(A) = -I; anything else means A was
                // not Hurwitz.
                if (&e + &identity).amax() > 1e-6 {
                    break;
                }
                // sign([[A^T, C], [0, -A]]) = [[-I, 2X], [0, I]]: commuting it with the matrix
                // gives A^T (W/2) + (W/2) A = -C.
                return Ok(w * 0.5);
            }
        }
    }
    Err(LqrError::NoConvergence {
        stage: STAGE,
        iterations: max_iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two Lyapunov solvers agree, so that the fallback is as good as the main path.
    #[test]
    fn lyapunov_solvers_agree() {
        #[rustfmt::skip]
        let a = DMatrix::from_row_slice(4, 4, &[
            -1.0, 2.0, 0.0, 0.3,
            -3.0, -1.0, 1.0, 0.0,
            0.0, 0.5, -2.0, 4.0,
            0.1, 0.0, -4.0, -0.5,
        ]);
        let m = DMatrix::from_fn(4, 4, |i, j| ((i * 4 + j) as f64 * 0.7).sin());
        let c = &m * m.transpose();
        let x1 = lyapunov_schur(&a, &c).expect("Schur path");
        let x2 = lyapunov_sign(&a, &c, 100).expect("sign path");
        for x in [&x1, &x2] {
            let res = a.transpose() * x + x * &a + &c;
            assert!(res.amax() <= 1e-12 * x.amax(), "{res}");
        }
        assert!((&x1 - &x2).amax() <= 1e-11 * x1.amax());
    }

    /// The sign function of a matrix with eigenvalues on both sides of the axis.
    #[test]
    fn matrix_sign_of_a_diagonalizable_matrix() {
        let t = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.5, 0.0, 1.0, 0.0, 1.0, 0.0, 3.0]);
        let d = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-2.0, 0.5, 7.0]));
        let t_inv = t.clone().try_inverse().unwrap();
        let m = &t * d * &t_inv;
        let s = matrix_sign(m, 100, "test").unwrap();
        let want = &t
            * DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-1.0, 1.0, 1.0]))
            * &t_inv;
        assert!((&s - &want).amax() < 1e-10, "{s} vs {want}");
    }
}
