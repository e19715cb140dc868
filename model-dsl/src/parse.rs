//! From model text to a checked [`Model`]: tokens (proc-macro2), syntax tree (syn, [`crate::syntax`]),
//! then lowering through the [`ModelBuilder`], with every error placed in the file.

use std::path::Path;
use std::str::FromStr;

use proc_macro2::TokenStream;
use rustc_hash::FxHashMap;
use symbolic::{Expr, Rational, Symbol, free_symbols};
use syn::parse::Parser;

use crate::builder::{Culprit, FUNCTIONS, Issue, ModelBuilder, der_checked};
use crate::error::{Location, ModelError};
use crate::model::Model;
use crate::scope::{Binding, Scope};
use crate::suggest::did_you_mean;
use crate::syntax::{self, Ast, BodyAst, Clause, Function, Item, ModelAst, Name, Op, ParamAst, Sp};

/// The model text, for turning spans into locations.
struct Source<'a> {
    file: &'a str,
    lines: Vec<&'a str>,
}

impl<'a> Source<'a> {
    fn new(text: &'a str, file: &'a str) -> Source<'a> {
        Source {
            file,
            lines: text
                .split('\n')
                .map(|l| l.strip_suffix('\r').unwrap_or(l))
                .collect(),
        }
    }

    fn line(&self, line: usize) -> &'a str {
        line.checked_sub(1)
            .and_then(|i| self.lines.get(i))
            .copied()
            .unwrap_or("")
    }

    /// The text from (line, column) to (line, column), columns in characters.
    fn text(&self, sp: Sp) -> String {
        let ((l0, c0), (l1, c1)) = (sp.lo, sp.hi);
        if l1 < l0 || (l1 == l0 && c1 <= c0) {
            return String::new();
        }
        let mut out = String::new();
        for l in l0..=l1 {
            let line = self.line(l);
            let from = if l == l0 { c0 } else { 0 };
            let to = if l == l1 { c1 } else { usize::MAX };
            out.extend(line.chars().skip(from).take(to.saturating_sub(from)));
            if l != l1 {
                out.push('\n');
            }
        }
        out
    }

    fn location(&self, sp: Sp) -> Location {
        Location {
            file: self.file.to_string(),
            line: sp.lo.0,
            column: sp.lo.1 + 1,
            text: self.text(sp),
            source_line: self.line(sp.lo.0).to_string(),
        }
    }

    fn error(&self, sp: Sp, message: impl Into<String>) -> ModelError {
        ModelError::at(message, self.location(sp))
    }

    fn syn_error(&self, e: &syn::Error) -> ModelError {
        self.error(Sp::of(e.span()), e.to_string())
    }
}

/// The first place each symbol appears in an expression, so that an error about a symbol can
/// point at it rather than at the whole expression.
#[derive(Default)]
struct Uses(Vec<(Symbol, Sp)>);

impl Uses {
    fn add(&mut self, s: Symbol, sp: Sp) {
        if !self.0.iter().any(|&(t, _)| t == s) {
            self.0.push((s, sp));
        }
    }

    fn add_all(&mut self, e: Expr, sp: Sp) {
        for s in free_symbols(e) {
            self.add(s, sp);
        }
    }

    fn find(&self, s: Symbol) -> Option<Sp> {
        self.0.iter().find(|&&(t, _)| t == s).map(|&(_, sp)| sp)
    }
}

/// What expressions may refer to while they are being lowered.
struct Env<'s> {
    scope: &'s Scope,
    /// A line body's variable, inside that body.
    local: Option<(&'s str, Symbol)>,
    /// Definitions that come later in the file, for "used before its definition".
    later: Option<&'s FxHashMap<String, Sp>>,
}

impl Env<'_> {
    fn lookup(&self, name: &str) -> Option<Binding> {
        match self.local {
            Some((n, s)) if n == name => Some(Binding::Variable(s)),
            _ => self.scope.get(name),
        }
    }
}

const SUPPORTED: &str = "sin, cos, tan, exp, ln, sqrt, atan2 and der";

