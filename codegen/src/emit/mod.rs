//! Rust emission: expressions and straight-line programs to Rust functions, every
//! subexpression used more than once bound once with `let` (the hash-consed graph makes common
//! subexpressions plain to see: a node with two parents is one). A function is printed here whole,
//! as prettyplease prints it (doc comment, signature, unpacking, statements), with no `syn` tree:
//! the formatter only gets a statement the printer has not been taught, and the module's
//! scaffolding (`generate.rs`).
//!
//! [`walk`] finds the nodes a function shares and [`pairs`] the pairs of factors its products
//! share; the [`emitter`] writes each node as [`code`], which prints the function, broken by
//! [`layout`] where a signature or a statement is too long; [`ast`] builds the `syn` trees of
//! what the formatter gets.

mod code;
mod emitter;
mod layout;
mod pairs;
mod walk;

pub(crate) mod ast;

use std::rc::Rc;

use proc_macro2::{Ident, Span};
use rustc_hash::FxHashSet;
use symbolic::{Expr, Node, Rational, Symbol, SymbolKind, post_order};

use crate::program::Program;

use code::{Body, Code, Type};
use emitter::{Emitter, SUM};
use pairs::shared_pairs;
use walk::{NodeMap, NodeSet, Walk};

/// The shape of what a function returns.
#[derive(Clone, Debug)]
pub enum Output {
    /// One number.
    Scalar(Expr),
    /// `[f64; n]`.
    Vector(Vec<Expr>),
    /// `[[f64; c]; r]`, row-major.
    Matrix(Vec<Vec<Expr>>),
    /// A tuple of the above.
    Tuple(Vec<Output>),
}

impl Output {
    /// The same shape with `f` applied to every entry.
    pub fn map(&self, f: &mut impl FnMut(Expr) -> Expr) -> Output {
        match self {
            Output::Scalar(e) => Output::Scalar(f(*e)),
            Output::Vector(v) => Output::Vector(v.iter().map(|&e| f(e)).collect()),
            Output::Matrix(m) => Output::Matrix(
                m.iter()
                    .map(|r| r.iter().map(|&e| f(e)).collect())
                    .collect(),
            ),
            Output::Tuple(t) => Output::Tuple(t.iter().map(|o| o.map(f)).collect()),
        }
    }

    fn flatten(&self, out: &mut Vec<Expr>) {
        match self {
            Output::Scalar(e) => out.push(*e),
            Output::Vector(v) => out.extend(v),
            Output::Matrix(m) => m.iter().for_each(|r| out.extend(r)),
            Output::Tuple(t) => t.iter().for_each(|o| o.flatten(out)),
        }
    }

    fn ty(&self) -> Type {
        let array = |elem, n| Type::Array(Box::new(elem), n);
        match self {
            Output::Scalar(_) => F64,
            Output::Vector(v) => array(F64, v.len()),
            Output::Matrix(m) => array(array(F64, m.first().map_or(0, Vec::len)), m.len()),
            Output::Tuple(t) => Type::Tuple(t.iter().map(Output::ty).collect()),
        }
    }

    fn value(&self, em: &Emitter) -> Code {
        match self {
            Output::Scalar(e) => em.expr(*e),
            Output::Vector(v) => Code::Array(v.iter().map(|&e| em.expr(e)).collect()),
            Output::Matrix(m) => Code::Array(
                m.iter()
                    .map(|r| Code::Array(r.iter().map(|&e| em.expr(e)).collect()))
                    .collect(),
            ),
            Output::Tuple(t) => Code::Tuple(t.iter().map(|o| o.value(em)).collect()),
        }
    }
}

/// One array argument of a generated function: `name: &[f64; n]`, unpacked into the symbols.
#[derive(Clone, Debug)]
pub struct Arg {
    /// The argument's name.
    pub name: &'static str,
    /// The symbols of its elements, in order.
    pub symbols: Vec<Symbol>,
}

