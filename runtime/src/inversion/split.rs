//! The linearization of the internal dynamics at the equilibrium and its stable/unstable split:
//! `A_zeta` of (27), the transform `P` of (28) and `A_eta = P^-1 A_zeta P = diag(A_s, A_u)` of
//! (9) and (29), all computed from the model (nothing typed in), and the exponential and
//! phi-functions that integrate (34) exactly for a piecewise-linear `psi`.

use nalgebra::{DMatrix, DVector, Schur};

use super::InversionError;

/// The hyperbolic splitting (9) of the linearized internal dynamics: `A_zeta = ds/dzeta` at
/// `zeta = 0, Y_d = 0` (27) and a real similarity `P` with `P^-1 A_zeta P = diag(A_s, A_u)`
/// (28)-(29), `A_s` Hurwitz and `-A_u` Hurwitz.
///
/// `P`'s columns span the stable and then the unstable invariant subspace. They are taken from
/// the spectral projectors `(I -+ sign(A_zeta)) / 2` (the matrix sign function, by the scaled
/// Newton iteration), choosing by column pivoting the projector columns that are most independent,
/// and scaled so that their first significant entry is 1. For the pendulum the projectors are
/// `[[1, -1/alpha], [-alpha, 1]] / 2` per axis, so this gives exactly the `P` of (28):
/// columns `(1, -alpha, 0, 0)`, `(0, 0, 1, -alpha)`, `(1, alpha, 0, 0)`, `(0, 0, 1, alpha)`.
#[derive(Clone, Debug, PartialEq)]
pub struct HyperbolicSplit {
    /// `A_zeta` of (27), `2(n-k) x 2(n-k)`, in the `zeta` order of the model.
    pub a_zeta: DMatrix<f64>,
    /// Its eigenvalues `(re, im)`, stable ones first.
    pub eigenvalues: Vec<(f64, f64)>,
    /// The similarity transform `P` of (28), `zeta = P eta`.
    pub p: DMatrix<f64>,
    /// `P^-1`.
    pub p_inv: DMatrix<f64>,
    /// The stable block `A_s` of (9)/(29).
    pub a_s: DMatrix<f64>,
    /// The unstable block `A_u` of (9)/(29).
    pub a_u: DMatrix<f64>,
}

