//! The canonical constructors. Every expression enters the arena through these functions, which
//! flatten sums and products, fold constants, collect like terms (`2x + 3x = 5x`) and like powers
//! (`x * x^2 = x^3`), and sort operands by [`crate::order`], so that equal expressions are equal handles.

use std::cell::RefCell;
use std::ops::{Add, Div, Mul, Neg, Sub};
use std::thread::LocalKey;

use crate::linear_map::LinearMap;

use crate::graph::{Expr, Func, Node, View, with_view};
use crate::order::{cmp_exprs, sort_canonical_by_key};
use crate::rational::{Headroom, Rational};

/// The constant `r`.
pub fn num(r: Rational) -> Expr {
    r.as_integer()
        .and_then(Expr::fixed_integer)
        .unwrap_or_else(|| Expr::intern(Node::Num(r)))
}

/// The integer constant `n`.
pub fn int(n: i64) -> Expr {
    num(Rational::int(n as i128))
}

/// The constant `p / q`; `None` when `q` is zero.
pub fn frac(p: i64, q: i64) -> Option<Expr> {
    Rational::new(p as i128, q as i128).map(num)
}

/// Zero.
pub fn zero() -> Expr {
    Expr::ZERO
}

/// One.
pub fn one() -> Expr {
    Expr::ONE
}

/// Splits a term into its numeric coefficient and the rest: `3 x y -> (3, x y)`.
pub(crate) fn split_coefficient(t: Expr) -> (Rational, Expr) {
    // Shared, not peeked: building the rest interns a node, which needs the arena mutably.
    match &*t.shared() {
        Node::Mul(fs) => match fs[0].as_num() {
            Some(c) if fs.len() == 2 => (c, fs[1]),
            Some(c) => (c, Expr::intern_product(&fs[1..])),
            None => (Rational::ONE, t),
        },
        &Node::Num(r) => (r, one()),
        _ => (Rational::ONE, t),
    }
}

/// A term as its numeric coefficient and its factors' exponents: `3 x^2 sin(y)` is `(3, [(x, 2),
/// (sin(y), 1)])`; a factor with a symbolic exponent is a base of its own, to the first power.
/// Read in one borrow of the arena, since passes that factor sums take apart every term.
///
/// The coefficient is the leading number, as in [`split_coefficient`]: a further number, one
/// that an overflow left unfolded, is a base of its own, so that no factor of the term is lost.
pub fn monomial(t: Expr) -> (Rational, Vec<(Expr, Rational)>) {
    with_view(|v| monomial_in(v, t))
}

/// [`monomial`] of each of `terms`, all read in one borrow of the arena: the terms of a sum are
/// taken apart together.
pub fn monomials(terms: &[Expr]) -> Vec<(Rational, Vec<(Expr, Rational)>)> {
    with_view(|v| terms.iter().map(|&t| monomial_in(v, t)).collect())
}

/// [`monomial`] in a borrow of the arena.
fn monomial_in(v: &View<'_>, t: Expr) -> (Rational, Vec<(Expr, Rational)>) {
    let mut coeff = None;
    let mut out = Vec::with_capacity(match v.node(t) {
        Node::Mul(fs) => fs.len(),
        _ => 1,
    });
    let mut add = |f: Expr| match v.node(f) {
        Node::Num(r) if coeff.is_none() => coeff = Some(*r),
        &Node::Pow(b, x) => match v.node(x) {
            Node::Num(r) => out.push((b, *r)),
            _ => out.push((f, Rational::ONE)),
        },
        _ => out.push((f, Rational::ONE)),
    };
    match v.node(t) {
        Node::Mul(fs) => fs.iter().for_each(|&f| add(f)),
        _ => add(t),
    }
    (coeff.unwrap_or(Rational::ONE), out)
}

/// The term `c * b1^e1 * b2^e2 ...`, canonical: the inverse of [`monomial`]. Distinct bases that
/// no power rewrites (symbols, function calls, sums) are put together directly, as [`product`]
/// would put them (it would only add up exponents and sort); anything else goes through it.
pub fn from_monomial(c: Rational, powers: &[(Expr, Rational)]) -> Expr {
    plain_monomial(c, powers).unwrap_or_else(|| {
        product(std::iter::once(num(c)).chain(powers.iter().map(|&(b, e)| pow(b, num(e)))))
    })
}

/// [`from_monomial`] without [`product`]; `None` unless every base is plain and appears once.
fn plain_monomial(c: Rational, powers: &[(Expr, Rational)]) -> Option<Expr> {
    if c.is_zero() {
        return Some(zero());
    }
    let plain = with_view(|v| {
        powers
            .iter()
            .enumerate()
            .all(|(i, &(b, _))| plain_base(v.node(b)) && powers[..i].iter().all(|p| p.0 != b))
    });
    if !plain {
        return None;
    }
    Some(collected(false, |list| {
        if !c.is_one() {
            list.push(num(c));
        }
        let first = list.len();
        list.extend(powers.iter().filter(|p| !p.1.is_zero()).map(|&(b, e)| {
            if e.is_one() {
                b
            } else {
                Expr::intern(Node::Pow(b, num(e)))
            }
        }));
        sort_canonical_by_key(&mut list[first..], |&f| f);
    }))
}

/// The sum (`sum`) or the product of the operands `fill` puts on a list, which must be canonical
/// already: zero (one) for none, the operand itself for one. The list keeps its room from call to
/// call, and the node copies it only when it is new.
fn collected(sum: bool, fill: impl FnOnce(&mut Vec<Expr>)) -> Expr {
    thread_local! {
        static SCRATCH: RefCell<Vec<Expr>> = const { RefCell::new(Vec::new()) };
    }
    with_scratch(&SCRATCH, |list| {
        fill(list);
        made(sum, list)
    })
}

/// The sum (`sum`) or the product of `list`, canonical operands, as [`collected`] makes it.
pub(crate) fn made(sum: bool, list: &[Expr]) -> Expr {
    match (list.len(), sum) {
        (0, true) => zero(),
        (0, false) => one(),
        (1, _) => list[0],
        (_, true) => Expr::intern_sum(list),
        (_, false) => Expr::intern_product(list),
    }
}

