//! The canonical constructors. Every expression enters the arena through these functions, which
//! flatten sums and products, fold constants, collect like terms (`2x + 3x = 5x`) and like powers
//! (`x * x^2 = x^3`), and sort operands by [`crate::order`], so that equal expressions are equal handles.

use std::ops::{Add, Div, Mul, Neg, Sub};

use rustc_hash::FxHashMap;

use crate::graph::{Expr, Func, Node};
use crate::order::cmp_exprs;
use crate::rational::Rational;

/// The constant `r`.
pub fn num(r: Rational) -> Expr {
    Expr::intern(Node::Num(r))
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
    num(Rational::ZERO)
}

/// One.
pub fn one() -> Expr {
    num(Rational::ONE)
}

/// Splits a term into its numeric coefficient and the rest: `3 x y -> (3, x y)`.
pub(crate) fn split_coefficient(t: Expr) -> (Rational, Expr) {
    enum Split {
        Whole,
        Num(Rational),
        Two(Rational, Expr),
        Many(Rational, Box<[Expr]>),
    }
    // The parts are copied out first: building the rest interns a node, which needs the arena
    // mutably.
    let split = t.peek(|n| match n {
        Node::Mul(fs) => match fs[0].as_num() {
            Some(c) if fs.len() == 2 => Split::Two(c, fs[1]),
            Some(c) => Split::Many(c, fs[1..].into()),
            None => Split::Whole,
        },
        Node::Num(r) => Split::Num(*r),
        _ => Split::Whole,
    });
    match split {
        Split::Whole => (Rational::ONE, t),
        Split::Num(r) => (r, one()),
        Split::Two(c, rest) => (c, rest),
        Split::Many(c, rest) => (c, Expr::intern(Node::Mul(rest))),
    }
}

/// The numeric coefficient of a term (`-3` for `-3 x y`), without building the rest.
pub(crate) fn coefficient(t: Expr) -> Rational {
    t.peek(|n| match n {
        Node::Mul(fs) => fs[0].as_num().unwrap_or(Rational::ONE),
        Node::Num(r) => *r,
        _ => Rational::ONE,
    })
}

/// An insertion-ordered map from expressions, searched linearly while small: most sums and
/// products have a handful of operands, where a hash map's allocation and hashing cost more than
/// the scan.
struct Collector<V> {
    items: Vec<(Expr, V)>,
    index: Option<FxHashMap<Expr, usize>>,
}

impl<V> Collector<V> {
    const LINEAR: usize = 12;

    fn new() -> Self {
        Collector {
            items: Vec::new(),
            index: None,
        }
    }

    fn get_mut(&mut self, k: Expr) -> Option<&mut V> {
        let i = match &self.index {
            Some(m) => m.get(&k).copied(),
            None => self.items.iter().position(|(e, _)| *e == k),
        }?;
        Some(&mut self.items[i].1)
    }

    fn insert_new(&mut self, k: Expr, v: V) {
        self.items.push((k, v));
        match &mut self.index {
            Some(m) => {
                m.insert(k, self.items.len() - 1);
            }
            None if self.items.len() > Self::LINEAR => {
                self.index = Some(
                    self.items
                        .iter()
                        .enumerate()
                        .map(|(i, (e, _))| (*e, i))
                        .collect(),
                );
            }
            None => {}
        }
    }
}

/// `c * rest` for a `rest` that carries no coefficient of its own.
fn scaled(c: Rational, rest: Expr) -> Expr {
    if c.is_one() {
        return rest;
    }
    if c.is_zero() {
        return zero();
    }
    if rest.is_one() {
        return num(c);
    }
    let mut fs = vec![num(c)];
    rest.peek(|n| match n {
        Node::Mul(inner) => fs.extend_from_slice(inner),
        _ => fs.push(rest),
    });
    Expr::intern(Node::Mul(fs.into()))
}

/// The canonical sum of `terms`.
pub fn sum(terms: impl IntoIterator<Item = Expr>) -> Expr {
    let mut constant = Rational::ZERO;
    let mut unfolded: Vec<Expr> = Vec::new();
    let mut coefficients: Collector<(Rational, Option<Expr>)> = Collector::new();
    let mut stack: Vec<Expr> = terms.into_iter().collect();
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
        .items
        .into_iter()
        .map(|(rest, (c, original))| (rest, c, original))
        .collect();
    out.retain(|(_, c, _)| !c.is_zero());
    let term = |(rest, c, original): (Expr, Rational, Option<Expr>)| {
        original.unwrap_or_else(|| scaled(c, rest))
    };
    let is_sum = |e: Expr| e.peek(|n| matches!(n, Node::Add(_)));
    if out.iter().any(|&(rest, c, _)| c.is_one() && is_sum(rest)) {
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
    let mut list: Vec<Expr> = Vec::with_capacity(out.len() + 1);
    if !constant.is_zero() {
        list.push(num(constant));
    }
    unfolded.sort_by(|a, b| cmp_exprs(*a, *b));
    list.extend(unfolded);
    list.extend(out.into_iter().map(term));
    match list.len() {
        0 => zero(),
        1 => list[0],
        _ => Expr::intern(Node::Add(list.into())),
    }
}

/// The canonical product of `factors`.
pub fn product(factors: impl IntoIterator<Item = Expr>) -> Expr {
    let mut coeff = Rational::ONE;
    let mut unfolded: Vec<Expr> = Vec::new();
    // Per base: its first exponent, and any further ones (rarely more than one).
    let mut exponents: Collector<(Expr, Vec<Expr>, Option<Expr>)> = Collector::new();
    let mut stack: Vec<Expr> = factors.into_iter().collect();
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
    let mut out: Vec<Expr> = Vec::with_capacity(exponents.items.len());
    let mut redistribute = false;
    for (base, (first, more, original)) in exponents.items {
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
    let mut list: Vec<Expr> = Vec::with_capacity(out.len() + 2);
    if !coeff.is_one() {
        list.push(num(coeff));
    }
    list.extend(unfolded);
    list.extend(out);
    match list.len() {
        0 => one(),
        1 => list[0],
        _ => Expr::intern(Node::Mul(list.into())),
    }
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
    product([num(Rational::MINUS_ONE), x])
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
