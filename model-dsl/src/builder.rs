//! Putting a model together from code. The parser builds on this, so every check a model file gets,
//! a model written in Rust gets too.
//!
//! ```
//! use model_dsl::ModelBuilder;
//! use symbolic::{Rational, Symbol};
//!
//! let mut b = ModelBuilder::new("falling_mass");
//! let m = b.param("m", Rational::int(1), "kg", "mass").unwrap();
//! let g = b.param("g", Rational::from_decimal_str("9.81").unwrap(), "m / s^2", "gravity").unwrap();
//! let z = b.coord("z").unwrap();
//! b.input("F", "z").unwrap();
//! b.output("z").unwrap();
//! b.point_body("bob", m.expr(), &[z.expr()]).unwrap();
//! b.gravity(&[-g]).unwrap();
//! let model = b.build().unwrap();
//! let (t, v) = model.energies().unwrap();
//! assert_eq!(t.to_string(), "m * der(z)^2 / 2");
//! assert_eq!(v.to_string(), "g * m * z");
//! ```

use symbolic::{
    DiffError, Expr, Rational, Symbol, SymbolKind, depends_on, free_symbols,
    polynomial_coefficients, product, sum, symbol_text, time_derivative,
};

use crate::error::ModelError;
use crate::model::{Body, Coordinate, Disturbance, Energy, Input, Model, Parameter};
use crate::scope::{Binding, Scope, TIME};
use crate::suggest::did_you_mean;

/// The functions expressions may call; their names cannot name anything else.
pub(crate) const FUNCTIONS: [&str; 8] = ["sin", "cos", "tan", "exp", "ln", "sqrt", "atan2", "der"];

/// Rust's keywords (strict, reserved and weak ones that matter): a model's names become
/// identifiers in generated code, so none of these may name anything.
const KEYWORDS: [&str; 52] = [
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "false", "fn", "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub",
    "ref", "return", "self", "Self", "static", "struct", "super", "trait", "true", "type",
    "unsafe", "use", "where", "while", "abstract", "become", "box", "do", "final", "macro",
    "override", "priv", "typeof", "unsized", "virtual", "yield", "try", "gen",
];

/// Which part of a builder call an error is about, so that the parser can point at its text.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Culprit {
    /// The call as a whole.
    Item,
    /// The name being declared.
    Name,
    /// The name being declared, which already names something.
    Duplicate,
    /// Where the named thing was declared (an input that nothing uses).
    Declared(Symbol),
    /// The coordinate the call refers to (an input's, a force's, an output).
    Target,
    /// A line body's variable.
    Variable,
    /// A symbol inside the call's expression(s).
    Symbol(Symbol),
    /// The n-th component of a body's position.
    Component(usize),
    /// A body's position as a whole (its dimension).
    Position,
    /// Nothing in particular: the model as a whole.
    Model,
    /// The n-th body.
    Body(usize),
    /// The gravity vector.
    Gravity,
    /// The directly given kinetic energy.
    Kinetic,
    /// The directly given potential energy.
    Potential,
}

/// A builder error before it is given a place: the message, and what it is about.
#[derive(Clone, Debug)]
pub(crate) struct Issue {
    pub(crate) message: String,
    pub(crate) culprit: Culprit,
}

impl Issue {
    fn new(culprit: Culprit, message: impl Into<String>) -> Issue {
        Issue {
            message: message.into(),
            culprit,
        }
    }
}

impl From<Issue> for ModelError {
    fn from(i: Issue) -> ModelError {
        ModelError::plain(i.message)
    }
}

/// The kinds of symbols an expression may contain, beyond the parameters (always allowed).
#[derive(Clone, Copy, Default)]
struct Allowed {
    coords: bool,
    velocities: bool,
    accelerations: bool,
    inputs: bool,
    disturbances: bool,
    time: bool,
    var: Option<Symbol>,
}

impl Allowed {
    const CONSTANT: Allowed = Allowed {
        coords: false,
        velocities: false,
        accelerations: false,
        inputs: false,
        disturbances: false,
        time: false,
        var: None,
    };
    const ANYTHING: Allowed = Allowed {
        coords: true,
        velocities: true,
        accelerations: true,
        inputs: true,
        disturbances: true,
        time: true,
        var: None,
    };
    const CONFIGURATION: Allowed = Allowed {
        coords: true,
        ..Allowed::CONSTANT
    };
    const STATE: Allowed = Allowed {
        coords: true,
        velocities: true,
        ..Allowed::CONSTANT
    };
}

