//! Multiplying out products of expanded sums on lists of terms instead of through the canonical
//! constructors: the fast path of [`crate::expand`].
//!
//! Expanding `(a + b + ..)(c + d + ..)` through [`product`](crate::product) and
//! [`sum`](crate::sum) interns every partial product, collects and sorts every partial sum, and
//! splits each term into its coefficient and the rest again at every step. Here a sum is held as
//! the canonical sum collects it, each distinct *rest* (a term without its numeric coefficient, `1`
//! for the constant) with its coefficient; two rests multiply by merging their exponent lists,
//! remembered per pair for the thread, and only the final sum is built.
//!
//! The result is the same handle the constructors give, because this path only takes the cases
//! where the rules of [`crate::ops`] reduce to adding exponents of bases that no power changes (a
//! symbol, a function call, a sum) and adding coefficients. Anything else (a numeric radical, a
//! symbolic exponent, a coefficient that overflows, a power that becomes a sum to multiply out) is
//! handed back: a pair of terms to the caller's full product, a whole expansion to the caller's
//! constructors.

use std::cell::RefCell;
use std::rc::Rc;

use rustc_hash::FxHashMap;

use crate::graph::{Expr, Node, View, memo_map, with_view};
use crate::linear_map::LinearMap;
use crate::ops::{made, num, one, scaled, split_coefficient, with_scratch};
use crate::order::sort_canonical_by_key;
use crate::rational::{Headroom, Rational};

/// The highest integer power of a sum that [`crate::expand`] multiplies out.
pub(crate) const MAX_EXPANDED_POWER: i128 = 16;

/// The product of the already expanded `factors`, multiplied out, or `None` where the canonical
/// constructors must do it (the caller then repeats the whole expansion their way).
/// `multiply(a, t)` is the caller's expanded product of two terms, for the pairs this path does not
/// take.
pub(crate) fn distribute(
    factors: &[Expr],
    multiply: impl FnMut(Expr, Expr) -> Expr,
) -> Option<Expr> {
    Some(distribute_collected(factors, multiply)?.into_sum())
}

/// [`distribute`] before its sum is built: the terms, collected.
pub(crate) fn distribute_collected(
    factors: &[Expr],
    mut multiply: impl FnMut(Expr, Expr) -> Expr,
) -> Option<Collected> {
    let mut acc = Collected::default();
    acc.add(one(), Rational::ONE)?;
    for &f in factors {
        // One term: every product is distinct, since multiplying by a monomial whose exponents
        // only add is one-to-one, so the terms are scaled where they stand.
        if let Some((rt, ct)) = plain_factor(f) {
            acc.scale(rt, ct)?;
            continue;
        }
        let terms = split_terms(f)?;
        if let [(_, rt, ct)] = *terms {
            acc.scale(rt, ct)?;
            continue;
        }
        let mut next = Collected::with_capacity(acc.terms.entries().len() * terms.len());
        for &(ra, ca) in acc.nonzero() {
            for &(t, rt, ct) in terms.iter() {
                match multiply_rests(ra, rt)? {
                    Some(r) => next.add(r, ca.checked_mul(ct)?)?,
                    None => next.add_all(multiply(scaled(ca, ra), t))?,
                }
            }
        }
        acc = next;
    }
    Some(acc)
}

/// The canonical sum of expressions that are each expanded: the same as [`crate::sum`], with the
/// terms collected on a list, since a sum of many expanded sums spends most of its time splitting
/// and sorting terms.
pub fn sum_expanded(parts: &[Expr]) -> Expr {
    let mut acc = Collected::default();
    let collected = parts.iter().try_for_each(|&p| acc.add_all(p));
    match collected {
        Some(()) => acc.into_sum(),
        None => crate::sum(parts.iter().copied()),
    }
}

/// A term of an expanded sum: the term, its rest and its coefficient.
type Split = (Expr, Expr, Rational);

/// Each term of an expanded expression with its rest and coefficient; `None` for a term the
/// canonical sum would not split that way (an unfolded constant, a sum left as a factor).
/// Remembered for the thread: the same sums are factors of many products.
fn split_terms(e: Expr) -> Option<Rc<[Split]>> {
    thread_local! {
        static MEMO: RefCell<FxHashMap<Expr, Option<Rc<[Split]>>>> =
            RefCell::new(memo_map());
    }
    if let Some(r) = MEMO.with(|m| m.borrow().get(&e).cloned()) {
        return r;
    }
    let terms = e.peek(|n| match n {
        Node::Add(ts) => ts.to_vec(),
        _ => vec![e],
    });
    let r: Option<Rc<[Split]>> = terms
        .into_iter()
        .map(|t| split(t).map(|(r, c)| (t, r, c)))
        .collect();
    MEMO.with(|m| m.borrow_mut().insert(e, r.clone()));
    r
}

