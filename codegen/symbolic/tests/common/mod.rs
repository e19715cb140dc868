//! Shared test support: a plain recursive AST with its own naive `f64` evaluator, proptest
//! strategies for it, and builders that turn it into engine expressions (canonically, or with
//! operands commuted and reassociated at random).

#![allow(dead_code)]

use proptest::prelude::*;
use rustc_hash::FxHashMap;
use symbolic::{Expr, Node, Symbol, atan2, frac, int, neg, post_order, product, recip, sum};

/// The unit roundoff of `f64`.
pub const U: f64 = f64::EPSILON / 2.0;

/// A naive expression tree, independent of the engine.
#[derive(Clone, Debug)]
pub enum Tree {
    /// `p / q`.
    Num(i64, i64),
    /// The `i`-th variable of [`Vars`].
    Var(usize),
    Add(Box<Tree>, Box<Tree>),
    Sub(Box<Tree>, Box<Tree>),
    Mul(Box<Tree>, Box<Tree>),
    Div(Box<Tree>, Box<Tree>),
    Pow(Box<Tree>, i32),
    /// `a^(p/q)`, positive domain only.
    Root(Box<Tree>, i64, i64),
    /// `a^b`, positive domain only.
    PowT(Box<Tree>, Box<Tree>),
    Sqrt(Box<Tree>),
    Sin(Box<Tree>),
    Cos(Box<Tree>),
    Tan(Box<Tree>),
    Exp(Box<Tree>),
    Ln(Box<Tree>),
    Atan2(Box<Tree>, Box<Tree>),
    Neg(Box<Tree>),
}

/// The number of variables a tree may use.
pub const NVARS: usize = 6;

/// The symbols behind `Tree::Var`: a parameter, two coordinates, their velocities and time, so
/// that one tree exercises partial and total time derivatives alike.
pub struct Vars {
    /// Indexed like `Tree::Var`.
    pub syms: [Symbol; NVARS],
    /// The accelerations of `q` and `r`, which appear in time derivatives.
    pub acc: [Symbol; 2],
}

impl Vars {
    /// The variables of the current thread's arena.
    pub fn new() -> Vars {
        let q = Symbol::coordinate("q");
        let r = Symbol::coordinate("r");
        let (qd, rd) = (q.derivative().unwrap(), r.derivative().unwrap());
        Vars {
            syms: [Symbol::parameter("a"), q, r, qd, rd, Symbol::time()],
            acc: [qd.derivative().unwrap(), rd.derivative().unwrap()],
        }
    }

    /// The evaluation environment with `vals` for the variables (and `acc` for accelerations).
    pub fn env(&self, vals: &[f64; NVARS], acc: [f64; 2]) -> FxHashMap<Symbol, f64> {
        let mut m: FxHashMap<Symbol, f64> = self
            .syms
            .iter()
            .copied()
            .zip(vals.iter().copied())
            .collect();
        m.insert(self.acc[0], acc[0]);
        m.insert(self.acc[1], acc[1]);
        m
    }
}

/// Which operations a generated tree may hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Domain {
    /// Everything, for variables kept positive.
    Positive,
    /// No `sqrt` or `ln`, for variables of either sign.
    Signed,
}

/// Small rationals `p / q`.
pub fn number() -> impl Strategy<Value = Tree> {
    (-6i64..=6, 1i64..=4).prop_map(|(p, q)| Tree::Num(p, q))
}

/// A random tree over `NVARS` variables.
pub fn tree(domain: Domain, depth: u32, size: u32) -> impl Strategy<Value = Tree> {
    tree_over(domain, depth, size, NVARS)
}

/// A random tree whose subtrees repeat: a skeleton over `NVARS + 3` leaves, the last three
/// replaced by subtrees from a small shared pool. Repeated subexpressions are the common case in
/// mechanics (`sqrt(L^2 - X^2)` everywhere) and what exercises the collection of like terms and
/// powers.
pub fn tree_with_repeats(domain: Domain) -> impl Strategy<Value = Tree> {
    (
        tree_over(domain, 4, 16, NVARS + 3),
        proptest::collection::vec(tree(domain, 2, 5), 3),
    )
        .prop_map(|(skeleton, pool)| splice(&skeleton, &pool))
}

