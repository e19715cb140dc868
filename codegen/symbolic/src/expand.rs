//! Expansion (distributing products over sums) and exact integration of polynomials in one
//! symbol, which is how a line body's kinetic energy (15) is integrated along the beam.

use rustc_hash::FxHashMap;

use crate::graph::{Expr, Node, Symbol};
use crate::ops::{atan2, call, num, pow, product, sum, zero};
use crate::rational::Rational;
use crate::subs::depends_on;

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
}

/// Fully expands `e`: products of sums are multiplied out and positive integer powers of sums are
/// expanded (up to the 16th power, past which the expression is left as it is). Arguments of
/// functions and bases of other powers are expanded inside.
pub fn expand(e: Expr) -> Expr {
    fn go(e: Expr, memo: &mut FxHashMap<Expr, Expr>) -> Expr {
        if let Some(&r) = memo.get(&e) {
            return r;
        }
        let r = match e.node() {
            Node::Num(_) | Node::Sym(_) => e,
            Node::Add(ts) => sum(ts.iter().map(|&t| go(t, memo)).collect::<Vec<_>>()),
            Node::Mul(fs) => {
                let parts: Vec<Expr> = fs.iter().map(|&f| go(f, memo)).collect();
                distribute(&parts)
            }
            Node::Pow(b, x) => {
                let (b, x) = (go(b, memo), go(x, memo));
                match x.as_num().and_then(Rational::as_integer) {
                    Some(n) if (2..=16).contains(&n) && is_sum(b) => {
                        let copies = vec![b; n as usize];
                        distribute(&copies)
                    }
                    _ => pow(b, x),
                }
            }
            Node::Call(f, x) => call(f, go(x, memo)),
            Node::Atan2(y, x) => atan2(go(y, memo), go(x, memo)),
        };
        memo.insert(e, r);
        r
    }
    go(e, &mut FxHashMap::default())
}

fn is_sum(e: Expr) -> bool {
    e.with_node(|n| matches!(n, Node::Add(_)))
}

fn terms_of(e: Expr) -> Vec<Expr> {
    e.with_node(|n| match n {
        Node::Add(ts) => ts.to_vec(),
        _ => vec![e],
    })
}

/// The product of already expanded factors, multiplied out.
fn distribute(factors: &[Expr]) -> Expr {
    let mut acc: Vec<Expr> = vec![num(Rational::ONE)];
    for &f in factors {
        let ts = terms_of(f);
        if ts.len() == 1 {
            for a in &mut acc {
                *a = product([*a, f]);
            }
            continue;
        }
        let mut next = Vec::with_capacity(acc.len() * ts.len());
        for &a in &acc {
            for &t in &ts {
                next.push(product([a, t]));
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
    let v = var.expr();
    for term in terms_of(expand(e)) {
        let factors = term.with_node(|n| match n {
            Node::Mul(fs) => fs.to_vec(),
            _ => vec![term],
        });
        let mut degree = 0usize;
        let mut rest = Vec::with_capacity(factors.len());
        for f in factors {
            let power = if f == v {
                Some(1)
            } else {
                f.with_node(|n| match n {
                    Node::Pow(b, x) if *b == v => x.as_num().and_then(Rational::as_integer),
                    _ => None,
                })
            };
            match power {
                Some(k) if k >= 0 => degree += k as usize,
                _ if !depends_on(f, var) => rest.push(f),
                _ => return Err(PolyError::NotPolynomial { term: term.to_string(), var: var.name() }),
            }
        }
        if by_degree.len() <= degree {
            by_degree.resize(degree + 1, Vec::new());
        }
        by_degree[degree].push(product(rest));
    }
    Ok(by_degree.into_iter().map(sum).collect())
}

/// The exact definite integral of `e`, a polynomial in `var`, from `lower` to `upper`.
pub fn integrate_polynomial(e: Expr, var: Symbol, lower: Expr, upper: Expr) -> Result<Expr, PolyError> {
    let coefficients = polynomial_coefficients(e, var)?;
    let mut terms = Vec::with_capacity(coefficients.len());
    for (k, c) in coefficients.into_iter().enumerate() {
        if c.is_zero() {
            continue;
        }
        let k1 = (k + 1) as i64;
        let antiderivative_span = sum([upper.powi(k1), -lower.powi(k1)]);
        let scale = Rational::new(1, k1 as i128).map(num).unwrap_or_else(zero);
        terms.push(product([scale, c, antiderivative_span]));
    }
    Ok(sum(terms))
}
