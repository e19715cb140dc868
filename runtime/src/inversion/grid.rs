//! The time grid of the iteration: the window cut at every breakpoint into segments, each evenly
//! divided; `Y_d` sampled on it (right limits at the nodes, left limits at segment ends); the
//! per-segment integration coefficients; the iterate itself; and its cubic Hermite interpolant.
//!
//! What is kept per node lives in two arrays of records: `[t, xi, v]` (written once, when
//! `Y_d` is sampled) and `[zeta, s]` (the iterate and its derivative), each node's `[zeta, s]`
//! starting on a 64-byte boundary. The sweeps, the resampling and the residual check read and
//! write only the second, half the bytes of the former single records, and for two unactuated
//! coordinates a node's `[zeta, s]` is exactly one cache line: a closed loop interpolates the
//! result in every right-hand side evaluation, and its run time grows with the memory it
//! touches there (twice the nodes cost a quarter more per evaluation). Both live in one
//! allocation ([`Records`]), which keeps the allocator from returning the memory to the system
//! between inversions (whose page faults cost more than the arithmetic of a whole iteration).

use nalgebra::DMatrix;

use super::par::{self, for_chunks};
use super::picard::model_error;
use super::split::{HyperbolicSplit, exp_phi};
use super::{InversionError, Layout, MAX_NODES};
use crate::model::MechanicalModel;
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

impl Segment {
    /// The interval of this segment containing `t` (clamped to the segment).
    #[inline(always)]
    pub fn interval(&self, t: f64) -> usize {
        // `as` truncates (and maps NaN and negatives to 0): floor for t >= t0, without a libm
        // call.
        (((t - self.t0) / self.h) as usize).min(self.n - 1)
    }
}

/// Per-segment coefficients of the exact convolution steps, column-major (the kernels add up
/// columns, which vectorizes): `es = e^(A_s h)`, `cs0 = h (phi_1 - phi_2)(A_s h)`,
/// `cs1 = h phi_2(A_s h)`, and with `B = -A_u`: `eu = e^(B h)`, `du0 = -h phi_2(B h)`,
/// `du1 = -h (phi_1 - phi_2)(B h)` (negated, as the backward step subtracts them).
#[derive(Clone, Debug)]
pub(crate) struct Coefficients {
    pub es: Vec<f64>,
    pub cs0: Vec<f64>,
    pub cs1: Vec<f64>,
    pub eu: Vec<f64>,
    pub du0: Vec<f64>,
    pub du1: Vec<f64>,
}

/// The entries of `m` column by column (nalgebra's own storage order).
pub(crate) fn col_major(m: &DMatrix<f64>) -> Vec<f64> {
    m.as_slice().to_vec()
}

fn coefficients(split: &HyperbolicSplit, h: f64) -> Coefficients {
    let (es, p1, p2) = exp_phi(&(&split.a_s * h));
    let (eu, q1, q2) = exp_phi(&(&split.a_u * -h));
    Coefficients {
        es: col_major(&es),
        cs0: col_major(&((&p1 - &p2) * h)),
        cs1: col_major(&(&p2 * h)),
        eu: col_major(&eu),
        du0: col_major(&(&q2 * -h)),
        du1: col_major(&((&q1 - &q2) * -h)),
    }
}

/// Where the fields of the node records are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Fields {
    /// Length of a `[t, xi, v]` record.
    pub len: usize,
    /// `xi` (`nx` values) starts here; `v` (`k` values) follows.
    pub yd: usize,
    pub nx: usize,
    pub k: usize,
    /// `zeta` and `s` (`nz` values each): a `[zeta, s]` record is `2 nz` long, `zeta` first.
    /// `s` is `zeta'` at the node once evaluated; during a sweep, scratch.
    pub nz: usize,
}

impl Fields {
    fn new(k: usize, nz: usize) -> Fields {
        let nx = 2 * k;
        Fields {
            len: 1 + nx + k,
            yd: 1,
            nx,
            k,
            nz,
        }
    }
}