/// Whether a factor with this base is one the fast paths take as it is: the rules fold nothing
/// into it (a power of a number, say, they could fold with the coefficient). One test for every
/// fast path, so that they stay equal to the rules together.
fn plain_base(n: &Node) -> bool {
    matches!(
        n,
        Node::Sym(_) | Node::Call(..) | Node::Atan2(..) | Node::Add(_)
    )
}

/// The term `c * rest`, `rest` canonical factors that hold no number: the factors alone where `c`
/// is one.
fn term_from_parts(c: Rational, rest: &[Expr]) -> Expr {
    match (c.is_one(), rest) {
        (true, [only]) => *only,
        (true, _) => Expr::intern_product(rest),
        (false, _) => intern_scaled(num(c), rest),
    }
}

/// The product of the number `c` and the factors `rest`, canonical already, put together on a
/// list that keeps its room ([`collected`] may be the caller, so this list is another).
fn intern_scaled(c: Expr, rest: &[Expr]) -> Expr {
    thread_local! {
        static SCRATCH: RefCell<Vec<Expr>> = const { RefCell::new(Vec::new()) };
    }
    with_scratch(&SCRATCH, |list| {
        list.push(c);
        list.extend_from_slice(rest);
        Expr::intern_product(list)
    })
}

/// The product of `rest`, some of the factors of the canonical product `all` in their order,
/// taken as they are: the factors of a canonical product stay sorted and of distinct bases when
/// some of them go, so the rules would only collect them again. `None` when `all` holds more
/// than one number (an overflow left them unfolded, and the rules might group them otherwise).
pub(crate) fn sub_product(all: &[Expr], rest: impl IntoIterator<Item = Expr>) -> Option<Expr> {
    if all.len() > 1 && all[..2].iter().all(|f| f.as_num().is_some()) {
        return None;
    }
    Some(collected(false, |list| list.extend(rest)))
}

/// Whether [`sum`] of `e` alone is `e`, as it is for every canonical expression but those an
/// overflow left unfolded: numbers not multiplied together, or like terms not collected because
/// their coefficients' sum overflowed in the order the rules met them (in another order they may
/// fold). A sum is taken as itself only when its coefficients are within [`Headroom`], where no
/// order of adding them can overflow.
pub(crate) fn sums_to_itself(e: Expr) -> bool {
    with_view(|v| {
        let unfolded = |t: Expr| match v.node(t) {
            Node::Mul(fs) => matches!(v.node(fs[1]), Node::Num(_)),
            _ => false,
        };
        let coefficient = |t: Expr| match v.node(t) {
            Node::Num(r) => *r,
            Node::Mul(fs) => match v.node(fs[0]) {
                Node::Num(r) => *r,
                _ => Rational::ONE,
            },
            _ => Rational::ONE,
        };
        match v.node(e) {
            Node::Add(ts) => {
                let mut headroom = Headroom::default();
                !matches!(v.node(ts[1]), Node::Num(_))
                    && ts
                        .iter()
                        .all(|&t| !unfolded(t) && headroom.add(coefficient(t)).is_some())
            }
            _ => !unfolded(e),
        }
    })
}

/// The numeric coefficient of a term (`-3` for `-3 x y`), without building the rest.
pub fn coefficient(t: Expr) -> Rational {
    t.peek(|n| match n {
        Node::Mul(fs) => fs[0].as_num().unwrap_or(Rational::ONE),
        Node::Num(r) => *r,
        _ => Rational::ONE,
    })
}

/// How many operands a sum or product collects by scanning before it hashes them: most have a
/// handful, where a hash map's allocation and hashing cost more than the scan.
const LINEAR_OPERANDS: usize = 12;

/// `c * rest` for a `rest` that carries no coefficient of its own.
pub(crate) fn scaled(c: Rational, rest: Expr) -> Expr {
    if c.is_one() {
        return rest;
    }
    if c.is_zero() {
        return zero();
    }
    if rest.is_one() {
        return num(c);
    }
    let c = num(c);
    match &*rest.shared() {
        Node::Mul(inner) => intern_scaled(c, inner),
        _ => Expr::intern_product(&[c, rest]),
    }
}

/// A term of a [`plain_sum`]: as it came, its coefficient so far, whether its rest is its factors
/// after the first (the coefficient) rather than the whole term, and whether another term joined it.
#[derive(Clone, Copy)]
struct PlainTerm {
    term: Expr,
    coefficient: Rational,
    tail: bool,
    joined: bool,
}

impl PlainTerm {
    /// The rest's factors (one: the rest itself).
    fn rest<'a>(&'a self, v: &'a View<'_>) -> &'a [Expr] {
        self.rest_of(v.node(self.term))
    }

    /// The rest's factors, out of the term's `node`.
    fn rest_of<'a>(&'a self, node: &'a Node) -> &'a [Expr] {
        match node {
            Node::Mul(fs) if self.tail => &fs[1..],
            Node::Mul(fs) => fs,
            _ => std::slice::from_ref(&self.term),
        }
    }
}

/// Lists that [`with_scratch`] hands out empty.
pub(crate) trait Scratch: Default {
    /// Empties the lists, keeping their room.
    fn clear(&mut self);
}

impl<T> Scratch for Vec<T> {
    fn clear(&mut self) {
        Vec::clear(self);
    }
}

impl<A, B> Scratch for (Vec<A>, Vec<B>) {
    fn clear(&mut self) {
        self.0.clear();
        self.1.clear();
    }
}

/// Runs `f` with empty lists that keep their room from call to call: the fast paths collect
/// operands on lists they never return, and allocating them for each of the thousands of sums
/// and products costs more than most of them do with them. Two lists that are always used
/// together are one spare, taken in one look-up of the thread-local.
pub(crate) fn with_scratch<T: Scratch + 'static, R>(
    spare: &'static LocalKey<RefCell<T>>,
    f: impl FnOnce(&mut T) -> R,
) -> R {
    // Taken, not borrowed: a call within `f` that needs the lists finds empty ones of its own.
    let mut lists = spare.with(|s| std::mem::take(&mut *s.borrow_mut()));
    lists.clear();
    let r = f(&mut lists);
    spare.with(|s| *s.borrow_mut() = lists);
    r
}

