//! Property tests of the engine against a naive AST and evaluator of its own (`common`): every
//! canonical simplification, derivative, expansion, integration and substitution must agree with
//! plain `f64` arithmetic, and the canonical form must not depend on how or where it was built.

mod common;

use common::{
    Approx, Domain, NVARS, Rng, Tree, U, Vars, build, build_shuffled, close, engine_approx,
    eval_at, naive, positive_point, signed_point, tree, tree_with_repeats,
};
use proptest::prelude::*;
use proptest::test_runner::Config;
use rustc_hash::FxHashMap;
use symbolic::order::cmp_exprs;
use symbolic::{
    Expr, Node, Symbol, dag_size, depends_on, expand, integrate_polynomial, partial,
    polynomial_coefficients, post_order, rewrite, substitute, time_derivative,
};

/// `cases` per property, or `SYMBOLIC_PROPTEST_CASES` for a longer hunt.
fn config(cases: u32) -> Config {
    let cases = std::env::var("SYMBOLIC_PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(cases);
    Config {
        cases,
        max_global_rejects: 1_000_000,
        failure_persistence: None,
        rng_seed: fixed_seed(),
        ..Config::default()
    }
}

/// Checks the invariants documented at `Node` on every node reachable from `e`, and that rebuilding
/// `e` through the constructors is the identity (the canonical form is a fixed point).
fn assert_canonical(e: Expr) -> Result<(), TestCaseError> {
    for n in post_order(&[e]) {
        match n.node() {
            Node::Add(ts) => {
                prop_assert!(ts.len() >= 2, "short sum {}", n);
                let nums = ts.iter().filter(|t| t.as_num().is_some()).count();
                prop_assert!(
                    nums == 0 || (nums == 1 && ts[0].as_num().is_some()),
                    "constants in {}",
                    n
                );
                let rests: Vec<Expr> = ts
                    .iter()
                    .filter(|t| t.as_num().is_none())
                    .map(|&t| split_coefficient(t).1)
                    .collect();
                for t in ts.iter() {
                    prop_assert!(!matches!(t.node(), Node::Add(_)), "nested sum in {}", n);
                }
                for w in rests.windows(2) {
                    prop_assert!(
                        cmp_exprs(w[0], w[1]).is_lt(),
                        "unsorted or uncollected terms in {}",
                        n
                    );
                }
            }
            Node::Mul(fs) => {
                prop_assert!(fs.len() >= 2, "short product {}", n);
                let nums = fs.iter().filter(|t| t.as_num().is_some()).count();
                prop_assert!(
                    nums == 0 || (nums == 1 && fs[0].as_num().is_some()),
                    "constants in {}",
                    n
                );
                if let Some(c) = fs[0].as_num() {
                    prop_assert!(!c.is_zero() && !c.is_one(), "trivial coefficient in {}", n);
                }
                let rest: Vec<Expr> = fs
                    .iter()
                    .copied()
                    .filter(|t| t.as_num().is_none())
                    .collect();
                for t in &rest {
                    prop_assert!(!matches!(t.node(), Node::Mul(_)), "nested product in {}", n);
                }
                for w in rest.windows(2) {
                    prop_assert!(cmp_exprs(w[0], w[1]).is_lt(), "unsorted factors in {}", n);
                }
                let mut bases: Vec<Expr> = rest.iter().map(|&f| base_of(f)).collect();
                bases.sort();
                bases.dedup();
                prop_assert_eq!(bases.len(), rest.len(), "uncollected powers in {}", n);
            }
            Node::Pow(b, x) => {
                prop_assert!(
                    !x.is_zero() && !x.is_one() && !b.is_one(),
                    "trivial power {}",
                    n
                );
            }
            _ => {}
        }
    }
    let rebuilt = rewrite(e, &mut |_| None);
    prop_assert_eq!(rebuilt, e, "rebuilding changes {} into {}", e, rebuilt);
    Ok(())
}

fn split_coefficient(t: Expr) -> (Option<symbolic::Rational>, Expr) {
    match t.node() {
        Node::Mul(fs) => match fs[0].as_num() {
            Some(c) => (Some(c), symbolic::product(fs[1..].iter().copied())),
            None => (None, t),
        },
        _ => (None, t),
    }
}

fn base_of(f: Expr) -> Expr {
    match f.node() {
        Node::Pow(b, _) => b,
        _ => f,
    }
}

/// The naive value at several points; the first at which the tree is well defined.
fn first_valid(t: &Tree, points: &[[f64; NVARS]]) -> Option<([f64; NVARS], Approx)> {
    points.iter().find_map(|p| naive(t, p).map(|a| (*p, a)))
}

fn check_value(t: &Tree, points: &[[f64; NVARS]]) -> Result<(), TestCaseError> {
    let vars = Vars::new();
    let e = build(t, &vars);
    let _ = e.to_string();
    assert_canonical(e)?;
    let Some((p, want)) = first_valid(t, points) else {
        return Err(TestCaseError::reject("no point in the domain"));
    };
    let env = vars.env(&p, [0.0, 0.0]);
    let got = eval_at(e, &env);
    let got_err = engine_approx(e, &env).map_or(f64::INFINITY, |a| a.err);
    prop_assert!(
        got.is_finite(),
        "engine gives {} for {} = {}, naive {:?}",
        got,
        t_str(t),
        e,
        want
    );
    prop_assert!(
        close(got, &want, got_err),
        "{} = {}: engine {} naive {:?} (engine err {})",
        t_str(t),
        e,
        got,
        want,
        got_err
    );
    Ok(())
}

fn check_build_order(t: &Tree, seed: u64) -> Result<(), TestCaseError> {
    let vars = Vars::new();
    let e = build(t, &vars);
    assert_canonical(e)?;
    let mut rng = Rng(seed);
    for _ in 0..3 {
        let f = build_shuffled(t, &vars, &mut rng);
        prop_assert_eq!(f.to_string(), e.to_string());
        prop_assert_eq!(f, e);
    }
    Ok(())
}

fn t_str(t: &Tree) -> String {
    format!("{t:?}")
}

/// A central difference with Richardson extrapolation: `(estimate, truncation estimate)`, or
/// `None` where the function is undefined at a sample. `f` is sampled at `x0 ± h`, `x0 ± 2h`.
fn derivative_fd(f: impl Fn(f64) -> Option<Approx>, h: f64) -> Option<(f64, f64, f64)> {
    let (p1, m1, p2, m2) = (f(h)?, f(-h)?, f(2.0 * h)?, f(-2.0 * h)?);
    let d1 = (p1.v - m1.v) / (2.0 * h);
    let d2 = (p2.v - m2.v) / (4.0 * h);
    let rounding = (p1.err + m1.err + p2.err + m2.err) / h;
    Some((d1 + (d1 - d2) / 3.0, (d1 - d2).abs(), rounding))
}

fn check_derivative(
    d: Expr,
    env: &FxHashMap<Symbol, f64>,
    fd: (f64, f64, f64),
    what: &str,
) -> Result<(), TestCaseError> {
    let (est, trunc, rounding) = fd;
    // Near a singularity the finite difference itself is unreliable: not a test of the engine.
    if trunc > 1e-4 * (1.0 + est.abs()) || rounding > 1e-6 * (1.0 + est.abs()) {
        return Err(TestCaseError::reject("ill-conditioned finite difference"));
    }
    let got = eval_at(d, env);
    let got_err = engine_approx(d, env).map_or(f64::INFINITY, |a| a.err);
    let tol = 1e-5 * (1.0 + est.abs()) + trunc + 10.0 * rounding + 1e4 * got_err;
    prop_assert!(
        (got - est).abs() <= tol,
        "{}: engine {} = {}, finite difference {} (tol {})",
        what,
        d,
        got,
        est,
        tol
    );
    Ok(())
}

/// Gauss-Legendre nodes and weights on [-1, 1] (Newton on the Legendre polynomial).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (1..=n)
        .map(|i| {
            let mut x = (std::f64::consts::PI * (i as f64 - 0.25) / (n as f64 + 0.5)).cos();
            let mut dp = 0.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// A polynomial in `s` whose coefficients are arbitrary trees over the other variables.
#[derive(Clone, Debug)]
enum Poly {
    Coef(Tree),
    S,
    Add(Box<Poly>, Box<Poly>),
    Sub(Box<Poly>, Box<Poly>),
    Mul(Box<Poly>, Box<Poly>),
    Pow(Box<Poly>, u32),
    Neg(Box<Poly>),
}

fn poly() -> impl Strategy<Value = Poly> {
    let leaf =
        prop_oneof![2 => tree(Domain::Positive, 2, 6).prop_map(Poly::Coef), 2 => Just(Poly::S)];
    leaf.prop_recursive(4, 16, 2, |inner| {
        prop_oneof![
            3 => (inner.clone(), inner.clone()).prop_map(|(a, b)| Poly::Add(Box::new(a), Box::new(b))),
            2 => (inner.clone(), inner.clone()).prop_map(|(a, b)| Poly::Sub(Box::new(a), Box::new(b))),
            3 => (inner.clone(), inner.clone()).prop_map(|(a, b)| Poly::Mul(Box::new(a), Box::new(b))),
            2 => (inner.clone(), 0u32..=3).prop_map(|(a, n)| Poly::Pow(Box::new(a), n)),
            1 => inner.prop_map(|a| Poly::Neg(Box::new(a))),
        ]
    })
}

fn poly_degree(p: &Poly) -> u32 {
    match p {
        Poly::Coef(_) => 0,
        Poly::S => 1,
        Poly::Add(a, b) | Poly::Sub(a, b) => poly_degree(a).max(poly_degree(b)),
        Poly::Mul(a, b) => poly_degree(a) + poly_degree(b),
        Poly::Pow(a, n) => poly_degree(a) * n,
        Poly::Neg(a) => poly_degree(a),
    }
}

fn poly_build(p: &Poly, vars: &Vars, s: Symbol) -> Expr {
    match p {
        Poly::Coef(t) => build(t, vars),
        Poly::S => s.expr(),
        Poly::Add(a, b) => poly_build(a, vars, s) + poly_build(b, vars, s),
        Poly::Sub(a, b) => poly_build(a, vars, s) - poly_build(b, vars, s),
        Poly::Mul(a, b) => poly_build(a, vars, s) * poly_build(b, vars, s),
        Poly::Pow(a, n) => poly_build(a, vars, s).powi(*n as i64),
        Poly::Neg(a) => -poly_build(a, vars, s),
    }
}

fn poly_naive(p: &Poly, x: &[f64; NVARS], s: f64) -> Option<f64> {
    Some(match p {
        Poly::Coef(t) => naive(t, x)?.v,
        Poly::S => s,
        Poly::Add(a, b) => poly_naive(a, x, s)? + poly_naive(b, x, s)?,
        Poly::Sub(a, b) => poly_naive(a, x, s)? - poly_naive(b, x, s)?,
        Poly::Mul(a, b) => poly_naive(a, x, s)? * poly_naive(b, x, s)?,
        Poly::Pow(a, n) => poly_naive(a, x, s)?.powi(*n as i32),
        Poly::Neg(a) => -poly_naive(a, x, s)?,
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
    #![proptest_config(config(1000))]

    /// Canonical simplification preserves value, with every variable in [0.5, 2].
    #[test]
    fn simplification_preserves_value(t in tree(Domain::Positive, 5, 28), points in proptest::collection::vec(positive_point(), 4)) {
        check_value(&t, &points)?;
    }

    /// The same with variables of either sign, and no sqrt or ln.
    #[test]
    fn simplification_preserves_value_signed(t in tree(Domain::Signed, 5, 28), points in proptest::collection::vec(signed_point(), 4)) {
        check_value(&t, &points)?;
    }

    /// `partial` agrees with a central finite difference, for each variable in turn.
    #[test]
    fn partial_matches_finite_difference(t in tree(Domain::Positive, 4, 20), p in positive_point(), k in 0..NVARS) {
        let vars = Vars::new();
        let e = build(&t, &vars);
        let d = partial(e, vars.syms[k]);
        assert_canonical(d)?;
        let h = 1e-5 * p[k].abs().max(1.0);
        let fd = derivative_fd(|dx| { let mut q = p; q[k] += dx; naive(&t, &q) }, h);
        let Some(fd) = fd else { return Err(TestCaseError::reject("outside the domain")) };
        check_derivative(d, &vars.env(&p, [0.0, 0.0]), fd, &format!("d/d{} of {}", k, e))?;
    }

    /// `time_derivative` agrees with a finite difference along the path q(t) = q0 + v t + w t^2 / 2
    /// (and likewise r), with q' = v + w t and time advancing.
    #[test]
    fn time_derivative_matches_finite_difference(t in tree(Domain::Positive, 4, 20), p in positive_point(), w in proptest::array::uniform2(-2.0f64..2.0)) {
        let vars = Vars::new();
        let e = build(&t, &vars);
        let d = time_derivative(e).expect("no inputs or accelerations in the tree");
        assert_canonical(d)?;
        let at = |tau: f64| {
            let mut q = p;
            q[1] = p[1] + p[3] * tau + w[0] * tau * tau / 2.0;
            q[2] = p[2] + p[4] * tau + w[1] * tau * tau / 2.0;
            q[3] = p[3] + w[0] * tau;
            q[4] = p[4] + w[1] * tau;
            q[5] = p[5] + tau;
            naive(&t, &q)
        };
        let Some(fd) = derivative_fd(at, 1e-5) else { return Err(TestCaseError::reject("outside the domain")) };
        check_derivative(d, &vars.env(&p, w), fd, &format!("d/dt of {e}"))?;
    }

    /// Commuting and reassociating operands, and writing integer powers as repeated products,
    /// gives the identical handle and text.
    #[test]
    fn build_order_is_irrelevant(t in tree(Domain::Positive, 5, 28), seed in any::<u64>()) {
        check_build_order(&t, seed)?;
    }

    /// The same for trees with repeated subtrees, which is where like terms and like powers meet.
    #[test]
    fn build_order_is_irrelevant_with_repeats(t in tree_with_repeats(Domain::Positive), seed in any::<u64>()) {
        check_build_order(&t, seed)?;
    }

    /// Simplification preserves value on trees with repeated subtrees.
    #[test]
    fn simplification_preserves_value_with_repeats(t in tree_with_repeats(Domain::Positive), points in proptest::collection::vec(positive_point(), 4)) {
        check_value(&t, &points)?;
    }


    /// `expand` preserves value, is idempotent and keeps the canonical form.
    #[test]
    fn expand_preserves_value(t in tree(Domain::Positive, 4, 20), p in positive_point()) {
        let vars = Vars::new();
        let e = build(&t, &vars);
        let x = expand(e);
        assert_canonical(x)?;
        prop_assert_eq!(expand(x), x, "expand is not idempotent on {}", x);
        let env = vars.env(&p, [0.0, 0.0]);
        let (Some(a), Some(b)) = (engine_approx(e, &env), engine_approx(x, &env)) else {
            return Err(TestCaseError::reject("outside the domain"));
        };
        if naive(&t, &p).is_none() {
            return Err(TestCaseError::reject("outside the domain"));
        }
        let tol = 1e-9 * a.v.abs() + 1e4 * (a.err + b.err) + 1e-12;
        prop_assert!((a.v - b.v).abs() <= tol, "expand({}) = {}: {} vs {}", e, x, a.v, b.v);
    }

    /// `polynomial_coefficients` reproduces the polynomial, and `integrate_polynomial` agrees with
    /// Gauss-Legendre quadrature between expression bounds.
    #[test]
    fn polynomial_integration_matches_quadrature(
        poly in poly(),
        lower in tree(Domain::Positive, 1, 3),
        upper in tree(Domain::Positive, 1, 3),
        p in positive_point(),
        s0 in -2.0f64..2.0,
    ) {
        prop_assume!(poly_degree(&poly) <= 24);
        let vars = Vars::new();
        let s = Symbol::free("s");
        let e = poly_build(&poly, &vars, s);
        let coefficients = polynomial_coefficients(e, s).expect("a polynomial in s");
        for c in &coefficients {
            prop_assert!(!depends_on(*c, s), "coefficient {} of {} holds s", c, e);
            assert_canonical(*c)?;
        }
        let mut env = vars.env(&p, [0.0, 0.0]);
        // At s0: the coefficients reproduce the polynomial.
        env.insert(s, s0);
        let Some(direct) = poly_naive(&poly, &p, s0) else { return Err(TestCaseError::reject("coefficient undefined")) };
        let mut horner = 0.0;
        let mut scale = 0.0;
        for c in coefficients.iter().rev() {
            let Some(cv) = engine_approx(*c, &env) else { return Err(TestCaseError::reject("coefficient undefined")) };
            horner = horner * s0 + cv.v;
            scale = scale * s0.abs() + cv.v.abs() + cv.err / U;
        }
        prop_assert!((horner - direct).abs() <= 1e-9 * (1.0 + scale), "coefficients of {}: {} vs {}", e, horner, direct);
        // The integral.
        let (Some(lo), Some(hi)) = (naive(&lower, &p), naive(&upper, &p)) else {
            return Err(TestCaseError::reject("bound undefined"))
        };
        let integral = integrate_polynomial(&[e], s, build(&lower, &vars), build(&upper, &vars)).expect("a polynomial");
        prop_assert!(!depends_on(integral, s));
        let (mid, half) = ((hi.v + lo.v) / 2.0, (hi.v - lo.v) / 2.0);
        let mut quad = 0.0;
        let mut magnitude = 0.0;
        for (x, w) in gauss_legendre(16) {
            let Some(f) = poly_naive(&poly, &p, mid + half * x) else { return Err(TestCaseError::reject("undefined")) };
            quad += w * half * f;
            magnitude += (w * half * f).abs();
        }
        let Some(got) = engine_approx(integral, &env) else { return Err(TestCaseError::reject("undefined")) };
        let tol = 1e-8 * (quad.abs() + magnitude) + 1e4 * got.err + 1e-10;
        prop_assert!((got.v - quad).abs() <= tol, "integral of {} from {} to {} = {}: {} vs quadrature {}", e, lo.v, hi.v, integral, got.v, quad);
    }

    /// Simultaneous substitution agrees with evaluation at the substituted values.
    #[test]
    fn substitute_matches_evaluation(
        t in tree(Domain::Positive, 4, 20),
        replacements in proptest::collection::vec((0..NVARS, tree(Domain::Positive, 2, 6)), 1..4),
        p in positive_point(),
    ) {
        let vars = Vars::new();
        let e = build(&t, &vars);
        let mut map = FxHashMap::default();
        let mut q = p;
        for (k, r) in &replacements {
            if map.contains_key(&vars.syms[*k]) {
                continue;
            }
            let Some(v) = naive(r, &p) else { return Err(TestCaseError::reject("replacement undefined")) };
            map.insert(vars.syms[*k], build(r, &vars));
            q[*k] = v.v;
        }
        let Some(want) = naive(&t, &q) else { return Err(TestCaseError::reject("outside the domain")) };
        let x = substitute(e, &map);
        assert_canonical(x)?;
        let env = vars.env(&p, [0.0, 0.0]);
        let got = eval_at(x, &env);
        let got_err = engine_approx(x, &env).map_or(f64::INFINITY, |a| a.err);
        prop_assert!(close(got, &want, got_err), "{} under {:?} = {}: {} vs {:?}", e, map, x, got, want);
    }
}

/// Everything the threads print for a list of trees: the expression, a partial and a total time
/// derivative, the expansion, and their DAG size.
fn derived_texts(trees: &[Tree], order: &[usize], seed: Option<u64>) -> Vec<String> {
    let vars = Vars::new();
    let mut rng = Rng(seed.unwrap_or(1));
    let mut out = vec![String::new(); trees.len()];
    for &i in order {
        let e = match seed {
            Some(_) => build_shuffled(&trees[i], &vars, &mut rng),
            None => build(&trees[i], &vars),
        };
        let dq = partial(e, vars.syms[1]);
        let dt = time_derivative(e).expect("no inputs");
        let x = expand(e);
        out[i] = format!("{e} | {dq} | {dt} | {x} | {}", dag_size(&[e, dq, dt, x]));
    }
    out
}

proptest! {
    #![proptest_config(config(1000))]

    /// A fresh thread building the same expressions in another order (and with operands
    /// shuffled) prints the same text: the output never depends on arena positions.
    #[test]
    fn deterministic_across_threads(trees in proptest::collection::vec(tree(Domain::Positive, 3, 12), 1..5), seed in any::<u64>()) {
        let order: Vec<usize> = (0..trees.len()).collect();
        let here = derived_texts(&trees, &order, None);
        let shared = trees.clone();
        let there = std::thread::spawn(move || {
            let reversed: Vec<usize> = (0..shared.len()).rev().collect();
            derived_texts(&shared, &reversed, Some(seed))
        })
        .join()
        .expect("the thread does not panic");
        prop_assert_eq!(here, there);
    }
}

/// Trees with extreme constants and exponents, for the no-panic property.
fn wild_tree() -> impl Strategy<Value = Tree> {
    let num = prop_oneof![
        (
            any::<i64>(),
            any::<i64>().prop_filter("nonzero", |q| *q != 0)
        )
            .prop_map(|(p, q)| Tree::Num(p, q)),
        (
            prop_oneof![
                Just(i64::MIN),
                Just(i64::MAX),
                Just(0),
                Just(-1),
                Just(1),
                Just(2),
                Just(-2)
            ],
            prop_oneof![
                Just(1i64),
                Just(-1),
                Just(i64::MIN),
                Just(i64::MAX),
                Just(3)
            ]
        )
            .prop_map(|(p, q)| Tree::Num(p, q)),
    ];
    let leaf = prop_oneof![2 => num, 2 => (0..NVARS).prop_map(Tree::Var)];
    leaf.prop_recursive(4, 16, 2, |inner| {
        let b = |t: Tree| Box::new(t);
        prop_oneof![
            3 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| Tree::Add(b(x), b(y))),
            2 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| Tree::Sub(b(x), b(y))),
            3 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| Tree::Mul(b(x), b(y))),
            2 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| Tree::Div(b(x), b(y))),
            3 => (inner.clone(), -300i32..=300).prop_map(move |(x, n)| Tree::Pow(b(x), n)),
            1 => inner.clone().prop_map(move |x| Tree::Neg(b(x))),
            1 => inner.clone().prop_map(move |x| Tree::Sqrt(b(x))),
            1 => (inner.clone(), any::<i64>(), any::<i64>().prop_filter("nonzero", |q| *q != 0))
                .prop_map(move |(x, p, q)| Tree::Root(b(x), p, q)),
            1 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| Tree::PowT(b(x), b(y))),
            1 => inner.clone().prop_map(move |x| Tree::Sin(b(x))),
            1 => inner.clone().prop_map(move |x| Tree::Cos(b(x))),
            1 => inner.clone().prop_map(move |x| Tree::Tan(b(x))),
            1 => inner.clone().prop_map(move |x| Tree::Exp(b(x))),
            1 => inner.clone().prop_map(move |x| Tree::Ln(b(x))),
            1 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| Tree::Atan2(b(x), b(y))),
        ]
    })
}

proptest! {
    #![proptest_config(config(1000))]

    /// Nothing that can be built through the public API panics: extreme constants, huge
    /// exponents, division by zero; printing, differentiation, substitution and evaluation.
    #[test]
    fn never_panics(t in wild_tree(), seed in any::<u64>(), p in signed_point()) {
        let vars = Vars::new();
        let e = build(&t, &vars);
        let f = build_shuffled(&t, &vars, &mut Rng(seed));
        let _ = (e.to_string(), f.to_string());
        let d = partial(e, vars.syms[1]);
        let dt = time_derivative(e).expect("no inputs");
        let _ = (d.to_string(), dt.to_string());
        let env = vars.env(&p, [0.5, -0.5]);
        let _ = (eval_at(e, &env), eval_at(d, &env), eval_at(dt, &env));
        let mut map = FxHashMap::default();
        map.insert(vars.syms[1], vars.syms[2].expr() * 2);
        let _ = substitute(e, &map).to_string();
        let _ = polynomial_coefficients(e, vars.syms[0]);
        let _ = rewrite(e, &mut |_| None);
    }
}