/// Both arrays of node records in one allocation: `[t, xi, v]` records first, then, from the
/// first element after them on a 64-byte boundary (a cache line), the `[zeta, s]` records. One
/// allocation, because two of half the size each are handed back to the system by the allocator
/// between repeated inversions, and faulting their pages in again cost more than the whole
/// inversion saved (about 2,500 page faults per inversion). The records are built by pushing
/// each one as it is computed, `[t, xi, v]` in [`Grid::new`], `[zeta, s]` when the iteration
/// starts, rather than zeroed first and overwritten: zeroing the memory a repeated inversion
/// gets back from the allocator was 6 % of its instructions and a pass over ten megabytes. A
/// clone is aligned afresh.
#[derive(Debug)]
pub(crate) struct Records {
    buf: Vec<f64>,
    rec_len: usize,
    zs_base: usize,
    zs_len: usize,
}

impl Records {
    /// Room for `rec_len` entries of `[t, xi, v]` records and `zs_len` of aligned `[zeta, s]`
    /// ones, none there yet: push the former into [`buf`](Self::buf), then call
    /// [`begin_zs`](Self::begin_zs) and push the latter.
    pub fn with_capacity(rec_len: usize, zs_len: usize) -> Records {
        let buf = Vec::with_capacity(rec_len + 7 + zs_len);
        // The address only picks the offset (no pointer is made from it); pushing within the
        // capacity never moves the buffer.
        let misaligned = (buf.as_ptr() as usize / 8 + rec_len) % 8;
        Records {
            buf,
            rec_len,
            zs_base: rec_len + (8 - misaligned) % 8,
            zs_len,
        }
    }

    /// The buffer, to push records into (in order, within the capacity).
    #[inline(always)]
    pub fn buf(&mut self) -> &mut Vec<f64> {
        &mut self.buf
    }

    /// Pads the pushed `[t, xi, v]` records to the aligned start of the `[zeta, s]` ones.
    pub fn begin_zs(&mut self) {
        debug_assert_eq!(self.buf.len(), self.rec_len);
        self.buf.resize(self.zs_base, 0.0);
    }

    /// Whether every `[zeta, s]` record is there.
    pub fn complete(&self) -> bool {
        self.buf.len() == self.zs_base + self.zs_len
    }

    /// The `[t, xi, v]` records.
    #[inline(always)]
    pub fn rec(&self) -> &[f64] {
        &self.buf[..self.rec_len]
    }

    /// The `[t, xi, v]` records, mutably.
    #[inline(always)]
    pub fn rec_mut(&mut self) -> &mut [f64] {
        &mut self.buf[..self.rec_len]
    }

    /// The `[zeta, s]` records.
    #[inline(always)]
    pub fn zs(&self) -> &[f64] {
        &self.buf[self.zs_base..self.zs_base + self.zs_len]
    }

    /// The `[zeta, s]` records, mutably.
    #[inline(always)]
    pub fn zs_mut(&mut self) -> &mut [f64] {
        &mut self.buf[self.zs_base..self.zs_base + self.zs_len]
    }

    /// The `[t, xi, v]` records to read and the `[zeta, s]` records to write, at once.
    #[inline(always)]
    pub fn split_mut(&mut self) -> (&[f64], &mut [f64]) {
        let (rec, zs) = self.buf.split_at_mut(self.zs_base);
        (&rec[..self.rec_len], &mut zs[..self.zs_len])
    }
}

impl Clone for Records {
    fn clone(&self) -> Records {
        let mut r = Records::with_capacity(self.rec_len, self.zs_len);
        r.buf.extend_from_slice(self.rec());
        r.begin_zs();
        r.buf.extend_from_slice(&self.buf[self.zs_base..]);
        r
    }
}

/// The grid with `Y_d` and an iterate on it. Node records hold right limits at breakpoints
/// (the last node, the left limit); the left limits at each segment's end are in `yd_end` and
/// `s_end`.
#[derive(Clone, Debug)]
pub(crate) struct Grid {
    pub segments: Vec<Segment>,
    pub coefs: Vec<Coefficients>,
    pub f: Fields,
    /// `[t, xi, v]` and `[zeta, s]` per node.
    pub nodes: Records,
    /// `(xi, v)` per segment end.
    pub yd_end: Vec<f64>,
    /// `s` per segment end.
    pub s_end: Vec<f64>,
}

/// Copies `(y, y', y'')` of the outputs into `xi` and `v` in actuated order.
#[inline(always)]
pub(crate) fn fill(layout: &Layout, m: usize, y: &[f64], xi: &mut [f64], v: &mut [f64]) {
    for (a, &o) in layout.out_of.iter().enumerate() {
        xi[2 * a] = y[o];
        xi[2 * a + 1] = y[m + o];
        v[a] = y[2 * m + o];
    }
}

