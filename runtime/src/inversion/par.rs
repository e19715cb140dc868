//! Data parallelism over grid nodes with scoped threads: every per-node pass (sampling `Y_d`,
//! evaluating the model, interpolating, checking) is independent across nodes, so the nodes are
//! split into contiguous ranges, one per thread, each writing only its own chunk. Results do not
//! depend on the number of threads.

use std::ops::Range;

/// Nodes per thread below which spawning does not pay.
const MIN_PER_THREAD: usize = 4096;

/// `0..n` split into at most `parts` contiguous ranges of (nearly) equal length.
fn ranges(n: usize, parts: usize) -> Vec<Range<usize>> {
    let parts = parts.clamp(1, n.div_ceil(MIN_PER_THREAD).max(1));
    let size = n.div_ceil(parts).max(1);
    (0..parts)
        .map(|p| (p * size).min(n)..((p + 1) * size).min(n))
        .filter(|r| !r.is_empty())
        .collect()
}

/// Runs `f(range, chunk)` for contiguous ranges of `0..n` covering all of it, where `chunk` is
/// the part of `out` (`stride` entries per item) for that range; on up to `threads` threads (the
/// calling thread takes the first range). Returns the results in range order.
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
    let parts = ranges(n, threads);
    if parts.len() <= 1 {
        return vec![f(0..n, &mut out[..n * stride])];
    }
    let mut chunks = Vec::with_capacity(parts.len());
    let mut rest = &mut out[..n * stride];
    for r in &parts {
        let (head, tail) = rest.split_at_mut(r.len() * stride);
        chunks.push(head);
        rest = tail;
    }
    std::thread::scope(|scope| {
        let f = &f;
        let mut it = parts.into_iter().zip(chunks);
        let (r0, c0) = it
            .next()
            .unwrap_or_else(|| unreachable!("at least two ranges"));
        let handles: Vec<_> = it.map(|(r, c)| scope.spawn(move || f(r, c))).collect();
        let mut results = vec![f(r0, c0)];
        for h in handles {
            // A panic in a worker is a bug in a model or here; re-raise it on this thread.
            results.push(h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)));
        }
        results
    })
}

/// [`for_chunks`] without an output array.
pub(crate) fn for_ranges<R, F>(threads: usize, n: usize, f: F) -> Vec<R>
where
    R: Send,
    F: Fn(Range<usize>) -> R + Sync,
{
    let mut none: Vec<()> = vec![(); n];
    for_chunks(threads, n, &mut none, 1, |r, _| f(r))
}

/// The number of threads `threads` asks for (`0`: as many as the machine offers, at most 8).
pub(crate) fn resolve(threads: usize) -> usize {
    if threads > 0 {
        threads
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get().min(8))
    }
}
