//! Minimum-snap profiles through waypoints: the "combination of splines" the paper suggests in
//! Section 5.2 for transitions that the feedforward can follow exactly.
//!
//! Each of the `K` intervals between waypoints carries one polynomial per output of degree `d >= 9`
//! in the local time `s = (t - t_k) / (t_(k+1) - t_k)`. The coefficients minimize the snap energy
//! `sum_i int (y_i'''')^2 dt` subject to: the waypoints, continuity of derivatives 1..4 at interior
//! waypoints, and rest (derivatives 1..4 zero) at the first and last waypoint; optionally the
//! achievability bound `|y_d''| <= r_v` of Section 4.3 at sample points. This is a convex QP,
//! solved by clarabel.
//!
//! Monomial coefficients make that QP far too ill-conditioned for an interior-point method (the
//! snap Gram matrix of `s^4 .. s^9` is Hilbert-like), so the QP variables of each piece are the
//! Taylor coefficients `p(0), .., p'''(0)` and the coefficients of `p''''` in the orthonormal
//! shifted Legendre basis of `[0, 1]`: the objective becomes a diagonal `sum h_k^-7 a^2`. The
//! solution is mapped back to monomials and its equality constraints are restored to rounding
//! error by a minimum-norm correction, since an interior-point solution satisfies them only to the
//! solver tolerance and the joins must be C^4 exactly (they are checked by
//! [`Trajectory::from_pieces`]).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::{Extension, MAX_ORDER, Piece, Trajectory, TrajectoryError, falling, finite};

/// How the acceleration bound measures `y_d''`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BoundNorm {
    /// `max_i |y_i''| <= r_v`, the infinity norm the paper uses for `||v_ff||_inf <= r_v`
    /// (Sections 2.1 and 4.3): linear constraints.
    #[default]
    Max,
    /// `sqrt(sum_i y_i''^2) <= r_v`: one second-order cone per sample point.
    Euclidean,
}

/// The achievability bound `|y_d''| <= r_v` of Section 4.3 (for the pendulum `v_ff = y_d''`),
/// imposed at `samples_per_piece` equally spaced points of every piece (ends included); between
/// samples it may be exceeded slightly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccelerationBound {
    /// The bound, in output units per s^2 (m/s^2 for the pendulum; ERRATA item 10).
    pub r_v: f64,
    /// How `y_d''` is measured.
    pub norm: BoundNorm,
    /// Sample points per piece (at least 2).
    pub samples_per_piece: usize,
}

impl AccelerationBound {
    /// The bound `max_i |y_i''| <= r_v` at 33 points per piece.
    pub fn max_norm(r_v: f64) -> AccelerationBound {
        AccelerationBound {
            r_v,
            norm: BoundNorm::Max,
            samples_per_piece: 33,
        }
    }
}

/// Options of [`Trajectory::minimum_snap`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MinimumSnap {
    /// Polynomial degree per piece, 9 ..= 13 (9 is the least that leaves freedom with C^4 joins
    /// and rest at both ends).
    pub degree: usize,
    /// The optional bound on the desired acceleration.
    pub acceleration_bound: Option<AccelerationBound>,
}

impl Default for MinimumSnap {
    fn default() -> Self {
        MinimumSnap {
            degree: 9,
            acceleration_bound: None,
        }
    }
}

/// A sparse row of the single-output constraint matrix: `(column, value)`.
type Row = Vec<(usize, f64)>;

/// Rows and right-hand sides of the equality constraints for one output, in time order (so that
/// `A A^T` is banded).
fn equality_rows(k_pieces: usize, d: usize, h: &[f64], w: &[f64]) -> (Vec<Row>, Vec<f64>) {
    let nc = d + 1;
    let deriv_at = |k: usize, s1: bool, r: usize, scale: f64| -> Row {
        (r..=d)
            .filter_map(|j| {
                // At s = 1 every power contributes, at s = 0 only s^r.
                let v = if s1 || j == r { falling(j, r) } else { 0.0 };
                (v != 0.0).then_some((k * nc + j, v * scale))
            })
            .collect()
    };
    let (mut rows, mut rhs) = (Vec::new(), Vec::new());
    for r in 1..=MAX_ORDER {
        rows.push(deriv_at(0, false, r, h[0].powi(-(r as i32))));
        rhs.push(0.0);
    }
    for k in 0..k_pieces {
        rows.push(deriv_at(k, false, 0, 1.0));
        rhs.push(w[k]);
        rows.push(deriv_at(k, true, 0, 1.0));
        rhs.push(w[k + 1]);
        for r in 1..=MAX_ORDER {
            let mut row = deriv_at(k, true, r, h[k].powi(-(r as i32)));
            if k + 1 < k_pieces {
                row.extend(
                    deriv_at(k + 1, false, r, h[k + 1].powi(-(r as i32)))
                        .into_iter()
                        .map(|(c, v)| (c, -v)),
                );
            }
            rows.push(row);
            rhs.push(0.0);
        }
    }
    (rows, rhs)
}

