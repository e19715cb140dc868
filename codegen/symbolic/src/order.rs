//! The canonical order of operands: a total order on expressions that depends only on their
//! structure and symbol names, never on arena positions, so that the same expression built in any
//! order sorts (and therefore prints and emits) the same way.

use std::cmp::Ordering;

use crate::graph::{Expr, Node, Symbol, SymbolKind, View, with_view};
use crate::rational::Rational;

fn kind_rank(k: SymbolKind) -> (u8, u8) {
    match k {
        SymbolKind::Parameter => (0, 0),
        SymbolKind::Time => (1, 0),
        SymbolKind::Coordinate { order } => (2, order),
        SymbolKind::Input => (3, 0),
        SymbolKind::Disturbance => (4, 0),
        SymbolKind::Free => (5, 0),
    }
}

/// Compares two symbols: by kind (parameters first), then by name, then by derivative order.
pub fn cmp_symbols(a: Symbol, b: Symbol) -> Ordering {
    if a == b {
        return Ordering::Equal;
    }
    with_view(|v| cmp_symbols_in(v, a, b))
}

/// Sorts symbols by [`cmp_symbols`], in one borrow of the arena.
pub(crate) fn sort_symbols(symbols: &mut [Symbol]) {
    if symbols.len() < 2 {
        return;
    }
    with_view(|v| symbols.sort_by(|a, b| cmp_symbols_in(v, *a, *b)));
}

/// The start of a symbol's place in the canonical order, so that most comparisons of symbols are
/// one comparison of integers: the rank of its kind, then the first seven bytes of its name,
/// padded with zeros. Where two keys differ they are ordered as the symbols are (a name that ends
/// within the seven bytes is a prefix of the other, or differs from it there); equal keys decide
/// nothing.
pub(crate) fn symbol_key(name: &str, kind: SymbolKind) -> u64 {
    let mut bytes = [0u8; 8];
    bytes[0] = kind_rank(kind).0;
    for (slot, &b) in bytes[1..].iter_mut().zip(name.as_bytes()) {
        *slot = b;
    }
    u64::from_be_bytes(bytes)
}

fn cmp_symbols_in(v: &View<'_>, a: Symbol, b: Symbol) -> Ordering {
    if a == b {
        return Ordering::Equal;
    }
    let (ka, kb) = (v.symbol_key(a), v.symbol_key(b));
    if ka != kb {
        return ka.cmp(&kb);
    }
    let ((na, ka), (nb, kb)) = (v.symbol(a), v.symbol(b));
    let (ka, kb) = (kind_rank(ka), kind_rank(kb));
    ka.0.cmp(&kb.0)
        .then_with(|| na.cmp(nb))
        .then(ka.1.cmp(&kb.1))
}

/// The rank of a product among the kinds of node.
const MUL_RANK: u8 = 3;

fn node_rank(n: &Node) -> u8 {
    match n {
        Node::Num(_) => 0,
        Node::Sym(_) => 1,
        Node::Pow(..) => 2,
        Node::Mul(_) => MUL_RANK,
        Node::Add(_) => 4,
        Node::Call(..) => 5,
        Node::Atan2(..) => 6,
    }
}

/// The canonical total order on expressions. Equal handles compare equal at once; otherwise the
/// nodes' keys decide where they differ ([`node_key`]), and else the comparison walks the two
/// structures.
pub fn cmp_exprs(a: Expr, b: Expr) -> Ordering {
    if a == b {
        return Ordering::Equal;
    }
    // One borrow of the arena for the whole walk: this runs inside every sort of every sum and
    // product, so it must not clone nodes or look up the thread-local per step.
    with_view(|v| cmp_in(v, a, b))
}

/// Sorts `items` by the canonical order of `key`, stably, in one borrow of the arena (rather than
/// one per comparison, as sorting with [`cmp_exprs`] would).
pub(crate) fn sort_canonical_by_key<T>(items: &mut [T], key: impl Fn(&T) -> Expr) {
    if items.len() < 2 {
        return;
    }
    with_view(|v| items.sort_by(|a, b| cmp_in(v, key(a), key(b))));
}