fn splice(t: &Tree, pool: &[Tree]) -> Tree {
    let s = |a: &Tree| Box::new(splice(a, pool));
    match t {
        Tree::Var(i) if *i >= NVARS => pool[*i - NVARS].clone(),
        Tree::Num(..) | Tree::Var(_) => t.clone(),
        Tree::Add(a, b) => Tree::Add(s(a), s(b)),
        Tree::Sub(a, b) => Tree::Sub(s(a), s(b)),
        Tree::Mul(a, b) => Tree::Mul(s(a), s(b)),
        Tree::Div(a, b) => Tree::Div(s(a), s(b)),
        Tree::Pow(a, n) => Tree::Pow(s(a), *n),
        Tree::Root(a, p, q) => Tree::Root(s(a), *p, *q),
        Tree::PowT(a, b) => Tree::PowT(s(a), s(b)),
        Tree::Sqrt(a) => Tree::Sqrt(s(a)),
        Tree::Sin(a) => Tree::Sin(s(a)),
        Tree::Cos(a) => Tree::Cos(s(a)),
        Tree::Tan(a) => Tree::Tan(s(a)),
        Tree::Exp(a) => Tree::Exp(s(a)),
        Tree::Ln(a) => Tree::Ln(s(a)),
        Tree::Atan2(a, b) => Tree::Atan2(s(a), s(b)),
        Tree::Neg(a) => Tree::Neg(s(a)),
    }
}

fn tree_over(domain: Domain, depth: u32, size: u32, leaves: usize) -> impl Strategy<Value = Tree> {
    let leaf = prop_oneof![2 => number(), 3 => (0..leaves).prop_map(Tree::Var)];
    leaf.prop_recursive(depth, size, 2, move |inner| {
        let b = |t: Tree| Box::new(t);
        let mut ops: Vec<(u32, BoxedStrategy<Tree>)> = vec![
            (
                5,
                (inner.clone(), inner.clone())
                    .prop_map(move |(x, y)| Tree::Add(b(x), b(y)))
                    .boxed(),
            ),
            (
                3,
                (inner.clone(), inner.clone())
                    .prop_map(move |(x, y)| Tree::Sub(b(x), b(y)))
                    .boxed(),
            ),
            (
                5,
                (inner.clone(), inner.clone())
                    .prop_map(move |(x, y)| Tree::Mul(b(x), b(y)))
                    .boxed(),
            ),
            (
                2,
                (inner.clone(), inner.clone())
                    .prop_map(move |(x, y)| Tree::Div(b(x), b(y)))
                    .boxed(),
            ),
            (
                3,
                (inner.clone(), -3i32..=4)
                    .prop_map(move |(x, n)| Tree::Pow(b(x), n))
                    .boxed(),
            ),
            (1, inner.clone().prop_map(move |x| Tree::Neg(b(x))).boxed()),
            (1, inner.clone().prop_map(move |x| Tree::Sin(b(x))).boxed()),
            (1, inner.clone().prop_map(move |x| Tree::Cos(b(x))).boxed()),
            (1, inner.clone().prop_map(move |x| Tree::Tan(b(x))).boxed()),
            (1, inner.clone().prop_map(move |x| Tree::Exp(b(x))).boxed()),
            (
                1,
                (inner.clone(), inner.clone())
                    .prop_map(move |(x, y)| Tree::Atan2(b(x), b(y)))
                    .boxed(),
            ),
        ];
        if domain == Domain::Positive {
            ops.push((2, inner.clone().prop_map(move |x| Tree::Sqrt(b(x))).boxed()));
            ops.push((1, inner.clone().prop_map(move |x| Tree::Ln(b(x))).boxed()));
            ops.push((
                1,
                (inner.clone(), -5i64..=5, 1i64..=4)
                    .prop_map(move |(x, p, q)| Tree::Root(b(x), p, q))
                    .boxed(),
            ));
            ops.push((
                1,
                (inner.clone(), inner.clone())
                    .prop_map(move |(x, y)| Tree::PowT(b(x), b(y)))
                    .boxed(),
            ));
        }
        proptest::strategy::Union::new_weighted(ops)
    })
}

/// Variable values in `[0.5, 2]`.
pub fn positive_point() -> impl Strategy<Value = [f64; NVARS]> {
    proptest::array::uniform6(0.5f64..2.0)
}

