//! Differentiation: partial derivatives with respect to a symbol, and the total time derivative
//! through q -> q' -> q'' that the Euler-Lagrange equations (18) need.

use rustc_hash::FxHashMap;

use crate::graph::{Expr, ExprMemo, Func, Node, Symbol, SymbolKind};
use crate::ops::{int, num, one, pow, product, sub_product, sum, sums_to_itself, zero};
use crate::rational::Rational;
use crate::subs::depends_on;

/// Why a time derivative could not be taken.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DiffError {
    /// The expression holds a symbol whose time derivative is not part of the model.
    #[error("the time derivative of `{name}` is not defined ({what})")]
    NoTimeDerivative {
        /// The symbol's name.
        name: String,
        /// Why it has none.
        what: &'static str,
    },
}

/// The chain rule over the graph, with the derivative of each symbol given by `leaf`.
struct Differentiator<F> {
    leaf: F,
    /// For a partial derivative, the symbol: a subexpression free of it has derivative zero,
    /// which its remembered symbol set tells without walking it.
    wrt: Option<Symbol>,
    memo: Memo,
    /// The nonzero derivatives of the operands of the sums and products being differentiated,
    /// each node's after its ancestors': one list for the whole walk instead of one per node.
    parts: Vec<Expr>,
}

/// Derivatives by arena position.
type Memo = ExprMemo;

/// The sum of `parts`, canonical derivatives (zeros left out by the caller): most sums and
/// products depend on the variable through one operand only, and the sum of one part is
/// nearly always that part, which the general sum would find only after collecting it.
fn sum_of_derivatives(parts: &[Expr]) -> Expr {
    match *parts {
        [] => zero(),
        [only] if sums_to_itself(only) => only,
        _ => sum(parts.iter().copied()),
    }
}

impl<F: FnMut(Symbol) -> Result<Expr, DiffError>> Differentiator<F> {
    fn d(&mut self, e: Expr) -> Result<Expr, DiffError> {
        if let Some(r) = self.memo.get(e) {
            return Ok(r);
        }
        // Asked before the node is fetched: most nodes met are free of the symbol (a number or
        // another symbol among them, whose derivative is zero all the same).
        if let Some(s) = self.wrt
            && !depends_on(e, s)
        {
            self.memo.insert(e, zero());
            return Ok(zero());
        }
        let node = e.shared();
        let r = match &*node {
            &Node::Num(_) => zero(),
            &Node::Sym(s) => (self.leaf)(s)?,
            Node::Add(ts) => {
                let start = self.parts.len();
                for &t in ts.iter() {
                    let dt = self.d(t)?;
                    if !dt.is_zero() {
                        self.parts.push(dt);
                    }
                }
                self.sum_parts(start)
            }
            Node::Mul(fs) => {
                let start = self.parts.len();
                for i in 0..fs.len() {
                    let di = self.d(fs[i])?;
                    if di.is_zero() {
                        continue;
                    }
                    let others = || {
                        fs.iter()
                            .enumerate()
                            .filter(|&(j, _)| j != i)
                            .map(|(_, &f)| f)
                    };
                    // A factor whose derivative is one (a symbol) leaves the others, a canonical
                    // product already: no need to collect them again.
                    let rest = if di.is_one() {
                        sub_product(fs, others())
                    } else {
                        None
                    };
                    self.parts
                        .push(rest.unwrap_or_else(|| product(others().chain([di]))));
                }
                self.sum_parts(start)
            }
            &Node::Pow(b, x) => {
                let db = self.d(b)?;
                let dx = self.d(x)?;
                let start = self.parts.len();
                if !db.is_zero() {
                    // d(b^x) = x b^(x-1) db
                    let t = product([x, pow(b, sum([x, num(Rational::MINUS_ONE)])), db]);
                    self.parts.push(t);
                }
                if !dx.is_zero() {
                    // d(b^x) = b^x ln(b) dx
                    self.parts.push(product([e, b.ln(), dx]));
                }
                self.sum_parts(start)
            }
            &Node::Call(f, x) => {
                let dx = self.d(x)?;
                if dx.is_zero() {
                    zero()
                } else {
                    let outer = match f {
                        Func::Sin => x.cos(),
                        Func::Cos => -x.sin(),
                        Func::Tan => sum([one(), x.tan().powi(2)]),
                        Func::Exp => e,
                        Func::Ln => x.recip(),
                    };
                    product([outer, dx])
                }
            }
            &Node::Atan2(y, x) => {
                let (dy, dx) = (self.d(y)?, self.d(x)?);
                if dy.is_zero() && dx.is_zero() {
                    zero()
                } else {
                    // d atan2(y, x) = (x dy - y dx) / (x^2 + y^2)
                    let r2 = sum([x.powi(2), y.powi(2)]);
                    product([
                        sum([product([x, dy]), product([int(-1), y, dx])]),
                        r2.recip(),
                    ])
                }
            }
        };
        self.memo.insert(e, r);
        Ok(r)
    }