/// Cholesky factor of a symmetric positive definite band matrix (half-bandwidth `bw`), stored
/// row-wise as `l[i][j - (i - bw)]`. `None` if not positive definite.
struct Band {
    n: usize,
    bw: usize,
    l: Vec<f64>,
}

impl Band {
    fn at(&self, i: usize, j: usize) -> f64 {
        self.l[i * (self.bw + 1) + (j + self.bw - i)]
    }

    fn factor(n: usize, bw: usize, g: impl Fn(usize, usize) -> f64) -> Option<Band> {
        let mut b = Band {
            n,
            bw,
            l: vec![0.0; n * (bw + 1)],
        };
        for i in 0..n {
            let j0 = i.saturating_sub(bw);
            for j in j0..=i {
                let mut sum = g(i, j);
                for k in i.saturating_sub(bw).max(j.saturating_sub(bw))..j {
                    sum -= b.at(i, k) * b.at(j, k);
                }
                let v = if i == j {
                    if !(sum > 0.0) {
                        return None;
                    }
                    sum.sqrt()
                } else {
                    sum / b.at(j, j)
                };
                b.l[i * (bw + 1) + (j + bw - i)] = v;
            }
        }
        Some(b)
    }

    fn solve(&self, x: &mut [f64]) {
        let (n, bw) = (self.n, self.bw);
        for i in 0..n {
            let lo = i.saturating_sub(bw);
            let s: f64 = (lo..i).map(|k| self.at(i, k) * x[k]).sum();
            x[i] = (x[i] - s) / self.at(i, i);
        }
        for i in (0..n).rev() {
            let hi = (i + bw + 1).min(n);
            let s: f64 = (i + 1..hi).map(|k| self.at(k, i) * x[k]).sum();
            x[i] = (x[i] - s) / self.at(i, i);
        }
    }
}

/// `T` with `monomial coefficients = T (Taylor coefficients, Legendre snap coefficients)` for
/// one piece of degree `d`, row-major `(d + 1) x (d + 1)`.
fn basis_change(d: usize) -> Vec<f64> {
    let nc = d + 1;
    let mut t = vec![0.0; nc * nc];
    let fact = |n: usize| (1..=n).map(|k| k as f64).product::<f64>();
    let binom =
        |n: usize, k: usize| (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64);
    for r in 0..4 {
        t[r * nc + r] = 1.0 / fact(r);
    }
    for l in 0..=d - 4 {
        let norm = ((2 * l + 1) as f64).sqrt();
        for j in 0..=l {
            let sign = if (l + j) % 2 == 0 { 1.0 } else { -1.0 };
            let q = norm * sign * binom(l, j) * binom(l + j, j);
            t[(j + 4) * nc + 4 + l] = q * fact(j) / fact(j + 4);
        }
    }
    t
}

/// A monomial-coefficient row in the QP variables: `row T` on each piece it touches.
fn to_qp_row(row: &Row, t: &[f64], nc: usize) -> Row {
    let mut dense: Vec<(usize, Vec<f64>)> = Vec::new();
    for &(c, v) in row {
        let (k, j) = (c / nc, c % nc);
        let pos = match dense.iter().position(|e| e.0 == k) {
            Some(p) => p,
            None => {
                dense.push((k, vec![0.0; nc]));
                dense.len() - 1
            }
        };
        for (acc, tj) in dense[pos].1.iter_mut().zip(&t[j * nc..(j + 1) * nc]) {
            *acc += v * tj;
        }
    }
    dense
        .into_iter()
        .flat_map(|(k, vals)| {
            vals.into_iter()
                .enumerate()
                .filter(|e| e.1 != 0.0)
                .map(move |(j, v)| (k * nc + j, v))
        })
        .collect()
}

fn dot(row: &Row, x: &[f64]) -> f64 {
    row.iter().map(|&(c, v)| v * x[c]).sum()
}

