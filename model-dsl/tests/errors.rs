//! Every kind of mistake in a model file is reported at its line and column, with a message that
//! says what is wrong.

use model_dsl::{ModelError, parse_model};

/// A small valid model; the tests below break it in one place each.
const BASE: &str = "\
/// A pendulum on a cart.
model cart_pole {
    params {
        M: 1 [kg] \"cart mass\",
        m: 0.1 [kg] \"rod mass\",
        l: 0.5 [m] \"half length\",
        g: 9.81 [m / s^2] \"gravity\",
    }
    coords { x, theta }
    inputs { F -> x }
    outputs { x }
    point cart { mass M; at [x, 0]; }
    body rod {
        line s in 0 .. 2 * l, density m / (2 * l);
        at [x + s * sin(theta), s * cos(theta)];
    }
    gravity [0, -g];
    friction { x: 0.1, theta: 0.01 }
    disturbances { x, theta }
}
";

fn error_of(text: &str) -> ModelError {
    match parse_model(text, "cart_pole.model") {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e,
    }
}

/// `from` replaced by `to` in BASE must fail at (line, column), on `text`, saying `message`.
#[track_caller]
fn check(from: &str, to: &str, line: usize, column: usize, text: &str, message: &str) {
    assert!(BASE.contains(from), "BASE has no `{from}`");
    let e = error_of(&BASE.replacen(from, to, 1));
    let loc = e
        .location
        .as_ref()
        .unwrap_or_else(|| panic!("no location: {e}"));
    assert!(
        e.message.contains(message),
        "message `{}` lacks `{message}`",
        e.message
    );
    assert_eq!((loc.line, loc.column), (line, column), "{e}");
    assert_eq!(loc.text, text, "{e}");
    assert_eq!(loc.file, "cart_pole.model");
}

#[test]
fn the_base_model_is_valid() {
    parse_model(BASE, "cart_pole.model").unwrap();
}

#[test]
fn unknown_name_with_a_suggestion() {
    check(
        "s * cos(theta)]",
        "s * cos(thetta)]",
        15,
        41,
        "thetta",
        "unknown name `thetta`; did you mean `theta`?",
    );
}

#[test]
fn unknown_name_without_a_suggestion() {
    check("mass M;", "mass Q;", 12, 23, "Q", "unknown name `Q`");
    let e = error_of(&BASE.replacen("mass M;", "mass Q;", 1));
    assert!(!e.message.contains("did you mean"), "{e}");
}

#[test]
fn duplicate_name() {
    check(
        "coords { x, theta }",
        "coords { x, theta, l }",
        9,
        24,
        "l",
        "`l` is already declared as a parameter (on line 6)",
    );
}

#[test]
fn parameter_differentiated() {
    check(
        "density m / (2 * l)",
        "density der(m) / (2 * l)",
        14,
        39,
        "der(m)",
        "cannot take `der(m)`: it is a parameter",
    );
}

#[test]
fn input_on_no_coordinate() {
    check(
        "inputs { F -> x }",
        "inputs { F }",
        10,
        14,
        "F",
        "input `F` acts on nothing: name the coordinate it drives (`F -> x`), or use it in `forces { }`",
    );
}

#[test]
fn input_on_an_unknown_coordinate() {
    check(
        "inputs { F -> x }",
        "inputs { F -> y }",
        10,
        19,
        "y",
        "input `F` must act on a coordinate, but `y` is not a declared coordinate",
    );
}

#[test]
fn output_that_is_not_a_coordinate() {
    check(
        "outputs { x }",
        "outputs { x, g }",
        11,
        18,
        "g",
        "an output must be a coordinate, but `g` is a parameter",
    );
}

#[test]
fn energy_missing() {
    let text = BASE
        .replacen("    point cart { mass M; at [x, 0]; }\n", "", 1)
        .replacen("    body rod {\n        line s in 0 .. 2 * l, density m / (2 * l);\n        at [x + s * sin(theta), s * cos(theta)];\n    }\n", "", 1)
        .replacen("    gravity [0, -g];\n", "", 1);
    let e = error_of(&text);
    assert!(e.message.contains("the model has no energy"), "{e}");
    assert_eq!(e.line_column(), Some((2, 7)), "{e}");
    assert_eq!(e.location.unwrap().text, "cart_pole");
}