fn literal(
    src: &Source,
    digits: &str,
    integer: bool,
    suffix: &str,
    sp: Sp,
) -> Result<Rational, ModelError> {
    if !suffix.is_empty() && suffix != "f64" && suffix != "f32" {
        return Err(src.error(
            sp,
            format!("bad number `{}`: a number cannot be followed by `{suffix}` (write `{digits} * {suffix}` for a product)", src.text(sp)),
        ));
    }
    let value = if integer {
        digits.parse::<i128>().ok().map(Rational::int)
    } else {
        Rational::from_decimal_str(digits)
    };
    value.ok_or_else(|| {
        src.error(sp, format!("bad number `{}`: it cannot be represented exactly (too many digits or too large an exponent)", src.text(sp)))
    })
}

fn lower(src: &Source, env: &Env, ast: &Ast, uses: &mut Uses) -> Result<Expr, ModelError> {
    Ok(match ast {
        Ast::Num {
            digits,
            integer,
            suffix,
            sp,
        } => symbolic::num(literal(src, digits, *integer, suffix, *sp)?),
        Ast::Name(n) => {
            let Some(b) = env.lookup(&n.text) else {
                return Err(unknown_name(src, env, n));
            };
            match b {
                Binding::Definition(e) => uses.add_all(e, n.sp),
                other => {
                    if let Some(s) = other.expr().as_symbol() {
                        uses.add(s, n.sp);
                    }
                }
            }
            b.expr()
        }
        Ast::Neg { inner, .. } => -lower(src, env, inner, uses)?,
        Ast::Paren { inner, .. } => lower(src, env, inner, uses)?,
        Ast::Bin { op, lhs, rhs } => {
            let (a, b) = (lower(src, env, lhs, uses)?, lower(src, env, rhs, uses)?);
            match op {
                Op::Add => a + b,
                Op::Sub => a - b,
                Op::Mul => a * b,
                Op::Div => a / b,
                Op::Pow => a.pow(b),
            }
        }
        Ast::Call { func, args, sp } => {
            let arity = match func.text.as_str() {
                "sin" | "cos" | "tan" | "exp" | "ln" | "sqrt" | "der" => 1,
                "atan2" => 2,
                other => return Err(unknown_function(src, env, func, other)),
            };
            if args.len() != arity {
                let plural = if arity == 1 { "argument" } else { "arguments" };
                let given = match args.len() {
                    0 => "none was given".to_string(),
                    1 => "1 was given".to_string(),
                    n => format!("{n} were given"),
                };
                return Err(src.error(
                    *sp,
                    format!("`{}` takes {arity} {plural}, but {given}", func.text),
                ));
            }
            let mut values = Vec::with_capacity(args.len());
            for a in args {
                values.push(lower(src, env, a, uses)?);
            }
            let x = values[0];
            match func.text.as_str() {
                "sin" => x.sin(),
                "cos" => x.cos(),
                "tan" => x.tan(),
                "exp" => x.exp(),
                "ln" => x.ln(),
                "sqrt" => x.sqrt(),
                "atan2" => symbolic::atan2(x, values[1]),
                _ => {
                    let d = der_checked(x).map_err(|i| src.error(*sp, i.message))?;
                    uses.add_all(d, *sp);
                    d
                }
            }
        }
    })
}

fn unknown_name(src: &Source, env: &Env, n: &Name) -> ModelError {
    if FUNCTIONS.contains(&n.text.as_str()) {
        return src.error(
            n.sp,
            format!("`{0}` is a function: call it as `{0}(...)`", n.text),
        );
    }
    if let Some(sp) = env.later.and_then(|l| l.get(&n.text)) {
        return src.error(
            n.sp,
            format!(
                "`{}` is used before its definition on line {}: a definition may use only what comes before it",
                n.text, sp.lo.0
            ),
        );
    }
    let mut known: Vec<&str> = env.scope.names().collect();
    if let Some((local, _)) = env.local {
        known.push(local);
    }
    src.error(
        n.sp,
        format!("unknown name `{}`{}", n.text, did_you_mean(&n.text, known)),
    )
}

fn unknown_function(src: &Source, env: &Env, func: &Name, name: &str) -> ModelError {
    if let Some(b) = env.lookup(name) {
        return src.error(
            func.sp,
            format!("`{name}` is {}, not a function", b.describe()),
        );
    }
    let hint = match name {
        "log" => "; did you mean `ln`?".to_string(),
        "pow" => "; write powers as `a^b`".to_string(),
        "abs" | "sign" | "min" | "max" => {
            " (it is not smooth, and equations of motion need derivatives)".to_string()
        }
        _ => did_you_mean(name, FUNCTIONS),
    };
    src.error(
        func.sp,
        format!("unsupported function `{name}`: the functions are {SUPPORTED}{hint}"),
    )
}