/// Copies `(y, y', y'')` of the outputs into `(xi, v)` laid out as in a node record (`xi`,
/// then `v`, in actuated order). It runs once per node and per midpoint: when the outputs are
/// already in actuated order (every model so far) and few, the indices are constants, without
/// the table lookup and bounds check per entry of the general gather.
#[inline(always)]
pub(crate) fn fill_record(layout: &Layout, y: &[f64], xv: &mut [f64]) {
    match (layout.in_order, layout.k) {
        (true, 1) => fill_in_order::<1>(y, xv),
        (true, 2) => fill_in_order::<2>(y, xv),
        (true, 3) => fill_in_order::<3>(y, xv),
        _ => {
            for (x, &g) in xv.iter_mut().zip(&layout.gather) {
                *x = y[g];
            }
        }
    }
}

/// Appends the node record `[t, xi, v]` of the sample `y` (`(y, y', y'')`) at `t` to `buf`,
/// with constant lengths where [`fill_record`] has them (a slice of run-time length would be a
/// `memcpy` call per node).
#[inline(always)]
fn push_record(layout: &Layout, t: f64, y: &[f64], buf: &mut Vec<f64>) {
    match (layout.in_order, layout.k) {
        (true, 1) => push_in_order::<1, 4>(t, y, buf),
        (true, 2) => push_in_order::<2, 7>(t, y, buf),
        (true, 3) => push_in_order::<3, 10>(t, y, buf),
        _ => {
            buf.push(t);
            buf.extend(layout.gather.iter().map(|&g| y[g]));
        }
    }
}

/// [`push_record`] for `K` outputs in actuated order, records `L = 1 + 3 K` long.
#[inline(always)]
fn push_in_order<const K: usize, const L: usize>(t: f64, y: &[f64], buf: &mut Vec<f64>) {
    let mut r = [0.0; L];
    r[0] = t;
    fill_in_order::<K>(y, &mut r[1..]);
    buf.extend_from_slice(&r);
}

/// [`fill_record`] for `K` outputs in actuated order.
#[inline(always)]
fn fill_in_order<const K: usize>(y: &[f64], xv: &mut [f64]) {
    let (y, xv) = (&y[..3 * K], &mut xv[..3 * K]);
    for a in 0..K {
        xv[2 * a] = y[a];
        xv[2 * a + 1] = y[K + a];
        xv[2 * K + a] = y[2 * K + a];
    }
}

/// Samples per trajectory call (bounds the scratch buffer).
const BATCH: usize = 512;

/// Calls `each(first, ys)` with `ys` the samples `(y, y', y'')` (`3m` each) at
/// `t0 + (index - seg.first + offset) h` for the consecutive indices from `first` on, batch by
/// batch, for every index in `range` that lies in the segment's `[first, first + n)`. A batch at
/// a time rather than a node at a time, so that the callers walk their records and the samples
/// side by side. The trajectory is sampled in batches aligned to multiples of `BATCH` from
/// `first`, whatever `range` is, so that the samples (which [`Trajectory::eval_uniform`] computes
/// incrementally) are bit-for-bit the same however the nodes are split between threads. Inlined,
/// so that `each` sees its caller's constants (the state dimension of the specialized residual
/// loop, above all) rather than loading them through its captures at every node.
#[inline(always)]
pub(crate) fn sample_segment(
    trajectory: &Trajectory,
    seg: &Segment,
    offset: f64,
    range: &std::ops::Range<usize>,
    buf: &mut Vec<f64>,
    mut each: impl FnMut(usize, &[f64]),
) -> Result<(), InversionError> {
    let stride = 3 * trajectory.dim();
    let end = seg.first + seg.n;
    let (lo, hi) = (range.start.max(seg.first), range.end.min(end));
    if lo >= hi {
        return Ok(());
    }
    let mut batch = seg.first + (lo - seg.first) / BATCH * BATCH;
    while batch < hi {
        let count = (end - batch).min(BATCH);
        buf.resize(count * stride, 0.0);
        let t = seg.t0 + ((batch - seg.first) as f64 + offset) * seg.h;
        trajectory.eval_uniform(t, seg.h, count, Side::After, 2, buf)?;
        let skip = lo.saturating_sub(batch);
        let take = hi.min(batch + count) - batch - skip;
        each(batch + skip, &buf[skip * stride..(skip + take) * stride]);
        batch += count;
    }
    Ok(())
}

