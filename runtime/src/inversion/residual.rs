//! The last pass of an inversion: `s = zeta_d'` at every node of the final iterate (the node
//! derivatives of the Hermite interpolant) and the residual of the internal dynamics at every
//! interval midpoint, `max |zeta_d' - s(zeta_d, xi_d, v_ff)|_inf`, where nothing forces it to
//! vanish.
//!
//! On one thread both are one pass over the records: interval `i` is checked while node `i + 2`
//! is evaluated, with its ends' records in cache; the two model evaluations are independent, so
//! that the processor overlaps them. With more threads it is one pass too, block by block: a
//! block's nodes are evaluated, then the intervals between them checked; the interval from a
//! block's last node to the next block's first is checked after the pass. The results are the
//! same bit for bit, and so is which failure is reported: a node's first, then a segment end's,
//! then the check's.

use super::grid::{Grid, Segment, eval_record, fill_record, sample_segment};
use super::par::{self, for_chunks};
use super::picard::model_error;
use super::{InversionError, Layout, MAX_STATE};
use crate::model::{EvalError, MechanicalModel};
use crate::trajectory::Trajectory;

/// `s` at every node and segment end of `grid`, and the largest midpoint residual and where it
/// occurs (`(-1, NaN)` without intervals), in one pass on up to `threads` threads.
pub(crate) fn evaluate_and_check<M: MechanicalModel + ?Sized>(
    model: &M,
    grid: &mut Grid,
    trajectory: &Trajectory,
    layout: &Layout,
    vf: &[f64],
    iteration: usize,
    threads: usize,
) -> Result<(f64, f64), InversionError> {
    if par::threads_for(threads, grid.len()) > 1 {
        return evaluate_and_check_par(model, grid, trajectory, layout, vf, iteration, threads);
    }
    // The segment ends' left limits first: the last interval of each segment needs them. Their
    // failure is reported after the nodes', as the two-pass order has it.
    let ends = grid.evaluate_ends(model, vf, iteration);
    let (done, check) = match grid.f.nz {
        2 => fused::<2, 2, M>(model, grid, trajectory, layout, vf, iteration),
        4 => fused::<4, 4, M>(model, grid, trajectory, layout, vf, iteration),
        6 => fused::<6, 6, M>(model, grid, trajectory, layout, vf, iteration),
        _ => fused::<0, MAX_STATE, M>(model, grid, trajectory, layout, vf, iteration),
    }?;
    // If the check failed, the nodes after it still come first.
    let f = grid.f;
    let (rec, zs) = grid.nodes.split_mut();
    let nodes = rec.chunks_exact(f.len).zip(zs.chunks_exact_mut(2 * f.nz));
    for (y, zs) in nodes.skip(done) {
        eval_record(model, f, vf, y, zs, iteration)?;
    }
    ends?;
    check.map(Worst::into_pair)
}

