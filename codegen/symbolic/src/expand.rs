//! Expansion (distributing products over sums) and exact integration of polynomials in one
//! symbol, which is how a line body's kinetic energy (15) is integrated along the beam.

use rustc_hash::FxHashMap;

use crate::graph::{Expr, ExprMemo, Node, Symbol, memo_map};
use crate::ops::{atan2, call, num, pow, product, sub_product, sum, zero};
use crate::poly::{Collected, MAX_EXPANDED_POWER};
use crate::rational::Rational;
use crate::subs::{changed_operands, depends_on};

/// Why an expression could not be treated as a polynomial.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PolyError {
    /// A term holds the variable other than as a non-negative integer power.
    #[error("`{term}` is not a polynomial term in `{var}`")]
    NotPolynomial {
        /// The offending term, printed.
        term: String,
        /// The variable.
        var: String,
    },
    /// A term's degree exceeds [`MAX_POLYNOMIAL_DEGREE`] (a dense list of its coefficients would
    /// not fit in memory, and no mechanical model needs one).
    #[error("`{term}` has degree {degree} in `{var}`, past the limit of {limit}", limit = MAX_POLYNOMIAL_DEGREE)]
    DegreeTooHigh {
        /// The offending term, printed.
        term: String,
        /// The variable.
        var: String,
        /// The term's degree.
        degree: u128,
    },
}

/// The highest degree [`polynomial_coefficients`] accepts.
pub const MAX_POLYNOMIAL_DEGREE: usize = 4096;

/// Fully expands `e`: products of sums are multiplied out and positive integer powers of sums are
/// expanded (up to the 16th power, past which the expression is left as it is). Arguments of
/// functions and bases of other powers are expanded inside.
pub fn expand(e: Expr) -> Expr {
    with_memo(|memo| expand_in(e, memo))
}

/// Runs `f` with the thread's memo of expansions. Expansion is a pure function of the
/// (hash-consed) expression, and code generation expands many expressions that share most of
/// their subexpressions, so the memo lives as long as the thread's arena does.
fn with_memo<R>(f: impl FnOnce(&mut ExprMemo) -> R) -> R {
    thread_local! {
        static MEMO: std::cell::RefCell<ExprMemo> = std::cell::RefCell::default();
    }
    let mut memo = MEMO.with(|m| std::mem::take(&mut *m.borrow_mut()));
    let r = f(&mut memo);
    MEMO.with(|m| *m.borrow_mut() = memo);
    r
}

/// The sum of the expansions of `products`, [`crate::sum_expanded`] of their [`expand`]s, if it
/// has fewer than `limit` terms; `None` otherwise. This is how a common denominator is tried,
/// kept only when the numerators cancel: the products are multiplied out on term lists into one
/// collection where [`crate::poly`] can, so that neither a product's expansion nor a sum that
/// turns out too long is built.
pub fn expanded_sum_below(products: &[Expr], limit: usize) -> Option<Expr> {
    match collect_expanded(products) {
        Ok(acc) => (acc.len() < limit).then(|| acc.into_sum()),
        Err(s) => {
            let len = s.with_node(|n| match n {
                Node::Add(ts) => ts.len(),
                Node::Num(r) if r.is_zero() => 0,
                _ => 1,
            });
            (len < limit).then_some(s)
        }
    }
}

/// [`expanded_sum_below`] with no limit.
fn expanded_sum(products: &[Expr]) -> Expr {
    collect_expanded(products).map_or_else(|s| s, Collected::into_sum)
}

/// The terms of the expansions of `products` collected on term lists; where that cannot be done
/// (a coefficient could overflow, or a term is not plain), the sum the rules make of them.
fn collect_expanded(products: &[Expr]) -> Result<Collected, Expr> {
    let collected = with_memo(|memo| {
        let mut acc = Collected::default();
        for &p in products {
            add_expanded(&mut acc, p, memo)?;
        }
        Some(acc)
    });
    collected.ok_or_else(|| {
        let expanded: Vec<Expr> = products.iter().map(|&p| expand(p)).collect();
        crate::sum_expanded(&expanded)
    })
}