/// The most terms [`plain_sum`] collects by scanning.
const PLAIN_SUM_TERMS: usize = 32;

/// [`sum`] of a few terms without building their rests: like terms are found by comparing the
/// rests' factor lists, and sorted by them, and a term is only rebuilt when another joined it.
/// `None` on overflow, for a term with an unfolded constant, or where a sum collects into a
/// plain term of the sum (the general rules flatten it).
///
/// Collects on `collected` (empty). The sum is made on `terms` itself once they are read (they
/// are then lost, but only then: on `None` they are as they came), which saves the list
/// [`collected`] would take.
fn plain_sum(terms: &mut Vec<Expr>, collected: &mut Vec<PlainTerm>) -> Option<Expr> {
    let mut constant = Rational::ZERO;
    collected.reserve(terms.len());
    with_view(|v| {
        let mut add = |t: Expr| -> Option<()> {
            let (coefficient, tail) = match v.node(t) {
                Node::Num(r) => {
                    constant = constant.checked_add(*r)?;
                    return Some(());
                }
                Node::Mul(fs) => match v.node(fs[0]) {
                    Node::Num(_) if matches!(v.node(fs[1]), Node::Num(_)) => return None,
                    Node::Num(c) => (*c, true),
                    _ => (Rational::ONE, false),
                },
                _ => (Rational::ONE, false),
            };
            let new = PlainTerm {
                term: t,
                coefficient,
                tail,
                joined: false,
            };
            let rest = new.rest(v);
            match collected.iter().position(|p| p.rest(v) == rest) {
                Some(i) => {
                    let p = &mut collected[i];
                    p.coefficient = p.coefficient.checked_add(coefficient)?;
                    p.joined = true;
                }
                None if collected.len() == PLAIN_SUM_TERMS => return None,
                None => collected.push(new),
            }
            Some(())
        };
        // In the order the rules pop their stack, so that a sum that overflows does so here too.
        for &t in terms.iter().rev() {
            match v.node(t) {
                Node::Add(inner) => inner.iter().rev().try_for_each(|&u| add(u))?,
                _ => add(t)?,
            }
        }
        collected.retain(|p| !p.coefficient.is_zero());
        let sum_of_one = collected.iter().any(|p| {
            p.coefficient.is_one() && matches!(p.rest(v), [r] if matches!(v.node(*r), Node::Add(_)))
        });
        if sum_of_one {
            return None;
        }
        // Met from the back: reversed, the terms of sums already sorted need no moving.
        collected.reverse();
        collected.sort_by(|a, b| crate::order::cmp_factor_lists(v, a.rest(v), b.rest(v)));
        Some(())
    })?;
    terms.clear();
    if !constant.is_zero() {
        terms.push(num(constant));
    }
    terms.extend(
        collected
            .iter()
            .map(|p| if p.joined { p.rebuilt() } else { p.term }),
    );
    Some(made(true, terms))
}

impl PlainTerm {
    /// The term with its collected coefficient, as [`scaled`] builds it from the rest.
    fn rebuilt(&self) -> Expr {
        let node = self.term.shared();
        let rest = self.rest_of(&node);
        term_from_parts(self.coefficient, rest)
    }
}

/// The canonical sum of `terms`.
pub fn sum(terms: impl IntoIterator<Item = Expr>) -> Expr {
    thread_local! {
        static SCRATCH: RefCell<(Vec<Expr>, Vec<PlainTerm>)> =
            const { RefCell::new((Vec::new(), Vec::new())) };
    }
    with_scratch(&SCRATCH, |(list, collected)| {
        list.extend(terms);
        plain_sum(list, collected).unwrap_or_else(|| sum_by_rules(list.clone()))
    })
}

/// [`sum`] by the general rules, for what [`plain_sum`] hands back.
fn sum_by_rules(mut stack: Vec<Expr>) -> Expr {
    let mut constant = Rational::ZERO;
    let mut unfolded: Vec<Expr> = Vec::new();
    let mut coefficients: LinearMap<Expr, (Rational, Option<Expr>)> =
        LinearMap::with_capacity(LINEAR_OPERANDS, stack.len());
    while let Some(t) = stack.pop() {
        // Nested sums are flattened in place, without cloning their operand lists.
        let r = t.peek(|n| match n {
            Node::Add(inner) => {
                stack.extend_from_slice(inner);
                None
            }
            Node::Num(r) => Some(Some(*r)),
            _ => Some(None),
        });
        match r {
            None => {}
            Some(Some(r)) => match constant.checked_add(r) {
                Some(c) => constant = c,
                None => unfolded.push(t),
            },
            Some(None) => {
                let (c, rest) = split_coefficient(t);
                match coefficients.get_mut(rest) {
                    Some((acc, original)) => match acc.checked_add(c) {
                        Some(s) => {
                            *acc = s;
                            *original = None;
                        }
                        None => unfolded.push(t),
                    },
                    // The term as it came, to be reused (not rebuilt) if nothing joins it.
                    None => coefficients.insert_new(rest, (c, Some(t))),
                }
            }
        }
    }
    let mut out: Vec<(Expr, Rational, Option<Expr>)> = coefficients
        .into_entries()
        .into_iter()
        .map(|(rest, (c, original))| (rest, c, original))
        .collect();
    out.retain(|(_, c, _)| !c.is_zero());
    let term = |(rest, c, original): (Expr, Rational, Option<Expr>)| {
        original.unwrap_or_else(|| scaled(c, rest))
    };
    if out.iter().any(|&(rest, c, _)| c.is_one() && rest.is_sum()) {
        // A multiple of a sum collected to coefficient one (`2 (a - 1) - (a - 1)`): that sum is
        // now a plain term and must be flattened into this one, its terms collected with the others.
        let mut terms: Vec<Expr> = Vec::with_capacity(out.len() + unfolded.len() + 1);
        if !constant.is_zero() {
            terms.push(num(constant));
        }
        terms.extend(unfolded);
        terms.extend(out.into_iter().map(term));
        return sum(terms);
    }
    out.sort_by(|a, b| cmp_exprs(a.0, b.0).then(a.1.cmp(&b.1)));
    unfolded.sort_by(|a, b| cmp_exprs(*a, *b));
    collected(true, |list| {
        if !constant.is_zero() {
            list.push(num(constant));
        }
        list.extend(unfolded);
        list.extend(out.into_iter().map(term));
    })
}