/// How a symbol is named in a message: "the velocity `der(x)`".
fn describe_symbol(s: Symbol) -> String {
    let what = match s.kind() {
        SymbolKind::Parameter => "the parameter",
        SymbolKind::Time => "time",
        SymbolKind::Coordinate { order: 0 } => "the coordinate",
        SymbolKind::Coordinate { order: 1 } => "the velocity",
        SymbolKind::Coordinate { .. } => "the acceleration",
        SymbolKind::Input => "the input",
        SymbolKind::Disturbance => "the disturbance channel",
        SymbolKind::Free => "the variable",
    };
    format!("{what} `{}`", symbol_text(s))
}

/// Whether `name` can be an identifier in generated Rust code.
fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    match chars.next() {
        Some(c) if c == '_' || c.is_ascii_alphabetic() => {}
        _ => return false,
    }
    name != "_" && chars.all(|c| c == '_' || c.is_ascii_alphanumeric())
}

/// Builds a [`Model`] step by step, checking each step.
///
/// Every method that adds something checks it at once and returns an error that says what is
/// wrong; a model that [`ModelBuilder::build`] accepts is complete and consistent. Names share one
/// namespace (parameters, coordinates, inputs, disturbance channels, definitions); body names have
/// their own. `t` is time.
#[derive(Clone, Debug)]
pub struct ModelBuilder {
    name: String,
    doc: String,
    scope: Scope,
    params: Vec<Parameter>,
    coords: Vec<Coordinate>,
    inputs: Vec<Input>,
    outputs: Vec<usize>,
    definitions: Vec<(String, Expr)>,
    domain: Vec<Expr>,
    kinetic: Option<Expr>,
    potential: Option<Expr>,
    bodies: Vec<Body>,
    gravity: Option<Vec<Expr>>,
    rayleigh: Vec<Expr>,
    rayleigh_given: bool,
    friction_on: Vec<usize>,
    forces: Vec<(usize, Expr)>,
    disturbances: Vec<Disturbance>,
}

impl ModelBuilder {
    /// An empty model called `name` (an identifier: it names the generated module).
    pub fn new(name: &str) -> ModelBuilder {
        ModelBuilder {
            name: name.to_string(),
            doc: String::new(),
            scope: Scope::new(),
            params: Vec::new(),
            coords: Vec::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            definitions: Vec::new(),
            domain: Vec::new(),
            kinetic: None,
            potential: None,
            bodies: Vec::new(),
            gravity: None,
            rayleigh: Vec::new(),
            rayleigh_given: false,
            friction_on: Vec::new(),
            forces: Vec::new(),
            disturbances: Vec::new(),
        }
    }

    /// Sets the model's documentation.
    pub fn doc(&mut self, text: &str) -> &mut Self {
        self.doc = text.to_string();
        self
    }

    /// The names declared so far, with what they stand for.
    pub fn scope(&self) -> &Scope {
        &self.scope
    }

    /// Declares a parameter with its default value, unit (free text) and description.
    pub fn param(
        &mut self,
        name: &str,
        default: Rational,
        unit: &str,
        description: &str,
    ) -> Result<Symbol, ModelError> {
        Ok(self.try_param(name, default, unit, description)?)
    }

    /// Declares the next generalized coordinate (the order of declaration is the order of q).
    pub fn coord(&mut self, name: &str) -> Result<Symbol, ModelError> {
        Ok(self.try_coord(name, "")?)
    }

    /// [`coord`](Self::coord) with the coordinate's unit (e.g. `"m"`, `"rad"`), which the
    /// generated `ModelInfo` carries for axis labels and tables.
    pub fn coord_with_unit(&mut self, name: &str, unit: &str) -> Result<Symbol, ModelError> {
        Ok(self.try_coord(name, unit)?)
    }

    /// Declares a control input acting as a generalized force on the coordinate `coord`.
    pub fn input(&mut self, name: &str, coord: &str) -> Result<Symbol, ModelError> {
        Ok(self.try_input(name, Some(coord), "")?)
    }

    /// [`input`](Self::input) with the input's unit (e.g. `"N"`), for labels.
    pub fn input_with_unit(
        &mut self,
        name: &str,
        coord: &str,
        unit: &str,
    ) -> Result<Symbol, ModelError> {
        Ok(self.try_input(name, Some(coord), unit)?)
    }

