//! The builder's checks, without a model file.

use model_dsl::{Energy, ModelBuilder, ModelError};
use symbolic::{Expr, Rational, Symbol};

fn one() -> Rational {
    Rational::int(1)
}

/// A builder with parameters m, g, coordinates x, y and input F on x.
fn base() -> (ModelBuilder, Expr, Expr, Symbol, Symbol) {
    let mut b = ModelBuilder::new("test");
    let m = b.param("m", one(), "kg", "mass").unwrap();
    let g = b.param("g", one(), "m / s^2", "gravity").unwrap();
    let x = b.coord("x").unwrap();
    let y = b.coord("y").unwrap();
    b.input("F", "x").unwrap();
    (b, m.expr(), g.expr(), x, y)
}

fn vel(s: Symbol) -> Expr {
    s.derivative().unwrap().expr()
}

#[track_caller]
fn assert_message(r: Result<impl std::fmt::Debug, ModelError>, part: &str) {
    match r {
        Ok(v) => panic!("expected an error containing `{part}`, got {v:?}"),
        Err(e) => {
            assert!(e.message.contains(part), "`{}` lacks `{part}`", e.message);
            assert!(e.location.is_none());
            assert_eq!(e.to_string(), e.message);
        }
    }
}

#[test]
fn names() {
    let (mut b, ..) = base();
    assert_message(
        b.param("m", one(), "", ""),
        "`m` is already declared as a parameter",
    );
    assert_message(b.coord("F"), "`F` is already declared as an input");
    assert_message(b.coord("t"), "`t` is time");
    assert_message(b.coord("sin"), "name of a function");
    assert_message(b.coord("fn"), "Rust keyword");
    assert_message(b.coord("2x"), "not a valid name");
    assert_message(b.coord(""), "not a valid name");
    b.define("h", Symbol::coordinate("x").expr()).unwrap();
    assert_message(
        b.define("h", 1.into()),
        "`h` is already declared as a definition",
    );
}

#[test]
fn inputs_outputs_and_targets() {
    let (mut b, m, ..) = base();
    assert_message(
        b.input("G", "z"),
        "input `G` must act on a coordinate, but `z` is not a declared coordinate",
    );
    assert_message(b.input("G", "m"), "but `m` is a parameter");
    assert_message(b.input("G", "x"), "`x` is already driven by input `F`");
    assert_message(
        b.output("F"),
        "an output must be a coordinate, but `F` is an input",
    );
    assert_message(b.output("xx"), "did you mean `x`?");
    b.output("x").unwrap();
    assert_message(b.output("x"), "`x` is already an output");
    assert_message(b.force("q", m), "a generalized force acts on a coordinate");
    b.friction("x", m).unwrap();
    assert_message(b.friction("x", m), "the friction on `x` is given twice");
    b.disturbance("x").unwrap();
    assert_message(b.disturbance("x"), "`x` already has a disturbance channel");
    assert_message(b.named_disturbance("m", "y"), "`m` is already declared");
}

#[test]
fn energy_forms() {
    let (mut b, m, g, x, _) = base();
    assert_message(ModelBuilder::new("e").build(), "no coordinates");
    assert_message(b.clone().build(), "the model has no energy");
    let mut k = b.clone();
    k.kinetic(m * vel(x).powi(2) / 2).unwrap();
    assert_message(k.clone().build(), "the potential energy is missing");
    assert_message(
        k.kinetic(m * vel(x).powi(2)),
        "the kinetic energy is given twice",
    );
    assert_message(
        k.point_body("p", m, &[x.expr()]),
        "the energy is given twice",
    );
    let mut p = b.clone();
    p.potential(m * g * x.expr()).unwrap();
    assert_message(p.clone().build(), "the kinetic energy is missing");
    assert_message(p.potential(0.into()), "the potential energy is given twice");

    b.point_body("p", m, &[x.expr()]).unwrap();
    assert_message(b.kinetic(m * vel(x).powi(2)), "the energy is given twice");
    assert_message(
        b.clone().build(),
        "the bodies need a gravity vector: add `gravity [-g];`",
    );
    assert_message(
        b.gravity(&[0.into(), -g]),
        "gravity is 2-dimensional, but the position of body `p` is 1-dimensional",
    );
    b.gravity(&[-g]).unwrap();
    assert_message(b.gravity(&[-g]), "gravity is given twice");
    assert_message(
        b.point_body("p", m, &[x.expr()]),
        "there is already a body called `p`",
    );
    assert_message(
        b.point_body("q", m, &[x.expr(), 0.into()]),
        "is 2-dimensional, but that of body `p` is 1-dimensional",
    );
    let model = b.build().unwrap();
    assert!(matches!(model.energy, Energy::Bodies { .. }));
    let (t, v) = model.energies().unwrap();
    assert_eq!(t.to_string(), "m * der(x)^2 / 2");
    assert_eq!(v.to_string(), "g * m * x");

    let (mut d, _, g, ..) = base();
    d.kinetic(vel(Symbol::coordinate("x")).powi(2)).unwrap();
    d.potential(0.into()).unwrap();
    d.gravity(&[-g]).unwrap();
    assert_message(d.build(), "gravity acts on bodies, and this model has none");
}