/// The canonical product of `factors`.
pub fn product(factors: impl IntoIterator<Item = Expr>) -> Expr {
    thread_local! {
        static SCRATCH: RefCell<(Vec<Expr>, Vec<PlainPower>)> =
            const { RefCell::new((Vec::new(), Vec::new())) };
    }
    with_scratch(&SCRATCH, |(list, powers)| {
        list.extend(factors);
        plain_product(list, powers).unwrap_or_else(|| product_by_rules(list.clone()))
    })
}

/// [`product`] by the general rules, for what [`plain_product`] hands back.
fn product_by_rules(mut stack: Vec<Expr>) -> Expr {
    let mut coeff = Rational::ONE;
    let mut unfolded: Vec<Expr> = Vec::new();
    // Per base: its first exponent, and any further ones (rarely more than one).
    let mut exponents: LinearMap<Expr, (Expr, Vec<Expr>, Option<Expr>)> =
        LinearMap::with_capacity(LINEAR_OPERANDS, stack.len());
    while let Some(f) = stack.pop() {
        enum Factor {
            Flattened,
            Num(Rational),
            // `None` for an exponent of one, which cannot be interned inside the borrow.
            Power(Expr, Option<Expr>),
        }
        let factor = f.peek(|n| match n {
            Node::Num(r) => Factor::Num(*r),
            Node::Mul(inner) => {
                stack.extend_from_slice(inner);
                Factor::Flattened
            }
            Node::Pow(b, e) => Factor::Power(*b, Some(*e)),
            _ => Factor::Power(f, None),
        });
        let (base, exponent) = match factor {
            Factor::Flattened => continue,
            Factor::Num(r) => {
                if r.is_zero() {
                    return zero();
                }
                match coeff.checked_mul(r) {
                    Some(c) => coeff = c,
                    None => unfolded.push(f),
                }
                continue;
            }
            Factor::Power(b, e) => (b, e.unwrap_or_else(one)),
        };
        match exponents.get_mut(base) {
            Some((_, more, original)) => {
                more.push(exponent);
                *original = None;
            }
            // The factor as it came, to be reused (not rebuilt) if its base is met only once; a
            // numeric radical is rebuilt all the same, as `pow_numbers` hands raw ones over
            // (`sqrt(1)` on the way to `sqrt(1/2) = sqrt(2) / 2`) for this product to fold.
            None => {
                let original = base.as_num().is_none().then_some(f);
                exponents.insert_new(base, (exponent, Vec::new(), original))
            }
        }
    }
    let mut out: Vec<Expr> = Vec::with_capacity(exponents.entries().len());
    let mut redistribute = false;
    for (base, (first, more, original)) in exponents.into_entries() {
        let p = if let Some(f) = original {
            f
        } else if more.is_empty() {
            pow(base, first)
        } else {
            pow(base, sum(std::iter::once(first).chain(more)))
        };
        enum Power {
            Num(Rational),
            SameBase,
            Other,
        }
        let power = p.peek(|n| match n {
            Node::Num(r) => Power::Num(*r),
            Node::Pow(b, _) if *b == base => Power::SameBase,
            Node::Pow(..) | Node::Mul(_) => Power::Other,
            _ if p == base => Power::SameBase,
            _ => Power::Other,
        });
        match power {
            Power::Num(r) => {
                if r.is_zero() {
                    return zero();
                }
                match coeff.checked_mul(r) {
                    Some(c) => coeff = c,
                    None => unfolded.push(p),
                }
            }
            Power::Other => {
                // The power simplified to something with another base: an integer power of a
                // product was distributed, or `(x^2)^(1/2) * (x^2)^(1/2)` became `x^2`. Its
                // factors may share bases with others here, so collect once more.
                redistribute = true;
                out.push(p);
            }
            Power::SameBase => out.push(p),
        }
    }
    if redistribute {
        out.push(num(coeff));
        out.extend(unfolded);
        return product(out);
    }
    out.sort_by(|a, b| cmp_exprs(*a, *b));
    unfolded.sort_by(|a, b| cmp_exprs(*a, *b));
    collected(false, |list| {
        if !coeff.is_one() {
            list.push(num(coeff));
        }
        list.extend(unfolded);
        list.extend(out);
    })
}

/// A factor of a [`plain_product`]: a base, its exponent so far, the factor as it came while its
/// base is met once, and the bound that keeps the exponents' sum independent of their order (the
/// rules add them in an order of their own).
type PlainPower = (Expr, Rational, Option<Expr>, Option<Headroom>);

