//! Straight-line programs: named temporaries bound in order, then outputs. This is where the
//! engine stops inverting symbolically and starts emitting numeric elimination.
//!
//! A mass matrix inverted symbolically swells without bound (a 4x4 adjugate of rational functions
//! with square roots has thousands of terms before a GCD it cannot afford). Instead, [`Program::ldl_solve`]
//! runs the LDL^T elimination over *expressions*, but binds every pivot and multiplier that is not
//! trivially small to a fresh temporary. The elimination is thus specialized to the matrix's
//! structure for free: an entry that is exactly zero or a constant folds away in the canonical form
//! (for the pendulum, `D_aa = m I` makes half of the elimination vanish), while what remains is
//! numeric straight-line code of the size of a hand-written solver. Derivatives through the
//! temporaries are taken in forward mode ([`Program::derivative`]), so Jacobians of the internal
//! dynamics cost a constant factor over the dynamics themselves.

use std::rc::Rc;

use rustc_hash::FxHashMap;
use symbolic::{
    Expr, Node, Rational, Symbol, SymbolKind, depends_on, expand, free_symbols_where, num, partial,
    pow, product, sum, zero,
};

use crate::names::rust_name;
use crate::simplify::together;

/// One temporary: `let name = value;`.
#[derive(Clone, Debug)]
pub struct Temp {
    /// The temporary's symbol (a free symbol named as in the emitted code).
    pub symbol: Symbol,
    /// Its defining expression, over inputs and earlier temporaries.
    pub value: Expr,
    /// Whether the value must be strictly positive (a pivot of a positive definite matrix); the
    /// emitted code checks it and reports a singular matrix otherwise.
    pub must_be_positive: bool,
    /// Whether the value must be nonzero (the determinant of a block that need not be definite,
    /// H11 of (21)); checked like a positive pivot.
    pub must_be_nonzero: bool,
}

/// A straight-line program: temporaries in dependency order.
#[derive(Clone, Debug, Default)]
pub struct Program {
    /// The temporaries, each depending only on inputs and earlier ones.
    pub temps: Vec<Temp>,
    /// Pivots simple enough to stay inline (a parameter, say) that must still be positive.
    pub checks: Vec<Expr>,
    index: FxHashMap<Symbol, usize>,
    /// Memo of `d temp / d var`.
    derivatives: FxHashMap<(Symbol, Symbol), Expr>,
    /// Memo of the temporaries an expression holds and its partial derivatives by them, which a
    /// Jacobian needs once per variable.
    chains: FxHashMap<Expr, Rc<[(Symbol, Expr)]>>,
    prefix: String,
}

/// A matrix factored in a program by [`Program::ldl_factor`]: the multipliers and pivots of the
/// eliminated columns and the inverse of the trailing block, each a temporary or simple enough to
/// stay inline, to solve with ([`Program::ldl_apply`]) for any right-hand sides.
#[derive(Clone, Debug)]
pub struct Ldl {
    /// Names the temporaries of the solves.
    tag: String,
    /// The unit lower triangular factor, below the diagonal of the eliminated columns.
    l: Vec<Vec<Expr>>,
    /// The pivots of the eliminated columns.
    d: Vec<Expr>,
    /// The inverse of the trailing block (1x1 or 2x2; empty for an empty matrix).
    block: Vec<Vec<Expr>>,
}

/// Whether `e` is a parameter of the model.
fn is_parameter(e: Expr) -> bool {
    e.as_symbol()
        .is_some_and(|s| s.kind() == SymbolKind::Parameter)
}

/// Whether an expression is cheap enough to repeat rather than bind: a number, a symbol, or a
/// number times a symbol.
fn is_simple(e: Expr) -> bool {
    e.with_node(|n| match n {
        Node::Num(_) | Node::Sym(_) => true,
        Node::Mul(fs) => fs.len() == 2 && fs[0].as_num().is_some() && fs[1].as_symbol().is_some(),
        _ => false,
    })
}