/// Variable values in `±[0.3, 2]`.
pub fn signed_point() -> impl Strategy<Value = [f64; NVARS]> {
    proptest::array::uniform6(
        (0.3f64..2.0, any::<bool>()).prop_map(|(x, s)| if s { -x } else { x }),
    )
}

/// A value with a first-order bound on its absolute rounding error.
#[derive(Clone, Copy, Debug)]
pub struct Approx {
    /// The value.
    pub v: f64,
    /// The error bound.
    pub err: f64,
}

/// Past this magnitude an intermediate value counts as "huge" and the point is discarded.
const HUGE: f64 = 1e8;

/// Evaluates the tree naively, with forward error analysis. `None` when the point is outside the
/// domain or too close to its edge (a denominator, sqrt or ln argument that might be zero or
/// negative within rounding, a huge or non-finite intermediate, the branch cut of atan2).
pub fn naive(t: &Tree, x: &[f64; NVARS]) -> Option<Approx> {
    let r = match t {
        Tree::Num(p, q) => {
            let v = *p as f64 / *q as f64;
            Approx {
                v,
                err: v.abs() * U,
            }
        }
        Tree::Var(i) => Approx { v: x[*i], err: 0.0 },
        Tree::Add(a, b) | Tree::Sub(a, b) => {
            let (a, b) = (naive(a, x)?, naive(b, x)?);
            let v = if matches!(t, Tree::Add(..)) {
                a.v + b.v
            } else {
                a.v - b.v
            };
            Approx {
                v,
                err: a.err + b.err + v.abs() * U,
            }
        }
        Tree::Mul(a, b) => {
            let (a, b) = (naive(a, x)?, naive(b, x)?);
            let v = a.v * b.v;
            Approx {
                v,
                err: a.v.abs() * b.err + b.v.abs() * a.err + v.abs() * U,
            }
        }
        Tree::Div(a, b) => {
            let (a, b) = (naive(a, x)?, naive(b, x)?);
            if b.v.abs() <= 1e3 * b.err.max(1e-300) || b.v.abs() < 1e-6 {
                return None;
            }
            let v = a.v / b.v;
            Approx {
                v,
                err: (a.err + v.abs() * b.err) / b.v.abs() + v.abs() * U,
            }
        }
        Tree::Pow(a, n) => {
            let a = naive(a, x)?;
            if *n < 0 && (a.v.abs() <= 1e3 * a.err.max(1e-300) || a.v.abs() < 1e-6) {
                return None;
            }
            let v = a.v.powi(*n);
            let d = if *n == 0 {
                0.0
            } else {
                (*n as f64 * a.v.powi(*n - 1)).abs()
            };
            Approx {
                v,
                err: d * a.err + v.abs() * U * 4.0,
            }
        }
        Tree::Root(a, p, q) => {
            let a = naive(a, x)?;
            if a.v <= 1e3 * a.err || a.v < 1e-6 {
                return None;
            }
            let r = *p as f64 / *q as f64;
            let v = a.v.powf(r);
            Approx {
                v,
                err: (r * v / a.v).abs() * a.err + 4.0 * v.abs() * U,
            }
        }
        Tree::PowT(a, e) => {
            let (a, e) = (naive(a, x)?, naive(e, x)?);
            if a.v <= 1e3 * a.err || a.v < 1e-6 || (e.v * a.v.ln()).abs() > 30.0 {
                return None;
            }
            let v = a.v.powf(e.v);
            Approx {
                v,
                err: (e.v * v / a.v).abs() * a.err
                    + (v * a.v.ln()).abs() * e.err
                    + 4.0 * v.abs() * U,
            }
        }
        Tree::Sqrt(a) => {
            let a = naive(a, x)?;
            if a.v <= 1e3 * a.err || a.v < 1e-9 {
                return None;
            }
            let v = a.v.sqrt();
            Approx {
                v,
                err: a.err / (2.0 * v) + v * U,
            }
        }
        Tree::Ln(a) => {
            let a = naive(a, x)?;
            if a.v <= 1e3 * a.err || a.v < 1e-9 {
                return None;
            }
            let v = a.v.ln();
            Approx {
                v,
                err: a.err / a.v + v.abs() * U + U,
            }
        }
        Tree::Sin(a) => {
            let a = naive(a, x)?;
            Approx {
                v: a.v.sin(),
                err: a.v.cos().abs() * a.err + U,
            }
        }
        Tree::Cos(a) => {
            let a = naive(a, x)?;
            Approx {
                v: a.v.cos(),
                err: a.v.sin().abs() * a.err + U,
            }
        }
        Tree::Tan(a) => {
            let a = naive(a, x)?;
            let v = a.v.tan();
            if a.v.cos().abs() < 1e-3 {
                return None;
            }
            Approx {
                v,
                err: (1.0 + v * v) * a.err + v.abs() * U + U,
            }
        }
        Tree::Exp(a) => {
            let a = naive(a, x)?;
            if a.v > 18.0 {
                return None;
            }
            let v = a.v.exp();
            Approx {
                v,
                err: v * a.err + v * U * (1.0 + a.v.abs()),
            }
        }
        Tree::Atan2(y, xx) => {
            let (y, xx) = (naive(y, x)?, naive(xx, x)?);
            let r2 = y.v * y.v + xx.v * xx.v;
            if r2 < 1e-8 || r2.sqrt() <= 1e3 * (y.err + xx.err) {
                return None;
            }
            // The branch cut on the negative x axis: a tiny y of either sign flips the result by 2 pi.
            if xx.v <= 0.0 && y.v.abs() <= (1e3 * y.err).max(1e-6 * xx.v.abs()) {
                return None;
            }
            let v = y.v.atan2(xx.v);
            Approx {
                v,
                err: (xx.v.abs() * y.err + y.v.abs() * xx.err) / r2 + v.abs() * U + U,
            }
        }
        Tree::Neg(a) => {
            let a = naive(a, x)?;
            Approx {
                v: -a.v,
                err: a.err,
            }
        }
    };
    (r.v.is_finite() && r.v.abs() < HUGE && r.err.is_finite()).then_some(r)
}