/// Everything needed to emit one function.
#[derive(Clone, Debug)]
pub struct FunctionSpec {
    /// The function's name.
    pub name: &'static str,
    /// Its doc comment (what it computes, with the paper's equation numbers).
    pub doc: String,
    /// The array arguments after `p: &Params`.
    pub args: Vec<Arg>,
    /// Temporaries computed before the outputs.
    pub program: Program,
    /// What it returns.
    pub output: Output,
    /// Domain constraints `(expression, text)`: each must be positive, else `OutOfDomain`.
    pub domain: Vec<(Expr, String)>,
}

/// Operation counts of one emitted function, before and after common-subexpression elimination.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct OpStats {
    /// The function's name.
    pub function: String,
    /// Arithmetic operations if every expression were written out as a tree.
    pub ops_tree: u64,
    /// Arithmetic operations in the emitted code, each shared node once (the comparisons of the
    /// checks are not among them).
    pub ops_emitted: u64,
    /// The comparisons the emitted code makes besides: one per domain constraint and checked pivot.
    pub checks: u64,
    /// Distinct nodes in the function's DAG.
    pub nodes: usize,
    /// `let` bindings emitted.
    pub lets: usize,
}

/// The arithmetic operations a node costs by itself (children not counted).
fn node_ops(e: Expr) -> u64 {
    e.with_node(|n| match n {
        Node::Num(_) | Node::Sym(_) => 0,
        Node::Add(ts) => ts.len() as u64 - 1,
        Node::Mul(fs) => fs.len() as u64 - 1,
        Node::Pow(_, x) => match x.as_num() {
            Some(r) if r.is_integer() => {
                let n = r.numer().unsigned_abs();
                // Square-and-multiply, plus a division for a negative power.
                (128 - n.leading_zeros() as u64).saturating_sub(1)
                    + u64::from(n.count_ones() > 1)
                    + u64::from(r.is_negative())
            }
            _ => 1,
        },
        Node::Call(..) | Node::Atan2(..) => 1,
    })
}

fn ident(s: &str) -> Ident {
    Ident::new(s, Span::call_site())
}

/// Whether a node is worth a `let` when shared: anything but a leaf or a negated leaf.
fn worth_binding(e: Expr) -> bool {
    e.with_node(|n| match n {
        Node::Num(_) | Node::Sym(_) => false,
        Node::Mul(fs) => {
            !(fs.len() == 2 && fs[0].as_num().is_some() && fs[1].as_symbol().is_some())
        }
        _ => true,
    })
}

/// The type of every number the generated functions take and return.
const F64: Type = Type::Named("f64", Vec::new());

