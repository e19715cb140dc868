//! The specific identities the engine promises, and regressions for the bugs the property tests
//! found.

use rustc_hash::FxHashMap;
use symbolic::{
    DiffError, Expr, Node, PolyError, Rational, Symbol, eval, eval_many, expand, frac, int, num,
    polynomial_coefficients, product, sqrt, substitute, sum, time_derivative,
};

fn sym(name: &str) -> Expr {
    Symbol::parameter(name).expr()
}

fn half() -> Expr {
    num(Rational::HALF)
}

#[test]
fn four_thirds_stays_exact() {
    let m = sym("m");
    let e: Expr = 4 * m / 3;
    assert_eq!(e.to_string(), "4 * m / 3");
    assert_eq!(e, m * frac(4, 3).unwrap());
    assert_eq!(e, m / 3 * 4);
    match e.node() {
        Node::Mul(fs) => assert_eq!(fs[0].as_num(), Rational::new(4, 3)),
        n => panic!("expected a product, got {n:?}"),
    }
    assert_eq!((e * 3 / 4), m);
}

#[test]
fn square_is_a_product() {
    let x = sym("x");
    assert_eq!(x * x, x.powi(2));
    assert_eq!((x * x).to_string(), "x^2");
    assert_eq!(x * x * x, x.powi(3));
    assert_eq!(x.powi(2) * x.powi(-2), int(1));
    assert_eq!(x / x, int(1));
}

#[test]
fn square_of_square_root() {
    let x = sym("x");
    assert_eq!(x.pow(half()).powi(2), x);
    assert_eq!(sqrt(x) * sqrt(x), x);
    // The converse needs |x|: sqrt(x^2) stays.
    assert_ne!(x.powi(2).sqrt(), x);
    assert_eq!(x.powi(2).sqrt().to_string(), "sqrt(x^2)");
}

#[test]
fn numeric_roots() {
    assert_eq!(sqrt(int(4)), int(2));
    assert_eq!(sqrt(frac(4, 9).unwrap()), frac(2, 3).unwrap());
    assert_eq!(int(2).pow(frac(3, 2).unwrap()), 2 * sqrt(int(2)));
    assert_eq!(int(2).pow(frac(3, 2).unwrap()).to_string(), "2 * sqrt(2)");
    assert_eq!(sqrt(int(8)), 2 * sqrt(int(2)));
    assert_eq!(sqrt(int(2)) * sqrt(int(8)), int(4));
    assert_eq!(int(4).pow(frac(1, 4).unwrap()), sqrt(int(2)));
    assert_eq!(int(27).pow(frac(2, 3).unwrap()), int(9));
    assert_eq!(sqrt(frac(1, 2).unwrap()), sqrt(int(2)) / 2);
    assert_eq!(int(2).pow(frac(-1, 2).unwrap()).to_string(), "sqrt(2) / 2");
}

#[test]
fn odd_and_even_functions() {
    let x = sym("x");
    assert_eq!((-x).sin(), -x.sin());
    assert_eq!((-x).tan(), -x.tan());
    assert_eq!((-x).cos(), x.cos());
    assert_eq!((int(-2) * x).sin().to_string(), "-sin(2 * x)");
    assert_eq!(int(0).sin(), int(0));
    assert_eq!(int(0).cos(), int(1));
}

#[test]
fn exp_and_ln_are_inverse() {
    let x = sym("x");
    assert_eq!(x.ln().exp(), x);
    assert_eq!(x.exp().ln(), x);
    assert_eq!(int(1).ln(), int(0));
    assert_eq!(int(0).exp(), int(1));
}

#[test]
fn like_terms_are_collected() {
    let (x, y) = (sym("x"), sym("y"));
    assert_eq!(2 * x + 3 * x, 5 * x);
    assert_eq!(x + y - x, y);
    assert_eq!(x * y + y * x, 2 * x * y);
    assert_eq!((x + 1) + (x + 1), 2 * x + 2);
    assert_eq!(x - x, int(0));
    assert_eq!(frac(1, 3).unwrap() + frac(1, 6).unwrap(), half());
}

#[test]
// The point is that the engine folds what clippy sees as a constant expression.
#[allow(clippy::erasing_op, clippy::identity_op)]
fn zero_annihilates() {
    let x = sym("x");
    assert_eq!(0 * x, int(0));
    assert_eq!(x * 0, int(0));
    assert_eq!(x.powi(0), int(1));
    assert_eq!(x.powi(1), x);
    assert_eq!(1 * x, x);
    assert_eq!(x + 0, x);
}

