//! The Picard-like iteration (33)-(34) on one grid: model evaluations, the two exact convolution
//! sweeps, and the convergence control.

use super::grid::{Grid, Solution, row_major};
use super::split::HyperbolicSplit;
use super::{InversionError, InversionSettings, Layout, MAX_STATE};
use crate::model::{EvalError, MechanicalModel};

/// The constant matrices of the iteration, row-major.
pub(crate) struct Matrices {
    p: Vec<f64>,
    p_inv: Vec<f64>,
    a_s: Vec<f64>,
    a_u: Vec<f64>,
    /// `-A_s^-1` and `-A_u^-1`: the steady states for constant `psi` outside the window.
    bs: Vec<f64>,
    bu: Vec<f64>,
    nz: usize,
    ns: usize,
}

impl Matrices {
    pub fn new(split: &HyperbolicSplit) -> Result<Matrices, InversionError> {
        let neg_inv = |a: &nalgebra::DMatrix<f64>, reason| {
            a.clone()
                .try_inverse()
                .map(|m| row_major(&(-m)))
                .ok_or(InversionError::Split { reason })
        };
        Ok(Matrices {
            p: row_major(&split.p),
            p_inv: row_major(&split.p_inv),
            a_s: row_major(&split.a_s),
            a_u: row_major(&split.a_u),
            bs: neg_inv(&split.a_s, "A_s is singular")?,
            bu: neg_inv(&split.a_u, "A_u is singular")?,
            nz: split.p.nrows(),
            ns: split.stable_dim(),
        })
    }
}

/// The iterate on one grid. `eta`, `zeta`, `sv` (= s) hold `nz` values per node (right limits
/// at breakpoints); `s_end` the left limits at each segment's end.
pub(crate) struct Work<'a, M: ?Sized> {
    model: &'a M,
    grid: &'a Grid,
    mats: &'a Matrices,
    nz: usize,
    ns: usize,
    nx: usize,
    k: usize,
    vf: Vec<f64>,
    eta: Vec<f64>,
    zeta: Vec<f64>,
    sv: Vec<f64>,
    s_end: Vec<f64>,
}

/// A dimension that is the constant `N` when `N > 0` (so that loops over it unroll) and the
/// run-time `dynamic` otherwise.
#[inline(always)]
fn dim<const N: usize>(dynamic: usize) -> usize {
    if N > 0 { N } else { dynamic }
}

/// Calls `$method::<NZ, NS, CAP>` specialized to the common `(nz, ns)` pairs (`CAP` sizes the
/// local arrays), or the run-time-sized version.
macro_rules! specialized {
    ($self:ident, $method:ident ( $($arg:expr),* )) => {
        match ($self.nz, $self.ns) {
            (2, 1) => $self.$method::<2, 1, 2>($($arg),*),
            (4, 2) => $self.$method::<4, 2, 4>($($arg),*),
            (6, 3) => $self.$method::<6, 3, 6>($($arg),*),
            _ => $self.$method::<0, 0, MAX_STATE>($($arg),*),
        }
    };
}

/// What [`store`] accumulates over the nodes.
struct Change {
    change: f64,
    biggest: f64,
    at: usize,
    finite: bool,
}

/// `zeta_j = P eta_j`, stored, with the change from the previous `zeta_j`.
#[inline(always)]
fn store<const NZ: usize>(
    p: &[f64],
    nz: usize,
    j: usize,
    eta_j: &[f64],
    zeta: &mut [f64],
    acc: &mut Change,
) {
    let nz = dim::<NZ>(nz);
    let (p, eta_j) = (&p[..nz * nz], &eta_j[..nz]);
    let z = &mut zeta[j * nz..(j + 1) * nz];
    let mut big = 0.0f64;
    for i in 0..nz {
        let mut sum = 0.0;
        for l in 0..nz {
            sum += p[i * nz + l] * eta_j[l];
        }
        // Plain comparisons (not `f64::max`, whose NaN handling is slow); NaN is caught by
        // `finite`.
        let d = (sum - z[i]).abs();
        if d > acc.change {
            acc.change = d;
        }
        if sum.abs() > big {
            big = sum.abs();
        }
        acc.finite &= sum.is_finite();
        z[i] = sum;
    }
    if big > acc.biggest {
        acc.biggest = big;
        acc.at = j;
    }
}