/// Emits one function, returning `Result<_, error_type>` (a type's name): its text at the
/// module's indentation, formatted, and its operation counts.
pub(crate) fn function(spec: &FunctionSpec, error_type: &'static str) -> (String, OpStats) {
    let output = spec.output.map(&mut crate::simplify::for_emission);
    let mut outputs = Vec::new();
    output.flatten(&mut outputs);
    let temps: Vec<crate::program::Temp> = live_temps(&spec.program, &outputs)
        .into_iter()
        .map(|t| crate::program::Temp {
            value: crate::simplify::for_emission(t.value),
            ..t.clone()
        })
        .collect();
    let mut roots: Vec<Expr> = spec.domain.iter().map(|d| positivity_of(d.0)).collect();
    roots.extend(spec.program.checks.iter().map(|&c| positivity_of(c)));
    roots.extend(temps.iter().map(|t| t.value));
    roots.extend(&outputs);

    let order = post_order(&roots);
    let mut present = NodeSet::for_nodes(&order);
    order.iter().for_each(|&e| *present.get_mut(e) = true);
    let walk = Walk::new(&roots, &present, order.len());
    let counts = &walk.counts;
    // The order holds every node once: the symbols used, each once. Whether a symbol is used is
    // then whether its node is present, a look-up by index.
    let used: Vec<Symbol> = order.iter().filter_map(|e| e.as_symbol()).collect();
    let mut mentioned = used.clone();
    let is_used = |s: &Symbol, present: &NodeSet| present.get(s.expr());
    // Those used are in already: fewer repeats for the emitter to sort.
    let unused = |s: &Symbol| !is_used(s, &present);
    mentioned.extend(
        spec.args
            .iter()
            .flat_map(|a| a.symbols.iter().copied())
            .chain(temps.iter().map(|t| t.symbol))
            .filter(unused),
    );
    let shared = walk.nodes.iter().filter(|&&e| counts.get(e) >= 2).count();
    let mut em = Emitter::new(&mentioned, present);
    em.set_pairs(shared_pairs(&order, counts));
    // At most: the unpacking, a `let` per shared node and pair, a `let` and a check per
    // temporary, the other checks, and the result.
    let checks = spec.domain.len() + spec.program.checks.len();
    // A statement is a line of about half the width, with its indentation.
    let mut body = Body::with_capacity(
        (spec.args.len() + 2 + shared + em.pair_count() + 2 * temps.len() + checks) * 56,
    );
    // Unpack exactly the arguments and parameters the body uses.
    let mut params: Vec<String> = used
        .iter()
        .filter(|s| s.kind() == SymbolKind::Parameter)
        .map(|s| s.name())
        .collect();
    params.sort_unstable();
    let p_name: Rc<str> = Rc::from(if params.is_empty() { "_p" } else { "p" });
    if !params.is_empty() {
        body.unpack_struct("Params", &params, "p");
    }
    let mut inputs = vec![(
        p_name,
        Type::Ref(Box::new(Type::Named("Params", Vec::new()))),
    )];
    for a in &spec.args {
        let used_any = a.symbols.iter().any(|s| is_used(s, em.present()));
        let an: Rc<str> = if used_any {
            Rc::from(a.name)
        } else {
            Rc::from(format!("_{}", a.name).as_str())
        };
        let ty = Type::Array(Box::new(F64), a.symbols.len());
        inputs.push((an.clone(), Type::Ref(Box::new(ty))));
        if used_any {
            let names: Vec<Option<Rc<str>>> = a
                .symbols
                .iter()
                .map(|s| is_used(s, em.present()).then(|| em.symbol(*s)))
                .collect();
            body.unpack_array(&names, &an);
        }
    }
    let mut stats = OpStats {
        function: spec.name.to_string(),
        ..OpStats::default()
    };
    stats.nodes = order.len();
    stats.ops_tree = tree_ops(&roots, &order);

    // Shared subexpressions of a root are bound just before the root needs them. A node is visited
    // once for the whole function: if a later root needs it, it was shared, hence already bound.
    // A check's own expression is bound too when something else needs it (the domain's `sqrt(h2)`
    // is also the `sqrt` of every `1 / h`). The roots come in the order of `roots`, as the walk
    // took them.
    let mut segments = walk.segments();
    let mut bind_shared = |root: Expr, include_root: bool, em: &mut Emitter, body: &mut Body| {
        let nodes = segments.next().unwrap_or_default();
        debug_assert!(nodes.last().is_none_or(|&last| last == root));
        for &e in nodes {
            if (e != root || include_root) && counts.get(e) >= 2 && worth_binding(e) {
                let value = em.expr(e);
                em.take_pending(body);
                // A node that is exactly a shared pair already has the pair's name.
                if let Some(name) = value.as_var() {
                    em.set_name(e, name.clone());
                    continue;
                }
                let name = em.fresh_shared();
                body.bind(&name, value);
                em.set_name(e, name);
            }
        }
    };

    for (e, text) in &spec.domain {
        let e = positivity_of(*e);
        bind_shared(e, true, &mut em, &mut body);
        // A comparison binds more loosely than any arithmetic.
        let v = em.at(e, SUM);
        em.take_pending(&mut body);
        stats.checks += 1;
        body.check(v, "OutOfDomain", "constraint", text);
    }
    for &c in &spec.program.checks {
        let text = c.to_string();
        let c = positivity_of(c);
        bind_shared(c, true, &mut em, &mut body);
        let v = em.at(c, SUM);
        em.take_pending(&mut body);
        stats.checks += 1;
        body.check(v, "Singular", "pivot", &text);
    }
    let redundant = redundant_checks(spec, &temps);
    for t in &temps {
        bind_shared(t.value, false, &mut em, &mut body);
        let value = em.expr(t.value);
        em.take_pending(&mut body);
        // A temporary that is exactly a value already named (`cos(theta)`, bound for a domain
        // check) takes that name rather than a `let` of its own.
        if !t.must_be_positive
            && !t.must_be_nonzero
            && let Some(existing) = value.as_var()
        {
            em.set_name(t.symbol.expr(), existing.clone());
            continue;
        }
        let name = em.symbol(t.symbol);
        body.bind(&name, value);
        // Where the same value turns up again (`1 + Y^2 / h^2` in a pivot and in the Coriolis
        // terms), the temporary stands for it.
        if worth_binding(t.value) {
            em.name_if_unnamed(t.value, &name);
        }
        let checked = if t.must_be_nonzero {
            // `abs() > 0` fails for zero and for NaN alike.
            Some(Code::method(Code::Var(name.clone()), "abs", Vec::new()))
        } else {
            (t.must_be_positive && !redundant.contains(&t.symbol)).then(|| Code::Var(name.clone()))
        };
        if let Some(value) = checked {
            stats.checks += 1;
            body.check(value, "Singular", "pivot", &name);
        }
    }
    for &o in &outputs {
        bind_shared(o, false, &mut em, &mut body);
    }
    let value = output.value(&em);
    em.take_pending(&mut body);
    stats.lets = body.lets;
    body.tail(value);
    stats.ops_emitted = body.ops;

    let result = Type::Named(
        "Result",
        vec![output.ty(), Type::Named(error_type, Vec::new())],
    );
    let text = code::function(&spec.doc, spec.name, &inputs, &result, body);
    (text, stats)
}