impl Trajectory {
    /// The minimum-snap C^4 piecewise polynomial through `points[k]` at `times[k]`, at rest at
    /// the first and last waypoint and outside (see the module documentation of
    /// `trajectory::min_snap` for the QP). Errors: [`TrajectoryError::NotFinite`],
    /// [`TrajectoryError::NotIncreasing`] (waypoints out of time order),
    /// [`TrajectoryError::Infeasible`] (the bound cannot be met),
    /// [`TrajectoryError::Solver`], [`TrajectoryError::Dimension`], [`TrajectoryError::Invalid`].
    pub fn minimum_snap(
        times: &[f64],
        points: &[Vec<f64>],
        options: &MinimumSnap,
    ) -> Result<Trajectory, TrajectoryError> {
        let t_first = times.first().copied().unwrap_or(f64::NAN);
        if times.len() < 2 || points.len() != times.len() {
            return Err(TrajectoryError::Dimension {
                what: "waypoints",
                expected: times.len().max(2),
                got: points.len().min(times.len()),
                t: t_first,
            });
        }
        let m = points[0].len();
        for (k, (&t, p)) in times.iter().zip(points).enumerate() {
            finite(t, t, "waypoint time")?;
            super::all_finite(p, t, "waypoint")?;
            if p.len() != m || m == 0 {
                return Err(TrajectoryError::Dimension {
                    what: "waypoint",
                    expected: m.max(1),
                    got: p.len(),
                    t,
                });
            }
            if k > 0 && t <= times[k - 1] {
                return Err(TrajectoryError::NotIncreasing {
                    index: k,
                    previous: times[k - 1],
                    t,
                });
            }
        }
        let d = options.degree;
        if !(9..=13).contains(&d) {
            return Err(TrajectoryError::Invalid {
                what: "degree",
                value: d as f64,
                reason: "must be in 9 ..= 13",
                t: t_first,
            });
        }
        if let Some(b) = options.acceleration_bound {
            finite(b.r_v, t_first, "r_v")?;
            if b.r_v <= 0.0 {
                return Err(TrajectoryError::Invalid {
                    what: "r_v",
                    value: b.r_v,
                    reason: "must be positive",
                    t: t_first,
                });
            }
            if b.samples_per_piece < 2 {
                return Err(TrajectoryError::Invalid {
                    what: "samples_per_piece",
                    value: b.samples_per_piece as f64,
                    reason: "must be at least 2",
                    t: t_first,
                });
            }
        }
        let kp = times.len() - 1;
        let t_last = times[kp];
        let nc = d + 1;
        let nv = kp * m * nc;
        // Times in units of the mean piece length, for conditioning.
        let tu = (t_last - t_first) / kp as f64;
        let dur: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
        let h: Vec<f64> = dur.iter().map(|dt| dt / tu).collect();

        let var = |k: usize, i: usize, j: usize| (k * m + i) * nc + j;

        // Objective: sum over pieces and outputs of int (y'''')^2 in units of tu, which in the QP
        // variables is h^-7 |a|^2 (normalized; its scale is irrelevant).
        let tmat = basis_change(d);
        let hmin = h.iter().copied().fold(f64::INFINITY, f64::min);
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for (k, hk) in h.iter().enumerate() {
            for i in 0..m {
                for j in 4..=d {
                    pi.push(var(k, i, j));
                    pj.push(var(k, i, j));
                    pv.push(2.0 * (hmin / hk).powi(7));
                }
            }
        }
        let p = CscMatrix::new_from_triplets(nv, nv, pi, pj, pv);
        let q = vec![0.0; nv];

        // Equalities, one copy per output.
        let mut eq_rows: Vec<(Vec<Row>, Vec<f64>)> = Vec::new();
        let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for i in 0..m {
            let w: Vec<f64> = points.iter().map(|pt| pt[i]).collect();
            let (rows, rhs) = equality_rows(kp, d, &h, &w);
            for (row, &r) in rows.iter().zip(&rhs) {
                let at = b.len();
                for &(c, v) in &to_qp_row(row, &tmat, nc) {
                    let (k, j) = (c / nc, c % nc);
                    ai.push(at);
                    aj.push(var(k, i, j));
                    av.push(v);
                }
                b.push(r);
            }
            eq_rows.push((rows, rhs));
        }
        let n_eq = b.len();
        let mut cones = vec![SupportedConeT::ZeroConeT(n_eq)];
        if let Some(bound) = options.acceleration_bound {
            let ns = bound.samples_per_piece;
            let mut n_nonneg = 0;
            for (k, dk) in dur.iter().enumerate() {
                for sq in 0..ns {
                    let s = sq as f64 / (ns - 1) as f64;
                    let mono: Row = (2..=d)
                        .map(|j| (j, falling(j, 2) * s.powi(j as i32 - 2) / (dk * dk)))
                        .collect();
                    let acc = to_qp_row(&mono, &tmat, nc);
                    match bound.norm {
                        BoundNorm::Max => {
                            for i in 0..m {
                                for sign in [1.0, -1.0] {
                                    let at = b.len();
                                    for &(j, v) in &acc {
                                        ai.push(at);
                                        aj.push(var(k, i, j));
                                        av.push(sign * v);
                                    }
                                    b.push(bound.r_v);
                                    n_nonneg += 1;
                                }
                            }
                        }
                        BoundNorm::Euclidean => {
                            b.push(bound.r_v);
                            for i in 0..m {
                                let at = b.len();
                                for &(j, v) in &acc {
                                    ai.push(at);
                                    aj.push(var(k, i, j));
                                    av.push(-v);
                                }
                                b.push(0.0);
                            }
                            cones.push(SupportedConeT::SecondOrderConeT(m + 1));
                        }
                    }
                }
            }
            if n_nonneg > 0 {
                cones.push(SupportedConeT::NonnegativeConeT(n_nonneg));
            }
        }
        let a = CscMatrix::new_from_triplets(b.len(), nv, ai, aj, av);
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(500)
            .build()
            .map_err(|e| TrajectoryError::Solver {
                start: t_first,
                end: t_last,
                status: e.to_string(),
            })?;
        let solver_err = |status: String| TrajectoryError::Solver {
            start: t_first,
            end: t_last,
            status,
        };
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
            .map_err(|e| solver_err(e.to_string()))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                let r_v = options.acceleration_bound.map_or(f64::NAN, |b| b.r_v);
                let free = Trajectory::minimum_snap(
                    times,
                    points,
                    &MinimumSnap {
                        acceleration_bound: None,
                        ..*options
                    },
                )?;
                let (peak, worst_t) =
                    free.peak_acceleration((t_last - t_first) / (kp as f64 * 200.0))?;
                return Err(TrajectoryError::Infeasible {
                    start: t_first,
                    end: t_last,
                    r_v,
                    peak,
                    worst_t,
                });
            }
            status => return Err(solver_err(format!("{status:?}"))),
        }
        super::all_finite(&solver.solution.x, t_first, "QP solution")?;
        let mut x = vec![0.0; nv];
        for k in 0..kp {
            for i in 0..m {
                let z = &solver.solution.x[var(k, i, 0)..var(k, i, 0) + nc];
                for j in 0..nc {
                    x[var(k, i, j)] = (0..nc).map(|l| tmat[j * nc + l] * z[l]).sum();
                }
            }
        }

        // Minimum-norm correction onto the equalities, per output (same matrix for all).
        let rows = &eq_rows[0].0;
        let span: Vec<(usize, usize)> = rows
            .iter()
            .map(|r| {
                let lo = r.iter().map(|e| e.0).min().unwrap_or(0);
                let hi = r.iter().map(|e| e.0).max().unwrap_or(0);
                (lo, hi)
            })
            .collect();
        let mut bw = 0;
        for (ra, &(_, hi)) in span.iter().enumerate() {
            let last = span[ra..]
                .iter()
                .rposition(|&(lo, _)| lo <= hi)
                .unwrap_or(0);
            bw = bw.max(last);
        }
        let gram = |ra: usize, rb: usize| -> f64 {
            let (x, y) = (&rows[ra], &rows[rb]);
            x.iter()
                .map(|&(c, v)| y.iter().find(|e| e.0 == c).map_or(0.0, |&(_, w)| v * w))
                .sum()
        };
        let chol = Band::factor(rows.len(), bw, gram)
            .ok_or_else(|| solver_err("the waypoint constraints are degenerate".to_string()))?;
        for (i, (rows, rhs)) in eq_rows.iter().enumerate() {
            let xi: Vec<f64> = (0..kp * nc).map(|c| x[var(c / nc, i, c % nc)]).collect();
            let mut r: Vec<f64> = rows
                .iter()
                .zip(rhs)
                .map(|(row, &b)| dot(row, &xi) - b)
                .collect();
            chol.solve(&mut r);
            for (row, &y) in rows.iter().zip(&r) {
                for &(c, v) in row {
                    x[var(c / nc, i, c % nc)] -= v * y;
                }
            }
        }

        let pieces = (0..kp)
            .map(|k| {
                let coeffs: Vec<Vec<f64>> = (0..m)
                    .map(|i| (0..nc).map(|j| x[var(k, i, j)]).collect())
                    .collect();
                Piece::polynomial(times[k], times[k + 1], times[k], dur[k], &coeffs)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Trajectory::from_pieces(pieces, Extension::Rest, Extension::Rest, Some(MAX_ORDER))
    }
}