/// Compares the rests of two terms given by their factors (one factor: that expression; more:
/// their product) as [`cmp_exprs`] compares the rests themselves, without building them.
pub(crate) fn cmp_factor_lists(v: &View<'_>, a: &[Expr], b: &[Expr]) -> Ordering {
    match (a, b) {
        ([x], [y]) => cmp_in(v, *x, *y),
        // A single factor is never itself a product.
        ([x], _) => node_rank(v.node(*x)).cmp(&MUL_RANK),
        (_, [y]) => MUL_RANK.cmp(&node_rank(v.node(*y))),
        _ => cmp_lists::<true>(v, a, b),
    }
}

fn cmp_lists<const KEYS: bool>(v: &View<'_>, x: &[Expr], y: &[Expr]) -> Ordering {
    for (p, q) in x.iter().zip(y.iter()) {
        let c = walk::<KEYS>(v, *p, *q);
        if c != Ordering::Equal {
            return c;
        }
    }
    x.len().cmp(&y.len())
}

fn cmp_in(v: &View<'_>, a: Expr, b: Expr) -> Ordering {
    walk::<true>(v, a, b)
}

/// The canonical order, decided by the nodes' keys ([`node_key`]) wherever they differ (`KEYS`),
/// or always by walking the structures: the walk is the definition, the keys what every
/// comparison uses, and the tests hold one to the other.
#[inline]
fn walk<const KEYS: bool>(v: &View<'_>, a: Expr, b: Expr) -> Ordering {
    if a == b {
        return Ordering::Equal;
    }
    if KEYS {
        let (ka, kb) = (v.key(a), v.key(b));
        if ka != kb {
            return ka.cmp(&kb);
        }
    }
    walk_nodes::<KEYS>(v, a, b)
}

/// [`walk`] past the handles and keys: apart, so that the comparisons the keys decide do not pay
/// for this one's registers.
#[inline(never)]
fn walk_nodes<const KEYS: bool>(v: &View<'_>, a: Expr, b: Expr) -> Ordering {
    let (na, nb) = (v.node(a), v.node(b));
    let r = node_rank(na).cmp(&node_rank(nb));
    if r != Ordering::Equal {
        return r;
    }
    match (na, nb) {
        (Node::Num(x), Node::Num(y)) => x.cmp(y),
        (Node::Sym(x), Node::Sym(y)) => cmp_symbols_in(v, *x, *y),
        (Node::Pow(b1, e1), Node::Pow(b2, e2)) => {
            walk::<KEYS>(v, *b1, *b2).then_with(|| walk::<KEYS>(v, *e1, *e2))
        }
        (Node::Mul(x), Node::Mul(y)) | (Node::Add(x), Node::Add(y)) => cmp_lists::<KEYS>(v, x, y),
        (Node::Call(f, x), Node::Call(g, y)) => f.cmp(g).then_with(|| walk::<KEYS>(v, *x, *y)),
        (Node::Atan2(y1, x1), Node::Atan2(y2, x2)) => {
            walk::<KEYS>(v, *y1, *y2).then_with(|| walk::<KEYS>(v, *x1, *x2))
        }
        _ => unreachable!("nodes of equal rank have the same variant"),
    }
}

/// How many bits at the top of a [`node_key`] hold the rank of the node's kind.
const RANK_BITS: u32 = 3;

// A function's key packs it into `RANK_BITS` bits, in declaration order (its derived `Ord`).
const _: () = assert!((crate::graph::Func::Ln as u64) < 1 << RANK_BITS);