/// Whether an expression refers to any name (function names aside).
fn mentions_a_name(ast: &Ast) -> bool {
    match ast {
        Ast::Num { .. } => false,
        Ast::Name(_) => true,
        Ast::Call { args, .. } => args.iter().any(mentions_a_name),
        Ast::Neg { inner, .. } | Ast::Paren { inner, .. } => mentions_a_name(inner),
        Ast::Bin { lhs, rhs, .. } => mentions_a_name(lhs) || mentions_a_name(rhs),
    }
}

/// Lowers a model's syntax tree through the builder, attaching spans to the builder's errors.
struct Lowering<'a> {
    src: &'a Source<'a>,
    b: ModelBuilder,
    /// Where each name was declared, for "already declared (line N)".
    declared: FxHashMap<String, Sp>,
    /// Every definition's name and place; entries are removed as the definitions are reached.
    later: FxHashMap<String, Sp>,
    model_sp: Sp,
    body_sps: Vec<Sp>,
    gravity_sp: Option<Sp>,
    kinetic_sp: Option<Sp>,
    potential_sp: Option<Sp>,
}

impl<'a> Lowering<'a> {
    fn expr(
        &self,
        ast: &Ast,
        local: Option<(&str, Symbol)>,
        uses: &mut Uses,
    ) -> Result<Expr, ModelError> {
        let env = Env {
            scope: self.b.scope(),
            local,
            later: Some(&self.later),
        };
        lower(self.src, &env, ast, uses)
    }

    /// Places a builder error: `name` is the declared name (if any), `target` the coordinate the
    /// item refers to, `item` the fallback.
    fn place(
        &self,
        issue: Issue,
        item: Sp,
        name: Option<&Name>,
        target: Option<&Name>,
        uses: &Uses,
    ) -> ModelError {
        let Issue {
            mut message,
            culprit,
        } = issue;
        let sp = match culprit {
            Culprit::Name => name.map_or(item, |n| n.sp),
            Culprit::Duplicate => {
                if let Some(n) = name
                    && let Some(first) = self.declared.get(&n.text)
                {
                    message.push_str(&format!(" (on line {})", first.lo.0));
                }
                name.map_or(item, |n| n.sp)
            }
            Culprit::Target => target.map_or(item, |n| n.sp),
            Culprit::Declared(s) => self.declared.get(&s.name()).copied().unwrap_or(item),
            Culprit::Symbol(s) => uses.find(s).unwrap_or(item),
            Culprit::Model => self.model_sp,
            Culprit::Body(i) => self.body_sps.get(i).copied().unwrap_or(self.model_sp),
            Culprit::Gravity => self.gravity_sp.unwrap_or(self.model_sp),
            Culprit::Kinetic => self.kinetic_sp.unwrap_or(self.model_sp),
            Culprit::Potential => self.potential_sp.unwrap_or(self.model_sp),
            Culprit::Item | Culprit::Variable | Culprit::Component(_) | Culprit::Position => item,
        };
        self.src.error(sp, message)
    }

    fn declare(&mut self, name: &Name) {
        self.declared.entry(name.text.clone()).or_insert(name.sp);
    }

    fn param(&mut self, p: &ParamAst) -> Result<(), ModelError> {
        let empty = Scope::new();
        let env = Env {
            scope: &empty,
            local: None,
            later: None,
        };
        if mentions_a_name(&p.default) {
            return Err(self.src.error(
                p.default.sp(),
                format!(
                    "the default value of `{}` must be a number, not an expression of other names",
                    p.name.text
                ),
            ));
        }
        let value = lower(self.src, &env, &p.default, &mut Uses::default())?;
        let Some(default) = value.as_num() else {
            return Err(self.src.error(
                p.default.sp(),
                format!(
                    "the default value of `{}` must be an exact number, but `{value}` is not",
                    p.name.text
                ),
            ));
        };
        let unit = self.unit_text(p.unit);
        let description = p
            .description
            .clone()
            .unwrap_or_else(|| p.doc.trim().to_string());
        let item = p.name.sp;
        self.b
            .try_param(&p.name.text, default, &unit, &description)
            .map_err(|i| self.place(i, item, Some(&p.name), None, &Uses::default()))?;
        self.declare(&p.name);
        Ok(())
    }

