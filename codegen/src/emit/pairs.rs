//! Pairs of factors that several products share, each computed once.

use rustc_hash::FxHashMap;
use symbolic::{Expr, Node, Symbol, num};

use super::emitter::{Factor, factor_kind, magnitude};
use super::walk::NodeMap;
use super::worth_binding;

/// Replaces `a` and `b` in `keys` by `key`, where the first of them stood, if `keys` holds both.
/// They may be one factor twice: a number an overflow left unfolded can recur in a product.
pub(super) fn replace_pair(keys: &mut Vec<Expr>, (key, a, b): (Expr, Expr, Expr)) {
    let Some(i) = keys.iter().position(|&k| k == a) else {
        return;
    };
    if let Some(j) = (0..keys.len()).position(|j| j != i && keys[j] == b) {
        keys[i.min(j)] = key;
        keys.remove(i.max(j));
    }
}

/// Pairs of factors that several products of the function share (`(4/3) / h^2` in three pivots
/// and the Coriolis terms), chosen greedily, the most shared first: each is computed once, and
/// saves a multiplication in every product but the first. A chosen pair is a factor of its own
/// for later pairs. The factors of a product are as `Emitter::product` writes them: the
/// magnitudes of its numbers (the coefficient and any an overflow left unfolded), then every
/// factor not written as a divisor.
pub(super) fn shared_pairs(nodes: &[Expr], counts: &NodeMap<u32>) -> Vec<(Expr, Expr, Expr)> {
    let named = |f: Expr| counts.get(f) >= 2 && worth_binding(f);
    // The keys are taken under the product's borrow: a copy of its factors would be one more
    // list per product.
    let mut products: Vec<Vec<Expr>> = nodes
        .iter()
        .filter_map(|&e| {
            e.with_node(|n| {
                let Node::Mul(fs) = n else {
                    return None;
                };
                let mut keys = Vec::with_capacity(fs.len());
                for &f in fs {
                    match factor_kind(f) {
                        Factor::Number(c) => {
                            let c = magnitude(c);
                            if !c.is_one() {
                                keys.push(num(c));
                            }
                        }
                        Factor::Reciprocal(..) if !named(f) => {}
                        _ => keys.push(f),
                    }
                }
                Some(keys)
            })
        })
        .filter(|keys| keys.len() >= 2)
        .collect();
    // Room for every pair of every product: fewer, where products share them.
    let mut tally = Tally::with_room(products.iter().map(|k| k.len() * (k.len() - 1) / 2).sum());
    for keys in &products {
        tally.count(keys, true);
    }
    let mut pairs = Vec::new();
    while let Some(best) = tally.best() {
        let (a, b) = tally.pairs[best].1;
        // A key no model can name: it is never printed, only replaced by its `let`'s name.
        let key = Symbol::free(&format!("shared pair {}", pairs.len() + 1)).expr();
        for keys in &mut products {
            // Every product that holds the pair counts in its tally: none is left past zero.
            if tally.pairs[best].0 == 0 {
                break;
            }
            if keys.contains(&a) && keys.contains(&b) {
                tally.count(keys, false);
                replace_pair(keys, (key, a, b));
                tally.count(keys, true);
            }
        }
        pairs.push((key, a, b));
    }
    pairs
}

/// How many products hold each pair of factors, kept up to date as pairs are replaced. A pair is
/// found by its two handles, smaller first (an identity, not an order), and carries its factors
/// in canonical order, which breaks ties between pairs: the choice is then the same whatever
/// order the products come in, so they need no sorting.
struct Tally {
    /// Where each pair is in `pairs`.
    place: FxHashMap<(Expr, Expr), u32>,
    /// Each pair with its count: `(count, (a, b))`.
    pairs: Vec<(usize, (Expr, Expr))>,
    /// The pairs that reached a count of two, the only ones [`Tally::best`] looks at (a count
    /// grows by one at a time): most pairs are in one product only.
    shared: Vec<usize>,
}

impl Tally {
    fn with_room(room: usize) -> Tally {
        Tally {
            place: FxHashMap::with_capacity_and_hasher(room, Default::default()),
            pairs: Vec::with_capacity(room),
            shared: Vec::new(),
        }
    }

    /// Counts the pairs of one product's factors in (`add`) or out.
    fn count(&mut self, keys: &[Expr], add: bool) {
        for (i, &a) in keys.iter().enumerate() {
            for &b in &keys[i + 1..] {
                let pairs = &mut self.pairs;
                let at = *self.place.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    let canonical = symbolic::order::cmp_exprs(a, b).is_le();
                    pairs.push((0, if canonical { (a, b) } else { (b, a) }));
                    (pairs.len() - 1) as u32
                }) as usize;
                let n = &mut pairs[at].0;
                *n = if add { *n + 1 } else { n.saturating_sub(1) };
                if add && *n == 2 {
                    self.shared.push(at);
                }
            }
        }
    }

    /// The place of the pair most products share, if two do: of those tied, the first in
    /// canonical order.
    fn best(&mut self) -> Option<usize> {
        let pairs = &self.pairs;
        // Those no longer shared leave the list (one may be on it twice: that changes nothing).
        self.shared.retain(|&i| pairs[i].0 >= 2);
        self.shared.iter().copied().max_by(|&i, &j| {
            let ((n, x), (m, y)) = (pairs[i], pairs[j]);
            n.cmp(&m)
                .then_with(|| symbolic::order::cmp_exprs(y.0, x.0))
                .then_with(|| symbolic::order::cmp_exprs(y.1, x.1))
        })
    }
}

#[cfg(test)]
mod tests {
    use symbolic::{Rational, post_order};

    use super::super::walk::{NodeSet, Walk};
    use super::*;

    #[test]
    fn shared_pairs_do_not_depend_on_the_order_of_the_nodes() {
        // Products of overlapping subsets of a few factors (a coefficient, symbols, a reciprocal
        // power), so that many pairs tie on their counts and the choice rests on the tie-break.
        let xs = ["a", "b", "c", "d", "e", "f"].map(|n| Symbol::coordinate(n).expr());
        let half = num(Rational::new(1, 2).unwrap_or(Rational::ONE));
        let mut state = 7u32;
        let mut next = || {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            state >> 16
        };
        let roots: Vec<Expr> = (0..40)
            .map(|_| {
                let mut p = if next() % 3 == 0 {
                    half
                } else {
                    num(Rational::ONE)
                };
                for &x in &xs {
                    if next() % 2 == 0 {
                        p = p * x;
                    }
                }
                if next() % 4 == 0 {
                    p = p * xs[0].recip();
                }
                p + xs[next() as usize % xs.len()]
            })
            .collect();
        let order = post_order(&roots);
        let mut present = NodeSet::new();
        order.iter().for_each(|&e| *present.get_mut(e) = true);
        let walk = Walk::new(&roots, &present, order.len());
        let counts = &walk.counts;
        let pairs = |nodes: &[Expr]| -> Vec<(Expr, Expr)> {
            shared_pairs(nodes, counts)
                .into_iter()
                .map(|(_, a, b)| (a, b))
                .collect()
        };
        let forward = pairs(&order);
        assert!(forward.len() >= 3, "{forward:?}");
        let mut reversed = order.clone();
        reversed.reverse();
        assert_eq!(pairs(&reversed), forward);
        let mut rotated = order.clone();
        rotated.rotate_left(order.len() / 3);
        assert_eq!(pairs(&rotated), forward);
    }
}