/// [`product`] of numbers and of powers of plain bases (symbols, function calls, sums) to numeric
/// exponents, or of products of such, which is nearly every product code generation makes: there
/// the rules reduce to folding the coefficient and adding up each base's exponents, with no power
/// rebuilt through [`pow`]. `None` for any other factor, or on overflow: the general rules decide.
///
/// Collects on `powers` (empty). The product is made on `factors` itself once they are read, as
/// [`plain_sum`] makes a sum.
fn plain_product(factors: &mut Vec<Expr>, powers: &mut Vec<PlainPower>) -> Option<Expr> {
    let mut coeff = Rational::ONE;
    powers.reserve(factors.len());
    let mut is_zero = false;
    with_view(|v| {
        let mut add = |f: Expr| -> Option<()> {
            let (base, exponent) = match v.node(f) {
                Node::Num(r) => {
                    is_zero |= r.is_zero();
                    coeff = coeff.checked_mul(*r)?;
                    return Some(());
                }
                &Node::Pow(b, x) => match v.node(x) {
                    Node::Num(e) => (b, *e),
                    _ => return None,
                },
                Node::Sym(_) | Node::Call(..) | Node::Atan2(..) | Node::Add(_) => {
                    (f, Rational::ONE)
                }
                Node::Mul(_) => return None,
            };
            if !plain_base(v.node(base)) {
                return None;
            }
            match powers.iter_mut().find(|p| p.0 == base) {
                Some(p) => {
                    let headroom = match &mut p.3 {
                        Some(h) => h,
                        first => {
                            let mut h = Headroom::default();
                            h.add(p.1)?;
                            first.insert(h)
                        }
                    };
                    headroom.add(exponent)?;
                    p.1 = p.1.checked_add(exponent)?;
                    p.2 = None;
                }
                None => powers.push((base, exponent, Some(f), None)),
            }
            Some(())
        };
        // In the order the rules pop their stack, so that a coefficient that overflows does so
        // here too.
        for &f in factors.iter().rev() {
            match v.node(f) {
                Node::Mul(inner) => inner.iter().rev().try_for_each(|&g| add(g))?,
                _ => add(f)?,
            }
        }
        Some(())
    })?;
    if is_zero {
        return Some(zero());
    }
    let out = factors;
    out.clear();
    if !coeff.is_one() {
        out.push(num(coeff));
    }
    let first = out.len();
    for &(base, exponent, original, _) in powers.iter() {
        if exponent.is_zero() {
            continue;
        }
        out.push(match original {
            Some(f) => f,
            None if exponent.is_one() => base,
            None => Expr::intern(Node::Pow(base, num(exponent))),
        });
    }
    // Met from the back: reversed, the factors of products already sorted need no moving.
    out[first..].reverse();
    sort_canonical_by_key(&mut out[first..], |&f| f);
    Some(made(false, out))
}

/// `base ^ exponent`, canonical.
pub fn pow(base: Expr, exponent: Expr) -> Expr {
    if exponent.is_zero() || base.is_one() {
        return one();
    }
    if exponent.is_one() {
        return base;
    }
    let e = exponent.as_num();
    let raw = || Expr::intern(Node::Pow(base, exponent));
    // Shared, not cloned: a sum's base would otherwise copy its list of terms on every call.
    match (&*base.shared(), e) {
        (&Node::Num(b), Some(e)) => pow_numbers(b, e).unwrap_or_else(raw),
        (&Node::Pow(inner, e_in), Some(e)) => {
            let combine = match e_in.as_num() {
                // (x^a)^n = x^(a n) for integer n always.
                _ if e.is_integer() => true,
                // (x^(p/q))^r needs x >= 0 on both sides: the same domain.
                Some(a) if !a.is_integer() => true,
                // (x^k)^r with odd k: both sides are real exactly when x >= 0.
                Some(a) => a.as_integer().is_some_and(|k| k % 2 != 0),
                None => false,
            };
            if combine {
                pow(inner, scale_exponent(e_in, e))
            } else {
                split_fractional_power(base, e).unwrap_or_else(raw)
            }
        }
        (Node::Mul(fs), Some(e)) if e.is_integer() => product(fs.iter().map(|&f| pow(f, exponent))),
        (Node::Mul(_), Some(e)) => split_fractional_power(base, e).unwrap_or_else(raw),
        _ => raw(),
    }
}

/// `a * c` for an exponent `a` and a number `c`, distributed over a sum: `(x^(a + 1))^2` must be
/// `x^(2 a + 2)`, as `x^(a + 1) * x^(a + 1)` is (where the exponents are added, and a sum of
/// sums flattens), not `x^(2 (a + 1))`.
fn scale_exponent(a: Expr, c: Rational) -> Expr {
    match &*a.shared() {
        Node::Add(ts) => sum(ts.iter().map(|&t| product([t, num(c)])).collect::<Vec<_>>()),
        _ => product([a, num(c)]),
    }
}

/// `B^(n + f) = B^n * B^f` with `0 < f < 1`, for a base whose integer powers do not keep it as
/// their base (a product distributes, `(x^2)^n` is `x^(2n)`); `None` when `n` is zero.
///
/// Such a base may then only carry a proper fractional exponent, which is what makes the form
/// canonical: `B * sqrt(B)` (where `B` flattens into other factors) and `sqrt(B)^3` must be the
/// same expression, as `2 * sqrt(2)` and `2^(3/2)` are.
fn split_fractional_power(base: Expr, e: Rational) -> Option<Expr> {
    let n = e.numer().div_euclid(e.denom());
    let f = e.checked_add(Rational::int(n.checked_neg()?))?;
    if n == 0 {
        return None;
    }
    let whole = pow(base, num(Rational::int(n)));
    Some(product([whole, Expr::intern(Node::Pow(base, num(f)))]))
}