/// The name `{tag}_{what}` followed by `indices` (decimal, joined by `sep`): `u_y1_2`, `m_l21`.
/// Spelled without the formatting machinery, which costs more than most binds do otherwise.
fn indexed_name(tag: &str, what: &str, indices: &[usize], sep: &str) -> String {
    let mut name = String::with_capacity(tag.len() + what.len() + 8);
    name.push_str(tag);
    name.push('_');
    name.push_str(what);
    for (k, &i) in indices.iter().enumerate() {
        if k > 0 {
            name.push_str(sep);
        }
        crate::names::push_decimal(&mut name, i as u64);
    }
    name
}

impl Program {
    /// An empty program whose temporaries are named `{prefix}...`; the prefix keeps them apart from
    /// the model's own names.
    pub fn new(prefix: &str) -> Program {
        Program {
            prefix: prefix.to_string(),
            ..Program::default()
        }
    }

    /// Binds `value` to a temporary named `{prefix}{name()}` unless it is simple, and returns what
    /// to use in its place. The name is only spelled for a temporary that is made.
    pub fn bind(
        &mut self,
        name: impl FnOnce() -> String,
        value: Expr,
        must_be_positive: bool,
    ) -> Expr {
        if is_simple(value) {
            // Kept inline so that it folds (a pivot `m` makes the multiplier `m / m` exactly 1);
            // its positivity is still checked, up front.
            let positive_constant = value
                .as_num()
                .is_some_and(|r| !r.is_negative() && !r.is_zero());
            if must_be_positive && !positive_constant && !self.checks.contains(&value) {
                self.checks.push(value);
            }
            return value;
        }
        self.push(&name(), value, must_be_positive, false)
    }

    /// Binds `value` to a temporary named `{prefix}{name}` that the emitted code checks nonzero.
    pub fn bind_nonzero(&mut self, name: &str, value: Expr) -> Expr {
        self.push(name, value, false, true)
    }

    fn push(&mut self, name: &str, value: Expr, positive: bool, nonzero: bool) -> Expr {
        let mut full = String::with_capacity(self.prefix.len() + name.len());
        full.push_str(&self.prefix);
        full.push_str(name);
        let symbol = Symbol::free(&full);
        self.index.insert(symbol, self.temps.len());
        self.temps.push(Temp {
            symbol,
            value,
            must_be_positive: positive,
            must_be_nonzero: nonzero,
        });
        symbol.expr()
    }

    /// Solves `A x = b` for a general (not necessarily symmetric or definite) `A` of size 1 or 2
    /// by its adjugate: one reciprocal of the determinant, which is checked nonzero. This is how
    /// `u = H11^-1 (v - H12)` of (23) is formed where the inputs are not collocated. `tag` names
    /// the temporaries (`{prefix}{tag}_det`, `{prefix}{tag}_inv_det`).
    pub fn adjugate_solve(&mut self, tag: &str, a: &[Vec<Expr>], b: &[Expr]) -> Vec<Expr> {
        match a.len() {
            1 => {
                let det = self.bind_nonzero(&indexed_name(tag, "det", &[], ""), a[0][0]);
                vec![b[0] / det]
            }
            2 => {
                let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
                let det = self.bind_nonzero(&indexed_name(tag, "det", &[], ""), det);
                let inv = self.bind(|| indexed_name(tag, "inv_det", &[], ""), det.recip(), false);
                vec![
                    inv * (a[1][1] * b[0] - a[0][1] * b[1]),
                    inv * (a[0][0] * b[1] - a[1][0] * b[0]),
                ]
            }
            n => unreachable!(
                "adjugate_solve of a {n}x{n} block: derive admits at most 2 inputs here"
            ),
        }
    }

    /// Whether `s` is one of this program's temporaries.
    pub fn is_temp(&self, s: Symbol) -> bool {
        self.index.contains_key(&s)
    }

    /// Solves `A x = b` for each right-hand side in `rhs`, `A` symmetric positive definite: the
    /// factorization of [`Program::ldl_factor`], then [`Program::ldl_apply`]. `tag` names the
    /// temporaries (`{prefix}{tag}_d1`, `{prefix}{tag}_l21`, ...).
    pub fn ldl_solve(&mut self, tag: &str, a: &[Vec<Expr>], rhs: &[Vec<Expr>]) -> Vec<Vec<Expr>> {
        let ldl = self.ldl_factor(tag, a);
        self.ldl_apply(&ldl, rhs)
    }