/// What the emitted code compares with zero to check `e > 0`: the radicand for a square root,
/// since `sqrt(b) > 0` exactly when `b > 0` (a NaN fails both), and the comparison need not wait
/// for the root; `e` itself otherwise.
fn positivity_of(e: Expr) -> Expr {
    e.with_node(|n| match n {
        Node::Pow(b, x) if x.as_num() == Some(Rational::HALF) => *b,
        _ => e,
    })
}

/// The pivots whose check cannot fail: positive by their structure given the checks before them
/// (`m (1/3 + 4/3 X^2 / h^2)` once `m > 0` and `h > 0` are), and feeding a later pivot whose check
/// stays, so that a NaN from overflow near the domain's edge is still caught there.
fn redundant_checks(spec: &FunctionSpec, temps: &[crate::program::Temp]) -> FxHashSet<Symbol> {
    let mut facts = crate::sign::Facts::default();
    for &c in spec
        .domain
        .iter()
        .map(|(d, _)| d)
        .chain(&spec.program.checks)
    {
        facts.assume_positive(c);
        facts.assume_positive(positivity_of(c));
    }
    let mut provable = Vec::with_capacity(temps.len());
    for t in temps {
        provable.push(t.must_be_positive && facts.sign(t.value) == crate::sign::Sign::Positive);
        if t.must_be_positive {
            facts.assume_positive(t.symbol.expr());
        }
    }
    let mut redundant = FxHashSet::default();
    // The nodes under the checks that stay: a temporary among them is guarded.
    let mut guarded = NodeSet::new();
    let mut stack = Vec::new();
    for (t, provable) in temps.iter().zip(provable).rev() {
        let is_guarded = guarded.get(t.symbol.expr());
        let checked = t.must_be_positive && !(provable && is_guarded);
        if !checked && t.must_be_positive {
            redundant.insert(t.symbol);
        }
        if checked || is_guarded {
            mark_below(t.value, &mut guarded, &mut stack);
        }
    }
    redundant
}