    /// Declares a control input that acts only through the generalized forces that use it
    /// ([`force`](Self::force)): a thrust whose direction turns with the body, say. A model with
    /// such inputs is linearized through the blocks of (21), `u = H11^-1 (v - H12)`.
    pub fn free_input(&mut self, name: &str, unit: &str) -> Result<Symbol, ModelError> {
        Ok(self.try_input(name, None, unit)?)
    }

    /// Makes the coordinate `coord` the next tracked output.
    pub fn output(&mut self, coord: &str) -> Result<(), ModelError> {
        Ok(self.try_output(coord)?)
    }

    /// Names an intermediate expression; returns `value`, which is what the name stands for.
    pub fn define(&mut self, name: &str, value: Expr) -> Result<Expr, ModelError> {
        Ok(self.try_define(name, value)?)
    }

    /// Adds a condition of the model's domain: `positive` must stay positive.
    pub fn domain(&mut self, positive: Expr) -> Result<(), ModelError> {
        Ok(self.try_domain(positive)?)
    }

    /// Gives the kinetic energy T(q, q') directly (form (a)).
    pub fn kinetic(&mut self, t: Expr) -> Result<(), ModelError> {
        Ok(self.try_kinetic(t)?)
    }

    /// Gives the potential energy V(q) directly (form (a)); with bodies, a potential added to the
    /// gravitational one (springs, ...).
    pub fn potential(&mut self, v: Expr) -> Result<(), ModelError> {
        Ok(self.try_potential(v)?)
    }

    /// Adds a point mass at `position` (form (b)).
    pub fn point_body(
        &mut self,
        name: &str,
        mass: Expr,
        position: &[Expr],
    ) -> Result<(), ModelError> {
        Ok(self.try_point_body(name, mass, position)?)
    }

    /// Adds a line body (form (b)): the points at `var` in `[lower, upper]`, with mass `density`
    /// per unit of `var`, are at `position`. `var` is a [`Symbol::free`] symbol; position and
    /// density must be polynomials in it, so that the energies integrate exactly.
    pub fn line_body(
        &mut self,
        name: &str,
        var: Symbol,
        lower: Expr,
        upper: Expr,
        density: Expr,
        position: &[Expr],
    ) -> Result<(), ModelError> {
        Ok(self.try_line_body(name, var, lower, upper, density, position)?)
    }

    /// Sets the gravitational acceleration vector, of the same dimension as the bodies' positions.
    pub fn gravity(&mut self, g: &[Expr]) -> Result<(), ModelError> {
        Ok(self.try_gravity(g)?)
    }

    /// Adds viscous friction on `coord`: `c q'^2 / 2` in the Rayleigh function, i.e. the
    /// generalized force `-c q'`.
    pub fn friction(&mut self, coord: &str, c: Expr) -> Result<(), ModelError> {
        Ok(self.try_friction(coord, c)?)
    }

    /// Adds a Rayleigh dissipation function R(q, q'); the generalized forces are `-dR/dq'`.
    pub fn rayleigh(&mut self, r: Expr) -> Result<(), ModelError> {
        Ok(self.try_rayleigh(r)?)
    }

    /// Adds a generalized force on `coord`, a function of q, q', t, parameters and inputs.
    pub fn force(&mut self, coord: &str, f: Expr) -> Result<(), ModelError> {
        Ok(self.try_force(coord, f)?)
    }

    /// Adds a disturbance channel on `coord`, named `v_<coord>`.
    pub fn disturbance(&mut self, coord: &str) -> Result<Symbol, ModelError> {
        Ok(self.try_disturbance(None, coord)?)
    }

    /// Adds a disturbance channel on `coord` with a name of its own.
    pub fn named_disturbance(&mut self, name: &str, coord: &str) -> Result<Symbol, ModelError> {
        Ok(self.try_disturbance(Some(name), coord)?)
    }

    /// The time derivative `der(e)`, refusing what is surely a mistake: the derivative of something
    /// constant in time (`der(m)` of a parameter), of an input or disturbance, or of an
    /// acceleration.
    pub fn der(&self, e: Expr) -> Result<Expr, ModelError> {
        Ok(der_checked(e)?)
    }