/// The fused pass of [`evaluate_and_check`] (`NZ` is `nz` when nonzero, `CAP` sizes the local
/// arrays), with the segment ends evaluated: a node's failure, or the number of nodes evaluated
/// (from the first, all unless the check failed) and the check's outcome.
fn fused<const NZ: usize, const CAP: usize, M: MechanicalModel + ?Sized>(
    model: &M,
    grid: &mut Grid,
    trajectory: &Trajectory,
    layout: &Layout,
    vf: &[f64],
    iteration: usize,
) -> Result<(usize, Result<Worst, InversionError>), InversionError> {
    let nz = if NZ > 0 { NZ } else { grid.f.nz };
    let w = 2 * nz;
    let f = grid.f;
    let total = grid.len() - 1;
    let stride = 3 * trajectory.dim();
    let (segments, s_end) = (&grid.segments, &grid.s_end);
    let (rec, zs) = grid.nodes.split_mut();
    let node = |j: usize| &rec[f.len * j..f.len * (j + 1)];
    // The nodes run one interval ahead: node `i + 2` is evaluated with interval `i`'s midpoint,
    // which needs node `i + 1`'s `s`, evaluated the interval before. Evaluating node `i + 1`
    // with it instead would chain the two model evaluations (the midpoint's interpolant needs
    // the node's result), and that chain cost more than two passes.
    let ahead = total.min(1);
    for j in 0..=ahead {
        eval_record(
            model,
            f,
            vf,
            node(j),
            &mut zs[w * j..w * (j + 1)],
            iteration,
        )?;
    }
    let mut done = ahead + 1;
    let mut worst = Worst::NONE;
    let (mut node_failure, mut check_failure) = (None, None);
    let mut buf = Vec::new();
    // `(xi, v)` of the midpoint, as a node record holds them (k <= 32).
    let mut xv = [0.0; 96];
    for (si, seg) in segments.iter().enumerate() {
        let sampled = sample_segment(trajectory, seg, 0.5, &(0..total), &mut buf, |first, ys| {
            if node_failure.is_some() || check_failure.is_some() {
                return;
            }
            for (c, y) in ys.chunks_exact(stride).enumerate() {
                let i = first + c;
                if i + 2 <= total {
                    let r = &mut zs[w * (i + 2)..w * (i + 3)];
                    if let Err(e) = eval_record(model, f, vf, node(i + 2), r, iteration) {
                        node_failure = Some(e);
                        return;
                    }
                    done += 1;
                }
                // The `[zeta, s]` records of both ends of the interval.
                let (left, right) = zs[w * i..w * (i + 2)].split_at(w);
                let args = (model, trajectory, layout, vf, iteration);
                match interval::<NZ, CAP, M>(args, seg, si, s_end, i, y, left, right, &mut xv) {
                    Ok(found) => worst.keep(found),
                    Err(e) => {
                        check_failure = Some(e);
                        return;
                    }
                }
            }
        });
        if let Some(e) = node_failure.take() {
            return Err(e);
        }
        if let Some(e) = check_failure.take().or(sampled.err()) {
            return Ok((done, Err(e)));
        }
    }
    Ok((done, Ok(worst)))
}

/// [`evaluate_and_check`] on more than one thread, also in one pass: block by block
/// ([`for_chunks`]), the block's nodes are evaluated, then the intervals between them checked.
/// The last interval of a block ends at the next block's first node, whose `s` another thread
/// writes: the block keeps that interval's trajectory sample, and it is checked once every
/// node is evaluated. Same values and same failure as on one thread.
fn evaluate_and_check_par<M: MechanicalModel + ?Sized>(
    model: &M,
    grid: &mut Grid,
    trajectory: &Trajectory,
    layout: &Layout,
    vf: &[f64],
    iteration: usize,
    threads: usize,
) -> Result<(f64, f64), InversionError> {
    // The segment ends' left limits first (the last interval of each segment needs them);
    // their failure is reported after the nodes'.
    let ends = grid.evaluate_ends(model, vf, iteration);
    let args = (model, trajectory, layout, vf, iteration);
    let blocks = match grid.f.nz {
        2 => evaluate_blocks::<2, 2, M>(args, grid, threads),
        4 => evaluate_blocks::<4, 4, M>(args, grid, threads),
        6 => evaluate_blocks::<6, 6, M>(args, grid, threads),
        _ => evaluate_blocks::<0, MAX_STATE, M>(args, grid, threads),
    };
    let mut checks = Vec::with_capacity(blocks.len());
    for block in blocks {
        checks.push(block?);
    }
    ends?;
    // In interval order: each block's own intervals, then the one it left.
    let mut worst = Worst::NONE;
    let mut xv = [0.0; 96];
    let g = &*grid;
    for (own, left) in checks {
        worst.keep(own?.into_pair());
        let Some((si, i, y)) = left else { continue };
        let (seg, w) = (&g.segments[si], 2 * g.f.nz);
        let (left, right) = g.nodes.zs()[w * i..w * (i + 2)].split_at(w);
        worst.keep(match g.f.nz {
            2 => interval::<2, 2, M>(args, seg, si, &g.s_end, i, &y, left, right, &mut xv),
            4 => interval::<4, 4, M>(args, seg, si, &g.s_end, i, &y, left, right, &mut xv),
            6 => interval::<6, 6, M>(args, seg, si, &g.s_end, i, &y, left, right, &mut xv),
            _ => interval::<0, MAX_STATE, M>(args, seg, si, &g.s_end, i, &y, left, right, &mut xv),
        }?);
    }
    Ok(worst.into_pair())
}