#[test]
fn energy_given_twice() {
    check(
        "gravity [0, -g];",
        "gravity [0, -g];\n    kinetic = M * der(x)^2 / 2;",
        18,
        5,
        "kinetic",
        "the energy is given twice",
    );
}

#[test]
fn kinetic_energy_given_twice() {
    let text =
        "model a { coords { x } kinetic = der(x)^2; potential = x^2;\n  kinetic = der(x)^2; }";
    let e = error_of(text);
    assert!(
        e.message.contains("the kinetic energy is given twice"),
        "{e}"
    );
    assert_eq!(e.line_column(), Some((2, 3)));
}

#[test]
fn potential_depending_on_a_velocity() {
    let text =
        "model a {\n  coords { x }\n  kinetic = der(x)^2;\n  potential = x^2 + x * der(x);\n}";
    let e = error_of(text);
    assert!(
        e.message
            .contains("the potential energy depends on the velocity `der(x)`"),
        "{e}"
    );
    assert_eq!(e.line_column(), Some((4, 25)), "{e}");
    assert_eq!(e.location.unwrap().text, "der(x)");
}

#[test]
fn kinetic_energy_depending_on_an_input() {
    let text = "model a {\n  coords { x }\n  inputs { F -> x }\n  kinetic = der(x)^2 * F;\n  potential = 0;\n}";
    let e = error_of(text);
    assert!(
        e.message
            .contains("the kinetic energy depends on the input `F`"),
        "{e}"
    );
    assert_eq!(e.line_column(), Some((4, 24)), "{e}");
}

#[test]
fn unsupported_function() {
    check(
        "s * sin(theta)",
        "s * sinh(theta)",
        15,
        21,
        "sinh",
        "unsupported function `sinh`",
    );
}

#[test]
fn wrong_arity() {
    check(
        "s * sin(theta)",
        "s * sin(theta, x)",
        15,
        21,
        "sin(theta, x)",
        "`sin` takes 1 argument, but 2 were given",
    );
}

#[test]
fn malformed_expression() {
    check(
        "density m / (2 * l)",
        "density m / (2 l)",
        14,
        46,
        "l",
        "expected an operator or `)`, found `l`",
    );
}

#[test]
fn missing_operand() {
    check(
        "at [x, 0]",
        "at [x *, 0]",
        12,
        33,
        ",",
        "expected an expression",
    );
}

#[test]
fn bad_literal() {
    check(
        "m: 0.1 [kg]",
        "m: 0.1kg [kg]",
        5,
        12,
        "0.1kg",
        "bad number `0.1kg`",
    );
}

#[test]
fn default_is_not_a_number() {
    check(
        "l: 0.5 [m]",
        "l: 0.5 * M [m]",
        6,
        12,
        "0.5 * M",
        "the default value of `l` must be a number",
    );
}

#[test]
fn missing_section() {
    let e = error_of(&BASE.replacen("    coords { x, theta }\n", "", 1));
    assert!(e.message.contains("missing section `coords`"), "{e}");
    assert_eq!(e.line_column(), Some((2, 7)));
}

#[test]
fn unknown_section_with_a_suggestion() {
    check(
        "outputs { x }",
        "output { x }",
        11,
        5,
        "output",
        "unknown section `output`",
    );
    let e = error_of(&BASE.replacen("outputs { x }", "output { x }", 1));
    assert!(e.message.contains("did you mean `outputs`?"), "{e}");
}

#[test]
fn gravity_dimension_mismatch() {
    check(
        "gravity [0, -g];",
        "gravity [0, 0, -g];",
        17,
        5,
        "gravity [0, 0, -g]",
        "gravity is 3-dimensional, but the position of body `cart` is 2-dimensional",
    );
}

#[test]
fn body_dimension_mismatch() {
    // The first body sets the dimension; the second one disagrees.
    check(
        "at [x, 0];",
        "at [x, 0, 0];",
        15,
        12,
        "[x + s * sin(theta), s * cos(theta)]",
        "the position of body `rod` is 2-dimensional, but that of body `cart` is 3-dimensional",
    );
}

#[test]
fn gravity_missing() {
    check(
        "    gravity [0, -g];\n",
        "",
        12,
        5,
        "point cart",
        "the bodies need a gravity vector",
    );
}