/// Adds the terms of `expand(p)` to `acc`: for a product that [`expand_in`] multiplies out, on
/// term lists where [`crate::poly`] can (the terms [`distribute`] would then build a sum of);
/// from the memo or by the rules otherwise. `None` where [`crate::sum_expanded`] would not
/// collect them either.
fn add_expanded(acc: &mut Collected, p: Expr, memo: &mut ExprMemo) -> Option<()> {
    if memo.get(p).is_none()
        && let Node::Mul(fs) = &*p.shared()
    {
        let expanded = changed_operands(fs, |f| expand_in(f, memo));
        if expanded.is_none() && !fs.iter().any(|&f| f.is_sum()) {
            return acc.add_all(p);
        }
        let parts = expanded.as_deref().unwrap_or(fs);
        let terms = crate::poly::distribute_collected(parts, |a, t| multiply(a, t, memo));
        if let Some(terms) = terms {
            return acc.add_collected(&terms);
        }
    }
    acc.add_all(expand_in(p, memo))
}

fn expand_in(e: Expr, memo: &mut ExprMemo) -> Expr {
    if let Some(r) = memo.get(e) {
        return r;
    }
    let r = match &*e.shared() {
        Node::Num(_) | Node::Sym(_) => e,
        // Terms that expansion leaves as they are: the rules would make the same sum again (or,
        // where an overflow left constants unfolded, one whose value is the same).
        Node::Add(ts) => changed_operands(ts, |t| expand_in(t, memo)).map_or(e, sum),
        Node::Mul(fs) => match changed_operands(fs, |f| expand_in(f, memo)) {
            Some(parts) => distribute(&parts, memo),
            // Expanded factors and no sum among them: nothing to multiply out (as for a sum).
            None if !fs.iter().any(|&f| f.is_sum()) => e,
            None => distribute(fs, memo),
        },
        &Node::Pow(b, x) => {
            let (b, x) = (expand_in(b, memo), expand_in(x, memo));
            match x.as_num().and_then(Rational::as_integer) {
                Some(n) if (2..=MAX_EXPANDED_POWER).contains(&n) && b.is_sum() => {
                    let copies = vec![b; n as usize];
                    distribute(&copies, memo)
                }
                _ => pow(b, x),
            }
        }
        &Node::Call(f, x) => call(f, expand_in(x, memo)),
        &Node::Atan2(y, x) => atan2(expand_in(y, memo), expand_in(x, memo)),
    };
    memo.insert(e, r);
    r
}

/// Whether a factor is a sum or a power of a sum that [`expand`] multiplies out.
fn is_expandable_factor(f: Expr) -> bool {
    f.peek(|n| match n {
        Node::Add(_) => true,
        Node::Pow(b, x) => {
            b.is_sum()
                && x.as_num()
                    .and_then(Rational::as_integer)
                    .is_some_and(|n| (2..=MAX_EXPANDED_POWER).contains(&n))
        }
        _ => false,
    })
}

fn terms_of(e: Expr) -> Vec<Expr> {
    e.peek(|n| match n {
        Node::Add(ts) => ts.to_vec(),
        _ => vec![e],
    })
}

/// The product of two expanded terms, expanded again when the canonical product recombined
/// powers into a sum: `sqrt(s + 1) * sqrt(s + 1)` is `s + 1`, and `y (s + 1)` must be multiplied
/// out for the result to be a polynomial in `s` term by term.
fn multiply(a: Expr, t: Expr, memo: &mut ExprMemo) -> Expr {
    // Products of sums that share factors multiply the same pairs of terms again and again, and a
    // canonical product costs thousands of instructions: remembered for the thread.
    thread_local! {
        static PAIRS: std::cell::RefCell<FxHashMap<(Expr, Expr), Expr>> = std::cell::RefCell::new(memo_map());
    }
    if let Some(r) = PAIRS.with(|p| p.borrow().get(&(a, t)).copied()) {
        return r;
    }
    let r = multiply_new(a, t, memo);
    PAIRS.with(|p| p.borrow_mut().insert((a, t), r));
    r
}

