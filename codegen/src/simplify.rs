//! Simplification for emission: expand so that like terms meet and cancel, then pull common
//! factors out of every sum (`a x / h^4 + b x^3 / h^4 = x (a + b x^2) / h^4`), which is what a person
//! deriving Appendix A by hand does, and what keeps the operation count of the emitted code low.

use rustc_hash::FxHashMap;
use symbolic::{Expr, Node, Rational, expand, num, pow, product, sum};

/// The form in which an expression is emitted: expanded, then factored.
pub fn for_emission(e: Expr) -> Expr {
    // The functions of one model share most of their expressions (the same pivots, the same
    // forces), so the result is cached for the thread, like the arena it refers to.
    thread_local! {
        static CACHE: std::cell::RefCell<FxHashMap<Expr, Expr>> = std::cell::RefCell::new(FxHashMap::default());
    }
    if let Some(r) = CACHE.with(|c| c.borrow().get(&e).copied()) {
        return r;
    }
    let expanded = expand(e);
    let plain = factor(expanded);
    let r = match together(expanded) {
        Some(t) => {
            let t = factor(t);
            if op_count(t) < op_count(plain) {
                t
            } else {
                plain
            }
        }
        None => plain,
    };
    CACHE.with(|c| c.borrow_mut().insert(e, r));
    r
}

/// The expanded sum brought over a common denominator in each sum-valued base that appears with
/// negative integer powers: `a / h^2 + b / h^4 = (a h^2 + b) / h^4` with `h^2` multiplied out, so
/// that numerators can cancel (the Coriolis terms of Appendix A collapse this way). `None` when
/// there is no such base.
fn together(e: Expr) -> Option<Expr> {
    let terms = match e.node() {
        Node::Add(ts) => ts.to_vec(),
        _ => return None,
    };
    // Per sum-valued base: the smallest and largest negative power among the terms.
    let mut denominators: FxHashMap<Expr, (i128, i128)> = FxHashMap::default();
    for &t in &terms {
        for (b, x) in monomial(t).1 {
            let is_sum = b.with_node(|n| matches!(n, Node::Add(_)));
            if let (true, Some(k)) = (is_sum, x.as_integer())
                && k < 0
            {
                let entry = denominators.entry(b).or_insert((-k, -k));
                *entry = (entry.0.min(-k), entry.1.max(-k));
            }
        }
    }
    // Only where a base appears to different powers can numerators cancel; elsewhere multiplying
    // out would only cost time.
    if !denominators.values().any(|&(lo, hi)| lo != hi) {
        return None;
    }
    let mut bases: Vec<(Expr, i128)> = denominators
        .into_iter()
        .map(|(b, (_, hi))| (b, hi))
        .collect();
    bases.sort_by(|a, b| symbolic::order::cmp_exprs(a.0, b.0));
    let numerators: Vec<Expr> = terms
        .iter()
        .map(|&t| {
            let scale = bases.iter().map(|&(b, k)| pow(b, num(Rational::int(k))));
            expand(product(std::iter::once(t).chain(scale)))
        })
        .collect();
    let denominator = bases.iter().map(|&(b, k)| pow(b, num(Rational::int(-k))));
    Some(product(denominator.chain([sum(numerators)])))
}

/// Arithmetic operations of `e` with sharing (what the emitted code costs).
fn op_count(e: Expr) -> usize {
    symbolic::post_order(&[e])
        .into_iter()
        .map(|x| match x.node() {
            Node::Add(ts) => ts.len() - 1,
            Node::Mul(fs) => fs.len() - 1,
            Node::Pow(..) | Node::Call(..) | Node::Atan2(..) => 1,
            Node::Num(_) | Node::Sym(_) => 0,
        })
        .sum()
}

