//! From a model to its equations: Euler-Lagrange (18)-(19), the partial feedback linearization
//! blocks of (21), the input that realizes a commanded actuated acceleration (23), and the internal
//! dynamics (7), (24)-(26) with their Jacobians.

use std::cell::{OnceCell, RefCell};
use std::rc::Rc;

use model_dsl::{Model, ModelError};
use symbolic::{Expr, Symbol, SymbolKind, depends_on, free_symbols, partial, sum, zero};

use crate::program::{Ldl, Program};

/// Why a model's equations could not be derived.
#[derive(Debug, thiserror::Error)]
pub enum DeriveError {
    /// The model itself is inconsistent (energy, bodies, ...).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The model is outside what the tracking construction supports, with the reason.
    #[error("model `{model}`: {reason}")]
    Unsupported {
        /// The model's name.
        model: String,
        /// What is not supported, and what to do instead.
        reason: String,
    },
}

/// Everything symbolic about one model, as expressions over its symbols.
///
/// Notation follows the paper: `D q'' + b(q, q') = Q`, where `b = C(q, q') q' + G(q)` collects the
/// Coriolis, centrifugal and gravity terms and `Q = B u + Q0` the generalized forces (inputs `u`
/// through `B`, and `Q0`: friction, other forces and disturbance channels).
#[derive(Clone, Debug)]
pub struct Equations {
    /// The model they come from.
    pub model: Model,
    /// Kinetic energy T(q, q').
    pub kinetic: Expr,
    /// Potential energy V(q).
    pub potential: Expr,
    /// Mass matrix D(q) of (19), `D_ij = d^2 T / dq'_i dq'_j`.
    pub mass_matrix: Vec<Vec<Expr>>,
    /// Gravity terms G(q) = dV/dq of (19).
    pub gravity: Vec<Expr>,
    /// Coriolis and centrifugal terms C(q, q') q' of (19).
    pub coriolis: Vec<Expr>,
    /// Input matrix `B = dQ/du` (n x k).
    pub input_matrix: Vec<Vec<Expr>>,
    /// Input-free generalized forces Q0(q, q', v_f): friction, disturbances, other forces.
    pub other_forces: Vec<Expr>,
    /// Indices of the actuated coordinates, the outputs: in input order where the inputs are
    /// collocated (input j drives `actuated[j]`), in output order otherwise.
    pub actuated: Vec<usize>,
    /// Indices of the unactuated coordinates, in coordinate order.
    pub unactuated: Vec<usize>,
    /// Whether every input drives only its own coordinate and the outputs are those coordinates
    /// (the spherical pendulum, the cart-pole): then `q''_u` needs only `D_uu`. Otherwise (a
    /// thrust that turns with the body, an output that is not the driven coordinate) the
    /// internal dynamics and the input come from the blocks of (21) and `u = H11^-1 (v - H12)`.
    pub collocated: bool,
    /// What several functions start from (programs, the bias and forces, the domain texts), made
    /// once.
    shared: Shared,
}

/// What several of a module's functions start from (programs, `b`, `Q`, the domain texts), made
/// the first time one asks:
/// the pieces of a module made on one thread share one `Equations`, and building a program again
/// costs nearly what building it did the first time (the canonical constructors run in full
/// before the arena finds their nodes).
#[derive(Clone, Debug, Default)]
struct Shared {
    /// `b = C q' + G`: the accelerations, the blocks of (21), the internal dynamics and the
    /// input of (23) each subtract it.
    bias: OnceCell<Vec<Expr>>,
    /// `Q = B u + Q0`: the generalized forces and the accelerations.
    forces: OnceCell<Vec<Expr>>,
    /// The domain constraints with their texts: every function checks them, and `INFO` lists
    /// them.
    domain: OnceCell<Vec<(Expr, String)>>,
    /// The mass matrix factored: the accelerations and the blocks of (21) solve with it.
    mass: OnceCell<(Program, Ldl)>,
    /// The internal dynamics for the last `v` asked about: the internal dynamics, their
    /// Jacobian and the input of (23) are made from the same program.
    internal: RefCell<Option<Rc<Internal>>>,
}