/// The start of a node's place in the canonical order, made once, when the node is interned, from
/// the keys of its children: the rank of its kind, then the key of what the order compares first
/// (the symbol, the base, the first operand, the function and its argument), shifted down to make
/// room. Shifting keeps the order of keys (it may only make two of them equal), so where two
/// nodes' keys differ they are ordered as the nodes are; equal keys decide nothing.
pub(crate) fn node_key(
    node: &Node,
    key: impl Fn(Expr) -> u64,
    symbol_key: impl Fn(Symbol) -> u64,
) -> u64 {
    let below = |k: u64| k >> RANK_BITS;
    let first = match node {
        Node::Num(r) => number_key(*r),
        Node::Sym(s) => below(symbol_key(*s)),
        Node::Pow(base, _) => below(key(*base)),
        Node::Mul(operands) | Node::Add(operands) => below(key(operands[0])),
        Node::Call(f, x) => (*f as u64) << (64 - 2 * RANK_BITS) | below(below(key(*x))),
        Node::Atan2(y, _) => below(key(*y)),
    };
    u64::from(node_rank(node)) << (64 - RANK_BITS) | first
}

/// The integer part of `r` (rounded down, which never reverses an order), clamped and offset
/// into the bits below a rank.
fn number_key(r: Rational) -> u64 {
    const HALF: i128 = 1 << (63 - RANK_BITS);
    let floor = r.numer().div_euclid(r.denom());
    u64::try_from(floor.clamp(-HALF, HALF - 1) + HALF).expect("clamped to be non-negative")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::tests::Lcg;
    use crate::ops::{atan2, num, sum};

    #[test]
    fn keys_order_nodes_as_the_walk_does() {
        // Terms, factors and sums of them, numbers from -big to big (whose keys clamp) and
        // fractions that share an integer part, so that keys both decide and tie.
        let mut rng = Lcg(31);
        let (x, y) = (Symbol::coordinate("x").expr(), Symbol::free("y").expr());
        let mut exprs: Vec<Expr> = vec![
            atan2(x, y),
            atan2(x, x.sin()),
            atan2(y, x),
            x.cos(),
            x.exp(),
            y.ln(),
            x.tan(),
            x.sin(),
        ];
        for _ in 0..300 {
            let e = match rng.below(4) {
                0 => rng.term(),
                1 => sum([rng.term(), rng.term()]),
                _ => num(rng.rational()),
            };
            exprs.push(e);
        }
        let mut decided = 0;
        with_view(|v| {
            for &a in &exprs {
                for &b in &exprs {
                    let by_walk = walk::<false>(v, a, b);
                    assert_eq!(walk::<true>(v, a, b), by_walk, "{a:?} {b:?}");
                    if v.key(a) != v.key(b) {
                        decided += 1;
                        assert_eq!(v.key(a).cmp(&v.key(b)), by_walk, "{a:?} {b:?}");
                    }
                }
            }
        });
        assert!(decided > exprs.len() * exprs.len() / 2, "{decided}");
    }

    #[test]
    fn symbol_keys_order_symbols_as_their_names_do() {
        // Prefixes of one another, names that agree in their first seven bytes, and bytes that
        // sort below every letter.
        let names: Vec<&str> =
            "a ab abc abcdefg abcdefgh abcdefgi abcdefg_long b B x x_dot m_s1 m_s11"
                .split(' ')
                .chain(["\u{e9}t\u{e9}", "a\u{0}", "a\u{0}b"])
                .collect();
        let kinds = [
            SymbolKind::Parameter,
            SymbolKind::Coordinate { order: 0 },
            SymbolKind::Coordinate { order: 1 },
            SymbolKind::Free,
        ];
        let symbols: Vec<Symbol> = names
            .iter()
            .flat_map(|n| kinds.iter().map(move |&k| Symbol::new(n, k)))
            .collect();
        let by_fields = |s: Symbol| {
            let rank = kind_rank(s.kind());
            (rank.0, s.name(), rank.1)
        };
        for &a in &symbols {
            for &b in &symbols {
                assert_eq!(
                    cmp_symbols(a, b),
                    by_fields(a).cmp(&by_fields(b)),
                    "{a:?} {b:?}"
                );
            }
        }
    }
}