/// Rows `r0 .. r0 + w` of `psi = P^-1 s - A_eta eta` (30), with `a` the `w x w` diagonal block
/// of those rows and `eta_part` the matching part of `eta`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn psi_rows<const NZ: usize>(
    p_inv: &[f64],
    a: &[f64],
    r0: usize,
    w: usize,
    nz: usize,
    s: &[f64],
    eta_part: &[f64],
    out: &mut [f64],
) {
    let nz = dim::<NZ>(nz);
    let (p_inv, a, s, eta_part) = (&p_inv[..nz * nz], &a[..w * w], &s[..nz], &eta_part[..w]);
    for i in 0..w {
        let mut acc = 0.0;
        for l in 0..nz {
            acc += p_inv[(r0 + i) * nz + l] * s[l];
        }
        for l in 0..w {
            acc -= a[i * w + l] * eta_part[l];
        }
        out[i] = acc;
    }
}

/// How one level of the iteration ended.
pub(crate) struct Level {
    pub iterations: usize,
    pub history: Vec<f64>,
    pub error_estimate: f64,
    /// The contraction rate observed last (for the next level's error estimate).
    pub rate: Option<f64>,
}

impl<'a, M: MechanicalModel + ?Sized> Work<'a, M> {
    /// The iterate on `grid`, starting from `zeta` (`nz` per node) or from 0 (the `eta_0 = 0`
    /// of Section 2.4).
    pub fn new(
        model: &'a M,
        grid: &'a Grid,
        mats: &'a Matrices,
        layout: &Layout,
        zeta: Option<Vec<f64>>,
    ) -> Self {
        let nn = grid.nodes.len();
        let nz = mats.nz;
        let (zeta, eta) = match zeta {
            Some(zeta) => {
                let mut eta = Vec::with_capacity(nn * nz);
                for z in zeta.chunks_exact(nz) {
                    eta.extend((0..nz).map(|i| {
                        (0..nz).map(|l| mats.p_inv[i * nz + l] * z[l]).sum::<f64>()
                    }));
                }
                (zeta, eta)
            }
            None => (vec![0.0; nn * nz], vec![0.0; nn * nz]),
        };
        Work {
            model,
            grid,
            mats,
            nz,
            ns: mats.ns,
            nx: 2 * layout.k,
            k: layout.k,
            vf: vec![0.0; layout.n],
            eta,
            zeta,
            sv: vec![0.0; nn * nz],
            s_end: vec![0.0; grid.segments.len() * nz],
        }
    }

    /// Iterates to convergence (or a typed failure). `first` numbers the first iteration;
    /// `prior_rate` is a contraction rate observed on a coarser grid.
    pub fn converge(
        &mut self,
        settings: &InversionSettings,
        first: usize,
        prior_rate: Option<f64>,
    ) -> Result<Level, InversionError> {
        let mut history: Vec<f64> = Vec::new();
        let mut best = f64::INFINITY;
        let mut since_best = 0;
        let mut iteration = first - 1;
        loop {
            iteration += 1;
            let (change, biggest, finite) = self.iterate(iteration)?;
            history.push(change);
            if !finite || !change.is_finite() || biggest.0 > settings.max_state {
                return Err(InversionError::Diverged {
                    iteration,
                    change,
                    t: biggest.1,
                });
            }
            // A contraction with rate rho leaves the iterate within rho / (1 - rho) times its
            // last change of the fixed point. rho is the larger of the last two observed rates
            // (on this grid, or the coarser grid's), trusted only when both are below 1/2.
            let mut rates: Vec<f64> = history.windows(2).rev().take(2).map(|w| w[1] / w[0]).collect();
            while rates.len() < 2 && prior_rate.is_some() {
                rates.extend(prior_rate);
            }
            let rate = match rates[..] {
                [r1, r0, ..] if r1 < 0.5 && r0 < 0.5 => Some(r1.max(r0)),
                _ => None,
            };
            let estimate = rate.map_or(change, |r| (change * r / (1.0 - r)).min(change));
            if estimate <= settings.tolerance {
                return Ok(Level {
                    iterations: iteration + 1 - first,
                    history,
                    error_estimate: estimate,
                    rate: rate.or(prior_rate),
                });
            }
            if change > 1e3 * best {
                return Err(InversionError::Diverged {
                    iteration,
                    change,
                    t: biggest.1,
                });
            }
            if change < best * (1.0 - 1e-3) {
                best = change;
                since_best = 0;
            } else {
                since_best += 1;
                if since_best >= settings.stall_iterations {
                    return Err(InversionError::Stalled {
                        iteration,
                        change,
                        best,
                    });
                }
            }
            if iteration + 1 - first >= settings.max_iterations {
                return Err(InversionError::NotConverged {
                    iterations: iteration,
                    change,
                });
            }
        }
    }

