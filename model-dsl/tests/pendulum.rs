//! The spherical pendulum of Section 3.1: the energies derived from the beam (form (b)) against
//! the paper's eq. (15) and (16), and against the same model written in form (a).

mod common;

use common::{Rng, Values, load, rel_err};
use model_dsl::{Energy, Model};
use symbolic::{Expr, Node, Symbol, expand, product, sum};

/// T of eq. (15), `1/2 q'^T D(q) q'`, with D(q) typed in from the paper and evaluated in plain
/// f64 arithmetic, independent of the symbolic engine.
fn paper_kinetic(m: f64, l: f64, q: [f64; 4], qd: [f64; 4]) -> f64 {
    let [_, _, x_big, y_big] = q;
    let h2 = l * l - x_big * x_big - y_big * y_big;
    let k = 4.0 * m / 3.0;
    let d = [
        [m, 0.0, m, 0.0],
        [0.0, m, 0.0, m],
        [
            m,
            0.0,
            k * (l * l - y_big * y_big) / h2,
            k * x_big * y_big / h2,
        ],
        [
            0.0,
            m,
            k * x_big * y_big / h2,
            k * (l * l - x_big * x_big) / h2,
        ],
    ];
    let mut t = 0.0;
    for i in 0..4 {
        for j in 0..4 {
            t += qd[i] * d[i][j] * qd[j];
        }
    }
    0.5 * t
}

/// V of eq. (16), `m g (sqrt(L^2 - X^2 - Y^2) - L)`.
fn paper_potential(m: f64, l: f64, g: f64, q: [f64; 4]) -> f64 {
    m * g * ((l * l - q[2] * q[2] - q[3] * q[3]).sqrt() - l)
}

const NAMES: [&str; 4] = ["x", "y", "X", "Y"];

/// A random state with (X, Y) in U, at most 95 % of the way to its boundary (D(q) blows up as
/// 1/h^2 there, and the comparison would measure conditioning rather than the derivation).
fn random_state(rng: &mut Rng, l: f64) -> ([f64; 4], [f64; 4]) {
    let r = 0.95 * l * rng.uniform(0.0, 1.0).sqrt();
    let phi = rng.uniform(0.0, std::f64::consts::TAU);
    let q = [
        rng.uniform(-2.0, 2.0),
        rng.uniform(-2.0, 2.0),
        r * phi.cos(),
        r * phi.sin(),
    ];
    let qd = [
        rng.uniform(-2.0, 2.0),
        rng.uniform(-2.0, 2.0),
        rng.uniform(-1.0, 1.0),
        rng.uniform(-1.0, 1.0),
    ];
    (q, qd)
}

fn values(model: &Model, rng: &mut Rng, vary_params: bool) -> (Values, [f64; 4], [f64; 4]) {
    let mut v = Values::defaults(model);
    if vary_params {
        v.param("m", rng.uniform(0.05, 3.0));
        v.param("L", rng.uniform(0.05, 2.0));
        v.param("g", rng.uniform(1.0, 25.0));
    }
    let (q, qd) = random_state(rng, v.get_param("L"));
    for i in 0..4 {
        v.coord(NAMES[i], q[i], qd[i]);
    }
    (v, q, qd)
}