    /// The text of a bracketed unit, brackets dropped and spaces normalized (`[m / s^2]`).
    fn unit_text(&self, unit: Option<Sp>) -> String {
        unit.map_or(String::new(), |sp| {
            let text = self.src.text(sp);
            let inner = text.trim().trim_start_matches('[').trim_end_matches(']');
            inner.split_whitespace().collect::<Vec<_>>().join(" ")
        })
    }

    fn declarations(&mut self, items: &[Item]) -> Result<(), ModelError> {
        let none = Uses::default();
        if !items.iter().any(|i| matches!(i, Item::Coords(_))) {
            return Err(self.src.error(
                self.model_sp,
                "missing section `coords`: declare the generalized coordinates, as in `coords { x, theta }`",
            ));
        }
        for item in items {
            if let Item::Params(ps) = item {
                for p in ps {
                    self.param(p)?;
                }
            }
        }
        for item in items {
            if let Item::Coords(cs) = item {
                for (c, unit) in cs {
                    let unit = self.unit_text(*unit);
                    self.b
                        .try_coord(&c.text, &unit)
                        .map_err(|i| self.place(i, c.sp, Some(c), None, &none))?;
                    self.declare(c);
                }
            }
        }
        for item in items {
            if let Item::Inputs(is) = item {
                for (name, unit, target) in is {
                    let unit = self.unit_text(*unit);
                    self.b
                        .try_input(&name.text, target.as_ref().map(|t| t.text.as_str()), &unit)
                        .map_err(|i| self.place(i, name.sp, Some(name), target.as_ref(), &none))?;
                    self.declare(name);
                }
            }
        }
        for item in items {
            if let Item::Disturbances(ds) = item {
                for (name, target) in ds {
                    let at = name.as_ref().unwrap_or(target);
                    self.b
                        .try_disturbance(name.as_ref().map(|n| n.text.as_str()), &target.text)
                        .map_err(|i| self.place(i, at.sp, Some(at), Some(target), &none))?;
                    if let Some(n) = name {
                        self.declare(n);
                    }
                }
            }
        }
        Ok(())
    }