    /// Checks that the model is complete and returns it.
    pub fn build(self) -> Result<Model, ModelError> {
        Ok(self.try_build()?)
    }

    // The checks, with what each error is about (for the parser's spans).

    fn check_name(&self, name: &str) -> Result<(), Issue> {
        if !is_identifier(name) {
            return Err(Issue::new(
                Culprit::Name,
                format!("`{name}` is not a valid name (letters, digits and `_`)"),
            ));
        }
        if KEYWORDS.contains(&name) {
            return Err(Issue::new(
                Culprit::Name,
                format!("`{name}` is a Rust keyword and cannot be a name"),
            ));
        }
        if FUNCTIONS.contains(&name) {
            return Err(Issue::new(
                Culprit::Name,
                format!("`{name}` is the name of a function and cannot name anything else"),
            ));
        }
        if name == TIME {
            return Err(Issue::new(
                Culprit::Name,
                "`t` is time and cannot be declared",
            ));
        }
        if let Some(b) = self.scope.get(name) {
            return Err(Issue::new(
                Culprit::Duplicate,
                format!("`{name}` is already declared as {}", b.describe()),
            ));
        }
        Ok(())
    }

    /// The index of coordinate `name`, or an error about the call's target.
    /// `rule` is the sentence the error message starts with: "an output must be a coordinate".
    fn target(&self, name: &str, rule: &str) -> Result<usize, Issue> {
        if let Some(i) = self.coords.iter().position(|c| c.name == name) {
            return Ok(i);
        }
        let message = match self.scope.get(name) {
            Some(b) => format!("{rule}, but `{name}` is {}", b.describe()),
            None => format!(
                "{rule}, but `{name}` is not a declared coordinate{}",
                did_you_mean(name, self.coords.iter().map(|c| c.name.as_str()))
            ),
        };
        Err(Issue::new(Culprit::Target, message))
    }

    fn is_declared(&self, s: Symbol) -> bool {
        let binding = match s.kind() {
            SymbolKind::Coordinate { .. } => s.base_coordinate().and_then(Binding::of_symbol),
            _ => Binding::of_symbol(s),
        };
        match binding {
            Some(Binding::Variable(_)) => false,
            Some(b) => self.scope.get(&s.name()) == Some(b),
            None => false,
        }
    }

    /// Checks the symbols of `e` against `allowed`; `rule` says what `what` may depend on.
    fn check(&self, e: Expr, what: &str, allowed: Allowed, rule: &str) -> Result<(), Issue> {
        for s in free_symbols(e) {
            if s.kind() == SymbolKind::Free {
                if allowed.var == Some(s) {
                    continue;
                }
                return Err(Issue::new(
                    Culprit::Symbol(s),
                    format!("{what} uses `{}`, which is not defined here", s.name()),
                ));
            }
            if !self.is_declared(s) && s.kind() != SymbolKind::Time {
                return Err(Issue::new(
                    Culprit::Symbol(s),
                    format!(
                        "{what} uses {}, which is not declared in this model",
                        describe_symbol(s)
                    ),
                ));
            }
            let ok = match s.kind() {
                SymbolKind::Parameter => true,
                SymbolKind::Time => allowed.time,
                SymbolKind::Coordinate { order: 0 } => allowed.coords,
                SymbolKind::Coordinate { order: 1 } => allowed.velocities,
                SymbolKind::Coordinate { .. } => allowed.accelerations,
                SymbolKind::Input => allowed.inputs,
                SymbolKind::Disturbance => allowed.disturbances,
                SymbolKind::Free => false,
            };
            if !ok {
                return Err(Issue::new(
                    Culprit::Symbol(s),
                    format!("{what} depends on {}, but {rule}", describe_symbol(s)),
                ));
            }
        }
        Ok(())
    }

    pub(crate) fn try_param(
        &mut self,
        name: &str,
        default: Rational,
        unit: &str,
        description: &str,
    ) -> Result<Symbol, Issue> {
        self.check_name(name)?;
        let symbol = Symbol::parameter(name);
        self.scope.insert(name, Binding::Parameter(symbol));
        self.params.push(Parameter {
            symbol,
            name: name.to_string(),
            default,
            unit: unit.to_string(),
            description: description.to_string(),
        });
        Ok(symbol)
    }