/// The internal dynamics of [`Equations::unactuated_accelerations`] for one `v`.
#[derive(Debug)]
struct Internal {
    /// The commanded actuated accelerations they were made for.
    v: Vec<Expr>,
    /// The temporaries.
    program: Program,
    /// `q''_u`.
    accelerations: Vec<Expr>,
    /// Where the inputs are not collocated, the input of (23), `u = H11^-1 (v - H12)`, which
    /// `q''_u` is made from.
    input: Option<Vec<Expr>>,
}

impl Equations {
    /// Derives the Euler-Lagrange equations (18) of `model`.
    pub fn derive(model: &Model) -> Result<Equations, DeriveError> {
        // Expanded, the energy's monomials collect (the beam's integral leaves L^3 / L^3 factors
        // that only cancel once multiplied out), and every derivative below is smaller for it.
        let (kinetic, potential) = model.energies()?;
        let (kinetic, potential) = (symbolic::expand(kinetic), symbolic::expand(potential));
        let q = model.q();
        let qd = model.qd();
        let n = q.len();
        let unsupported = |reason: String| DeriveError::Unsupported {
            model: model.name.clone(),
            reason,
        };

        if depends_on_time(kinetic) || depends_on_time(potential) {
            return Err(unsupported(
                "the energy depends on time explicitly; only autonomous models are supported"
                    .into(),
            ));
        }
        let momenta: Vec<Expr> = qd.iter().map(|&v| partial(kinetic, v)).collect();
        // Symmetric: each entry above the diagonal is the one below it, taken once.
        let mut mass_matrix: Vec<Vec<Expr>> = (0..n).map(|_| Vec::with_capacity(n)).collect();
        for i in 0..n {
            for j in 0..n {
                let entry = if j < i {
                    mass_matrix[j][i]
                } else {
                    partial(momenta[i], qd[j])
                };
                mass_matrix[i].push(entry);
            }
        }
        let gravity: Vec<Expr> = q.iter().map(|&s| partial(potential, s)).collect();
        // d/dt (dT/dq'_i) - dT/dq_i with q'' = 0: sum_j dp_i/dq_j q'_j - dT/dq_i. Expanded, the
        // terms of different j collect and cancel (`q'_j (...)` would otherwise stay a product of
        // a velocity and a sum): the internal dynamics' Jacobians differentiate it, and a
        // derivative that is zero (the double cart's by `x'`) is then exactly zero.
        let coriolis: Vec<Expr> = (0..n)
            .map(|i| {
                let mut terms: Vec<Expr> =
                    (0..n).map(|j| partial(momenta[i], q[j]) * qd[j]).collect();
                terms.push(-partial(kinetic, q[i]));
                // Multiplied out on term lists: cheaper than expanding the sum once built.
                symbolic::expanded_sum_below(&terms, usize::MAX)
                    .expect("no sum has usize::MAX terms")
            })
            .collect();

        // Generalized forces: inputs, disturbance channels, friction (Rayleigh), other forces.
        let mut forces: Vec<Vec<Expr>> = vec![Vec::new(); n];
        for input in &model.inputs {
            if let Some(c) = input.coordinate {
                forces[c].push(input.symbol.expr());
            }
        }
        for d in &model.disturbances {
            forces[d.coordinate].push(d.symbol.expr());
        }
        for (i, f) in &model.forces {
            forces[*i].push(*f);
        }
        if let Some(r) = model.rayleigh {
            for (i, &v) in qd.iter().enumerate() {
                forces[i].push(-partial(r, v));
            }
        }
        let forces: Vec<Expr> = forces.into_iter().map(sum).collect();
        if forces.iter().any(|&f| depends_on_time(f)) {
            return Err(unsupported("a generalized force depends on time explicitly; model time-varying forces as disturbance channels".into()));
        }
        let inputs: Vec<Symbol> = model.inputs.iter().map(|i| i.symbol).collect();
        let input_matrix: Vec<Vec<Expr>> = forces
            .iter()
            .map(|&f| inputs.iter().map(|&u| partial(f, u)).collect())
            .collect();
        let input_values: rustc_hash::FxHashMap<Symbol, Expr> =
            inputs.iter().map(|&u| (u, zero())).collect();
        let other_forces: Vec<Expr> = forces
            .iter()
            .map(|&f| symbolic::substitute(f, &input_values))
            .collect();
        for row in &input_matrix {
            for &entry in row {
                if inputs.iter().any(|&u| depends_on(entry, u)) {
                    return Err(unsupported(
                        "an input enters the generalized forces nonlinearly".into(),
                    ));
                }
            }
        }

        let k = inputs.len();
        if model.outputs.len() != k {
            return Err(unsupported(format!(
                "{k} input(s) and {} output(s): the partial feedback linearization (23) needs as many \
                 outputs as inputs",
                model.outputs.len()
            )));
        }
        // Collocated: input j drives its own coordinate and nothing else, and the outputs are
        // those coordinates. The internal dynamics then need only the unactuated block of D.
        let direct: Option<Vec<usize>> = model.inputs.iter().map(|i| i.coordinate).collect();
        let collocated = direct.as_ref().is_some_and(|a| {
            let own_only = input_matrix.iter().enumerate().all(|(i, row)| {
                row.iter()
                    .enumerate()
                    .all(|(j, b)| a[j] == i || b.is_zero())
            });
            let mut outputs = model.outputs.clone();
            let mut sorted = a.clone();
            outputs.sort_unstable();
            sorted.sort_unstable();
            own_only && outputs == sorted
        });
        let actuated = match direct {
            Some(a) if collocated => a,
            _ => model.outputs.clone(),
        };
        if !collocated && k > 2 {
            return Err(unsupported(format!(
                "{k} inputs that are not collocated (each driving only its own output coordinate): \
                 H11 of (21) is inverted by its adjugate, for up to two inputs"
            )));
        }
        let unactuated: Vec<usize> = (0..n).filter(|i| !actuated.contains(i)).collect();

        Ok(Equations {
            model: model.clone(),
            kinetic,
            potential,
            mass_matrix,
            gravity,
            coriolis,
            input_matrix,
            other_forces,
            actuated,
            unactuated,
            collocated,
            shared: Shared::default(),
        })
    }

