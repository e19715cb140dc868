//! Expressions to code: the names of a function's symbols and shared subexpressions, and the
//! code each node is written as.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use rustc_hash::{FxHashMap, FxHashSet};
use symbolic::ops::coefficient;
use symbolic::{Expr, Func, Node, Rational, Symbol, SymbolKind, num};

use super::code::{Body, Code};
use super::pairs::replace_pair;
use super::walk::{NodeMap, NodeSet, give_back, reciprocal_partner, zeroed};
use crate::names::rust_name;

/// One function's emission: the names given so far, and the pairs its products share.
pub(super) struct Emitter {
    /// The name of every node written as a variable, asked of every node written: the symbols
    /// the function mentions (by their nodes, so that a symbol is written without a look-up of
    /// its node) and the shared subexpressions bound so far. By node, the position in
    /// `name_list` plus one (0 for none); from the thread's pool of maps.
    names: NodeMap<u32>,
    /// The names `names` points to, with their nodes.
    name_list: Vec<(Expr, Rc<str>)>,
    /// Every identifier in use, so that generated names never shadow the model's.
    taken: RefCell<FxHashSet<Rc<str>>>,
    /// Every node of the function, to know which powers are computed anyway.
    present: NodeSet,
    /// Products of two factors that several products share, in the order they were chosen:
    /// `(key, a, b)`, `key` standing for `a * b` in later pairs.
    pairs: Vec<(Expr, Expr, Expr)>,
    /// By node, what it is to the pairs ([`IN_PAIR`], [`PAIR_KEY`]): most factors are in none,
    /// and a product holding fewer than two factors of pairs holds none of them.
    pair_roles: NodeMap<u8>,
    /// The names of the pairs bound so far.
    pair_names: RefCell<FxHashMap<Expr, Rc<str>>>,
    /// `let`s of pairs first needed by the statement being built, to go before it: `(name, value)`.
    pending: RefCell<Vec<(Rc<str>, Code)>>,
    /// The number of the next shared subexpression, `s{next}`.
    next: Cell<usize>,
}

impl Emitter {
    /// Names the symbols (repeats allowed): the model's own (parameters, coordinates, inputs,
    /// disturbances) keep their names; generated ones (temporaries, commanded accelerations) give
    /// way with a `_`, in canonical order, the only order a name depends on.
    pub(super) fn new(symbols: &[Symbol], present: NodeSet) -> Emitter {
        let mut em = Emitter {
            names: zeroed(),
            name_list: Vec::with_capacity(symbols.len() + present.room() / 8),
            taken: RefCell::new(FxHashSet::with_capacity_and_hasher(
                symbols.len(),
                Default::default(),
            )),
            present,
            pairs: Vec::new(),
            pair_roles: NodeMap::new(),
            pair_names: RefCell::default(),
            pending: RefCell::default(),
            next: Cell::new(1),
        };
        let (generated, model): (Vec<Symbol>, Vec<Symbol>) =
            symbols.iter().partition(|s| s.kind() == SymbolKind::Free);
        for s in model {
            let e = s.expr();
            if !em.is_named(e) {
                let name = identifier(s);
                em.taken.borrow_mut().insert(name.clone());
                em.set_name(e, name);
            }
        }
        // All of one kind, the generated symbols are in canonical order by name alone (one
        // look-up of each name, rather than two per comparison), and one name is one symbol.
        let mut generated: Vec<(Rc<str>, Symbol)> =
            generated.into_iter().map(|s| (identifier(s), s)).collect();
        generated.sort_unstable_by(|a, b| a.0.cmp(&b.0));
        generated.dedup_by(|a, b| a.1 == b.1);
        for (name, s) in generated {
            let id = em.claim(name);
            em.set_name(s.expr(), id);
        }
        em
    }

    /// `base`, or `base` with underscores appended until it is free; then marks it taken.
    fn fresh(&self, base: &str) -> Rc<str> {
        let mut taken = self.taken.borrow_mut();
        let id: Rc<str> = if taken.contains(base) {
            let mut name = base.to_string();
            while taken.contains(name.as_str()) {
                name.push('_');
            }
            Rc::from(name)
        } else {
            Rc::from(base)
        };
        taken.insert(id.clone());
        id
    }

