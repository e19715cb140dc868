//! Printing in the model-file syntax (`m * g * sqrt(L^2 - X^2)`, `der(x)` for a velocity), so that
//! a printed expression can be pasted into a model file and parsed back to the same expression.

use std::fmt::{self, Write};

use crate::graph::{Expr, Node, Symbol, SymbolKind};
use crate::ops::coefficient;
use crate::rational::Rational;

const SUM: u8 = 1;
const PRODUCT: u8 = 2;
const POWER: u8 = 4;
const ATOM: u8 = 5;

/// The text of a symbol: its name, wrapped in `der(..)` once per time derivative.
pub fn symbol_text(s: Symbol) -> String {
    match s.kind() {
        SymbolKind::Coordinate { order } => {
            let mut t = s.name();
            for _ in 0..order {
                t = format!("der({t})");
            }
            t
        }
        _ => s.name(),
    }
}

fn precedence(e: Expr) -> u8 {
    e.peek(|n| match n {
        Node::Num(r) if r.is_negative() => SUM,
        Node::Num(r) if !r.is_integer() => PRODUCT,
        Node::Num(_) | Node::Sym(_) | Node::Call(..) | Node::Atan2(..) => ATOM,
        Node::Add(_) => SUM,
        Node::Mul(_) => {
            if coefficient(e).is_negative() {
                SUM
            } else {
                PRODUCT
            }
        }
        Node::Pow(_, x) => match x.as_num() {
            Some(r) if r == Rational::HALF => ATOM,
            Some(r) if r.is_negative() => PRODUCT,
            _ => POWER,
        },
    })
}

fn write_prec(out: &mut String, e: Expr, min: u8) {
    if precedence(e) < min {
        out.push('(');
        write_expr(out, e);
        out.push(')');
    } else {
        write_expr(out, e);
    }
}

/// Splits a product's factors into those of the numerator and those of the denominator
/// (negative exponents), the coefficient split likewise. The coefficient is the leading number: a
/// further one (left unfolded by an overflow) is printed as a factor, in parentheses if need be.
fn fraction_parts(factors: &[Expr]) -> (Rational, Vec<Expr>, Vec<Expr>) {
    let mut coeff = None;
    let (mut up, mut down) = (Vec::new(), Vec::new());
    for &f in factors {
        match f.node() {
            Node::Num(r) if coeff.is_none() => coeff = Some(r),
            Node::Pow(b, x) if x.as_num().is_some_and(Rational::is_negative) => {
                let r = x.as_num().unwrap_or(Rational::ONE);
                down.push(crate::ops::pow(
                    b,
                    crate::ops::num(r.checked_neg().unwrap_or(r)),
                ));
            }
            _ => up.push(f),
        }
    }
    (coeff.unwrap_or(Rational::ONE), up, down)
}

fn write_product(out: &mut String, factors: &[Expr]) {
    let (coeff, up, down) = fraction_parts(factors);
    let mut c = coeff;
    if c.is_negative() {
        out.push('-');
        c = c.checked_neg().unwrap_or(c);
    }
    let mut first = true;
    if c.numer() != 1 || up.is_empty() {
        let _ = write!(out, "{}", c.numer());
        first = false;
    }
    for f in &up {
        if !first {
            out.push_str(" * ");
        }
        write_prec(out, *f, PRODUCT + 1);
        first = false;
    }
    let den_count = down.len() + usize::from(c.denom() != 1);
    if den_count == 0 {
        return;
    }
    out.push_str(" / ");
    if den_count > 1 {
        out.push('(');
    }
    let mut first = true;
    if c.denom() != 1 {
        let _ = write!(out, "{}", c.denom());
        first = false;
    }
    for f in &down {
        if !first {
            out.push_str(" * ");
        }
        write_prec(out, *f, PRODUCT + 1);
        first = false;
    }
    if den_count > 1 {
        out.push(')');
    }
}

fn write_expr(out: &mut String, e: Expr) {
    match &*e.shared() {
        &Node::Num(r) => {
            let _ = write!(out, "{r}");
        }
        &Node::Sym(s) => out.push_str(&symbol_text(s)),
        Node::Add(ts) => {
            for (i, &t) in ts.iter().enumerate() {
                if i > 0 {
                    if coefficient(t).is_negative() {
                        out.push_str(" - ");
                        write_prec(out, -t, PRODUCT);
                        continue;
                    }
                    out.push_str(" + ");
                }
                write_prec(out, t, if i == 0 { SUM } else { PRODUCT });
            }
        }
        Node::Mul(fs) => write_product(out, fs),
        &Node::Pow(b, x) => match x.as_num() {
            Some(r) if r == Rational::HALF => {
                out.push_str("sqrt(");
                write_expr(out, b);
                out.push(')');
            }
            Some(r) if r.is_negative() => write_product(out, &[e]),
            _ => {
                write_prec(out, b, ATOM);
                out.push('^');
                write_prec(out, x, ATOM);
            }
        },
        &Node::Call(f, x) => {
            out.push_str(f.name());
            out.push('(');
            write_expr(out, x);
            out.push(')');
        }
        &Node::Atan2(y, x) => {
            out.push_str("atan2(");
            write_expr(out, y);
            out.push_str(", ");
            write_expr(out, x);
            out.push(')');
        }
    }
}

impl fmt::Display for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut s = String::new();
        write_expr(&mut s, *self);
        f.write_str(&s)
    }
}

#[cfg(test)]
mod tests {
    use crate::graph::Symbol;
    use crate::ops::{num, product};
    use crate::rational::Rational;

    #[test]
    fn numbers_an_overflow_left_unfolded_are_printed_as_factors() {
        let big = i128::MAX / 2;
        let m = Symbol::parameter("m").expr();
        let three_halves = num(Rational::new(3, 2).unwrap_or(Rational::ONE));
        let t = product([three_halves, num(Rational::int(big)), m]);
        assert!(t.peek(|n| matches!(n, crate::Node::Mul(fs) if fs.len() == 3)));
        assert_eq!(t.to_string(), format!("{big} * (3/2) * m"));
    }
}