impl Grid {
    /// The grid on `[marks[0], marks[last]]` cut at every mark, with steps of at most `step`,
    /// with `Y_d` sampled and `zeta = 0`.
    pub fn new(
        trajectory: &Trajectory,
        layout: &Layout,
        split: &HyperbolicSplit,
        marks: &[f64],
        step: f64,
        threads: usize,
    ) -> Result<Grid, InversionError> {
        let (k, m, nz) = (layout.k, trajectory.dim(), layout.nz);
        let f = Fields::new(k, nz);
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
        let nseg = segments.len();
        let st = f.nx + k;
        let mut yd_end = vec![0.0; nseg * st];
        let mut e = vec![0.0; 3 * m];
        for (s, out) in segments.iter().zip(yd_end.chunks_exact_mut(st)) {
            trajectory.eval_into(s.t1, Side::Before, 2, &mut e)?;
            let (xi, v) = out.split_at_mut(f.nx);
            fill(layout, m, &e, xi, v);
        }
        let mut nodes = Records::with_capacity((total + 1) * f.len, (total + 1) * 2 * nz);
        // A grid too small to split is sampled on this thread, whatever `threads` says. Both
        // branches sample the nodes `0..total`; the last node's record is written below.
        if par::threads_for(threads, total) <= 1 {
            let buf = nodes.buf();
            let mut samples = Vec::new();
            for s in &segments {
                sample_segment(
                    trajectory,
                    s,
                    0.0,
                    &(0..total),
                    &mut samples,
                    |first, ys| {
                        for (c, y) in ys.chunks_exact(3 * m).enumerate() {
                            let t = s.t0 + (first + c - s.first) as f64 * s.h;
                            push_record(layout, t, y, buf);
                        }
                    },
                )?;
            }
            // Room for the last node's record, written below.
            buf.resize((total + 1) * f.len, 0.0);
        } else {
            // Threads write their ranges' records in place: zeroed first.
            nodes.buf().resize((total + 1) * f.len, 0.0);
            let results = for_chunks(threads, total, nodes.rec_mut(), f.len, |range, chunk| {
                let mut buf = Vec::new();
                for s in &segments {
                    sample_segment(trajectory, s, 0.0, &range, &mut buf, |first, ys| {
                        let lo = (first - range.start) * f.len;
                        let recs = &mut chunk[lo..lo + ys.len() / (3 * m) * f.len];
                        let pairs = recs.chunks_exact_mut(f.len).zip(ys.chunks_exact(3 * m));
                        for (c, (r, y)) in pairs.enumerate() {
                            r[0] = s.t0 + (first + c - s.first) as f64 * s.h;
                            fill_record(layout, y, &mut r[f.yd..]);
                        }
                    })?;
                }
                Ok(())
            });
            results
                .into_iter()
                .collect::<Result<(), InversionError>>()?;
        }
        let last = &mut nodes.rec_mut()[total * f.len..];
        last[0] = marks[marks.len() - 1];
        last[f.yd..].copy_from_slice(&yd_end[(nseg - 1) * st..]);
        let coefs = segments.iter().map(|s| coefficients(split, s.h)).collect();
        Ok(Grid {
            segments,
            coefs,
            f,
            nodes,
            yd_end,
            s_end: vec![0.0; nseg * nz],
        })
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.rec().len() / self.f.len
    }

    /// Time of node `j`.
    #[inline(always)]
    pub fn t(&self, j: usize) -> f64 {
        self.nodes.rec()[j * self.f.len]
    }

    /// `zeta` at node `j`.
    #[inline(always)]
    pub fn zeta(&self, j: usize) -> &[f64] {
        let nz = self.f.nz;
        &self.nodes.zs()[2 * nz * j..2 * nz * j + nz]
    }

    /// `s` (`zeta'`) at node `j` (right limit).
    #[inline(always)]
    pub fn s(&self, j: usize) -> &[f64] {
        let nz = self.f.nz;
        &self.nodes.zs()[2 * nz * j + nz..2 * nz * (j + 1)]
    }

