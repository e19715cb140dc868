//! Substitution and traversal: replacing subexpressions, rebuilding through the canonical
//! constructors, and asking which symbols an expression depends on.

use std::cell::RefCell;
use std::rc::Rc;

use rustc_hash::FxHashMap;

use crate::graph::{Expr, Node, Symbol};
use crate::ops::{atan2, call, pow, product, sum};

/// Rebuilds `e` bottom-up with `f` applied to every node after its children were rebuilt; `f`
/// returns `None` to keep the rebuilt node. Memoized, so shared subexpressions are visited once.
///
/// `f` sees the rebuilt nodes, which simplification may have turned into anything (a replaced
/// `q` in `q^2` may make it a symbol); [`substitute`] therefore does not go through here.
pub fn rewrite(e: Expr, f: &mut impl FnMut(Expr) -> Option<Expr>) -> Expr {
    fn go(
        e: Expr,
        f: &mut impl FnMut(Expr) -> Option<Expr>,
        memo: &mut FxHashMap<Expr, Expr>,
    ) -> Expr {
        if let Some(&r) = memo.get(&e) {
            return r;
        }
        let rebuilt = match &*e.shared() {
            &Node::Num(_) | &Node::Sym(_) => e,
            Node::Add(ts) => sum(ts.iter().map(|&t| go(t, f, memo)).collect::<Vec<_>>()),
            Node::Mul(fs) => product(fs.iter().map(|&t| go(t, f, memo)).collect::<Vec<_>>()),
            &Node::Pow(b, x) => pow(go(b, f, memo), go(x, f, memo)),
            &Node::Call(h, x) => call(h, go(x, f, memo)),
            &Node::Atan2(y, x) => atan2(go(y, f, memo), go(x, f, memo)),
        };
        let r = f(rebuilt).unwrap_or(rebuilt);
        memo.insert(e, r);
        r
    }
    go(e, f, &mut FxHashMap::default())
}

/// Replaces each symbol found in `map` by its expression, everywhere in `e`, simultaneously: a
/// replacement is never itself substituted into, even when simplification turns it into a symbol
/// of `map` (with `{q: sqrt(a), a: 0}`, `q^2` becomes `a`, not `0`).
pub fn substitute(e: Expr, map: &FxHashMap<Symbol, Expr>) -> Expr {
    fn go(e: Expr, map: &FxHashMap<Symbol, Expr>, memo: &mut FxHashMap<Expr, Expr>) -> Expr {
        if let Some(&r) = memo.get(&e) {
            return r;
        }
        let r = match &*e.shared() {
            Node::Num(_) => e,
            Node::Sym(s) => map.get(s).copied().unwrap_or(e),
            Node::Add(ts) => sum(ts.iter().map(|&t| go(t, map, memo)).collect::<Vec<_>>()),
            Node::Mul(fs) => product(fs.iter().map(|&t| go(t, map, memo)).collect::<Vec<_>>()),
            &Node::Pow(b, x) => pow(go(b, map, memo), go(x, map, memo)),
            &Node::Call(h, x) => call(h, go(x, map, memo)),
            &Node::Atan2(y, x) => atan2(go(y, map, memo), go(x, map, memo)),
        };
        memo.insert(e, r);
        r
    }
    if map.is_empty() {
        return e;
    }
    go(e, map, &mut FxHashMap::default())
}

/// Every node reachable from `roots`, children before parents, each once, in a deterministic order
/// (depth-first, children in canonical order).
pub fn post_order(roots: &[Expr]) -> Vec<Expr> {
    // One borrow of the arena for the whole walk: no per-node lookup of the thread-local, and no
    // list of children allocated per node.
    crate::graph::with_view(|view| post_order_in(view, roots))
}

fn post_order_in(view: &crate::graph::View<'_>, roots: &[Expr]) -> Vec<Expr> {
    // Marks by arena position, which decide nothing in the order: a flag per node costs less
    // than hashing each one into a set that grows from empty.
    let mut seen = vec![false; view.len()];
    let mut out = Vec::new();
    let mut stack: Vec<(Expr, bool)> = roots.iter().rev().map(|&r| (r, false)).collect();
    while let Some((e, expanded)) = stack.pop() {
        if expanded {
            out.push(e);
            continue;
        }
        if std::mem::replace(&mut seen[e.index()], true) {
            continue;
        }
        stack.push((e, true));
        let mut push = |c: Expr| {
            if !seen[c.index()] {
                stack.push((c, false));
            }
        };
        match view.node(e) {
            Node::Num(_) | Node::Sym(_) => {}
            Node::Add(xs) | Node::Mul(xs) => xs.iter().rev().for_each(|&c| push(c)),
            &Node::Pow(a, b) | &Node::Atan2(a, b) => {
                push(b);
                push(a);
            }
            &Node::Call(_, x) => push(x),
        }
    }
    out
}

/// The direct operands of a node.
pub fn children(e: Expr) -> Vec<Expr> {
    e.peek(|n| match n {
        Node::Num(_) | Node::Sym(_) => Vec::new(),
        Node::Add(xs) | Node::Mul(xs) => xs.to_vec(),
        Node::Pow(a, b) | Node::Atan2(a, b) => vec![*a, *b],
        Node::Call(_, x) => vec![*x],
    })
}

