//! Printing is the inverse of parsing: any expression the engine builds prints (Display) to text
//! that parses back to the same handle.

use model_dsl::{Scope, parse_expr};
use proptest::prelude::*;
use symbolic::{Expr, Node, Rational, Symbol, SymbolKind, atan2};

/// An expression tree to build with the engine (generated instead of `Expr` itself, so that
/// failures shrink to readable cases).
#[derive(Clone, Debug)]
enum Gen {
    Int(i64),
    Frac(i64, i64),
    Leaf(usize),
    Add(Box<Gen>, Box<Gen>),
    Sub(Box<Gen>, Box<Gen>),
    Mul(Box<Gen>, Box<Gen>),
    Div(Box<Gen>, Box<Gen>),
    Neg(Box<Gen>),
    Powi(Box<Gen>, i64),
    PowFrac(Box<Gen>, i64, i64),
    Pow(Box<Gen>, Box<Gen>),
    Sqrt(Box<Gen>),
    Func(u8, Box<Gen>),
    Atan2(Box<Gen>, Box<Gen>),
}

/// Every kind of symbol the printer knows: parameters, coordinates with their velocities and
/// accelerations, time, an input, a disturbance channel and a free variable.
fn leaves() -> Vec<Symbol> {
    let x = Symbol::coordinate("x");
    let theta = Symbol::coordinate("theta");
    vec![
        Symbol::parameter("m"),
        Symbol::parameter("L"),
        Symbol::parameter("g"),
        Symbol::parameter("Cx"),
        x,
        x.derivative().unwrap(),
        x.derivative().unwrap().derivative().unwrap(),
        theta,
        theta.derivative().unwrap(),
        Symbol::coordinate("X"),
        Symbol::new("X", SymbolKind::Coordinate { order: 1 }),
        Symbol::time(),
        Symbol::input("F"),
        Symbol::disturbance("v_x"),
        Symbol::free("s"),
    ]
}

fn scope() -> Scope {
    let mut s = Scope::new();
    for sym in leaves() {
        s.insert_symbol(sym);
    }
    s
}

fn build(g: &Gen, leaves: &[Symbol]) -> Expr {
    let b = |g: &Gen| build(g, leaves);
    match g {
        Gen::Int(n) => Expr::from(*n),
        Gen::Frac(p, q) => Expr::from(Rational::new(*p as i128, *q as i128).unwrap()),
        Gen::Leaf(i) => leaves[*i % leaves.len()].expr(),
        Gen::Add(a, c) => b(a) + b(c),
        Gen::Sub(a, c) => b(a) - b(c),
        Gen::Mul(a, c) => b(a) * b(c),
        Gen::Div(a, c) => b(a) / b(c),
        Gen::Neg(a) => -b(a),
        Gen::Powi(a, n) => b(a).powi(*n),
        Gen::PowFrac(a, p, q) => b(a).pow(Rational::new(*p as i128, *q as i128).unwrap()),
        Gen::Pow(a, c) => b(a).pow(b(c)),
        Gen::Sqrt(a) => b(a).sqrt(),
        Gen::Func(f, a) => match f % 5 {
            0 => b(a).sin(),
            1 => b(a).cos(),
            2 => b(a).tan(),
            3 => b(a).exp(),
            _ => b(a).ln(),
        },
        Gen::Atan2(a, c) => atan2(b(a), b(c)),
    }
}

fn divides_by_zero(e: Expr) -> bool {
    symbolic::post_order(&[e])
        .into_iter()
        .any(|n| matches!(n.node(), Node::Pow(b, _) if b.is_zero()))
}

/// Whether `e` holds a power of numbers big enough that exact folding overflowed `i128` on the
/// way: the engine then leaves the power unevaluated, and the printer, which rebuilds the
/// denominator of a negative power, may fold it after all (`10000^(-19/2)` prints as
/// `1 / 10^38`, which parses to the folded rational). That is a property of checked `i128`
/// arithmetic, not of the syntax, so such cases are left out.
fn near_overflow(e: Expr) -> bool {
    let big = |r: Rational| r.numer().unsigned_abs() > 1 << 100 || r.denom() > 1 << 100;
    symbolic::post_order(&[e])
        .into_iter()
        .any(|n| match n.node() {
            Node::Num(r) => big(r),
            Node::Pow(b, x) => match (b.as_num(), x.as_num()) {
                (Some(b), Some(x)) => b.to_f64().abs().ln().abs() * x.to_f64().abs() > 60.0,
                _ => false,
            },
            _ => false,
        })
}

