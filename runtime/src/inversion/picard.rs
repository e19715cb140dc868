//! The Picard-like iteration (33)-(34) on one grid: model evaluations, the two exact convolution
//! sweeps, and the convergence control.

use super::grid::{Grid, col_major};
use super::par::for_chunks;
use super::split::HyperbolicSplit;
use super::{InversionError, InversionSettings, Layout, MAX_STATE};
use crate::model::{EvalError, MechanicalModel};

/// The constant matrices of the iteration, column-major.
pub(crate) struct Matrices {
    p: Vec<f64>,
    p_inv: Vec<f64>,
    /// `A_eta P^-1`, so that `psi = P^-1 s - (A_eta P^-1) zeta` (30) without forming `eta`.
    q: Vec<f64>,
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
                .map(|m| col_major(&(-m)))
                .ok_or(InversionError::Split { reason })
        };
        Ok(Matrices {
            p: col_major(&split.p),
            p_inv: col_major(&split.p_inv),
            q: col_major(&(split.a_eta() * &split.p_inv)),
            bs: neg_inv(&split.a_s, "A_s is singular")?,
            bu: neg_inv(&split.a_u, "A_u is singular")?,
            nz: split.p.nrows(),
            ns: split.stable_dim(),
        })
    }
}

/// `y += A x` for a column-major `A` of `y.len()` rows: a sum of scaled columns, which the
/// compiler vectorizes once the sizes are constants.
#[inline(always)]
fn gemv(a: &[f64], x: &[f64], y: &mut [f64]) {
    let rows = y.len();
    for (col, &xl) in a.chunks_exact(rows.max(1)).zip(x) {
        for (yi, ai) in y.iter_mut().zip(col) {
            *yi += ai * xl;
        }
    }
}

/// The iterate on one grid (whose records hold `zeta` and `s`); `psi_u_end` the left-limit
/// `psi_u` at each segment's end, between the sweeps.
pub(crate) struct Work<'a, M: ?Sized> {
    model: &'a M,
    grid: &'a mut Grid,
    mats: &'a Matrices,
    nz: usize,
    ns: usize,
    threads: usize,
    vf: Vec<f64>,
    psi_u_end: Vec<f64>,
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

/// `zeta_j = P eta_j`, stored in `z`, with the change from the previous `zeta_j`.
#[inline(always)]
fn store<const NZ: usize, const CAP: usize>(
    p: &[f64],
    nz: usize,
    j: usize,
    eta_j: &[f64],
    z: &mut [f64],
    acc: &mut Change,
) {
    let nz = dim::<NZ>(nz);
    let mut new = [0.0f64; CAP];
    gemv(&p[..nz * nz], &eta_j[..nz], &mut new[..nz]);
    let z = &mut z[..nz];
    let mut big = 0.0f64;
    let mut change = acc.change;
    let mut finite = true;
    for (zi, &ni) in z.iter_mut().zip(&new[..nz]) {
        // Plain comparisons (not `f64::max`, whose NaN handling is slow); NaN is caught by
        // `finite`.
        let d = (ni - *zi).abs();
        if d > change {
            change = d;
        }
        if ni.abs() > big {
            big = ni.abs();
        }
        finite &= ni.is_finite();
        *zi = ni;
    }
    acc.change = change;
    acc.finite &= finite;
    if big > acc.biggest {
        acc.biggest = big;
        acc.at = j;
    }
}

