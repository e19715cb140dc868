//! Greedy multivariate Horner form of a sum, on coefficient and exponent lists (`Term`), and the
//! rational gcd of coefficients that it pulls out first.

use symbolic::{Expr, Node, Rational, num, pow, product, sum};

use super::identities::{binomial_square, trigonometric};
use super::{Monomial, monomial};

/// The gcd of `|a|` and `|b|` ([`symbolic::gcd`]), 1 where it does not fit an `i128` (only for
/// `|i128::MIN|`), which leaves a coefficient where it is.
pub(super) fn gcd(a: i128, b: i128) -> i128 {
    i128::try_from(symbolic::gcd(a, b)).unwrap_or(1)
}

/// The rational gcd of the coefficients (negative if all are), so that `6a + 9b = 3 (2a + 3b)`.
pub(crate) fn coefficient_gcd(coefficients: impl IntoIterator<Item = Rational>) -> Rational {
    let (mut num_gcd, mut den_lcm, mut all_negative) = (0i128, 1i128, true);
    for c in coefficients {
        // Once one, the gcd stays one: no more divisions.
        if num_gcd != 1 {
            num_gcd = gcd(num_gcd, c.numer());
        }
        // An integer leaves the lcm as it is (and 128-bit division is a library call).
        if !c.is_integer() {
            let g = gcd(den_lcm, c.denom());
            // A denominator that the lcm so far divides is the new lcm: no division.
            den_lcm = if g == den_lcm {
                c.denom()
            } else {
                den_lcm / g * c.denom()
            };
        }
        all_negative &= c.is_negative();
    }
    // Integer coefficients (the usual case) leave nothing to reduce.
    let g = if den_lcm == 1 {
        Rational::int(num_gcd.max(1))
    } else {
        Rational::new(num_gcd.max(1), den_lcm.max(1)).unwrap_or(Rational::ONE)
    };
    if all_negative {
        g.checked_neg().unwrap_or(g)
    } else {
        g
    }
}

/// A term as Horner's rule works on it: its coefficient and its factors' exponents. Dividing a
/// factor out or scaling the coefficient edits the lists; the term is interned only once, when
/// it leaves the rule.
#[derive(Clone, Debug)]
pub(super) struct Term {
    pub(super) coefficient: Rational,
    pub(super) factors: Vec<(Expr, Rational)>,
    /// The interned term the lists were read from, while they are unchanged: most terms leave
    /// the rule as they came, and rebuilding them would only make the same node again.
    interned: Option<Expr>,
}

impl Term {
    pub(super) fn of(t: Expr) -> Term {
        let (coefficient, factors) = monomial(t);
        Term {
            coefficient,
            factors,
            interned: Some(t),
        }
    }

    /// A term built from its lists, with no interned form yet.
    pub(super) fn new(coefficient: Rational, factors: Vec<(Expr, Rational)>) -> Term {
        Term {
            coefficient,
            factors,
            interned: None,
        }
    }

    pub(super) fn expr(&self) -> Expr {
        self.interned
            .unwrap_or_else(|| symbolic::from_monomial(self.coefficient, &self.factors))
    }

    /// The term times `base^e`.
    pub(super) fn times(mut self, base: Expr, e: Rational) -> Option<Term> {
        match self.factors.iter().position(|f| f.0 == base) {
            Some(i) => {
                let sum = self.factors[i].1.checked_add(e)?;
                if sum.is_zero() {
                    self.factors.remove(i);
                } else {
                    self.factors[i].1 = sum;
                }
            }
            None => self.factors.push((base, e)),
        }
        self.interned = None;
        Some(self)
    }
}

/// For each (base, sign of exponent) in some terms: how many of them have it, and the smallest
/// magnitude of its exponent.
type Counts = Vec<((Expr, bool), (usize, i128))>;

/// The first move of Horner's rule on a sum's terms.
enum Step {
    /// A Pythagorean pair or a binomial square collapsed: fewer terms, to factor again.
    Fewer(Vec<Term>),
    /// A coefficient the terms share, and the terms' coefficients divided by it (their factors
    /// stay as they are, so the terms are not copied to scale them).
    Scale(Rational, Vec<Rational>),
    /// The power of a base that the most terms share, to pull out of them.
    Factor(Expr, Rational),
    /// Nothing to pull out: the sum stays as it is.
    Keep,
}

