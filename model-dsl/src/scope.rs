//! What the names in a model's expressions stand for.

use rustc_hash::FxHashMap;
use symbolic::{Expr, Symbol, SymbolKind};

use crate::model::Model;

/// What a name in an expression refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Binding {
    /// A parameter.
    Parameter(Symbol),
    /// A generalized coordinate.
    Coordinate(Symbol),
    /// A control input.
    Input(Symbol),
    /// A disturbance channel.
    Disturbance(Symbol),
    /// Time, `t`.
    Time(Symbol),
    /// A free variable: the arc parameter of a line body, inside that body.
    Variable(Symbol),
    /// A `let` definition, which stands for its value.
    Definition(Expr),
}

impl Binding {
    /// The binding of a symbol, by its kind; `None` for a coordinate's velocity or acceleration,
    /// which have no name of their own (they are written `der(x)`).
    pub fn of_symbol(s: Symbol) -> Option<Binding> {
        Some(match s.kind() {
            SymbolKind::Parameter => Binding::Parameter(s),
            SymbolKind::Coordinate { order: 0 } => Binding::Coordinate(s),
            SymbolKind::Coordinate { .. } => return None,
            SymbolKind::Input => Binding::Input(s),
            SymbolKind::Disturbance => Binding::Disturbance(s),
            SymbolKind::Time => Binding::Time(s),
            SymbolKind::Free => Binding::Variable(s),
        })
    }

    /// The expression the name stands for.
    pub fn expr(self) -> Expr {
        match self {
            Binding::Parameter(s)
            | Binding::Coordinate(s)
            | Binding::Input(s)
            | Binding::Disturbance(s)
            | Binding::Time(s)
            | Binding::Variable(s) => s.expr(),
            Binding::Definition(e) => e,
        }
    }

    /// "a parameter", "a coordinate", ...: for messages.
    pub fn describe(self) -> &'static str {
        match self {
            Binding::Parameter(_) => "a parameter",
            Binding::Coordinate(_) => "a coordinate",
            Binding::Input(_) => "an input",
            Binding::Disturbance(_) => "a disturbance channel",
            Binding::Time(_) => "time",
            Binding::Variable(_) => "a body's variable",
            Binding::Definition(_) => "a definition",
        }
    }
}

/// The names an expression may use, each bound to what it stands for; `t` is always time.
#[derive(Clone, Debug)]
pub struct Scope {
    names: FxHashMap<String, Binding>,
    order: Vec<String>,
}

impl Default for Scope {
    fn default() -> Self {
        Scope::new()
    }
}

/// The name of time in expressions.
pub const TIME: &str = "t";

impl Scope {
    /// A scope that knows only `t`.
    pub fn new() -> Scope {
        let mut s = Scope {
            names: FxHashMap::default(),
            order: Vec::new(),
        };
        s.insert(TIME, Binding::Time(Symbol::time()));
        s
    }

    /// Every name of a checked model: its parameters, coordinates, inputs, disturbance channels
    /// and definitions.
    pub fn of_model(model: &Model) -> Scope {
        let mut s = Scope::new();
        for p in &model.params {
            s.insert(&p.name, Binding::Parameter(p.symbol));
        }
        for c in &model.coords {
            s.insert(&c.name, Binding::Coordinate(c.symbol));
        }
        for i in &model.inputs {
            s.insert(&i.name, Binding::Input(i.symbol));
        }
        for d in &model.disturbances {
            s.insert(&d.symbol.name(), Binding::Disturbance(d.symbol));
        }
        for (name, value) in &model.definitions {
            s.insert(name, Binding::Definition(*value));
        }
        s
    }

    /// Binds `name`, returning what it was bound to before.
    pub fn insert(&mut self, name: &str, binding: Binding) -> Option<Binding> {
        let previous = self.names.insert(name.to_string(), binding);
        if previous.is_none() {
            self.order.push(name.to_string());
        }
        previous
    }

    /// Binds a symbol under its own name (see [`Binding::of_symbol`]); returns whether it could.
    pub fn insert_symbol(&mut self, s: Symbol) -> bool {
        match Binding::of_symbol(s) {
            Some(b) => {
                self.insert(&s.name(), b);
                true
            }
            None => false,
        }
    }

    /// What `name` stands for.
    pub fn get(&self, name: &str) -> Option<Binding> {
        self.names.get(name).copied()
    }

    /// The bound names, in the order they were first bound.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.order.iter().map(String::as_str)
    }
}