fn multiply_new(a: Expr, t: Expr, memo: &mut ExprMemo) -> Expr {
    let r = product([a, t]);
    let recombined = r.peek(|n| match n {
        Node::Mul(fs) => fs.iter().any(|&f| is_expandable_factor(f)),
        Node::Pow(..) => is_expandable_factor(r),
        _ => false,
    });
    if recombined { expand_in(r, memo) } else { r }
}

/// The product of already expanded factors, multiplied out: on lists of terms where the
/// canonical rules allow it ([`crate::poly`]), through the constructors otherwise.
fn distribute(factors: &[Expr], memo: &mut ExprMemo) -> Expr {
    crate::poly::distribute(factors, |a, t| multiply(a, t, memo))
        .unwrap_or_else(|| distribute_by_constructors(factors, memo))
}

/// [`distribute`] through the canonical constructors, for what the fast path hands back.
fn distribute_by_constructors(factors: &[Expr], memo: &mut ExprMemo) -> Expr {
    let mut acc: Vec<Expr> = vec![num(Rational::ONE)];
    for &f in factors {
        let ts = terms_of(f);
        let mut next = Vec::with_capacity(acc.len() * ts.len());
        for &a in &acc {
            for &t in &ts {
                next.push(multiply(a, t, memo));
            }
        }
        // Collect like terms as we go, so that repeated squaring does not blow up.
        acc = terms_of(sum(next));
    }
    sum(acc)
}

/// The coefficients `c_0, c_1, ..` of `e` as a polynomial in `var` (after expansion), with
/// `e = sum c_k var^k` and no `c_k` depending on `var`.
pub fn polynomial_coefficients(e: Expr, var: Symbol) -> Result<Vec<Expr>, PolyError> {
    let mut by_degree: Vec<Vec<Expr>> = Vec::new();
    for term in terms_of(expand(e)) {
        let (degree, coefficient) = split_degree(term, var)?;
        if by_degree.len() <= degree {
            by_degree.resize(degree + 1, Vec::new());
        }
        by_degree[degree].push(coefficient);
    }
    Ok(by_degree.into_iter().map(sum).collect())
}

/// The expanded term `term` as `c var^k`: its degree `k` and the coefficient `c`, which does not
/// depend on `var`.
fn split_degree(term: Expr, var: Symbol) -> Result<(usize, Expr), PolyError> {
    let v = var.expr();
    let node = term.shared();
    let factors = match &*node {
        Node::Mul(fs) => fs,
        _ => std::slice::from_ref(&term),
    };
    let mut degree = 0usize;
    let mut rest = Vec::with_capacity(factors.len());
    for &f in factors {
        let power = if f == v {
            Some(1)
        } else {
            f.peek(|n| match n {
                Node::Pow(b, x) if *b == v => x.as_num().and_then(Rational::as_integer),
                _ => None,
            })
        };
        match power {
            Some(k) if k >= 0 => {
                let total = u128::try_from(k)
                    .unwrap_or(0)
                    .saturating_add(degree as u128);
                if total > MAX_POLYNOMIAL_DEGREE as u128 {
                    return Err(PolyError::DegreeTooHigh {
                        term: term.to_string(),
                        var: var.name(),
                        degree: total,
                    });
                }
                degree = total as usize;
            }
            _ if !depends_on(f, var) => rest.push(f),
            _ => {
                return Err(PolyError::NotPolynomial {
                    term: term.to_string(),
                    var: var.name(),
                });
            }
        }
    }
    let coefficient = sub_product(factors, rest.iter().copied());
    Ok((degree, coefficient.unwrap_or_else(|| product(rest))))
}