    /// `b = C q' + G`, the velocity and gravity terms.
    pub fn bias(&self) -> &[Expr] {
        self.shared.bias.get_or_init(|| {
            self.coriolis
                .iter()
                .zip(&self.gravity)
                .map(|(&c, &g)| c + g)
                .collect()
        })
    }

    /// The full generalized force `Q = B u + Q0`.
    pub fn forces(&self) -> &[Expr] {
        self.shared.forces.get_or_init(|| {
            let inputs: Vec<Symbol> = self.model.inputs.iter().map(|i| i.symbol).collect();
            self.input_matrix
                .iter()
                .zip(&self.other_forces)
                .map(|(row, &q0)| sum(row.iter().zip(&inputs).map(|(&b, &u)| b * u).chain([q0])))
                .collect()
        })
    }

    /// The model's domain constraints `d > 0`, each with its text (`sqrt(L^2 - X^2 - Y^2) > 0`),
    /// which the emitted code reports when it fails and `INFO` lists.
    pub fn domain_constraints(&self) -> &[(Expr, String)] {
        self.shared.domain.get_or_init(|| {
            self.model
                .domain
                .iter()
                .map(|&d| (d, format!("{d} > 0")))
                .collect()
        })
    }

    /// The explicit accelerations q'' = D^-1 (Q - b) of (19), as a program and its outputs.
    pub fn accelerations(&self) -> (Program, Vec<Expr>) {
        let (mut p, ldl) = self.mass_factored();
        let rhs: Vec<Expr> = self
            .forces()
            .iter()
            .zip(self.bias())
            .map(|(&f, &b)| f - b)
            .collect();
        let x = p.ldl_apply(&ldl, &[rhs]);
        (p, x.into_iter().next().unwrap_or_default())
    }

