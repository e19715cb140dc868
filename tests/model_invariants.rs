//! Model-independent checks of every generated model, through the `runtime::MechanicalModel`
//! interface only: Jacobians against central finite differences, energy conservation in free
//! motion, and determinism of the generator.

mod common;

use common::Rng;
use runtime::MechanicalModel;

/// A random state inside the model's domain: coordinates scaled per model by `scale`.
fn random_state(rng: &mut Rng, model: &dyn MechanicalModel, scale: f64) -> (Vec<f64>, Vec<f64>) {
    let n = model.info().n();
    loop {
        let q: Vec<f64> = (0..n).map(|_| rng.uniform(-scale, scale)).collect();
        let qd: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
        if model.in_domain(&q) {
            return (q, qd);
        }
    }
}

fn split(model: &dyn MechanicalModel, q: &[f64], qd: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let info = model.info();
    let zeta = info
        .unactuated
        .iter()
        .flat_map(|&i| [q[i], qd[i]])
        .collect();
    let xi = info.actuated.iter().flat_map(|&i| [q[i], qd[i]]).collect();
    (zeta, xi)
}

/// Each model with a coordinate scale that keeps random points well inside its domain.
fn models() -> Vec<(Box<dyn MechanicalModel>, f64)> {
    generated::MODEL_NAMES
        .iter()
        .map(|name| {
            let m = generated::by_name(name).expect("listed");
            // The pendulum's shape coordinates live in a disc of radius L = 0.3.
            let scale = if m.info().domain.is_empty() {
                1.0
            } else {
                0.15
            };
            (m, scale)
        })
        .collect()
}

#[test]
fn internal_jacobians_match_central_differences() {
    for (model, scale) in models() {
        let info = model.info();
        let (k, u) = (info.k(), info.u());
        let (nz, nx) = (2 * u, 2 * k);
        let mut rng = Rng::new(11);
        for _ in 0..100 {
            let (q, qd) = random_state(&mut rng, model.as_ref(), scale);
            let (zeta, xi) = split(model.as_ref(), &q, &qd);
            let v: Vec<f64> = (0..k).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let vf = vec![0.0; info.n()];
            let (mut jz, mut jx, mut jv) =
                (vec![0.0; nz * nz], vec![0.0; nz * nx], vec![0.0; nz * k]);
            model
                .internal_jacobian(&zeta, &xi, &v, &vf, &mut jz, &mut jx, &mut jv)
                .unwrap();
            let s = |z: &[f64], x: &[f64], v: &[f64]| {
                let mut out = vec![0.0; nz];
                model.internal_dynamics(z, x, v, &vf, &mut out).unwrap();
                out
            };
            let h = 1e-6;
            let check =
                |jac: &[f64], cols: usize, perturb: &dyn Fn(usize, f64) -> Vec<f64>, what: &str| {
                    for c in 0..cols {
                        let (plus, minus) = (perturb(c, h), perturb(c, -h));
                        for r in 0..nz {
                            let fd = (plus[r] - minus[r]) / (2.0 * h);
                            let got = jac[r * cols + c];
                            assert!(
                                (got - fd).abs() <= 1e-5 * (1.0 + fd.abs()),
                                "{}: d s[{r}] / d {what}[{c}] = {got}, finite difference {fd}",
                                info.name
                            );
                        }
                    }
                };
            let bump = |base: &[f64], c: usize, d: f64| {
                let mut b = base.to_vec();
                b[c] += d;
                b
            };
            check(&jz, nz, &|c, d| s(&bump(&zeta, c, d), &xi, &v), "zeta");
            check(&jx, nx, &|c, d| s(&zeta, &bump(&xi, c, d), &v), "xi");
            check(&jv, k, &|c, d| s(&zeta, &xi, &bump(&v, c, d)), "v");
        }
    }
}

/// The contract stable inversion relies on instead of calling `in_domain` itself: the internal
/// dynamics check every domain constraint on the `q` that `xi` and `zeta` make, and fail with
/// `OutOfDomain` exactly where `in_domain` is false.
#[test]
fn internal_dynamics_fail_out_of_the_domain_exactly_where_in_domain_does() {
    for (model, scale) in models() {
        let info = model.info();
        let mut rng = Rng::new(5);
        let (mut inside, mut outside) = (0, 0);
        for i in 0..400 {
            // Up to three times the scale that keeps points inside (about half of the
            // pendulum's points leave its disc), and every other point thirty times (the PVTOL's
            // roll beyond a right angle).
            let spread = if i % 2 == 0 { 3.0 } else { 30.0 } * scale;
            let q: Vec<f64> = (0..info.n())
                .map(|_| rng.uniform(-spread, spread))
                .collect();
            let qd: Vec<f64> = (0..info.n()).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let (zeta, xi) = split(model.as_ref(), &q, &qd);
            let v: Vec<f64> = (0..info.k()).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let mut out = vec![0.0; zeta.len()];
            let r = model.internal_dynamics(&zeta, &xi, &v, &vec![0.0; info.n()], &mut out);
            if model.in_domain(&q) {
                inside += 1;
                assert!(
                    !matches!(r, Err(runtime::EvalError::OutOfDomain { .. })),
                    "{}: q = {q:?} is in the domain: {r:?}",
                    info.name
                );
            } else {
                outside += 1;
                match r {
                    Err(runtime::EvalError::OutOfDomain { constraint }) => assert!(
                        info.domain.contains(&constraint),
                        "{}: `{constraint}` is not one of {:?}",
                        info.name,
                        info.domain
                    ),
                    other => panic!("{}: q = {q:?} is outside: {other:?}", info.name),
                }
            }
        }
        assert!(inside > 0, "{}", info.name);
        assert!(info.domain.is_empty() || outside > 0, "{}", info.name);
    }
}

