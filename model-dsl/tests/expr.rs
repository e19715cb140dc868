//! The expression syntax: precedence, associativity, literals, functions.

use model_dsl::{Scope, parse_expr};
use symbolic::{Expr, Rational, Symbol, atan2};

fn scope() -> Scope {
    let mut s = Scope::new();
    for p in ["a", "b", "c", "m", "L"] {
        s.insert_symbol(Symbol::parameter(p));
    }
    s.insert_symbol(Symbol::coordinate("x"));
    s.insert_symbol(Symbol::input("F"));
    s
}

fn p(text: &str) -> Expr {
    parse_expr(text, &scope()).unwrap_or_else(|e| panic!("{e}"))
}

fn sym(n: &str) -> Expr {
    Symbol::parameter(n).expr()
}

#[test]
fn precedence_and_associativity() {
    let (a, b, c) = (sym("a"), sym("b"), sym("c"));
    assert_eq!(p("a + b * c"), a + b * c);
    assert_eq!(p("(a + b) * c"), (a + b) * c);
    assert_eq!(p("a - b - c"), (a - b) - c);
    assert_eq!(p("a / b / c"), (a / b) / c);
    assert_eq!(p("a / b * c"), (a / b) * c);
    assert_eq!(p("-a^2"), -(a.powi(2)));
    assert_eq!(p("(-a)^2"), a.powi(2));
    assert_eq!(p("a^b^c"), a.pow(b.pow(c)));
    assert_eq!(p("a^-1"), a.powi(-1));
    assert_eq!(p("a^-b^2"), a.pow(-(b.powi(2))));
    assert_eq!(p("2^3^2"), Expr::from(512));
    assert_eq!(p("a * -b"), -(a * b));
    assert_eq!(p("a - -b"), a + b);
    assert_eq!(p("- - a"), a);
    assert_eq!(p("a^2 * b"), a.powi(2) * b);
    assert_eq!(p("a * b^2"), a * b.powi(2));
}

#[test]
fn literals_are_exact() {
    let r = |s: &str| Expr::from(Rational::from_decimal_str(s).unwrap());
    assert_eq!(p("0.35"), r("0.35"));
    assert_eq!(p("1e-3"), r("0.001"));
    assert_eq!(p("9.8"), Expr::from(Rational::new(49, 5).unwrap()));
    assert_eq!(p("1_000"), Expr::from(1000));
    assert_eq!(p("2.0"), Expr::from(2));
    assert_eq!(p("2f64"), Expr::from(2));
    assert_eq!(p("0x10"), Expr::from(16));
    assert_eq!(p("3/2"), Expr::from(Rational::new(3, 2).unwrap()));
    assert_eq!(
        p("170141183460469231731687303715884105727"),
        Expr::from(Rational::int(i128::MAX))
    );
}

#[test]
fn functions_and_derivatives() {
    let (a, b) = (sym("a"), sym("b"));
    let x = Symbol::coordinate("x");
    assert_eq!(p("sin(a) + cos(a) * tan(b)"), a.sin() + a.cos() * b.tan());
    assert_eq!(p("exp(ln(a))"), a);
    assert_eq!(p("sqrt(a)"), a.sqrt());
    assert_eq!(p("atan2(a, b)"), atan2(a, b));
    assert_eq!(p("der(x)"), x.derivative().unwrap().expr());
    assert_eq!(
        p("der(der(x))"),
        x.derivative().unwrap().derivative().unwrap().expr()
    );
    assert_eq!(p("der(x^2)"), 2 * x.expr() * x.derivative().unwrap().expr());
    assert_eq!(p("t"), Symbol::time().expr());
    assert_eq!(p("der(sin(t))"), Symbol::time().expr().cos());
}

#[test]
fn errors_in_expressions() {
    let s = scope();
    let err = |t: &str| parse_expr(t, &s).unwrap_err();
    assert!(err("a +").message.contains("expected an expression"));
    assert!(err("a b").message.contains("found `b`"));
    assert!(err("der(m)").message.contains("parameter"));
    assert!(err("der(F)").message.contains("input"));
    assert!(err("der(der(der(x)))").message.contains("acceleration"));
    assert!(err("der(2)").message.contains("does not change in time"));
    assert!(err("log(a)").message.contains("did you mean `ln`"));
    assert!(err("sin(a, b)").message.contains("takes 1 argument"));
    assert!(err("atan2(a)").message.contains("takes 2 arguments"));
    assert!(
        err("a(b)")
            .message
            .contains("`a` is a parameter, not a function")
    );
    assert!(err("sin").message.contains("is a function"));
    assert!(err("a ** 2").message.contains("`^`"));
    assert!(err("1e999").message.contains("bad number"));
    assert!(err("3m").message.contains("bad number"));
    assert!(err("\"a\"").message.contains("string"));
    assert!(err("(a").message.contains("never closed"));
    assert!(err("a)").message.contains("closes nothing"));
    assert!(err("a \u{2212} b").message.contains("minus"));
    assert!(err("A").message.contains("did you mean `a`"));
    assert!(err(&"(".repeat(500)).message.contains("never closed"));
    // A hundred levels of parentheses are fine (far more than any model needs); hostile depth is
    // refused rather than overflowing the stack.
    let fine = format!("{}a{}", "(".repeat(99), ")".repeat(99));
    assert_eq!(parse_expr(&fine, &s).unwrap(), sym("a"));
    let fine = format!("{}a", "-".repeat(240));
    assert_eq!(parse_expr(&fine, &s).unwrap(), sym("a"));
    let deep = format!("{}a{}", "(".repeat(400), ")".repeat(400));
    assert!(err(&deep).message.contains("nested too deeply"));
    let deep = format!("{}a", "-".repeat(600));
    assert!(err(&deep).message.contains("nested too deeply"));
}

#[test]
fn a_models_scope_knows_its_names() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/spherical_pendulum.model"
    );
    let model = model_dsl::load_model(path).unwrap();
    let scope = model_dsl::Scope::of_model(&model);
    let v = parse_expr("m * g * h", &scope).unwrap();
    assert_eq!(v, model.energies().unwrap().1);
    assert_eq!(
        parse_expr("Fx + v_X", &scope).unwrap(),
        Symbol::input("Fx") + Symbol::disturbance("v_X")
    );
}