/// The temporaries the outputs need, in program order: a program may hold some that a function
/// does not use (the pivots' checks stay, however).
fn live_temps<'a>(program: &'a Program, outputs: &[Expr]) -> Vec<&'a crate::program::Temp> {
    // The nodes the outputs and the temporaries kept need: a temporary among them is live.
    let mut live = NodeSet::new();
    let mut stack = Vec::with_capacity(64);
    for &o in outputs {
        mark_below(o, &mut live, &mut stack);
    }
    let mut keep = vec![false; program.temps.len()];
    for (i, t) in program.temps.iter().enumerate().rev() {
        // Pivot checks stay even when unused: a singular matrix must be reported.
        if live.get(t.symbol.expr()) || t.must_be_positive || t.must_be_nonzero {
            keep[i] = true;
            mark_below(t.value, &mut live, &mut stack);
        }
    }
    program
        .temps
        .iter()
        .zip(keep)
        .filter_map(|(t, k)| k.then_some(t))
        .collect()
}

/// Operation count of the roots written out as trees (no sharing), saturating; `order` is their
/// nodes, children first.
fn tree_ops(roots: &[Expr], order: &[Expr]) -> u64 {
    // The count below each node, by its place in `order` plus one (a map from the thread's pool).
    let mut place = walk::zeroed();
    let mut below: Vec<u64> = Vec::with_capacity(order.len());
    let of = |e: Expr, place: &NodeMap<u32>, below: &[u64]| {
        place.get(e).checked_sub(1).map_or(0, |i| below[i as usize])
    };
    for &e in order {
        let mut total = node_ops(e);
        e.with_node(|n| {
            symbolic::for_each_child(n, |c| total = total.saturating_add(of(c, &place, &below)));
        });
        below.push(total);
        *place.get_mut(e) = below.len() as u32;
    }
    let total = roots
        .iter()
        .fold(0u64, |acc, &r| acc.saturating_add(of(r, &place, &below)));
    walk::give_back(place, order.iter().copied());
    total
}

/// Marks `root` and the nodes under it in `visited`, skipping those marked already: a caller
/// whose set only grows can share it among calls, and so meets every node once however much the
/// expressions it asks about share; a symbol is under one of them if its node is marked. `stack`
/// is scratch space, empty between calls, so that the calls share one.
fn mark_below(root: Expr, visited: &mut NodeSet, stack: &mut Vec<Expr>) {
    stack.push(root);
    while let Some(e) = stack.pop() {
        if !visited.insert(e) {
            continue;
        }
        e.with_node(|n| {
            symbolic::for_each_child(n, |c| {
                if !visited.get(c) {
                    stack.push(c);
                }
            });
        });
    }
}

#[cfg(test)]
mod tests {
    use symbolic::num;

    use super::*;

    fn emit(outputs: Vec<Expr>, args: &[Symbol]) -> (String, OpStats) {
        emit_in(outputs, args, Vec::new())
    }

    fn emit_in(
        outputs: Vec<Expr>,
        args: &[Symbol],
        domain: Vec<(Expr, String)>,
    ) -> (String, OpStats) {
        let spec = FunctionSpec {
            name: "f",
            doc: " A test.".into(),
            args: vec![Arg {
                name: "q",
                symbols: args.to_vec(),
            }],
            program: Program::default(),
            output: Output::Vector(outputs),
            domain,
        };
        function(&spec, "EvalError")
    }

    #[test]
    fn a_pair_of_factors_shared_by_products_is_computed_once() {
        let [x, y, z, h] = ["x", "y", "z", "h"].map(Symbol::coordinate);
        let k = num(Rational::new(4, 3).unwrap_or(Rational::ONE));
        let hinv = h.expr().recip();
        // (4/3) / h in three products (one of them negated), and x y z once each.
        let outputs = vec![
            k * hinv * x.expr() * y.expr(),
            -(k * hinv * z.expr()),
            k * hinv * y.expr() * z.expr() + x.expr(),
        ];
        let (code, stats) = emit(outputs, &[x, y, z, h]);
        // `1 / h`, `(4/3) * that` and `y * that` are bound once (8 operations); written out, the
        // three products would cost 3 + 3 (with the negation) + 4 (with the sum) = 10.
        assert_eq!(code.matches("(4.0 / 3.0)").count(), 1, "{code}");
        assert_eq!(stats.ops_emitted, 8, "{code}");
    }