    /// Factors `A`, symmetric positive definite, by LDL^T elimination without pivoting (a mass
    /// matrix needs none) down to the trailing 2x2 block, which is inverted by its adjugate: one
    /// reciprocal of its determinant instead of two chained pivot divisions, which shortens the
    /// critical path of the emitted code. Pivots, and the trailing block's leading entry and
    /// determinant, are checked positive. `tag` names the temporaries, as in
    /// [`Program::ldl_solve`].
    pub fn ldl_factor(&mut self, tag: &str, a: &[Vec<Expr>]) -> Ldl {
        let n = a.len();
        let m = n.saturating_sub(2);
        let mut l = vec![vec![zero(); n]; n];
        let mut d = vec![zero(); n];
        for j in 0..m {
            let mut dj = vec![a[j][j]];
            for k in 0..j {
                dj.push(-(l[j][k].powi(2) * d[k]));
            }
            d[j] = self.bind(|| indexed_name(tag, "d", &[j + 1], ""), sum(dj), true);
            for i in j + 1..n {
                let mut lij = vec![a[i][j]];
                for k in 0..j {
                    lij.push(-(l[i][k] * l[j][k] * d[k]));
                }
                let lij = sum(lij);
                l[i][j] = if lij.is_zero() {
                    lij
                } else {
                    self.bind(
                        || indexed_name(tag, "l", &[i + 1, j + 1], ""),
                        lij / d[j],
                        false,
                    )
                };
            }
        }
        // The Schur complement of the eliminated part: the trailing block, 1x1 or 2x2.
        let schur = |i: usize, j: usize| {
            let mut t = vec![a[i][j]];
            for k in 0..m {
                t.push(-(l[i][k] * l[j][k] * d[k]));
            }
            sum(t)
        };
        let block: Vec<Vec<Expr>> = match n - m {
            1 => {
                let s11 = self.bind(|| indexed_name(tag, "d", &[n], ""), schur(m, m), true);
                vec![vec![s11.recip()]]
            }
            2 if schur(m + 1, m).is_zero() => {
                // A diagonal block (point masses, decoupled coordinates) needs no determinant:
                // two pivots.
                let s11 = self.bind(|| indexed_name(tag, "d", &[m + 1], ""), schur(m, m), true);
                let s22 = self.bind(
                    || indexed_name(tag, "d", &[m + 2], ""),
                    schur(m + 1, m + 1),
                    true,
                );
                vec![vec![s11.recip(), zero()], vec![zero(), s22.recip()]]
            }
            2 => {
                let entries = [schur(m, m), schur(m + 1, m), schur(m + 1, m + 1)];
                // A positive factor common to the block (the mass `m` of a beam's 2x2 block) is
                // divided out once, into the determinant's reciprocal, instead of multiplying
                // every entry.
                let c = self.common_positive_factor(&entries);
                let [e11, e21, e22] = entries.map(|e| expand(e / c));
                let s11 = self.bind(|| indexed_name(tag, "s", &[m + 1, m + 1], ""), e11, true);
                let s21 = self.bind(|| indexed_name(tag, "s", &[m + 2, m + 1], ""), e21, false);
                let s22 = self.bind(|| indexed_name(tag, "s", &[m + 2, m + 2], ""), e22, false);
                // Where the determinant collapses to one term over a common denominator (a
                // beam's block: `L^2 / h2`), that term is cheaper than the entries' products.
                let det = match together(expand(e11 * e22 - e21.powi(2)), true) {
                    Some(t) if !t.with_node(|n| matches!(n, Node::Add(_))) => t,
                    _ => s11 * s22 - s21.powi(2),
                };
                let det = self.bind(|| indexed_name(tag, "det", &[], ""), det, true);
                let inv = self.bind(
                    || indexed_name(tag, "inv_det", &[], ""),
                    (c * det).recip(),
                    false,
                );
                // The inverse of the block, by its adjugate.
                vec![vec![s22 * inv, -(s21 * inv)], vec![-(s21 * inv), s11 * inv]]
            }
            _ => Vec::new(),
        };
        Ldl {
            tag: tag.to_string(),
            l,
            d,
            block,
        }
    }