    /// A program that holds the factored mass matrix, and its factors.
    fn mass_factored(&self) -> (Program, Ldl) {
        self.shared
            .mass
            .get_or_init(|| {
                let mut p = Program::new("");
                let ldl = p.ldl_factor("m", &self.mass_matrix);
                (p, ldl)
            })
            .clone()
    }

    /// The blocks of (21): `q''_a = H11 u + H12`, `q''_u = H21 u + H22`, as a program and the
    /// outputs `(H11, H12, H21, H22)`: D^-1 applied to B's columns and to `Q0 - b`.
    pub fn h_blocks(&self) -> (Program, HBlocks) {
        let (mut p, ldl) = self.mass_factored();
        let k = self.actuated.len();
        let mut rhs: Vec<Vec<Expr>> = (0..k)
            .map(|j| self.input_matrix.iter().map(|row| row[j]).collect())
            .collect();
        rhs.push(
            self.other_forces
                .iter()
                .zip(self.bias())
                .map(|(&f, &b)| f - b)
                .collect(),
        );
        let cols = p.ldl_apply(&ldl, &rhs);
        let pick = |rows: &[usize], col: &[Expr]| rows.iter().map(|&i| col[i]).collect::<Vec<_>>();
        let h11 = self
            .actuated
            .iter()
            .map(|&i| (0..k).map(|j| cols[j][i]).collect())
            .collect();
        let h21 = self
            .unactuated
            .iter()
            .map(|&i| (0..k).map(|j| cols[j][i]).collect())
            .collect();
        let h12 = pick(&self.actuated, &cols[k]);
        let h22 = pick(&self.unactuated, &cols[k]);
        (p, HBlocks { h11, h12, h21, h22 })
    }

    /// The internal dynamics with `q''_a = v` imposed: for collocated inputs `q''_u = -D_uu^-1
    /// (D_ua v + b_u - Q_u)` (`Q_u` holds no input), otherwise `q''_u = H21 u + H22` with `u =
    /// H11^-1 (v - H12)` of (23). Made once for a `v`, however many functions ask.
    fn unactuated_accelerations(&self, v: &[Expr]) -> Rc<Internal> {
        if let Some(internal) = &*self.shared.internal.borrow()
            && internal.v == v
        {
            return Rc::clone(internal);
        }
        let internal = Rc::new(if self.collocated {
            self.collocated_accelerations(v)
        } else {
            self.linearized_accelerations(v)
        });
        *self.shared.internal.borrow_mut() = Some(Rc::clone(&internal));
        internal
    }

    /// [`Equations::unactuated_accelerations`] for collocated inputs, from `D_uu` alone.
    fn collocated_accelerations(&self, v: &[Expr]) -> Internal {
        let (a, u) = (&self.actuated, &self.unactuated);
        let d = &self.mass_matrix;
        let duu: Vec<Vec<Expr>> = u
            .iter()
            .map(|&i| u.iter().map(|&j| d[i][j]).collect())
            .collect();
        let bias = self.bias();
        let rhs: Vec<Expr> = u
            .iter()
            .map(|&i| {
                let dua_v = a.iter().zip(v).map(|(&j, &vj)| d[i][j] * vj);
                // Expanded, so that the bias is no negated sum and the terms it shares with the
                // forces collect: the Jacobians differentiate this.
                symbolic::expand(self.other_forces[i] - bias[i] - sum(dua_v))
            })
            .collect();
        let mut program = Program::new("");
        let accelerations = program
            .ldl_solve("u", &duu, &[rhs])
            .into_iter()
            .next()
            .unwrap_or_default();
        Internal {
            v: v.to_vec(),
            program,
            accelerations,
            input: None,
        }
    }