    #[test]
    fn a_function_emitted_again_on_the_same_thread_is_the_same() {
        // The maps the emission keeps for the thread must come back as they were taken: emitted
        // again after another function, a function is the same to the byte.
        let [x, y, h] = ["x", "y", "h"].map(Symbol::coordinate);
        let k = num(Rational::new(4, 3).unwrap_or(Rational::ONE));
        let f = || {
            let hinv = h.expr().recip();
            emit(
                vec![
                    k * hinv * x.expr() * y.expr(),
                    -(k * hinv * y.expr()) + x.expr().sin() * y.expr(),
                    (x.expr().sin() * y.expr()).powi(2),
                ],
                &[x, y, h],
            )
        };
        let first = f();
        let other = emit(vec![y.expr() * y.expr().cos() + h.expr()], &[y, h]);
        assert!(other.0.contains("cos"), "{}", other.0);
        let again = f();
        assert!(first.0.contains("let s"), "{}", first.0);
        assert_eq!(again.0, first.0);
        assert_eq!(format!("{:?}", again.1), format!("{:?}", first.1));
    }

    #[test]
    fn a_square_root_is_checked_by_its_radicand_which_is_computed_once() {
        let [x, l] = ["x", "l"].map(Symbol::coordinate);
        let h2 = l.expr().powi(2) - x.expr().powi(2);
        let h = h2.sqrt();
        let (code, _) = emit_in(
            vec![h2.recip() * x.expr(), h * x.expr()],
            &[x, l],
            vec![(h, "h > 0".into())],
        );
        // The check compares `l^2 - x^2` with zero before any root is taken, and the root and the
        // reciprocal both reuse the radicand's binding.
        let check = code.find("> 0.0").expect("a check");
        assert!(!code[..check].contains("sqrt"), "{code}");
        assert_eq!(code.matches("powi").count(), 2, "{code}");
        assert!(code[check..].contains("sqrt"), "{code}");
    }

    #[test]
    fn an_inverse_square_root_is_the_root_of_a_reciprocal_computed_anyway() {
        let [x, y, l] = ["x", "y", "l"].map(Symbol::coordinate);
        let h2 = l.expr().powi(2) - x.expr().powi(2);
        let root = h2.sqrt();
        let domain = || vec![(root, "h > 0".to_string())];
        // `1 / h^2` is bound for two products: `y / h` is `y * sqrt(1 / h^2)`, with one division
        // in the function, and `1 / h` alone is that square root with no multiplication.
        let outputs = vec![
            h2.recip() * x.expr(),
            h2.recip() * y.expr(),
            y.expr() / root,
        ];
        let (code, stats) = emit_in(outputs.clone(), &[x, y, l], domain());
        assert_eq!(code.matches(" / ").count(), 1, "{code}");
        assert_eq!(code.matches(".sqrt()").count(), 1, "{code}");
        assert!(code.contains("y * s2.sqrt()"), "{code}");
        let (alone, alone_stats) = emit_in(
            vec![h2.recip() * x.expr(), h2.recip() * y.expr(), root.recip()],
            &[x, y, l],
            domain(),
        );
        assert!(alone.contains("s2.sqrt()]"), "{alone}");
        assert_eq!(alone_stats.ops_emitted + 1, stats.ops_emitted, "{alone}");
        // Where `h` itself is used too, it is computed once and divided by: a second square
        // root would cost more than the division saved.
        let mut shared = outputs;
        shared.push(x.expr() * root);
        let (code, _) = emit_in(shared, &[x, y, l], domain());
        assert_eq!(code.matches(".sqrt()").count(), 1, "{code}");
        assert_eq!(code.matches(" / ").count(), 2, "{code}");
    }
}