/// A term as its coefficient and its factors' exponents.
fn monomial(t: Expr) -> (Rational, Vec<(Expr, Rational)>) {
    let factors = match t.node() {
        Node::Mul(fs) => fs.to_vec(),
        _ => vec![t],
    };
    let mut coeff = Rational::ONE;
    let mut out = Vec::with_capacity(factors.len());
    for f in factors {
        match f.node() {
            Node::Num(r) => coeff = r,
            Node::Pow(b, x) => match x.as_num() {
                Some(r) => out.push((b, r)),
                None => out.push((f, Rational::ONE)),
            },
            _ => out.push((f, Rational::ONE)),
        }
    }
    (coeff, out)
}

fn gcd(a: i128, b: i128) -> i128 {
    let (mut a, mut b) = (a.abs(), b.abs());
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// The rational gcd of the coefficients (negative if all are), so that `6a + 9b = 3 (2a + 3b)`.
fn coefficient_gcd(monomials: &[(Rational, Vec<(Expr, Rational)>)]) -> Rational {
    let (mut num_gcd, mut den_lcm) = (0i128, 1i128);
    for (c, _) in monomials {
        num_gcd = gcd(num_gcd, c.numer());
        let g = gcd(den_lcm, c.denom());
        den_lcm = den_lcm / g * c.denom();
    }
    let g = Rational::new(num_gcd.max(1), den_lcm.max(1)).unwrap_or(Rational::ONE);
    if monomials.iter().all(|(c, _)| c.is_negative()) {
        g.checked_neg().unwrap_or(g)
    } else {
        g
    }
}

/// Greedy multivariate Horner form of a sum: pull out the factor shared by the most terms, recurse
/// on the terms that had it and on the others. Only integer powers are pulled out (a fractional
/// one would assume its base non-negative), and only powers of one sign, so that nothing is divided
/// by what was a numerator.
fn horner(terms: &[Expr]) -> Expr {
    if terms.len() < 2 {
        return sum(terms.iter().copied());
    }
    let monomials: Vec<(Rational, Vec<(Expr, Rational)>)> =
        terms.iter().map(|&t| monomial(t)).collect();
    // A coefficient the terms share comes out first when that leaves fewer multiplications by
    // numbers: `-4 a / 3 - 4 b / 3` costs one as `-4 (a + b) / 3` and one per term otherwise,
    // however the rest factors; `a + 4 b / 3` stays as it is.
    let g = coefficient_gcd(&monomials);
    let scaled_numbers = |scale: Rational| {
        monomials
            .iter()
            .filter(|(c, _)| {
                let c = scale.recip().and_then(|r| c.checked_mul(r)).unwrap_or(*c);
                !(c.is_one() || c.checked_neg().is_some_and(|n| n.is_one()))
            })
            .count()
    };
    if scaled_numbers(g) + 1 < scaled_numbers(Rational::ONE) {
        let inv = num(g.recip().unwrap_or(Rational::ONE));
        let scaled: Vec<Expr> = terms.iter().map(|&t| product([t, inv])).collect();
        return product([num(g), horner(&scaled)]);
    }
    // For each (base, sign of exponent): how many terms have it, and the smallest |exponent|.
    let mut counts: FxHashMap<(Expr, bool), (usize, Rational)> = FxHashMap::default();
    for (_, fs) in &monomials {
        for &(b, e) in fs {
            if !e.is_integer() || e.is_zero() {
                continue;
            }
            let negative = e.is_negative();
            let magnitude = if negative {
                e.checked_neg().unwrap_or(e)
            } else {
                e
            };
            let entry = counts.entry((b, negative)).or_insert((0, magnitude));
            entry.0 += 1;
            if magnitude < entry.1 {
                entry.1 = magnitude;
            }
        }
    }
    let best = counts
        .iter()
        .filter(|(_, (n, _))| *n >= 2)
        .max_by(|a, b| {
            (a.1.0)
                .cmp(&b.1.0)
                .then_with(|| symbolic::order::cmp_exprs(b.0.0, a.0.0))
                .then_with(|| b.0.1.cmp(&a.0.1))
        })
        .map(|(&(b, negative), &(_, magnitude))| {
            (
                b,
                if negative {
                    magnitude.checked_neg().unwrap_or(magnitude)
                } else {
                    magnitude
                },
            )
        });
    let Some((base, exponent)) = best else {
        return sum(terms.iter().copied());
    };
    let has = |fs: &[(Expr, Rational)]| {
        fs.iter()
            .any(|&(b, e)| b == base && e.is_integer() && e.is_negative() == exponent.is_negative())
    };
    let (mut group, mut rest) = (Vec::new(), Vec::new());
    for (t, (_, fs)) in terms.iter().zip(&monomials) {
        if has(fs) {
            group.push(*t)
        } else {
            rest.push(*t)
        }
    }
    let divide = pow(base, num(exponent.checked_neg().unwrap_or(exponent)));
    let inner: Vec<Expr> = group.iter().map(|&t| product([t, divide])).collect();
    let factored = product([pow(base, num(exponent)), horner(&inner)]);
    if rest.is_empty() {
        factored
    } else {
        sum([factored, horner(&rest)])
    }
}

/// Pulls common factors out of one sum, if that changes anything.
fn factor_sum(terms: &[Expr]) -> Option<Expr> {
    let h = horner(terms);
    h.with_node(|n| !matches!(n, Node::Add(ts) if ts.len() == terms.len()))
        .then_some(h)
}

/// Factors every sum in `e`, innermost first.
pub fn factor(e: Expr) -> Expr {
    // Like `for_emission`'s cache: the functions of a model share subexpressions, so the memo
    // lives with the thread's arena.
    thread_local! {
        static MEMO: std::cell::RefCell<FxHashMap<Expr, Expr>> = std::cell::RefCell::new(FxHashMap::default());
    }
    let mut memo = MEMO.with(|m| std::mem::take(&mut *m.borrow_mut()));
    let r = factor_in(e, &mut memo);
    MEMO.with(|m| *m.borrow_mut() = memo);
    r
}

fn factor_in(e: Expr, memo: &mut FxHashMap<Expr, Expr>) -> Expr {
    if let Some(&r) = memo.get(&e) {
        return r;
    }
    let r = match e.node() {
        Node::Num(_) | Node::Sym(_) => e,
        Node::Add(ts) => {
            let rebuilt = sum(ts.iter().map(|&t| factor_in(t, memo)).collect::<Vec<_>>());
            match rebuilt.node() {
                Node::Add(rs) => factor_sum(&rs).unwrap_or(rebuilt),
                _ => rebuilt,
            }
        }
        Node::Mul(fs) => product(fs.iter().map(|&f| factor_in(f, memo)).collect::<Vec<_>>()),
        Node::Pow(b, x) => pow(factor_in(b, memo), factor_in(x, memo)),
        Node::Call(f, x) => symbolic::call(f, factor_in(x, memo)),
        Node::Atan2(y, x) => symbolic::atan2(factor_in(y, memo), factor_in(x, memo)),
    };
    memo.insert(e, r);
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use symbolic::Symbol;

    fn vars() -> (Expr, Expr, Expr) {
        (
            Symbol::free("a").expr(),
            Symbol::free("b").expr(),
            Symbol::free("c").expr(),
        )
    }

    #[test]
    fn a_shared_coefficient_comes_out() {
        let (a, b, c) = vars();
        let k = num(Rational::new(-4, 3).unwrap_or(Rational::ONE));
        let e = expand(k * a * c + k * b * c * c + 2 * k * a * b);
        let f = factor(e);
        assert!(op_count(f) < op_count(e), "{e} -> {f}");
        let point: FxHashMap<Symbol, f64> = [("a", 0.7), ("b", -1.3), ("c", 2.1)]
            .into_iter()
            .map(|(n, v)| (Symbol::free(n), v))
            .collect();
        let (ve, vf) = (
            symbolic::eval(e, &point).unwrap(),
            symbolic::eval(f, &point).unwrap(),
        );
        assert!((ve - vf).abs() < 1e-14 * ve.abs(), "{ve} vs {vf}");
    }

    #[test]
    fn mixed_coefficients_stay() {
        let (a, b, _) = vars();
        let e = expand(a + num(Rational::new(4, 3).unwrap_or(Rational::ONE)) * b);
        assert_eq!(factor(e), e);
    }
}