#[test]
fn the_model_file_matches_table_1() {
    let model = load("spherical_pendulum");
    let defaults: Vec<(&str, String, &str)> = model
        .params
        .iter()
        .map(|p| (p.name.as_str(), p.default.to_string(), p.unit.as_str()))
        .collect();
    assert_eq!(
        defaults,
        [
            ("m", "7/20".to_string(), "kg"),
            ("L", "3/10".to_string(), "m"),
            ("g", "49/5".to_string(), "m / s^2"),
            ("Cx", "1/1000".to_string(), "N s / m"),
            ("Cy", "1/1000".to_string(), "N s / m"),
            ("CX", "1/1000".to_string(), "N s / m"),
            ("CY", "1/1000".to_string(), "N s / m"),
        ]
    );
    let coords: Vec<&str> = model.coords.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(coords, NAMES);
    let inputs: Vec<(&str, Option<usize>)> = model
        .inputs
        .iter()
        .map(|i| (i.name.as_str(), i.coordinate))
        .collect();
    assert_eq!(inputs, [("Fx", Some(0)), ("Fy", Some(1))]);
    assert_eq!(model.outputs, [0, 1]);
    let channels: Vec<(String, usize)> = model
        .disturbances
        .iter()
        .map(|d| (d.symbol.name(), d.coordinate))
        .collect();
    assert_eq!(
        channels,
        [
            ("v_x".into(), 0),
            ("v_y".into(), 1),
            ("v_X".into(), 2),
            ("v_Y".into(), 3)
        ]
    );
    assert_eq!(model.definitions.len(), 1);
    assert_eq!(model.definitions[0].0, "h");
    assert_eq!(model.definitions[0].1.to_string(), "sqrt(L^2 - X^2 - Y^2)");
    assert_eq!(model.domain.len(), 1);
    assert_eq!(model.domain[0].to_string(), "sqrt(L^2 - X^2 - Y^2)");
    assert_eq!(
        model.rayleigh.map(|r| r.to_string()).as_deref(),
        Some("CX * der(X)^2 / 2 + CY * der(Y)^2 / 2 + Cx * der(x)^2 / 2 + Cy * der(y)^2 / 2")
    );
    assert!(model.forces.is_empty());
    let Energy::Bodies {
        bodies,
        gravity,
        extra_potential,
    } = &model.energy
    else {
        panic!("form (b) expected");
    };
    assert_eq!(bodies.len(), 1);
    assert_eq!(bodies[0].name(), "beam");
    assert_eq!(
        gravity.iter().map(ToString::to_string).collect::<Vec<_>>(),
        ["0", "0", "-g"]
    );
    assert!(extra_potential.is_none());
    assert!(model.doc.starts_with("Spherical inverted pendulum"));
}

#[test]
fn derived_energies_match_eq_15_and_16() {
    let model = load("spherical_pendulum");
    let (t, v) = model.energies().unwrap();
    let mut rng = Rng::new(15);
    let (mut worst_t, mut worst_v) = (0.0f64, 0.0f64);
    for k in 0..400 {
        let (vals, q, qd) = values(&model, &mut rng, k % 2 == 1);
        let [t_ours, v_ours] = vals.eval(&[t, v])[..] else {
            unreachable!()
        };
        let (m, l, g) = (
            vals.get_param("m"),
            vals.get_param("L"),
            vals.get_param("g"),
        );
        worst_t = worst_t.max(rel_err(t_ours, paper_kinetic(m, l, q, qd)));
        // Our V is m g h, measured from the pivot's height; (16) is m g (h - L), zero upright.
        // They differ by the constant m g L, which no equation of motion sees.
        worst_v = worst_v.max(rel_err(v_ours, paper_potential(m, l, g, q) + m * g * l));
    }
    eprintln!("worst relative error: T {worst_t:e}, V {worst_v:e}");
    assert!(
        worst_t <= 1e-12,
        "kinetic energy: worst relative error {worst_t:e}"
    );
    assert!(
        worst_v <= 1e-12,
        "potential energy: worst relative error {worst_v:e}"
    );
}

/// Multiplies every term of the expanded `e` by `d` and expands again: for a sum of terms over
/// the denominator `d`, the numerator polynomial, which is canonical.
fn numerator(e: Expr, d: Expr) -> Expr {
    let terms: Vec<Expr> = match expand(e).node() {
        Node::Add(ts) => ts.to_vec(),
        _ => vec![expand(e)],
    };
    expand(sum(terms.into_iter().map(|t| product([t, d]))))
}

