//! Rust emission: expressions and straight-line programs to `syn` trees, every
//! subexpression used more than once bound once with `let` (the hash-consed graph makes common
//! subexpressions plain to see: a node with two parents is one).

use std::cell::{Cell, RefCell};

use proc_macro2::{Ident, Literal, Span};
use rustc_hash::{FxHashMap, FxHashSet};
use symbolic::{Expr, Func, Node, Rational, Symbol, SymbolKind, num, post_order};

use crate::names::rust_name;
use crate::program::Program;
use symbolic::ops::coefficient;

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

    fn ty(&self) -> syn::Type {
        let f64_ty = || ast::path_type(ident("f64"), Vec::new());
        match self {
            Output::Scalar(_) => f64_ty(),
            Output::Vector(v) => ast::array_type(f64_ty(), v.len()),
            Output::Matrix(m) => ast::array_type(
                ast::array_type(f64_ty(), m.first().map_or(0, Vec::len)),
                m.len(),
            ),
            Output::Tuple(t) => ast::tuple_type(t.iter().map(Output::ty).collect()),
        }
    }

    fn value(&self, em: &Emitter) -> syn::Expr {
        match self {
            Output::Scalar(e) => em.expr(*e),
            Output::Vector(v) => ast::array(v.iter().map(|&e| em.expr(e)).collect()),
            Output::Matrix(m) => ast::array(
                m.iter()
                    .map(|r| ast::array(r.iter().map(|&e| em.expr(e)).collect()))
                    .collect(),
            ),
            Output::Tuple(t) => ast::tuple(t.iter().map(|o| o.value(em)).collect()),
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

/// A value per node, in a vector indexed by arena position (`T::default()` for a node never set):
/// the arena is dense and small next to the walks emission makes over a function's nodes, several
/// per node, so each question costs an index where a hash map would hash and probe. Positions
/// only identify nodes here; nothing is ordered by them.
struct NodeMap<T> {
    values: Vec<T>,
}

impl<T: Copy + Default> NodeMap<T> {
    fn new() -> NodeMap<T> {
        NodeMap { values: Vec::new() }
    }

    fn get(&self, e: Expr) -> T {
        self.values.get(e.index()).copied().unwrap_or_default()
    }

    fn get_mut(&mut self, e: Expr) -> &mut T {
        let i = e.index();
        if i >= self.values.len() {
            self.values.resize(i + 1, T::default());
        }
        &mut self.values[i]
    }
}

/// A set of nodes.
type NodeSet = NodeMap<bool>;

impl NodeSet {
    /// Adds `e`; whether it was new.
    fn insert(&mut self, e: Expr) -> bool {
        !std::mem::replace(self.get_mut(e), true)
    }
}

struct Emitter {
    /// Names of the shared subexpressions bound so far.
    names: FxHashMap<Expr, Ident>,
    /// The identifier of every symbol the function mentions.
    symbols: FxHashMap<Symbol, Ident>,
    /// Every identifier in use, so that generated names never shadow the model's.
    taken: RefCell<FxHashSet<String>>,
    /// Every node of the function, to know which powers are computed anyway.
    present: NodeSet,
    /// Products of two factors that several products share, in the order they were chosen:
    /// `(key, a, b)`, `key` standing for `a * b` in later pairs.
    pairs: Vec<(Expr, Expr, Expr)>,
    /// The names of the pairs bound so far.
    pair_names: RefCell<FxHashMap<Expr, Ident>>,
    /// `let`s of pairs first needed by the statement being built, to go before it.
    pending: RefCell<Vec<syn::Stmt>>,
    /// The number of the next shared subexpression, `s{next}`.
    next: Cell<usize>,
}

impl Emitter {
    /// Names the symbols (repeats allowed): the model's own (parameters, coordinates, inputs,
    /// disturbances) keep their names; generated ones (temporaries, commanded accelerations) give
    /// way with a `_`, in canonical order, the only order a name depends on.
    fn new(symbols: &[Symbol], present: NodeSet) -> Emitter {
        let mut em = Emitter {
            names: FxHashMap::default(),
            symbols: FxHashMap::default(),
            taken: RefCell::default(),
            present,
            pairs: Vec::new(),
            pair_names: RefCell::default(),
            pending: RefCell::default(),
            next: Cell::new(1),
        };
        let (mut generated, model): (Vec<Symbol>, Vec<Symbol>) =
            symbols.iter().partition(|s| s.kind() == SymbolKind::Free);
        for s in model {
            if let std::collections::hash_map::Entry::Vacant(slot) = em.symbols.entry(s) {
                let name = rust_name(s);
                slot.insert(ident(&name));
                em.taken.borrow_mut().insert(name);
            }
        }
        generated.sort_unstable_by(|a, b| symbolic::order::cmp_symbols(*a, *b));
        generated.dedup();
        for s in generated {
            let id = em.fresh(&rust_name(s));
            em.symbols.insert(s, id);
        }
        em
    }

    /// `base`, or `base` with underscores appended until it is free; then marks it taken.
    fn fresh(&self, base: &str) -> Ident {
        let mut taken = self.taken.borrow_mut();
        let mut name = base.to_string();
        while taken.contains(&name) {
            name.push('_');
        }
        taken.insert(name.clone());
        ident(&name)
    }

    /// A fresh name for the next shared subexpression.
    fn fresh_shared(&self) -> Ident {
        let n = self.next.get();
        self.next.set(n + 1);
        self.fresh(&format!("s{n}"))
    }

    /// Statements the last expressions built need before them (the `let`s of new pairs).
    fn take_pending(&self) -> Vec<syn::Stmt> {
        std::mem::take(&mut *self.pending.borrow_mut())
    }

    /// The name bound to `e`, if any.
    fn name(&self, e: Expr) -> Option<&Ident> {
        self.names.get(&e)
    }

    fn is_named(&self, e: Expr) -> bool {
        self.name(e).is_some()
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

/// Builders of Rust syntax trees: the emitter and the module's scaffolding make `syn` nodes
/// directly, so that the formatter gets its tree without a round trip through tokens and a parse
/// (most of emission's time otherwise).
pub(crate) mod ast {
    use proc_macro2::{Ident, Literal, TokenStream};
    use syn::{BinOp, Expr, UnOp};

    /// The span of a pair of delimiters: a delimiter token's `Default` builds a group to take it
    /// from (hundreds of instructions, several times per line of code), so each thread makes one
    /// and copies it.
    fn delimiters() -> proc_macro2::extra::DelimSpan {
        thread_local! {
            static SPAN: proc_macro2::extra::DelimSpan = syn::token::Paren::default().span;
        }
        SPAN.with(|span| *span)
    }

    fn parens() -> syn::token::Paren {
        syn::token::Paren { span: delimiters() }
    }

    fn brackets() -> syn::token::Bracket {
        syn::token::Bracket { span: delimiters() }
    }

    pub fn braces() -> syn::token::Brace {
        syn::token::Brace { span: delimiters() }
    }

    fn lit(lit: syn::Lit) -> Expr {
        Expr::Lit(syn::ExprLit {
            attrs: Vec::new(),
            lit,
        })
    }

    /// A number as `Lit::Verbatim`, which the formatter prints exactly as it prints `Lit::Float`:
    /// `Lit::new` would lex the text it was just given again, to classify it.
    pub fn number(l: Literal) -> Expr {
        lit(syn::Lit::Verbatim(l))
    }

    /// An integer as `Lit::Int`: the formatter keeps an array of them on one line, and
    /// [`super::expr_ops`] reads `powi`'s exponent.
    pub fn int(l: Literal) -> Expr {
        lit(syn::Lit::new(l))
    }

    /// A string literal, made without lexing it again.
    pub fn string(s: &str) -> Expr {
        lit(syn::Lit::Str(syn::LitStr::new(
            s,
            proc_macro2::Span::call_site(),
        )))
    }

    pub fn var(id: Ident) -> Expr {
        Expr::Path(syn::ExprPath {
            attrs: Vec::new(),
            qself: None,
            path: id.into(),
        })
    }

    /// The variable `e` is, if it is one.
    pub fn as_var(e: &Expr) -> Option<Ident> {
        match e {
            Expr::Path(p) if p.qself.is_none() => p.path.get_ident().cloned(),
            _ => None,
        }
    }

    pub fn binary(left: Expr, op: char, right: Expr) -> Expr {
        let op = match op {
            '+' => BinOp::Add(Default::default()),
            '-' => BinOp::Sub(Default::default()),
            '*' => BinOp::Mul(Default::default()),
            '/' => BinOp::Div(Default::default()),
            _ => BinOp::Gt(Default::default()),
        };
        Expr::Binary(syn::ExprBinary {
            attrs: Vec::new(),
            left: Box::new(left),
            op,
            right: Box::new(right),
        })
    }

    pub fn neg(x: Expr) -> Expr {
        Expr::Unary(syn::ExprUnary {
            attrs: Vec::new(),
            op: UnOp::Neg(Default::default()),
            expr: Box::new(x),
        })
    }

    pub fn paren(x: Expr) -> Expr {
        Expr::Paren(syn::ExprParen {
            attrs: Vec::new(),
            paren_token: parens(),
            expr: Box::new(x),
        })
    }

    pub fn method(receiver: Expr, name: &str, args: Vec<Expr>) -> Expr {
        Expr::MethodCall(syn::ExprMethodCall {
            attrs: Vec::new(),
            receiver: Box::new(receiver),
            dot_token: Default::default(),
            method: super::ident(name),
            turbofish: None,
            paren_token: parens(),
            args: args.into_iter().collect(),
        })
    }

    pub fn array(elems: Vec<Expr>) -> Expr {
        Expr::Array(syn::ExprArray {
            attrs: Vec::new(),
            bracket_token: brackets(),
            elems: elems.into_iter().collect(),
        })
    }

    pub fn tuple(elems: Vec<Expr>) -> Expr {
        let mut p: syn::punctuated::Punctuated<Expr, syn::Token![,]> = elems.into_iter().collect();
        if p.len() == 1 {
            p.push_punct(Default::default());
        }
        Expr::Tuple(syn::ExprTuple {
            attrs: Vec::new(),
            paren_token: parens(),
            elems: p,
        })
    }

    pub fn call(func: Expr, args: Vec<Expr>) -> Expr {
        Expr::Call(syn::ExprCall {
            attrs: Vec::new(),
            func: Box::new(func),
            paren_token: parens(),
            args: args.into_iter().collect(),
        })
    }

    /// The path `a::b::..`.
    pub fn path(segments: &[&str]) -> syn::Path {
        syn::Path {
            leading_colon: None,
            segments: segments
                .iter()
                .map(|s| syn::PathSegment::from(super::ident(s)))
                .collect(),
        }
    }

    /// `if !(value > 0.0) { return Err(EvalError::{variant} { {field}: "{text}" }); }`
    pub fn check(value: Expr, variant: &str, field: &str, text: &str) -> syn::Stmt {
        let positive = paren(binary(value, '>', number(Literal::f64_unsuffixed(0.0))));
        let cond = Expr::Unary(syn::ExprUnary {
            attrs: Vec::new(),
            op: UnOp::Not(Default::default()),
            expr: Box::new(positive),
        });
        let error = struct_expr(
            &["EvalError", variant],
            vec![(super::ident(field), string(text))],
        );
        let ret = return_expr(call(var(super::ident("Err")), vec![error]));
        syn::Stmt::Expr(
            Expr::If(syn::ExprIf {
                attrs: Vec::new(),
                if_token: Default::default(),
                cond: Box::new(cond),
                then_branch: block(vec![syn::Stmt::Expr(ret, Some(Default::default()))]),
                else_branch: None,
            }),
            None,
        )
    }

    fn ident_pat(name: Ident) -> syn::Pat {
        syn::Pat::Ident(syn::PatIdent {
            attrs: Vec::new(),
            by_ref: None,
            mutability: None,
            ident: name,
            subpat: None,
        })
    }

    fn deref(name: Ident) -> Expr {
        Expr::Unary(syn::ExprUnary {
            attrs: Vec::new(),
            op: UnOp::Deref(Default::default()),
            expr: Box::new(var(name)),
        })
    }

    fn let_pattern(pat: syn::Pat, init: Expr) -> syn::Stmt {
        syn::Stmt::Local(syn::Local {
            attrs: Vec::new(),
            let_token: Default::default(),
            modifiers: Default::default(),
            pat,
            init: Some(syn::LocalInit {
                eq_token: Default::default(),
                expr: Box::new(init),
                diverge: None,
            }),
            semi_token: Default::default(),
        })
    }

    /// `let {ty} { a, b, .. } = *{from};`
    pub fn unpack_struct(ty: &str, fields: Vec<Ident>, from: &str) -> syn::Stmt {
        let mut punctuated: syn::punctuated::Punctuated<syn::FieldPat, syn::Token![,]> = fields
            .into_iter()
            .map(|f| syn::FieldPat {
                attrs: Vec::new(),
                member: syn::Member::Named(f.clone()),
                colon_token: None,
                pat: Box::new(ident_pat(f)),
            })
            .collect();
        punctuated.push_punct(Default::default());
        let pat = syn::Pat::Struct(syn::PatStruct {
            attrs: Vec::new(),
            qself: None,
            path: path(&[ty]),
            brace_token: braces(),
            fields: punctuated,
            rest: Some(syn::PatRest {
                attrs: Vec::new(),
                dot2_token: Default::default(),
            }),
        });
        let_pattern(pat, deref(super::ident(from)))
    }

    /// `let [a, _, b] = *{from};` (`None` for an element not used).
    pub fn unpack_array(names: Vec<Option<Ident>>, from: Ident) -> syn::Stmt {
        let pat = syn::Pat::Slice(syn::PatSlice {
            attrs: Vec::new(),
            bracket_token: brackets(),
            elems: names
                .into_iter()
                .map(|n| match n {
                    Some(n) => ident_pat(n),
                    None => syn::Pat::Wild(syn::PatWild {
                        attrs: Vec::new(),
                        underscore_token: Default::default(),
                    }),
                })
                .collect(),
        });
        let_pattern(pat, deref(from))
    }

    /// The type `name` or `name<args>`.
    pub fn path_type(name: Ident, args: Vec<syn::Type>) -> syn::Type {
        let mut path: syn::Path = name.into();
        if !args.is_empty() {
            path.segments[0].arguments =
                syn::PathArguments::AngleBracketed(syn::AngleBracketedGenericArguments {
                    colon2_token: None,
                    lt_token: Default::default(),
                    args: args.into_iter().map(syn::GenericArgument::Type).collect(),
                    gt_token: Default::default(),
                });
        }
        syn::Type::Path(syn::TypePath {
            attrs: Vec::new(),
            qself: None,
            path,
        })
    }

    /// `[elem; n]`.
    pub fn array_type(elem: syn::Type, n: usize) -> syn::Type {
        syn::Type::Array(syn::TypeArray {
            attrs: Vec::new(),
            bracket_token: brackets(),
            elem: Box::new(elem),
            semi_token: Default::default(),
            len: number(Literal::usize_unsuffixed(n)),
        })
    }

    /// `(a, b, ..)`.
    pub fn tuple_type(elems: Vec<syn::Type>) -> syn::Type {
        syn::Type::Tuple(syn::TypeTuple {
            attrs: Vec::new(),
            paren_token: parens(),
            elems: elems.into_iter().collect(),
        })
    }

    /// `&elem`.
    pub fn reference(elem: syn::Type) -> syn::Type {
        syn::Type::Reference(syn::TypeReference {
            attrs: Vec::new(),
            and_token: Default::default(),
            lifetime: None,
            mutability: None,
            elem: Box::new(elem),
        })
    }

    /// `#[doc = " line"]` for each line of `text` (a leading space added where there is none).
    pub fn doc(text: &str) -> Vec<syn::Attribute> {
        text.lines()
            .map(|l| {
                let line = if l.starts_with(' ') || l.is_empty() {
                    l.to_string()
                } else {
                    format!(" {l}")
                };
                syn::Attribute {
                    pound_token: Default::default(),
                    style: syn::AttrStyle::Outer,
                    bracket_token: brackets(),
                    meta: syn::Meta::NameValue(syn::MetaNameValue {
                        path: Ident::new("doc", proc_macro2::Span::call_site()).into(),
                        eq_token: Default::default(),
                        value: string(&line),
                    }),
                }
            })
            .collect()
    }

    /// `pub fn name(inputs..) -> output { stmts }` with `attrs`.
    pub fn function(
        attrs: Vec<syn::Attribute>,
        name: Ident,
        inputs: Vec<(Ident, syn::Type)>,
        output: syn::Type,
        stmts: Vec<syn::Stmt>,
    ) -> syn::ItemFn {
        syn::ItemFn {
            attrs,
            vis: public(),
            modifiers: Default::default(),
            sig: signature(name, None, inputs, Some(output)),
            block: Box::new(block(stmts)),
        }
    }

    /// `fn name(receiver, inputs..) -> output` (`-> ()` left out).
    fn signature(
        name: Ident,
        receiver: Option<Receiver>,
        inputs: Vec<(Ident, syn::Type)>,
        output: Option<syn::Type>,
    ) -> syn::Signature {
        let receiver = receiver.map(|r| {
            syn::FnArg::Receiver(syn::Receiver {
                attrs: Vec::new(),
                mutability: None,
                self_token: Default::default(),
                kind: syn::ReceiverKind::Reference(
                    Default::default(),
                    None,
                    (r == Receiver::Mut).then(Default::default),
                ),
            })
        });
        let inputs = inputs.into_iter().map(|(name, ty)| {
            syn::FnArg::Typed(syn::PatType {
                attrs: Vec::new(),
                pat: Box::new(ident_pat(name)),
                colon_token: Default::default(),
                ty: Box::new(ty),
            })
        });
        syn::Signature {
            constness: None,
            asyncness: None,
            safety: syn::Safety::Default,
            abi: None,
            fn_token: Default::default(),
            ident: name,
            generics: Default::default(),
            paren_token: parens(),
            inputs: receiver.into_iter().chain(inputs).collect(),
            variadic: None,
            output: match output {
                Some(ty) => syn::ReturnType::Type(Default::default(), Box::new(ty)),
                None => syn::ReturnType::Default,
            },
        }
    }

    fn block(stmts: Vec<syn::Stmt>) -> syn::Block {
        syn::Block {
            brace_token: braces(),
            stmts,
        }
    }

    /// How a method takes `self`.
    #[derive(Clone, Copy, PartialEq, Eq)]
    pub enum Receiver {
        /// `&self`.
        Ref,
        /// `&mut self`.
        Mut,
    }

    /// A method or associated function of an `impl` block: `fn name(&self, inputs..) -> output`,
    /// public if `public`.
    pub fn impl_fn(
        attrs: Vec<syn::Attribute>,
        public: bool,
        name: &str,
        receiver: Option<Receiver>,
        inputs: Vec<(Ident, syn::Type)>,
        output: Option<syn::Type>,
        stmts: Vec<syn::Stmt>,
    ) -> syn::ImplItem {
        syn::ImplItem::Fn(syn::ImplItemFn {
            attrs,
            vis: if public {
                self::public()
            } else {
                syn::Visibility::Inherited
            },
            modifiers: Default::default(),
            sig: signature(super::ident(name), receiver, inputs, output),
            block: block(stmts),
        })
    }

    /// `impl {trait_} for {ty} { items }`, or `impl {ty} { items }` without a trait.
    pub fn item_impl(trait_: Option<&str>, ty: &str, items: Vec<syn::ImplItem>) -> syn::Item {
        syn::Item::Impl(syn::ItemImpl {
            attrs: Vec::new(),
            modifiers: Default::default(),
            unsafety: None,
            impl_token: Default::default(),
            generics: Default::default(),
            trait_: trait_.map(|t| (path(&[t]), Default::default())),
            self_ty: Box::new(path_type(super::ident(ty), Vec::new())),
            brace_token: braces(),
            items,
        })
    }

    /// `pub struct name { fields }`: each field `(attrs, name, type)`, public.
    pub fn item_struct(
        attrs: Vec<syn::Attribute>,
        name: &str,
        fields: Vec<(Vec<syn::Attribute>, Ident, syn::Type)>,
    ) -> syn::Item {
        let named = fields
            .into_iter()
            .map(|(attrs, name, ty)| syn::Field {
                attrs,
                vis: public(),
                modifiers: Default::default(),
                ident: Some(name),
                colon_token: Some(Default::default()),
                ty,
                default: None,
            })
            .collect();
        syn::Item::Struct(syn::ItemStruct {
            attrs,
            vis: public(),
            struct_token: Default::default(),
            ident: super::ident(name),
            generics: Default::default(),
            fields: syn::Fields::Named(syn::FieldsNamed {
                brace_token: braces(),
                named,
            }),
            semi_token: None,
        })
    }

    /// `pub const name: ty = value;` with `attrs`.
    pub fn item_const(attrs: Vec<syn::Attribute>, name: &str, ty: &str, value: Expr) -> syn::Item {
        syn::Item::Const(syn::ItemConst {
            attrs,
            vis: public(),
            modifiers: Default::default(),
            const_token: Default::default(),
            ident: super::ident(name),
            generics: Default::default(),
            colon_token: Default::default(),
            ty: Box::new(path_type(super::ident(ty), Vec::new())),
            eq_token: Default::default(),
            expr: Box::new(value),
            semi_token: Default::default(),
        })
    }

    /// `pub static name: ty = value;` with `attrs`.
    pub fn item_static(attrs: Vec<syn::Attribute>, name: &str, ty: &str, value: Expr) -> syn::Item {
        syn::Item::Static(syn::ItemStatic {
            attrs,
            vis: public(),
            static_token: Default::default(),
            mutability: syn::StaticMutability::None,
            ident: super::ident(name),
            colon_token: Default::default(),
            ty: Box::new(path_type(super::ident(ty), Vec::new())),
            eq_token: Default::default(),
            expr: Box::new(value),
            semi_token: Default::default(),
        })
    }

    /// `use {root}::{names..};`.
    pub fn item_use(root: &str, names: &[&str]) -> syn::Item {
        let group = syn::UseTree::Group(syn::UseGroup {
            brace_token: braces(),
            items: names
                .iter()
                .map(|n| {
                    syn::UseTree::Name(syn::UseName {
                        ident: super::ident(n),
                    })
                })
                .collect(),
        });
        syn::Item::Use(syn::ItemUse {
            attrs: Vec::new(),
            vis: syn::Visibility::Inherited,
            use_token: Default::default(),
            leading_colon: None,
            tree: syn::UseTree::Path(syn::UsePath {
                ident: super::ident(root),
                colon2_token: Default::default(),
                tree: Box::new(group),
            }),
            semi_token: Default::default(),
        })
    }

    /// `pub mod name { items }` with `attrs`.
    pub fn item_mod(attrs: Vec<syn::Attribute>, name: &str, items: Vec<syn::Item>) -> syn::Item {
        syn::Item::Mod(syn::ItemMod {
            attrs,
            vis: public(),
            unsafety: None,
            mod_token: Default::default(),
            ident: super::ident(name),
            content: Some((braces(), items)),
            semi: None,
        })
    }

    /// The macro call `{path}!(tokens);` as an item.
    pub fn item_macro(path_segments: &[&str], tokens: TokenStream) -> syn::Item {
        syn::Item::Macro(syn::ItemMacro {
            attrs: Vec::new(),
            ident: None,
            mac: syn::Macro {
                path: path(path_segments),
                bang_token: Default::default(),
                delimiter: syn::MacroDelimiter::Paren(parens()),
                tokens,
            },
            semi_token: Some(Default::default()),
        })
    }

    /// The attribute `#[name(tokens)]`.
    pub fn attr_list(name: &str, tokens: TokenStream) -> syn::Attribute {
        syn::Attribute {
            pound_token: Default::default(),
            style: syn::AttrStyle::Outer,
            bracket_token: brackets(),
            meta: syn::Meta::List(syn::MetaList {
                path: path(&[name]),
                delimiter: syn::MacroDelimiter::Paren(parens()),
                tokens,
            }),
        }
    }

    fn public() -> syn::Visibility {
        syn::Visibility::Public(Default::default())
    }

    /// `match value { pattern => body, .. }`, each arm `(pattern, body)`.
    pub fn match_expr(value: Expr, arms: Vec<(syn::Pat, Expr)>) -> Expr {
        Expr::Match(syn::ExprMatch {
            attrs: Vec::new(),
            match_token: Default::default(),
            expr: Box::new(value),
            brace_token: braces(),
            arms: arms
                .into_iter()
                .map(|(pat, body)| syn::Arm {
                    attrs: Vec::new(),
                    pat,
                    fat_arrow_token: Default::default(),
                    body: Box::new(body),
                    comma: Some(Default::default()),
                })
                .collect(),
        })
    }

    /// The pattern that is the string `s`.
    pub fn string_pat(s: &str) -> syn::Pat {
        match string(s) {
            Expr::Lit(l) => syn::Pat::Lit(l),
            _ => unreachable!("a string is a literal"),
        }
    }

    /// The pattern `_`.
    pub fn wild() -> syn::Pat {
        syn::Pat::Wild(syn::PatWild {
            attrs: Vec::new(),
            underscore_token: Default::default(),
        })
    }

    /// `base.name`.
    pub fn field(base: Expr, name: Ident) -> Expr {
        Expr::Field(syn::ExprField {
            attrs: Vec::new(),
            base: Box::new(base),
            dot_token: Default::default(),
            member: syn::Member::Named(name),
        })
    }

    /// `left = right`.
    pub fn assign(left: Expr, right: Expr) -> Expr {
        Expr::Assign(syn::ExprAssign {
            attrs: Vec::new(),
            left: Box::new(left),
            eq_token: Default::default(),
            right: Box::new(right),
        })
    }

    /// `return value`.
    pub fn return_expr(value: Expr) -> Expr {
        Expr::Return(syn::ExprReturn {
            attrs: Vec::new(),
            return_token: Default::default(),
            expr: Some(Box::new(value)),
        })
    }

    /// `&value`.
    pub fn borrow(value: Expr) -> Expr {
        Expr::Reference(syn::ExprReference {
            attrs: Vec::new(),
            and_token: Default::default(),
            mutability: None,
            expr: Box::new(value),
        })
    }

    /// `true` or `false`.
    pub fn boolean(value: bool) -> Expr {
        lit(syn::Lit::Bool(syn::LitBool::new(
            value,
            proc_macro2::Span::call_site(),
        )))
    }

    /// The struct expression `{path} { field: value, .. }`.
    pub fn struct_expr(segments: &[&str], fields: Vec<(Ident, Expr)>) -> Expr {
        Expr::Struct(syn::ExprStruct {
            attrs: Vec::new(),
            qself: None,
            path: path(segments),
            brace_token: braces(),
            fields: fields
                .into_iter()
                .map(|(name, expr)| syn::FieldValue {
                    attrs: Vec::new(),
                    member: syn::Member::Named(name),
                    colon_token: Some(Default::default()),
                    expr,
                })
                .collect(),
            dot2_token: None,
            rest: None,
        })
    }

    pub fn let_stmt(name: Ident, value: Expr) -> syn::Stmt {
        let_pattern(ident_pat(name), value)
    }
}

fn float(r: Rational) -> syn::Expr {
    let lit = |n: i128| ast::number(Literal::f64_unsuffixed(n as f64));
    if r.is_integer() {
        lit(r.numer())
    } else {
        ast::paren(ast::binary(lit(r.numer()), '/', lit(r.denom())))
    }
}

const SUM: u8 = 1;
const PRODUCT: u8 = 2;
const UNARY: u8 = 3;
const POSTFIX: u8 = 4;

impl Emitter {
    fn expr(&self, e: Expr) -> syn::Expr {
        self.at(e, 0)
    }

    /// The syntax of `e` in a context that needs at least precedence `min`.
    fn at(&self, e: Expr, min: u8) -> syn::Expr {
        let (x, prec) = self.raw(e);
        if prec < min { ast::paren(x) } else { x }
    }

    fn raw(&self, e: Expr) -> (syn::Expr, u8) {
        if let Some(name) = self.name(e) {
            return (ast::var(name.clone()), POSTFIX);
        }
        // The node is borrowed, not cloned: a sum's or product's list would be copied.
        e.with_node(|n| match n {
            &Node::Num(r) => {
                if r.is_negative() {
                    (ast::neg(float(r.checked_neg().unwrap_or(r))), UNARY)
                } else {
                    (float(r), POSTFIX)
                }
            }
            &Node::Sym(s) => (ast::var(self.symbol(s)), POSTFIX),
            Node::Add(ts) => {
                // Lead with a term that is not negated, so that `a - b` costs no negation.
                let negated = |t: Expr| coefficient(t).is_negative() && !self.is_named(t);
                let mut order: Vec<Expr> = ts.to_vec();
                if let Some(i) = order.iter().position(|&t| !negated(t)) {
                    let lead = order.remove(i);
                    order.insert(0, lead);
                }
                let mut acc: Option<syn::Expr> = None;
                for &t in order.iter() {
                    let c = coefficient(t);
                    acc = Some(match acc {
                        None => self.at(t, SUM),
                        Some(left) if c.is_negative() && !self.is_named(t) => {
                            ast::binary(left, '-', self.at(-t, PRODUCT))
                        }
                        Some(left) => ast::binary(left, '+', self.at(t, PRODUCT)),
                    });
                }
                (acc.unwrap_or_else(|| float(Rational::ZERO)), SUM)
            }
            Node::Mul(fs) => self.product(fs),
            &Node::Pow(b, x) => match x.as_num() {
                Some(r) if r.is_negative() => self.product(&[e]),
                Some(r) => (self.positive_power(b, r), POSTFIX),
                None => (
                    ast::method(self.receiver(b), "powf", vec![self.expr(x)]),
                    POSTFIX,
                ),
            },
            &Node::Call(f, x) => {
                let name = match f {
                    Func::Sin => "sin",
                    Func::Cos => "cos",
                    Func::Tan => "tan",
                    Func::Exp => "exp",
                    Func::Ln => "ln",
                };
                (ast::method(self.receiver(x), name, Vec::new()), POSTFIX)
            }
            &Node::Atan2(y, x) => (
                ast::method(self.receiver(y), "atan2", vec![self.expr(x)]),
                POSTFIX,
            ),
        })
    }

    /// A method-call receiver: a bare literal needs its type (`2.0_f64.sqrt()`).
    fn receiver(&self, b: Expr) -> syn::Expr {
        match b.as_num() {
            Some(r) if !self.is_named(b) => ast::number(Literal::f64_suffixed(r.to_f64())),
            _ => self.at(b, POSTFIX),
        }
    }

    fn positive_power(&self, b: Expr, r: Rational) -> syn::Expr {
        let powi = |x: syn::Expr, n: i128| {
            ast::method(x, "powi", vec![ast::int(Literal::i32_unsuffixed(n as i32))])
        };
        if let Some(n) = r.as_integer() {
            return powi(self.receiver(b), n);
        }
        if r.denom() == 2 {
            // Through the square root's own node, so that `h^3` and `1 / h` share one `sqrt`.
            let root = symbolic::sqrt(b);
            if r.numer() == 1 && !self.is_named(root) {
                return ast::method(self.receiver(b), "sqrt", Vec::new());
            }
            let rt = self.at(root, POSTFIX);
            return if r.numer() == 1 {
                rt
            } else {
                powi(rt, r.numer())
            };
        }
        ast::method(self.receiver(b), "powf", vec![float(r)])
    }

    fn product(&self, fs: &[Expr]) -> (syn::Expr, u8) {
        // `b^-(2j+1)/2` alone is cheapest as `sqrt(b) * b^-(j+1)` (a multiplication, no division);
        // next to other factors it is one more divisor, `x / sqrt(b)`, one operation instead of two.
        let alone = fs.iter().all(|f| {
            f.as_num()
                .is_none_or(|c| c.is_one() || c.checked_neg().is_some_and(Rational::is_one))
        }) && fs.iter().filter(|f| f.as_num().is_none()).count() == 1;
        let mut coeff = Rational::ONE;
        let mut up: Vec<Expr> = Vec::new();
        let mut down: Vec<syn::Expr> = Vec::new();
        for &f in fs {
            if let Some(r) = f.as_num() {
                coeff = r;
                continue;
            }
            match negative_power(f) {
                Some((b, r)) if !self.is_named(f) => {
                    if let Some(rec) = reciprocal_partner(b, r, &self.present).filter(|_| alone) {
                        up.push(symbolic::sqrt(b));
                        up.push(rec);
                        continue;
                    }
                    let r = r.checked_neg().unwrap_or(r);
                    down.push(if r.is_one() {
                        self.at(b, POSTFIX)
                    } else {
                        self.positive_power(b, r)
                    });
                }
                _ => up.push(f),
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
        if !c.is_one() {
            up.insert(0, num(c));
        }
        let up = self.with_pairs(up);
        let numerator = if up.is_empty() {
            ast::number(Literal::f64_unsuffixed(1.0))
        } else {
            join_star(up.into_iter().map(|k| self.factor(k)).collect())
        };
        let body = match down.len() {
            0 => numerator,
            1 => ast::binary(
                numerator,
                '/',
                down.pop().unwrap_or_else(|| float(Rational::ONE)),
            ),
            _ => ast::binary(numerator, '/', ast::paren(join_star(down))),
        };
        if negative {
            (ast::neg(ast::paren(body)), UNARY)
        } else {
            (body, PRODUCT)
        }
    }

    /// The factors of a product with every shared pair they hold replaced by its key, in the
    /// order the pairs were chosen (the order [`shared_pairs`] replaced them in).
    fn with_pairs(&self, mut keys: Vec<Expr>) -> Vec<Expr> {
        for &(key, a, b) in &self.pairs {
            replace_pair(&mut keys, (key, a, b));
        }
        keys
    }

    /// One factor of a product: the coefficient, a shared pair's name, or an expression.
    fn factor(&self, k: Expr) -> syn::Expr {
        if let Some(&(_, a, b)) = self.pairs.iter().find(|p| p.0 == k) {
            let known = self.pair_names.borrow().get(&k).cloned();
            let name = known.unwrap_or_else(|| {
                let value = ast::binary(self.factor(a), '*', self.factor(b));
                let name = self.fresh_shared();
                self.pending
                    .borrow_mut()
                    .push(ast::let_stmt(name.clone(), value));
                self.pair_names.borrow_mut().insert(k, name.clone());
                name
            });
            return ast::var(name);
        }
        match k.as_num() {
            Some(r) if !self.is_named(k) => float(r),
            _ => self.at(k, PRODUCT),
        }
    }
}

/// Replaces `a` and `b` in `keys` by `key`, where the first of them stood, if `keys` holds both.
fn replace_pair(keys: &mut Vec<Expr>, (key, a, b): (Expr, Expr, Expr)) {
    if let (Some(i), Some(j)) = (
        keys.iter().position(|&k| k == a),
        keys.iter().position(|&k| k == b),
    ) {
        keys[i.min(j)] = key;
        keys.remove(i.max(j));
    }
}

/// `(b, r)` for a factor `b^r` with a negative number `r`.
fn negative_power(f: Expr) -> Option<(Expr, Rational)> {
    f.with_node(|n| match n {
        Node::Pow(b, x) => x.as_num().filter(|r| r.is_negative()).map(|r| (*b, r)),
        _ => None,
    })
}

/// Pairs of factors that several products of the function share (`(4/3) / h^2` in three pivots
/// and the Coriolis terms), chosen greedily, the most shared first: each is computed once, and
/// saves a multiplication in every product but the first. A chosen pair is a factor of its own
/// for later pairs. The factors of a product are as [`Emitter::product`] writes them: its
/// coefficient's magnitude, then every factor not written as a divisor.
fn shared_pairs(nodes: &[Expr], counts: &NodeMap<u32>) -> Vec<(Expr, Expr, Expr)> {
    let named = |f: Expr| counts.get(f) >= 2 && worth_binding(f);
    let mut products: Vec<Vec<Expr>> = nodes
        .iter()
        .filter_map(|&e| {
            e.with_node(|n| match n {
                Node::Mul(fs) => Some(fs.to_vec()),
                _ => None,
            })
        })
        .map(|fs| {
            let mut keys = Vec::with_capacity(fs.len());
            for f in fs {
                match f.as_num() {
                    Some(c) => {
                        let c = if c.is_negative() {
                            c.checked_neg().unwrap_or(c)
                        } else {
                            c
                        };
                        if !c.is_one() {
                            keys.push(num(c));
                        }
                    }
                    None if negative_power(f).is_some() && !named(f) => {}
                    None => keys.push(f),
                }
            }
            keys
        })
        .filter(|keys| keys.len() >= 2)
        .collect();
    // How many products hold each pair, kept up to date as pairs are replaced. A pair is keyed by
    // its two handles, smaller first (an identity, not an order), and carries its factors in
    // canonical order, which breaks ties between pairs: the choice is then the same whatever order
    // the products come in, so they need no sorting.
    let mut tally: FxHashMap<(Expr, Expr), (usize, (Expr, Expr))> = FxHashMap::default();
    let count = |keys: &[Expr], tally: &mut FxHashMap<_, (usize, _)>, add: bool| {
        for (i, &a) in keys.iter().enumerate() {
            for &b in &keys[i + 1..] {
                let key = (a.min(b), a.max(b));
                let (n, _) = tally.entry(key).or_insert_with(|| {
                    let canonical = symbolic::order::cmp_exprs(a, b).is_le();
                    (0, if canonical { (a, b) } else { (b, a) })
                });
                *n = if add { *n + 1 } else { n.saturating_sub(1) };
            }
        }
    };
    for keys in &products {
        count(keys, &mut tally, true);
    }
    let mut pairs = Vec::new();
    loop {
        let best = tally
            .values()
            .filter(|&&(n, _)| n >= 2)
            .max_by(|(n, x), (m, y)| {
                n.cmp(m)
                    .then_with(|| symbolic::order::cmp_exprs(y.0, x.0))
                    .then_with(|| symbolic::order::cmp_exprs(y.1, x.1))
            })
            .map(|&(_, pair)| pair);
        let Some((a, b)) = best else {
            break;
        };
        // A key no model can name: it is never printed, only replaced by its `let`'s name.
        let key = Symbol::free(&format!("shared pair {}", pairs.len() + 1)).expr();
        for keys in &mut products {
            if keys.contains(&a) && keys.contains(&b) {
                count(keys, &mut tally, false);
                replace_pair(keys, (key, a, b));
                count(keys, &mut tally, true);
            }
        }
        pairs.push((key, a, b));
    }
    pairs
}

fn join_star(xs: Vec<syn::Expr>) -> syn::Expr {
    let mut it = xs.into_iter();
    let first = it.next().unwrap_or_else(|| float(Rational::ONE));
    it.fold(first, |acc, x| ast::binary(acc, '*', x))
}

/// Calls `f` on the operands of a node as the emitted code uses them: a half-integer power
/// `b^(k/2)` is computed from the node `sqrt(b)`, so that all powers of one square root share it.
/// (A callback, not a list: this runs several times per node of every function.)
fn for_each_emit_child(e: Expr, present: &NodeSet, mut f: impl FnMut(Expr)) {
    let half_power = e.with_node(|n| match n {
        Node::Pow(b, x) => x
            .as_num()
            .filter(|r| r.denom() == 2 && *r != Rational::HALF)
            .map(|r| (*b, r)),
        _ => None,
    });
    match half_power {
        Some((b, r)) => {
            f(symbolic::sqrt(b));
            if let Some(rec) = reciprocal_partner(b, r, present) {
                f(rec);
            }
        }
        None => e.with_node(|n| symbolic::for_each_child(n, f)),
    }
}

/// For `b^-(2j+1)/2`, the power `b^-(j+1)` if the function computes it anyway: then
/// `b^-(2j+1)/2 = sqrt(b) * b^-(j+1)` costs a multiplication instead of a division.
fn reciprocal_partner(b: Expr, r: Rational, present: &NodeSet) -> Option<Expr> {
    if !r.is_negative() || r.denom() != 2 {
        return None;
    }
    let j1 = (-r.numer() + 1) / 2;
    let rec = symbolic::pow(b, symbolic::num(Rational::int(-j1)));
    present.get(rec).then_some(rec)
}

/// The nodes below `root` (and `root`) not yet in `visited`, children first; marks them visited.
fn unvisited_post_order(root: Expr, visited: &mut NodeSet, present: &NodeSet) -> Vec<Expr> {
    let mut out = Vec::new();
    let mut stack = vec![(root, false)];
    while let Some((e, expanded)) = stack.pop() {
        if expanded {
            out.push(e);
        } else if visited.insert(e) {
            stack.push((e, true));
            // Pushed in reverse, so that the first operand is visited first.
            let first = stack.len();
            for_each_emit_child(e, present, |c| {
                if !visited.get(c) {
                    stack.push((c, false));
                }
            });
            stack[first..].reverse();
        }
    }
    out
}

/// Every node of a function in the order emission meets them: children first, each once, root by
/// root; `ends[i]` is where the nodes that root `i` is the first to need end.
struct Walk {
    nodes: Vec<Expr>,
    ends: Vec<usize>,
}

impl Walk {
    fn new(roots: &[Expr], present: &NodeSet, size: usize) -> Walk {
        let mut visited = NodeSet::new();
        let mut nodes = Vec::with_capacity(size);
        let ends = roots
            .iter()
            .map(|&r| {
                nodes.extend(unvisited_post_order(r, &mut visited, present));
                nodes.len()
            })
            .collect();
        Walk { nodes, ends }
    }

    /// The nodes each root is the first to need, root by root.
    fn segments(&self) -> impl Iterator<Item = &[Expr]> {
        let starts = std::iter::once(0).chain(self.ends.iter().copied());
        starts.zip(&self.ends).map(|(s, &e)| &self.nodes[s..e])
    }

    /// How often each node is referenced (by parents in the DAG, and by the roots).
    fn use_counts(&self, roots: &[Expr], present: &NodeSet) -> NodeMap<u32> {
        let mut counts = NodeMap::new();
        for &e in &self.nodes {
            for_each_emit_child(e, present, |c| *counts.get_mut(c) += 1);
        }
        for &r in roots {
            *counts.get_mut(r) += 1;
        }
        counts
    }
}

/// Adds the symbols under `roots` to `out`, skipping the nodes in `visited` and marking those it
/// meets: a caller whose `out` only grows can share `visited` among calls, and so meets every node
/// once however much the expressions it asks about share.
fn add_symbols(roots: &[Expr], visited: &mut NodeSet, out: &mut FxHashSet<Symbol>) {
    let mut stack: Vec<Expr> = roots.to_vec();
    while let Some(e) = stack.pop() {
        if !visited.insert(e) {
            continue;
        }
        e.with_node(|n| match n {
            Node::Sym(s) => {
                out.insert(*s);
            }
            n => symbolic::for_each_child(n, |c| {
                if !visited.get(c) {
                    stack.push(c);
                }
            }),
        });
    }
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

/// Emits one function as a syntax tree, returning `Result<_, error_type>` (a type's name); returns
/// it and its operation counts.
pub fn function(spec: &FunctionSpec, error_type: &str) -> (syn::ItemFn, OpStats) {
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
    let mut present = NodeSet::new();
    order.iter().for_each(|&e| *present.get_mut(e) = true);
    let walk = Walk::new(&roots, &present, order.len());
    let counts = walk.use_counts(&roots, &present);
    let used: FxHashSet<Symbol> = order.iter().filter_map(|e| e.as_symbol()).collect();
    let mut mentioned: Vec<Symbol> = used.iter().copied().collect();
    mentioned.extend(spec.args.iter().flat_map(|a| a.symbols.iter().copied()));
    mentioned.extend(temps.iter().map(|t| t.symbol));
    let mut em = Emitter::new(&mentioned, present);
    em.pairs = shared_pairs(&order, &counts);
    // At most: the unpacking, a `let` per shared node and pair, a `let` and a check per
    // temporary, the other checks, and the result.
    let shared = walk.nodes.iter().filter(|&&e| counts.get(e) >= 2).count();
    let checks = spec.domain.len() + spec.program.checks.len();
    let mut body: Vec<syn::Stmt> = Vec::with_capacity(
        spec.args.len() + 2 + shared + em.pairs.len() + 2 * temps.len() + checks,
    );
    // Unpack exactly the arguments and parameters the body uses.
    let mut params: Vec<Symbol> = used
        .iter()
        .copied()
        .filter(|s| s.kind() == SymbolKind::Parameter)
        .collect();
    params.sort_by_key(|s| s.name());
    let p_ident = ident(if params.is_empty() { "_p" } else { "p" });
    if !params.is_empty() {
        let names = params.iter().map(|s| ident(&s.name())).collect();
        body.push(ast::unpack_struct("Params", names, "p"));
    }
    let mut inputs = vec![(
        p_ident,
        ast::reference(ast::path_type(ident("Params"), Vec::new())),
    )];
    for a in &spec.args {
        let used_any = a.symbols.iter().any(|s| used.contains(s));
        let an = ident(&if used_any {
            a.name.to_string()
        } else {
            format!("_{}", a.name)
        });
        let f64_ty = ast::path_type(ident("f64"), Vec::new());
        inputs.push((
            an.clone(),
            ast::reference(ast::array_type(f64_ty, a.symbols.len())),
        ));
        if used_any {
            let names = a
                .symbols
                .iter()
                .map(|s| used.contains(s).then(|| em.symbol(*s)))
                .collect();
            body.push(ast::unpack_array(names, an.clone()));
        }
    }
    let unpacked = body.len();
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
    let mut bind_shared =
        |root: Expr, include_root: bool, em: &mut Emitter, body: &mut Vec<syn::Stmt>| {
            let nodes = segments.next().unwrap_or_default();
            debug_assert!(nodes.last().is_none_or(|&last| last == root));
            for &e in nodes {
                if (e != root || include_root) && counts.get(e) >= 2 && worth_binding(e) {
                    let value = em.expr(e);
                    body.extend(em.take_pending());
                    // A node that is exactly a shared pair already has the pair's name.
                    if let Some(name) = ast::as_var(&value) {
                        em.names.insert(e, name);
                        continue;
                    }
                    let name = em.fresh_shared();
                    body.push(ast::let_stmt(name.clone(), value));
                    em.names.insert(e, name);
                }
            }
        };

    for (e, text) in &spec.domain {
        let e = positivity_of(*e);
        bind_shared(e, true, &mut em, &mut body);
        // A comparison binds more loosely than any arithmetic.
        let v = em.at(e, SUM);
        body.extend(em.take_pending());
        stats.checks += 1;
        body.push(ast::check(v, "OutOfDomain", "constraint", text));
    }
    for &c in &spec.program.checks {
        let text = c.to_string();
        let c = positivity_of(c);
        bind_shared(c, true, &mut em, &mut body);
        let v = em.at(c, SUM);
        body.extend(em.take_pending());
        stats.checks += 1;
        body.push(ast::check(v, "Singular", "pivot", &text));
    }
    let redundant = redundant_checks(spec, &temps);
    for t in &temps {
        bind_shared(t.value, false, &mut em, &mut body);
        let value = em.expr(t.value);
        body.extend(em.take_pending());
        // A temporary that is exactly a value already named (`cos(theta)`, bound for a domain
        // check) takes that name rather than a `let` of its own.
        if !t.must_be_positive
            && !t.must_be_nonzero
            && let Some(existing) = ast::as_var(&value)
        {
            em.symbols.insert(t.symbol, existing);
            continue;
        }
        let name = em.symbol(t.symbol);
        body.push(ast::let_stmt(name.clone(), value));
        // Where the same value turns up again (`1 + Y^2 / h^2` in a pivot and in the Coriolis
        // terms), the temporary stands for it.
        if worth_binding(t.value) {
            em.names.entry(t.value).or_insert_with(|| name.clone());
        }
        let checked = if t.must_be_nonzero {
            // `abs() > 0` fails for zero and for NaN alike.
            Some(ast::method(ast::var(name.clone()), "abs", Vec::new()))
        } else {
            (t.must_be_positive && !redundant.contains(&t.symbol)).then(|| ast::var(name.clone()))
        };
        if let Some(value) = checked {
            stats.checks += 1;
            body.push(ast::check(value, "Singular", "pivot", &name.to_string()));
        }
    }
    for &o in &outputs {
        bind_shared(o, false, &mut em, &mut body);
    }
    let value = output.value(&em);
    body.extend(em.take_pending());
    let computed = &body[unpacked..];
    stats.lets = computed
        .iter()
        .filter(|s| matches!(s, syn::Stmt::Local(_)))
        .count();
    stats.ops_emitted = computed.iter().map(stmt_ops).sum::<u64>() + expr_ops(&value);

    let error_type = ast::path_type(ident(error_type), Vec::new());
    let result = ast::path_type(ident("Result"), vec![output.ty(), error_type]);
    body.push(syn::Stmt::Expr(
        ast::call(ast::var(ident("Ok")), vec![value]),
        None,
    ));
    let item = ast::function(ast::doc(&spec.doc), ident(spec.name), inputs, result, body);
    (item, stats)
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
    let mut guarded: FxHashSet<Symbol> = FxHashSet::default();
    let mut visited = NodeSet::new();
    for (t, provable) in temps.iter().zip(provable).rev() {
        let checked = t.must_be_positive && !(provable && guarded.contains(&t.symbol));
        if !checked && t.must_be_positive {
            redundant.insert(t.symbol);
        }
        if checked || guarded.contains(&t.symbol) {
            add_symbols(&[t.value], &mut visited, &mut guarded);
        }
    }
    redundant
}

/// The temporaries the outputs need, in program order: a program built for several purposes (the
/// internal dynamics and their Jacobians) leaves some unused by any one function.
fn live_temps<'a>(program: &'a Program, outputs: &[Expr]) -> Vec<&'a crate::program::Temp> {
    let mut visited = NodeSet::new();
    let mut live = FxHashSet::default();
    add_symbols(outputs, &mut visited, &mut live);
    let mut keep = vec![false; program.temps.len()];
    for (i, t) in program.temps.iter().enumerate().rev() {
        // Pivot checks stay even when unused: a singular matrix must be reported.
        if live.contains(&t.symbol) || t.must_be_positive || t.must_be_nonzero {
            keep[i] = true;
            add_symbols(&[t.value], &mut visited, &mut live);
        }
    }
    program
        .temps
        .iter()
        .zip(keep)
        .filter_map(|(t, k)| k.then_some(t))
        .collect()
}

/// The floating-point arithmetic in emitted code: binary and unary operations and method calls
/// (`powi(n)` as its multiplications). A division of two literals is folded by the compiler and
/// not counted; nor are the comparisons of checks (counted in [`OpStats::checks`]), so that the
/// count is that of the equations, comparable with `ops_tree` and with generators that check
/// nothing.
fn stmt_ops(s: &syn::Stmt) -> u64 {
    match s {
        syn::Stmt::Local(l) => l.init.as_ref().map_or(0, |i| expr_ops(&i.expr)),
        syn::Stmt::Expr(e, _) => expr_ops(e),
        syn::Stmt::Item(_) | syn::Stmt::Macro(_) => 0,
    }
}

fn expr_ops(e: &syn::Expr) -> u64 {
    use syn::Expr as E;
    let all = |es: &mut dyn Iterator<Item = &syn::Expr>| es.map(expr_ops).sum::<u64>();
    match e {
        E::Binary(b) => {
            let literals = matches!(&*b.left, E::Lit(_)) && matches!(&*b.right, E::Lit(_));
            let folded = literals && matches!(b.op, syn::BinOp::Div(_));
            let comparison = matches!(b.op, syn::BinOp::Gt(_));
            u64::from(!folded && !comparison) + expr_ops(&b.left) + expr_ops(&b.right)
        }
        E::Unary(u) => u64::from(matches!(u.op, syn::UnOp::Neg(_))) + expr_ops(&u.expr),
        E::MethodCall(m) => {
            let own = match (m.method.to_string().as_str(), m.args.first()) {
                (
                    "powi",
                    Some(E::Lit(syn::ExprLit {
                        lit: syn::Lit::Int(n),
                        ..
                    })),
                ) => {
                    let n: u32 = n.base10_parse().unwrap_or(2);
                    u64::from(32 - n.leading_zeros() - 1 + n.count_ones().saturating_sub(1))
                }
                _ => 1,
            };
            own + expr_ops(&m.receiver) + all(&mut m.args.iter())
        }
        E::Paren(p) => expr_ops(&p.expr),
        E::Array(a) => all(&mut a.elems.iter()),
        E::Tuple(t) => all(&mut t.elems.iter()),
        E::Call(c) => all(&mut c.args.iter()),
        E::If(i) => expr_ops(&i.cond) + i.then_branch.stmts.iter().map(stmt_ops).sum::<u64>(),
        E::Return(r) => r.expr.as_deref().map_or(0, expr_ops),
        E::Struct(s) => s.fields.iter().map(|f| expr_ops(&f.expr)).sum(),
        _ => 0,
    }
}

/// Operation count of the roots written out as trees (no sharing), saturating; `order` is their
/// nodes, children first.
fn tree_ops(roots: &[Expr], order: &[Expr]) -> u64 {
    let mut memo: NodeMap<u64> = NodeMap::new();
    for &e in order {
        let mut total = node_ops(e);
        e.with_node(|n| {
            symbolic::for_each_child(n, |c| total = total.saturating_add(memo.get(c)));
        });
        *memo.get_mut(e) = total;
    }
    roots
        .iter()
        .fold(0u64, |acc, &r| acc.saturating_add(memo.get(r)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use quote::quote;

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
        let (item, stats) = function(&spec, "EvalError");
        (quote!(#item).to_string(), stats)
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
    fn shared_pairs_do_not_depend_on_the_order_of_the_nodes() {
        // Products of overlapping subsets of a few factors (a coefficient, symbols, a reciprocal
        // power), so that many pairs tie on their counts and the choice rests on the tie-break.
        let xs = ["a", "b", "c", "d", "e", "f"].map(|n| Symbol::coordinate(n).expr());
        let half = num(Rational::new(1, 2).unwrap_or(Rational::ONE));
        let mut state = 7u32;
        let mut next = || {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            state >> 16
        };
        let roots: Vec<Expr> = (0..40)
            .map(|_| {
                let mut p = if next() % 3 == 0 {
                    half
                } else {
                    num(Rational::ONE)
                };
                for &x in &xs {
                    if next() % 2 == 0 {
                        p = p * x;
                    }
                }
                if next() % 4 == 0 {
                    p = p * xs[0].recip();
                }
                p + xs[next() as usize % xs.len()]
            })
            .collect();
        let order = post_order(&roots);
        let mut present = NodeSet::new();
        order.iter().for_each(|&e| *present.get_mut(e) = true);
        let counts = Walk::new(&roots, &present, order.len()).use_counts(&roots, &present);
        let pairs = |nodes: &[Expr]| -> Vec<(Expr, Expr)> {
            shared_pairs(nodes, &counts)
                .into_iter()
                .map(|(_, a, b)| (a, b))
                .collect()
        };
        let forward = pairs(&order);
        assert!(forward.len() >= 3, "{forward:?}");
        let mut reversed = order.clone();
        reversed.reverse();
        assert_eq!(pairs(&reversed), forward);
        let mut rotated = order.clone();
        rotated.rotate_left(order.len() / 3);
        assert_eq!(pairs(&rotated), forward);
    }
}