/// The model, the trajectory, the layout, `vf` and the iteration number, for the blocks.
type Args<'a, M> = (&'a M, &'a Trajectory, &'a Layout, &'a [f64], usize);

/// A block's outcome: its first node's failure, or the largest residual over its own intervals
/// and where (or the first interval's failure) and the interval it leaves to check afterwards
/// (segment, interval, trajectory sample).
type Block = Result<
    (
        Result<Worst, InversionError>,
        Option<(usize, usize, Vec<f64>)>,
    ),
    InversionError,
>;

/// The pass of [`evaluate_and_check_par`] (`NZ` is `nz` when nonzero, `CAP` sizes the local
/// arrays): the blocks' outcomes in order.
fn evaluate_blocks<const NZ: usize, const CAP: usize, M: MechanicalModel + ?Sized>(
    args: Args<'_, M>,
    grid: &mut Grid,
    threads: usize,
) -> Vec<Block> {
    let (model, trajectory, _, vf, iteration) = args;
    let f = grid.f;
    let nz = if NZ > 0 { NZ } else { f.nz };
    let w = 2 * nz;
    let total = grid.len() - 1;
    let (segments, s_end) = (&grid.segments, &grid.s_end[..]);
    let (rec, zs) = grid.nodes.split_mut();
    for_chunks(threads, total + 1, zs, w, |range, chunk| {
        let recs = rec[range.start * f.len..range.end * f.len].chunks_exact(f.len);
        for (y, r) in recs.zip(chunk.chunks_exact_mut(w)) {
            eval_record(model, f, vf, y, r, iteration)?;
        }
        // The intervals starting at the block's nodes (the last node starts none).
        let intervals = range.start..range.end.min(total);
        let stride = 3 * trajectory.dim();
        let mut worst = Worst::NONE;
        let (mut failure, mut left) = (None, None);
        let mut buf = Vec::new();
        // `(xi, v)` of a midpoint, as a node record holds them (k <= 32).
        let mut xv = [0.0; 96];
        for (si, seg) in segments.iter().enumerate() {
            let sampled =
                sample_segment(trajectory, seg, 0.5, &intervals, &mut buf, |first, ys| {
                    for (c, y) in ys.chunks_exact(stride).enumerate() {
                        let i = first + c;
                        if failure.is_some() {
                            return;
                        }
                        if i + 1 == range.end {
                            left = Some((si, i, y.to_vec()));
                            continue;
                        }
                        let b = w * (i - range.start);
                        let (l, r) = chunk[b..b + 2 * w].split_at(w);
                        match interval::<NZ, CAP, M>(args, seg, si, s_end, i, y, l, r, &mut xv) {
                            Ok(found) => worst.keep(found),
                            Err(e) => failure = Some(e),
                        }
                    }
                });
            if let Some(e) = failure.take().or(sampled.err()) {
                return Ok((Err(e), None));
            }
        }
        Ok((Ok(worst), left))
    })
}

/// The midpoint residual of interval `i` (of segment `si`, `seg`) and its time, whose ends'
/// `[zeta, s]` records are `left` and `right` and whose trajectory sample is `y` (`xv`:
/// scratch of 96 entries, zeroed once by the caller rather than at every midpoint).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn interval<const NZ: usize, const CAP: usize, M: MechanicalModel + ?Sized>(
    (model, _, layout, vf, iteration): Args<'_, M>,
    seg: &Segment,
    si: usize,
    s_end: &[f64],
    i: usize,
    y: &[f64],
    left: &[f64],
    right: &[f64],
    xv: &mut [f64; 96],
) -> Result<(f64, f64), InversionError> {
    let nz = if NZ > 0 { NZ } else { layout.nz };
    let w = 2 * nz;
    let j = i - seg.first;
    // The right end's derivative is a left limit, which at the segment's end is kept apart.
    let d1 = if j + 1 == seg.n {
        &s_end[si * nz..(si + 1) * nz]
    } else {
        &right[nz..w]
    };
    let ends = [&left[..nz], &right[..nz], &left[nz..w], d1];
    let t = seg.t0 + (j as f64 + 0.5) * seg.h;
    midpoint::<NZ, CAP, M>(model, layout, y, &mut xv[..3 * layout.k], ends, seg.h, vf)
        .map(|r| (r, t))
        .map_err(|e| model_error(e, t, iteration))
}

