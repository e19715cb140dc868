//! The time grid of the iteration: the window cut at every breakpoint into segments, each evenly
//! divided; `Y_d` sampled on it (right limits at the nodes, left limits at segment ends); the
//! per-segment integration coefficients; and the cubic Hermite interpolant of a solution.

use nalgebra::DMatrix;

use super::split::{HyperbolicSplit, exp_phi};
use super::{InversionError, Layout, MAX_NODES};
use crate::trajectory::{Side, Trajectory};

/// One stretch of the grid between consecutive breakpoints (or window ends), evenly divided.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Segment {
    pub t0: f64,
    pub t1: f64,
    /// Index of the node at `t0`; the segment's nodes are `first ..= first + n`.
    pub first: usize,
    pub n: usize,
    pub h: f64,
}

/// Per-segment coefficients of the exact convolution steps, row-major: `es = e^(A_s h)`,
/// `cs0 = h (phi_1 - phi_2)(A_s h)`, `cs1 = h phi_2(A_s h)`, and with `B = -A_u`:
/// `eu = e^(B h)`, `du0 = h phi_2(B h)`, `du1 = h (phi_1 - phi_2)(B h)`.
#[derive(Clone, Debug)]
pub(crate) struct Coefficients {
    pub es: Vec<f64>,
    pub cs0: Vec<f64>,
    pub cs1: Vec<f64>,
    pub eu: Vec<f64>,
    pub du0: Vec<f64>,
    pub du1: Vec<f64>,
}

pub(crate) fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(m.len());
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            v.push(m[(i, j)]);
        }
    }
    v
}

fn coefficients(split: &HyperbolicSplit, h: f64) -> Coefficients {
    let (es, p1, p2) = exp_phi(&(&split.a_s * h));
    let (eu, q1, q2) = exp_phi(&(&split.a_u * -h));
    Coefficients {
        es: row_major(&es),
        cs0: row_major(&((&p1 - &p2) * h)),
        cs1: row_major(&(&p2 * h)),
        eu: row_major(&eu),
        du0: row_major(&(&q2 * h)),
        du1: row_major(&((&q1 - &q2) * h)),
    }
}

/// The grid with `Y_d` on it: `xi` (`2k` per node) and `v` (`k` per node) are right limits
/// except at the last node; `xi_end`, `v_end` are the left limits at each segment's end.
#[derive(Clone, Debug)]
pub(crate) struct Grid {
    pub segments: Vec<Segment>,
    pub nodes: Vec<f64>,
    pub xi: Vec<f64>,
    pub v: Vec<f64>,
    pub xi_end: Vec<f64>,
    pub v_end: Vec<f64>,
    pub coefs: Vec<Coefficients>,
}

/// Copies `(y, y', y'')` of the outputs into `xi` and `v` in actuated order.
#[inline]
pub(crate) fn fill(layout: &Layout, m: usize, y: &[f64], xi: &mut [f64], v: &mut [f64]) {
    for (a, &o) in layout.out_of.iter().enumerate() {
        xi[2 * a] = y[o];
        xi[2 * a + 1] = y[m + o];
        v[a] = y[2 * m + o];
    }
}

impl Grid {
    /// The grid on `[marks[0], marks[last]]` cut at every mark, with steps of at most `step`.
    pub fn new(
        trajectory: &Trajectory,
        layout: &Layout,
        split: &HyperbolicSplit,
        marks: &[f64],
        step: f64,
    ) -> Result<Grid, InversionError> {
        let (k, m) = (layout.k, trajectory.dim());
        let nx = 2 * k;
        let mut segments = Vec::new();
        let mut total = 0usize;
        for w in marks.windows(2) {
            let (a, b) = (w[0], w[1]);
            let steps = ((b - a) / step * (1.0 - 1e-12)).ceil().max(1.0);
            if !(steps < MAX_NODES as f64) || total + steps as usize > MAX_NODES {
                return Err(InversionError::Settings {
                    field: "step",
                    value: step,
                    reason: "the grid would exceed MAX_NODES nodes",
                });
            }
            let steps = steps as usize;
            segments.push(Segment {
                t0: a,
                t1: b,
                first: total,
                n: steps,
                h: (b - a) / steps as f64,
            });
            total += steps;
        }
        let nn = total + 1;
        let mut nodes = Vec::with_capacity(nn);
        for s in &segments {
            nodes.extend((0..s.n).map(|j| s.t0 + j as f64 * s.h));
        }
        nodes.push(marks[marks.len() - 1]);

        let nseg = segments.len();
        let (mut xi, mut v) = (vec![0.0; nn * nx], vec![0.0; nn * k]);
        let (mut xi_end, mut v_end) = (vec![0.0; nseg * nx], vec![0.0; nseg * k]);
        let stride = 3 * m;
        let most = segments.iter().map(|s| s.n).max().unwrap_or(1);
        let mut buf = vec![0.0; most * stride];
        for (si, s) in segments.iter().enumerate() {
            let b = &mut buf[..s.n * stride];
            trajectory.eval_uniform(s.t0, s.h, s.n, Side::After, 2, b)?;
            for ((y, x), vv) in b
                .chunks_exact(stride)
                .zip(xi[s.first * nx..].chunks_exact_mut(nx))
                .zip(v[s.first * k..].chunks_exact_mut(k))
            {
                fill(layout, m, y, x, vv);
            }
            let e = &mut buf[..stride];
            trajectory.eval_into(s.t1, Side::Before, 2, e)?;
            fill(
                layout,
                m,
                e,
                &mut xi_end[si * nx..(si + 1) * nx],
                &mut v_end[si * k..(si + 1) * k],
            );
        }
        let last = nseg - 1;
        xi[total * nx..].copy_from_slice(&xi_end[last * nx..]);
        v[total * k..].copy_from_slice(&v_end[last * k..]);
        let coefs = segments.iter().map(|s| coefficients(split, s.h)).collect();
        Ok(Grid {
            segments,
            nodes,
            xi,
            v,
            xi_end,
            v_end,
            coefs,
        })
    }