    pub(crate) fn try_coord(&mut self, name: &str, unit: &str) -> Result<Symbol, Issue> {
        self.check_name(name)?;
        let symbol = Symbol::coordinate(name);
        self.scope.insert(name, Binding::Coordinate(symbol));
        self.coords.push(Coordinate {
            symbol,
            name: name.to_string(),
            unit: unit.to_string(),
        });
        Ok(symbol)
    }

    pub(crate) fn try_input(
        &mut self,
        name: &str,
        coord: Option<&str>,
        unit: &str,
    ) -> Result<Symbol, Issue> {
        self.check_name(name)?;
        let coordinate = match coord {
            Some(coord) => {
                let i = self.target(coord, &format!("input `{name}` must act on a coordinate"))?;
                if let Some(other) = self.inputs.iter().find(|inp| inp.coordinate == Some(i)) {
                    return Err(Issue::new(
                        Culprit::Target,
                        format!(
                            "`{coord}` is already driven by input `{}`; each coordinate takes at most one input",
                            other.name
                        ),
                    ));
                }
                Some(i)
            }
            None => None,
        };
        let symbol = Symbol::input(name);
        self.scope.insert(name, Binding::Input(symbol));
        self.inputs.push(Input {
            symbol,
            name: name.to_string(),
            coordinate,
            unit: unit.to_string(),
        });
        Ok(symbol)
    }

    pub(crate) fn try_output(&mut self, coord: &str) -> Result<(), Issue> {
        let i = self.target(coord, "an output must be a coordinate")?;
        if self.outputs.contains(&i) {
            return Err(Issue::new(
                Culprit::Target,
                format!("`{coord}` is already an output"),
            ));
        }
        self.outputs.push(i);
        Ok(())
    }

    pub(crate) fn try_define(&mut self, name: &str, value: Expr) -> Result<Expr, Issue> {
        self.check_name(name)?;
        self.check(
            value,
            &format!("the definition of `{name}`"),
            Allowed::ANYTHING,
            "",
        )?;
        self.scope.insert(name, Binding::Definition(value));
        self.definitions.push((name.to_string(), value));
        Ok(value)
    }

    pub(crate) fn try_domain(&mut self, positive: Expr) -> Result<(), Issue> {
        self.check(
            positive,
            "a domain condition",
            Allowed::STATE,
            "the domain is a set of states: it depends on the parameters, coordinates and velocities only",
        )?;
        self.domain.push(positive);
        Ok(())
    }

    pub(crate) fn try_kinetic(&mut self, t: Expr) -> Result<(), Issue> {
        if self.kinetic.is_some() {
            return Err(Issue::new(
                Culprit::Item,
                "the kinetic energy is given twice",
            ));
        }
        if let Some(b) = self.bodies.first() {
            return Err(Issue::new(
                Culprit::Item,
                format!(
                    "the energy is given twice: the kinetic energy is given directly, but it is also derived from body `{}`; \
                     use either `kinetic` and `potential`, or bodies and `gravity`",
                    b.name()
                ),
            ));
        }
        self.check(
            t,
            "the kinetic energy",
            Allowed::STATE,
            "the kinetic energy is a function of the parameters, coordinates and velocities only",
        )?;
        self.kinetic = Some(t);
        Ok(())
    }

    pub(crate) fn try_potential(&mut self, v: Expr) -> Result<(), Issue> {
        if self.potential.is_some() {
            return Err(Issue::new(
                Culprit::Item,
                "the potential energy is given twice",
            ));
        }
        self.check(
            v,
            "the potential energy",
            Allowed::CONFIGURATION,
            "the potential energy is a function of the parameters and coordinates only",
        )?;
        self.potential = Some(v);
        Ok(())
    }