    /// `name` itself if it is free (no copy of it), else as [`Emitter::fresh`] makes it; marks
    /// it taken.
    fn claim(&self, name: Rc<str>) -> Rc<str> {
        if self.taken.borrow().contains(&name) {
            return self.fresh(&name);
        }
        self.taken.borrow_mut().insert(name.clone());
        name
    }

    /// A fresh name for the next shared subexpression.
    pub(super) fn fresh_shared(&self) -> Rc<str> {
        let n = self.next.get();
        self.next.set(n + 1);
        // Room for the digits: growing the string from `s` alone would reallocate it.
        let mut base = String::with_capacity(8);
        base.push('s');
        crate::names::push_decimal(&mut base, n as u64);
        self.fresh(&base)
    }

    /// Statements the last expressions built need before them (the `let`s of new pairs).
    pub(super) fn take_pending(&self, body: &mut Body) {
        for (name, value) in self.pending.borrow_mut().drain(..) {
            body.bind(&name, value);
        }
    }

    /// Takes the pairs the function's products share (as [`super::pairs::shared_pairs`] chose
    /// them).
    pub(super) fn set_pairs(&mut self, pairs: Vec<(Expr, Expr, Expr)>) {
        self.pair_roles = NodeMap::with_room(self.present.room());
        for &(key, a, b) in &pairs {
            *self.pair_roles.get_mut(key) |= PAIR_KEY;
            *self.pair_roles.get_mut(a) |= IN_PAIR;
            *self.pair_roles.get_mut(b) |= IN_PAIR;
        }
        self.pairs = pairs;
    }

    /// How many pairs the function's products share.
    pub(super) fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// Every node of the function.
    pub(super) fn present(&self) -> &NodeSet {
        &self.present
    }

    /// The name bound to `e`, if any: a symbol's, or a shared subexpression's.
    fn name(&self, e: Expr) -> Option<&Rc<str>> {
        let i = self.names.get(e).checked_sub(1)?;
        self.name_list.get(i as usize).map(|(_, name)| name)
    }

    /// Binds `name` to `e`, in place of any name it had (a symbol's node too: a temporary that
    /// is a value already named takes that name).
    pub(super) fn set_name(&mut self, e: Expr, name: Rc<str>) {
        debug_assert!(e.as_num().is_none(), "a number is written as it is");
        self.name_list.push((e, name));
        *self.names.get_mut(e) = self.name_list.len() as u32;
    }

    /// Binds `name` to `e` unless it has a name already.
    pub(super) fn name_if_unnamed(&mut self, e: Expr, name: &Rc<str>) {
        if !self.is_named(e) {
            self.set_name(e, name.clone());
        }
    }

    /// Whether `e` is written as a variable. A number never is (nor worth a `let`), so that
    /// whether a node is named is asked first, before its node is looked up.
    fn is_named(&self, e: Expr) -> bool {
        self.name(e).is_some()
    }

    /// The identifier of the symbol.
    pub(super) fn symbol(&self, s: Symbol) -> Rc<str> {
        self.name(s.expr())
            .cloned()
            .unwrap_or_else(|| identifier(s))
    }
}

impl Drop for Emitter {
    fn drop(&mut self) {
        let names = std::mem::take(&mut self.names);
        give_back(names, self.name_list.iter().map(|&(e, _)| e));
    }
}

/// The symbol's Rust name ([`rust_name`]): made once per symbol for the thread, as the arena
/// that numbers the symbols is, since every function of a model names most of the same symbols.
fn identifier(s: Symbol) -> Rc<str> {
    thread_local! {
        static NAMES: RefCell<FxHashMap<Symbol, Rc<str>>> = RefCell::default();
    }
    NAMES.with(|names| {
        names
            .borrow_mut()
            .entry(s)
            .or_insert_with(|| Rc::from(rust_name(s)))
            .clone()
    })
}