    /// The sum of the parts from `start` on, which are then taken off the list.
    fn sum_parts(&mut self, start: usize) -> Expr {
        let r = sum_of_derivatives(&self.parts[start..]);
        self.parts.truncate(start);
        r
    }
}

/// The partial derivative `d e / d s`, every other symbol held fixed.
pub fn partial(e: Expr, s: Symbol) -> Expr {
    // Derivatives are pure functions of (expression, symbol); the Jacobians of code generation
    // differentiate the same subexpressions many times, so the memo per symbol lives with the
    // thread's arena.
    thread_local! {
        static MEMO: std::cell::RefCell<FxHashMap<Symbol, Memo>> =
            std::cell::RefCell::new(FxHashMap::default());
    }
    let memo = MEMO.with(|m| m.borrow_mut().remove(&s)).unwrap_or_default();
    let mut d = Differentiator {
        leaf: |x: Symbol| Ok(if x == s { one() } else { zero() }),
        wrt: Some(s),
        memo,
        parts: Vec::new(),
    };
    let r = match d.d(e) {
        Ok(r) => r,
        Err(_) => unreachable!("partial derivatives of symbols never fail"),
    };
    MEMO.with(|m| m.borrow_mut().insert(s, d.memo));
    r
}

/// The total time derivative: parameters and free variables are constant, `t' = 1`, a coordinate's
/// derivative is its velocity and a velocity's is its acceleration. Inputs, disturbances and
/// accelerations have no time derivative in a model, and meeting one is an error.
pub fn time_derivative(e: Expr) -> Result<Expr, DiffError> {
    let leaf = |s: Symbol| match s.kind() {
        SymbolKind::Parameter | SymbolKind::Free => Ok(zero()),
        SymbolKind::Time => Ok(one()),
        SymbolKind::Coordinate { .. } => {
            s.derivative()
                .map(Symbol::expr)
                .ok_or(DiffError::NoTimeDerivative {
                    name: s.name(),
                    what: "it is already an acceleration",
                })
        }
        SymbolKind::Input => Err(DiffError::NoTimeDerivative {
            name: s.name(),
            what: "it is an input",
        }),
        SymbolKind::Disturbance => Err(DiffError::NoTimeDerivative {
            name: s.name(),
            what: "it is a disturbance channel",
        }),
    };
    Differentiator {
        leaf,
        wrt: None,
        memo: Memo::default(),
        parts: Vec::new(),
    }
    .d(e)
}

/// The gradient of `e` with respect to each of `wrt`, sharing no work between entries (each partial
/// derivative is memoized on its own; the hash-consed graph shares the results).
pub fn gradient(e: Expr, wrt: &[Symbol]) -> Vec<Expr> {
    wrt.iter().map(|&s| partial(e, s)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::tests::Lcg;

    #[test]
    fn partial_derivatives_skip_what_is_free_of_the_symbol_without_changing_them() {
        let mut rng = Lcg(23);
        let x = Symbol::coordinate("x");
        for _ in 0..500 {
            let terms: Vec<Expr> = (0..1 + rng.below(4)).map(|_| rng.term()).collect();
            let e = product([sum(terms), rng.term()]);
            let walked = Differentiator {
                leaf: |s: Symbol| Ok(if s == x { one() } else { zero() }),
                wrt: None,
                memo: Memo::default(),
                parts: Vec::new(),
            }
            .d(e);
            assert_eq!(partial(e, x), walked.unwrap_or_else(|_| zero()), "{e}");
        }
    }
}
