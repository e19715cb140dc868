//! Simplification for emission: expand so that like terms meet and cancel, then pull common
//! factors out of every sum (`a x / h^4 + b x^3 / h^4 = x (a + b x^2) / h^4`), which is what a person
//! deriving Appendix A by hand does, and what keeps the operation count of the emitted code low.
//! The common denominator is tried in `together`, Horner's rule is in `horner`, and the
//! identities it tries first are in `identities`.

mod horner;
mod identities;
mod together;

use symbolic::{Expr, ExprMemo, Node, Rational, expand, pow, product, sum};

pub(crate) use horner::coefficient_gcd;
use horner::factor_sum;
pub(crate) use together::together;

/// The form in which an expression is emitted: expanded (like terms cancel), then factored
/// (common factors out of every sum, `sin^2 + cos^2 = 1`, angle sums, binomial squares); what a person would
/// write by hand.
pub fn for_emission(e: Expr) -> Expr {
    // The functions of one model share most of their expressions (the same pivots, the same
    // forces), so the result is cached for the thread, like the arena it refers to.
    thread_local! {
        static CACHE: std::cell::RefCell<ExprMemo> = std::cell::RefCell::default();
    }
    if let Some(r) = CACHE.with(|c| c.borrow().get(e)) {
        return r;
    }
    let r = factored(expand(e));
    CACHE.with(|c| c.borrow_mut().insert(e, r));
    r
}

/// The expanded `e` factored, or brought over a common denominator and factored where that
/// costs fewer operations.
fn factored(e: Expr) -> Expr {
    let terms = e.with_node(|n| match n {
        Node::Add(ts) => Some(ts.to_vec()),
        _ => None,
    });
    let Some(terms) = terms else {
        return factor(e);
    };
    // The common denominator and Horner's rule take the same terms apart.
    let monomials = symbolic::monomials(&terms);
    let combined = together::together_terms(&terms, &monomials, false);
    let plain = with_memo(|memo| factor_in(e, Some(monomials), memo));
    match combined {
        Some(t) => {
            let t = factor(t);
            if op_count(t) < op_count(plain) {
                t
            } else {
                plain
            }
        }
        None => plain,
    }
}

/// Arithmetic operations of `e` with sharing (what the emitted code costs).
fn op_count(e: Expr) -> usize {
    symbolic::post_order(&[e])
        .into_iter()
        .map(|x| {
            x.with_node(|n| match n {
                Node::Add(ts) => ts.len() - 1,
                Node::Mul(fs) => fs.len() - 1,
                Node::Pow(..) | Node::Call(..) | Node::Atan2(..) => 1,
                Node::Num(_) | Node::Sym(_) => 0,
            })
        })
        .sum()
}

/// A term as its coefficient and its factors' exponents.
pub(crate) use symbolic::monomial;

/// What [`monomial`] makes of a term.
type Monomial = (Rational, Vec<(Expr, Rational)>);

/// Factors every sum in `e`, innermost first.
pub fn factor(e: Expr) -> Expr {
    with_memo(|memo| factor_in(e, None, memo))
}

/// Runs `f` with the thread's memo of [`factor`]: like `for_emission`'s cache, since the
/// functions of a model share subexpressions, the memo lives with the thread's arena.
fn with_memo<R>(f: impl FnOnce(&mut ExprMemo) -> R) -> R {
    thread_local! {
        static MEMO: std::cell::RefCell<ExprMemo> = std::cell::RefCell::default();
    }
    let mut memo = MEMO.with(|m| std::mem::take(&mut *m.borrow_mut()));
    let r = f(&mut memo);
    MEMO.with(|m| *m.borrow_mut() = memo);
    r
}