    /// The segment and the interval within it that contain `t` (one-sided at segment ends);
    /// `t` must lie in the window.
    pub fn locate(&self, t: f64, side: Side) -> (usize, usize) {
        let starts_by = |s: &Segment| match side {
            Side::After => s.t0 <= t,
            Side::Before => s.t0 < t,
        };
        // Grids have few segments (the windows and the trajectory's pieces): a scan costs less
        // than a binary search there, and a closed loop locates in every RHS evaluation.
        let count = if self.segments.len() <= 8 {
            self.segments.iter().take_while(|s| starts_by(s)).count()
        } else {
            self.segments.partition_point(starts_by)
        };
        let si = count.saturating_sub(1);
        (si, self.segments[si].interval(t))
    }

    /// `zeta'` at the right end of interval `j` of segment `si` (a left limit there).
    #[inline(always)]
    fn s_right(&self, si: usize, j: usize) -> &[f64] {
        let s = &self.segments[si];
        let nz = self.f.nz;
        if j + 1 == s.n {
            &self.s_end[si * nz..(si + 1) * nz]
        } else {
            self.s(s.first + j + 1)
        }
    }

    /// The Hermite interpolant on interval `j` of segment `si` at `t`: value and derivative.
    pub fn hermite_at(&self, si: usize, j: usize, t: f64, z: &mut [f64], zd: &mut [f64]) {
        match self.f.nz {
            2 => self.hermite_n::<2>(si, j, t, z, zd),
            4 => self.hermite_n::<4>(si, j, t, z, zd),
            6 => self.hermite_n::<6>(si, j, t, z, zd),
            _ => self.hermite_n::<0>(si, j, t, z, zd),
        }
    }

    /// [`hermite_at`](Self::hermite_at) with `NZ = nz` when nonzero, so that the loop unrolls.
    /// A closed loop calls it in every right-hand side evaluation: the two nodes' `[zeta, s]`
    /// records are read as one slice (one bounds check, two adjacent cache lines).
    #[inline(always)]
    fn hermite_n<const NZ: usize>(
        &self,
        si: usize,
        j: usize,
        t: f64,
        z: &mut [f64],
        zd: &mut [f64],
    ) {
        let nz = if NZ > 0 { NZ } else { self.f.nz };
        let s = &self.segments[si];
        let node = s.first + j;
        // The node's time as Grid::new computed it, without reading its `[t, xi, v]` record.
        let t_node = s.t0 + j as f64 * s.h;
        let u = ((t - t_node) / s.h).clamp(0.0, 1.0);
        let pair = &self.nodes.zs()[2 * nz * node..2 * nz * (node + 2)];
        let (y0, d0, y1) = (&pair[..nz], &pair[nz..2 * nz], &pair[2 * nz..3 * nz]);
        // The right end's derivative is a left limit: at a segment's end it differs from the
        // next segment's first node's.
        let d1 = if j + 1 == s.n {
            &self.s_end[si * nz..(si + 1) * nz]
        } else {
            &pair[3 * nz..]
        };
        let h = s.h;
        let (u2, u3) = (u * u, u * u * u);
        let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
        let h10 = (u3 - 2.0 * u2 + u) * h;
        let h01 = -2.0 * u3 + 3.0 * u2;
        let h11 = (u3 - u2) * h;
        let g00 = (6.0 * u2 - 6.0 * u) / h;
        let g10 = 3.0 * u2 - 4.0 * u + 1.0;
        let g11 = 3.0 * u2 - 2.0 * u;
        let (z, zd) = (&mut z[..nz], &mut zd[..nz]);
        for l in 0..nz {
            let (a, b, da, db) = (y0[l], y1[l], d0[l], d1[l]);
            z[l] = h00 * a + h10 * da + h01 * b + h11 * db;
            zd[l] = g00 * (a - b) + g10 * da + g11 * db;
        }
    }