/// The exact definite integral of the sum of `integrands`, a polynomial in `var`, from `lower`
/// to `upper`, expanded. It is made term by term: each term `c var^k` of the expanded integrand
/// becomes `c (upper^(k+1) - lower^(k+1)) / (k + 1)`, and these are multiplied out into one
/// collection, so that neither the integral's coefficients nor an unexpanded form are built only
/// to be expanded again (a line body's energy is expanded before it is differentiated).
pub fn integrate_polynomial(
    integrands: &[Expr],
    var: Symbol,
    lower: Expr,
    upper: Expr,
) -> Result<Expr, PolyError> {
    let mut integrals: Vec<Option<(Expr, Expr)>> = Vec::new();
    let mut terms = Vec::new();
    for term in terms_of(expanded_sum(integrands)) {
        let (k, c) = split_degree(term, var)?;
        if integrals.len() <= k {
            integrals.resize(k + 1, None);
        }
        let (scale, span) = *integrals[k].get_or_insert_with(|| integral_of_power(k, lower, upper));
        terms.push(product([scale, c, span]));
    }
    Ok(expanded_sum(&terms))
}

/// The integral of `var^k` from `lower` to `upper` as the scale `1 / (k + 1)` and the span
/// `upper^(k+1) - lower^(k+1)`.
fn integral_of_power(k: usize, lower: Expr, upper: Expr) -> (Expr, Expr) {
    let k1 = (k + 1) as i64;
    let antiderivative_span = sum([upper.powi(k1), -lower.powi(k1)]);
    let scale = Rational::new(1, k1 as i128).map(num).unwrap_or_else(zero);
    (scale, antiderivative_span)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::tests::Lcg;

    /// An expanded sum of a few random terms.
    fn expanded_sum(rng: &mut Lcg, memo: &mut ExprMemo) -> Expr {
        let terms: Vec<Expr> = (0..1 + rng.below(4)).map(|_| rng.term()).collect();
        expand_in(sum(terms), memo)
    }

    #[test]
    fn distribution_on_term_lists_is_distribution_by_constructors() {
        let mut rng = Lcg(17);
        let mut memo = ExprMemo::default();
        let mut plain = 0;
        for _ in 0..1500 {
            let factors: Vec<Expr> = (0..1 + rng.below(3))
                .map(|_| expanded_sum(&mut rng, &mut memo))
                .collect();
            let fast = crate::poly::distribute(&factors, |a, t| multiply(a, t, &mut memo));
            if let Some(e) = fast {
                plain += 1;
                let slow = distribute_by_constructors(&factors, &mut memo);
                assert_eq!(e, slow, "{factors:?}: {e} vs {slow}");
            }
        }
        assert!(plain > 200, "{plain}");
    }

    #[test]
    fn sums_of_expansions_collected_on_term_lists_are_those_of_the_expansions() {
        let mut rng = Lcg(29);
        let mut memo = ExprMemo::default();
        for _ in 0..1000 {
            let products: Vec<Expr> = (0..1 + rng.below(4))
                .map(|_| {
                    let factors: Vec<Expr> = (0..1 + rng.below(3))
                        .map(|_| match rng.below(2) {
                            0 => expanded_sum(&mut rng, &mut memo),
                            _ => rng.term(),
                        })
                        .collect();
                    product(factors)
                })
                .collect();
            // On term lists first: once a product is expanded, its expansion is remembered.
            let collected = expanded_sum_below(&products, usize::MAX);
            let len = collected.map_or(0, |c| {
                c.peek(|n| match n {
                    Node::Add(ts) => ts.len(),
                    Node::Num(r) if r.is_zero() => 0,
                    _ => 1,
                })
            });
            assert_eq!(expanded_sum_below(&products, len), None, "{products:?}");
            let expanded: Vec<Expr> = products.iter().map(|&p| expand(p)).collect();
            assert_eq!(
                collected,
                Some(crate::sum_expanded(&expanded)),
                "{products:?}"
            );
        }
    }

    #[test]
    fn nodes_that_expansion_leaves_unchanged_are_what_their_rules_rebuild() {
        // `expand_in` keeps a sum whose terms are expanded, and a product of expanded factors
        // none of which is a sum, as they are: the rules would make the same nodes again.
        let mut rng = Lcg(31);
        let mut memo = ExprMemo::default();
        let mut kept = 0;
        for _ in 0..500 {
            let e = product([
                expanded_sum(&mut rng, &mut memo),
                rng.term(),
                sum([rng.term(), rng.term()]),
            ]);
            for node in crate::post_order(&[e, expand_in(e, &mut memo)]) {
                let operands = node.peek(|n| match n {
                    Node::Add(xs) | Node::Mul(xs) => Some(xs.to_vec()),
                    _ => None,
                });
                let Some(operands) = operands else { continue };
                if operands.iter().any(|&x| expand_in(x, &mut memo) != x) {
                    continue;
                }
                // Constants left unfolded by an overflow are collected in an order of their own,
                // and the rules do not rebuild such nodes faithfully (a product loses one): kept
                // as they are, they keep their value.
                if operands.iter().filter(|x| x.as_num().is_some()).count() > 1 {
                    continue;
                }
                if node.is_sum() {
                    assert_eq!(sum(operands), node, "{node}");
                } else if !operands.iter().any(|&x| x.is_sum()) {
                    assert_eq!(distribute(&operands, &mut memo), node, "{node}");
                }
                kept += 1;
            }
        }
        assert!(kept > 1000, "{kept}");
    }

    #[test]
    fn integrals_term_by_term_are_those_of_the_coefficients() {
        let mut rng = Lcg(37);
        let s = Symbol::free("s");
        let (m, x) = (
            Symbol::parameter("m").expr(),
            Symbol::coordinate("x").expr(),
        );
        let mut compared = 0;
        for _ in 0..300 {
            // Products of sums linear in s and of powers of s, as a body's integrands are.
            let integrands: Vec<Expr> = (0..1 + rng.below(3))
                .map(|_| {
                    let linear = sum([rng.term(), product([rng.term(), s.expr()])]);
                    product([
                        rng.term(),
                        s.expr().powi(rng.below(3) as i64),
                        linear.powi(2),
                    ])
                })
                .collect();
            let (lower, upper) = match rng.below(3) {
                0 => (zero(), product([num(Rational::int(2)), m])),
                1 => (x, sum([x, m])),
                _ => (-m, rng.term()),
            };
            // The integral from the coefficients of the whole integrand, expanded.
            let general = polynomial_coefficients(sum(integrands.clone()), s).map(|cs| {
                let terms = cs.into_iter().enumerate().map(|(k, c)| {
                    let (scale, span) = integral_of_power(k, lower, upper);
                    product([scale, c, span])
                });
                expand(sum(terms))
            });
            let direct = integrate_polynomial(&integrands, s, lower, upper);
            // Constants left unfolded by an overflow are collected in an order of their own.
            let unfolded = |e: Expr| {
                crate::post_order(&[e]).iter().any(|n| {
                    n.peek(|n| match n {
                        Node::Mul(fs) => fs.iter().filter(|f| f.as_num().is_some()).count() > 1,
                        _ => false,
                    })
                })
            };
            if [&general, &direct]
                .iter()
                .any(|r| r.as_ref().is_ok_and(|&g| unfolded(g)))
            {
                continue;
            }
            compared += 1;
            assert_eq!(direct, general, "{integrands:?} from {lower} to {upper}");
        }
        assert!(compared > 30, "{compared}");
    }

    #[test]
    fn sums_of_expanded_sums_are_sums() {
        let mut rng = Lcg(19);
        let mut memo = ExprMemo::default();
        for _ in 0..1500 {
            let mut parts: Vec<Expr> = (0..1 + rng.below(4))
                .map(|_| expanded_sum(&mut rng, &mut memo))
                .collect();
            // Parts that cancel.
            if rng.below(2) == 0 {
                parts.push(expand_in(-parts[0], &mut memo));
            }
            assert_eq!(crate::sum_expanded(&parts), sum(parts.clone()), "{parts:?}");
        }
    }
}