fn gen_strategy() -> impl Strategy<Value = Gen> {
    let leaf = prop_oneof![
        3 => (-20i64..=20).prop_map(Gen::Int),
        1 => any::<i32>().prop_map(|n| Gen::Int(n as i64)),
        2 => (-30i64..=30, 1i64..=12).prop_map(|(p, q)| Gen::Frac(p, q)),
        8 => (0usize..15).prop_map(Gen::Leaf),
    ];
    leaf.prop_recursive(6, 48, 3, |inner| {
        let bx = |s: BoxedStrategy<Gen>| s.prop_map(Box::new);
        let i = || inner.clone().boxed();
        prop_oneof![
            3 => (bx(i()), bx(i())).prop_map(|(a, b)| Gen::Add(a, b)),
            2 => (bx(i()), bx(i())).prop_map(|(a, b)| Gen::Sub(a, b)),
            3 => (bx(i()), bx(i())).prop_map(|(a, b)| Gen::Mul(a, b)),
            2 => (bx(i()), bx(i())).prop_map(|(a, b)| Gen::Div(a, b)),
            1 => bx(i()).prop_map(Gen::Neg),
            2 => (bx(i()), -4i64..=5).prop_map(|(a, n)| Gen::Powi(a, n)),
            1 => (bx(i()), -7i64..=7, 1i64..=4).prop_map(|(a, p, q)| Gen::PowFrac(a, p, q)),
            1 => (bx(i()), bx(i())).prop_map(|(a, b)| Gen::Pow(a, b)),
            1 => bx(i()).prop_map(Gen::Sqrt),
            2 => (any::<u8>(), bx(i())).prop_map(|(f, a)| Gen::Func(f, a)),
            1 => (bx(i()), bx(i())).prop_map(|(a, b)| Gen::Atan2(a, b)),
        ]
    })
}

/// A fixed seed, so that CI runs the same cases every time; `PROPTEST_RNG_SEED=<u64>` explores
/// others.
fn fixed_seed() -> proptest::test_runner::RngSeed {
    match proptest::test_runner::Config::default().rng_seed {
        proptest::test_runner::RngSeed::Random => {
            proptest::test_runner::RngSeed::Fixed(0x5eed_1996)
        }
        chosen => chosen,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, rng_seed: fixed_seed(), ..ProptestConfig::default() })]

    #[test]
    fn print_then_parse_is_the_identity(g in gen_strategy()) {
        let e = build(&g, &leaves());
        // The engine keeps `1 / 0` as an unevaluated power, and its coefficient can then hide a
        // zero (`1 / (2 * 0)`) that parsing folds; division by zero is no model's business.
        prop_assume!(!divides_by_zero(e));
        prop_assume!(!near_overflow(e));
        let text = e.to_string();
        let back = parse_expr(&text, &scope()).map_err(|err| TestCaseError::fail(format!("{text}: {err}")))?;
        prop_assert_eq!(back, e, "printed as `{}`, parsed back as `{}`", text, back);
        // The spans of every parsed text stay in proc-macro2's per-thread source map; drop them.
        proc_macro2::extra::invalidate_current_thread_spans();
    }
}

#[test]
fn the_paper_expressions_round_trip() {
    let s = scope();
    for text in [
        "m * g * sqrt(L^2 - X^2)",
        "2 * m * (L^2 - X^2) * der(X)^2 / (3 * (L^2 - X^2)^2)",
        "x^(3/2) - 1 / sqrt(x) + atan2(theta, -x)",
        "-m * der(der(x)) + F + v_x + t * exp(-t) - ln(g)",
    ] {
        let e = parse_expr(text, &s).unwrap();
        assert_eq!(parse_expr(&e.to_string(), &s).unwrap(), e, "{text} -> {e}");
    }
}