    /// [`Equations::unactuated_accelerations`] for inputs that are not collocated, through the
    /// blocks of (21) and the input of (23) that realizes `q''_a = v`, `u = H11^-1 (v - H12)`.
    fn linearized_accelerations(&self, v: &[Expr]) -> Internal {
        let (mut program, h) = self.h_blocks();
        let rhs: Vec<Expr> = v.iter().zip(&h.h12).map(|(&v, &h12)| v - h12).collect();
        let u = program.adjugate_solve("h", &h.h11, &rhs);
        let accelerations = h
            .h21
            .iter()
            .zip(&h.h22)
            .map(|(row, &h22)| sum(row.iter().zip(&u).map(|(&a, &uj)| a * uj).chain([h22])))
            .collect();
        Internal {
            v: v.to_vec(),
            program,
            accelerations,
            input: Some(u),
        }
    }

    /// The internal dynamics `zeta' = s(zeta, xi, v)` of (7)/(26), with `zeta` the unactuated
    /// coordinates interleaved with their velocities (`X, X', Y, Y'`) and `xi` the actuated ones
    /// likewise. Returns the program and `s`.
    pub fn internal_dynamics(&self, v: &[Expr]) -> (Program, Vec<Expr>) {
        let internal = self.unactuated_accelerations(v);
        let qd = self.model.qd();
        let s = self
            .unactuated
            .iter()
            .zip(&internal.accelerations)
            .flat_map(|(&i, &acc)| [qd[i].expr(), acc])
            .collect();
        (internal.program.clone(), s)
    }

    /// The input that realizes `q''_a = v` (23): for collocated inputs `u = B_a^-1 (D_aa v +
    /// D_au q''_u + b_a - Q0_a)`, with `q''_u` from the internal dynamics; otherwise `u = H11^-1
    /// (v - H12)`. Returns the program and `u`.
    pub fn input_for(&self, v: &[Expr]) -> (Program, Vec<Expr>) {
        let internal = self.unactuated_accelerations(v);
        let p = internal.program.clone();
        if let Some(u) = &internal.input {
            return (p, u.clone());
        }
        let d = &self.mass_matrix;
        let bias = self.bias();
        let u = self
            .actuated
            .iter()
            .enumerate()
            .map(|(j, &i)| {
                let mut t: Vec<Expr> = self
                    .actuated
                    .iter()
                    .zip(v)
                    .map(|(&c, &vc)| d[i][c] * vc)
                    .collect();
                t.extend(
                    self.unactuated
                        .iter()
                        .zip(&internal.accelerations)
                        .map(|(&c, &acc)| d[i][c] * acc),
                );
                t.push(bias[i]);
                t.push(-self.other_forces[i]);
                sum(t) / self.input_matrix[i][j]
            })
            .collect();
        (p, u)
    }

    /// The internal dynamics and their Jacobians with respect to `zeta`, `xi` and `v`, everywhere.
    /// Returns the program (that of [`Equations::internal_dynamics`], extended) and the three
    /// Jacobians (rows: entries of `s`).
    pub fn internal_jacobians(&self, v: &[Symbol]) -> (Program, [Vec<Vec<Expr>>; 3]) {
        let v_exprs: Vec<Expr> = v.iter().map(|s| s.expr()).collect();
        let (mut p, s) = self.internal_dynamics(&v_exprs);
        let (zeta, xi) = (self.zeta_symbols(), self.xi_symbols());
        let jac = |p: &mut Program, vars: &[Symbol]| -> Vec<Vec<Expr>> {
            s.iter()
                .map(|&e| vars.iter().map(|&var| p.derivative(e, var)).collect())
                .collect()
        };
        let jz = jac(&mut p, &zeta);
        let jx = jac(&mut p, &xi);
        let jv = jac(&mut p, v);
        (p, [jz, jx, jv])
    }