    /// [`push_evaluated`](Self::push_evaluated) on `threads` threads, into `[zeta, s]` records
    /// already there (zeros): block by block ([`for_chunks`]), each node's `zeta` from the
    /// Hermite interpolant of `coarse`'s solution (or left at 0 without one), then `s` evaluated
    /// there. One pass over the records, as on one thread, rather than a resampling pass and an
    /// evaluation pass; the same values bit for bit, and the same failure: the first node's.
    pub fn resample_and_evaluate<M: MechanicalModel + ?Sized>(
        &mut self,
        coarse: Option<&Grid>,
        eval: (&M, &[f64], usize),
        threads: usize,
    ) -> Result<(), InversionError> {
        let nodes = self.len();
        let (f, segments) = (self.f, &self.segments);
        let (rec, zs) = self.nodes.split_mut();
        let results = for_chunks(threads, nodes, zs, 2 * f.nz, |range, chunk| {
            if let Some(coarse) = coarse {
                match f.nz {
                    2 => resample_range::<2>(coarse, segments, f, &range, chunk),
                    4 => resample_range::<4>(coarse, segments, f, &range, chunk),
                    6 => resample_range::<6>(coarse, segments, f, &range, chunk),
                    _ => resample_range::<0>(coarse, segments, f, &range, chunk),
                }
            }
            // A second loop, as in `stage_records`: the model's evaluations overlap best when
            // little else sits between them. The block's records are still in cache.
            let recs = rec[range.start * f.len..range.end * f.len].chunks_exact(f.len);
            for (y, r) in recs.zip(chunk.chunks_exact_mut(2 * f.nz)) {
                eval_record(eval.0, f, eval.1, y, r, eval.2)?;
            }
            Ok(())
        });
        results.into_iter().collect()
    }
}

/// [`Grid::resample_and_evaluate`]'s `zeta` for the fine nodes in `range`, into their records
/// `chunk`; the last node (which no segment's `first ..first + n` holds) takes `coarse`'s last
/// `zeta`. `NZ` is `nz` when nonzero (so that the loops unroll).
fn resample_range<const NZ: usize>(
    coarse: &Grid,
    segments: &[Segment],
    f: Fields,
    range: &std::ops::Range<usize>,
    chunk: &mut [f64],
) {
    let w = 2 * f.nz;
    for (si, fs) in segments.iter().enumerate() {
        let (lo, hi) = (range.start.max(fs.first), range.end.min(fs.first + fs.n));
        let inv_h = 1.0 / coarse.segments[si].h;
        for i in lo..hi {
            let b = (i - range.start) * w;
            resample_node::<NZ>(coarse, fs, si, inv_h, i, &mut chunk[b..b + f.nz]);
        }
    }
    let last = coarse.len() - 1;
    let total = segments.last().map_or(0, |s| s.first + s.n);
    if range.contains(&total) {
        let b = (total - range.start) * w;
        chunk[b..b + f.nz].copy_from_slice(coarse.zeta(last));
    }
}

/// `zeta` at fine node `i` of segment `si` (`fs`, with `i` in `fs.first .. fs.first + fs.n`)
/// from the Hermite interpolant of `coarse`'s solution, a grid with the same segment marks, into
/// `out` (`nz` long); `inv_h` is `1 / h` of the coarse segment, `NZ` is `nz` when nonzero. The
/// one formula of both the threads' pass and the first pass on one thread, so that
/// they agree bit for bit.
#[inline(always)]
fn resample_node<const NZ: usize>(
    coarse: &Grid,
    fs: &Segment,
    si: usize,
    inv_h: f64,
    i: usize,
    out: &mut [f64],
) {
    let nz = if NZ > 0 { NZ } else { coarse.f.nz };
    let cs = &coarse.segments[si];
    // Offsets within the segment, multiplied rather than divided.
    let tau = (i - fs.first) as f64 * fs.h;
    let jc = ((tau * inv_h) as usize).min(cs.n - 1);
    let u = (tau - jc as f64 * cs.h) * inv_h;
    let node = cs.first + jc;
    let (u2, u3) = (u * u, u * u * u);
    let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
    let h10 = (u3 - 2.0 * u2 + u) * cs.h;
    let h01 = -2.0 * u3 + 3.0 * u2;
    let h11 = (u3 - u2) * cs.h;
    let (y0, y1) = (coarse.zeta(node), coarse.zeta(node + 1));
    let (d0, d1) = (coarse.s(node), coarse.s_right(si, jc));
    let out = &mut out[..nz];
    // Every slice cut to `out`'s (constant) length: no bounds checks in the loop.
    let (y0, y1, d0, d1) = (&y0[..nz], &y1[..nz], &d0[..nz], &d1[..nz]);
    for l in 0..nz {
        out[l] = h00 * y0[l] + h10 * d0[l] + h01 * y1[l] + h11 * d1[l];
    }
}