/// Builds the tree with the operator API in the obvious order.
pub fn build(t: &Tree, vars: &Vars) -> Expr {
    match t {
        Tree::Num(p, q) => frac(*p, *q).unwrap(),
        Tree::Var(i) => vars.syms[*i].expr(),
        Tree::Add(a, b) => build(a, vars) + build(b, vars),
        Tree::Sub(a, b) => build(a, vars) - build(b, vars),
        Tree::Mul(a, b) => build(a, vars) * build(b, vars),
        Tree::Div(a, b) => build(a, vars) / build(b, vars),
        Tree::Pow(a, n) => build(a, vars).powi(*n as i64),
        Tree::Root(a, p, q) => build(a, vars).pow(frac(*p, *q).unwrap()),
        Tree::PowT(a, e) => build(a, vars).pow(build(e, vars)),
        Tree::Sqrt(a) => build(a, vars).sqrt(),
        Tree::Sin(a) => build(a, vars).sin(),
        Tree::Cos(a) => build(a, vars).cos(),
        Tree::Tan(a) => build(a, vars).tan(),
        Tree::Exp(a) => build(a, vars).exp(),
        Tree::Ln(a) => build(a, vars).ln(),
        Tree::Atan2(y, x) => atan2(build(y, vars), build(x, vars)),
        Tree::Neg(a) => -build(a, vars),
    }
}

/// A small deterministic generator for the shuffled builds.
pub struct Rng(pub u64);

impl Rng {
    /// The next pseudo-random number (xorshift64*).
    pub fn next(&mut self) -> u64 {
        let mut x = self.0 | 1;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// A number in `0..n`.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    /// A coin flip.
    pub fn coin(&mut self) -> bool {
        self.next() & 1 == 1
    }
    /// Shuffles `v` in place.
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            v.swap(i, self.below(i + 1));
        }
    }
}

fn sum_terms<'a>(t: &'a Tree, negated: bool, out: &mut Vec<(bool, &'a Tree)>) {
    match t {
        Tree::Add(a, b) => {
            sum_terms(a, negated, out);
            sum_terms(b, negated, out);
        }
        // Only the left operand joins the chain: `a - (b + c)` is `a + (-1) (b + c)`, and the
        // engine does not distribute the -1.
        Tree::Sub(a, b) => {
            sum_terms(a, negated, out);
            out.push((!negated, b));
        }
        _ => out.push((negated, t)),
    }
}