/// A factor that is a single term without a coefficient (a number, a symbol, a call, a power)
/// as [`split_terms`] splits it, without a look-up in its memo: most factors of the products
/// that are multiplied out are such.
fn plain_factor(f: Expr) -> Option<(Expr, Rational)> {
    f.peek(|n| match n {
        Node::Num(r) => Some((Expr::ONE, *r)),
        Node::Sym(_) | Node::Call(..) | Node::Atan2(..) | Node::Pow(..) => Some((f, Rational::ONE)),
        Node::Add(_) | Node::Mul(_) => None,
    })
}

/// A term as `(rest, coefficient)`, as [`crate::sum`] collects it.
fn split(t: Expr) -> Option<(Expr, Rational)> {
    if let Some(r) = t.as_num() {
        return Some((one(), r));
    }
    let (c, rest) = split_coefficient(t);
    // A number left in the rest is a constant the rules could not fold (they would again not).
    let plain = rest.peek(|n| match n {
        Node::Add(_) | Node::Num(_) => false,
        Node::Mul(fs) => fs[0].as_num().is_none(),
        _ => true,
    });
    plain.then_some((rest, c))
}

/// Distinct rests with their coefficients, as the canonical sum collects them; searched linearly
/// while small, where hashing costs more than the scan.
///
/// The rules add like terms in an order of their own; the [`Headroom`] of every coefficient added
/// shows that no order overflows, so that they fold exactly what this folds.
pub(crate) struct Collected {
    terms: LinearMap<Expr, Rational>,
    headroom: Headroom,
}

impl Default for Collected {
    fn default() -> Collected {
        Collected::with_capacity(0)
    }
}

impl Collected {
    fn with_capacity(n: usize) -> Collected {
        Collected {
            terms: LinearMap::with_capacity(16, n),
            headroom: Headroom::default(),
        }
    }

    /// Adds `c * rest`; `None` if the coefficients could overflow.
    fn add(&mut self, rest: Expr, c: Rational) -> Option<()> {
        self.headroom.add(c)?;
        self.terms.add(rest, c, |acc, c| {
            *acc = acc.checked_add(c)?;
            Some(())
        })
    }

    /// Multiplies every term by `c * rest`; `None` where that is not a plain product of rests.
    fn scale(&mut self, rest: Expr, c: Rational) -> Option<()> {
        self.terms.update_all(|t| {
            t.0 = multiply_rests(t.0, rest)??;
            t.1 = t.1.checked_mul(c)?;
            Some(())
        })
    }

    /// Adds the terms `other` collected, as [`Collected::add_all`] adds those of the sum `other`
    /// makes.
    pub(crate) fn add_collected(&mut self, other: &Collected) -> Option<()> {
        other.nonzero().try_for_each(|&(rest, c)| self.add(rest, c))
    }

    /// Adds every term of the expanded `e`.
    pub(crate) fn add_all(&mut self, e: Expr) -> Option<()> {
        for &(_, rest, c) in split_terms(e)?.iter() {
            self.add(rest, c)?;
        }
        Some(())
    }

    /// How many terms did not cancel: the length of the sum [`Collected::into_sum`] makes.
    pub(crate) fn len(&self) -> usize {
        self.nonzero().count()
    }

    /// The terms that did not cancel.
    fn nonzero(&self) -> impl Iterator<Item = &(Expr, Rational)> {
        self.terms.entries().iter().filter(|t| !t.1.is_zero())
    }

    /// The canonical sum: the constant first, then the terms by their rests in canonical order.
    pub(crate) fn into_sum(self) -> Expr {
        let one = one();
        let mut constant = None;
        let mut rests: Vec<(Expr, Rational)> = Vec::with_capacity(self.terms.entries().len());
        for &(rest, c) in self.nonzero() {
            if rest == one {
                constant = Some(num(c));
            } else {
                rests.push((rest, c));
            }
        }
        sort_canonical_by_key(&mut rests, |t| t.0);
        let mut list: Vec<Expr> = Vec::with_capacity(rests.len() + usize::from(constant.is_some()));
        list.extend(constant);
        list.extend(rests.into_iter().map(|(rest, c)| scaled(c, rest)));
        made(true, &list)
    }
}

/// A factor of a rest as `base ^ exponent`, with the factor itself.
#[derive(Clone, Copy)]
struct Power {
    base: Expr,
    exponent: Rational,
    /// The factor as it stands, while its exponent is unchanged.
    original: Option<Expr>,
}