/// `b^e` for numbers, in the normal form of a numeric radical: a rational coefficient times
/// powers `c^g` of integers `c` that are not perfect powers, with `0 < g < 1`. The form is unique,
/// which the canonical product relies on: `(1/4)^(1/4)` squared is the rational `1/2`, so that
/// radical must be spelled `2^(1/2) / 2` for `x * x * x` and `x^3` to agree.
fn pow_numbers(b: Rational, e: Rational) -> Option<Expr> {
    if b.is_zero() && e.is_negative() {
        // Division by zero has one canonical form, `0^-1`, whatever the exponent: otherwise
        // `1 / (0 * 0)` and `(sqrt(0))^-2` would differ as handles while printing the same.
        return Some(Expr::intern(Node::Pow(num(b), num(Rational::MINUS_ONE))));
    }
    if let Some(n) = e.as_integer() {
        return b.checked_powi(n).map(num);
    }
    if b.is_zero() {
        return Some(zero());
    }
    // b^(n + f) = b^n * b^f with 0 < f < 1.
    let n = e.numer().div_euclid(e.denom());
    let f = e.checked_add(Rational::int(n.checked_neg()?))?;
    let mut coeff = b.checked_powi(n)?;
    let mut radicals: Vec<Expr> = Vec::new();
    if b.is_negative() {
        // Not a real number: kept as it is, canonical up to the integer part of the exponent.
        radicals.push(Expr::intern(Node::Pow(num(b), num(f))));
    } else {
        // (p/q)^f = p^f * q^(1 - f) / q, each integer raised to a proper fraction.
        let mut parts = vec![(b.numer(), f)];
        if b.denom() != 1 {
            coeff = coeff.checked_mul(Rational::new(1, b.denom())?)?;
            parts.push((b.denom(), Rational::ONE.checked_add(f.checked_neg()?)?));
        }
        for (m, g) in parts {
            // m^g = c^(k g) for m = c^k with the smallest root c.
            let (c, k) = perfect_power(m);
            let kg = g.checked_mul(Rational::int(k as i128))?;
            let whole = kg.numer().div_euclid(kg.denom());
            let frac = kg.checked_add(Rational::int(whole.checked_neg()?))?;
            coeff = coeff.checked_mul(Rational::int(c).checked_powi(whole)?)?;
            if !frac.is_zero() {
                radicals.push(Expr::intern(Node::Pow(int_expr(c), num(frac))));
            }
        }
    }
    match radicals.len() {
        0 => Some(num(coeff)),
        // Returned as is: the product below calls back here for each of its radicals, which must
        // end in this case.
        1 if coeff.is_one() => Some(radicals[0]),
        _ => Some(product(std::iter::once(num(coeff)).chain(radicals))),
    }
}

fn int_expr(n: i128) -> Expr {
    num(Rational::int(n))
}

/// `(c, k)` with `m = c^k` and `k` as large as possible (`(m, 1)` when `m` is no perfect power).
fn perfect_power(m: i128) -> (i128, u32) {
    if m < 4 {
        return (m, 1);
    }
    let bits = 127 - m.leading_zeros();
    (2..=bits)
        .rev()
        .find_map(|k| Rational::int(m).exact_root(k).map(|c| (c.numer(), k)))
        .unwrap_or((m, 1))
}

/// `base ^ n` for an integer `n`.
pub fn powi(base: Expr, n: i64) -> Expr {
    pow(base, int(n))
}

/// The square root, `x ^ (1/2)`.
pub fn sqrt(x: Expr) -> Expr {
    pow(x, num(Rational::HALF))
}

/// `f(x)`, with the identities that keep the canonical form small: values at 0, odd/even symmetry
/// (`sin(-x) = -sin(x)`, `cos(-x) = cos(x)`), and `exp(ln x) = x`, `ln(exp x) = x`.
pub fn call(f: Func, x: Expr) -> Expr {
    if x.is_zero() {
        match f {
            Func::Sin | Func::Tan => return zero(),
            Func::Cos | Func::Exp => return one(),
            Func::Ln => {}
        }
    }
    if f == Func::Ln && x.is_one() {
        return zero();
    }
    if coefficient(x).is_negative() && matches!(f, Func::Sin | Func::Cos | Func::Tan) {
        let flipped = neg(x);
        // Only when negation really made the coefficient positive: with a coefficient that
        // overflows on negation, flipping again would recurse forever.
        if !coefficient(flipped).is_negative() {
            let inner = call(f, flipped);
            return if f == Func::Cos { inner } else { neg(inner) };
        }
    }
    let inverse = x.peek(|n| match n {
        Node::Call(Func::Ln, y) if f == Func::Exp => Some(*y),
        Node::Call(Func::Exp, y) if f == Func::Ln => Some(*y),
        _ => None,
    });
    inverse.unwrap_or_else(|| Expr::intern(Node::Call(f, x)))
}

/// `atan2(y, x)`, the angle of the point `(x, y)`.
pub fn atan2(y: Expr, x: Expr) -> Expr {
    if y.is_zero() && x.as_num().is_some_and(|r| !r.is_negative() && !r.is_zero()) {
        return zero();
    }
    Expr::intern(Node::Atan2(y, x))
}

/// `-x`.
pub fn neg(x: Expr) -> Expr {
    negated(x).unwrap_or_else(|| product([num(Rational::MINUS_ONE), x]))
}

/// `-x` by flipping the coefficient of a canonical term and reusing its other factors, which
/// stay canonical: negation is everywhere, and the general product would collect them afresh.
/// `None` where the rules might do more than flip a sign: a coefficient that overflows on
/// negation, or a factor (a power of a number, say) that they could fold with the coefficient.
fn negated(x: Expr) -> Option<Expr> {
    let node = x.shared();
    let factors: &[Expr] = match &*node {
        Node::Num(r) => return Some(num(r.checked_neg()?)),
        Node::Mul(fs) => fs,
        _ => std::slice::from_ref(&x),
    };
    let (c, rest) = match factors[0].as_num() {
        Some(c) => (c.checked_neg()?, &factors[1..]),
        None => (Rational::MINUS_ONE, factors),
    };
    let foldable = with_view(|v| {
        rest.iter().any(|&f| {
            let base = match v.node(f) {
                &Node::Pow(b, _) => b,
                _ => f,
            };
            !plain_base(v.node(base))
        })
    });
    if foldable {
        return None;
    }
    Some(term_from_parts(c, rest))
}

/// `1 / x`.
pub fn recip(x: Expr) -> Expr {
    pow(x, num(Rational::MINUS_ONE))
}

impl Expr {
    /// `self ^ e`.
    pub fn pow(self, e: impl Into<Expr>) -> Expr {
        pow(self, e.into())
    }
    /// `self ^ n` for an integer `n`.
    pub fn powi(self, n: i64) -> Expr {
        powi(self, n)
    }
    /// The square root.
    pub fn sqrt(self) -> Expr {
        sqrt(self)
    }
    /// The sine.
    pub fn sin(self) -> Expr {
        call(Func::Sin, self)
    }
    /// The cosine.
    pub fn cos(self) -> Expr {
        call(Func::Cos, self)
    }
    /// The tangent.
    pub fn tan(self) -> Expr {
        call(Func::Tan, self)
    }
    /// The exponential.
    pub fn exp(self) -> Expr {
        call(Func::Exp, self)
    }
    /// The natural logarithm.
    pub fn ln(self) -> Expr {
        call(Func::Ln, self)
    }
    /// The reciprocal.
    pub fn recip(self) -> Expr {
        recip(self)
    }
}