fn product_factors<'a>(t: &'a Tree, out: &mut Vec<(bool, &'a Tree)>, signs: &mut usize) {
    match t {
        Tree::Mul(a, b) => {
            product_factors(a, out, signs);
            product_factors(b, out, signs);
        }
        Tree::Div(a, b) => {
            product_factors(a, out, signs);
            out.push((true, b));
        }
        Tree::Neg(a) => {
            *signs += 1;
            product_factors(a, out, signs);
        }
        _ => out.push((false, t)),
    }
}

/// Combines `items` with a random association: n-ary at once, or split in two and recurse.
fn associate(mut items: Vec<Expr>, rng: &mut Rng, is_sum: bool) -> Expr {
    if items.len() == 1 {
        return items[0];
    }
    if rng.below(3) == 0 {
        return if is_sum { sum(items) } else { product(items) };
    }
    let k = 1 + rng.below(items.len() - 1);
    let right = items.split_off(k);
    let (l, r) = (associate(items, rng, is_sum), associate(right, rng, is_sum));
    if is_sum { l + r } else { l * r }
}

/// Builds the same tree with operands of sums and products shuffled, reassociated, and with
/// integer powers written as repeated products: the engine must give the identical handle.
pub fn build_shuffled(t: &Tree, vars: &Vars, rng: &mut Rng) -> Expr {
    match t {
        Tree::Add(..) | Tree::Sub(..) => {
            let mut terms = Vec::new();
            sum_terms(t, false, &mut terms);
            let mut built: Vec<Expr> = terms
                .into_iter()
                .map(|(negated, t)| {
                    let e = build_shuffled(t, vars, rng);
                    if !negated {
                        e
                    } else if rng.coin() {
                        neg(e)
                    } else {
                        e * int(-1)
                    }
                })
                .collect();
            rng.shuffle(&mut built);
            associate(built, rng, true)
        }
        Tree::Mul(..) | Tree::Div(..) | Tree::Neg(..) => {
            let mut factors = Vec::new();
            let mut signs = 0;
            product_factors(t, &mut factors, &mut signs);
            let mut built: Vec<Expr> = factors
                .into_iter()
                .map(|(inverted, t)| {
                    let e = build_shuffled(t, vars, rng);
                    if !inverted {
                        e
                    } else if rng.coin() {
                        recip(e)
                    } else {
                        int(1) / e
                    }
                })
                .collect();
            built.extend((0..signs).map(|_| int(-1)));
            rng.shuffle(&mut built);
            associate(built, rng, false)
        }
        Tree::Pow(a, n) if *n >= 2 && rng.coin() => {
            let copies: Vec<Expr> = (0..*n).map(|_| build_shuffled(a, vars, rng)).collect();
            associate(copies, rng, false)
        }
        Tree::Pow(a, n) if *n <= -2 && rng.coin() => {
            let copies: Vec<Expr> = (0..-*n).map(|_| build_shuffled(a, vars, rng)).collect();
            recip(associate(copies, rng, false))
        }
        Tree::Num(..) | Tree::Var(_) => build(t, vars),
        Tree::Pow(a, n) => build_shuffled(a, vars, rng).powi(*n as i64),
        Tree::Root(a, p, q) if *p != 0 && p.abs() <= 8 && rng.coin() => {
            // a^(p/q) as |p| copies of a^(1/q), multiplied (and inverted for p < 0).
            let copies: Vec<Expr> = (0..p.abs())
                .map(|_| build_shuffled(a, vars, rng).pow(frac(1, *q).unwrap()))
                .collect();
            let m = associate(copies, rng, false);
            if *p < 0 { recip(m) } else { m }
        }
        Tree::Root(a, p, q) => build_shuffled(a, vars, rng).pow(frac(*p, *q).unwrap()),
        Tree::PowT(a, e) => {
            let ab = build_shuffled(a, vars, rng);
            ab.pow(build_shuffled(e, vars, rng))
        }
        Tree::Sqrt(a) => build_shuffled(a, vars, rng).sqrt(),
        Tree::Sin(a) => build_shuffled(a, vars, rng).sin(),
        Tree::Cos(a) => build_shuffled(a, vars, rng).cos(),
        Tree::Tan(a) => build_shuffled(a, vars, rng).tan(),
        Tree::Exp(a) => build_shuffled(a, vars, rng).exp(),
        Tree::Ln(a) => build_shuffled(a, vars, rng).ln(),
        Tree::Atan2(y, x) => {
            let yb = build_shuffled(y, vars, rng);
            atan2(yb, build_shuffled(x, vars, rng))
        }
    }
}

