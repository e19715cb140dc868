//! Signs the emitted code may take for granted: a value built only from numbers, squares and
//! quantities already checked positive is positive, and checking it again costs an operation
//! that can never fail in exact arithmetic.

use rustc_hash::FxHashSet;
use symbolic::{Expr, Func, Node};

/// What is known of an expression's sign, from its structure and the facts assumed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Sign {
    /// Nothing.
    Unknown,
    /// `>= 0`.
    NonNegative,
    /// `> 0`.
    Positive,
}

/// Expressions known to be positive at a point of the emitted code: the domain constraints and the
/// pivots checked so far.
#[derive(Clone, Debug, Default)]
pub struct Facts {
    positive: FxHashSet<Expr>,
}

impl Facts {
    /// Records that `e > 0` holds; for `sqrt(b)` (any positive power of `b`) also `b > 0`.
    pub fn assume_positive(&mut self, e: Expr) {
        self.positive.insert(e);
        let base = e.with_node(|n| match n {
            Node::Pow(b, x) if x.as_num().is_some_and(|r| !r.is_negative() && !r.is_zero()) => {
                Some(*b)
            }
            _ => None,
        });
        if let Some(b) = base {
            self.assume_positive(b);
        }
    }

    /// The sign of `e` that follows from its structure and the facts: sums and products of
    /// positive parts are positive, even powers are non-negative, and so on. Sound for real
    /// arithmetic: `Positive` is never claimed for a value that can be zero or negative.
    pub fn sign(&self, e: Expr) -> Sign {
        if self.positive.contains(&e) {
            return Sign::Positive;
        }
        e.with_node(|n| match n {
            Node::Num(r) if r.is_zero() => Sign::NonNegative,
            Node::Num(r) if !r.is_negative() => Sign::Positive,
            Node::Num(_) | Node::Sym(_) | Node::Atan2(..) => Sign::Unknown,
            Node::Add(ts) => {
                let signs = ts.iter().map(|&t| self.sign(t));
                let (mut all, mut any_positive) = (Sign::Positive, false);
                for s in signs {
                    all = all.min(s);
                    any_positive |= s == Sign::Positive;
                }
                match all {
                    Sign::Unknown => Sign::Unknown,
                    _ if any_positive => Sign::Positive,
                    _ => Sign::NonNegative,
                }
            }
            Node::Mul(fs) => fs
                .iter()
                .map(|&f| self.sign(f))
                .min()
                .unwrap_or(Sign::Positive),
            Node::Pow(b, x) => {
                let base = self.sign(*b);
                match x.as_num() {
                    Some(r) if r.as_integer().is_some_and(|k| k % 2 == 0) => match base {
                        Sign::Positive => Sign::Positive,
                        _ => Sign::NonNegative,
                    },
                    // A negative power of a non-negative base may divide by zero.
                    Some(r) if r.is_negative() && base == Sign::NonNegative => Sign::Unknown,
                    _ => base,
                }
            }
            Node::Call(Func::Exp, _) => Sign::Positive,
            Node::Call(..) => Sign::Unknown,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use symbolic::{Rational, Symbol, num, sqrt};

    #[test]
    fn signs_follow_structure_and_facts() {
        let (x, y, m) = (
            Symbol::free("x").expr(),
            Symbol::free("y").expr(),
            Symbol::parameter("m").expr(),
        );
        let third = num(Rational::new(1, 3).unwrap_or(Rational::ONE));
        let h2 = num(Rational::int(1)) - x.powi(2) - y.powi(2);
        let mut facts = Facts::default();
        // Before anything is assumed: a square is non-negative, a difference unknown.
        assert_eq!(facts.sign(x.powi(2)), Sign::NonNegative);
        assert_eq!(facts.sign(h2), Sign::Unknown);
        assert_eq!(facts.sign(m * (third + x.powi(2))), Sign::Unknown);
        facts.assume_positive(sqrt(h2));
        facts.assume_positive(m);
        // sqrt(h2) > 0 gives h2 > 0, hence 1 / h2 > 0.
        assert_eq!(facts.sign(h2.recip()), Sign::Positive);
        let pivot = m * (third + num(Rational::int(4)) * x.powi(2) * h2.recip());
        assert_eq!(facts.sign(pivot), Sign::Positive);
        // A square alone may vanish; its reciprocal is not claimed positive.
        assert_eq!(facts.sign(x.powi(2) + y.powi(2)), Sign::NonNegative);
        assert_eq!(facts.sign((x.powi(2) + y.powi(2)).recip()), Sign::Unknown);
        assert_eq!(facts.sign(m - x.powi(2)), Sign::Unknown);
    }
}