    /// `s` at the final iterate and the solution for the Hermite interpolant.
    pub fn finish(mut self, iteration: usize) -> Result<Solution, InversionError> {
        self.evaluate(iteration)?;
        Ok(Solution {
            zeta: self.zeta,
            zeta_dot: self.sv,
            zeta_dot_end: self.s_end,
        })
    }

    /// One Picard iteration (34): `s` at the current iterate, then the two sweeps, which form
    /// `psi` on the fly and the new `zeta`. Returns the sup-norm change, the largest `|zeta|` and
    /// where, and whether everything stayed finite.
    fn iterate(&mut self, iteration: usize) -> Result<(f64, (f64, f64), bool), InversionError> {
        self.evaluate(iteration)?;
        Ok(specialized!(self, sweep()))
    }

    /// `s(zeta, xi_d, v_ff)` on every node (right limits) and every segment end (left limits):
    /// one model evaluation per node, in a pass of its own so that reading `s` back never waits
    /// on the model's stores.
    fn evaluate(&mut self, iteration: usize) -> Result<(), InversionError> {
        let (nz, nx, k) = (self.nz, self.nx, self.k);
        let g = self.grid;
        for (j, ((z, x), (v, s))) in self
            .zeta
            .chunks_exact(nz)
            .zip(g.xi.chunks_exact(nx))
            .zip(g.v.chunks_exact(k).zip(self.sv.chunks_exact_mut(nz)))
            .enumerate()
        {
            self.model
                .internal_dynamics(z, x, v, &self.vf, s)
                .map_err(|e| model_error(e, g.nodes[j], iteration))?;
        }
        for (si, seg) in g.segments.iter().enumerate() {
            let node = seg.first + seg.n;
            self.model
                .internal_dynamics(
                    &self.zeta[node * nz..(node + 1) * nz],
                    &g.xi_end[si * nx..(si + 1) * nx],
                    &g.v_end[si * k..(si + 1) * k],
                    &self.vf,
                    &mut self.s_end[si * nz..(si + 1) * nz],
                )
                .map_err(|e| model_error(e, seg.t1, iteration))?;
        }
        Ok(())
    }

