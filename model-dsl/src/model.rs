//! The typed model: what a model file (or the builder API) says, after checking, with every
//! expression in the symbolic engine. Codegen derives everything else from this.

use symbolic::{Expr, Rational, Symbol, integrate_polynomial, product, sum, time_derivative};

use crate::error::ModelError;

/// A constant of the model, with its default value (Table 1 of the paper).
#[derive(Clone, Debug)]
pub struct Parameter {
    /// The symbol used in expressions.
    pub symbol: Symbol,
    /// The name as written.
    pub name: String,
    /// The default value, exactly as written.
    pub default: Rational,
    /// The unit, as written (`kg`, `m / s^2`, `N s / m`); free text, not checked.
    pub unit: String,
    /// A one-line description.
    pub description: String,
}

/// A generalized coordinate q_i.
#[derive(Clone, Debug)]
pub struct Coordinate {
    /// The coordinate's symbol (its velocity and acceleration are `symbol.derivative()`...).
    pub symbol: Symbol,
    /// The name as written.
    pub name: String,
    /// Its unit as written (`coords { x [m], theta [rad] }`), or empty; for labels only.
    pub unit: String,
}

impl Coordinate {
    /// The velocity q_i'.
    pub fn velocity(&self) -> Symbol {
        Symbol::new(&self.name, symbolic::SymbolKind::Coordinate { order: 1 })
    }
    /// The acceleration q_i''.
    pub fn acceleration(&self) -> Symbol {
        Symbol::new(&self.name, symbolic::SymbolKind::Coordinate { order: 2 })
    }
}

/// A control input that acts directly, as a generalized force, on one coordinate (F_x on x).
#[derive(Clone, Debug)]
pub struct Input {
    /// The input's symbol.
    pub symbol: Symbol,
    /// The name as written.
    pub name: String,
    /// Index into [`Model::coords`] of the coordinate it drives directly (`u -> x`), or `None`
    /// for an input that acts only through `forces { }`.
    pub coordinate: Option<usize>,
    /// Its unit as written (`inputs { F [N] -> x }`), or empty; for labels only.
    pub unit: String,
}

/// A disturbance channel that enters one coordinate's equation as a generalized force (v_f of (19)).
#[derive(Clone, Debug)]
pub struct Disturbance {
    /// The channel's symbol (named `v_<coordinate>` unless the model names it).
    pub symbol: Symbol,
    /// Index into [`Model::coords`] of the coordinate it enters.
    pub coordinate: usize,
}

/// A rigid part of the mechanism, given by where its points are.
#[derive(Clone, Debug)]
pub enum Body {
    /// A point mass.
    Point {
        /// The body's name.
        name: String,
        /// Its mass.
        mass: Expr,
        /// Its position in the inertial frame, a function of the coordinates.
        position: Vec<Expr>,
    },
    /// A line body: points at parameter `s` in `[lower, upper]` with mass density `density` per
    /// unit of `s` (Figure 2 of the paper: the beam, s the distance from the pivot).
    Line {
        /// The body's name.
        name: String,
        /// The arc parameter.
        var: Symbol,
        /// Lower end of the parameter interval.
        lower: Expr,
        /// Upper end.
        upper: Expr,
        /// Mass per unit of `var`; may depend on `var` polynomially.
        density: Expr,
        /// The position of the point at `var`, a function of the coordinates and `var`.
        position: Vec<Expr>,
    },
}

impl Body {
    /// The body's name.
    pub fn name(&self) -> &str {
        match self {
            Body::Point { name, .. } | Body::Line { name, .. } => name,
        }
    }
    /// The position vector.
    pub fn position(&self) -> &[Expr] {
        match self {
            Body::Point { position, .. } | Body::Line { position, .. } => position,
        }
    }
}

/// How the model states its energy.
#[derive(Clone, Debug)]
pub enum Energy {
    /// Form (a): T and V written directly (eq. (15) and (16) for the pendulum).
    Direct {
        /// Kinetic energy, a function of q and q'.
        kinetic: Expr,
        /// Potential energy, a function of q.
        potential: Expr,
    },
    /// Form (b): bodies by the positions of their points, and gravity; T and V are derived.
    Bodies {
        /// The bodies.
        bodies: Vec<Body>,
        /// The gravitational acceleration vector, in the same frame and dimension as the positions.
        gravity: Vec<Expr>,
        /// Further potential energy (springs, ...), added to the gravitational one.
        extra_potential: Option<Expr>,
    },
}