/// The symbols `e` depends on, in canonical symbol order.
pub fn free_symbols(e: Expr) -> Vec<Symbol> {
    free_symbols_where(e, |_| true)
}

/// The symbols `e` depends on that `keep` accepts, in canonical symbol order: filtered before
/// they are sorted, so that a caller after a few of many symbols (a program's temporaries) does
/// not pay for ordering the rest.
pub fn free_symbols_where(e: Expr, keep: impl FnMut(&Symbol) -> bool) -> Vec<Symbol> {
    let mut v: Vec<Symbol> = symbol_set(e).iter().copied().filter(keep).collect();
    crate::order::sort_symbols(&mut v);
    v
}

/// Whether `e` depends on `s`.
pub fn depends_on(e: Expr, s: Symbol) -> bool {
    symbol_set(e).binary_search(&s).is_ok()
}

/// Symbol sets by arena position, `None` where not computed yet: a memo of every node below the
/// expressions asked about is dense, and indexing costs less than hashing.
type SymbolSets = Vec<Option<Rc<[Symbol]>>>;

/// The symbols under `e`, ordered by handle (a set, not an output order). Remembered per node for
/// the thread, children first, so that the many questions code generation asks about expressions
/// that share most of their nodes visit each node once.
fn symbol_set(e: Expr) -> Rc<[Symbol]> {
    thread_local! {
        static MEMO: RefCell<SymbolSets> = const { RefCell::new(Vec::new()) };
    }
    if let Some(r) = MEMO.with(|m| m.borrow().get(e.index()).cloned().flatten()) {
        return r;
    }
    let mut memo = MEMO.with(|m| std::mem::take(&mut *m.borrow_mut()));
    crate::graph::with_view(|view| {
        memo.resize(view.len(), None);
        fill_symbol_sets(view, e, &mut memo);
    });
    let r = memo[e.index()].clone().unwrap_or_default();
    MEMO.with(|m| *m.borrow_mut() = memo);
    r
}

/// Computes the symbol set of `root` and of every node below it not yet in `memo`, which has a
/// slot for every node.
fn fill_symbol_sets(view: &crate::graph::View<'_>, root: Expr, memo: &mut SymbolSets) {
    let mut stack = vec![(root, false)];
    // One list for every node's set, copied out once complete.
    let mut set: Vec<Symbol> = Vec::new();
    while let Some((e, expanded)) = stack.pop() {
        if memo[e.index()].is_some() {
            continue;
        }
        let node = view.node(e);
        if !expanded {
            stack.push((e, true));
            for_each_child(node, |c| {
                if memo[c.index()].is_none() {
                    stack.push((c, false));
                }
            });
            continue;
        }
        set.clear();
        if let Node::Sym(s) = node {
            set.push(*s);
        }
        // The largest operand's set, shared when it is the whole set (`x^2` has the symbols of
        // `x`, `3 x y` those of `x y`): most nodes add no symbol to their operands'.
        let mut largest: Option<&Rc<[Symbol]>> = None;
        for_each_child(node, |c| {
            let child = memo[c.index()].as_ref();
            if let Some(cs) = child {
                set.extend_from_slice(cs);
                if largest.is_none_or(|l| l.len() < cs.len()) {
                    largest = Some(cs);
                }
            }
        });
        set.sort_unstable();
        set.dedup();
        let shared = match largest {
            Some(l) if **l == *set => Rc::clone(l),
            _ => Rc::from(&set[..]),
        };
        memo[e.index()] = Some(shared);
    }
}

/// The operands `xs` with `f` applied to each, or `None` where `f` leaves every one as it is:
/// passes that rebuild a node from its rewritten operands mostly get them back unchanged, and
/// then no list is made (and the caller keeps the node it has).
pub fn changed_operands(xs: &[Expr], mut f: impl FnMut(Expr) -> Expr) -> Option<Vec<Expr>> {
    let (i, y) = xs.iter().enumerate().find_map(|(i, &x)| {
        let y = f(x);
        (y != x).then_some((i, y))
    })?;
    let mut out = Vec::with_capacity(xs.len());
    out.extend_from_slice(&xs[..i]);
    out.push(y);
    out.extend(xs[i + 1..].iter().map(|&x| f(x)));
    Some(out)
}

/// Calls `f` on each operand of the node `n`, in order, without collecting them ([`children`]
/// does): for passes over large graphs.
pub fn for_each_child(n: &Node, mut f: impl FnMut(Expr)) {
    match n {
        Node::Num(_) | Node::Sym(_) => {}
        Node::Add(xs) | Node::Mul(xs) => xs.iter().for_each(|&c| f(c)),
        &Node::Pow(a, b) | &Node::Atan2(a, b) => {
            f(a);
            f(b);
        }
        &Node::Call(_, x) => f(x),
    }
}

/// The number of distinct nodes reachable from `roots` (the size of the shared DAG).
pub fn dag_size(roots: &[Expr]) -> usize {
    post_order(roots).len()
}