    /// The segment and the interval within it that contain `t` (one-sided at segment ends);
    /// `t` must lie in the window.
    pub fn locate(&self, t: f64, side: Side) -> (usize, usize) {
        let count = match side {
            Side::After => self.segments.partition_point(|s| s.t0 <= t),
            Side::Before => self.segments.partition_point(|s| s.t0 < t),
        };
        let si = count.saturating_sub(1);
        let s = &self.segments[si];
        let j = ((t - s.t0) / s.h).floor();
        let j = if j > 0.0 {
            (j as usize).min(s.n - 1)
        } else {
            0
        };
        (si, j)
    }
}

/// `zeta_d` on a grid with its derivative `s` at the nodes (right limits) and at the segment
/// ends (left limits).
#[derive(Clone, Debug)]
pub(crate) struct Solution {
    pub zeta: Vec<f64>,
    pub zeta_dot: Vec<f64>,
    pub zeta_dot_end: Vec<f64>,
}

impl Solution {
    /// The interpolant's values on the nodes of `fine`, a grid with the same segment marks.
    pub fn resample(&self, coarse: &Grid, fine: &Grid, nz: usize) -> Vec<f64> {
        let mut zeta = vec![0.0; fine.nodes.len() * nz];
        let mut zd = [0.0; super::MAX_STATE];
        for (si, (fs, cs)) in fine.segments.iter().zip(&coarse.segments).enumerate() {
            let out = &mut zeta[fs.first * nz..(fs.first + fs.n) * nz];
            for (j, z) in out.chunks_exact_mut(nz).enumerate() {
                let t = fine.nodes[fs.first + j];
                let jc = ((t - cs.t0) / cs.h).floor();
                let jc = if jc > 0.0 {
                    (jc as usize).min(cs.n - 1)
                } else {
                    0
                };
                self.hermite_at(coarse, nz, si, jc, t, z, &mut zd[..nz]);
            }
        }
        let last = fine.nodes.len() - 1;
        let clast = coarse.nodes.len() - 1;
        zeta[last * nz..].copy_from_slice(&self.zeta[clast * nz..]);
        zeta
    }

    /// The Hermite interpolant on interval `j` of segment `si` at `t`: value and derivative.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn hermite_at(
        &self,
        grid: &Grid,
        nz: usize,
        si: usize,
        j: usize,
        t: f64,
        z: &mut [f64],
        zd: &mut [f64],
    ) {
        let s = &grid.segments[si];
        let node = s.first + j;
        let d1 = if j + 1 == s.n {
            &self.zeta_dot_end[si * nz..(si + 1) * nz]
        } else {
            &self.zeta_dot[(node + 1) * nz..(node + 2) * nz]
        };
        let u = ((t - grid.nodes[node]) / s.h).clamp(0.0, 1.0);
        hermite(
            &self.zeta[node * nz..(node + 1) * nz],
            &self.zeta[(node + 1) * nz..(node + 2) * nz],
            &self.zeta_dot[node * nz..(node + 1) * nz],
            d1,
            s.h,
            u,
            z,
            zd,
        );
    }
}

/// Cubic Hermite interpolation on `[0, h]` at `u = tau / h`: value and derivative.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn hermite(
    y0: &[f64],
    y1: &[f64],
    d0: &[f64],
    d1: &[f64],
    h: f64,
    u: f64,
    y: &mut [f64],
    dy: &mut [f64],
) {
    let (u2, u3) = (u * u, u * u * u);
    let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
    let h10 = (u3 - 2.0 * u2 + u) * h;
    let h01 = -2.0 * u3 + 3.0 * u2;
    let h11 = (u3 - u2) * h;
    let g00 = (6.0 * u2 - 6.0 * u) / h;
    let g10 = 3.0 * u2 - 4.0 * u + 1.0;
    let g11 = 3.0 * u2 - 2.0 * u;
    let n = y.len();
    let (y0, y1, d0, d1, dy) = (&y0[..n], &y1[..n], &d0[..n], &d1[..n], &mut dy[..n]);
    for i in 0..n {
        y[i] = h00 * y0[i] + h10 * d0[i] + h01 * y1[i] + h11 * d1[i];
        dy[i] = g00 * (y0[i] - y1[i]) + g10 * d0[i] + g11 * d1[i];
    }
}