#[test]
fn what_energies_and_positions_may_depend_on() {
    let (mut b, m, _, x, y) = base();
    let f = Symbol::input("F").expr();
    let acc = x.derivative().unwrap().derivative().unwrap().expr();
    assert_message(
        b.kinetic(vel(x).powi(2) * f),
        "the kinetic energy depends on the input `F`",
    );
    assert_message(
        b.kinetic(vel(x) * acc),
        "depends on the acceleration `der(der(x))`",
    );
    let v = b.disturbance("y").unwrap();
    assert_message(
        b.kinetic(vel(y).powi(2) + v.expr()),
        "depends on the disturbance channel `v_y`",
    );
    assert_message(
        b.kinetic(vel(x).powi(2) * Symbol::time().expr()),
        "depends on time `t`",
    );
    assert_message(
        b.potential(vel(x)),
        "the potential energy depends on the velocity `der(x)`",
    );
    assert_message(
        b.kinetic(Symbol::parameter("k").expr() * vel(x).powi(2)),
        "the parameter `k`, which is not declared",
    );
    assert_message(
        b.kinetic(Symbol::coordinate("z").expr()),
        "the coordinate `z`, which is not declared",
    );
    assert_message(
        b.point_body("p", m * x.expr(), &[x.expr()]),
        "the mass of body `p` depends on the coordinate `x`",
    );
    assert_message(
        b.point_body("p", m, &[vel(x)]),
        "the position of body `p` depends on the velocity `der(x)`",
    );
    assert_message(
        b.point_body("p", m, &[x.expr(), 0.into(), 0.into(), 0.into()]),
        "it must have 1, 2 or 3",
    );
    assert_message(
        b.force("x", v.expr()),
        "(disturbance channels enter by themselves)",
    );
    b.force("x", f * Symbol::time().expr().sin() - vel(x))
        .unwrap();
    assert_message(b.force("x", f), "the force on `x` is given twice");
    assert_message(
        b.friction("y", vel(y)),
        "the friction coefficient of `y` depends on the velocity",
    );
    assert_message(b.domain(f), "a domain condition depends on the input `F`");
}

#[test]
fn line_bodies() {
    let (mut b, m, g, x, _) = base();
    let s = Symbol::free("s");
    let l = 2.into();
    assert_message(
        b.line_body("rod", Symbol::parameter("m"), 0.into(), l, m, &[x + s]),
        "must be a free symbol",
    );
    assert_message(
        b.line_body("rod", Symbol::free("m"), 0.into(), l, m, &[x.expr()]),
        "would hide a parameter",
    );
    assert_message(
        b.line_body("rod", s, 0.into(), s.expr(), m, &[x + s]),
        "the upper end of body `rod` depends on its own variable `s`",
    );
    assert_message(
        b.line_body("rod", s, 0.into(), l, m * s.expr().sqrt(), &[x + s]),
        "the density of body `rod` must be a polynomial in `s`",
    );
    assert_message(
        b.line_body("rod", s, 0.into(), l, m, &[x + s.expr().sin()]),
        "must be a polynomial in `s`",
    );
    assert_message(
        b.line_body("rod", s, 0.into(), l, m, &[x + Symbol::free("u")]),
        "uses `u`, which is not defined here",
    );
    b.line_body("rod", s, 0.into(), l, m / 2, &[x + s]).unwrap();
    b.gravity(&[-g]).unwrap();
    let (t, v) = b.build().unwrap().energies().unwrap();
    // A rod of mass m from x to x + 2, falling along its own line.
    assert_eq!(symbolic::expand(t).to_string(), "m * der(x)^2 / 2");
    assert_eq!(symbolic::expand(v).to_string(), "g * m + g * m * x");
}

#[test]
fn time_derivatives() {
    let (b, m, _, x, _) = base();
    assert_eq!(b.der(x.expr()).unwrap(), vel(x));
    assert_eq!(b.der(x.expr().powi(2)).unwrap(), 2 * x.expr() * vel(x));
    assert_message(b.der(m), "cannot take `der(m)`: it is a parameter");
    assert_message(b.der(m * 2), "it does not change in time");
    assert_message(b.der(Symbol::input("F").expr()), "it is an input");
    assert_message(
        b.der(x.derivative().unwrap().derivative().unwrap().expr()),
        "it is an acceleration",
    );
    assert_message(
        b.der(x.expr() * Symbol::input("F")),
        "the time derivative of `F` is not defined",
    );
}
