//! The identities Horner's rule tries before it pulls out common factors, which no choice of
//! common factors finds: `sin^2 + cos^2 = 1`, the angle-sum formulas, and binomial squares.

use symbolic::{Expr, Func, Node, Rational, call, product, sum};

use super::horner::Term;

/// The terms with one trigonometric identity applied: [`pythagorean`], else [`angle_sum`].
pub(super) fn trigonometric(terms: &[Term]) -> Option<Vec<Term>> {
    // A cancelling angle needs a sine or cosine of a sum: most models have none.
    pythagorean(terms).or_else(|| symbolic::trig_of_sums().then(|| angle_sum(terms)).flatten())
}

/// The terms with one pair `c R sin(u)^2 + c R cos(u)^2` among them written as `c R` (a rod's
/// kinetic energy, `(l θ' cos θ)^2 + (l θ' sin θ)^2`, has one). `None` if there is no such pair.
fn pythagorean(terms: &[Term]) -> Option<Vec<Term>> {
    // Each factor `f(u)^k`, `k >= 2`, `f` sine or cosine: its term, its place there and `u`. One
    // pass over the factors for both (a plain loop: most sums have neither).
    let (mut sines, mut cosines): (Vec<(usize, usize, Expr)>, Vec<_>) = (Vec::new(), Vec::new());
    for (j, t) in terms.iter().enumerate() {
        for (at, &(b, e)) in t.factors.iter().enumerate() {
            // The exponent first: it is at hand, the call is looked up in the arena.
            if e.as_integer().is_none_or(|k| k < 2) {
                continue;
            }
            match b.as_call() {
                Some((Func::Sin, u)) => sines.push((j, at, u)),
                Some((Func::Cos, u)) => cosines.push((j, at, u)),
                _ => {}
            }
        }
    }
    if cosines.is_empty() {
        return None;
    }
    for (i, s, u) in sines {
        // Compared as they stand, each divided by its square in place: only the pair found is
        // divided for real.
        let partner = cosines.iter().find(|&&(j, c, v)| {
            j != i
                && v == u
                && terms[j].coefficient == terms[i].coefficient
                && divided_alike(&terms[i], &[s], &terms[j], &[c], Rational::int(2))
        });
        if let Some(&(j, _, _)) = partner {
            let (b, _) = terms[i].factors[s];
            let rest = terms[i].clone().times(b, Rational::int(-2))?;
            let mut fewer = without(terms, [i, j]);
            fewer.push(rest);
            return Some(fewer);
        }
    }
    None
}