/// The factors of a rest; `None` when one is not a power of a base that this path handles: a
/// symbol, a function call or a sum (which no power rewrites, so that `product` just adds their
/// exponents), to a numeric exponent. A sum to the first power would be multiplied out. Added
/// to `out`.
fn powers(rest: Expr, out: &mut Vec<Power>) -> Option<()> {
    fn power(v: &View<'_>, f: Expr) -> Option<Power> {
        let (base, exponent) = match v.node(f) {
            Node::Sym(_) | Node::Call(..) | Node::Atan2(..) => (f, Rational::ONE),
            &Node::Pow(b, x) => match v.node(x) {
                Node::Num(r) => (b, *r),
                _ => return None,
            },
            Node::Num(_) | Node::Add(_) | Node::Mul(_) => return None,
        };
        let plain_base = match v.node(base) {
            Node::Sym(_) | Node::Call(..) | Node::Atan2(..) => true,
            // A power of a sum that `expand` multiplies out makes the caller's product expand
            // again.
            Node::Add(_) => !expandable(exponent),
            _ => false,
        };
        plain_base.then_some(Power {
            base,
            exponent,
            original: Some(f),
        })
    }
    if rest.is_one() {
        return Some(());
    }
    with_view(|v| {
        let fs = match v.node(rest) {
            Node::Mul(fs) => &fs[..],
            _ => std::slice::from_ref(&rest),
        };
        for &f in fs {
            out.push(power(v, f)?);
        }
        Some(())
    })
}

/// The product of two rests: `Some(Some(rest))`, `Some(None)` where the caller's product must
/// decide, `None` on overflow.
type RestProduct = Option<Option<Expr>>;

/// Whether a sum to the power `e` is multiplied out by [`crate::expand`] (the sum itself is, as
/// a factor).
fn expandable(e: Rational) -> bool {
    e.as_integer()
        .is_some_and(|k| (1..=MAX_EXPANDED_POWER).contains(&k))
}

/// The canonical product of two rests: `Some(Some(rest))`, or `Some(None)` when a power of a sum
/// came out that [`crate::expand`] multiplies out (`sqrt(s) sqrt(s)`), or a factor this path does
/// not handle is present; `None` if an exponent overflows. Remembered for the thread, in either
/// order, since the same pairs of terms meet in every product of the sums they belong to.
fn multiply_rests(a: Expr, b: Expr) -> RestProduct {
    thread_local! {
        static MEMO: RefCell<FxHashMap<(Expr, Expr), RestProduct>> =
            RefCell::new(memo_map());
    }
    if a.is_one() {
        return Some(Some(b));
    }
    if b.is_one() {
        return Some(Some(a));
    }
    // Arena positions only key the memo; they decide nothing in the result.
    let key = if a.index() <= b.index() {
        (a, b)
    } else {
        (b, a)
    };
    if let Some(r) = MEMO.with(|m| m.borrow().get(&key).copied()) {
        return r;
    }
    let r = multiply_rests_new(a, b);
    MEMO.with(|m| m.borrow_mut().insert(key, r));
    r
}

fn multiply_rests_new(a: Expr, b: Expr) -> RestProduct {
    thread_local! {
        static SCRATCH: RefCell<Vec<Power>> = const { RefCell::new(Vec::new()) };
    }
    with_scratch(&SCRATCH, |merged| multiply_powers(a, b, merged))
}

/// [`multiply_rests_new`] on `merged`, an empty list.
fn multiply_powers(a: Expr, b: Expr, merged: &mut Vec<Power>) -> RestProduct {
    if powers(a, merged).is_none() {
        return Some(None);
    }
    let powers_of_a = merged.len();
    if powers(b, merged).is_none() {
        return Some(None);
    }
    // The bases of `b` that `a` has join its power; the others stay where they are.
    let (from_a, from_b) = merged.split_at_mut(powers_of_a);
    for p in from_b.iter_mut() {
        if let Some(q) = from_a.iter_mut().find(|q| q.base == p.base) {
            q.exponent = q.exponent.checked_add(p.exponent)?;
            q.original = None;
            p.exponent = Rational::ZERO;
        }
    }
    let mut factors = Vec::with_capacity(merged.iter().filter(|p| !p.exponent.is_zero()).count());
    for &p in merged.iter() {
        if p.exponent.is_zero() {
            continue;
        }
        if let Some(f) = p.original {
            factors.push(f);
            continue;
        }
        if expandable(p.exponent) && p.base.is_sum() {
            return Some(None);
        }
        factors.push(if p.exponent.is_one() {
            p.base
        } else {
            Expr::intern(Node::Pow(p.base, num(p.exponent)))
        });
    }
    sort_canonical_by_key(&mut factors, |&f| f);
    Some(Some(made(false, &factors)))
}