/// A role in [`Emitter::pair_roles`]: a factor of a pair.
const IN_PAIR: u8 = 1;
/// A role in [`Emitter::pair_roles`]: the key that stands for a pair.
const PAIR_KEY: u8 = 2;

fn float(r: Rational) -> Code {
    let lit = |n: i128| Code::Float(n as f64);
    if r.is_integer() {
        lit(r.numer())
    } else {
        Code::paren(Code::binary(lit(r.numer()), '/', lit(r.denom())))
    }
}

pub(super) const SUM: u8 = 1;
const PRODUCT: u8 = 2;
const UNARY: u8 = 3;
const POSTFIX: u8 = 4;

impl Emitter {
    pub(super) fn expr(&self, e: Expr) -> Code {
        self.at(e, 0)
    }

    /// The code of `e` in a context that needs at least precedence `min`.
    pub(super) fn at(&self, e: Expr, min: u8) -> Code {
        let (x, prec) = self.raw(e);
        if prec < min { Code::paren(x) } else { x }
    }

    fn raw(&self, e: Expr) -> (Code, u8) {
        if let Some(name) = self.name(e) {
            return (Code::Var(name.clone()), POSTFIX);
        }
        // The node is borrowed, not cloned: a sum's or product's list would be copied.
        e.with_node(|n| match n {
            &Node::Num(r) => {
                if r.is_negative() {
                    (Code::neg(float(magnitude(r))), UNARY)
                } else {
                    (float(r), POSTFIX)
                }
            }
            &Node::Sym(s) => (Code::Var(self.symbol(s)), POSTFIX),
            Node::Add(ts) => {
                // Lead with a term that is not negated, so that `a - b` costs no negation.
                let negated = |t: Expr| !self.is_named(t) && coefficient(t).is_negative();
                let lead = ts.iter().position(|&t| !negated(t)).unwrap_or(0);
                let rest = ts.iter().enumerate().filter(|&(i, _)| i != lead);
                let mut acc: Option<Code> = None;
                for &t in ts.get(lead).into_iter().chain(rest.map(|(_, t)| t)) {
                    acc = Some(match acc {
                        None => self.at(t, SUM),
                        Some(left) if negated(t) => Code::binary(left, '-', self.at(-t, PRODUCT)),
                        Some(left) => Code::binary(left, '+', self.at(t, PRODUCT)),
                    });
                }
                (acc.unwrap_or_else(|| float(Rational::ZERO)), SUM)
            }
            Node::Mul(fs) => self.product(fs),
            &Node::Pow(b, x) => match x.as_num() {
                Some(r) if r.is_negative() => match self.root_of_reciprocal(b, r) {
                    Some(rec) => (
                        Code::method(self.at(rec, POSTFIX), "sqrt", Vec::new()),
                        POSTFIX,
                    ),
                    None => self.product(&[e]),
                },
                Some(r) => (self.positive_power(b, r), POSTFIX),
                None => (
                    Code::method(self.receiver(b), "powf", vec![self.expr(x)]),
                    POSTFIX,
                ),
            },
            &Node::Call(f, x) => {
                let name = match f {
                    Func::Sin => "sin",
                    Func::Cos => "cos",
                    Func::Tan => "tan",
                    Func::Exp => "exp",
                    Func::Ln => "ln",
                };
                (Code::method(self.receiver(x), name, Vec::new()), POSTFIX)
            }
            &Node::Atan2(y, x) => (
                Code::method(self.receiver(y), "atan2", vec![self.expr(x)]),
                POSTFIX,
            ),
        })
    }

    /// A method-call receiver: a bare literal needs its type (`2.0_f64.sqrt()`).
    fn receiver(&self, b: Expr) -> Code {
        match b.as_num() {
            Some(r) => Code::Typed(r.to_f64()),
            None => self.at(b, POSTFIX),
        }
    }