    /// Solves `A x = b` for each right-hand side in `rhs`, with `A` factored by
    /// [`Program::ldl_factor`] in this program: forward substitution, the trailing block's
    /// inverse, back substitution, each step bound (`{prefix}{tag}_y1_1`, `{prefix}{tag}_x1_1`,
    /// ...).
    pub fn ldl_apply(&mut self, ldl: &Ldl, rhs: &[Vec<Expr>]) -> Vec<Vec<Expr>> {
        let Ldl { tag, l, d, block } = ldl;
        let n = l.len();
        let m = n - block.len();
        rhs.iter()
            .enumerate()
            .map(|(r, b)| {
                // Forward substitution L y = b over the eliminated part.
                let mut y = vec![zero(); n];
                for i in 0..n {
                    let mut t = vec![b[i]];
                    for k in 0..i.min(m) {
                        t.push(-(l[i][k] * y[k]));
                    }
                    y[i] = self.bind(
                        || indexed_name(tag, "y", &[r + 1, i + 1], "_"),
                        sum(t),
                        false,
                    );
                }
                let mut x = vec![zero(); n];
                for (bi, row) in block.iter().enumerate() {
                    let t = row.iter().enumerate().map(|(bj, &inv)| inv * y[m + bj]);
                    x[m + bi] = self.bind(
                        || indexed_name(tag, "x", &[r + 1, m + bi + 1], "_"),
                        sum(t),
                        false,
                    );
                }
                // Back substitution L^T x = D^-1 y over the eliminated part.
                for i in (0..m).rev() {
                    let mut t = vec![y[i] / d[i]];
                    for k in i + 1..n {
                        t.push(-(l[k][i] * x[k]));
                    }
                    x[i] = self.bind(
                        || indexed_name(tag, "x", &[r + 1, i + 1], "_"),
                        sum(t),
                        false,
                    );
                }
                x
            })
            .collect()
    }

    /// The largest monomial that divides every term of every expression in `es` (expanded) and is
    /// made only of parameters and of quantities this program checks positive, so that dividing
    /// it out keeps the sign of every pivot; parameters not yet checked are checked from then on
    /// (they scale a block of a positive definite matrix, so they must be positive). The shared
    /// numeric coefficient comes along when that leaves fewer terms multiplied by a number. `1`
    /// if there is nothing to divide out.
    fn common_positive_factor(&mut self, es: &[Expr]) -> Expr {
        let mut terms = Vec::new();
        for &e in es {
            let e = expand(e);
            match e.node() {
                Node::Add(ts) => terms.extend_from_slice(&ts),
                _ if e.is_zero() => {}
                _ => terms.push(e),
            }
        }
        let mut common: Option<Vec<(Expr, Rational)>> = None;
        let mut coefficients = Vec::with_capacity(terms.len());
        for &t in &terms {
            let (coefficient, mut powers) = crate::simplify::monomial(t);
            coefficients.push((coefficient, powers.clone()));
            powers.retain(|&(b, k)| {
                k.is_integer() && !k.is_negative() && (self.checked_positive(b) || is_parameter(b))
            });
            common = Some(match common {
                None => powers,
                Some(c) => c
                    .into_iter()
                    .filter_map(|(b, k)| powers.iter().find(|p| p.0 == b).map(|p| (b, k.min(p.1))))
                    .collect(),
            });
        }
        let common = common.unwrap_or_default();
        for &(b, _) in &common {
            if !self.checked_positive(b) {
                self.checks.push(b);
            }
        }
        // A number on a term that is otherwise constant costs nothing (`1/3 + ...`); on any other
        // term, a multiplication.
        let g = crate::simplify::coefficient_gcd(coefficients.iter().map(|c| c.0));
        let g = if g.is_negative() { Rational::ONE } else { g };
        let multiplied = |scale: Rational| {
            coefficients
                .iter()
                .filter(|(c, powers)| {
                    let c = scale.recip().and_then(|r| c.checked_mul(r)).unwrap_or(*c);
                    let unit = c.is_one() || c.checked_neg().is_some_and(|n| n.is_one());
                    !unit && *powers != common
                })
                .count()
        };
        let scale = if common.is_empty() || multiplied(g) + 1 >= multiplied(Rational::ONE) {
            Rational::ONE
        } else {
            g
        };
        product(std::iter::once(num(scale)).chain(common.into_iter().map(|(b, k)| pow(b, num(k)))))
    }

