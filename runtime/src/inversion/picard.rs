//! The Picard-like iteration (33)-(34) on one grid: model evaluations, the two exact convolution
//! sweeps, and the convergence control.

use super::grid::{Grid, col_major, eval_record};
use super::par::{self, for_chunks};
use super::residual;
use super::split::HyperbolicSplit;
use super::{InversionError, InversionSettings, Layout, MAX_STATE};
use crate::model::{EvalError, MechanicalModel};
use crate::trajectory::Trajectory;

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
    /// The split's block structure, when the unactuated coordinates decouple at the equilibrium.
    decoupled: Option<Decoupled>,
}

/// The split of a model whose unactuated coordinates decouple at the equilibrium (the spherical
/// pendulum's X and Y; trivially, any model with one): component `c` of `U = nz / 2` is `zeta`
/// entries `2c, 2c + 1` and `eta` entries `c` (stable) and `U + c` (unstable), and `P`,
/// `P^-1`, `A_eta P^-1`, `A_s` and `A_u` have no entries outside the components. The dense
/// kernels then spend half their arithmetic on exact zeros; the decoupled sweep leaves those
/// terms out, and keeps the dense sums' order otherwise: a zero term adds an exact zero, so the
/// results are the same (up to the sign of an exact zero).
struct Decoupled {
    /// Per component: the `P^-1` (`pi`) and `A_eta P^-1` (`q`) entries of its stable (`s`) and
    /// unstable (`u`) rows at its first (`0`) and second (`1`) `zeta` column.
    pis0: Vec<f64>,
    pis1: Vec<f64>,
    qs0: Vec<f64>,
    qs1: Vec<f64>,
    piu0: Vec<f64>,
    piu1: Vec<f64>,
    qu0: Vec<f64>,
    qu1: Vec<f64>,
    /// The `P` entries of its first and second `zeta` rows at its stable and unstable column.
    p0s: Vec<f64>,
    p0u: Vec<f64>,
    p1s: Vec<f64>,
    p1u: Vec<f64>,
    /// The diagonals of `-A_s^-1` and `-A_u^-1`.
    bs: Vec<f64>,
    bu: Vec<f64>,
}

impl Decoupled {
    /// The structure of `m`, if it has it.
    fn of(m: &Matrices) -> Option<Decoupled> {
        let (nz, u) = (m.nz, m.ns);
        if nz != 2 * u || u == 0 {
            return None;
        }
        // Column-major entries; `eta` index `l` belongs to component `l % u`, `zeta` index `i`
        // to `i / 2`.
        let pz = |i: usize, l: usize| m.p[l * nz + i];
        let inv = |a: &[f64], l: usize, i: usize| a[i * nz + l];
        for i in 0..nz {
            for l in 0..nz {
                let inside = l % u == i / 2;
                if !inside
                    && (pz(i, l) != 0.0 || inv(&m.p_inv, l, i) != 0.0 || inv(&m.q, l, i) != 0.0)
                {
                    return None;
                }
            }
        }
        if !diagonal(&m.bs, u) || !diagonal(&m.bu, u) {
            return None;
        }
        let per = |f: &dyn Fn(usize) -> f64| (0..u).map(f).collect::<Vec<f64>>();
        Some(Decoupled {
            pis0: per(&|c| inv(&m.p_inv, c, 2 * c)),
            pis1: per(&|c| inv(&m.p_inv, c, 2 * c + 1)),
            qs0: per(&|c| inv(&m.q, c, 2 * c)),
            qs1: per(&|c| inv(&m.q, c, 2 * c + 1)),
            piu0: per(&|c| inv(&m.p_inv, u + c, 2 * c)),
            piu1: per(&|c| inv(&m.p_inv, u + c, 2 * c + 1)),
            qu0: per(&|c| inv(&m.q, u + c, 2 * c)),
            qu1: per(&|c| inv(&m.q, u + c, 2 * c + 1)),
            p0s: per(&|c| pz(2 * c, c)),
            p0u: per(&|c| pz(2 * c, u + c)),
            p1s: per(&|c| pz(2 * c + 1, c)),
            p1u: per(&|c| pz(2 * c + 1, u + c)),
            bs: per(&|c| m.bs[c * u + c]),
            bu: per(&|c| m.bu[c * u + c]),
        })
    }
}

/// Whether the column-major `n x n` matrix `a` is diagonal.
fn diagonal(a: &[f64], n: usize) -> bool {
    (0..n).all(|j| (0..n).all(|i| i == j || a[j * n + i] == 0.0))
}