    fn body(&mut self, body: &BodyAst) -> Result<(), ModelError> {
        let name = &body.name;
        let header = body.kw.sp.to(name.sp);
        let (mut mass, mut line, mut density, mut at) = (None, None, None, None);
        for clause in &body.clauses {
            let (kw, slot_taken) = match clause {
                Clause::Mass { kw, .. } => (kw, mass.replace(clause).is_some()),
                Clause::Line { kw, .. } => (kw, line.replace(clause).is_some()),
                Clause::Density { kw, .. } => (kw, density.replace(clause).is_some()),
                Clause::At { kw, .. } => (kw, at.replace(clause).is_some()),
            };
            if slot_taken {
                return Err(self.src.error(
                    kw.sp,
                    format!("`{}` is given twice in body `{}`", kw.text, name.text),
                ));
            }
        }
        let is_point = body.kw.text == "point";
        if let (Some(Clause::Line { kw, .. }), true) = (line, is_point) {
            return Err(self.src.error(
                kw.sp,
                format!(
                    "point `{}` cannot have a `line`: use `body` for a line body",
                    name.text
                ),
            ));
        }
        if let (Some(Clause::Mass { kw, .. }), Some(_)) = (mass, line) {
            return Err(self.src.error(
                kw.sp,
                format!(
                    "body `{}` has both a `mass` and a `line`: a line body's mass is its `density` integrated along the line",
                    name.text
                ),
            ));
        }
        if let (Some(Clause::Density { kw, .. }), None) = (density, line) {
            return Err(self.src.error(
                kw.sp,
                format!(
                    "`density` belongs to line bodies: body `{}` has no `line s in a .. b`",
                    name.text
                ),
            ));
        }
        let Some(Clause::At {
            components,
            sp: at_sp,
            ..
        }) = at
        else {
            return Err(self.src.error(
                name.sp,
                format!(
                    "body `{}` has no position: add `at [...];` with where its points are",
                    name.text
                ),
            ));
        };
        let mut uses = Uses::default();
        let result = match (mass, line) {
            (Some(Clause::Mass { value, .. }), _) => {
                let m = self.expr(value, None, &mut uses)?;
                let mut r = Vec::with_capacity(components.len());
                for c in components {
                    r.push(self.expr(c, None, &mut uses)?);
                }
                self.b.try_point_body(&name.text, m, &r)
            }
            (
                None,
                Some(Clause::Line {
                    var, lower, upper, ..
                }),
            ) => {
                if let Some(b) = self.b.scope().get(&var.text) {
                    return Err(self.src.error(
                        var.sp,
                        format!(
                            "the variable `{}` of body `{}` would hide {} of the same name; pick another",
                            var.text,
                            name.text,
                            b.describe()
                        ),
                    ));
                }
                let Some(Clause::Density { value: dens, .. }) = density else {
                    return Err(self.src.error(
                        name.sp,
                        format!("line body `{}` has no density: add `density ...;` (mass per unit of `{}`)", name.text, var.text),
                    ));
                };
                let s = Symbol::free(&var.text);
                let local = Some((var.text.as_str(), s));
                let lo = self.expr(lower, local, &mut uses)?;
                let hi = self.expr(upper, local, &mut uses)?;
                let d = self.expr(dens, local, &mut uses)?;
                let mut r = Vec::with_capacity(components.len());
                for c in components {
                    r.push(self.expr(c, local, &mut uses)?);
                }
                self.b.try_line_body(&name.text, s, lo, hi, d, &r)
            }
            _ => {
                let what = if is_point { "point" } else { "body" };
                let need = if is_point {
                    "a `mass ...;`".to_string()
                } else {
                    "either `mass ...;` (a point mass) or `line s in a .. b; density ...;` (a line body)".to_string()
                };
                return Err(self
                    .src
                    .error(name.sp, format!("{what} `{}` needs {need}", name.text)));
            }
        };
        result.map_err(|i| {
            let item = match i.culprit {
                Culprit::Component(k) => components.get(k).map_or(*at_sp, Ast::sp),
                Culprit::Variable => match line {
                    Some(Clause::Line { var, .. }) => var.sp,
                    _ => header,
                },
                Culprit::Position => *at_sp,
                _ => header,
            };
            self.place(i, item, Some(name), None, &uses)
        })?;
        self.body_sps.push(header);
        Ok(())
    }

    fn item(&mut self, item: &Item) -> Result<(), ModelError> {
        match item {
            Item::Params(_) | Item::Coords(_) | Item::Inputs(_) | Item::Disturbances(_) => {}
            Item::Outputs(os) => {
                for o in os {
                    self.b
                        .try_output(&o.text)
                        .map_err(|i| self.place(i, o.sp, None, Some(o), &Uses::default()))?;
                }
            }
            Item::Let { name, value } => {
                self.later.remove(&name.text);
                let mut uses = Uses::default();
                let e = self.expr(value, None, &mut uses)?;
                self.b
                    .try_define(&name.text, e)
                    .map_err(|i| self.place(i, value.sp(), Some(name), None, &uses))?;
                self.declare(name);
            }
            Item::Domain(conditions) => {
                for c in conditions {
                    let mut uses = Uses::default();
                    let (l, r) = (
                        self.expr(&c.lhs, None, &mut uses)?,
                        self.expr(&c.rhs, None, &mut uses)?,
                    );
                    let positive = if c.greater { l - r } else { r - l };
                    let whole = c.lhs.sp().to(c.rhs.sp());
                    self.b
                        .try_domain(positive)
                        .map_err(|i| self.place(i, whole, None, None, &uses))?;
                }
            }
            Item::Body(body) => self.body(body)?,
            Item::Gravity {
                kw,
                components,
                sp: vsp,
            } => {
                let mut uses = Uses::default();
                let mut g = Vec::with_capacity(components.len());
                for c in components {
                    g.push(self.expr(c, None, &mut uses)?);
                }
                let whole = kw.sp.to(*vsp);
                self.b
                    .try_gravity(&g)
                    .map_err(|i| self.place(i, whole, None, None, &uses))?;
                self.gravity_sp = Some(whole);
            }
            Item::Function { which, kw, value } => {
                let mut uses = Uses::default();
                let e = self.expr(value, None, &mut uses)?;
                let whole = kw.sp.to(value.sp());
                let result = match which {
                    Function::Kinetic => self.b.try_kinetic(e),
                    Function::Potential => self.b.try_potential(e),
                    Function::Rayleigh => self.b.try_rayleigh(e),
                };
                result.map_err(|i| {
                    let item = if i.culprit == Culprit::Item {
                        kw.sp
                    } else {
                        whole
                    };
                    self.place(i, item, None, None, &uses)
                })?;
                match which {
                    Function::Kinetic => self.kinetic_sp = Some(kw.sp),
                    Function::Potential => self.potential_sp = Some(kw.sp),
                    Function::Rayleigh => {}
                }
            }
            Item::Friction(entries) | Item::Forces(entries) => {
                let friction = matches!(item, Item::Friction(_));
                for (coord, value) in entries {
                    let mut uses = Uses::default();
                    let e = self.expr(value, None, &mut uses)?;
                    let result = if friction {
                        self.b.try_friction(&coord.text, e)
                    } else {
                        self.b.try_force(&coord.text, e)
                    };
                    result.map_err(|i| self.place(i, value.sp(), None, Some(coord), &uses))?;
                }
            }
        }
        Ok(())
    }
}