/// A checked model: coordinates, parameters, inputs, energy, dissipation, forces and outputs.
#[derive(Clone, Debug)]
pub struct Model {
    /// The model's name (a Rust identifier: it names the generated module).
    pub name: String,
    /// The model's documentation (its `///` comments).
    pub doc: String,
    /// Parameters, in declaration order.
    pub params: Vec<Parameter>,
    /// Generalized coordinates, in declaration order (this is the order of q).
    pub coords: Vec<Coordinate>,
    /// Inputs, in declaration order.
    pub inputs: Vec<Input>,
    /// The tracked outputs, as indices into `coords`.
    pub outputs: Vec<usize>,
    /// Named intermediate definitions, in order (kept so generated code can reuse the names).
    pub definitions: Vec<(String, Expr)>,
    /// Expressions that must stay positive for the state to be in the model's domain (U).
    pub domain: Vec<Expr>,
    /// The energy.
    pub energy: Energy,
    /// A Rayleigh dissipation function R(q, q'); the generalized force is -dR/dq'.
    pub rayleigh: Option<Expr>,
    /// Further generalized forces per coordinate (index into `coords`), which may depend on
    /// q, q', t, parameters and inputs.
    pub forces: Vec<(usize, Expr)>,
    /// Disturbance channels.
    pub disturbances: Vec<Disturbance>,
}

impl Model {
    /// The kinetic and potential energy (T, V), derived from the bodies in form (b):
    /// T = 1/2 sum over bodies of the integral of density |dr/dt|^2 ds, V = -sum of m g . r.
    pub fn energies(&self) -> Result<(Expr, Expr), ModelError> {
        match &self.energy {
            Energy::Direct { kinetic, potential } => Ok((*kinetic, *potential)),
            Energy::Bodies {
                bodies,
                gravity,
                extra_potential,
            } => {
                let mut t_terms = Vec::with_capacity(bodies.len());
                let mut v_terms = Vec::with_capacity(bodies.len() + 1);
                for body in bodies {
                    let position = body.position();
                    if position.len() != gravity.len() {
                        return Err(ModelError::plain(format!(
                            "body `{}` has a {}-dimensional position but gravity is {}-dimensional",
                            body.name(),
                            position.len(),
                            gravity.len()
                        )));
                    }
                    let mut velocity = Vec::with_capacity(position.len());
                    for &r in position {
                        velocity.push(time_derivative(r).map_err(|e| {
                            ModelError::plain(format!("body `{}`: {e}", body.name()))
                        })?);
                    }
                    let half: Expr = Rational::HALF.into();
                    match body {
                        Body::Point { mass, .. } => {
                            let speed2 = sum(velocity.iter().map(|v| v.powi(2)));
                            let g_dot_r = sum(gravity.iter().zip(position).map(|(&g, &r)| g * r));
                            t_terms.push(product([half, *mass, speed2]));
                            v_terms.push(-(*mass * g_dot_r));
                        }
                        Body::Line {
                            var,
                            lower,
                            upper,
                            density,
                            name,
                            ..
                        } => {
                            // Integrated term by term, into the expanded form the derivation
                            // wants: T of the sum of density v_i^2 / 2, V of that of
                            // -density g_i r_i.
                            let integrate = |integrands: Vec<Expr>| {
                                integrate_polynomial(&integrands, *var, *lower, *upper)
                                    .map_err(|e| {
                                        ModelError::plain(format!(
                                            "body `{name}`: the integrand along `{}` must be a polynomial in it: {e}",
                                            var.name()
                                        ))
                                    })
                            };
                            let minus_density = -*density;
                            t_terms.push(integrate(
                                velocity
                                    .iter()
                                    .map(|v| product([half, *density, v.powi(2)]))
                                    .collect(),
                            )?);
                            v_terms.push(integrate(
                                gravity
                                    .iter()
                                    .zip(position)
                                    .map(|(&g, &r)| product([minus_density, g, r]))
                                    .collect(),
                            )?);
                        }
                    }
                }
                if let Some(extra) = extra_potential {
                    v_terms.push(*extra);
                }
                Ok((sum(t_terms), sum(v_terms)))
            }
        }
    }

    /// The coordinate index with this name.
    pub fn coordinate_index(&self, name: &str) -> Option<usize> {
        self.coords.iter().position(|c| c.name == name)
    }

    /// The generalized coordinates' symbols, in order.
    pub fn q(&self) -> Vec<Symbol> {
        self.coords.iter().map(|c| c.symbol).collect()
    }

    /// The velocities' symbols, in order.
    pub fn qd(&self) -> Vec<Symbol> {
        self.coords.iter().map(Coordinate::velocity).collect()
    }

    /// The accelerations' symbols, in order.
    pub fn qdd(&self) -> Vec<Symbol> {
        self.coords.iter().map(Coordinate::acceleration).collect()
    }
}