/// `|zeta_d' - s(zeta_d, xi_d, v_ff)|_inf` at the middle of an interval of length `h` whose ends
/// are `[zeta_0, zeta_1, s_0, s_1]` (`s_1` the left limit), with `y` the trajectory's sample
/// `(y, y', y'')` there (gathered into the scratch `xv`); NaN if any entry is. The interpolant
/// and the model's output live in local arrays rather than in heap buffers: the compiler cannot
/// tell heap buffers from the grid's records, and checking for overlap at every midpoint cost
/// more than the interpolation.
#[inline(always)]
fn midpoint<const NZ: usize, const CAP: usize, M: MechanicalModel + ?Sized>(
    model: &M,
    layout: &Layout,
    y: &[f64],
    xv: &mut [f64],
    ends: [&[f64]; 4],
    h: f64,
    vf: &[f64],
) -> Result<f64, EvalError> {
    let nz = if NZ > 0 { NZ } else { layout.nz };
    fill_record(layout, y, xv);
    let (xi, v) = xv.split_at(2 * layout.k);
    let (mut z, mut zd, mut s) = ([0.0; CAP], [0.0; CAP], [0.0; CAP]);
    hermite_midpoint(ends, h, &mut z[..nz], &mut zd[..nz]);
    model.internal_dynamics(&z[..nz], xi, v, vf, &mut s[..nz])?;
    let mut r = 0.0f64;
    let mut nan = false;
    for (a, b) in zd[..nz].iter().zip(&s[..nz]) {
        let d = (a - b).abs();
        // Plain comparisons (not `f64::max`, whose NaN handling is slow); a NaN is recorded as
        // the worst residual.
        nan |= d.is_nan();
        if d > r {
            r = d;
        }
    }
    Ok(if nan { f64::NAN } else { r })
}

/// The Hermite interpolant through `(y0, d0)` and `(y1, d1)` (`[y0, y1, d0, d1]`) at the middle
/// of an interval of length `h`: value into `z`, derivative into `zd`. Every slice is cut to
/// `z.len()` first, so that once inlined with a constant length the loop has no bounds checks
/// and keeps `h` in a register.
#[inline(always)]
fn hermite_midpoint([y0, y1, d0, d1]: [&[f64]; 4], h: f64, z: &mut [f64], zd: &mut [f64]) {
    let n = z.len();
    let (y0, y1, d0, d1, zd) = (&y0[..n], &y1[..n], &d0[..n], &d1[..n], &mut zd[..n]);
    for l in 0..n {
        z[l] = 0.5 * (y0[l] + y1[l]) + 0.125 * h * (d0[l] - d1[l]);
        zd[l] = 1.5 * (y1[l] - y0[l]) / h - 0.25 * (d0[l] + d1[l]);
    }
}

/// The largest midpoint residual so far and its time.
#[derive(Clone, Copy, Debug)]
struct Worst {
    r: f64,
    t: f64,
}

impl Worst {
    /// Before any interval: below every residual.
    const NONE: Worst = Worst {
        r: -1.0,
        t: f64::NAN,
    };

    /// Keeps the residual `r` at `t` if it is worse: a NaN is the worst of all and, once
    /// recorded, stays (a plain `!(r <= worst)` would let the next interval replace it).
    fn keep(&mut self, (r, t): (f64, f64)) {
        if !self.r.is_nan() && !(r <= self.r) {
            *self = Worst { r, t };
        }
    }

    fn into_pair(self) -> (f64, f64) {
        (self.r, self.t)
    }
}

#[cfg(test)]
mod tests {
    use super::Worst;

    fn after(residuals: &[f64]) -> (f64, f64) {
        let mut worst = Worst::NONE;
        for (i, &r) in residuals.iter().enumerate() {
            worst.keep((r, i as f64));
        }
        worst.into_pair()
    }

    #[test]
    fn a_nan_residual_is_the_worst_and_stays() {
        assert_eq!(after(&[1.0, 2.0, 0.5]), (2.0, 1.0));
        let (r, t) = after(&[1.0, f64::NAN, 5.0, f64::NAN]);
        assert!(r.is_nan() && t == 1.0);
        assert_eq!(after(&[0.0]), (0.0, 0.0));
        assert!(after(&[]).1.is_nan());
    }
}