fn tokens(src: &Source, text: &str) -> Result<TokenStream, ModelError> {
    TokenStream::from_str(text).map_err(|e| match crate::lex::diagnose(text) {
        Some((sp, message)) => src.error(sp, message),
        None => src.error(Sp::of(e.span()), "cannot read the text as Rust tokens"),
    })
}

fn lower_model(src: &Source, ast: &ModelAst) -> Result<Model, ModelError> {
    let mut later = FxHashMap::default();
    for item in &ast.items {
        if let Item::Let { name, .. } = item {
            later.entry(name.text.clone()).or_insert(name.sp);
        }
    }
    let mut b = ModelBuilder::new(&ast.name.text);
    b.doc(&ast.doc);
    let mut l = Lowering {
        src,
        b,
        declared: FxHashMap::default(),
        later,
        model_sp: ast.name.sp,
        body_sps: Vec::new(),
        gravity_sp: None,
        kinetic_sp: None,
        potential_sp: None,
    };
    // Declarations first, wherever they stand, so that sections can come in any order; then
    // everything else in file order (definitions may use only earlier definitions).
    l.declarations(&ast.items)?;
    for item in &ast.items {
        l.item(item)?;
    }
    let b = std::mem::replace(&mut l.b, ModelBuilder::new(""));
    b.try_build()
        .map_err(|i| l.place(i, ast.name.sp, None, None, &Uses::default()))
}

/// Parses a model file's text. `file_name` is used in error locations only.
///
/// The text is `/// documentation` followed by `model name { ... }`; see the crate documentation
/// for the sections.
pub fn parse_model(source: &str, file_name: &str) -> Result<Model, ModelError> {
    let src = Source::new(source, file_name);
    let ts = tokens(&src, source)?;
    let ast = syntax::model.parse2(ts).map_err(|e| src.syn_error(&e))?;
    lower_model(&src, &ast)
}

/// Reads and parses a model file.
pub fn load_model(path: impl AsRef<Path>) -> Result<Model, ModelError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| {
        ModelError::plain(format!("cannot read model file `{}`: {e}", path.display()))
    })?;
    parse_model(&text, &path.display().to_string())
}

/// Parses one expression in the model syntax, with the names of `scope`: the inverse of
/// printing an [`Expr`] (for a scope that knows its symbols, `parse_expr(&e.to_string(), &scope)`
/// is `e` again).
pub fn parse_expr(text: &str, scope: &Scope) -> Result<Expr, ModelError> {
    let src = Source::new(text, "<expression>");
    let ts = tokens(&src, text)?;
    let ast = syntax::whole_expr
        .parse2(ts)
        .map_err(|e| src.syn_error(&e))?;
    let env = Env {
        scope,
        local: None,
        later: None,
    };
    lower(&src, &env, &ast, &mut Uses::default())
}