/// [`factor`] on `memo`; `monomials` are those of the terms of `e`, a sum, if the caller has
/// them at hand.
fn factor_in(e: Expr, monomials: Option<Vec<Monomial>>, memo: &mut ExprMemo) -> Expr {
    if let Some(r) = memo.get(e) {
        return r;
    }
    let r = e.with_node(|n| match n {
        Node::Num(_) | Node::Sym(_) => e,
        Node::Add(ts) => match symbolic::changed_operands(ts, |t| factor_in(t, None, memo)) {
            // Canonical terms that factoring leaves as they are make the same sum again.
            None => {
                let monomials = monomials.unwrap_or_else(|| symbolic::monomials(ts));
                factor_sum(ts, monomials).unwrap_or(e)
            }
            Some(parts) => {
                let rebuilt = sum(parts);
                rebuilt
                    .with_node(|n| match n {
                        Node::Add(rs) => factor_sum(rs, symbolic::monomials(rs)),
                        _ => None,
                    })
                    .unwrap_or(rebuilt)
            }
        },
        Node::Mul(fs) => match symbolic::changed_operands(fs, |f| factor_in(f, None, memo)) {
            None => e,
            Some(parts) => product(parts),
        },
        // Operands left as they are make the same node again, as for sums and products.
        Node::Pow(b, x) => match (factor_in(*b, None, memo), factor_in(*x, None, memo)) {
            (fb, fx) if (fb, fx) == (*b, *x) => e,
            (fb, fx) => pow(fb, fx),
        },
        Node::Call(f, x) => match factor_in(*x, None, memo) {
            fx if fx == *x => e,
            fx => symbolic::call(*f, fx),
        },
        Node::Atan2(y, x) => match (factor_in(*y, None, memo), factor_in(*x, None, memo)) {
            (fy, fx) if (fy, fx) == (*y, *x) => e,
            (fy, fx) => symbolic::atan2(fy, fx),
        },
    });
    memo.insert(e, r);
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use rustc_hash::FxHashMap;
    use symbolic::{Rational, Symbol, num};

    pub(super) fn vars() -> (Expr, Expr, Expr) {
        (
            Symbol::free("a").expr(),
            Symbol::free("b").expr(),
            Symbol::free("c").expr(),
        )
    }

    pub(super) fn value(e: Expr, point: &[(&str, f64)]) -> f64 {
        let env: FxHashMap<Symbol, f64> =
            point.iter().map(|&(n, v)| (Symbol::free(n), v)).collect();
        symbolic::eval(e, &env).unwrap()
    }

    #[test]
    fn nodes_are_their_rebuilt_operands() {
        // `factor_in` keeps a node whose operands factoring leaves unchanged as it is: the
        // constructors would make the same node again.
        let (a, b, c) = vars();
        let k = num(Rational::new(-4, 3).unwrap_or(Rational::ONE));
        let h = (a.powi(2) - b.powi(2)).sqrt();
        let e = expand(
            k * a * c / h + (b + c).powi(2) * a.sin() / (a - c).powi(3) - 2 * a * b.pow(h)
                + c / 7
                + symbolic::atan2(a * b, (b + c).sqrt()),
        );
        for node in symbolic::post_order(&[e, factor(e)]) {
            match node.node() {
                Node::Add(ts) => assert_eq!(sum(ts.to_vec()), node, "{node}"),
                Node::Mul(fs) => assert_eq!(product(fs.to_vec()), node, "{node}"),
                Node::Pow(b, x) => assert_eq!(pow(b, x), node, "{node}"),
                Node::Call(f, x) => assert_eq!(symbolic::call(f, x), node, "{node}"),
                Node::Atan2(y, x) => assert_eq!(symbolic::atan2(y, x), node, "{node}"),
                _ => {}
            }
        }
    }

    #[test]
    fn numbers_an_overflow_left_unfolded_are_kept() {
        // `3/2 * N` does not fit i128, so such a term is a product of two numbers: both must
        // survive expansion, factoring and the common denominator.
        let (a, b, c) = vars();
        let n = num(Rational::int(i128::MAX / 2));
        let k = num(Rational::new(3, 2).unwrap_or(Rational::ONE));
        let h = a + b;
        let point = [("a", 0.7), ("b", -1.3), ("c", 2.1)];
        let cases = [
            k * n * a * c.powi(4) + k * n * b * c.powi(2),
            k * n * a * c.powi(4) + 3 * a * c.powi(2) + n * b * c,
            (k * n * a + b) * (c + 1) / h.powi(2) + k * n * c / h.powi(4),
            k * n * (a * c + b * c).powi(2) - n * a * c,
        ];
        for e in cases {
            let f = for_emission(e);
            let (ve, vf) = (value(e, &point), value(f, &point));
            assert!(
                (ve - vf).abs() <= 1e-12 * ve.abs(),
                "{e} -> {f}: {ve} vs {vf}"
            );
        }
    }
}