#[test]
fn position_not_polynomial_in_the_variable() {
    check(
        "at [x + s * sin(theta)",
        "at [x + sin(s * theta)",
        15,
        13,
        "x + sin(s * theta)",
        "must be a polynomial in `s`",
    );
}

#[test]
fn position_depending_on_a_velocity() {
    check(
        "at [x, 0]",
        "at [x + der(theta), 0]",
        12,
        34,
        "der(theta)",
        "depends on the velocity `der(theta)`",
    );
}

#[test]
fn definition_used_before_it_is_defined() {
    check(
        "    gravity [0, -g];\n",
        "    gravity [0, -gg];\n    let gg = g;\n",
        17,
        18,
        "gg",
        "`gg` is used before its definition on line 18",
    );
}

#[test]
fn unclosed_delimiter() {
    check(
        "density m / (2 * l);",
        "density m / (2 * l;",
        14,
        43,
        "(",
        "this `(` is not closed",
    );
}

#[test]
fn friction_on_a_non_coordinate() {
    check(
        "friction { x: 0.1,",
        "friction { F: 0.1,",
        18,
        16,
        "F",
        "friction acts on a coordinate, but `F` is an input",
    );
}

#[test]
fn keyword_as_a_name() {
    check(
        "coords { x, theta }",
        "coords { x, type }",
        9,
        17,
        "type",
        "`type` is a Rust keyword",
    );
}

#[test]
fn acceleration_in_a_force() {
    let text = "model a {\n  coords { x }\n  kinetic = der(x)^2; potential = 0;\n  forces { x: -der(der(x)) }\n}";
    let e = error_of(text);
    assert!(
        e.message
            .contains("the force on `x` depends on the acceleration `der(der(x))`"),
        "{e}"
    );
    assert_eq!(e.line_column(), Some((4, 16)), "{e}");
}

#[test]
fn trailing_garbage() {
    let e = error_of(&format!("{BASE}extra"));
    assert!(e.message.contains("the end of the file"), "{e}");
    assert_eq!(e.line_column(), Some((21, 1)), "{e}");
}

#[test]
fn display_shows_the_line_and_a_caret() {
    let e = error_of(&BASE.replacen("s * cos(theta)]", "s * cos(thetta)]", 1));
    let shown = e.to_string();
    let expected = "\
cart_pole.model:15:41: unknown name `thetta`; did you mean `theta`?
   |
15 |         at [x + s * sin(theta), s * cos(thetta)];
   |                                         ^^^^^^";
    assert_eq!(shown, expected);
}

#[test]
fn coordinates_and_inputs_may_carry_units() {
    let text = BASE.replacen("coords { x, theta }", "coords { x [m], theta [ rad ] }", 1);
    let model = parse_model(&text, "cart_pole.model").unwrap();
    let units: Vec<&str> = model.coords.iter().map(|c| c.unit.as_str()).collect();
    assert_eq!(units, ["m", "rad"]);
    let plain = parse_model(BASE, "cart_pole.model").unwrap();
    assert!(plain.coords.iter().all(|c| c.unit.is_empty()));
    let text = BASE.replacen("inputs { F -> x }", "inputs { F [N] -> x }", 1);
    let model = parse_model(&text, "cart_pole.model").unwrap();
    assert_eq!(model.inputs[0].unit, "N");
    assert_eq!(plain.inputs[0].unit, "");
}

#[test]
fn a_coordinate_followed_by_junk() {
    let e = error_of(&BASE.replacen("coords { x, theta }", "coords { x [m] theta }", 1));
    let loc = e.location.as_ref().expect("located");
    assert_eq!(loc.line, 9, "{e}");
    assert!(e.message.contains("a unit `[...]` or `,`"), "{e}");
}

#[test]
fn an_input_without_a_coordinate_acts_through_the_forces() {
    // A thrust along the rod: no `->`, it enters the generalized forces as written.
    let text = BASE
        .replacen("inputs { F -> x }", "inputs { F [N] }", 1)
        .replacen(
            "friction {",
            "forces { x: sin(theta) * F, theta: l * F }\n    friction {",
            1,
        );
    let model = parse_model(&text, "cart_pole.model").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(model.inputs[0].coordinate, None);
    // Something other than `->` or `,` after the name is still an error, at that token.
    check(
        "inputs { F -> x }",
        "inputs { F = x }",
        10,
        16,
        "=",
        "expected `->` and the coordinate `F` drives, or `,`",
    );
}