/// The terms with one pair `c R cos(u) cos(w) ± c R sin(u) sin(w)` or `c R sin(u) cos(w) ±
/// c R cos(u) sin(w)` among them written as one function of `u ∓ w` (of `u ± w`), where that
/// angle has fewer terms than `u` or `w`: a second link's absolute angle `q1 + q2` makes the
/// acrobot's `sin(q1) sin(q1 + q2) + cos(q1) cos(q1 + q2)`, which is `cos(q2)`. Angles that do
/// not cancel (`cos(a) cos(b) + sin(a) sin(b)` of two free angles) stay: a new call would cost
/// more than the products of the calls made anyway. `None` if there is no such pair.
fn angle_sum(terms: &[Term]) -> Option<Vec<Term>> {
    // Each factor `f(u)^k`, `k >= 1`, `f` sine or cosine: its term, its place there, whether it
    // is a sine, and `u`. A plain loop: most sums have none.
    let mut trig: Vec<(usize, usize, bool, Expr)> = Vec::new();
    for (j, t) in terms.iter().enumerate() {
        for (at, &(b, e)) in t.factors.iter().enumerate() {
            if e.as_integer().is_none_or(|k| k < 1) {
                continue;
            }
            match b.as_call() {
                Some((Func::Sin, u)) => trig.push((j, at, true, u)),
                Some((Func::Cos, u)) => trig.push((j, at, false, u)),
                _ => {}
            }
        }
    }
    // Two terms of two such factors each.
    if trig.len() < 4 {
        return None;
    }
    for (n, &(i, x, x_sine, u)) in trig.iter().enumerate() {
        for &(i_y, y, y_sine, w) in &trig[n + 1..] {
            if i_y != i || u == w {
                continue;
            }
            // The partner: the other function of each angle, both in one other term.
            let other = |j: usize, sine: bool, v: Expr| {
                trig.iter()
                    .find(|&&(k, _, s, a)| k == j && s != sine && a == v)
                    .map(|&(_, at, _, _)| at)
            };
            for &(j, ..) in trig.iter().filter(|&&(j, _, _, _)| j != i) {
                let (Some(xp), Some(yp)) = (other(j, x_sine, u), other(j, y_sine, w)) else {
                    continue;
                };
                let (a, b) = (&terms[i], &terms[j]);
                let same = a.coefficient == b.coefficient;
                if !same && a.coefficient.checked_neg() != Some(b.coefficient) {
                    continue;
                }
                if !divided_alike(a, &[x, y], b, &[xp, yp], Rational::ONE) {
                    continue;
                }
                // The term each formula starts with, whose coefficient the result takes:
                // `cos u cos w ± sin u sin w = cos(u ∓ w)`, `sin u cos w ± cos u sin w =
                // sin(u ± w)`.
                let (lead, f, angle) = if x_sine == y_sine {
                    let lead = if x_sine { (j, [xp, yp]) } else { (i, [x, y]) };
                    (lead, Func::Cos, if same { u - w } else { u + w })
                } else {
                    // The leading term holds the sine of `u`: `i` if `x` is that sine.
                    let lead = if x_sine { (i, [x, y]) } else { (j, [xp, yp]) };
                    (lead, Func::Sin, if same { u + w } else { u - w })
                };
                // Expanded, so that `q1 - (q1 + q2)` is `-q2`.
                let angle = symbolic::expand(angle);
                if addends(angle) >= addends(u).max(addends(w)) {
                    continue;
                }
                let (k, places) = lead;
                let rest = symbolic::from_monomial(
                    terms[k].coefficient,
                    &divided(&terms[k], &places, Rational::ONE).collect::<Vec<_>>(),
                );
                let mut fewer = without(terms, [i, j]);
                // Zero where the angles differ only in form (`2 (a + b)` and `2 a + 2 b`) and the
                // formula is a sine's: the pair cancels.
                let new = product([rest, call(f, angle)]);
                if !new.is_zero() {
                    fewer.push(Term::of(new));
                }
                return Some(fewer);
            }
        }
    }
    None
}

/// The terms but the two at `pair`, in their order.
fn without(terms: &[Term], pair: [usize; 2]) -> Vec<Term> {
    let mut rest = Vec::with_capacity(terms.len());
    rest.extend(
        terms
            .iter()
            .enumerate()
            .filter(|(k, _)| !pair.contains(k))
            .map(|(_, t)| t.clone()),
    );
    rest
}

/// How many terms `e` has as a sum: one if it is not a sum.
fn addends(e: Expr) -> usize {
    e.with_node(|n| if let Node::Add(ts) = n { ts.len() } else { 1 })
}

/// The factors of `t` with the power `by` taken off each of those at `at`.
fn divided<'a>(
    t: &'a Term,
    at: &'a [usize],
    by: Rational,
) -> impl Iterator<Item = (Expr, Rational)> + 'a {
    let minus = by.checked_neg();
    t.factors
        .iter()
        .enumerate()
        .filter_map(move |(k, &(base, e))| {
            if !at.contains(&k) {
                return Some((base, e));
            }
            let e = e.checked_add(minus?)?;
            (!e.is_zero()).then_some((base, e))
        })
}

/// Whether `a` with the power `by` of each of its factors at `at` taken off has the factors of
/// `b` with that power of each at `bt` taken off, in whatever order.
fn divided_alike(a: &Term, at: &[usize], b: &Term, bt: &[usize], by: Rational) -> bool {
    divided(a, at, by).count() == divided(b, bt, by).count()
        && divided(a, at, by).all(|f| divided(b, bt, by).any(|g| g == f))
}