/// Nodes whose `[zeta, s]` records [`Grid::push_evaluated`] stages at a time: a few kilobytes,
/// which stay in the first-level cache.
const STAGE: usize = 64;

impl Grid {
    /// Pushes the `[zeta, s]` records (after [`Records::begin_zs`]), node by node: `zeta` from
    /// the Hermite interpolant of `coarse`'s solution (a grid with the same segment marks), or 0
    /// without one, and `s` evaluated there by [`eval_record`] with `eval = (model, vf,
    /// iteration)`, stopping at the first failure. Written once, rather than zeroed first and
    /// overwritten, and in one pass over the records, rather than a resampling pass and an
    /// evaluation pass (each a pass over megabytes). The records are staged [`STAGE`] at a time,
    /// as the `[t, xi, v]` records they are evaluated from live in the buffer pushed to.
    /// `W = 2 NZ` when `NZ > 0`.
    pub fn push_evaluated<const NZ: usize, const W: usize, M: MechanicalModel + ?Sized>(
        &mut self,
        coarse: Option<&Grid>,
        eval: (&M, &[f64], usize),
    ) -> Result<(), InversionError> {
        let nz = if NZ > 0 { NZ } else { self.f.nz };
        let len = self.f.len;
        let total = self.len() - 1;
        let mut stage = [[0.0f64; W]; STAGE];
        for (si, seg) in self.segments.iter().enumerate() {
            let mut at = coarse.map(|c| Resampler::<NZ>::new(c, seg, si));
            let end = seg.first + seg.n;
            let mut first = seg.first;
            while first < end {
                let count = (end - first).min(STAGE);
                let zeta = |z: &mut [f64]| match &mut at {
                    Some(at) => at.next(z),
                    None => z.fill(0.0),
                };
                let recs = &self.nodes.rec()[len * first..len * (first + count)];
                stage_records(&mut stage, recs, self.f, zeta, eval)?;
                push_staged(self.nodes.buf(), &stage[..count], nz);
                first += count;
            }
        }
        let last = |z: &mut [f64]| match coarse {
            Some(c) => z.copy_from_slice(c.zeta(c.len() - 1)),
            None => z.fill(0.0),
        };
        let recs = &self.nodes.rec()[len * total..];
        stage_records(&mut stage, recs, self.f, last, eval)?;
        push_staged(self.nodes.buf(), &stage[..1], nz);
        debug_assert!(self.nodes.complete());
        Ok(())
    }

    /// `s` at every segment end (left limits, into `s_end`), at the nodes' `zeta`: the last
    /// interval of each segment interpolates with it.
    pub(crate) fn evaluate_ends<M: MechanicalModel + ?Sized>(
        &mut self,
        model: &M,
        vf: &[f64],
        iteration: usize,
    ) -> Result<(), InversionError> {
        let f = self.f;
        let (nz, st) = (f.nz, f.nx + f.k);
        let zs = self.nodes.zs();
        let ends = self.s_end.chunks_exact_mut(nz);
        for (si, (seg, s)) in self.segments.iter().zip(ends).enumerate() {
            let node = seg.first + seg.n;
            let (x, v) = self.yd_end[si * st..(si + 1) * st].split_at(f.nx);
            model
                .internal_dynamics(&zs[2 * nz * node..2 * nz * node + nz], x, v, vf, s)
                .map_err(|e| model_error(e, seg.t1, iteration))?;
        }
        Ok(())
    }
}

/// The `[zeta, s]` records of the nodes whose `[t, xi, v]` records are `recs` into `stage`:
/// `zeta` from `zeta`, then `s` by [`eval_record`] (`eval = (model, vf, iteration)`).
#[inline(always)]
fn stage_records<const W: usize, M: MechanicalModel + ?Sized>(
    stage: &mut [[f64; W]; STAGE],
    recs: &[f64],
    f: Fields,
    mut zeta: impl FnMut(&mut [f64]),
    (model, vf, iteration): (&M, &[f64], usize),
) -> Result<(), InversionError> {
    let count = recs.len() / f.len;
    // Two loops, not one: the model's evaluation is a long chain of dependent operations, and
    // the processor overlaps consecutive ones only when little else sits between them.
    for r in &mut stage[..count] {
        zeta(&mut r[..f.nz]);
    }
    for (r, y) in stage.iter_mut().zip(recs.chunks_exact(f.len)) {
        eval_record(model, f, vf, y, &mut r[..2 * f.nz], iteration)?;
    }
    Ok(())
}