impl From<i64> for Expr {
    fn from(n: i64) -> Expr {
        int(n)
    }
}

impl From<i32> for Expr {
    fn from(n: i32) -> Expr {
        int(n as i64)
    }
}

impl From<Rational> for Expr {
    fn from(r: Rational) -> Expr {
        num(r)
    }
}

macro_rules! binary_operators {
    ($($lhs:ty),*) => {$(
        impl<R: Into<Expr>> Add<R> for $lhs {
            type Output = Expr;
            fn add(self, r: R) -> Expr { sum([Expr::from(self), r.into()]) }
        }
        impl<R: Into<Expr>> Sub<R> for $lhs {
            type Output = Expr;
            fn sub(self, r: R) -> Expr { sum([Expr::from(self), neg(r.into())]) }
        }
        impl<R: Into<Expr>> Mul<R> for $lhs {
            type Output = Expr;
            fn mul(self, r: R) -> Expr { product([Expr::from(self), r.into()]) }
        }
        impl<R: Into<Expr>> Div<R> for $lhs {
            type Output = Expr;
            fn div(self, r: R) -> Expr { product([Expr::from(self), recip(r.into())]) }
        }
        impl Neg for $lhs {
            type Output = Expr;
            fn neg(self) -> Expr { neg(Expr::from(self)) }
        }
    )*};
}

binary_operators!(Expr, crate::graph::Symbol);

macro_rules! scalar_on_left {
    ($($t:ty),*) => {$(
        impl Add<Expr> for $t { type Output = Expr; fn add(self, r: Expr) -> Expr { Expr::from(self) + r } }
        impl Sub<Expr> for $t { type Output = Expr; fn sub(self, r: Expr) -> Expr { Expr::from(self) - r } }
        impl Mul<Expr> for $t { type Output = Expr; fn mul(self, r: Expr) -> Expr { Expr::from(self) * r } }
        impl Div<Expr> for $t { type Output = Expr; fn div(self, r: Expr) -> Expr { Expr::from(self) / r } }
    )*};
}

scalar_on_left!(i64, i32, Rational);

#[cfg(test)]
pub(crate) mod tests {
    use rustc_hash::FxHashMap;

    use super::*;
    use crate::graph::Symbol;

    /// A small deterministic generator, so that the fast paths meet the same cases on every run.
    pub(crate) struct Lcg(pub(crate) u64);

