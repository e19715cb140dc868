//! Rust emission: expressions and straight-line programs to tokens with `quote`, every
//! subexpression used more than once bound once with `let` (the hash-consed graph makes common
//! subexpressions plain to see: a node with two parents is one).

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;
use rustc_hash::{FxHashMap, FxHashSet};
use symbolic::{
    Expr, Func, Node, Rational, Symbol, SymbolKind, children, free_symbols, post_order,
};

use crate::names::rust_name;
use crate::program::Program;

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

    fn ty(&self) -> TokenStream {
        match self {
            Output::Scalar(_) => quote!(f64),
            Output::Vector(v) => {
                let n = Literal::usize_unsuffixed(v.len());
                quote!([f64; #n])
            }
            Output::Matrix(m) => {
                let r = Literal::usize_unsuffixed(m.len());
                let c = Literal::usize_unsuffixed(m.first().map_or(0, Vec::len));
                quote!([[f64; #c]; #r])
            }
            Output::Tuple(t) => {
                let tys = t.iter().map(Output::ty);
                quote!((#(#tys),*))
            }
        }
    }

    fn value(&self, em: &Emitter) -> TokenStream {
        match self {
            Output::Scalar(e) => em.expr(*e),
            Output::Vector(v) => {
                let xs = v.iter().map(|&e| em.expr(e));
                quote!([#(#xs),*])
            }
            Output::Matrix(m) => {
                let rows = m.iter().map(|r| {
                    let xs = r.iter().map(|&e| em.expr(e));
                    quote!([#(#xs),*])
                });
                quote!([#(#rows),*])
            }
            Output::Tuple(t) => {
                let xs = t.iter().map(|o| o.value(em));
                quote!((#(#xs),*))
            }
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
    /// Arithmetic operations in the emitted code (each shared node once).
    pub ops_emitted: u64,
    /// Distinct nodes in the function's DAG.
    pub nodes: usize,
    /// `let` bindings emitted.
    pub lets: usize,
}

/// The arithmetic operations a node costs by itself (children not counted).
fn node_ops(e: Expr) -> u64 {
    match e.node() {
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
    }
}

struct Emitter {
    /// Names of the shared subexpressions bound so far.
    names: FxHashMap<Expr, Ident>,
    /// The identifier of every symbol the function mentions.
    symbols: FxHashMap<Symbol, Ident>,
    /// Every identifier in use, so that generated names never shadow the model's.
    taken: FxHashSet<String>,
}

impl Emitter {
    /// Names the symbols: the model's own (parameters, coordinates, inputs, disturbances) keep
    /// their names; generated ones (temporaries, commanded accelerations) give way with a `_`.
    fn new(symbols: &[Symbol]) -> Emitter {
        let mut em = Emitter {
            names: FxHashMap::default(),
            symbols: FxHashMap::default(),
            taken: FxHashSet::default(),
        };
        let (generated, model): (Vec<Symbol>, Vec<Symbol>) =
            symbols.iter().partition(|s| s.kind() == SymbolKind::Free);
        for s in model {
            let name = rust_name(s);
            em.taken.insert(name.clone());
            em.symbols.insert(s, ident(&name));
        }
        for s in generated {
            let id = em.fresh(&rust_name(s));
            em.symbols.insert(s, id);
        }
        em
    }

    /// `base`, or `base` with underscores appended until it is free; then marks it taken.
    fn fresh(&mut self, base: &str) -> Ident {
        let mut name = base.to_string();
        while self.taken.contains(&name) {
            name.push('_');
        }
        self.taken.insert(name.clone());
        ident(&name)
    }

    fn symbol(&self, s: Symbol) -> Ident {
        self.symbols
            .get(&s)
            .cloned()
            .unwrap_or_else(|| ident(&rust_name(s)))
    }
}

fn ident(s: &str) -> Ident {
    Ident::new(s, Span::call_site())
}

/// One `#[doc]` attribute per line, so that the formatter prints `///` comments.
pub fn doc_attrs(text: &str) -> TokenStream {
    let lines = text.lines().map(|l| {
        if l.starts_with(' ') || l.is_empty() {
            l.to_string()
        } else {
            format!(" {l}")
        }
    });
    quote!(#(#[doc = #lines])*)
}

fn float(r: Rational) -> TokenStream {
    let lit = |n: i128| Literal::f64_unsuffixed(n as f64);
    if r.is_integer() {
        let l = lit(r.numer());
        quote!(#l)
    } else {
        let (n, d) = (lit(r.numer()), lit(r.denom()));
        quote!((#n / #d))
    }
}

const SUM: u8 = 1;
const PRODUCT: u8 = 2;
const UNARY: u8 = 3;
const POSTFIX: u8 = 4;

impl Emitter {
    fn expr(&self, e: Expr) -> TokenStream {
        self.at(e, 0)
    }

    /// Tokens for `e` in a context that needs at least precedence `min`.
    fn at(&self, e: Expr, min: u8) -> TokenStream {
        let (tokens, prec) = self.raw(e);
        if prec < min {
            quote!((#tokens))
        } else {
            tokens
        }
    }

    fn raw(&self, e: Expr) -> (TokenStream, u8) {
        if let Some(name) = self.names.get(&e) {
            return (quote!(#name), POSTFIX);
        }
        match e.node() {
            Node::Num(r) => {
                if r.is_negative() {
                    let t = float(r.checked_neg().unwrap_or(r));
                    (quote!(-#t), UNARY)
                } else {
                    (float(r), POSTFIX)
                }
            }
            Node::Sym(s) => {
                let id = self.symbol(s);
                (quote!(#id), POSTFIX)
            }
            Node::Add(ts) => {
                let mut out = TokenStream::new();
                for (i, &t) in ts.iter().enumerate() {
                    let c = coefficient(t);
                    if i == 0 {
                        out.extend(self.at(t, SUM));
                    } else if c.is_negative() && !self.names.contains_key(&t) {
                        let pos = self.at(-t, PRODUCT);
                        out.extend(quote!(- #pos));
                    } else {
                        let x = self.at(t, PRODUCT);
                        out.extend(quote!(+ #x));
                    }
                }
                (out, SUM)
            }
            Node::Mul(fs) => self.product(&fs),
            Node::Pow(b, x) => match x.as_num() {
                Some(r) if r.is_negative() => self.product(&[e]),
                Some(r) => (self.positive_power(b, r), POSTFIX),
                None => {
                    let (bt, xt) = (self.receiver(b), self.expr(x));
                    (quote!(#bt.powf(#xt)), POSTFIX)
                }
            },
            Node::Call(f, x) => {
                let xt = self.receiver(x);
                let m = ident(match f {
                    Func::Sin => "sin",
                    Func::Cos => "cos",
                    Func::Tan => "tan",
                    Func::Exp => "exp",
                    Func::Ln => "ln",
                });
                (quote!(#xt.#m()), POSTFIX)
            }
            Node::Atan2(y, x) => {
                let (yt, xt) = (self.receiver(y), self.expr(x));
                (quote!(#yt.atan2(#xt)), POSTFIX)
            }
        }
    }

    /// A method-call receiver: a bare literal needs its type (`2.0_f64.sqrt()`).
    fn receiver(&self, b: Expr) -> TokenStream {
        match b.as_num() {
            Some(r) if !self.names.contains_key(&b) => {
                let n = Literal::f64_suffixed(r.to_f64());
                quote!(#n)
            }
            _ => self.at(b, POSTFIX),
        }
    }

    fn positive_power(&self, b: Expr, r: Rational) -> TokenStream {
        let bt = self.receiver(b);
        if let Some(n) = r.as_integer() {
            let n = Literal::i32_unsuffixed(n as i32);
            return quote!(#bt.powi(#n));
        }
        if r.denom() == 2 {
            // Through the square root's own node, so that `h^3` and `1 / h` share one `sqrt`.
            let root = symbolic::sqrt(b);
            if r.numer() == 1 && !self.names.contains_key(&root) {
                return quote!(#bt.sqrt());
            }
            let rt = self.at(root, POSTFIX);
            if r.numer() == 1 {
                return rt;
            }
            let n = Literal::i32_unsuffixed(r.numer() as i32);
            return quote!(#rt.powi(#n));
        }
        let x = float(r);
        quote!(#bt.powf(#x))
    }

    fn product(&self, fs: &[Expr]) -> (TokenStream, u8) {
        let mut coeff = Rational::ONE;
        let (mut up, mut down): (Vec<TokenStream>, Vec<TokenStream>) = (Vec::new(), Vec::new());
        for &f in fs {
            if let Some(r) = f.as_num() {
                coeff = r;
                continue;
            }
            let negative_power = f.with_node(|n| match n {
                Node::Pow(b, x) => x.as_num().filter(|r| r.is_negative()).map(|r| (*b, r)),
                _ => None,
            });
            match negative_power {
                Some((b, r)) if !self.names.contains_key(&f) => {
                    let r = r.checked_neg().unwrap_or(r);
                    down.push(if r.is_one() {
                        self.at(b, POSTFIX)
                    } else {
                        self.positive_power(b, r)
                    });
                }
                _ => up.push(self.at(f, PRODUCT)),
            }
        }
        let negative = coeff.is_negative();
        let c = if negative {
            coeff.checked_neg().unwrap_or(coeff)
        } else {
            coeff
        };
        // A fractional coefficient is one constant factor `(4.0 / 3.0)`, which the compiler folds,
        // rather than a division at run time.
        if c.denom() != 1 {
            up.insert(0, float(c));
        } else if c.numer() != 1 {
            let n = Literal::f64_unsuffixed(c.numer() as f64);
            up.insert(0, quote!(#n));
        }
        let num = if up.is_empty() {
            quote!(1.0)
        } else {
            join_star(&up)
        };
        let body = match down.len() {
            0 => num,
            1 => {
                let d = &down[0];
                quote!(#num / #d)
            }
            _ => {
                let dens = join_star(&down);
                quote!(#num / (#dens))
            }
        };
        if negative {
            (quote!(-(#body)), UNARY)
        } else {
            (body, PRODUCT)
        }
    }
}

fn join_star(xs: &[TokenStream]) -> TokenStream {
    let mut out = TokenStream::new();
    for (i, x) in xs.iter().enumerate() {
        if i > 0 {
            out.extend(quote!(*));
        }
        out.extend(x.clone());
    }
    out
}

/// The numeric coefficient of a term (`-3 x y` has -3).
fn coefficient(t: Expr) -> Rational {
    match t.node() {
        Node::Num(r) => r,
        Node::Mul(fs) => fs[0].as_num().unwrap_or(Rational::ONE),
        _ => Rational::ONE,
    }
}

/// The operands of a node as the emitted code uses them: a half-integer power `b^(k/2)` is computed
/// from the node `sqrt(b)`, so that all powers of one square root share it.
fn emit_children(e: Expr) -> Vec<Expr> {
    let half_power = e.with_node(|n| match n {
        Node::Pow(b, x) => x.as_num().filter(|r| r.denom() == 2 && *r != Rational::HALF).map(|_| *b),
        _ => None,
    });
    match half_power {
        Some(b) => vec![symbolic::sqrt(b)],
        None => children(e),
    }
}

/// The nodes below `root` (and `root`) not yet in `visited`, children first; marks them visited.
fn unvisited_post_order(root: Expr, visited: &mut FxHashSet<Expr>) -> Vec<Expr> {
    let mut out = Vec::new();
    let mut stack = vec![(root, false)];
    while let Some((e, expanded)) = stack.pop() {
        if expanded {
            out.push(e);
        } else if visited.insert(e) {
            stack.push((e, true));
            for c in emit_children(e).into_iter().rev() {
                if !visited.contains(&c) {
                    stack.push((c, false));
                }
            }
        }
    }
    out
}

/// Counts how often each node is referenced (by parents in the DAG, and by roots).
fn use_counts(roots: &[Expr]) -> FxHashMap<Expr, usize> {
    let mut counts: FxHashMap<Expr, usize> = FxHashMap::default();
    let mut visited = FxHashSet::default();
    let all: Vec<Expr> = roots.iter().flat_map(|&r| unvisited_post_order(r, &mut visited)).collect();
    for e in all {
        for c in emit_children(e) {
            *counts.entry(c).or_default() += 1;
        }
    }
    for &r in roots {
        *counts.entry(r).or_default() += 1;
    }
    counts
}

/// Whether a node is worth a `let` when shared: anything but a leaf or a negated leaf.
fn worth_binding(e: Expr) -> bool {
    match e.node() {
        Node::Num(_) | Node::Sym(_) => false,
        Node::Mul(fs) => {
            !(fs.len() == 2 && fs[0].as_num().is_some() && fs[1].as_symbol().is_some())
        }
        _ => true,
    }
}

/// Emits one function; returns its tokens and its operation counts.
pub fn function(spec: &FunctionSpec, error_path: &TokenStream) -> (TokenStream, OpStats) {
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
    let mut roots: Vec<Expr> = spec.domain.iter().map(|d| d.0).collect();
    roots.extend(&spec.program.checks);
    roots.extend(temps.iter().map(|t| t.value));
    roots.extend(&outputs);

    let counts = use_counts(&roots);
    let used: FxHashSet<Symbol> = roots.iter().flat_map(|&r| free_symbols(r)).collect();
    let mut mentioned: Vec<Symbol> = used.iter().copied().collect();
    mentioned.extend(spec.args.iter().flat_map(|a| a.symbols.iter().copied()));
    mentioned.extend(temps.iter().map(|t| t.symbol));
    mentioned.sort_by(|a, b| symbolic::order::cmp_symbols(*a, *b));
    mentioned.dedup();
    let mut em = Emitter::new(&mentioned);
    let mut body = TokenStream::new();
    let mut emitted: FxHashSet<Expr> = FxHashSet::default();
    let mut next = 1usize;
    let mut stats = OpStats {
        function: spec.name.to_string(),
        ..OpStats::default()
    };
    let all_nodes = post_order(&roots);
    stats.nodes = all_nodes.len();

    stats.ops_tree = tree_ops(&roots);

    // Shared subexpressions of a root are bound just before the root needs them. A node is visited
    // once for the whole function: if a later root needs it, it was shared, hence already bound.
    let mut visited: FxHashSet<Expr> = FxHashSet::default();
    // A check's own expression is bound too when something else needs it (the domain's `sqrt(h2)`
    // is also the `sqrt` of every `1 / h`).
    let mut bind_shared = |root: Expr, include_root: bool, em: &mut Emitter, body: &mut TokenStream| {
        for e in unvisited_post_order(root, &mut visited) {
            if (e != root || include_root)
                && counts.get(&e).copied().unwrap_or(0) >= 2
                && worth_binding(e)
                && emitted.insert(e)
            {
                let value = em.expr(e);
                let name = em.fresh(&format!("s{next}"));
                next += 1;
                body.extend(quote!(let #name = #value;));
                em.names.insert(e, name);
            }
        }
    };

    for (e, text) in &spec.domain {
        bind_shared(*e, true, &mut em, &mut body);
        let v = em.at(*e, POSTFIX);
        body.extend(quote! {
            if !(#v > 0.0) {
                return Err(#error_path::OutOfDomain { constraint: #text });
            }
        });
    }
    for &c in &spec.program.checks {
        bind_shared(c, true, &mut em, &mut body);
        let v = em.at(c, POSTFIX);
        let text = c.to_string();
        body.extend(quote! {
            if !(#v > 0.0) {
                return Err(#error_path::Singular { pivot: #text });
            }
        });
    }
    for t in &temps {
        bind_shared(t.value, false, &mut em, &mut body);
        let name = em.symbol(t.symbol);
        let v = em.expr(t.value);
        body.extend(quote!(let #name = #v;));
        if t.must_be_positive {
            let text = name.to_string();
            body.extend(quote! {
                if !(#name > 0.0) {
                    return Err(#error_path::Singular { pivot: #text });
                }
            });
        }
    }
    for &o in &outputs {
        bind_shared(o, false, &mut em, &mut body);
    }
    let value = output.value(&em);
    stats.lets = em.names.len() + temps.len();

    // Unpack exactly the arguments and parameters the body uses.
    let mut unpack = TokenStream::new();
    let mut params: Vec<Symbol> = used
        .iter()
        .copied()
        .filter(|s| s.kind() == SymbolKind::Parameter)
        .collect();
    params.sort_by_key(|s| s.name());
    let p_ident = if params.is_empty() {
        quote!(_p)
    } else {
        quote!(p)
    };
    if !params.is_empty() {
        let names = params.iter().map(|s| ident(&s.name()));
        unpack.extend(quote!(let Params { #(#names,)* .. } = *p;));
    }
    let mut arg_decls = Vec::new();
    for a in &spec.args {
        let n = Literal::usize_unsuffixed(a.symbols.len());
        let used_any = a.symbols.iter().any(|s| used.contains(s));
        let an = ident(&if used_any {
            a.name.to_string()
        } else {
            format!("_{}", a.name)
        });
        arg_decls.push(quote!(#an: &[f64; #n]));
        if used_any {
            let pats = a.symbols.iter().map(|s| {
                if used.contains(s) {
                    let id = em.symbol(*s);
                    quote!(#id)
                } else {
                    quote!(_)
                }
            });
            unpack.extend(quote!(let [#(#pats),*] = *#an;));
        }
    }
    stats.ops_emitted = count_ops(&body) + count_ops(&value);
    let name = ident(spec.name);
    let ty = output.ty();
    let doc = doc_attrs(&spec.doc);
    let tokens = quote! {
        #doc
        pub fn #name(#p_ident: &Params, #(#arg_decls),*) -> Result<#ty, #error_path> {
            #unpack
            #body
            Ok(#value)
        }
    };
    (tokens, stats)
}

/// The temporaries the outputs need, in program order: a program built for several purposes (the
/// internal dynamics and their Jacobians) leaves some unused by any one function.
fn live_temps<'a>(program: &'a Program, outputs: &[Expr]) -> Vec<&'a crate::program::Temp> {
    let mut live: FxHashSet<Symbol> = outputs.iter().flat_map(|&o| free_symbols(o)).collect();
    let mut keep = vec![false; program.temps.len()];
    for (i, t) in program.temps.iter().enumerate().rev() {
        // Pivot checks stay even when unused: a singular matrix must be reported.
        if live.contains(&t.symbol) || t.must_be_positive {
            keep[i] = true;
            live.extend(free_symbols(t.value));
        }
    }
    program
        .temps
        .iter()
        .zip(keep)
        .filter_map(|(t, k)| k.then_some(t))
        .collect()
}

/// The floating-point operations in emitted code: binary and unary arithmetic, comparisons, and
/// method calls (`powi(n)` as its multiplications); a division of two literals is folded by the
/// compiler and not counted.
fn count_ops(tokens: &TokenStream) -> u64 {
    use proc_macro2::TokenTree;
    let trees: Vec<TokenTree> = tokens.clone().into_iter().collect();
    let mut ops = 0u64;
    for (i, t) in trees.iter().enumerate() {
        match t {
            TokenTree::Group(g) => ops += count_ops(&g.stream()),
            TokenTree::Punct(p) => {
                let literal_division = p.as_char() == '/'
                    && matches!(trees.get(i.wrapping_sub(1)), Some(TokenTree::Literal(_)))
                    && matches!(trees.get(i + 1), Some(TokenTree::Literal(_)));
                if matches!(p.as_char(), '+' | '-' | '*' | '/' | '>') && !literal_division {
                    ops += 1;
                }
            }
            TokenTree::Ident(id) => {
                let name = id.to_string();
                let after_dot = matches!(trees.get(i.wrapping_sub(1)), Some(TokenTree::Punct(p)) if p.as_char() == '.');
                if after_dot && name == "powi" {
                    let n: u32 = match trees.get(i + 1) {
                        Some(TokenTree::Group(g)) => g.stream().to_string().trim().parse().unwrap_or(2),
                        _ => 2,
                    };
                    ops += u64::from(32 - n.leading_zeros() - 1 + n.count_ones().saturating_sub(1));
                } else if after_dot {
                    ops += 1;
                }
            }
            TokenTree::Literal(_) => {}
        }
    }
    ops
}

/// Operation count of the roots written out as trees (no sharing), saturating.
fn tree_ops(roots: &[Expr]) -> u64 {
    let mut memo: FxHashMap<Expr, u64> = FxHashMap::default();
    for e in post_order(roots) {
        let own = node_ops(e);
        let total = children(e)
            .iter()
            .fold(own, |acc, c| acc.saturating_add(memo[c]));
        memo.insert(e, total);
    }
    roots
        .iter()
        .fold(0u64, |acc, r| acc.saturating_add(memo[r]))
}