/// The diagonal of the column-major `U x U` matrix `a`.
#[inline(always)]
fn diag<const U: usize>(a: &[f64]) -> [f64; U] {
    std::array::from_fn(|c| a[c * U + c])
}

/// The first `U` entries of `a`.
#[inline(always)]
fn first<const U: usize>(a: &[f64]) -> [f64; U] {
    std::array::from_fn(|c| a[c])
}

impl Matrices {
    pub fn new(split: &HyperbolicSplit) -> Result<Matrices, InversionError> {
        let neg_inv = |a: &nalgebra::DMatrix<f64>, reason| {
            a.clone()
                .try_inverse()
                .map(|m| col_major(&(-m)))
                .ok_or(InversionError::Split { reason })
        };
        let mut m = Matrices {
            p: col_major(&split.p),
            p_inv: col_major(&split.p_inv),
            q: col_major(&(split.a_eta() * &split.p_inv)),
            bs: neg_inv(&split.a_s, "A_s is singular")?,
            bu: neg_inv(&split.a_u, "A_u is singular")?,
            nz: split.p.nrows(),
            ns: split.stable_dim(),
            decoupled: None,
        };
        m.decoupled = Decoupled::of(&m);
        Ok(m)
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

/// Where the iteration on a grid starts.
#[derive(Clone, Copy)]
pub(crate) enum Start<'c> {
    /// `zeta = 0`: the `eta_0 = 0` of Section 2.4.
    Zero,
    /// The Hermite interpolant of a coarser grid's solution (same segment marks), with its
    /// node derivatives in place.
    Resample(&'c Grid),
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
    /// Whether the records' `s` is at their `zeta` already (the first iteration's evaluation,
    /// done while the records were set up).
    evaluated: bool,
    /// Whether the decoupled sweep applies: the matrices and every segment's coefficients have
    /// the structure.
    decoupled: bool,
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
    accumulate(&new[..nz], j, z, acc);
}

/// Stores the new `zeta_j` (`new`) in `z`, with the change from the previous `zeta_j`.
#[inline(always)]
fn accumulate(new: &[f64], j: usize, z: &mut [f64], acc: &mut Change) {
    let nz = new.len();
    let z = &mut z[..nz];
    let mut big = 0.0f64;
    let mut change = acc.change;
    let mut finite = true;
    for (zi, &ni) in z.iter_mut().zip(new) {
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
    /// The iteration on `grid` (whose `[zeta, s]` records are not there yet), from `start`;
    /// `iteration` numbers the first iteration, whose model evaluations (and so failures) on one
    /// thread happen here: each node's `zeta` is set and `s` evaluated at it in one pass, rather
    /// than in a resampling pass and an evaluation pass; with more threads, the same in blocks
    /// split between the threads ([`Grid::resample_and_evaluate`]). The results are the same.
    pub fn new(
        model: &'a M,
        grid: &'a mut Grid,
        mats: &'a Matrices,
        layout: &Layout,
        threads: usize,
        start: Start<'_>,
        iteration: usize,
    ) -> Result<Self, InversionError> {
        let nz = mats.nz;
        let nseg = grid.segments.len();
        let vf = vec![0.0; layout.n];
        grid.nodes.begin_zs();
        let coarse = match start {
            Start::Resample(coarse) => Some(coarse),
            Start::Zero => None,
        };
        let eval = (model, &vf[..], iteration);
        // A grid too small to split runs the single-thread passes, whatever `threads` says.
        let threads = par::threads_for(threads, grid.len());
        if threads <= 1 {
            match nz {
                2 => grid.push_evaluated::<2, 4, M>(coarse, eval),
                4 => grid.push_evaluated::<4, 8, M>(coarse, eval),
                6 => grid.push_evaluated::<6, 12, M>(coarse, eval),
                _ => grid.push_evaluated::<0, { 2 * MAX_STATE }, M>(coarse, eval),
            }?;
        } else {
            // Zeros, for the threads to write in place (`zeta = 0` without a coarse grid).
            let full = grid.nodes.buf().len() + grid.len() * 2 * nz;
            grid.nodes.buf().resize(full, 0.0);
            grid.resample_and_evaluate(coarse, eval, threads)?;
        }
        grid.evaluate_ends(model, &vf, iteration)?;
        debug_assert!(grid.nodes.complete());
        let decoupled = mats.decoupled.is_some()
            && grid.coefs.iter().all(|c| {
                [&c.es, &c.cs0, &c.cs1, &c.eu, &c.du0, &c.du1]
                    .iter()
                    .all(|a| diagonal(a, mats.ns))
            });
        Ok(Work {
            model,
            grid,
            mats,
            nz,
            ns: mats.ns,
            threads,
            // The first iteration's evaluation is done.
            evaluated: true,
            decoupled,
            vf,
            psi_u_end: vec![0.0; nseg * (nz - mats.ns)],
        })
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

    /// `s` at the final iterate (the node derivatives of the Hermite interpolant); with `check`,
    /// also the largest midpoint residual and where ([`residual`]). Leaving the model's domain
    /// is caught by the model's evaluations themselves (the contract of
    /// [`MechanicalModel::internal_dynamics`]): no pass of its own checks it.
    pub fn finish(
        mut self,
        iteration: usize,
        check: Option<(&Trajectory, &Layout)>,
    ) -> Result<Option<(f64, f64)>, InversionError> {
        let Some((trajectory, layout)) = check else {
            self.evaluate(iteration)?;
            return Ok(None);
        };
        let (model, threads) = (self.model, self.threads);
        residual::evaluate_and_check(
            model, self.grid, trajectory, layout, &self.vf, iteration, threads,
        )
        .map(Some)
    }

    /// One Picard iteration (34): `s` at the current iterate, then the two sweeps, which form
    /// `psi` on the fly and the new `zeta`. Returns the sup-norm change, the largest `|zeta|` and
    /// where, and whether everything stayed finite.
    fn iterate(&mut self, iteration: usize) -> Result<(f64, (f64, f64), bool), InversionError> {
        if !std::mem::take(&mut self.evaluated) {
            self.evaluate(iteration)?;
        }
        Ok(match (self.decoupled, self.nz) {
            (true, 2) => self.sweep_decoupled::<1>(),
            (true, 4) => self.sweep_decoupled::<2>(),
            (true, 6) => self.sweep_decoupled::<3>(),
            _ => specialized!(self, sweep()),
        })
    }

    /// `s(zeta, xi_d, v_ff)` on every node (right limits) and every segment end (left limits):
    /// one model evaluation per node, in a pass of its own so that reading `s` back never waits
    /// on the model's stores.
    fn evaluate(&mut self, iteration: usize) -> Result<(), InversionError> {
        let g = &mut *self.grid;
        let f = g.f;
        let nz = f.nz;
        let nn = g.len();
        let (model, vf) = (self.model, &self.vf[..]);
        let (rec, zs) = g.nodes.split_mut();
        let results = for_chunks(self.threads, nn, zs, 2 * nz, |range, zs| {
            let recs = &rec[range.start * f.len..range.end * f.len];
            for (r, zs) in recs.chunks_exact(f.len).zip(zs.chunks_exact_mut(2 * nz)) {
                eval_record(model, f, vf, r, zs, iteration)?;
            }
            Ok(())
        });
        results
            .into_iter()
            .collect::<Result<(), InversionError>>()?;
        self.evaluate_ends(iteration)
    }

    /// `s` at every segment end (left limits), after every node's `zeta` is set.
    fn evaluate_ends(&mut self, iteration: usize) -> Result<(), InversionError> {
        self.grid.evaluate_ends(self.model, &self.vf, iteration)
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

    /// [`sweep`](Self::sweep) for a decoupled split ([`Decoupled`]) of `U` components, all
    /// its arithmetic per component (a vector of `U` lanes), without the zero blocks.
    fn sweep_decoupled<const U: usize>(&mut self) -> (f64, (f64, f64), bool) {
        let nz = 2 * U;
        let d = self
            .mats
            .decoupled
            .as_ref()
            .unwrap_or_else(|| unreachable!("checked by the caller"));
        let (pis0, pis1, qs0, qs1) = (
            first::<U>(&d.pis0),
            first::<U>(&d.pis1),
            first::<U>(&d.qs0),
            first::<U>(&d.qs1),
        );
        let (piu0, piu1, qu0, qu1) = (
            first::<U>(&d.piu0),
            first::<U>(&d.piu1),
            first::<U>(&d.qu0),
            first::<U>(&d.qu1),
        );
        let (p0s, p0u, p1s, p1u) = (
            first::<U>(&d.p0s),
            first::<U>(&d.p0u),
            first::<U>(&d.p1s),
            first::<U>(&d.p1u),
        );
        let (bs, bu): ([f64; U], [f64; U]) = (first::<U>(&d.bs), first::<U>(&d.bu));
        // `psi` (30) at a node, stable and unstable parts: the dense sums' nonzero terms in their
        // order, from the same `+0` start.
        let psi = |s: &[f64], z: &[f64]| {
            let (s, z) = (&s[..nz], &z[..nz]);
            let (mut ps, mut pu) = ([0.0f64; U], [0.0f64; U]);
            for c in 0..U {
                let (s0, s1, z0, z1) = (s[2 * c], s[2 * c + 1], z[2 * c], z[2 * c + 1]);
                ps[c] = ((0.0 + pis0[c] * s0) + pis1[c] * s1) - ((0.0 + qs0[c] * z0) + qs1[c] * z1);
                pu[c] = ((0.0 + piu0[c] * s0) + piu1[c] * s1) - ((0.0 + qu0[c] * z0) + qu1[c] * z1);
            }
            (ps, pu)
        };
        let g = &mut *self.grid;
        let (fl, os) = (2 * nz, nz);
        let nseg = g.segments.len();
        let total = g.len() - 1;
        let (segments, coefs, s_end, rec) = (&g.segments, &g.coefs, &g.s_end, g.nodes.zs_mut());
        let psi_u_end = &mut self.psi_u_end[..];
        let (mut now_s, mut now_u) = psi(&rec[os..], &rec[..]);
        let mut cur: [f64; U] = std::array::from_fn(|c| 0.0 + bs[c] * now_s[c]);
        rec[os..os + U].copy_from_slice(&cur);
        rec[os + U..os + nz].copy_from_slice(&now_u);
        for (si, seg) in segments.iter().enumerate() {
            let c = &coefs[si];
            let (es, c0, c1): ([f64; U], [f64; U], [f64; U]) =
                (diag(&c.es), diag(&c.cs0), diag(&c.cs1));
            let (first, end) = (seg.first, seg.first + seg.n);
            let recs = rec[(first + 1) * fl..(end + 1) * fl].chunks_exact_mut(fl);
            for (idx, r) in recs.enumerate() {
                let at_end = idx + 1 == seg.n;
                let (zr, sr) = r.split_at_mut(os);
                let (next_s, next) = if at_end {
                    // Left limit for this segment, right limit for the next.
                    let (left_s, left_u) = psi(&s_end[si * nz..], zr);
                    psi_u_end[si * U..(si + 1) * U].copy_from_slice(&left_u);
                    (left_s, psi(sr, zr))
                } else {
                    let next = psi(sr, zr);
                    (next.0, next)
                };
                cur = std::array::from_fn(|k| {
                    ((0.0 + es[k] * cur[k]) + c0[k] * now_s[k]) + c1[k] * next_s[k]
                });
                (now_s, now_u) = next;
                sr[..U].copy_from_slice(&cur);
                sr[U..nz].copy_from_slice(&now_u);
            }
        }

        let mut acc = Change {
            change: 0.0,
            biggest: 0.0,
            at: 0,
            finite: true,
        };
        // `zeta = P eta` per component, the dense sum's order (stable column first); room for
        // the largest `U` specialized (3).
        let zeta = |eta_s: &[f64; U], eta_u: &[f64; U]| -> [f64; 6] {
            let mut z = [0.0f64; 6];
            for c in 0..U {
                z[2 * c] = (0.0 + p0s[c] * eta_s[c]) + p0u[c] * eta_u[c];
                z[2 * c + 1] = (0.0 + p1s[c] * eta_s[c]) + p1u[c] * eta_u[c];
            }
            z
        };
        let last = nseg - 1;
        let mut next_u: [f64; U] = first::<U>(&psi_u_end[last * U..]);
        cur = std::array::from_fn(|c| 0.0 + bu[c] * next_u[c]);
        let b = total * fl;
        let new = zeta(&first::<U>(&rec[b + os..]), &cur);
        accumulate(&new[..nz], total, &mut rec[b..b + nz], &mut acc);
        for (si, seg) in segments.iter().enumerate().rev() {
            let c = &coefs[si];
            let (eu, d0, d1): ([f64; U], [f64; U], [f64; U]) =
                (diag(&c.eu), diag(&c.du0), diag(&c.du1));
            let (first_node, end) = (seg.first, seg.first + seg.n);
            next_u = first::<U>(&psi_u_end[si * U..]);
            let recs = rec[first_node * fl..end * fl].chunks_exact_mut(fl);
            for (idx, r) in recs.enumerate().rev() {
                let (zr, sr) = r.split_at_mut(os);
                let now_u: [f64; U] = first::<U>(&sr[U..]);
                cur = std::array::from_fn(|k| {
                    ((0.0 + eu[k] * cur[k]) + d0[k] * now_u[k]) + d1[k] * next_u[k]
                });
                next_u = now_u;
                let new = zeta(&first::<U>(sr), &cur);
                accumulate(&new[..nz], first_node + idx, zr, &mut acc);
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
