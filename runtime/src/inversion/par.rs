//! Data parallelism over grid nodes: every per-node pass (sampling `Y_d`, evaluating the model,
//! interpolating, checking) is independent across nodes, so the nodes are cut into blocks of
//! [`BLOCK`] consecutive nodes, each written only by the thread that claims it. The blocks do not
//! depend on the number of threads, and nor do the results.
//!
//! Why blocks claimed one by one from a shared queue rather than one fixed range per thread, and
//! why threads of rayon's pool rather than threads spawned per pass: on the two-vCPU VM this was
//! measured on, a thread started or woken while the other vCPU idles often does not run there for
//! up to a scheduler tick (4 ms), but queues behind the thread that woke it. With fixed ranges
//! the pass then took as long as both ranges one after the other, plus the spawn; spawning per
//! pass (10 passes per inversion) made 2 threads 2.3 times slower than 1. Now the calling thread
//! claims blocks until none are left, and a helper that turns up late only takes what is left:
//! a pass is never much slower than on one thread. Pool threads stay alive between passes
//! (no spawn), and nest with callers that already run inversions on rayon's pool.

use std::ops::Range;
use std::sync::Mutex;

/// Nodes per block: about 20-50 µs of work per pass, long enough that claiming a block (one
/// uncontended lock) costs nothing, short enough that a helper arriving late still finds some.
pub(crate) const BLOCK: usize = 4096;

/// Nodes below which a pass runs on the calling thread whatever the setting: waking a helper
/// costs tens of microseconds (and often more on a VM), as much as a small pass's work. The
/// coarse grid of the paper's ellipse (10,035 nodes, about 70 µs per pass) stays below it.
pub(crate) const MIN_PARALLEL: usize = 4 * BLOCK;

/// The threads a pass over `n` items runs on when `threads` are asked for: 1 below
/// [`MIN_PARALLEL`]. Passes with 1 take the fused single-thread paths.
pub(crate) fn threads_for(threads: usize, n: usize) -> usize {
    if n < MIN_PARALLEL { 1 } else { threads.max(1) }
}

/// Runs `f(range, chunk)` for contiguous ranges of `0..n` covering all of it, where `chunk` is
/// the part of `out` (`stride` entries per item) for that range; with `threads > 1` and enough
/// items, blocks of [`BLOCK`] items on the calling thread and up to `threads - 1` helpers from
/// rayon's pool. Returns the results in range order.
pub(crate) fn for_chunks<T, R, F>(
    threads: usize,
    n: usize,
    out: &mut [T],
    stride: usize,
    f: F,
) -> Vec<R>
where
    T: Send,
    R: Send,
    F: Fn(Range<usize>, &mut [T]) -> R + Sync,
{
    let out = &mut out[..n * stride];
    if threads_for(threads, n) <= 1 {
        return vec![f(0..n, out)];
    }
    let blocks = n.div_ceil(BLOCK);
    let queue = Mutex::new(out.chunks_mut(BLOCK * stride.max(1)).enumerate());
    let done: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(blocks));
    // Claims blocks until the queue is empty. A panic in `f` poisons neither lock while held:
    // both are released before `f` runs or after it returns.
    let work = || {
        let mut mine = Vec::new();
        loop {
            let next = queue.lock().unwrap_or_else(|e| e.into_inner()).next();
            let Some((b, chunk)) = next else { break };
            let range = b * BLOCK..((b + 1) * BLOCK).min(n);
            mine.push((b, f(range, chunk)));
        }
        done.lock().unwrap_or_else(|e| e.into_inner()).extend(mine);
    };
    // A panic in a helper (a bug in a model or here) is re-raised here once the scope ends.
    rayon::in_place_scope(|scope| {
        for _ in 1..threads.min(blocks) {
            scope.spawn(|_| work());
        }
        work();
    });
    let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
    done.sort_unstable_by_key(|&(b, _)| b);
    done.into_iter().map(|(_, r)| r).collect()
}

/// The number of threads `threads` asks for (`0`: as many as the machine offers, at most 8).
pub(crate) fn resolve(threads: usize) -> usize {
    if threads > 0 {
        threads
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get().min(8))
    }
}