/// Which identities the terms of a sum may still hold. Each step of Horner's rule leaves terms in
/// which it can tell that one cannot appear, so that it is not looked for again.
#[derive(Clone, Copy)]
struct Identities {
    /// `sin^2 + cos^2 = 1` and the angle-sum formulas ([`trigonometric`]): pairs of terms whose
    /// rests agree.
    trigonometric: bool,
    binomial: bool,
}

impl Identities {
    /// Terms nothing is known of.
    const ANY: Identities = Identities {
        trigonometric: true,
        binomial: true,
    };
    /// Terms that hold neither identity: some of the terms, or all of them scaled by one number,
    /// in which neither was found.
    const NONE: Identities = Identities {
        trigonometric: false,
        binomial: false,
    };

    /// Terms that held no identity, all divided by `base^exponent`: `t_i / sin^2 = t_j / cos^2`,
    /// like the rests of an angle-sum pair, holds after the division only if it held before, and
    /// so do the squares and their cross term when `exponent` is even. A square can appear under
    /// an odd power (`x^3 + 2 x^2 y + x y^2` divided by `x`).
    fn divided(exponent: Rational) -> Identities {
        Identities {
            trigonometric: false,
            binomial: exponent.numer() % 2 != 0,
        }
    }
}

/// Greedy multivariate Horner form of the sum of `terms`, whose first move is `step`: pull out the
/// factor shared by the most terms, recurse on the terms that had it and on the others. Only
/// integer powers are pulled out (a fractional one would assume its base non-negative), and only
/// powers of one sign, so that nothing is divided by what was a numerator. `addends` is scratch:
/// the form's addends are collected on top of it, and taken off.
fn horner(terms: Vec<Term>, step: Step, counts: &mut Counts, addends: &mut Vec<Expr>) -> Expr {
    let start = addends.len();
    horner_addends(terms, step, counts, addends);
    match addends[start..] {
        [one] => addends.pop().unwrap_or(one),
        _ => sum(addends.drain(start..)),
    }
}

/// Pushes the addends of [`horner`] onto `addends`: the terms that lack the factor pulled out go
/// on as addends of the same sum, so that no sum of them is built only to be flattened into it.
fn horner_addends(terms: Vec<Term>, step: Step, counts: &mut Counts, addends: &mut Vec<Expr>) {
    let (base, exponent) = match step {
        Step::Keep => return addends.extend(terms.iter().map(Term::expr)),
        Step::Fewer(fewer) => {
            let step = first_step(&fewer, Identities::ANY, counts);
            return horner_addends(fewer, step, counts, addends);
        }
        Step::Scale(g, coefficients) => {
            let scaled: Vec<Term> = terms
                .into_iter()
                .zip(coefficients)
                .map(|(t, c)| Term::new(c, t.factors))
                .collect();
            let step = first_step(&scaled, Identities::NONE, counts);
            let scaled = horner(scaled, step, counts, addends);
            return addends.push(product([num(g), scaled]));
        }
        Step::Factor(base, exponent) => (base, exponent),
    };
    let has = |t: &Term| {
        t.factors
            .iter()
            .any(|&(b, e)| b == base && e.is_integer() && e.is_negative() == exponent.is_negative())
    };
    let divide = exponent.checked_neg().unwrap_or(exponent);
    // The terms with the factor leave `terms`, divided on the way, and the others stay in it, in
    // their order: one pass, and one new list.
    let mut rest = terms;
    let mut inner = Vec::with_capacity(rest.len());
    inner.extend(
        rest.extract_if(.., |t| has(t))
            .filter_map(|t| t.times(base, divide)),
    );
    let step = first_step(&inner, Identities::divided(exponent), counts);
    let inner = horner(inner, step, counts, addends);
    addends.push(product([pow(base, num(exponent)), inner]));
    if !rest.is_empty() {
        let step = first_step(&rest, Identities::NONE, counts);
        horner_addends(rest, step, counts, addends);
    }
}