    fn positive_power(&self, b: Expr, r: Rational) -> Code {
        let powi = |x: Code, n: i128| Code::method(x, "powi", vec![Code::Int(n as i32)]);
        if let Some(n) = r.as_integer() {
            return powi(self.receiver(b), n);
        }
        if r.denom() == 2 {
            // Through the square root's own node, so that `h^3` and `1 / h` share one `sqrt`.
            let root = symbolic::sqrt(b);
            if r.numer() == 1 && !self.is_named(root) {
                return Code::method(self.receiver(b), "sqrt", Vec::new());
            }
            let rt = self.at(root, POSTFIX);
            return if r.numer() == 1 {
                rt
            } else {
                powi(rt, r.numer())
            };
        }
        Code::method(self.receiver(b), "powf", vec![float(r)])
    }

    /// For `b^(-1/2)`, the reciprocal `1 / b` if the function binds it and nothing else needs
    /// `sqrt(b)`: then `b^(-1/2)` is written `sqrt(1 / b)`, a factor rather than a divisor. That
    /// saves a division (or, alone, the multiplication of `sqrt(b) * b^-1`) on the divider, the
    /// slowest unit these functions use, which the square root occupies too: a division takes
    /// 13 cycles on the EPYC VM, a multiplication 3.
    fn root_of_reciprocal(&self, b: Expr, r: Rational) -> Option<Expr> {
        if r.checked_neg() != Some(Rational::HALF) {
            return None;
        }
        let rec = reciprocal_partner(b, r, &self.present)?;
        (self.is_named(rec) && !self.is_named(symbolic::sqrt(b))).then_some(rec)
    }

    fn product(&self, fs: &[Expr]) -> (Code, u8) {
        // `b^-(2j+1)/2` alone is cheapest as `sqrt(b) * b^-(j+1)` (a multiplication, no division);
        // next to other factors it is one more divisor, `x / sqrt(b)`, one operation instead of two.
        // Asked only of a power that has such a partner: most products have none. Both forms
        // give way to `sqrt(1 / b)` where that serves ([`Emitter::root_of_reciprocal`]).
        let alone = || {
            fs.iter().all(|f| {
                f.as_num()
                    .is_none_or(|c| c.is_one() || c.checked_neg().is_some_and(Rational::is_one))
            }) && fs.iter().filter(|f| f.as_num().is_none()).count() == 1
        };
        let mut coeff = Rational::ONE;
        // Whether the further numbers change the coefficient's sign.
        let mut flipped = false;
        // A factor is one key, or two for a power written through its square root.
        let mut up: Vec<Expr> = Vec::with_capacity(fs.len() + 1);
        // The divisors multiplied as they come, and how many there are.
        let mut down: Option<(Code, usize)> = None;
        for (i, &f) in fs.iter().enumerate() {
            // A symbol or a shared node is a factor as it is, with no look-up of its node.
            if self.is_named(f) {
                up.push(f);
                continue;
            }
            let (b, r) = match factor_kind(f) {
                Factor::Other => {
                    up.push(f);
                    continue;
                }
                Factor::Reciprocal(b, r) => (b, r),
                Factor::Number(r) => {
                    // The leading number is the coefficient, as `split_coefficient` takes it; a
                    // further one, which an overflow left unfolded, is a factor of its own: its
                    // magnitude, as `shared_pairs` counts it, its sign taken into the product's.
                    if i == 0 {
                        coeff = r;
                        // A fractional coefficient is one constant factor `(4.0 / 3.0)`, which the
                        // compiler folds, rather than a division at run time.
                        let c = magnitude(r);
                        if !c.is_one() {
                            up.push(num(c));
                        }
                    } else {
                        flipped ^= r.is_negative();
                        let m = magnitude(r);
                        if !m.is_one() {
                            up.push(num(m));
                        }
                    }
                    continue;
                }
            };
            if self.root_of_reciprocal(b, r).is_some() {
                up.push(f);
                continue;
            }
            if let Some(rec) = reciprocal_partner(b, r, &self.present).filter(|_| alone()) {
                up.push(symbolic::sqrt(b));
                up.push(rec);
                continue;
            }
            let r = magnitude(r);
            let divisor = if r.is_one() {
                self.at(b, POSTFIX)
            } else {
                self.positive_power(b, r)
            };
            down = Some(match down {
                None => (divisor, 1),
                Some((left, n)) => (Code::binary(left, '*', divisor), n + 1),
            });
        }
        let negative = coeff.is_negative() != flipped;
        let up = self.with_pairs(up);
        let numerator = join_star(up.into_iter().map(|k| self.factor(k)));
        let body = match down {
            None => numerator,
            Some((divisor, 1)) => Code::binary(numerator, '/', divisor),
            Some((divisors, _)) => Code::binary(numerator, '/', Code::paren(divisors)),
        };
        if negative {
            (Code::neg(Code::paren(body)), UNARY)
        } else {
            (body, PRODUCT)
        }
    }