#[test]
fn time_derivatives_of_coordinates() {
    let q = Symbol::coordinate("q");
    let qd = q.derivative().unwrap();
    let qdd = qd.derivative().unwrap();
    assert_eq!(time_derivative(q.expr()).unwrap(), qd.expr());
    assert_eq!(time_derivative(qd.expr()).unwrap(), qdd.expr());
    assert_eq!(
        time_derivative(q.expr().sin()).unwrap().to_string(),
        "der(q) * cos(q)"
    );
    assert!(matches!(
        time_derivative(qdd.expr()),
        Err(DiffError::NoTimeDerivative { .. })
    ));
    assert!(time_derivative(Symbol::input("F").expr()).is_err());
    assert_eq!(time_derivative(Symbol::time().expr()).unwrap(), int(1));
    assert_eq!(time_derivative(sym("m")).unwrap(), int(0));
    assert_eq!(qdd.base_coordinate(), Some(q));
    assert_eq!(q.base_coordinate(), Some(q));
    assert_eq!(Symbol::parameter("m").derivative(), None);
}

// Regressions for bugs found by the property tests.

/// Printing asked for a term's coefficient inside a borrow of the arena, and splitting off the
/// coefficient interned a node: a double borrow of the `RefCell`.
#[test]
fn printing_a_negative_product_does_not_panic() {
    let (x, y, z) = (sym("x"), sym("y"), sym("z"));
    assert_eq!((z - 2 * x * y).to_string(), "z - 2 * x * y");
    assert_eq!((int(-2) * x * y).powi(3).to_string(), "-8 * x^3 * y^3");
    assert_eq!(x.pow(-2 * x * y).to_string(), "x^(-2 * x * y)");
}

/// `eval_many` called the caller's closure, and `with_node` the caller's function, while the arena
/// was borrowed: building an expression there panicked.
#[test]
fn callbacks_may_build_expressions() {
    let x = Symbol::parameter("x");
    let e = x.expr() * 2 + 1;
    let v = eval_many(&[e], &|s| {
        let _ = s.expr() * 3;
        Some(2.0)
    })
    .unwrap();
    assert_eq!(v, vec![5.0]);
    let doubled = e.with_node(|n| match n {
        Node::Add(ts) => sum(ts.iter().map(|&t| t * 2)),
        _ => unreachable!(),
    });
    assert_eq!(doubled, 4 * x.expr() + 2);
}

/// `(x^2)^(1/2)` has base `x^2`; squared it became `x^2`, whose base `x` was not collected with
/// the other factors.
#[test]
fn recombined_powers_are_collected_again() {
    let x = sym("x");
    let r = x.powi(2).sqrt();
    assert_eq!(r * r * x.powi(-2), int(1));
    assert_eq!(product([r, x.powi(-2), r]), int(1));
}

/// `M * sqrt(M)` and `sqrt(M)^3` differed when `M` is a product (it flattens) or a power that
/// does not combine: a product base now only carries a proper fractional exponent.
#[test]
fn fractional_powers_of_products_are_canonical() {
    let x = sym("x");
    let m = 2 * x;
    let r = sqrt(m);
    assert_eq!((r * r) * r, r.powi(3));
    assert_eq!(r.powi(3), m.pow(frac(3, 2).unwrap()));
    assert_eq!(r.powi(3).to_string(), "2 * x * sqrt(2 * x)");
    assert_eq!(r.powi(-1) * m, r);
    let s = x.powi(2).sqrt();
    assert_eq!(s.powi(-3), (s * s * s).recip());
    assert_eq!((-1i64 * int(1)).pow(frac(3, 2).unwrap()), -sqrt(int(-1)));
}

/// Division by zero had many forms (`0^-1`, `0^-2`, `0^(-1/2)`) that printed alike.
#[test]
fn division_by_zero_has_one_form() {
    let z = int(0);
    assert_eq!(z.powi(-2), z.recip());
    assert_eq!(sqrt(z).powi(-2), (z * z).recip());
    assert_eq!(z.pow(frac(-1, 2).unwrap()), z.recip());
    assert_eq!(z.recip().to_string(), "1 / 0");
}

/// `(x^A)^2` multiplied the exponent as `2 (a + 1)` while `x^A * x^A` added it as `2 a + 2`.
#[test]
fn scaled_exponents_are_distributed() {
    let (x, a) = (sym("x"), sym("a"));
    let p = x.pow(a + 1);
    assert_eq!(p.powi(2), p * p);
    assert_eq!(p.powi(-2), (p * p).recip());
}