    /// The exact convolutions of (34) for piecewise-linear `psi`: `eta_s` forward from
    /// `-A_s^-1 psi_s(T0)`, `eta_u` backward from `-A_u^-1 psi_u(T1)`, in place (each sweep reads
    /// the old value at a node just before overwriting it; the old value at a segment boundary,
    /// needed once more from the other side, is kept aside). The backward sweep also forms
    /// `zeta = P eta`, measures the change and stores it.
    fn sweep<const NZ: usize, const NS: usize, const CAP: usize>(
        &mut self,
    ) -> (f64, (f64, f64), bool) {
        let (nz, ns) = (dim::<NZ>(self.nz), dim::<NS>(self.ns));
        let nu = nz - ns;
        let g = self.grid;
        let m = self.mats;
        let nseg = g.segments.len();
        let total = g.nodes.len() - 1;
        let (p, p_inv) = (&m.p[..nz * nz], &m.p_inv[..nz * nz]);
        let (a_s, a_u) = (&m.a_s[..ns * ns], &m.a_u[..nu * nu]);
        let (sv, s_end) = (&self.sv[..], &self.s_end[..]);
        let eta = &mut self.eta[..];
        // Carried values live in local arrays (registers once the loops unroll): reading them
        // back from memory right after storing them would stall on store forwarding.
        let mut cur = [0.0f64; CAP];
        let (mut now, mut next, mut kept) = ([0.0f64; CAP], [0.0f64; CAP], [0.0f64; CAP]);
        if ns > 0 {
            psi_rows::<NZ>(p_inv, a_s, 0, ns, nz, &sv[..nz], &eta[..ns], &mut now);
            for i in 0..ns {
                cur[i] = (0..ns).map(|j| m.bs[i * ns + j] * now[j]).sum();
            }
            eta[..ns].copy_from_slice(&cur[..ns]);
            for (si, seg) in g.segments.iter().enumerate() {
                let c = &g.coefs[si];
                let (es, c0, c1) = (&c.es[..ns * ns], &c.cs0[..ns * ns], &c.cs1[..ns * ns]);
                let (f, end) = (seg.first, seg.first + seg.n);
                if si > 0 {
                    psi_rows::<NZ>(p_inv, a_s, 0, ns, nz, &sv[f * nz..], &kept, &mut now);
                }
                for j in f..end {
                    let old_next = &eta[(j + 1) * nz..(j + 1) * nz + ns];
                    if j + 1 == end {
                        psi_rows::<NZ>(p_inv, a_s, 0, ns, nz, &s_end[si * nz..], old_next, &mut next);
                        kept[..ns].copy_from_slice(old_next);
                    } else {
                        psi_rows::<NZ>(p_inv, a_s, 0, ns, nz, &sv[(j + 1) * nz..], old_next, &mut next);
                    }
                    let mut new = [0.0f64; CAP];
                    for i in 0..ns {
                        let mut acc = 0.0;
                        for l in 0..ns {
                            acc += es[i * ns + l] * cur[l]
                                + c0[i * ns + l] * now[l]
                                + c1[i * ns + l] * next[l];
                        }
                        new[i] = acc;
                    }
                    cur[..ns].copy_from_slice(&new[..ns]);
                    now[..ns].copy_from_slice(&next[..ns]);
                    eta[(j + 1) * nz..(j + 1) * nz + ns].copy_from_slice(&cur[..ns]);
                }
            }
        }

        let mut acc = Change {
            change: 0.0,
            biggest: 0.0,
            at: 0,
            finite: true,
        };
        let zeta = &mut self.zeta[..];
        let last = nseg - 1;
        kept[..nu].copy_from_slice(&eta[total * nz + ns..(total + 1) * nz]);
        psi_rows::<NZ>(p_inv, a_u, ns, nu, nz, &s_end[last * nz..], &kept, &mut next);
        for i in 0..nu {
            cur[i] = (0..nu).map(|j| m.bu[i * nu + j] * next[j]).sum();
        }
        eta[total * nz + ns..(total + 1) * nz].copy_from_slice(&cur[..nu]);
        store::<NZ>(p, nz, total, &eta[total * nz..], zeta, &mut acc);
        for (si, seg) in g.segments.iter().enumerate().rev() {
            let c = &g.coefs[si];
            let (eu, d0, d1) = (&c.eu[..nu * nu], &c.du0[..nu * nu], &c.du1[..nu * nu]);
            let (f, end) = (seg.first, seg.first + seg.n);
            psi_rows::<NZ>(p_inv, a_u, ns, nu, nz, &s_end[si * nz..], &kept, &mut next);
            for j in (f..end).rev() {
                let e = &mut eta[j * nz..(j + 1) * nz];
                psi_rows::<NZ>(p_inv, a_u, ns, nu, nz, &sv[j * nz..], &e[ns..], &mut now);
                if j == f {
                    kept[..nu].copy_from_slice(&e[ns..]);
                }
                let mut new = [0.0f64; CAP];
                for i in 0..nu {
                    let mut acc = 0.0;
                    for l in 0..nu {
                        acc += eu[i * nu + l] * cur[l]
                            - d0[i * nu + l] * now[l]
                            - d1[i * nu + l] * next[l];
                    }
                    new[i] = acc;
                }
                cur[..nu].copy_from_slice(&new[..nu]);
                next[..nu].copy_from_slice(&now[..nu]);
                e[ns..].copy_from_slice(&cur[..nu]);
                store::<NZ>(p, nz, j, e, zeta, &mut acc);
            }
        }
        (acc.change, (acc.biggest, g.nodes[acc.at]), acc.finite)
    }
}

/// A model failure as an inversion error: leaving the domain is its own variant.
pub(crate) fn model_error(e: EvalError, t: f64, iteration: usize) -> InversionError {
    match e {
        EvalError::OutOfDomain { constraint } => InversionError::OutOfDomain {
            t,
            iteration,
            constraint,
        },
        source => InversionError::Model {
            t,
            iteration,
            source,
        },
    }
}