    fn check_new_body(&self, name: &str, position: &[Expr]) -> Result<(), Issue> {
        if !is_identifier(name) || KEYWORDS.contains(&name) {
            return Err(Issue::new(
                Culprit::Name,
                format!("`{name}` is not a valid body name"),
            ));
        }
        if self.bodies.iter().any(|b| b.name() == name) {
            return Err(Issue::new(
                Culprit::Duplicate,
                format!("there is already a body called `{name}`"),
            ));
        }
        if self.kinetic.is_some() {
            return Err(Issue::new(
                Culprit::Item,
                format!(
                    "the energy is given twice: body `{name}` would derive the kinetic energy, but it is also given \
                     directly (`kinetic`); use either `kinetic` and `potential`, or bodies and `gravity`"
                ),
            ));
        }
        if !(1..=3).contains(&position.len()) {
            return Err(Issue::new(
                Culprit::Position,
                format!(
                    "the position of body `{name}` has {} components; it must have 1, 2 or 3",
                    position.len()
                ),
            ));
        }
        if let Some(other) = self.bodies.first()
            && other.position().len() != position.len()
        {
            return Err(Issue::new(
                Culprit::Position,
                format!(
                    "the position of body `{name}` is {}-dimensional, but that of body `{}` is {}-dimensional",
                    position.len(),
                    other.name(),
                    other.position().len()
                ),
            ));
        }
        if let Some(g) = &self.gravity
            && g.len() != position.len()
        {
            return Err(Issue::new(
                Culprit::Position,
                format!(
                    "the position of body `{name}` is {}-dimensional, but gravity is {}-dimensional",
                    position.len(),
                    g.len()
                ),
            ));
        }
        Ok(())
    }

    pub(crate) fn try_point_body(
        &mut self,
        name: &str,
        mass: Expr,
        position: &[Expr],
    ) -> Result<(), Issue> {
        self.check_new_body(name, position)?;
        self.check(
            mass,
            &format!("the mass of body `{name}`"),
            Allowed::CONSTANT,
            "a mass is a function of the parameters only",
        )?;
        for &r in position {
            self.check(
                r,
                &format!("the position of body `{name}`"),
                Allowed::CONFIGURATION,
                "a position is a function of the parameters and coordinates only",
            )?;
        }
        self.bodies.push(Body::Point {
            name: name.to_string(),
            mass,
            position: position.to_vec(),
        });
        Ok(())
    }

    pub(crate) fn try_line_body(
        &mut self,
        name: &str,
        var: Symbol,
        lower: Expr,
        upper: Expr,
        density: Expr,
        position: &[Expr],
    ) -> Result<(), Issue> {
        self.check_new_body(name, position)?;
        let v = var.name();
        if var.kind() != SymbolKind::Free {
            return Err(Issue::new(
                Culprit::Variable,
                format!(
                    "the variable of body `{name}` must be a free symbol (`Symbol::free`), not {}",
                    describe_symbol(var)
                ),
            ));
        }
        if let Some(b) = self.scope.get(&v) {
            return Err(Issue::new(
                Culprit::Variable,
                format!(
                    "the variable `{v}` of body `{name}` would hide {} of the same name; pick another",
                    b.describe()
                ),
            ));
        }
        for (bound, which) in [(lower, "lower"), (upper, "upper")] {
            if symbolic::depends_on(bound, var) {
                return Err(Issue::new(
                    Culprit::Symbol(var),
                    format!("the {which} end of body `{name}` depends on its own variable `{v}`"),
                ));
            }
            self.check(
                bound,
                &format!("the {which} end of body `{name}`"),
                Allowed::CONSTANT,
                "the ends of a line body are functions of the parameters only",
            )?;
        }
        let on_var = Allowed {
            var: Some(var),
            ..Allowed::CONSTANT
        };
        self.check(
            density,
            &format!("the density of body `{name}`"),
            on_var,
            &format!("a density is a function of the parameters and of `{v}` only"),
        )?;
        if let Err(e) = polynomial_coefficients(density, var) {
            return Err(Issue::new(
                Culprit::Item,
                format!(
                    "the density of body `{name}` must be a polynomial in `{v}` so that it integrates exactly: {e}"
                ),
            ));
        }
        let on_var = Allowed {
            var: Some(var),
            ..Allowed::CONFIGURATION
        };
        for (i, &r) in position.iter().enumerate() {
            self.check(
                r,
                &format!("the position of body `{name}`"),
                on_var,
                &format!(
                    "a position is a function of the parameters, the coordinates and `{v}` only"
                ),
            )?;
            if let Err(e) = polynomial_coefficients(r, var) {
                return Err(Issue::new(
                    Culprit::Component(i),
                    format!(
                        "the position of body `{name}` must be a polynomial in `{v}` so that the energies integrate \
                         exactly, but component {} is not: {e}",
                        i + 1
                    ),
                ));
            }
        }
        self.bodies.push(Body::Line {
            name: name.to_string(),
            var,
            lower,
            upper,
            density,
            position: position.to_vec(),
        });
        Ok(())
    }