    /// The parameters only the dissipation uses (the Rayleigh function, the `friction { }`
    /// block): with them zero the model has no friction and the rest of it is unchanged, which is
    /// how the design model (20) is made from the plant (44).
    pub fn dissipation_parameters(&self) -> Vec<Symbol> {
        let model = &self.model;
        let Some(rayleigh) = model.rayleigh else {
            return Vec::new();
        };
        let mut elsewhere: Vec<Expr> = vec![self.kinetic, self.potential];
        elsewhere.extend(model.forces.iter().map(|f| f.1));
        elsewhere.extend(&model.domain);
        let elsewhere: Vec<Symbol> = elsewhere.into_iter().flat_map(free_symbols).collect();
        let dissipative = free_symbols(rayleigh);
        model
            .params
            .iter()
            .map(|p| p.symbol)
            .filter(|s| dissipative.contains(s) && !elsewhere.contains(s))
            .collect()
    }

    /// `zeta`: the unactuated coordinates interleaved with their velocities.
    pub fn zeta_symbols(&self) -> Vec<Symbol> {
        self.interleaved(&self.unactuated)
    }

    /// `xi`: the actuated coordinates (the outputs) interleaved with their velocities.
    pub fn xi_symbols(&self) -> Vec<Symbol> {
        self.interleaved(&self.actuated)
    }

    fn interleaved(&self, idx: &[usize]) -> Vec<Symbol> {
        let coords = &self.model.coords;
        idx.iter()
            .flat_map(|&i| [coords[i].symbol, coords[i].velocity()])
            .collect()
    }

    /// The symbols of the commanded actuated accelerations `v` (named after the coordinates).
    pub fn v_symbols(&self) -> Vec<Symbol> {
        self.actuated
            .iter()
            .map(|&i| Symbol::free(&format!("v_{}", self.model.coords[i].name)))
            .collect()
    }
}

/// The four blocks of (21), in the paper's names.
#[derive(Clone, Debug)]
pub struct HBlocks {
    /// `dq''_a / du` (k x k).
    pub h11: Vec<Vec<Expr>>,
    /// The input-free part of `q''_a` (k).
    pub h12: Vec<Expr>,
    /// `dq''_u / du` (u x k).
    pub h21: Vec<Vec<Expr>>,
    /// The input-free part of `q''_u` (u).
    pub h22: Vec<Expr>,
}

