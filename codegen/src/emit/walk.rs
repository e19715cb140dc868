//! The nodes of a function as emission meets them: the walk in emission order, how often each
//! node is used, and the thread's pool of zeroed per-node maps.

use std::cell::Cell;

use symbolic::{Expr, Node, Rational};
pub(super) use symbolic::{NodeMap, NodeSet};

thread_local! {
    /// Maps of zeros, kept for the thread: a model's functions are emitted one after another, and
    /// each would otherwise zero maps the arena's size afresh.
    static ZEROED: Cell<Vec<NodeMap<u32>>> = Cell::default();
}

/// A map of zeros from the thread's pool, to go back with [`give_back`].
pub(super) fn zeroed() -> NodeMap<u32> {
    let mut pool = ZEROED.take();
    let map = pool.pop().unwrap_or_default();
    ZEROED.set(pool);
    map
}

/// Puts a map from [`zeroed`] back in the pool, once zero again at `set`, the nodes it was set at.
pub(super) fn give_back(mut map: NodeMap<u32>, set: impl IntoIterator<Item = Expr>) {
    for e in set {
        *map.get_mut(e) = 0;
    }
    let mut pool = ZEROED.take();
    pool.push(map);
    ZEROED.set(pool);
}

/// Calls `f` on the operands of a node as the emitted code uses them: a half-integer power
/// `b^(k/2)` is computed from the node `sqrt(b)`, so that all powers of one square root share it.
/// (A callback, not a list: this runs several times per node of every function.)
fn for_each_emit_child(e: Expr, present: &NodeSet, mut f: impl FnMut(Expr)) {
    // The operands are visited under the node's borrow, the square root (which may be a node to
    // make) after it.
    let half_power = e.with_node(|n| {
        let half = match n {
            Node::Pow(b, x) => x
                .as_num()
                .filter(|r| r.denom() == 2 && *r != Rational::HALF)
                .map(|r| (*b, r)),
            _ => None,
        };
        if half.is_none() {
            symbolic::for_each_child(n, &mut f);
        }
        half
    });
    if let Some((b, r)) = half_power {
        f(symbolic::sqrt(b));
        if let Some(rec) = reciprocal_partner(b, r, present) {
            f(rec);
        }
    }
}

/// For `b^-(2j+1)/2`, the power `b^-(j+1)` if the function computes it anyway: then
/// `b^-(2j+1)/2 = sqrt(b) * b^-(j+1)` costs a multiplication instead of a division.
pub(super) fn reciprocal_partner(b: Expr, r: Rational, present: &NodeSet) -> Option<Expr> {
    if !r.is_negative() || r.denom() != 2 {
        return None;
    }
    let j1 = (-r.numer() + 1) / 2;
    let rec = symbolic::pow(b, symbolic::num(Rational::int(-j1)));
    present.get(rec).then_some(rec)
}

/// Appends to `out` the nodes below `root` (and `root`) not yet in `visited`, children first;
/// marks them visited, and counts in `counts` the uses of its operands by each node it appends
/// (each node is expanded once, so that these are all its uses). `stack` is scratch space, empty
/// between calls.
fn unvisited_post_order(
    root: Expr,
    visited: &mut NodeSet,
    present: &NodeSet,
    stack: &mut Vec<(Expr, bool)>,
    out: &mut Vec<Expr>,
    counts: &mut NodeMap<u32>,
) {
    stack.push((root, false));
    while let Some((e, expanded)) = stack.pop() {
        if expanded {
            out.push(e);
        } else if visited.insert(e) {
            stack.push((e, true));
            // Pushed in reverse, so that the first operand is visited first.
            let first = stack.len();
            for_each_emit_child(e, present, |c| {
                *counts.get_mut(c) += 1;
                if !visited.get(c) {
                    stack.push((c, false));
                }
            });
            stack[first..].reverse();
        }
    }
}

/// Every node of a function in the order emission meets them: children first, each once, root by
/// root; `ends[i]` is where the nodes that root `i` is the first to need end.
pub(super) struct Walk {
    pub(super) nodes: Vec<Expr>,
    ends: Vec<usize>,
    /// How often each node is referenced (by parents in the DAG, and by the roots); from the
    /// thread's pool of maps (every node counted is one of `nodes`).
    pub(super) counts: NodeMap<u32>,
}

impl Drop for Walk {
    fn drop(&mut self) {
        give_back(std::mem::take(&mut self.counts), self.nodes.iter().copied());
    }
}

impl Walk {
    /// The walk, and the use counts it meets on the way (one pass over the nodes, not two).
    pub(super) fn new(roots: &[Expr], present: &NodeSet, size: usize) -> Walk {
        // The walk meets the present nodes, and the few square roots it may make beyond them.
        let mut visited = NodeSet::with_room(present.room());
        let mut nodes = Vec::with_capacity(size);
        let mut stack = Vec::new();
        let mut counts = zeroed();
        let ends = roots
            .iter()
            .map(|&r| {
                *counts.get_mut(r) += 1;
                unvisited_post_order(
                    r,
                    &mut visited,
                    present,
                    &mut stack,
                    &mut nodes,
                    &mut counts,
                );
                nodes.len()
            })
            .collect();
        Walk {
            nodes,
            ends,
            counts,
        }
    }

    /// The nodes each root is the first to need, root by root.
    pub(super) fn segments(&self) -> impl Iterator<Item = &[Expr]> {
        let starts = std::iter::once(0).chain(self.ends.iter().copied());
        starts.zip(&self.ends).map(|(s, &e)| &self.nodes[s..e])
    }

    /// How often each node is referenced, counted again from the walk's nodes: what `counts`
    /// must be.
    #[cfg(test)]
    pub(super) fn recount(&self, roots: &[Expr], present: &NodeSet) -> NodeMap<u32> {
        let mut counts = NodeMap::new();
        for &e in &self.nodes {
            for_each_emit_child(e, present, |c| *counts.get_mut(c) += 1);
        }
        for &r in roots {
            *counts.get_mut(r) += 1;
        }
        counts
    }
}

#[cfg(test)]
mod tests {
    use symbolic::{Symbol, post_order};

    use super::*;

    #[test]
    fn the_walk_counts_the_uses_a_recount_finds() {
        // Shared operands, repeated roots, and half-integer powers (whose operand is the square
        // root's node, made on the way) with and without their reciprocal partner.
        let [x, y, z] = ["x", "y", "z"].map(|n| Symbol::coordinate(n).expr());
        let half = |n: i128| symbolic::num(Rational::new(n, 2).unwrap_or(Rational::ONE));
        let h = x * x + y * y;
        let roots = vec![
            symbolic::pow(h, half(3)) * z,
            symbolic::pow(h, half(-3)) + h.recip().powi(2) * y,
            symbolic::pow(h, half(-1)) * x + h.recip(),
            h,
            z * x + symbolic::pow(z + y, half(5)),
            h,
        ];
        let order = post_order(&roots);
        let mut present = NodeSet::new();
        order.iter().for_each(|&e| *present.get_mut(e) = true);
        let walk = Walk::new(&roots, &present, order.len());
        let recount = walk.recount(&roots, &present);
        assert!(walk.nodes.iter().any(|&e| walk.counts.get(e) >= 3));
        for &e in walk.nodes.iter().chain(&order) {
            assert_eq!(walk.counts.get(e), recount.get(e), "{e:?}");
        }
    }
}
