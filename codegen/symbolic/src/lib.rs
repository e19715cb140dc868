//! The symbolic engine of upright: exact, deterministic computer algebra for mechanics.
//!
//! Expressions live in a per-thread, hash-consed DAG ([`Expr`] is a 4-byte handle); structurally
//! equal subexpressions are one node. Every node is built by a canonical constructor ([`ops`]) that
//! flattens, folds exact rational constants ([`Rational`]), collects like terms and like powers and
//! sorts operands by a structural order ([`order`]), so the same expression always has the same
//! handle and prints the same way, however it was built.
//!
//! ```
//! use symbolic::{Symbol, partial, time_derivative};
//! let (m, l) = (Symbol::parameter("m"), Symbol::parameter("L"));
//! let x = Symbol::coordinate("X");
//! let h = (l.expr().powi(2) - x.expr().powi(2)).sqrt();
//! let v = m * h;
//! assert_eq!(partial(v, x).to_string(), "-m * X / sqrt(L^2 - X^2)");
//! assert_eq!(time_derivative(x.expr()).unwrap().to_string(), "der(X)");
//! ```

mod diff;
mod eval;
mod expand;
mod graph;
mod linear_map;
pub mod ops;
pub mod order;
mod poly;
mod print;
mod rational;
mod subs;

pub use diff::{DiffError, gradient, partial, time_derivative};
pub use eval::{EvalError, eval, eval_many};
pub use expand::{
    MAX_POLYNOMIAL_DEGREE, PolyError, expand, expanded_sum_below, integrate_polynomial,
    polynomial_coefficients,
};
pub use graph::{Expr, ExprMemo, Func, Node, NodeMap, NodeSet, Symbol, SymbolKind, trig_of_sums};
pub use linear_map::LinearMap;
pub use ops::{
    atan2, call, frac, from_monomial, int, monomial, monomials, neg, num, one, pow, powi, product,
    recip, sqrt, sum, zero,
};
pub use poly::sum_expanded;
pub use print::symbol_text;
pub use rational::{Rational, gcd};
pub use subs::{
    changed_operands, children, dag_size, depends_on, for_each_child, free_symbols,
    free_symbols_where, post_order, rewrite, substitute,
};