    /// Whether the emitted code checks `e > 0` before the temporaries that follow.
    fn checked_positive(&self, e: Expr) -> bool {
        self.checks.contains(&e)
            || self
                .temps
                .iter()
                .any(|t| t.must_be_positive && t.symbol.expr() == e)
    }

    /// The total derivative of `e` with respect to the input symbol `var`, through the temporaries
    /// (forward mode: each `d temp / d var` becomes a temporary of its own, bound once).
    pub fn derivative(&mut self, e: Expr, var: Symbol) -> Expr {
        let chain = match self.chains.get(&e) {
            Some(chain) => Rc::clone(chain),
            None => {
                let chain: Rc<[(Symbol, Expr)]> = free_symbols_where(e, |&s| self.is_temp(s))
                    .into_iter()
                    .map(|s| (s, partial(e, s)))
                    .collect();
                self.chains.insert(e, Rc::clone(&chain));
                chain
            }
        };
        // Most of a Jacobian's entries are zero, and most of the rest one term: the remembered
        // symbol set says which without the differentiator's own setup, and no sum is built.
        let mut terms = Vec::new();
        if depends_on(e, var) {
            terms.push(partial(e, var));
        }
        for &(s, de_ds) in chain.iter() {
            let dt = self.temp_derivative(s, var);
            if !dt.is_zero() {
                terms.push(product([de_ds, dt]));
            }
        }
        match terms[..] {
            [] => zero(),
            [t] => t,
            _ => sum(terms),
        }
    }