    /// The factors of a product with every shared pair they hold replaced by its key, in the
    /// order the pairs were chosen (the order [`super::pairs::shared_pairs`] replaced them in).
    fn with_pairs(&self, mut keys: Vec<Expr>) -> Vec<Expr> {
        let in_pairs = keys
            .iter()
            .filter(|&&k| self.pair_roles.get(k) & IN_PAIR != 0)
            .count();
        if in_pairs < 2 {
            return keys;
        }
        for &(key, a, b) in &self.pairs {
            replace_pair(&mut keys, (key, a, b));
        }
        keys
    }

    /// One factor of a product: the coefficient, a shared pair's name, or an expression.
    fn factor(&self, k: Expr) -> Code {
        if self.pair_roles.get(k) & PAIR_KEY != 0
            && let Some(&(_, a, b)) = self.pairs.iter().find(|p| p.0 == k)
        {
            let known = self.pair_names.borrow().get(&k).cloned();
            let name = known.unwrap_or_else(|| {
                let value = Code::binary(self.factor(a), '*', self.factor(b));
                let name = self.fresh_shared();
                self.pending.borrow_mut().push((name.clone(), value));
                self.pair_names.borrow_mut().insert(k, name.clone());
                name
            });
            return Code::Var(name);
        }
        if let Some(name) = self.name(k) {
            return Code::Var(name.clone());
        }
        match k.as_num() {
            Some(r) => float(r),
            None => self.at(k, PRODUCT),
        }
    }
}

/// `|r|`; `r` itself where `-r` is past `i128`.
pub(super) fn magnitude(r: Rational) -> Rational {
    if r.is_negative() {
        r.checked_neg().unwrap_or(r)
    } else {
        r
    }
}

/// What a factor of a product is to the code written of it ([`factor_kind`]).
pub(super) enum Factor {
    /// A number: the coefficient, or one an overflow left unfolded.
    Number(Rational),
    /// `b^r` with a negative number `r`, `(b, r)`: a divisor, unless it is shared.
    Reciprocal(Expr, Rational),
    /// Anything else: a factor of the numerator.
    Other,
}

/// What the factor `f` is, in one look-up of its node (a product and the pairs it holds ask it
/// of every factor).
pub(super) fn factor_kind(f: Expr) -> Factor {
    f.with_node(|n| match *n {
        Node::Num(r) => Factor::Number(r),
        Node::Pow(b, x) => match x.as_num() {
            Some(r) if r.is_negative() => Factor::Reciprocal(b, r),
            _ => Factor::Other,
        },
        _ => Factor::Other,
    })
}

/// `x1 * x2 * ..`, `1.0` for none.
fn join_star(mut xs: impl Iterator<Item = Code>) -> Code {
    let first = xs.next().unwrap_or(Code::Float(1.0));
    xs.fold(first, |acc, x| Code::binary(acc, '*', x))
}

#[cfg(test)]
mod tests {
    use rustc_hash::FxHashMap;
    use symbolic::{Symbol, post_order, product};

    use super::super::pairs::shared_pairs;
    use super::super::walk::Walk;
    use super::*;