    pub(crate) fn try_gravity(&mut self, g: &[Expr]) -> Result<(), Issue> {
        if self.gravity.is_some() {
            return Err(Issue::new(Culprit::Item, "gravity is given twice"));
        }
        if let Some(b) = self.bodies.first()
            && b.position().len() != g.len()
        {
            return Err(Issue::new(
                Culprit::Item,
                format!(
                    "gravity is {}-dimensional, but the position of body `{}` is {}-dimensional",
                    g.len(),
                    b.name(),
                    b.position().len()
                ),
            ));
        }
        if !(1..=3).contains(&g.len()) {
            return Err(Issue::new(
                Culprit::Item,
                format!("gravity has {} components; it must have 1, 2 or 3", g.len()),
            ));
        }
        for &c in g {
            self.check(
                c,
                "gravity",
                Allowed::CONSTANT,
                "gravity is a function of the parameters only",
            )?;
        }
        self.gravity = Some(g.to_vec());
        Ok(())
    }

    pub(crate) fn try_friction(&mut self, coord: &str, c: Expr) -> Result<(), Issue> {
        let i = self.target(coord, "friction acts on a coordinate")?;
        if self.friction_on.contains(&i) {
            return Err(Issue::new(
                Culprit::Target,
                format!("the friction on `{coord}` is given twice"),
            ));
        }
        self.check(
            c,
            &format!("the friction coefficient of `{coord}`"),
            Allowed::CONFIGURATION,
            "a friction coefficient is a function of the parameters and coordinates only",
        )?;
        self.friction_on.push(i);
        let v = self.coords[i].velocity().expr();
        self.rayleigh
            .push(product([Rational::HALF.into(), c, v.powi(2)]));
        Ok(())
    }

    pub(crate) fn try_rayleigh(&mut self, r: Expr) -> Result<(), Issue> {
        if self.rayleigh_given {
            return Err(Issue::new(
                Culprit::Item,
                "the Rayleigh function is given twice",
            ));
        }
        self.check(
            r,
            "the Rayleigh function",
            Allowed::STATE,
            "the Rayleigh function is a function of the parameters, coordinates and velocities only",
        )?;
        self.rayleigh_given = true;
        self.rayleigh.push(r);
        Ok(())
    }

    pub(crate) fn try_force(&mut self, coord: &str, f: Expr) -> Result<(), Issue> {
        let i = self.target(coord, "a generalized force acts on a coordinate")?;
        if self.forces.iter().any(|&(j, _)| j == i) {
            return Err(Issue::new(
                Culprit::Target,
                format!("the force on `{coord}` is given twice"),
            ));
        }
        let allowed = Allowed {
            time: true,
            inputs: true,
            ..Allowed::STATE
        };
        self.check(
            f,
            &format!("the force on `{coord}`"),
            allowed,
            "a generalized force depends on the parameters, coordinates, velocities, time and inputs only \
             (disturbance channels enter by themselves)",
        )?;
        self.forces.push((i, f));
        Ok(())
    }

    pub(crate) fn try_disturbance(
        &mut self,
        name: Option<&str>,
        coord: &str,
    ) -> Result<Symbol, Issue> {
        let i = self.target(coord, "a disturbance channel acts on a coordinate")?;
        if self.disturbances.iter().any(|d| d.coordinate == i) {
            return Err(Issue::new(
                Culprit::Target,
                format!("`{coord}` already has a disturbance channel"),
            ));
        }
        let name = name.map_or_else(|| format!("v_{coord}"), str::to_string);
        self.check_name(&name)?;
        let symbol = Symbol::disturbance(&name);
        self.scope.insert(&name, Binding::Disturbance(symbol));
        self.disturbances.push(Disturbance {
            symbol,
            coordinate: i,
        });
        Ok(symbol)
    }