fn depends_on_time(e: Expr) -> bool {
    free_symbols(e)
        .into_iter()
        .any(|s| s.kind() == SymbolKind::Time)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dissipation_parameters_exclude_those_the_rest_of_the_model_uses() {
        // `c` acts only through the Rayleigh function; `m` is in it too, but also in T.
        let text = "model damped {
            params { m: 2 [kg], k: 3 [N / m], c: 0.5 [N s / m] }
            coords { x [m], y [m] }
            inputs { F -> x }
            outputs { x }
            kinetic = m / 2 * (der(x)^2 + der(y)^2);
            potential = k * y^2 / 2;
            rayleigh = c * m * (der(x)^2 + der(y)^2) / 2;
        }";
        let model = model_dsl::parse_model(text, "damped.model").unwrap_or_else(|e| panic!("{e}"));
        let eq = Equations::derive(&model).unwrap_or_else(|e| panic!("{e}"));
        let names: Vec<String> = eq
            .dissipation_parameters()
            .into_iter()
            .map(|s| s.name())
            .collect();
        assert_eq!(names, ["c"]);
    }

    fn derive_text(body: &str) -> Result<Equations, DeriveError> {
        let text = format!(
            "model m {{
                params {{ m: 2 [kg], J: 0.1 [kg m^2], g: 9.81 [m / s^2] }}
                coords {{ x [m], y [m], th [rad] }}
                kinetic = m / 2 * (der(x)^2 + der(y)^2) + J / 2 * der(th)^2;
                potential = m * g * y;
                {body}
            }}"
        );
        let model = model_dsl::parse_model(&text, "m.model").unwrap_or_else(|e| panic!("{e}"));
        Equations::derive(&model)
    }

    #[test]
    fn inputs_through_the_forces_are_not_collocated() {
        let eq = derive_text(
            "inputs { T, tau }
             outputs { y, x }
             forces { x: -sin(th) * T, y: cos(th) * T + tau / 10, th: tau }",
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert!(!eq.collocated);
        // The actuated coordinates are the outputs, in their order.
        assert_eq!(
            (eq.actuated.as_slice(), eq.unactuated.as_slice()),
            (&[1, 0][..], &[2][..])
        );
        let eq = derive_text("inputs { F -> x, G -> y } outputs { x, y }").unwrap();
        assert!(eq.collocated);
    }

    #[test]
    fn unsupported_structures_say_why() {
        let reason = |body: &str| match derive_text(body) {
            Err(DeriveError::Unsupported { reason, .. }) => reason,
            other => panic!("expected Unsupported, got {other:?}"),
        };
        assert!(
            reason("inputs { F -> x } outputs { x, y }").contains("1 input(s) and 2 output(s)"),
        );
        let three = reason(
            "inputs { a, b, c } outputs { x, y, th }
             forces { x: a + b, y: b + c, th: c + a }",
        );
        assert!(three.contains("up to two inputs"), "{three}");
    }

    /// Evaluates a program's temporaries in order, then `outputs`, at `point`.
    fn run(p: &Program, outputs: &[Expr], point: &[(Symbol, f64)]) -> Vec<f64> {
        let mut env: rustc_hash::FxHashMap<Symbol, f64> = point.iter().copied().collect();
        for t in &p.temps {
            let v = symbolic::eval(t.value, &env).unwrap_or_else(|e| panic!("{e:?}"));
            env.insert(t.symbol, v);
        }
        outputs
            .iter()
            .map(|&o| symbolic::eval(o, &env).unwrap_or_else(|e| panic!("{e:?}")))
            .collect()
    }

    #[test]
    fn an_output_that_is_not_the_driven_coordinate_is_realized_through_h11() {
        // A cart-pole driven on the cart but tracking the rod's angle: one input, H11 is 1x1.
        let text = "model cp {
            params { M: 1 [kg], m: 0.1 [kg], l: 0.5 [m], g: 9.81 [m / s^2] }
            coords { x [m], th [rad] }
            inputs { F -> x }
            outputs { th }
            point cart { mass M; at [x, 0]; }
            body rod { line s in 0 .. 2 * l, density m / (2 * l); at [x + s * sin(th), s * cos(th)]; }
            gravity [0, -g];
        }";
        let model = model_dsl::parse_model(text, "cp.model").unwrap_or_else(|e| panic!("{e}"));
        let eq = Equations::derive(&model).unwrap_or_else(|e| panic!("{e}"));
        assert!(!eq.collocated);
        let v = eq.v_symbols();
        let (p, u) = eq.input_for(&[v[0].expr()]);
        let mut point: Vec<(Symbol, f64)> = model
            .params
            .iter()
            .map(|p| (p.symbol, p.default.to_f64()))
            .collect();
        for (c, (q, qd)) in model.coords.iter().zip([(0.3, -0.7), (0.4, 1.1)]) {
            point.push((c.symbol, q));
            point.push((c.velocity(), qd));
        }
        point.push((v[0], 2.5));
        let f = run(&p, &u, &point)[0];
        // Under that force the rod accelerates exactly as commanded, and the internal dynamics
        // give the cart's acceleration under it.
        point.push((model.inputs[0].symbol, f));
        let (pa, acc) = eq.accelerations();
        let qdd = run(&pa, &acc, &point);
        assert!((qdd[1] - 2.5).abs() < 1e-12, "theta'' = {}", qdd[1]);
        let (ps, s) = eq.internal_dynamics(&[v[0].expr()]);
        let s = run(&ps, &s, &point);
        assert!(
            (s[1] - qdd[0]).abs() < 1e-12,
            "x'' = {} vs {}",
            s[1],
            qdd[0]
        );
    }
}