/// The terms with one `c A^2 + c B^2 ± 2 c A B` among them (`A`, `B` monomials) written as
/// `c G^2 (a ± b)^2`, `G` the monomial `A` and `B` share: three terms and their products become
/// one square, which no choice of common factors finds (the Coriolis terms of Appendix A hold
/// `(X X' + Y Y')^2 / h^4`). `None` if there is no such triple.
pub(super) fn binomial_square(terms: &[Term]) -> Option<Vec<Term>> {
    // Two squares and their cross term: fewer terms cannot hold one.
    if terms.len() < 3 {
        return None;
    }
    // The terms that are squares: every exponent an even integer. Their roots are built only for
    // a pair that the coefficients admit: most pairs of squares have no cross term.
    let squares: Vec<usize> = (0..terms.len())
        .filter(|&i| {
            terms[i]
                .factors
                .iter()
                .all(|&(_, e)| e.as_integer().is_some_and(|k| k % 2 == 0))
        })
        .collect();
    let root = |t: &Term| {
        let factors = t
            .factors
            .iter()
            // `t` is a square: each exponent is an integer, its numerator.
            .map(|&(b, e)| (b, Rational::int(e.numer() / 2)))
            .collect();
        Term::new(Rational::ONE, factors)
    };
    for (n, &i) in squares.iter().enumerate() {
        for &j in &squares[n + 1..] {
            let c = terms[i].coefficient;
            if terms[j].coefficient != c {
                continue;
            }
            let twice = c.checked_mul(Rational::int(2))?;
            let minus_twice = twice.checked_neg();
            if !terms
                .iter()
                .any(|t| t.coefficient == twice || Some(t.coefficient) == minus_twice)
            {
                continue;
            }
            let Some((k, sign)) = (0..terms.len()).find_map(|k| {
                if k == i || k == j {
                    return None;
                }
                let ck = terms[k].coefficient;
                let sign = if ck == twice {
                    Rational::ONE
                } else if minus_twice == Some(ck) {
                    Rational::MINUS_ONE
                } else {
                    return None;
                };
                is_cross(&terms[k], &terms[i], &terms[j]).then_some((k, sign))
            }) else {
                continue;
            };
            let (a, b) = (&root(&terms[i]), &root(&terms[j]));
            // The shared monomial: each common base to the exponent nearer zero, when both have
            // the same sign.
            let shared: Vec<(Expr, Rational)> = a
                .factors
                .iter()
                .filter_map(|&(base, ea)| {
                    let &(_, eb) = b.factors.iter().find(|f| f.0 == base)?;
                    (ea.is_negative() == eb.is_negative()).then_some((
                        base,
                        if ea.is_negative() {
                            ea.max(eb)
                        } else {
                            ea.min(eb)
                        },
                    ))
                })
                .collect();
            // `a / G` and `± b / G` divided on the lists, and `c G^2 (...)^2` put together as one
            // monomial: no product of interned terms to cancel `G` out again.
            let over_g = |t: &Term, coefficient: Rational| {
                let t = Term::new(coefficient, t.factors.clone());
                shared
                    .iter()
                    .try_fold(t, |acc, &(base, e)| acc.times(base, e.checked_neg()?))
                    .map(|q| q.expr())
            };
            let inner = sum([over_g(a, Rational::ONE)?, over_g(b, sign)?]);
            let mut powers = shared
                .iter()
                .map(|&(base, e)| Some((base, e.checked_add(e)?)))
                .collect::<Option<Vec<_>>>()?;
            powers.push((inner, Rational::int(2)));
            let square = symbolic::from_monomial(c, &powers);
            let mut fewer: Vec<Term> = terms
                .iter()
                .enumerate()
                .filter(|&(t, _)| t != i && t != j && t != k)
                .map(|(_, t)| t.clone())
                .collect();
            fewer.push(Term::of(square));
            return Some(fewer);
        }
    }
    None
}