fn norm_inf(a: &DMatrix<f64>) -> f64 {
    a.row_iter()
        .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

impl HyperbolicSplit {
    /// Splits `a_zeta`. Errors: [`InversionError::NotHyperbolic`] if an eigenvalue lies within
    /// `tolerance * max(1, |A_zeta|_inf)` of the imaginary axis, [`InversionError::Split`] if the
    /// eigenvalues or the invariant subspaces cannot be computed.
    pub fn new(a_zeta: DMatrix<f64>, tolerance: f64) -> Result<HyperbolicSplit, InversionError> {
        let n = a_zeta.nrows();
        if a_zeta.ncols() != n {
            return Err(InversionError::Split {
                reason: "A_zeta is not square",
            });
        }
        if a_zeta.iter().any(|x| !x.is_finite()) {
            return Err(InversionError::Split {
                reason: "A_zeta is not finite",
            });
        }
        let scale = norm_inf(&a_zeta).max(1.0);
        let schur =
            Schur::try_new(a_zeta.clone(), f64::EPSILON, 10_000).ok_or(InversionError::Split {
                reason: "the Schur decomposition of A_zeta did not converge",
            })?;
        let mut eigenvalues: Vec<(f64, f64)> = schur
            .complex_eigenvalues()
            .iter()
            .map(|z| (z.re, z.im))
            .collect();
        if let Some(&(re, im)) = eigenvalues
            .iter()
            .find(|(re, _)| re.abs() <= tolerance * scale)
        {
            return Err(InversionError::NotHyperbolic {
                re,
                im,
                tolerance: tolerance * scale,
            });
        }
        eigenvalues.sort_by(|a, b| (a.0 > 0.0).cmp(&(b.0 > 0.0)).then(a.0.total_cmp(&b.0)));
        let ns = eigenvalues.iter().filter(|e| e.0 < 0.0).count();

        let sign = matrix_sign(&a_zeta)?;
        let id = DMatrix::<f64>::identity(n, n);
        let proj_s = (&id - &sign) * 0.5;
        let proj_u = (&id + &sign) * 0.5;
        let vs = pivoted_columns(&proj_s, ns)?;
        let vu = pivoted_columns(&proj_u, n - ns)?;
        let mut p = DMatrix::<f64>::zeros(n, n);
        for (j, c) in vs.iter().chain(&vu).enumerate() {
            p.set_column(j, c);
        }
        let p_inv = p.clone().try_inverse().ok_or(InversionError::Split {
            reason: "the invariant subspaces are not complementary",
        })?;
        let a_eta = &p_inv * &a_zeta * &p;
        let off = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .filter(|&(i, j)| (i < ns) != (j < ns))
            .map(|(i, j)| a_eta[(i, j)].abs())
            .fold(0.0, f64::max);
        if !(off <= 1e-8 * scale) {
            return Err(InversionError::Split {
                reason: "P^-1 A_zeta P is not block diagonal",
            });
        }
        let a_s = a_eta.view((0, 0), (ns, ns)).into_owned();
        let a_u = a_eta.view((ns, ns), (n - ns, n - ns)).into_owned();
        Ok(HyperbolicSplit {
            a_zeta,
            eigenvalues,
            p,
            p_inv,
            a_s,
            a_u,
        })
    }

    /// Dimension of the stable part.
    pub fn stable_dim(&self) -> usize {
        self.a_s.nrows()
    }

    /// Dimension of the unstable part.
    pub fn unstable_dim(&self) -> usize {
        self.a_u.nrows()
    }

    /// `A_eta = diag(A_s, A_u)` of (29).
    pub fn a_eta(&self) -> DMatrix<f64> {
        let (ns, nu) = (self.stable_dim(), self.unstable_dim());
        let mut a = DMatrix::zeros(ns + nu, ns + nu);
        a.view_mut((0, 0), (ns, ns)).copy_from(&self.a_s);
        a.view_mut((ns, ns), (nu, nu)).copy_from(&self.a_u);
        a
    }

    /// The slowest decay rate `min |Re lambda|`: how fast `zeta_d` settles outside the motion.
    pub fn slowest_rate(&self) -> f64 {
        self.eigenvalues
            .iter()
            .map(|e| e.0.abs())
            .fold(f64::INFINITY, f64::min)
    }
}

/// `sign(A)` by Newton's iteration `S <- (c S + (c S)^-1) / 2` with determinant scaling.
fn matrix_sign(a: &DMatrix<f64>) -> Result<DMatrix<f64>, InversionError> {
    let n = a.nrows();
    let mut s = a.clone();
    if n == 0 {
        return Ok(s);
    }
    for _ in 0..100 {
        let inv = s.clone().try_inverse().ok_or(InversionError::Split {
            reason: "the sign iteration met a singular matrix",
        })?;
        let det = s.determinant().abs();
        let c = if det.is_finite() && det > 0.0 {
            det.powf(-1.0 / n as f64)
        } else {
            1.0
        };
        let next = (&s * c + inv * (1.0 / c)) * 0.5;
        let diff = norm_inf(&(&next - &s));
        s = next;
        if diff <= 1e-14 * norm_inf(&s) {
            return Ok(s);
        }
    }
    Err(InversionError::Split {
        reason: "the sign iteration did not converge",
    })
}

/// `count` columns of `m` chosen by column pivoting (largest norm after removing the span of
/// those already chosen), each scaled so that its first significant entry is 1.
fn pivoted_columns(m: &DMatrix<f64>, count: usize) -> Result<Vec<DVector<f64>>, InversionError> {
    let n = m.nrows();
    let mut basis: Vec<DVector<f64>> = Vec::new();
    let mut chosen = Vec::new();
    let mut ortho: Vec<DVector<f64>> = Vec::new();
    let biggest = m.column_iter().map(|c| c.norm()).fold(0.0, f64::max);
    for _ in 0..count {
        let mut best: Option<(usize, f64, DVector<f64>)> = None;
        for j in 0..m.ncols() {
            if chosen.contains(&j) {
                continue;
            }
            let mut r = m.column(j).into_owned();
            for q in &ortho {
                let d = q.dot(&r);
                r -= q * d;
            }
            let nr = r.norm();
            if best.as_ref().is_none_or(|b| nr > b.1) {
                best = Some((j, nr, r));
            }
        }
        let Some((j, nr, r)) = best else {
            break;
        };
        if !(nr > 1e-8 * biggest) {
            return Err(InversionError::Split {
                reason: "a spectral projector has lower rank than its eigenvalue count",
            });
        }
        chosen.push(j);
        ortho.push(r / nr);
        let col = m.column(j).into_owned();
        let cmax = col.amax();
        let lead = col
            .iter()
            .copied()
            .find(|x| x.abs() > 1e-8 * cmax)
            .unwrap_or(1.0);
        basis.push(col / lead);
    }
    if basis.len() != count || basis.iter().any(|b| b.nrows() != n) {
        return Err(InversionError::Split {
            reason: "too few independent columns in a spectral projector",
        });
    }
    Ok(basis)
}

/// `(e^Z, phi_1(Z), phi_2(Z))` with `phi_1(z) = (e^z - 1) / z`, `phi_2(z) = (e^z - 1 - z) / z^2`,
/// by Taylor series on `Z / 2^s` (`|Z / 2^s| <= 1/4`) and the doubling formulas
/// `phi_2(2Z) = (phi_1(Z)^2 + 2 phi_2(Z)) / 4`, `phi_1(2Z) = (e^Z + I) phi_1(Z) / 2`,
/// `e^(2Z) = (e^Z)^2`.
pub(crate) fn exp_phi(z: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let n = z.nrows();
    let id = DMatrix::<f64>::identity(n, n);
    let norm = norm_inf(z);
    let mut squarings = 0;
    while norm / f64::powi(2.0, squarings) > 0.25 && squarings < 64 {
        squarings += 1;
    }
    let zs = z / f64::powi(2.0, squarings);
    // Sum Z^k / (k + j)! for j = 0, 1, 2.
    let (mut e, mut p1, mut p2) = (id.clone(), id.clone(), &id * 0.5);
    let mut power = id.clone();
    let mut fact = 1.0; // k!
    for k in 1..30 {
        power = &power * &zs;
        fact *= k as f64;
        let (f1, f2) = (fact * (k + 1) as f64, fact * ((k + 1) * (k + 2)) as f64);
        e += &power / fact;
        p1 += &power / f1;
        p2 += &power / f2;
        if norm_inf(&power) / fact < 1e-18 {
            break;
        }
    }
    for _ in 0..squarings {
        p2 = (&p1 * &p1 + &p2 * 2.0) * 0.25;
        p1 = (&e + &id) * &p1 * 0.5;
        e = &e * &e;
    }
    (e, p1, p2)
}
