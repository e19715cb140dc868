//! The two identities Horner's rule tries before it pulls out common factors, which no choice of
//! common factors finds: `sin^2 + cos^2 = 1` and binomial squares.

use symbolic::{Expr, Func, Rational, sum};

use super::horner::Term;

/// The terms with one pair `c R sin(u)^2 + c R cos(u)^2` among them written as `c R` (a rod's
/// kinetic energy, `(l θ' cos θ)^2 + (l θ' sin θ)^2`, has one). `None` if there is no such pair.
pub(super) fn pythagorean(terms: &[Term]) -> Option<Vec<Term>> {
    // Each factor `f(u)^k`, `k >= 2`, `f` sine or cosine: its term, its place there and `u`.
    let squares = |func: Func| {
        terms.iter().enumerate().flat_map(move |(j, t)| {
            t.factors
                .iter()
                .enumerate()
                .filter_map(move |(at, &(b, e))| {
                    // The exponent first: it is at hand, the call is looked up in the arena.
                    if e.as_integer().is_none_or(|k| k < 2) {
                        return None;
                    }
                    Some((j, at, b.as_call().filter(|c| c.0 == func)?.1))
                })
        })
    };
    let cosines: Vec<(usize, usize, Expr)> = squares(Func::Cos).collect();
    if cosines.is_empty() {
        return None;
    }
    for (i, s, u) in squares(Func::Sin) {
        // Compared as they stand, each divided by its square in place: only the pair found is
        // divided for real.
        let partner = cosines.iter().find(|&&(j, c, v)| {
            j != i
                && v == u
                && terms[j].coefficient == terms[i].coefficient
                && divided_alike(&terms[i], s, &terms[j], c)
        });
        if let Some(&(j, _, _)) = partner {
            let (b, _) = terms[i].factors[s];
            let rest = terms[i].clone().times(b, Rational::int(-2))?;
            let mut fewer: Vec<Term> = terms
                .iter()
                .enumerate()
                .filter(|&(k, _)| k != i && k != j)
                .map(|(_, t)| t.clone())
                .collect();
            fewer.push(rest);
            return Some(fewer);
        }
    }
    None
}

/// Whether `a` divided by the square of its factor at `i` has the factors of `b` divided by the
/// square of its factor at `j` (both to integer powers of at least two), in whatever order.
fn divided_alike(a: &Term, i: usize, b: &Term, j: usize) -> bool {
    fn divided(t: &Term, at: usize) -> impl Iterator<Item = (Expr, Rational)> + '_ {
        t.factors
            .iter()
            .enumerate()
            .filter_map(move |(k, &(base, e))| {
                if k != at {
                    return Some((base, e));
                }
                let e = e.checked_add(Rational::int(-2))?;
                (!e.is_zero()).then_some((base, e))
            })
    }
    divided(a, i).count() == divided(b, j).count()
        && divided(a, i).all(|f| divided(b, j).any(|g| g == f))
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
            let (a, b) = (&root(&terms[i]), &root(&terms[j]));
            let cross = b
                .factors
                .iter()
                .try_fold(a.clone(), |acc, &(base, e)| acc.times(base, e))?;
            let Some((k, sign)) = (0..terms.len()).find_map(|k| {
                if k == i || k == j || !terms[k].same_monomial(&cross) {
                    return None;
                }
                let ck = terms[k].coefficient;
                if ck == twice {
                    Some((k, Rational::ONE))
                } else if minus_twice == Some(ck) {
                    Some((k, Rational::MINUS_ONE))
                } else {
                    None
                }
            }) else {
                continue;
            };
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
}