/// `s` at the `zeta` of the `[zeta, s]` record `zs`, for the `(xi, v)` of the node record `y`,
/// into `zs`'s `s`.
#[inline(always)]
pub(crate) fn eval_record<M: MechanicalModel + ?Sized>(
    model: &M,
    f: Fields,
    vf: &[f64],
    y: &[f64],
    zs: &mut [f64],
    iteration: usize,
) -> Result<(), InversionError> {
    let (z, s) = zs[..2 * f.nz].split_at_mut(f.nz);
    let (x, v) = y[f.yd..f.len].split_at(f.nx);
    model
        .internal_dynamics(z, x, v, vf, s)
        .map_err(|e| model_error(e, y[0], iteration))
}

/// Appends the staged records to `buf` (constant lengths when `W = 2 nz`: plain moves).
#[inline(always)]
fn push_staged<const W: usize>(buf: &mut Vec<f64>, staged: &[[f64; W]], nz: usize) {
    for r in staged {
        buf.extend_from_slice(&r[..2 * nz]);
    }
}

/// [`resample_node`] at the consecutive nodes of one fine segment, from its first: the same
/// arithmetic (bit for bit), with the coarse interval found by stepping instead of a float to
/// integer conversion per node, and the coarse records read as one slice per node. `NZ` is `nz`
/// when nonzero.
pub(crate) struct Resampler<'c, const NZ: usize> {
    coarse: &'c Grid,
    si: usize,
    /// Fine step, coarse step and its reciprocal.
    h: f64,
    ch: f64,
    inv_h: f64,
    /// The next node's offset from the segment's start, in steps (an integer, exactly).
    steps: f64,
    /// The coarse interval and its index as a float; the last interval.
    jc: usize,
    jcf: f64,
    last: usize,
    first: usize,
}

impl<'c, const NZ: usize> Resampler<'c, NZ> {
    /// At the first node of fine segment `fs`, segment `si` of both grids.
    #[inline(always)]
    pub fn new(coarse: &'c Grid, fs: &Segment, si: usize) -> Self {
        let cs = &coarse.segments[si];
        Resampler {
            coarse,
            si,
            h: fs.h,
            ch: cs.h,
            inv_h: 1.0 / cs.h,
            steps: 0.0,
            jc: 0,
            jcf: 0.0,
            last: cs.n - 1,
            first: cs.first,
        }
    }

    /// `zeta` at the next node into `out` (`nz` long).
    #[inline(always)]
    pub fn next(&mut self, out: &mut [f64]) {
        let nz = if NZ > 0 { NZ } else { self.coarse.f.nz };
        let tau = self.steps * self.h;
        self.steps += 1.0;
        // `floor(tau / h_c)`, capped at the last interval, as `resample_node` computes it:
        // `tau` only grows, so the interval only moves forward.
        let x = tau * self.inv_h;
        while self.jc < self.last && self.jcf + 1.0 <= x {
            self.jc += 1;
            self.jcf += 1.0;
        }
        let u = (tau - self.jcf * self.ch) * self.inv_h;
        let (u2, u3) = (u * u, u * u * u);
        let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
        let h10 = (u3 - 2.0 * u2 + u) * self.ch;
        let h01 = -2.0 * u3 + 3.0 * u2;
        let h11 = (u3 - u2) * self.ch;
        let node = self.first + self.jc;
        let zs = self.coarse.nodes.zs();
        // `[zeta, s]` of both ends: one slice, constant offsets within it.
        let pair = &zs[2 * nz * node..2 * nz * (node + 2)];
        let (y0, d0, y1) = (&pair[..nz], &pair[nz..2 * nz], &pair[2 * nz..3 * nz]);
        let d1 = if self.jc == self.last {
            &self.coarse.s_end[self.si * nz..(self.si + 1) * nz]
        } else {
            &pair[3 * nz..4 * nz]
        };
        let out = &mut out[..nz];
        for l in 0..nz {
            out[l] = h00 * y0[l] + h10 * d0[l] + h01 * y1[l] + h11 * d1[l];
        }
    }
}