/// One classical Runge-Kutta step of the free (unforced, frictionless) motion.
fn rk4_step(model: &dyn MechanicalModel, q: &mut [f64], qd: &mut [f64], dt: f64) {
    let n = q.len();
    let (u, vf) = (vec![0.0; model.info().k()], vec![0.0; n]);
    let f = |q: &[f64], qd: &[f64]| {
        let mut a = vec![0.0; n];
        model
            .accelerations(q, qd, &u, &vf, &mut a)
            .expect("free motion stays in the domain");
        a
    };
    let add =
        |x: &[f64], d: &[f64], s: f64| x.iter().zip(d).map(|(a, b)| a + s * b).collect::<Vec<_>>();
    let a1 = f(q, qd);
    let (q2, v2) = (add(q, qd, dt / 2.0), add(qd, &a1, dt / 2.0));
    let a2 = f(&q2, &v2);
    let (q3, v3) = (add(q, &v2, dt / 2.0), add(qd, &a2, dt / 2.0));
    let a3 = f(&q3, &v3);
    let (q4, v4) = (add(q, &v3, dt), add(qd, &a3, dt));
    let a4 = f(&q4, &v4);
    for i in 0..n {
        q[i] += dt / 6.0 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
        qd[i] += dt / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
    }
}

#[test]
fn free_motion_conserves_energy() {
    for (mut model, _) in models() {
        let info = model.info();
        // Free motion: no friction.
        for p in info.dissipation {
            model.set_parameter(p, 0.0).unwrap();
        }
        for p in info.parameters {
            // Gravity is reversed where the model has a domain, so that the upright pendulum
            // hangs stably inside U for the whole 10 s instead of falling out.
            if p.name == "g" && !info.domain.is_empty() {
                model.set_parameter("g", -p.default).unwrap();
            }
        }
        let n = info.n();
        let mut q = vec![0.0; n];
        let mut qd = vec![0.0; n];
        for &i in info.unactuated {
            q[i] = if info.domain.is_empty() { 0.4 } else { 0.08 };
            qd[i] = 0.05;
        }
        for &i in info.actuated {
            qd[i] = 0.3;
        }
        let (t0, v0) = model.energy(&q, &qd).unwrap();
        let e0 = t0 + v0;
        let dt = 2.5e-4;
        let mut worst: f64 = 0.0;
        for _ in 0..(10.0 / dt) as usize {
            rk4_step(model.as_ref(), &mut q, &mut qd, dt);
            let (t, v) = model.energy(&q, &qd).unwrap();
            worst = worst.max(((t + v) - e0).abs() / e0.abs().max(t.abs()));
        }
        assert!(
            worst <= 1e-8,
            "{}: relative energy drift {worst:e} over 10 s",
            info.name
        );
    }
}

#[test]
fn the_dissipation_parameters_are_what_takes_energy_out() {
    for (model, _) in models() {
        let info = model.info();
        assert!(
            !info.dissipation.is_empty(),
            "{}: every model here has friction",
            info.name
        );
        // The power of the friction forces, -q'^T (dR/dq'), at a moving state: negative with the
        // friction coefficients as given, and changed by each of them alone (none is listed that
        // does not act; that zeroing them all leaves no friction is `free_motion_conserves_energy`).
        let n = info.n();
        let q = vec![0.0; n];
        let qd: Vec<f64> = (0..n).map(|i| 0.3 + 0.1 * i as f64).collect();
        let (u, vf) = (vec![0.0; info.k()], vec![0.0; n]);
        let mut without = vec![0.0; n];
        let mut free = generated::by_name(info.name).unwrap();
        for p in info.dissipation {
            free.set_parameter(p, 0.0).unwrap();
        }
        free.accelerations(&q, &qd, &u, &vf, &mut without).unwrap();
        let mut d = vec![0.0; n * n];
        free.mass_matrix(&q, &mut d).unwrap();
        let power = |m: &dyn MechanicalModel| {
            let mut with = vec![0.0; n];
            m.accelerations(&q, &qd, &u, &vf, &mut with).unwrap();
            // D (q''_with - q''_without) is the friction force (D does not depend on friction);
            // its power is q'^T D (q''_with - q''_without).
            (0..n)
                .map(|i| {
                    (0..n)
                        .map(|j| qd[i] * d[i * n + j] * (with[j] - without[j]))
                        .sum::<f64>()
                })
                .sum::<f64>()
        };
        let full = power(model.as_ref());
        assert!(full < 0.0, "{}: friction takes energy out", info.name);
        for p in info.dissipation {
            let mut one_off = generated::by_name(info.name).unwrap();
            one_off.set_parameter(p, 0.0).unwrap();
            let rest = power(one_off.as_ref());
            assert!(
                rest > full,
                "{}: zeroing `{p}` alone must take some friction away ({rest} vs {full})",
                info.name
            );
        }
    }
}