    pub(crate) fn try_build(self) -> Result<Model, Issue> {
        if !is_identifier(&self.name) || KEYWORDS.contains(&self.name.as_str()) {
            return Err(Issue::new(
                Culprit::Model,
                format!(
                    "`{}` is not a valid model name: it names the generated module",
                    self.name
                ),
            ));
        }
        if self.coords.is_empty() {
            return Err(Issue::new(
                Culprit::Model,
                "the model has no coordinates: add a `coords { ... }` section",
            ));
        }
        let energy = if self.bodies.is_empty() {
            if self.gravity.is_some() {
                return Err(Issue::new(
                    Culprit::Gravity,
                    "gravity acts on bodies, and this model has none; with `kinetic` and `potential`, \
                     the gravitational energy belongs in `potential`",
                ));
            }
            match (self.kinetic, self.potential) {
                (Some(kinetic), Some(potential)) => Energy::Direct { kinetic, potential },
                (Some(_), None) => {
                    return Err(Issue::new(
                        Culprit::Kinetic,
                        "the kinetic energy is given but the potential energy is missing; write `potential = 0;` if there is none",
                    ));
                }
                (None, Some(_)) => {
                    return Err(Issue::new(
                        Culprit::Potential,
                        "the potential energy is given but the kinetic energy is missing: add `kinetic = ...;` \
                         or describe the bodies (`body`, `point`) and `gravity`",
                    ));
                }
                (None, None) => {
                    return Err(Issue::new(
                        Culprit::Model,
                        "the model has no energy: give `kinetic = ...;` and `potential = ...;`, \
                         or the bodies (`body`, `point`) and `gravity`",
                    ));
                }
            }
        } else {
            let Some(gravity) = self.gravity else {
                let dim = self.bodies[0].position().len();
                let example = match dim {
                    1 => "[-g]",
                    2 => "[0, -g]",
                    _ => "[0, 0, -g]",
                };
                return Err(Issue::new(
                    Culprit::Body(0),
                    format!(
                        "the bodies need a gravity vector: add `gravity {example};` (all zeros for none)"
                    ),
                ));
            };
            Energy::Bodies {
                bodies: self.bodies,
                gravity,
                extra_potential: self.potential,
            }
        };
        for input in self.inputs.iter().filter(|i| i.coordinate.is_none()) {
            if !self
                .forces
                .iter()
                .any(|&(_, f)| depends_on(f, input.symbol))
            {
                return Err(Issue::new(
                    Culprit::Declared(input.symbol),
                    format!(
                        "input `{0}` acts on nothing: name the coordinate it drives (`{0} -> x`), or \
                         use it in `forces {{ }}`",
                        input.name
                    ),
                ));
            }
        }
        let rayleigh = (!self.rayleigh.is_empty()).then(|| sum(self.rayleigh));
        Ok(Model {
            name: self.name,
            doc: self.doc,
            params: self.params,
            coords: self.coords,
            inputs: self.inputs,
            outputs: self.outputs,
            definitions: self.definitions,
            domain: self.domain,
            energy,
            rayleigh,
            forces: self.forces,
            disturbances: self.disturbances,
        })
    }
}

/// `der(e)`, refusing the derivative of what does not change in time; see [`ModelBuilder::der`].
pub(crate) fn der_checked(e: Expr) -> Result<Expr, Issue> {
    if let Some(s) = e.as_symbol() {
        let why = match s.kind() {
            SymbolKind::Parameter => {
                Some("it is a parameter, constant in time, so its derivative is always 0")
            }
            SymbolKind::Input => Some("it is an input, whose derivative is not part of the model"),
            SymbolKind::Disturbance => {
                Some("it is a disturbance channel, whose derivative is not part of the model")
            }
            SymbolKind::Time => Some("the derivative of time is 1"),
            SymbolKind::Free => Some("it does not change in time"),
            SymbolKind::Coordinate { order: 2 } => {
                Some("it is an acceleration; the equations of motion are of second order")
            }
            SymbolKind::Coordinate { .. } => None,
        };
        if let Some(why) = why {
            return Err(Issue::new(
                Culprit::Item,
                format!("cannot take `der({})`: {why}", symbol_text(s)),
            ));
        }
    }
    let symbols = free_symbols(e);
    let varies = symbols
        .iter()
        .any(|s| matches!(s.kind(), SymbolKind::Coordinate { .. } | SymbolKind::Time));
    if !varies {
        return Err(Issue::new(
            Culprit::Item,
            format!(
                "cannot take `der({e})`: it does not change in time (it depends on no coordinate), so its derivative is always 0"
            ),
        ));
    }
    time_derivative(e).map_err(|err| {
        let DiffError::NoTimeDerivative { name, what } = &err;
        let culprit = symbols.iter().find(|s| s.name() == *name).map_or(Culprit::Item, |&s| Culprit::Symbol(s));
        Issue::new(culprit, format!("cannot take this derivative: the time derivative of `{name}` is not defined ({what})"))
    })
}