    fn temp_derivative(&mut self, temp: Symbol, var: Symbol) -> Expr {
        if let Some(&d) = self.derivatives.get(&(temp, var)) {
            return d;
        }
        let value = self.temps[self.index[&temp]].value;
        let d = self.derivative(value, var);
        // Every temporary's name starts with the prefix, which the derivative's gets anew.
        let prefix = self.prefix.len();
        let name = move || {
            let mut name = temp.name();
            name.replace_range(..prefix, "");
            name.push_str("_d");
            name.push_str(&rust_name(var));
            name
        };
        let d = self.bind(name, d, false);
        self.derivatives.insert((temp, var), d);
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use symbolic::eval;

    /// Evaluates the temporaries in order, then `outputs`, at `point`.
    fn run(p: &Program, outputs: &[Expr], point: &[(Symbol, f64)]) -> Vec<f64> {
        let mut env: FxHashMap<Symbol, f64> = point.iter().copied().collect();
        for t in &p.temps {
            let v = eval(t.value, &env).unwrap();
            env.insert(t.symbol, v);
        }
        outputs.iter().map(|&o| eval(o, &env).unwrap()).collect()
    }

    #[test]
    fn indexed_names_are_spelled_as_formatting_spells_them() {
        for (a, b) in [(0, 0), (1, 2), (9, 10), (12, 345), (1000, 7)] {
            assert_eq!(indexed_name("u", "y", &[a, b], "_"), format!("u_y{a}_{b}"));
            assert_eq!(indexed_name("mm", "l", &[a, b], ""), format!("mm_l{a}{b}"));
            assert_eq!(indexed_name("h", "d", &[a], ""), format!("h_d{a}"));
        }
        assert_eq!(indexed_name("h", "inv_det", &[], ""), "h_inv_det");
    }

    #[test]
    fn a_block_scaled_by_a_parameter_is_solved_with_the_scale_divided_out() {
        // A = k [[2, 1, 0], [1, 3 + x^2, x], [0, x, 2]]: positive definite for k > 0.
        let k = Symbol::parameter("k");
        let x = Symbol::coordinate("x");
        let (ke, xe) = (k.expr(), x.expr());
        let entries = [
            [2.into(), 1.into(), 0.into()],
            [1.into(), 3 + xe.powi(2), xe],
            [0.into(), xe, 2.into()],
        ];
        let a: Vec<Vec<Expr>> = entries
            .iter()
            .map(|r| r.iter().map(|&e: &Expr| ke * e).collect())
            .collect();
        let b: Vec<Expr> = (1..=3)
            .map(|i| Symbol::input(&format!("b{i}")).expr())
            .collect();
        let mut p = Program::new("t_");
        let x_sol = p.ldl_solve("a", &a, std::slice::from_ref(&b)).remove(0);
        // The trailing block's entries no longer carry k; k is checked positive instead.
        assert!(p.checks.contains(&ke), "{:?}", p.checks);
        for t in p.temps.iter().filter(|t| t.symbol.name().contains("_s")) {
            assert!(
                !symbolic::depends_on(t.value, k),
                "{} = {}",
                t.symbol.name(),
                t.value
            );
        }
        let (kv, xv, bv) = (0.7, -1.3, [0.4, -2.0, 1.1]);
        let mut point = vec![(k, kv), (x, xv)];
        for (i, &v) in bv.iter().enumerate() {
            point.push((Symbol::input(&format!("b{}", i + 1)), v));
        }
        let got = run(&p, &x_sol, &point);
        // A x = b, residual by direct multiplication.
        let m = [[2.0, 1.0, 0.0], [1.0, 3.0 + xv * xv, xv], [0.0, xv, 2.0]];
        for i in 0..3 {
            let ax: f64 = (0..3).map(|j| kv * m[i][j] * got[j]).sum();
            assert!((ax - bv[i]).abs() < 1e-13, "row {i}: {ax} vs {}", bv[i]);
        }
    }

    #[test]
    fn a_determinant_that_collapses_over_its_denominator_is_one_term() {
        // A beam's unactuated block over its mass, D_uu / m: [[1 + X^2/h2, X Y/h2], [X Y/h2,
        // 1 + Y^2/h2]] with h2 = L^2 - X^2 - Y^2; its determinant is L^2 / h2.
        let [x, y] = ["X", "Y"].map(Symbol::coordinate);
        let l = Symbol::parameter("L");
        let (xe, ye, le) = (x.expr(), y.expr(), l.expr());
        let h2inv = (le.powi(2) - xe.powi(2) - ye.powi(2)).recip();
        let a = vec![
            vec![1 + xe.powi(2) * h2inv, xe * ye * h2inv],
            vec![xe * ye * h2inv, 1 + ye.powi(2) * h2inv],
        ];
        let b: Vec<Expr> = (1..=2)
            .map(|i| Symbol::input(&format!("b{i}")).expr())
            .collect();
        let mut p = Program::new("t_");
        let x_sol = p.ldl_solve("u", &a, std::slice::from_ref(&b)).remove(0);
        let det = p
            .temps
            .iter()
            .find(|t| t.symbol.name().ends_with("u_det"))
            .expect("a determinant");
        assert!(
            !det.value.with_node(|n| matches!(n, Node::Add(_))),
            "{}",
            det.value
        );
        let (xv, yv, lv, bv) = (0.3, -0.4, 1.2, [0.7, -1.9]);
        let point = [
            (x, xv),
            (y, yv),
            (l, lv),
            (Symbol::input("b1"), bv[0]),
            (Symbol::input("b2"), bv[1]),
        ];
        let got = run(&p, &x_sol, &point);
        let h2 = lv * lv - xv * xv - yv * yv;
        let m = [
            [1.0 + xv * xv / h2, xv * yv / h2],
            [xv * yv / h2, 1.0 + yv * yv / h2],
        ];
        for i in 0..2 {
            let r = m[i][0] * got[0] + m[i][1] * got[1] - bv[i];
            assert!(r.abs() < 1e-12, "row {i}: residual {r}");
        }
    }
}