/// What [`horner`] does first with `terms`, which may hold `identities`; `counts` is
/// scratch.
fn first_step(terms: &[Term], identities: Identities, counts: &mut Counts) -> Step {
    if terms.len() < 2 {
        return Step::Keep;
    }
    let fewer = identities
        .trigonometric
        .then(|| trigonometric(terms))
        .flatten()
        .or_else(|| {
            identities
                .binomial
                .then(|| binomial_square(terms))
                .flatten()
        });
    if let Some(fewer) = fewer {
        return Step::Fewer(fewer);
    }
    // A coefficient the terms share comes out first when that leaves fewer multiplications by
    // numbers: `-4 a / 3 - 4 b / 3` costs one as `-4 (a + b) / 3` and one per term otherwise,
    // however the rest factors; `a + 4 b / 3` stays as it is.
    let g = coefficient_gcd(terms.iter().map(|t| t.coefficient));
    // The coefficients that stay numbers to multiply by once `scale` is divided out: all but
    // `scale` and `-scale` (exact rationals, so a quotient is one or minus one only for these).
    let scaled_numbers = |scale: Rational| {
        let minus = scale.checked_neg();
        terms
            .iter()
            .filter(|t| t.coefficient != scale && Some(t.coefficient) != minus)
            .count()
    };
    // Dividing by one or minus one leaves as many of them.
    let unit = g.is_one() || g == Rational::MINUS_ONE;
    if !unit
        && scaled_numbers(g) + 1 < scaled_numbers(Rational::ONE)
        && let Some(inv) = g.recip()
    {
        let scaled: Option<Vec<Rational>> = terms
            .iter()
            .map(|t| t.coefficient.checked_mul(inv))
            .collect();
        if let Some(scaled) = scaled {
            return Step::Scale(g, scaled);
        }
    }
    // For each (base, sign of exponent): how many terms have it, and the smallest |exponent|. A
    // list (with room for two bases a term, so that it rarely grows): a sum has few distinct
    // bases, and the choice below does not depend on the order.
    // Counted on machine integers: only integer exponents are pulled out.
    counts.clear();
    counts.reserve(2 * terms.len());
    for t in terms {
        for &(b, e) in &t.factors {
            let Some(k) = e.as_integer().filter(|&k| k != 0) else {
                continue;
            };
            let key = (b, k < 0);
            let magnitude = k.checked_abs().unwrap_or(k);
            let i = match counts.iter().position(|c| c.0 == key) {
                Some(i) => i,
                None => {
                    counts.push((key, (0, magnitude)));
                    counts.len() - 1
                }
            };
            let entry = &mut counts[i].1;
            entry.0 += 1;
            entry.1 = entry.1.min(magnitude);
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
        .map(|&((b, negative), (_, magnitude))| {
            let k = if negative {
                magnitude.checked_neg().unwrap_or(magnitude)
            } else {
                magnitude
            };
            (b, Rational::int(k))
        });
    match best {
        Some((base, exponent)) => Step::Factor(base, exponent),
        None => Step::Keep,
    }
}

/// Pulls common factors out of the sum of `terms`, whose [`monomial`]s are `monomials`, if that
/// changes anything.
pub(super) fn factor_sum(terms: &[Expr], monomials: Vec<Monomial>) -> Option<Expr> {
    let len = terms.len();
    let terms: Vec<Term> = monomials
        .into_iter()
        .zip(terms)
        .map(|((coefficient, factors), &t)| Term {
            coefficient,
            factors,
            interned: Some(t),
        })
        .collect();
    // Nothing to pull out of the whole sum: it stays, without being rebuilt to find that out.
    // One list of counts for every step: each step is done with it before the next begins.
    let mut counts = Counts::new();
    let step = match first_step(&terms, Identities::ANY, &mut counts) {
        Step::Keep => return None,
        step => step,
    };
    let h = horner(terms, step, &mut counts, &mut Vec::new());
    h.with_node(|n| !matches!(n, Node::Add(ts) if ts.len() == len))
        .then_some(h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simplify::tests::vars;
    use crate::simplify::{factor, op_count};
    use rustc_hash::FxHashMap;
    use symbolic::{Symbol, expand};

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