/// `psi = P^-1 s - (A_eta P^-1) zeta` (30) at one node, into `out`.
#[inline(always)]
fn psi_into<const NZ: usize, const CAP: usize>(
    p_inv: &[f64],
    q: &[f64],
    nz: usize,
    s: &[f64],
    z: &[f64],
    out: &mut [f64; CAP],
) {
    let nz = dim::<NZ>(nz);
    *out = [0.0; CAP];
    gemv(&p_inv[..nz * nz], &s[..nz], &mut out[..nz]);
    let mut lin = [0.0f64; CAP];
    gemv(&q[..nz * nz], &z[..nz], &mut lin[..nz]);
    for (o, l) in out[..nz].iter_mut().zip(&lin[..nz]) {
        *o -= l;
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
    /// The iteration on `grid`, starting from the `zeta` in its records (0 when fresh: the
    /// `eta_0 = 0` of Section 2.4).
    pub fn new(
        model: &'a M,
        grid: &'a mut Grid,
        mats: &'a Matrices,
        layout: &Layout,
        threads: usize,
    ) -> Self {
        let nz = mats.nz;
        let nseg = grid.segments.len();
        Work {
            model,
            grid,
            mats,
            nz,
            ns: mats.ns,
            threads,
            vf: vec![0.0; layout.n],
            psi_u_end: vec![0.0; nseg * (nz - mats.ns)],
        }
    }

    /// Iterates until the estimated distance from the fixed point is below `tolerance` (or a
    /// typed failure). `first` numbers the first iteration; `prior_rate` is a contraction rate
    /// observed on a coarser grid.
    pub fn converge(
        &mut self,
        settings: &InversionSettings,
        tolerance: f64,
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
            let mut rates: Vec<f64> = history
                .windows(2)
                .rev()
                .take(2)
                .map(|w| w[1] / w[0])
                .collect();
            while rates.len() < 2 && prior_rate.is_some() {
                rates.extend(prior_rate);
            }
            let rate = match rates[..] {
                [r1, r0, ..] if r1 < 0.5 && r0 < 0.5 => Some(r1.max(r0)),
                _ => None,
            };
            let estimate = rate.map_or(change, |r| (change * r / (1.0 - r)).min(change));
            if estimate <= tolerance {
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

    /// `s` at the final iterate (the node derivatives of the Hermite interpolant); with
    /// `layout`, also checks `in_domain` on `q` built from `xi_d` and `zeta_d` at every node.
    pub fn finish(
        mut self,
        iteration: usize,
        domain: Option<&Layout>,
    ) -> Result<(), InversionError> {
        self.evaluate(iteration, domain)
    }

    /// One Picard iteration (34): `s` at the current iterate, then the two sweeps, which form
    /// `psi` on the fly and the new `zeta`. Returns the sup-norm change, the largest `|zeta|` and
    /// where, and whether everything stayed finite.
    fn iterate(&mut self, iteration: usize) -> Result<(f64, (f64, f64), bool), InversionError> {
        self.evaluate(iteration, None)?;
        Ok(specialized!(self, sweep()))
    }

    /// `s(zeta, xi_d, v_ff)` on every node (right limits) and every segment end (left limits):
    /// one model evaluation per node, in a pass of its own so that reading `s` back never waits
    /// on the model's stores.
    fn evaluate(
        &mut self,
        iteration: usize,
        domain: Option<&Layout>,
    ) -> Result<(), InversionError> {
        let g = &mut *self.grid;
        let f = g.f;
        let nz = f.nz;
        let nn = g.len();
        let (model, vf) = (self.model, &self.vf[..]);
        let (rec, zs) = g.nodes.split_mut();
        let results = for_chunks(self.threads, nn, zs, 2 * nz, |range, zs| {
            let mut q = vec![0.0; domain.map_or(0, |l| l.n)];
            let recs = &rec[range.start * f.len..range.end * f.len];
            for (r, zs) in recs.chunks_exact(f.len).zip(zs.chunks_exact_mut(2 * nz)) {
                let (z, s) = zs.split_at_mut(nz);
                let t = r[0];
                let (x, v) = r[f.yd..].split_at(f.nx);
                model
                    .internal_dynamics(z, x, v, vf, s)
                    .map_err(|e| model_error(e, t, iteration))?;
                if let Some(layout) = domain {
                    for (a, &c) in layout.actuated.iter().enumerate() {
                        q[c] = x[2 * a];
                    }
                    for (b, &c) in layout.unactuated.iter().enumerate() {
                        q[c] = z[2 * b];
                    }
                    if !model.in_domain(&q) {
                        return Err(InversionError::OutOfDomain {
                            t,
                            iteration,
                            constraint: model.info().domain.first().copied().unwrap_or("in_domain"),
                        });
                    }
                }
            }
            Ok(())
        });
        results
            .into_iter()
            .collect::<Result<(), InversionError>>()?;
        let st = f.nx + f.k;
        for (si, (seg, s)) in g
            .segments
            .iter()
            .zip(g.s_end.chunks_exact_mut(nz))
            .enumerate()
        {
            let node = seg.first + seg.n;
            let (x, v) = g.yd_end[si * st..(si + 1) * st].split_at(f.nx);
            self.model
                .internal_dynamics(
                    &g.nodes.zs()[2 * nz * node..2 * nz * node + nz],
                    x,
                    v,
                    &self.vf,
                    s,
                )
                .map_err(|e| model_error(e, seg.t1, iteration))?;
        }
        Ok(())
    }

    /// The exact convolutions of (34) for piecewise-linear `psi`: `eta_s` forward from
    /// `-A_s^-1 psi_s(T0)`, `eta_u` backward from `-A_u^-1 psi_u(T1)`.
    ///
    /// `eta` is not kept: the old `eta = P^-1 zeta` enters `psi` through `A_eta P^-1 zeta`. The
    /// forward sweep reads `s` from each record and overwrites it with `(eta_s new, psi_u)`; the
    /// backward sweep reads those, forms `zeta = P eta` and stores it, measuring the change. At
    /// segment ends the left-limit `psi_u` goes to a small array of its own.
    fn sweep<const NZ: usize, const NS: usize, const CAP: usize>(
        &mut self,
    ) -> (f64, (f64, f64), bool) {
        let (nz, ns) = (dim::<NZ>(self.nz), dim::<NS>(self.ns));
        let nu = nz - ns;
        let g = &mut *self.grid;
        let m = self.mats;
        // In `[zeta, s]` records: `zeta` first, then `s` (offsets constant once specialized).
        let (fl, oz, os) = (2 * nz, 0, nz);
        let nseg = g.segments.len();
        let total = g.len() - 1;
        let (p, p_inv, q) = (&m.p[..nz * nz], &m.p_inv[..nz * nz], &m.q[..nz * nz]);
        let psi = |s: &[f64], z: &[f64], out: &mut [f64; CAP]| {
            psi_into::<NZ, CAP>(p_inv, q, nz, s, z, out)
        };
        let (segments, coefs, s_end, rec) = (&g.segments, &g.coefs, &g.s_end, g.nodes.zs_mut());
        let psi_u_end = &mut self.psi_u_end[..];
        // Carried values live in local arrays (registers once the loops unroll): reading them
        // back from memory right after storing them would stall on store forwarding.
        let mut cur = [0.0f64; CAP];
        let (mut now, mut next, mut right) = ([0.0f64; CAP], [0.0f64; CAP], [0.0f64; CAP]);
        psi(&rec[os..], &rec[oz..], &mut now);
        gemv(&m.bs[..ns * ns], &now[..ns], &mut cur[..ns]);
        rec[os..os + ns].copy_from_slice(&cur[..ns]);
        rec[os + ns..os + nz].copy_from_slice(&now[ns..nz]);
        for (si, seg) in segments.iter().enumerate() {
            let c = &coefs[si];
            let (es, c0, c1) = (&c.es[..ns * ns], &c.cs0[..ns * ns], &c.cs1[..ns * ns]);
            let (first, end) = (seg.first, seg.first + seg.n);
            // The records of nodes first + 1 ..= end, one chunk each (constant-length slices,
            // so that the offsets into them need no checks).
            let recs = rec[(first + 1) * fl..(end + 1) * fl].chunks_exact_mut(fl);
            for (idx, r) in recs.enumerate() {
                let at_end = idx + 1 == seg.n;
                let (zr, sr) = r.split_at_mut(os);
                if at_end {
                    // Left limit for this segment, right limit for the next.
                    psi(&s_end[si * nz..], zr, &mut next);
                    psi_u_end[si * nu..(si + 1) * nu].copy_from_slice(&next[ns..nz]);
                    psi(sr, zr, &mut right);
                } else {
                    psi(sr, zr, &mut next);
                }
                let mut new = [0.0f64; CAP];
                gemv(es, &cur[..ns], &mut new[..ns]);
                gemv(c0, &now[..ns], &mut new[..ns]);
                gemv(c1, &next[..ns], &mut new[..ns]);
                cur = new;
                now = if at_end { right } else { next };
                sr[..ns].copy_from_slice(&cur[..ns]);
                sr[ns..nz].copy_from_slice(&now[ns..nz]);
            }
        }

        let mut acc = Change {
            change: 0.0,
            biggest: 0.0,
            at: 0,
            finite: true,
        };
        let last = nseg - 1;
        let mut eta_j = [0.0f64; CAP];
        next[..nu].copy_from_slice(&psi_u_end[last * nu..(last + 1) * nu]);
        cur = [0.0; CAP];
        gemv(&m.bu[..nu * nu], &next[..nu], &mut cur[..nu]);
        let b = total * fl;
        eta_j[..ns].copy_from_slice(&rec[b + os..b + os + ns]);
        eta_j[ns..nz].copy_from_slice(&cur[..nu]);
        store::<NZ, CAP>(p, nz, total, &eta_j, &mut rec[b + oz..], &mut acc);
        for (si, seg) in segments.iter().enumerate().rev() {
            let c = &coefs[si];
            let (eu, d0, d1) = (&c.eu[..nu * nu], &c.du0[..nu * nu], &c.du1[..nu * nu]);
            let (first, end) = (seg.first, seg.first + seg.n);
            next[..nu].copy_from_slice(&psi_u_end[si * nu..(si + 1) * nu]);
            let recs = rec[first * fl..end * fl].chunks_exact_mut(fl);
            for (idx, r) in recs.enumerate().rev() {
                let (zr, sr) = r.split_at_mut(os);
                now[..nu].copy_from_slice(&sr[ns..nz]);
                let mut new = [0.0f64; CAP];
                gemv(eu, &cur[..nu], &mut new[..nu]);
                gemv(d0, &now[..nu], &mut new[..nu]);
                gemv(d1, &next[..nu], &mut new[..nu]);
                cur = new;
                next = now;
                eta_j[..ns].copy_from_slice(&sr[..ns]);
                eta_j[ns..nz].copy_from_slice(&cur[..nu]);
                store::<NZ, CAP>(p, nz, first + idx, &eta_j, zr, &mut acc);
            }
        }
        let at = g.t(acc.at);
        (acc.change, (acc.biggest, at), acc.finite)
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