/// Evaluates an engine expression with the same first-order error analysis as [`naive`], to scale
/// the tolerance by the conditioning of the engine's own form. `None` when a value is not finite.
pub fn engine_approx(e: Expr, env: &FxHashMap<Symbol, f64>) -> Option<Approx> {
    let mut vals: FxHashMap<Expr, Approx> = FxHashMap::default();
    for n in post_order(&[e]) {
        let a = match n.node() {
            Node::Num(r) => Approx {
                v: r.to_f64(),
                err: r.to_f64().abs() * U,
            },
            Node::Sym(s) => Approx {
                v: env[&s],
                err: 0.0,
            },
            Node::Add(ts) => {
                let v: f64 = ts.iter().map(|t| vals[t].v).sum();
                let err: f64 =
                    ts.iter().map(|t| vals[t].err).sum::<f64>() + ts.len() as f64 * U * v.abs();
                let mag: f64 = ts.iter().map(|t| vals[t].v.abs()).sum();
                Approx {
                    v,
                    err: err + ts.len() as f64 * U * mag,
                }
            }
            Node::Mul(fs) => {
                let v: f64 = fs.iter().map(|f| vals[f].v).product();
                let mut err = fs.len() as f64 * U * v.abs();
                for (i, f) in fs.iter().enumerate() {
                    let others: f64 = fs
                        .iter()
                        .enumerate()
                        .filter(|&(j, _)| j != i)
                        .map(|(_, g)| vals[g].v)
                        .product();
                    err += others.abs() * vals[f].err;
                }
                Approx { v, err }
            }
            Node::Pow(b, x) => {
                let exact_exponent = x.as_num().is_some();
                let (b, x) = (vals[&b], vals[&x]);
                let v = b.v.powf(x.v);
                let db = (x.v * b.v.powf(x.v - 1.0)).abs();
                let dx = if !exact_exponent && x.err > 0.0 {
                    (v * b.v.abs().ln()).abs() * x.err
                } else {
                    0.0
                };
                Approx {
                    v,
                    err: db * b.err + dx + 4.0 * U * v.abs(),
                }
            }
            Node::Call(f, x) => {
                let x = vals[&x];
                let v = f.apply(x.v);
                let d = match f {
                    symbolic::Func::Sin => x.v.cos(),
                    symbolic::Func::Cos => x.v.sin(),
                    symbolic::Func::Tan => 1.0 + v * v,
                    symbolic::Func::Exp => v,
                    symbolic::Func::Ln => 1.0 / x.v,
                };
                Approx {
                    v,
                    err: d.abs() * x.err + 2.0 * U * (v.abs() + 1.0),
                }
            }
            Node::Atan2(y, x) => {
                let (y, x) = (vals[&y], vals[&x]);
                let r2 = y.v * y.v + x.v * x.v;
                let v = y.v.atan2(x.v);
                Approx {
                    v,
                    err: (x.v.abs() * y.err + y.v.abs() * x.err) / r2 + U * (v.abs() + 1.0),
                }
            }
        };
        if !a.v.is_finite() {
            return None;
        }
        vals.insert(n, a);
    }
    Some(vals[&e])
}

/// Whether `got` (the engine's value) matches `want` (the naive one) within rounding, scaled by the
/// error bounds of both forms.
pub fn close(got: f64, want: &Approx, got_err: f64) -> bool {
    // The error bounds are first-order estimates of the actual rounding: a margin of 1e4 over them
    // absorbs the nonlinearity, while a real simplification bug is off by O(|value|).
    let tol = 1e-9 * want.v.abs() + 1e4 * (want.err + got_err) + 1e-13;
    (got - want.v).abs() <= tol
}

/// Evaluates an engine expression at `env`.
pub fn eval_at(e: Expr, env: &FxHashMap<Symbol, f64>) -> f64 {
    symbolic::eval(e, env).expect("every symbol is bound")
}
