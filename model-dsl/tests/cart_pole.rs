//! The cart-pole model: a point mass and a line body in 2-D, angles in positions.

mod common;

use common::{Rng, Values, load, rel_err};
use model_dsl::{Body, Energy};

#[test]
fn parses_with_the_stated_structure() {
    let model = load("cart_pole");
    let coords: Vec<&str> = model.coords.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(coords, ["x", "theta"]);
    let params: Vec<(&str, f64)> = model
        .params
        .iter()
        .map(|p| (p.name.as_str(), p.default.to_f64()))
        .collect();
    assert_eq!(
        params,
        [
            ("M", 1.0),
            ("m", 0.1),
            ("l", 0.5),
            ("g", 9.81),
            ("bx", 0.1),
            ("btheta", 0.01)
        ]
    );
    assert_eq!(model.inputs.len(), 1);
    assert_eq!(
        (model.inputs[0].name.as_str(), model.inputs[0].coordinate),
        ("F", Some(0))
    );
    assert_eq!(model.outputs, [0]);
    assert_eq!(
        model
            .disturbances
            .iter()
            .map(|d| d.coordinate)
            .collect::<Vec<_>>(),
        [0, 1]
    );
    assert_eq!(
        model.rayleigh.map(|r| r.to_string()).as_deref(),
        Some("btheta * der(theta)^2 / 2 + bx * der(x)^2 / 2")
    );
    let Energy::Bodies {
        bodies, gravity, ..
    } = &model.energy
    else {
        panic!("form (b) expected")
    };
    assert!(matches!(&bodies[0], Body::Point { name, .. } if name == "cart"));
    assert!(matches!(&bodies[1], Body::Line { name, .. } if name == "rod"));
    assert_eq!(
        gravity.iter().map(ToString::to_string).collect::<Vec<_>>(),
        ["0", "-g"]
    );
}

#[test]
fn energies_match_the_textbook_formulas() {
    let model = load("cart_pole");
    let (t, v) = model.energies().unwrap();
    let mut rng = Rng::new(7);
    for k in 0..300 {
        let mut vals = Values::defaults(&model);
        if k % 2 == 1 {
            vals.param("M", rng.uniform(0.1, 5.0));
            vals.param("m", rng.uniform(0.01, 2.0));
            vals.param("l", rng.uniform(0.05, 2.0));
            vals.param("g", rng.uniform(1.0, 25.0));
        }
        let (x, th) = (
            rng.uniform(-3.0, 3.0),
            rng.uniform(-std::f64::consts::PI, std::f64::consts::PI),
        );
        let (xd, thd) = (rng.uniform(-3.0, 3.0), rng.uniform(-5.0, 5.0));
        vals.coord("x", x, xd);
        vals.coord("theta", th, thd);
        let [t_ours, v_ours] = vals.eval(&[t, v])[..] else {
            unreachable!()
        };
        let (cm, m, l, g) = (
            vals.get_param("M"),
            vals.get_param("m"),
            vals.get_param("l"),
            vals.get_param("g"),
        );
        // The rod's inertia about the hinge is m (2 l)^2 / 3; its centre is at distance l.
        let t_hand = 0.5 * (cm + m) * xd * xd
            + m * l * xd * thd * th.cos()
            + 0.5 * (4.0 / 3.0) * m * l * l * thd * thd;
        let v_hand = m * g * l * th.cos();
        assert!(rel_err(t_ours, t_hand) <= 1e-12, "T: {t_ours} vs {t_hand}");
        // V changes sign; compare on the scale of its amplitude m g l.
        assert!(
            (v_ours - v_hand).abs() <= 1e-12 * m * g * l,
            "V: {v_ours} vs {v_hand}"
        );
    }
}