    impl Lcg {
        pub(crate) fn below(&mut self, n: u64) -> u64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 33) % n
        }

        pub(crate) fn rational(&mut self) -> Rational {
            let big = i128::MAX / 3;
            let n = [1, -1, 2, 3, -4, big, -big][self.below(7) as usize];
            let d = [1, 1, 2, 3, big][self.below(5) as usize];
            Rational::new(n, d).unwrap_or(Rational::ONE)
        }

        /// A factor: symbols, calls, sums, numbers and numeric radicals, to assorted exponents.
        fn factor(&mut self) -> Expr {
            let (x, y, m) = (
                Symbol::coordinate("x").expr(),
                Symbol::coordinate("y").expr(),
                Symbol::parameter("m").expr(),
            );
            let base = match self.below(7) {
                0 => x,
                1 => y,
                2 => m,
                3 => x.sin(),
                4 => x - y * y,
                5 => int(2),
                _ => pow(x, y),
            };
            let e = [1, 2, -1, 3][self.below(4) as usize];
            let half = self.below(3) == 0;
            let e = Rational::new(if half { 2 * e - 1 } else { e }, if half { 2 } else { 1 });
            pow(base, num(e.unwrap_or(Rational::ONE)))
        }

        /// A term: a coefficient times up to three factors.
        pub(crate) fn term(&mut self) -> Expr {
            let mut fs = vec![num(self.rational())];
            for _ in 0..self.below(4) {
                fs.push(self.factor());
            }
            product(fs)
        }
    }

    #[test]
    fn constants_at_fixed_positions_are_the_nodes_of_their_values() {
        for n in -4..=4 {
            let r = Rational::int(n);
            let looked_up = Expr::intern(Node::Num(r));
            assert_eq!(num(r), looked_up, "{n}");
            assert_eq!(looked_up.as_num(), Some(r), "{n}");
        }
        assert_eq!(zero(), Expr::intern(Node::Num(Rational::ZERO)));
        assert_eq!(one(), Expr::intern(Node::Num(Rational::ONE)));
        let x = Symbol::coordinate("x");
        assert_eq!(x.expr(), Expr::intern(Node::Sym(x)));
    }

    #[test]
    fn plain_sums_are_the_sums_of_the_rules() {
        let mut rng = Lcg(7);
        let mut plain = 0;
        for _ in 0..3000 {
            let mut terms: Vec<Expr> = (0..1 + rng.below(5)).map(|_| rng.term()).collect();
            // Like terms, to collect and cancel.
            for i in 0..terms.len() {
                if rng.below(2) == 0 {
                    terms.push(product([num(rng.rational()), terms[i]]));
                }
            }
            if rng.below(4) == 0 {
                terms.push(sum(terms.clone()));
            }
            if let Some(s) = plain_sum(&mut terms.clone(), &mut Vec::new()) {
                plain += 1;
                assert_eq!(s, sum_by_rules(terms.clone()), "{terms:?}");
            }
        }
        assert!(plain > 1000, "{plain}");
    }

    #[test]
    fn plain_products_are_the_products_of_the_rules() {
        let mut rng = Lcg(11);
        let mut plain = 0;
        for _ in 0..3000 {
            let factors: Vec<Expr> = (0..1 + rng.below(4))
                .map(|_| match rng.below(3) {
                    0 => rng.term(),
                    _ => rng.factor(),
                })
                .collect();
            if let Some(p) = plain_product(&mut factors.clone(), &mut Vec::new()) {
                plain += 1;
                assert_eq!(p, product_by_rules(factors.clone()), "{factors:?}");
            }
        }
        assert!(plain > 1000, "{plain}");
    }

    #[test]
    fn negation_is_the_product_of_the_rules_with_minus_one() {
        let mut rng = Lcg(31);
        let mut flipped = 0;
        for _ in 0..3000 {
            let x = match rng.below(4) {
                0 => rng.factor(),
                1 => num(rng.rational()),
                _ => rng.term(),
            };
            flipped += usize::from(negated(x).is_some());
            let by_rules = product_by_rules(vec![num(Rational::MINUS_ONE), x]);
            assert_eq!(neg(x), by_rules, "{x:?}");
        }
        assert!(flipped > 1000, "{flipped}");
    }

    #[test]
    fn what_sums_to_itself_does() {
        // What the differentiator relies on to skip the sum of a single part.
        let mut rng = Lcg(41);
        let mut skipped = 0;
        for _ in 0..2000 {
            let e = match rng.below(3) {
                0 => rng.term(),
                1 => sum((0..1 + rng.below(4)).map(|_| rng.term())),
                _ => product([sum([rng.term(), rng.term()]), rng.term()]),
            };
            if sums_to_itself(e) {
                skipped += 1;
                assert_eq!(sum([e]), e, "{e}");
            }
        }
        assert!(skipped > 1000, "{skipped}");
        // Like terms left apart because their coefficients overflowed in the order the rules
        // added them, which another order folds: -M x + 0.9 M x + 0.9 M x is collected as
        // 0.9 M x - 0.1 M x, which summed again is 0.8 M x.
        let x = Symbol::coordinate("x").expr();
        let big = i128::MAX / 10 * 9;
        let e = sum([-i128::MAX, big, big].map(|c| num(Rational::int(c)) * x));
        assert!(matches!(e.node(), Node::Add(ts) if ts.len() == 2), "{e}");
        assert_ne!(sum([e]), e, "{e}");
        assert!(!sums_to_itself(e), "{e}");
    }

    #[test]
    fn some_factors_of_a_product_are_the_product_the_rules_make_of_them() {
        let mut rng = Lcg(37);
        let mut taken = 0;
        for _ in 0..3000 {
            let t = product([rng.term(), rng.factor()]);
            let Node::Mul(fs) = t.node() else { continue };
            for _ in 0..4 {
                let rest: Vec<Expr> = fs.iter().copied().filter(|_| rng.below(3) != 0).collect();
                if let Some(p) = sub_product(&fs, rest.iter().copied()) {
                    taken += 1;
                    assert_eq!(p, product_by_rules(rest.clone()), "{t}: {rest:?}");
                }
            }
        }
        assert!(taken > 3000, "{taken}");
    }

    #[test]
    fn monomials_keep_the_numbers_an_overflow_left_unfolded() {
        // `3/2 * N * m * x^4` with `3 N / 2` past i128 is a product of two numbers; taking only
        // one of them as the coefficient would rebuild it as `3 m x^4 / 2`.
        let mut rng = Lcg(23);
        let point: FxHashMap<Symbol, f64> = [
            (Symbol::coordinate("x"), 0.7),
            (Symbol::coordinate("y"), 0.3),
            (Symbol::parameter("m"), 1.9),
        ]
        .into_iter()
        .collect();
        let mut unfolded = 0;
        for _ in 0..2000 {
            let t = product([num(rng.rational()), num(rng.rational()), rng.term()]);
            let numbers = t.peek(|n| match n {
                Node::Mul(fs) => fs.iter().filter(|f| f.as_num().is_some()).count(),
                _ => 0,
            });
            unfolded += usize::from(numbers > 1);
            let (c, powers) = monomial(t);
            let back = from_monomial(c, &powers);
            let value = |e: Expr| crate::eval(e, &point).unwrap_or(f64::NAN);
            let (a, b) = (value(t), value(back));
            assert!(
                (a - b).abs() <= 1e-12 * a.abs(),
                "{t:?}: {a} vs {back:?}: {b}"
            );
        }
        assert!(unfolded > 100, "{unfolded}");
    }

    #[test]
    fn the_terms_of_a_sum_come_apart_into_coefficients_and_powers_that_make_them() {
        // `monomials` reads every term in one borrow; each term must be the product, by the
        // general rules, of its coefficient and powers, and `from_monomial` must rebuild the very
        // term, which is what lets factoring keep untouched terms (all but those with a number an
        // overflow left unfolded, which the product puts first).
        let mut rng = Lcg(29);
        let mut checked = 0;
        for _ in 0..500 {
            let e = sum((0..1 + rng.below(6)).map(|_| rng.term()));
            let terms = match e.node() {
                Node::Add(ts) => ts.to_vec(),
                _ => vec![e],
            };
            let parts = monomials(&terms);
            assert_eq!(parts.len(), terms.len());
            for (&t, (c, powers)) in terms.iter().zip(&parts) {
                if powers.iter().any(|p| p.0.as_num().is_some()) {
                    continue;
                }
                let by_rules = product_by_rules(
                    std::iter::once(num(*c))
                        .chain(powers.iter().map(|&(b, e)| pow(b, num(e))))
                        .collect(),
                );
                assert_eq!(by_rules, t, "{t}");
                assert_eq!(from_monomial(*c, powers), t, "{t}");
                checked += 1;
            }
        }
        assert!(checked > 1000, "{checked} terms checked");
    }

    #[test]
    fn monomials_are_rebuilt_as_the_rules_build_them() {
        let mut rng = Lcg(13);
        for _ in 0..3000 {
            let t = rng.term();
            let (c, powers) = monomial(t);
            let by_rules = product_by_rules(
                std::iter::once(num(c))
                    .chain(powers.iter().map(|&(b, e)| pow(b, num(e))))
                    .collect(),
            );
            assert_eq!(from_monomial(c, &powers), by_rules, "{t}");
        }
    }
}