/// Evaluates every generated function of `model` at one point; `Err` if any reports an error,
/// else whether every number it returned is finite.
fn all_finite_or_error(
    model: &dyn MechanicalModel,
    q: &[f64],
    qd: &[f64],
) -> Result<bool, runtime::EvalError> {
    let info = model.info();
    let (n, k, nu) = (
        info.coordinates.len(),
        info.inputs.len(),
        info.unactuated.len(),
    );
    let u = vec![0.3; k];
    let vf = vec![0.01; n];
    let interleave =
        |idx: &[usize]| -> Vec<f64> { idx.iter().flat_map(|&i| [q[i], qd[i]]).collect() };
    let (zeta, xi) = (interleave(info.unactuated), interleave(info.actuated));
    let mut out: Vec<Vec<f64>> = vec![
        vec![0.0; n],
        vec![0.0; k * k],
        vec![0.0; k],
        vec![0.0; nu * k],
        vec![0.0; nu],
        vec![0.0; k],
        vec![0.0; 2 * nu],
        vec![0.0; 4 * nu * nu],
        vec![0.0; 4 * nu * k],
        vec![0.0; 2 * nu * k],
    ];
    {
        let [acc, h11, h12, h21, h22, input, s, jz, jx, jv] = &mut out[..] else {
            unreachable!()
        };
        model.accelerations(q, qd, &u, &vf, acc)?;
        model.h_blocks(q, qd, &vf, h11, h12, h21, h22)?;
        model.input_for(q, qd, &u, &vf, input)?;
        model.internal_dynamics(&zeta, &xi, &u, &vf, s)?;
        model.internal_jacobian(&zeta, &xi, &u, &vf, jz, jx, jv)?;
    }
    Ok(out.iter().flatten().all(|x| x.is_finite()))
}

#[test]
fn a_non_positive_mass_is_an_error_not_nan() {
    for (name, mass) in [
        ("spherical_pendulum", "m"),
        ("cart_pole", "m"),
        ("cart_pole", "M"),
        ("rotary_pendulum", "m"),
        ("pvtol", "m"),
        ("pvtol", "J"),
        ("double_cart", "m2"),
        ("acrobot", "m2"),
    ] {
        for value in [0.0, -0.35] {
            let mut model = generated::by_name(name).unwrap();
            model.set_parameter(mass, value).unwrap();
            let n = model.info().coordinates.len();
            let (q, qd) = (vec![0.05; n], vec![0.1; n]);
            let r = all_finite_or_error(model.as_ref(), &q, &qd);
            if mass == "M" && value == 0.0 {
                // A massless cart under a massive rod is still a positive definite system.
                assert_eq!(r, Ok(true), "{name} with {mass} = {value}");
            } else {
                let err = r.expect_err(&format!("{name} with {mass} = {value}"));
                assert!(
                    matches!(err, runtime::EvalError::Singular { .. }),
                    "{name} with {mass} = {value}: {err}"
                );
            }
        }
    }
}

#[test]
fn near_the_domain_edge_results_are_finite_or_an_error() {
    let model = generated::by_name("spherical_pendulum").unwrap();
    let l = model.parameter("L").unwrap();
    let below = |x: f64| f64::from_bits(x.to_bits() - 1);
    let diagonal = l / 2f64.sqrt();
    let points = [
        [0.0, 0.0, 0.0, below(l)],
        [0.0, 0.0, below(l), 0.0],
        [0.0, 0.0, below(diagonal), below(diagonal)],
        [0.0, 0.0, 0.0, l * (1.0 - 1e-12)],
        [0.0, 0.0, 1e-160, below(l)],
    ];
    for q in points {
        for qd in [[0.0; 4], [1.0, -2.0, 3.0, -4.0], [-30.0, 20.0, 10.0, -10.0]] {
            match all_finite_or_error(model.as_ref(), &q, &qd) {
                Ok(finite) => assert!(finite, "a NaN or infinity at q = {q:?}, qd = {qd:?}"),
                Err(e) => assert!(
                    matches!(
                        e,
                        runtime::EvalError::OutOfDomain { .. }
                            | runtime::EvalError::Singular { .. }
                    ),
                    "q = {q:?}: {e}"
                ),
            }
        }
    }
}