    /// The value of code made of variables, numbers, arithmetic and `powi`.
    fn value(code: &Code, vars: &FxHashMap<String, f64>) -> f64 {
        match code {
            Code::Var(name) => vars[&**name],
            Code::Float(x) | Code::Typed(x) => *x,
            Code::Int(n) => f64::from(*n),
            Code::Binary(operands, op) => {
                let (a, b) = (value(&operands.0, vars), value(&operands.1, vars));
                match op {
                    '+' => a + b,
                    '-' => a - b,
                    '*' => a * b,
                    _ => a / b,
                }
            }
            Code::Neg(x) => -value(x, vars),
            Code::Paren(x) => value(x, vars),
            Code::Method(x, "powi", args) => {
                let [Code::Int(n)] = args.as_slice() else {
                    panic!("{code:?}")
                };
                value(x, vars).powi(*n)
            }
            _ => panic!("{code:?}"),
        }
    }

    #[test]
    fn a_product_writes_every_number_an_overflow_left_unfolded() {
        // `2^100 * 3^70` is past i128: the product keeps both numbers (and `2^100` three times
        // over keeps three), and the code must multiply by each of them, in the pairs that
        // products share too.
        let [x, y] = ["x", "y"].map(Symbol::coordinate);
        let n = |p: i128, q: i128| num(Rational::new(p, q).unwrap_or(Rational::ONE));
        let (two, three) = (1i128 << 100, 3i128.pow(70));
        let products = [
            product([n(two, 1), n(three, 1), x.expr()]),
            product([n(two, 1), n(-three, 1), x.expr()]),
            product([n(-two, 7), n(three, 5), x.expr(), y.expr().recip()]),
            product([n(two, 1), n(two, 1), n(two, 1), x.expr().powi(2)]),
            product([n(two, 1), n(two, 1), n(two, 1), y.expr()]),
            product([n(-two, 1), n(-three, 1), y.expr().powi(-3)]),
        ];
        for p in products {
            let numbers = p.with_node(|n| match n {
                Node::Mul(fs) => fs.iter().filter(|f| f.as_num().is_some()).count(),
                _ => 0,
            });
            assert!(numbers >= 2, "{p:?}");
        }
        let order = post_order(&products);
        let mut present = NodeSet::new();
        order.iter().for_each(|&e| *present.get_mut(e) = true);
        let walk = Walk::new(&products, &present, order.len());
        let counts = &walk.counts;
        let mut em = Emitter::new(&[x, y], present);
        em.set_pairs(shared_pairs(&order, counts));
        let numbers =
            |&(_, a, b): &(Expr, Expr, Expr)| a.as_num().is_some() && b.as_num().is_some();
        assert!(em.pairs.iter().any(numbers), "{:?}", em.pairs);
        // A product with fewer than two factors of pairs skips the pairs: as replacing them all.
        let mut skipped = 0;
        for keys in [vec![x.expr()], vec![x.expr(), y.expr()]]
            .into_iter()
            .chain(em.pairs.iter().map(|&(_, a, b)| vec![a, x.expr(), b]))
        {
            let mut all = keys.clone();
            em.pairs.iter().for_each(|&p| replace_pair(&mut all, p));
            skipped += usize::from(all == keys);
            assert_eq!(em.with_pairs(keys), all);
        }
        assert!(skipped >= 2, "{skipped}");
        let env: FxHashMap<Symbol, f64> = [(x, 0.7), (y, 0.3)].into_iter().collect();
        let mut vars: FxHashMap<String, f64> =
            [("x".into(), 0.7), ("y".into(), 0.3)].into_iter().collect();
        for p in products {
            let code = em.expr(p);
            for (name, pair) in em.pending.borrow_mut().drain(..) {
                let v = value(&pair, &vars);
                vars.insert(name.to_string(), v);
            }
            let (expected, emitted) = (
                symbolic::eval(p, &env).unwrap_or(f64::NAN),
                value(&code, &vars),
            );
            assert!(
                (expected - emitted).abs() <= 1e-12 * expected.abs(),
                "{p:?}: {expected} vs {code:?}: {emitted}"
            );
        }
    }
}