#[test]
fn forms_a_and_b_give_the_same_energies() {
    let a = load("spherical_pendulum_direct");
    let b = load("spherical_pendulum");
    assert!(matches!(a.energy, Energy::Direct { .. }));
    let (t_a, v_a) = a.energies().unwrap();
    let (t_b, v_b) = b.energies().unwrap();

    // Expansion alone does not make the two kinetic energies one handle: it multiplies out
    // products but never brings terms over a common denominator, so form (b) keeps
    // 2 m X'^2 / 3 + 2 m X^2 X'^2 / (3 h^2) where form (a) has 2 m (L^2 - Y^2) X'^2 / (3 h^2);
    // they agree only through h^2 = L^2 - X^2 - Y^2.
    assert_ne!(expand(t_a), expand(t_b));
    // Every term has h^2 to the power 0 or -1, so multiplying term by term by h^2 leaves
    // polynomials, and those are canonical: the numerators are the same handle.
    let (l, x, y) = (
        Symbol::parameter("L").expr(),
        Symbol::coordinate("X").expr(),
        Symbol::coordinate("Y").expr(),
    );
    let h2 = l.powi(2) - x.powi(2) - y.powi(2);
    assert_eq!(numerator(t_a, h2), numerator(t_b, h2));

    // V: (16) is measured from the upright position, ours from the pivot; the same up to m g L.
    let (m, g) = (Symbol::parameter("m").expr(), Symbol::parameter("g").expr());
    assert_eq!(expand(v_a + m * g * l), expand(v_b));

    // And numerically, at random points.
    let mut rng = Rng::new(16);
    for _ in 0..200 {
        let (vals, _, _) = values(&a, &mut rng, true);
        let [ta, tb, va, vb] = vals.eval(&[t_a, t_b, v_a + m * g * l, v_b])[..] else {
            unreachable!()
        };
        assert!(rel_err(ta, tb) <= 1e-12, "T: {ta} vs {tb}");
        assert!(rel_err(va, vb) <= 1e-12, "V: {va} vs {vb}");
    }

    // Everything else is the same model.
    assert_eq!(a.rayleigh, b.rayleigh);
    assert_eq!(a.domain, b.domain);
    assert_eq!(
        a.definitions.iter().map(|d| d.1).collect::<Vec<_>>(),
        b.definitions.iter().map(|d| d.1).collect::<Vec<_>>()
    );
    assert_eq!(a.outputs, b.outputs);
    assert_eq!(a.q(), b.q());
    assert_eq!(
        a.inputs
            .iter()
            .map(|i| (i.symbol, i.coordinate))
            .collect::<Vec<_>>(),
        b.inputs
            .iter()
            .map(|i| (i.symbol, i.coordinate))
            .collect::<Vec<_>>()
    );
    assert_eq!(
        a.disturbances.iter().map(|d| d.symbol).collect::<Vec<_>>(),
        b.disturbances.iter().map(|d| d.symbol).collect::<Vec<_>>()
    );
}

#[test]
fn the_builder_gives_the_same_model_as_the_file() {
    use model_dsl::ModelBuilder;
    use symbolic::Rational;
    let dec = |s: &str| Rational::from_decimal_str(s).unwrap();
    let mut b = ModelBuilder::new("spherical_pendulum");
    let m = b.param("m", dec("0.35"), "kg", "mass of the beam").unwrap();
    let l = b
        .param("L", dec("0.3"), "m", "half length of the beam")
        .unwrap();
    let g = b
        .param("g", dec("9.8"), "m / s^2", "gravitational acceleration")
        .unwrap();
    let c: Vec<Symbol> = ["Cx", "Cy", "CX", "CY"]
        .iter()
        .map(|n| b.param(n, dec("1e-3"), "N s / m", "").unwrap())
        .collect();
    let q: Vec<Symbol> = NAMES.iter().map(|n| b.coord(n).unwrap()).collect();
    b.input("Fx", "x").unwrap();
    b.input("Fy", "y").unwrap();
    b.output("x").unwrap();
    b.output("y").unwrap();
    let (x, y, xb, yb) = (q[0].expr(), q[1].expr(), q[2].expr(), q[3].expr());
    let h = b
        .define("h", (l.expr().powi(2) - xb.powi(2) - yb.powi(2)).sqrt())
        .unwrap();
    b.domain(h).unwrap();
    let s = Symbol::free("s");
    let position = [x + s * xb / l, y + s * yb / l, s * h / l];
    b.line_body(
        "beam",
        s,
        0.into(),
        2 * l.expr(),
        m / (2 * l.expr()),
        &position,
    )
    .unwrap();
    b.gravity(&[0.into(), 0.into(), -g]).unwrap();
    for (name, c) in NAMES.iter().zip(&c) {
        b.friction(name, c.expr()).unwrap();
    }
    for name in NAMES {
        b.disturbance(name).unwrap();
    }
    let built = b.build().unwrap();
    let parsed = load("spherical_pendulum");
    assert_eq!(built.energies().unwrap(), parsed.energies().unwrap());
    assert_eq!(built.rayleigh, parsed.rayleigh);
}