/// `(1/4)^(1/4)` squared is `1/2`, a rational that forgot its base: the cube then depended on
/// the grouping. Numeric radicals now have a normal form.
#[test]
fn numeric_radicals_have_a_normal_form() {
    let r = frac(1, 4).unwrap().pow(frac(1, 4).unwrap());
    assert_eq!(r, sqrt(int(2)) / 2);
    assert_eq!((r * r) * r, r.powi(3));
    assert_eq!(r.powi(-3), ((r * r) * r).recip());
    assert_eq!(
        frac(1, 4).unwrap().pow(frac(-3, 4).unwrap()),
        2 * sqrt(int(2))
    );
}

/// `substitute` re-applied the map to rebuilt nodes, so `{q: sqrt(a), a: 0}` turned `q^2` into
/// `a` and then into `0`.
#[test]
fn substitution_is_simultaneous() {
    let (q, a) = (Symbol::coordinate("q"), Symbol::parameter("a"));
    let mut map = FxHashMap::default();
    map.insert(q, sqrt(a.expr()));
    map.insert(a, int(0));
    assert_eq!(substitute(q.expr().powi(2), &map), a.expr());
    let mut swap = FxHashMap::default();
    swap.insert(q, a.expr());
    swap.insert(a, q.expr());
    assert_eq!(
        substitute(q.expr() - 2 * a.expr(), &swap),
        a.expr() - 2 * q.expr()
    );
}

/// `2 (a - 1) - (a - 1)` collected to the sum `a - 1` with coefficient one, which was then left
/// nested inside the outer sum.
#[test]
fn collected_sums_are_flattened() {
    let a = sym("a");
    let s = a - 1;
    let e: Expr = 2 * s - s - 1;
    assert_eq!(e, a - 2);
    assert_eq!(e.to_string(), "-2 + a");
    assert_eq!(-s + (2 * s - 1), a - 2);
}

/// A huge degree made `polynomial_coefficients` allocate a dense vector of that length.
#[test]
fn huge_degrees_are_an_error() {
    let s = Symbol::free("s");
    let e = s.expr().powi(1_000_000_000_000) + 1;
    assert!(matches!(
        polynomial_coefficients(e, s),
        Err(PolyError::DegreeTooHigh { .. })
    ));
    let e = s.expr().powi(3) * Symbol::parameter("c").expr() + 1;
    assert_eq!(polynomial_coefficients(e, s).unwrap().len(), 4);
}

/// A product can recombine powers into a sum, which `expand` must multiply out in turn.
#[test]
fn expand_multiplies_out_recombined_sums() {
    let s = Symbol::free("s");
    let (y, z) = (sym("y"), sym("z"));
    let r = sqrt(s.expr() + 1);
    // (y r + z r) r: each term times r recombines into a multiple of s + 1.
    let e = product([y * r + z * r, r]);
    let c = polynomial_coefficients(e, s).expect("(y + z) (s + 1) is a polynomial in s");
    assert_eq!(c, vec![y + z, y + z]);
    let x = expand(e);
    assert_eq!(expand(x), x);
}

/// Extreme constants: `|i128::MIN|` overflowed in the gcd, and a coefficient that cannot be
/// negated made `sin` flip signs forever.
#[test]
fn extreme_constants_do_not_panic() {
    let min = num(Rational::new(i128::MIN, 1).unwrap());
    let x = sym("x");
    let _ = (min * x).sin().to_string();
    let _ = (min * x).cos().to_string();
    assert_eq!(int(-2).powi(127), min);
    let _ = (int(-2).powi(127) * int(-1)).to_string();
    let _ = (min / 3 + x).to_string();
    let mut env = FxHashMap::default();
    env.insert(Symbol::parameter("x"), 1.0);
    assert!(eval(min * x, &env).unwrap() < 0.0);
}

#[test]
fn the_arena_knows_whether_it_holds_a_sine_or_cosine_of_a_sum() {
    // Each test has a thread, and each thread its arena.
    std::thread::spawn(|| {
        let [a, b] = ["a", "b"].map(|n| symbolic::Symbol::coordinate(n).expr());
        let _ = (
            a.sin() * b.cos() + (a * b).sin() + (a + b).exp(),
            (a * a).cos(),
        );
        assert!(!symbolic::trig_of_sums());
        let _ = (a + b).cos();
        assert!(symbolic::trig_of_sums());
    })
    .join()
    .expect("the test's thread");
}
