//! Evaluation to `f64`, for tests and for checking generated code against the engine.

use rustc_hash::FxHashMap;

use crate::graph::{Expr, Node, Symbol};
use crate::subs::post_order;

/// Why an expression could not be evaluated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EvalError {
    /// A symbol had no value.
    #[error("no value for symbol `{0}`")]
    Unbound(String),
}

/// Evaluates `roots` with the symbol values given by `value`, sharing common subexpressions.
pub fn eval_many(
    roots: &[Expr],
    value: &dyn Fn(Symbol) -> Option<f64>,
) -> Result<Vec<f64>, EvalError> {
    let mut vals: FxHashMap<Expr, f64> = FxHashMap::default();
    for e in post_order(roots) {
        // The caller's `value` runs outside the arena's borrow: it may build expressions.
        let v = match e.as_symbol() {
            Some(s) => value(s).ok_or_else(|| EvalError::Unbound(crate::print::symbol_text(s)))?,
            None => e.peek(|n| match n {
                Node::Num(r) => r.to_f64(),
                Node::Sym(_) => unreachable!("symbols are evaluated above"),
                Node::Add(ts) => ts.iter().map(|t| vals[t]).sum(),
                Node::Mul(fs) => fs.iter().map(|f| vals[f]).product(),
                Node::Pow(b, x) => power(vals[b], vals[x], x.as_num()),
                Node::Call(f, x) => f.apply(vals[x]),
                Node::Atan2(y, x) => vals[y].atan2(vals[x]),
            }),
        };
        vals.insert(e, v);
    }
    Ok(roots.iter().map(|r| vals[r]).collect())
}

fn power(b: f64, x: f64, exact: Option<crate::Rational>) -> f64 {
    match exact {
        Some(r) if r.is_integer() && r.numer().abs() <= i32::MAX as i128 => {
            b.powi(r.numer() as i32)
        }
        Some(r) if r == crate::Rational::HALF => b.sqrt(),
        _ => b.powf(x),
    }
}

/// Evaluates one expression; symbol values come from `env`.
pub fn eval(e: Expr, env: &FxHashMap<Symbol, f64>) -> Result<f64, EvalError> {
    Ok(eval_many(&[e], &|s| env.get(&s).copied())?[0])
}