/// Whether `t` has the factors of `sqrt(a) sqrt(b)`, `a` and `b` squares (every exponent an even
/// integer), in whatever order: read off the lists, since most candidates are not, and building
/// the roots and their product for each would only be thrown away.
fn is_cross(t: &Term, a: &Term, b: &Term) -> bool {
    let exponent = |s: &Term, base: Expr| {
        s.factors
            .iter()
            .find(|f| f.0 == base)
            .map_or(0, |f| f.1.numer())
    };
    // Each exponent is even: halves first, so that the sum cannot overflow.
    let half = |base: Expr| exponent(a, base) / 2 + exponent(b, base) / 2;
    // The bases of the product: those of `a` that `b` does not cancel, and those of `b` alone.
    let bases = a.factors.iter().filter(|f| half(f.0) != 0).count()
        + b.factors
            .iter()
            .filter(|f| a.factors.iter().all(|g| g.0 != f.0))
            .count();
    t.factors.len() == bases
        && t.factors
            .iter()
            .all(|&(base, e)| e.is_integer() && e.numer() == half(base))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simplify::tests::{value, vars};
    use crate::simplify::{factor, op_count};
    use symbolic::{expand, num};

    #[test]
    fn binomial_squares_are_found_with_either_sign() {
        let (a, b, c) = vars();
        let k = num(Rational::new(-4, 3).unwrap_or(Rational::ONE));
        let point = [("a", 0.7), ("b", -1.3), ("c", 2.1)];
        for sign in [1, -1] {
            // k c^2 (a^2 b^2 ± 2 a b c + c^2) + a: a square of (a b ± c) times k c^2, plus a.
            let e = expand(
                k * c.powi(2) * (a.powi(2) * b.powi(2) + 2 * sign * a * b * c + c.powi(2)) + a,
            );
            let f = factor(e);
            // Either orientation: the canonical order may write `(c - a b)^2`.
            let nodes = symbolic::post_order(&[f]);
            let holds_square = [a * b + sign * c, -(a * b) - sign * c]
                .iter()
                .any(|inner| nodes.contains(&inner.powi(2)));
            assert!(holds_square, "{e} -> {f}");
            assert!(op_count(f) < op_count(e), "{e} -> {f}");
            let (ve, vf) = (value(e, &point), value(f, &point));
            assert!((ve - vf).abs() < 1e-13 * ve.abs(), "{ve} vs {vf}");
        }
        // Not a square: the cross term's coefficient is off.
        let e = expand(a.powi(2) + 3 * a * b + b.powi(2));
        assert!(
            !symbolic::post_order(&[factor(e)])
                .iter()
                .any(|x| *x == (a + b).powi(2))
        );
    }

    #[test]
    fn cross_terms_read_off_the_lists_are_the_products_of_the_roots() {
        let (a, b, c) = vars();
        let bases = [a, b, c, a.sin()];
        let mut state = 7u64;
        let mut below = |n: u64| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 33) % n) as usize
        };
        let list = |below: &mut dyn FnMut(u64) -> usize, exponents: &[i128]| {
            let mut factors: Vec<(Expr, Rational)> = bases
                .iter()
                .filter_map(|&x| {
                    let k = exponents[below(exponents.len() as u64)];
                    (k != 0).then_some((x, Rational::int(k)))
                })
                .collect();
            if below(2) == 0 {
                factors.reverse();
            }
            factors
        };
        let root = |s: &Term| {
            let factors = s
                .factors
                .iter()
                .map(|&(x, e)| (x, Rational::int(e.numer() / 2)));
            Term::new(Rational::ONE, factors.collect())
        };
        let mut crosses = 0;
        for _ in 0..2000 {
            let x = Term::new(Rational::ONE, list(&mut below, &[-4, -2, 0, 0, 2, 4]));
            let y = Term::new(Rational::ONE, list(&mut below, &[-2, 0, 0, 2, 6]));
            // The general path: the roots multiplied on the lists.
            let cross = root(&y)
                .factors
                .iter()
                .try_fold(root(&x), |acc, &(base, e)| acc.times(base, e))
                .unwrap_or_else(|| root(&x));
            let mut t = Term::new(Rational::ONE, list(&mut below, &[-2, -1, 0, 0, 1, 2, 3]));
            if below(2) == 0 {
                t = cross.clone();
                t.factors.reverse();
                if below(3) == 0 {
                    t.factors.pop();
                }
            }
            let same = t.factors.len() == cross.factors.len()
                && t.factors.iter().all(|f| cross.factors.contains(f));
            assert_eq!(is_cross(&t, &x, &y), same, "{t:?} {x:?} {y:?}");
            crosses += usize::from(same);
        }
        assert!(crosses > 300, "{crosses}");
    }

    #[test]
    fn sine_squared_plus_cosine_squared_is_one() {
        let (a, b, c) = vars();
        let (s, co) = (symbolic::call(Func::Sin, c), symbolic::call(Func::Cos, c));
        let e = expand(
            3 * a * b.powi(2) * (s.powi(2) + co.powi(2)) + a * s.powi(3) + a * s * co.powi(2),
        );
        let f = factor(e);
        // 3 a b^2 + a sin(c): both pairs collapse.
        assert_eq!(f, factor(expand(3 * a * b.powi(2) + a * s)), "{e} -> {f}");
        // Different arguments or coefficients stay.
        let kept = expand(a * s.powi(2) + 2 * a * co.powi(2));
        assert!(symbolic::post_order(&[factor(kept)]).contains(&co.powi(2)));
    }

    #[test]
    fn angle_sums_that_cancel_are_one_call() {
        let (a, b, c) = vars();
        let (sin, cos) = (
            |x: Expr| symbolic::call(Func::Sin, x),
            |x: Expr| symbolic::call(Func::Cos, x),
        );
        // Angles whose difference (`w`) or sum (`v`) with `a` is `b`.
        let (w, v) = (a + b, b - a);
        let point = [("a", 0.7), ("b", -1.3), ("c", 2.1)];
        // Each formula, with either angle first, and a rest `3 c` around it.
        let pairs = [
            sin(a) * sin(w) + cos(a) * cos(w),
            sin(w) * cos(a) - cos(w) * sin(a),
            sin(a) * cos(w) - cos(a) * sin(w),
            cos(a) * cos(v) - sin(a) * sin(v),
            sin(a) * cos(v) + cos(a) * sin(v),
            sin(v) * sin(a) - cos(v) * cos(a),
        ];
        for pair in pairs {
            let e = expand(3 * c * pair + c.powi(2));
            let f = factor(e);
            let (ve, vf) = (value(e, &point), value(f, &point));
            assert!(
                (ve - vf).abs() < 1e-13 * ve.abs(),
                "{e} -> {f}: {ve} vs {vf}"
            );
            let calls = symbolic::post_order(&[f])
                .into_iter()
                .filter(|x| x.as_call().is_some())
                .count();
            // One call, of `b`.
            assert_eq!(calls, 1, "{e} -> {f}");
            assert!(op_count(f) < op_count(e), "{e} -> {f}");
        }
        // Angles equal but in form (not expanded, as `factor` may be given them): the sine's
        // formula is zero.
        let (u, v2) = (2 * (a + b), 2 * a + 2 * b);
        let e = sin(u) * cos(v2) - cos(u) * sin(v2) + c;
        assert_ne!(u, v2);
        assert_eq!(factor(e), c, "{e}");
        // Two free angles stay (a call of `a - b` would be a third call), as does an angle that
        // grows (`cos(2 a + b)`), and terms whose coefficients or rests differ.
        for kept in [
            cos(a) * cos(b) + sin(a) * sin(b),
            cos(a) * cos(w) - sin(a) * sin(w),
            2 * cos(a) * cos(w) + sin(a) * sin(w),
            c * cos(a) * cos(w) + sin(a) * sin(w),
        ] {
            let f = factor(expand(kept));
            assert!(
                symbolic::post_order(&[f]).contains(&cos(a)),
                "{kept} -> {f}"
            );
        }
    }
}
