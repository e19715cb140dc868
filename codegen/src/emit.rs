//! Rust emission: expressions and straight-line programs to Rust functions, every
//! subexpression used more than once bound once with `let` (the hash-consed graph makes common
//! subexpressions plain to see: a node with two parents is one). The statements are printed here,
//! as prettyplease prints them; the formatter gets the function around them (its doc comment,
//! signature and unpacking) as a `syn` tree.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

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
    names: FxHashMap<Expr, Rc<str>>,
    /// The identifier of every symbol the function mentions.
    symbols: FxHashMap<Symbol, Rc<str>>,
    /// Every identifier in use, so that generated names never shadow the model's.
    taken: RefCell<FxHashSet<String>>,
    /// Every node of the function, to know which powers are computed anyway.
    present: NodeSet,
    /// Products of two factors that several products share, in the order they were chosen:
    /// `(key, a, b)`, `key` standing for `a * b` in later pairs.
    pairs: Vec<(Expr, Expr, Expr)>,
    /// The names of the pairs bound so far.
    pair_names: RefCell<FxHashMap<Expr, Rc<str>>>,
    /// `let`s of pairs first needed by the statement being built, to go before it: `(name, value)`.
    pending: RefCell<Vec<(Rc<str>, Code)>>,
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
                slot.insert(Rc::from(name.as_str()));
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
    fn fresh(&self, base: &str) -> Rc<str> {
        let mut taken = self.taken.borrow_mut();
        let mut name = base.to_string();
        while taken.contains(&name) {
            name.push('_');
        }
        let id = Rc::from(name.as_str());
        taken.insert(name);
        id
    }

    /// A fresh name for the next shared subexpression.
    fn fresh_shared(&self) -> Rc<str> {
        let n = self.next.get();
        self.next.set(n + 1);
        self.fresh(&format!("s{n}"))
    }

    /// Statements the last expressions built need before them (the `let`s of new pairs).
    fn take_pending(&self, body: &mut Body) {
        for (name, value) in self.pending.borrow_mut().drain(..) {
            body.bind(&name, value);
        }
    }

    /// The name bound to `e`, if any.
    fn name(&self, e: Expr) -> Option<&Rc<str>> {
        self.names.get(&e)
    }

    fn is_named(&self, e: Expr) -> bool {
        self.name(e).is_some()
    }

    fn symbol(&self, s: Symbol) -> Rc<str> {
        self.symbols
            .get(&s)
            .cloned()
            .unwrap_or_else(|| Rc::from(rust_name(s).as_str()))
    }
}

fn ident(s: &str) -> Ident {
    Ident::new(s, Span::call_site())
}

/// Builders of Rust syntax trees: the functions around their statements and the module's
/// scaffolding are `syn` nodes made directly, so that the formatter gets its tree without a round
/// trip through tokens and a parse (most of emission's time otherwise).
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

    /// An integer as `Lit::Int`: the formatter keeps an array of them on one line.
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

    /// The statement [`super::MARKER`].
    pub fn marker() -> syn::Stmt {
        syn::Stmt::Local(syn::Local {
            attrs: Vec::new(),
            let_token: Default::default(),
            modifiers: Default::default(),
            pat: ident_pat(super::ident("__printed")),
            init: None,
            semi_token: Default::default(),
        })
    }
}

/// An expression of the emitted code, in the few forms the emitter writes. Lighter to build than
/// `syn`'s trees (no spans, no punctuation), it is printed by the emitter as the formatter would
/// print it: on one line where its statement fits (almost all of them), else broken by
/// [`layout`], the formatter's algorithm. A `syn` tree is made of it only where a statement holds
/// something `layout` does not know.
#[derive(Clone, Debug, PartialEq)]
enum Code {
    /// A variable.
    Var(Rc<str>),
    /// A number, printed as `Literal::f64_unsuffixed` prints it (`2.0`, `0.35`).
    Float(f64),
    /// A number with its type, as a method's receiver (`2f64.sqrt()`).
    Typed(f64),
    /// An integer (`powi`'s exponent).
    Int(i32),
    /// `left op right`, `op` one of `+ - * /`.
    Binary(Box<(Code, Code)>, char),
    /// `-x`.
    Neg(Box<Code>),
    /// `(x)`.
    Paren(Box<Code>),
    /// `receiver.name(args)`.
    Method(Box<Code>, &'static str, Vec<Code>),
    /// `[a, b, ..]`.
    Array(Vec<Code>),
    /// `(a, b, ..)`, `(a,)` for one.
    Tuple(Vec<Code>),
    /// `name(args)`.
    Call(&'static str, Vec<Code>),
}

/// The precedences the formatter compares to decide where an operand needs parentheses of its
/// own (prettyplease's `Precedence`, the levels the emitted code meets).
#[derive(Clone, Copy, PartialEq, PartialOrd)]
enum Binding {
    Sum,
    Product,
    Prefix,
    Unambiguous,
}

impl Code {
    fn binary(left: Code, op: char, right: Code) -> Code {
        Code::Binary(Box::new((left, right)), op)
    }

    fn paren(x: Code) -> Code {
        Code::Paren(Box::new(x))
    }

    fn neg(x: Code) -> Code {
        Code::Neg(Box::new(x))
    }

    fn method(receiver: Code, name: &'static str, args: Vec<Code>) -> Code {
        Code::Method(Box::new(receiver), name, args)
    }

    /// The variable this is, if it is one.
    fn as_var(&self) -> Option<&Rc<str>> {
        match self {
            Code::Var(name) => Some(name),
            _ => None,
        }
    }

    fn is_literal(&self) -> bool {
        matches!(self, Code::Float(_) | Code::Typed(_) | Code::Int(_))
    }

    fn binding(&self) -> Binding {
        match self {
            Code::Binary(_, '+' | '-') => Binding::Sum,
            Code::Binary(..) => Binding::Product,
            Code::Neg(_) => Binding::Prefix,
            _ => Binding::Unambiguous,
        }
    }

    /// Appends the code on one line, exactly as prettyplease prints it when nothing breaks,
    /// parentheses it adds included (an operand that binds as loosely as its operator on the
    /// right, or more loosely on the left, gets them).
    fn write_flat(&self, out: &mut String) {
        use std::fmt::Write;
        let grouped = |x: &Code, group: bool, out: &mut String| {
            if group {
                out.push('(');
                x.write_flat(out);
                out.push(')');
            } else {
                x.write_flat(out);
            }
        };
        let list = |xs: &[Code], out: &mut String| {
            for (i, x) in xs.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                x.write_flat(out);
            }
        };
        match self {
            Code::Var(name) => out.push_str(name),
            Code::Float(x) => {
                let start = out.len();
                let _ = write!(out, "{x}");
                if !out[start..].contains('.') {
                    out.push_str(".0");
                }
            }
            Code::Typed(x) => {
                let _ = write!(out, "{x}f64");
            }
            Code::Int(n) => {
                let _ = write!(out, "{n}");
            }
            Code::Binary(operands, op) => {
                let (left, right) = &**operands;
                let own = self.binding();
                grouped(left, left.binding() < own, out);
                out.push(' ');
                out.push(*op);
                out.push(' ');
                grouped(right, right.binding() <= own, out);
            }
            Code::Neg(x) => {
                out.push('-');
                grouped(x, x.binding() < Binding::Prefix, out);
            }
            Code::Paren(x) => grouped(x, true, out),
            Code::Method(receiver, name, args) => {
                grouped(receiver, receiver.binding() < Binding::Unambiguous, out);
                out.push('.');
                out.push_str(name);
                out.push('(');
                list(args, out);
                out.push(')');
            }
            Code::Array(xs) => {
                out.push('[');
                list(xs, out);
                out.push(']');
            }
            Code::Tuple(xs) => {
                out.push('(');
                list(xs, out);
                if xs.len() == 1 {
                    out.push(',');
                }
                out.push(')');
            }
            Code::Call(name, args) => {
                out.push_str(name);
                out.push('(');
                list(args, out);
                out.push(')');
            }
        }
    }

    /// The same expression as a `syn` tree, for the formatter.
    fn to_syn(&self) -> syn::Expr {
        let all = |xs: &[Code]| xs.iter().map(Code::to_syn).collect();
        match self {
            Code::Var(name) => ast::var(ident(name)),
            Code::Float(x) => ast::number(Literal::f64_unsuffixed(*x)),
            Code::Typed(x) => ast::number(Literal::f64_suffixed(*x)),
            Code::Int(n) => ast::int(Literal::i32_unsuffixed(*n)),
            Code::Binary(operands, op) => {
                ast::binary(operands.0.to_syn(), *op, operands.1.to_syn())
            }
            Code::Neg(x) => ast::neg(x.to_syn()),
            Code::Paren(x) => ast::paren(x.to_syn()),
            Code::Method(receiver, name, args) => ast::method(receiver.to_syn(), name, all(args)),
            Code::Array(xs) => ast::array(all(xs)),
            Code::Tuple(xs) => ast::tuple(all(xs)),
            Code::Call(name, args) => ast::call(ast::var(ident(name)), all(args)),
        }
    }

    /// The floating-point arithmetic the code does: binary and unary operations and method calls
    /// (`powi(n)` as its multiplications). A division of two literals is folded by the compiler
    /// and not counted; nor are the comparisons of checks (counted in [`OpStats::checks`]), so
    /// that the count is that of the equations, comparable with `ops_tree` and with generators
    /// that check nothing.
    fn ops(&self) -> u64 {
        let all = |xs: &[Code]| xs.iter().map(Code::ops).sum::<u64>();
        match self {
            Code::Var(_) | Code::Float(_) | Code::Typed(_) | Code::Int(_) => 0,
            Code::Binary(operands, op) => {
                let (left, right) = &**operands;
                let folded = *op == '/' && left.is_literal() && right.is_literal();
                u64::from(!folded) + left.ops() + right.ops()
            }
            Code::Neg(x) => 1 + x.ops(),
            Code::Paren(x) => x.ops(),
            Code::Method(receiver, name, args) => {
                let own = match (*name, args.first()) {
                    ("powi", Some(&Code::Int(n))) => {
                        let n = u32::try_from(n).unwrap_or(2);
                        u64::from(32 - n.leading_zeros() - 1 + n.count_ones().saturating_sub(1))
                    }
                    _ => 1,
                };
                own + receiver.ops() + all(args)
            }
            Code::Array(xs) | Code::Tuple(xs) | Code::Call(_, xs) => all(xs),
        }
    }
}

/// The room a statement has on its line: prettyplease's margin (89 columns) less the indentation
/// of a function's body in the module (8). The formatter breaks nothing in a statement that fits
/// (no construct the emitter writes in a `let` breaks otherwise), so that one is written as it
/// is; [`layout`] breaks a longer one.
const STATEMENT_WIDTH: usize = 89 - 8;

/// The statement that stands, in the tree given to the formatter, for one the emitter printed: a
/// `let` without a value, which the emitter never writes otherwise.
const MARKER: &str = "let __printed;";

/// One statement of a function's body.
enum Line {
    /// Printed by the emitter: its lines, the first without its indentation.
    Printed(String),
    /// Left to the formatter.
    Tree(Box<syn::Stmt>),
}

/// An emitted function: the tree for the formatter, with a [`MARKER`] for each statement the
/// emitter printed, and those statements in order.
pub(crate) struct Function {
    item: syn::ItemFn,
    printed: Vec<String>,
}

impl Function {
    /// The function's text: `format` formats its item in the module, and the statements the
    /// emitter printed take the place of their markers.
    pub(crate) fn into_text(self, format: impl FnOnce(syn::Item) -> String) -> String {
        let formatted = format(syn::Item::Fn(self.item));
        let mut printed = self.printed.into_iter();
        let mut text = String::with_capacity(formatted.len() + 48 * printed.len());
        for line in formatted.split_inclusive('\n') {
            let code = line.trim_start_matches(' ');
            if code.trim_end() == MARKER {
                let indent = &line[..line.len() - code.len()];
                debug_assert_eq!(indent.len(), 8, "a function's body in the module");
                text.push_str(indent);
                text.push_str(&printed.next().unwrap_or_default());
                text.push('\n');
            } else {
                text.push_str(line);
            }
        }
        text
    }
}

/// The statements of a function's body as they are made, with the counts `OpStats` reports.
#[derive(Default)]
struct Body {
    lines: Vec<Line>,
    ops: u64,
    lets: usize,
}

impl Body {
    fn tree(&mut self, stmt: syn::Stmt) {
        self.lines.push(Line::Tree(Box::new(stmt)));
    }

    /// `let name = value;`, broken as the formatter breaks it where it does not fit on its line.
    fn bind(&mut self, name: &str, value: Code) {
        self.ops += value.ops();
        self.lets += 1;
        let mut line = String::with_capacity(STATEMENT_WIDTH);
        line.push_str("let ");
        line.push_str(name);
        line.push_str(" = ");
        value.write_flat(&mut line);
        line.push(';');
        if line.len() > STATEMENT_WIDTH {
            line = match layout::let_statement(name, &value) {
                Some(broken) => broken,
                None => return self.tree(ast::let_stmt(ident(name), value.to_syn())),
            };
        }
        self.lines.push(Line::Printed(line));
    }

    /// The function's value, `Ok(value)`.
    fn tail(&mut self, value: Code) {
        self.ops += value.ops();
        let value = Code::Call("Ok", vec![value]);
        match layout::tail(&value) {
            Some(text) => self.lines.push(Line::Printed(text)),
            None => self.tree(syn::Stmt::Expr(value.to_syn(), None)),
        }
    }

    /// `if !(value > 0.0) { return Err(..) }`; the comparison is not counted.
    fn check(&mut self, value: Code, variant: &str, field: &str, text: &str) {
        self.ops += value.ops();
        match layout::check(&value, variant, field, text) {
            Some(text) => self.lines.push(Line::Printed(text)),
            None => self.tree(ast::check(value.to_syn(), variant, field, text)),
        }
    }

    /// The statements as a function's block, with markers, and the statements printed.
    fn finish(self) -> (Vec<syn::Stmt>, Vec<String>) {
        let mut printed = Vec::new();
        let stmts = self
            .lines
            .into_iter()
            .map(|line| match line {
                Line::Tree(stmt) => *stmt,
                Line::Printed(text) => {
                    printed.push(text);
                    ast::marker()
                }
            })
            .collect();
        (stmts, printed)
    }
}

fn float(r: Rational) -> Code {
    let lit = |n: i128| Code::Float(n as f64);
    if r.is_integer() {
        lit(r.numer())
    } else {
        Code::paren(Code::binary(lit(r.numer()), '/', lit(r.denom())))
    }
}

const SUM: u8 = 1;
const PRODUCT: u8 = 2;
const UNARY: u8 = 3;
const POSTFIX: u8 = 4;

impl Emitter {
    fn expr(&self, e: Expr) -> Code {
        self.at(e, 0)
    }

    /// The code of `e` in a context that needs at least precedence `min`.
    fn at(&self, e: Expr, min: u8) -> Code {
        let (x, prec) = self.raw(e);
        if prec < min { Code::paren(x) } else { x }
    }

    fn raw(&self, e: Expr) -> (Code, u8) {
        if let Some(name) = self.name(e) {
            return (Code::Var(name.clone()), POSTFIX);
        }
        // The node is borrowed, not cloned: a sum's or product's list would be copied.
        e.with_node(|n| match n {
            &Node::Num(r) => {
                if r.is_negative() {
                    (Code::neg(float(r.checked_neg().unwrap_or(r))), UNARY)
                } else {
                    (float(r), POSTFIX)
                }
            }
            &Node::Sym(s) => (Code::Var(self.symbol(s)), POSTFIX),
            Node::Add(ts) => {
                // Lead with a term that is not negated, so that `a - b` costs no negation.
                let negated = |t: Expr| coefficient(t).is_negative() && !self.is_named(t);
                let mut order: Vec<Expr> = ts.to_vec();
                if let Some(i) = order.iter().position(|&t| !negated(t)) {
                    let lead = order.remove(i);
                    order.insert(0, lead);
                }
                let mut acc: Option<Code> = None;
                for &t in order.iter() {
                    let c = coefficient(t);
                    acc = Some(match acc {
                        None => self.at(t, SUM),
                        Some(left) if c.is_negative() && !self.is_named(t) => {
                            Code::binary(left, '-', self.at(-t, PRODUCT))
                        }
                        Some(left) => Code::binary(left, '+', self.at(t, PRODUCT)),
                    });
                }
                (acc.unwrap_or_else(|| float(Rational::ZERO)), SUM)
            }
            Node::Mul(fs) => self.product(fs),
            &Node::Pow(b, x) => match x.as_num() {
                Some(r) if r.is_negative() => self.product(&[e]),
                Some(r) => (self.positive_power(b, r), POSTFIX),
                None => (
                    Code::method(self.receiver(b), "powf", vec![self.expr(x)]),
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
                (Code::method(self.receiver(x), name, Vec::new()), POSTFIX)
            }
            &Node::Atan2(y, x) => (
                Code::method(self.receiver(y), "atan2", vec![self.expr(x)]),
                POSTFIX,
            ),
        })
    }

    /// A method-call receiver: a bare literal needs its type (`2.0_f64.sqrt()`).
    fn receiver(&self, b: Expr) -> Code {
        match b.as_num() {
            Some(r) if !self.is_named(b) => Code::Typed(r.to_f64()),
            _ => self.at(b, POSTFIX),
        }
    }

    fn positive_power(&self, b: Expr, r: Rational) -> Code {
        let powi = |x: Code, n: i128| Code::method(x, "powi", vec![Code::Int(n as i32)]);
        if let Some(n) = r.as_integer() {
            return powi(self.receiver(b), n);
        }
        if r.denom() == 2 {
            // Through the square root's own node, so that `h^3` and `1 / h` share one `sqrt`.
            let root = symbolic::sqrt(b);
            if r.numer() == 1 && !self.is_named(root) {
                return Code::method(self.receiver(b), "sqrt", Vec::new());
            }
            let rt = self.at(root, POSTFIX);
            return if r.numer() == 1 {
                rt
            } else {
                powi(rt, r.numer())
            };
        }
        Code::method(self.receiver(b), "powf", vec![float(r)])
    }

    fn product(&self, fs: &[Expr]) -> (Code, u8) {
        // `b^-(2j+1)/2` alone is cheapest as `sqrt(b) * b^-(j+1)` (a multiplication, no division);
        // next to other factors it is one more divisor, `x / sqrt(b)`, one operation instead of two.
        let alone = fs.iter().all(|f| {
            f.as_num()
                .is_none_or(|c| c.is_one() || c.checked_neg().is_some_and(Rational::is_one))
        }) && fs.iter().filter(|f| f.as_num().is_none()).count() == 1;
        let mut coeff = Rational::ONE;
        let mut up: Vec<Expr> = Vec::new();
        let mut down: Vec<Code> = Vec::new();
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
            Code::Float(1.0)
        } else {
            join_star(up.into_iter().map(|k| self.factor(k)).collect())
        };
        let body = match down.len() {
            0 => numerator,
            1 => Code::binary(
                numerator,
                '/',
                down.pop().unwrap_or_else(|| float(Rational::ONE)),
            ),
            _ => Code::binary(numerator, '/', Code::paren(join_star(down))),
        };
        if negative {
            (Code::neg(Code::paren(body)), UNARY)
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
    fn factor(&self, k: Expr) -> Code {
        if let Some(&(_, a, b)) = self.pairs.iter().find(|p| p.0 == k) {
            let known = self.pair_names.borrow().get(&k).cloned();
            let name = known.unwrap_or_else(|| {
                let value = Code::binary(self.factor(a), '*', self.factor(b));
                let name = self.fresh_shared();
                self.pending.borrow_mut().push((name.clone(), value));
                self.pair_names.borrow_mut().insert(k, name.clone());
                name
            });
            return Code::Var(name);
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

fn join_star(xs: Vec<Code>) -> Code {
    let mut it = xs.into_iter();
    let first = it.next().unwrap_or_else(|| float(Rational::ONE));
    it.fold(first, |acc, x| Code::binary(acc, '*', x))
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
pub(crate) fn function(spec: &FunctionSpec, error_type: &str) -> (Function, OpStats) {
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
    let mut body = Body {
        lines: Vec::with_capacity(
            spec.args.len() + 2 + shared + em.pairs.len() + 2 * temps.len() + checks,
        ),
        ..Body::default()
    };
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
        body.tree(ast::unpack_struct("Params", names, "p"));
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
                .map(|s| used.contains(s).then(|| ident(&em.symbol(*s))))
                .collect();
            body.tree(ast::unpack_array(names, an.clone()));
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
                    em.names.insert(e, name.clone());
                    continue;
                }
                let name = em.fresh_shared();
                body.bind(&name, value);
                em.names.insert(e, name);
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
            em.symbols.insert(t.symbol, existing.clone());
            continue;
        }
        let name = em.symbol(t.symbol);
        body.bind(&name, value);
        // Where the same value turns up again (`1 + Y^2 / h^2` in a pivot and in the Coriolis
        // terms), the temporary stands for it.
        if worth_binding(t.value) {
            em.names.entry(t.value).or_insert_with(|| name.clone());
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

    let error_type = ast::path_type(ident(error_type), Vec::new());
    let result = ast::path_type(ident("Result"), vec![output.ty(), error_type]);
    let (stmts, printed) = body.finish();
    let item = ast::function(ast::doc(&spec.doc), ident(spec.name), inputs, result, stmts);
    (Function { item, printed }, stats)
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

/// Line breaking of the statements too long for their line, exactly as prettyplease breaks them,
/// without building `syn` trees for it: the printing algorithm is prettyplease's (Oppen's, as in
/// rustc's pretty printer; adapted from prettyplease 0.3, `algorithm.rs`, MIT or Apache-2.0), fed
/// with the boxes and breaks prettyplease's printing of each construct the emitter writes opens,
/// in the same order. Its widths, margin and rules are the formatter's; the tests compare the two
/// on many generated statements.
mod layout {
    use std::collections::VecDeque;

    use super::{Binding, Code};

    const MARGIN: isize = 89;
    const INDENT: isize = 4;
    const MIN_SPACE: isize = 60;
    const SIZE_INFINITY: isize = 0xffff;

    /// A function's body in the module.
    const BODY_INDENT: usize = 8;

    #[derive(Clone, Copy, PartialEq)]
    enum Breaks {
        Consistent,
        Inconsistent,
    }

    #[derive(Clone, Copy, Default)]
    struct Break {
        offset: isize,
        blank_space: usize,
        pre_break: Option<char>,
        no_break: Option<char>,
        if_nonempty: bool,
        never_break: bool,
    }

    #[derive(Clone, Copy)]
    enum Token {
        /// A word: a range of [`Printer::words`].
        Word(u32, u32),
        Break(Break),
        Begin(isize, Breaks),
        End,
    }

    #[derive(Clone, Copy)]
    enum Frame {
        Fits,
        Broken(usize, Breaks),
    }

    struct Entry {
        token: Token,
        size: isize,
    }

    /// The printer: a ring buffer of tokens whose sizes are not yet known (`offset` is the
    /// position of its first in the stream), as prettyplease's.
    struct Printer {
        out: String,
        words: String,
        space: isize,
        buf: VecDeque<Entry>,
        offset: usize,
        left_total: isize,
        right_total: isize,
        scan_stack: VecDeque<usize>,
        print_stack: Vec<Frame>,
        indent: usize,
        pending_indentation: usize,
    }

    /// `let {name} = {value};` as prettyplease prints it in a function's body of the module, its
    /// first line without the indentation; `None` for a construct it has not been taught.
    pub(super) fn let_statement(name: &str, value: &Code) -> Option<String> {
        let mut p = Printer::new();
        p.ibox(0);
        p.word("let ");
        p.word(name);
        p.word(" = ");
        p.scan_break(Break {
            never_break: true,
            ..Break::default()
        });
        p.expr(value)?;
        p.end();
        p.word(";");
        Some(p.finish())
    }

    /// The tail expression `{value}` of a function's body.
    pub(super) fn tail(value: &Code) -> Option<String> {
        let mut p = Printer::new();
        p.ibox(0);
        p.expr(value)?;
        p.end();
        Some(p.finish())
    }

    /// The check `if !({value} > 0.0) { return Err(EvalError::{variant} { {field}: "{text}" }); }`;
    /// `None` for a text whose literal needs escapes.
    pub(super) fn check(value: &Code, variant: &str, field: &str, text: &str) -> Option<String> {
        // Printable ASCII but quotes and backslashes is its own string literal.
        if !text
            .bytes()
            .all(|b| (b' '..=b'~').contains(&b) && b != b'"' && b != b'\\')
        {
            return None;
        }
        let mut p = Printer::new();
        p.ibox(0);
        p.cbox(INDENT);
        p.word("if ");
        p.cbox(-INDENT);
        p.cbox(0);
        p.word("!");
        p.word("(");
        // Every operand the emitter writes binds more tightly than a comparison.
        p.ibox(INDENT);
        p.ibox(-INDENT);
        p.expr(value)?;
        p.end();
        p.space();
        p.word(">");
        p.word(" ");
        p.word("0.0");
        p.end();
        p.word(")");
        p.space();
        p.end();
        p.end();
        p.word("{");
        p.hardbreak();
        p.ibox(0);
        p.word("return");
        p.word(" ");
        p.word("Err");
        p.word("(");
        // The struct, the call's only argument, as prettyplease's `expr_struct`.
        p.cbox(INDENT);
        p.ibox(-INDENT);
        p.word("EvalError");
        p.word("::");
        p.word(variant);
        p.end();
        p.word(" {");
        p.scan_break(Break {
            blank_space: 1,
            if_nonempty: true,
            ..Break::default()
        });
        p.word(field);
        p.word(": ");
        p.ibox(0);
        p.word("\"");
        p.word(text);
        p.word("\"");
        p.end();
        p.scan_break(Break {
            blank_space: 1,
            pre_break: Some(','),
            ..Break::default()
        });
        p.offset(-INDENT);
        p.end_with_max_width(34);
        p.word("}");
        p.word(")");
        p.word(";");
        p.end();
        p.hardbreak();
        p.offset(-INDENT);
        p.word("}");
        p.end();
        p.end();
        Some(p.finish())
    }

    impl Printer {
        fn new() -> Printer {
            Printer {
                out: String::with_capacity(128),
                words: String::with_capacity(128),
                // The statement starts a line of the body, after a hard break.
                space: MARGIN - BODY_INDENT as isize,
                buf: VecDeque::with_capacity(64),
                offset: 0,
                left_total: 0,
                right_total: 0,
                scan_stack: VecDeque::with_capacity(32),
                print_stack: Vec::with_capacity(16),
                indent: BODY_INDENT,
                pending_indentation: 0,
            }
        }

        /// The text up to the hard break that ends the statement.
        fn finish(mut self) -> String {
            self.hardbreak();
            self.check_stack(0);
            self.advance_left();
            self.out.truncate(self.out.trim_end_matches('\n').len());
            self.out
        }

        // The emitted constructs, as prettyplease prints them (`expr.rs`).

        fn expr(&mut self, e: &Code) -> Option<()> {
            match e {
                Code::Var(name) => self.word(name),
                Code::Float(_) | Code::Typed(_) | Code::Int(_) => {
                    let start = self.words.len();
                    e.write_flat(&mut self.words);
                    self.push_word(start);
                }
                Code::Binary(operands, op) => {
                    let (left, right) = &**operands;
                    let own = e.binding();
                    self.ibox(INDENT);
                    self.ibox(-INDENT);
                    self.subexpr(left, left.binding() < own)?;
                    self.end();
                    self.space();
                    let op = match op {
                        '+' => "+",
                        '-' => "-",
                        '*' => "*",
                        '/' => "/",
                        _ => return None,
                    };
                    self.word(op);
                    self.word(" ");
                    self.subexpr(right, right.binding() <= own)?;
                    self.end();
                }
                Code::Neg(x) => {
                    self.word("-");
                    self.subexpr(x, x.binding() < Binding::Prefix)?;
                }
                Code::Paren(x) => {
                    self.word("(");
                    self.expr(x)?;
                    self.word(")");
                }
                Code::Method(..) => {
                    self.cbox(INDENT);
                    self.method_chain(e)?;
                    self.end();
                }
                Code::Array(xs) if xs.is_empty() => self.word("[]"),
                Code::Array(xs) if xs.iter().all(|x| matches!(x, Code::Int(_))) => {
                    self.cbox(INDENT);
                    self.word("[");
                    self.zerobreak();
                    self.ibox(0);
                    for (i, x) in xs.iter().enumerate() {
                        self.expr(x)?;
                        if i + 1 < xs.len() {
                            self.word(",");
                            self.space();
                        }
                    }
                    self.end();
                    self.trailing_comma(true);
                    self.offset(-INDENT);
                    self.word("]");
                    self.end();
                }
                Code::Array(xs) => {
                    self.word("[");
                    self.cbox(INDENT);
                    self.zerobreak();
                    for (i, x) in xs.iter().enumerate() {
                        self.expr(x)?;
                        self.trailing_comma(i + 1 == xs.len());
                    }
                    self.offset(-INDENT);
                    self.end();
                    self.word("]");
                }
                Code::Tuple(xs) => {
                    self.word("(");
                    self.cbox(INDENT);
                    self.zerobreak();
                    for (i, x) in xs.iter().enumerate() {
                        self.expr(x)?;
                        if xs.len() == 1 {
                            self.word(",");
                            self.zerobreak();
                        } else {
                            self.trailing_comma(i + 1 == xs.len());
                        }
                    }
                    self.offset(-INDENT);
                    self.end();
                    self.word(")");
                }
                Code::Call(name, args) => {
                    self.word(name);
                    self.word("(");
                    self.call_args(args)?;
                    self.word(")");
                }
            }
            Some(())
        }

        fn subexpr(&mut self, e: &Code, group: bool) -> Option<()> {
            if group {
                self.word("(");
            }
            self.expr(e)?;
            if group {
                self.word(")");
            }
            Some(())
        }

        /// prettyplease's `prefix_subexpr_method_call`: a receiver that is a call itself
        /// continues the chain in the same box.
        fn method_chain(&mut self, e: &Code) -> Option<()> {
            let Code::Method(receiver, name, args) = e else {
                return None;
            };
            let group = receiver.binding() < Binding::Unambiguous;
            if group {
                self.word("(");
            }
            match &**receiver {
                Code::Method(..) => self.method_chain(receiver)?,
                Code::Call(..) => return None,
                receiver => {
                    self.cbox(-INDENT);
                    self.expr(receiver)?;
                    self.end();
                }
            }
            if group {
                self.word(")");
            }
            let no_break = self.ends_with_dot().then_some(' ');
            self.scan_break(Break {
                no_break,
                ..Break::default()
            });
            self.word(".");
            self.word(name);
            self.cbox(0);
            self.word("(");
            self.call_args(args)?;
            self.word(")");
            self.end();
            Some(())
        }

        fn call_args(&mut self, args: &[Code]) -> Option<()> {
            if let [arg @ (Code::Array(_) | Code::Tuple(_))] = args {
                return self.expr(arg);
            }
            self.cbox(INDENT);
            self.zerobreak();
            for (i, arg) in args.iter().enumerate() {
                self.expr(arg)?;
                self.trailing_comma(i + 1 == args.len());
            }
            self.offset(-INDENT);
            self.end();
            Some(())
        }

        // prettyplease's `convenience.rs`.

        fn ibox(&mut self, indent: isize) {
            self.scan_begin(indent, Breaks::Inconsistent);
        }

        fn cbox(&mut self, indent: isize) {
            self.scan_begin(indent, Breaks::Consistent);
        }

        fn end(&mut self) {
            self.scan_end();
        }

        fn word(&mut self, w: &str) {
            let start = self.words.len();
            self.words.push_str(w);
            self.push_word(start);
        }

        fn push_word(&mut self, start: usize) {
            // The words of one statement are a few kilobytes at most.
            let range = (start as u32, self.words.len() as u32);
            self.scan_string(range);
        }

        fn zerobreak(&mut self) {
            self.scan_break(Break::default());
        }

        fn hardbreak(&mut self) {
            self.scan_break(Break {
                blank_space: SIZE_INFINITY as usize,
                ..Break::default()
            });
        }

        fn space(&mut self) {
            self.scan_break(Break {
                blank_space: 1,
                ..Break::default()
            });
        }

        fn trailing_comma(&mut self, is_last: bool) {
            if is_last {
                self.scan_break(Break {
                    pre_break: Some(','),
                    ..Break::default()
                });
            } else {
                self.word(",");
                self.space();
            }
        }

        // prettyplease's `algorithm.rs`.

        fn ends_with_dot(&self) -> bool {
            for entry in self.buf.iter().rev() {
                if let Token::Word(start, end) = entry.token {
                    return self.words[start as usize..end as usize].ends_with('.');
                }
            }
            self.out.ends_with('.')
        }

        fn push(&mut self, entry: Entry) -> usize {
            let index = self.offset + self.buf.len();
            self.buf.push_back(entry);
            index
        }

        fn entry(&mut self, index: usize) -> &mut Entry {
            &mut self.buf[index - self.offset]
        }

        fn scan_begin(&mut self, offset: isize, breaks: Breaks) {
            if self.scan_stack.is_empty() {
                self.left_total = 1;
                self.right_total = 1;
                self.buf.clear();
            }
            let right = self.push(Entry {
                token: Token::Begin(offset, breaks),
                size: -self.right_total,
            });
            self.scan_stack.push_back(right);
        }

        fn scan_end(&mut self) {
            if self.scan_stack.is_empty() {
                self.print_end();
                return;
            }
            if let Some(Entry {
                token: Token::Break(b),
                ..
            }) = self.buf.back()
            {
                let b = *b;
                if self.buf.len() >= 2
                    && matches!(self.buf[self.buf.len() - 2].token, Token::Begin(..))
                {
                    self.buf.pop_back();
                    self.buf.pop_back();
                    self.scan_stack.pop_back();
                    self.scan_stack.pop_back();
                    self.right_total -= b.blank_space as isize;
                    return;
                }
                if b.if_nonempty {
                    self.buf.pop_back();
                    self.scan_stack.pop_back();
                    self.right_total -= b.blank_space as isize;
                }
            }
            let right = self.push(Entry {
                token: Token::End,
                size: -1,
            });
            self.scan_stack.push_back(right);
        }

        /// Ends a box that breaks if it is wider than `max`, whatever the room on its line.
        fn end_with_max_width(&mut self, max: isize) {
            let mut depth = 1;
            for &index in self.scan_stack.iter().rev() {
                let entry = &self.buf[index - self.offset];
                match entry.token {
                    Token::Begin(..) => {
                        depth -= 1;
                        if depth == 0 {
                            if entry.size < 0 && entry.size + self.right_total > max {
                                self.push(Entry {
                                    token: Token::Word(0, 0),
                                    size: SIZE_INFINITY,
                                });
                                self.right_total += SIZE_INFINITY;
                            }
                            break;
                        }
                    }
                    Token::End => depth += 1,
                    Token::Break(_) | Token::Word(..) => {}
                }
            }
            self.scan_end();
        }

        fn scan_break(&mut self, token: Break) {
            if self.scan_stack.is_empty() {
                self.left_total = 1;
                self.right_total = 1;
                self.buf.clear();
            } else {
                self.check_stack(0);
            }
            let right = self.push(Entry {
                token: Token::Break(token),
                size: -self.right_total,
            });
            self.scan_stack.push_back(right);
            self.right_total += token.blank_space as isize;
        }

        fn scan_string(&mut self, (start, end): (u32, u32)) {
            let len = (end - start) as isize;
            if self.scan_stack.is_empty() {
                self.print_string(start, end);
            } else {
                self.push(Entry {
                    token: Token::Word(start, end),
                    size: len,
                });
                self.right_total += len;
                self.check_stream();
            }
        }

        fn offset(&mut self, offset: isize) {
            if let Some(Entry {
                token: Token::Break(b),
                ..
            }) = self.buf.back_mut()
            {
                b.offset += offset;
            }
        }

        fn check_stream(&mut self) {
            while self.right_total - self.left_total > self.space {
                if self.scan_stack.front() == Some(&self.offset) {
                    self.scan_stack.pop_front();
                    if let Some(first) = self.buf.front_mut() {
                        first.size = SIZE_INFINITY;
                    }
                }
                self.advance_left();
                if self.buf.is_empty() {
                    break;
                }
            }
        }

        fn advance_left(&mut self) {
            while self.buf.front().is_some_and(|e| e.size >= 0) {
                let Some(left) = self.buf.pop_front() else {
                    break;
                };
                self.offset += 1;
                match left.token {
                    Token::Word(start, end) => {
                        self.left_total += left.size;
                        self.print_string(start, end);
                    }
                    Token::Break(token) => {
                        self.left_total += token.blank_space as isize;
                        self.print_break(token, left.size);
                    }
                    Token::Begin(offset, breaks) => self.print_begin(offset, breaks, left.size),
                    Token::End => self.print_end(),
                }
            }
        }

        fn check_stack(&mut self, mut depth: usize) {
            while let Some(&index) = self.scan_stack.back() {
                let right_total = self.right_total;
                let entry = self.entry(index);
                match entry.token {
                    Token::Begin(..) => {
                        if depth == 0 {
                            break;
                        }
                        entry.size += right_total;
                        self.scan_stack.pop_back();
                        depth -= 1;
                    }
                    Token::End => {
                        entry.size = 1;
                        self.scan_stack.pop_back();
                        depth += 1;
                    }
                    Token::Break(_) => {
                        entry.size += right_total;
                        self.scan_stack.pop_back();
                        if depth == 0 {
                            break;
                        }
                    }
                    Token::Word(..) => unreachable!("words are never on the scan stack"),
                }
            }
        }

        fn print_begin(&mut self, offset: isize, breaks: Breaks, size: isize) {
            if size > self.space {
                self.print_stack.push(Frame::Broken(self.indent, breaks));
                self.indent = (self.indent as isize + offset).max(0) as usize;
            } else {
                self.print_stack.push(Frame::Fits);
            }
        }

        fn print_end(&mut self) {
            if let Some(Frame::Broken(indent, _)) = self.print_stack.pop() {
                self.indent = indent;
            }
        }

        fn print_break(&mut self, token: Break, size: isize) {
            let fits = token.never_break
                || match self.print_stack.last() {
                    Some(Frame::Fits) => true,
                    Some(Frame::Broken(_, Breaks::Consistent)) => false,
                    Some(Frame::Broken(_, Breaks::Inconsistent)) | None => size <= self.space,
                };
            if fits {
                self.pending_indentation += token.blank_space;
                self.space -= token.blank_space as isize;
                if let Some(no_break) = token.no_break {
                    self.out.push(no_break);
                    self.space -= no_break.len_utf8() as isize;
                }
            } else {
                if let Some(pre_break) = token.pre_break {
                    self.print_indent();
                    self.out.push(pre_break);
                }
                self.out.push('\n');
                let indent = self.indent as isize + token.offset;
                self.pending_indentation = indent.max(0) as usize;
                self.space = std::cmp::max(MARGIN - indent, MIN_SPACE);
            }
        }

        fn print_string(&mut self, start: u32, end: u32) {
            self.print_indent();
            self.out.push_str(&self.words[start as usize..end as usize]);
            self.space -= (end - start) as isize;
        }

        fn print_indent(&mut self) {
            self.out
                .extend(std::iter::repeat_n(' ', self.pending_indentation));
            self.pending_indentation = 0;
        }
    }
}

#[cfg(test)]
mod tests {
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
        let (f, stats) = function(&spec, "EvalError");
        let text = f.into_text(|item| {
            prettyplease::unparse(&syn::File {
                shebang: None,
                frontmatter: None,
                attrs: Vec::new(),
                items: vec![ast::item_mod(Vec::new(), "m", vec![item])],
            })
        });
        (text, stats)
    }

    /// A linear congruential generator, for reproducible test cases.
    struct Rng(u32);

    impl Rng {
        fn next(&mut self) -> u32 {
            self.0 = self.0.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            self.0 >> 16
        }

        fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
            xs[self.next() as usize % xs.len()]
        }
    }

    /// A pseudo-random expression of the shapes the emitter writes (and some it does not: a
    /// product as the right operand of a product, a negated variable), with names long enough
    /// that many statements break.
    fn random_code(rng: &mut Rng, depth: u32) -> Code {
        let names = [
            "x",
            "s12",
            "u_y1_1_dX",
            "u_inv_det_dY",
            "a_rather_long_temporary_name",
        ];
        let leaf = |rng: &mut Rng| match rng.next() % 4 {
            0 => Code::Float(f64::from(rng.next() % 20) / 4.0),
            _ => Code::Var(Rc::from(rng.pick(&names))),
        };
        if depth == 0 {
            return leaf(rng);
        }
        let sub = |rng: &mut Rng| random_code(rng, depth - 1);
        match rng.next() % 12 {
            0 | 1 => leaf(rng),
            2..=5 => {
                let op = rng.pick(&['+', '-', '*', '/']);
                Code::binary(sub(rng), op, sub(rng))
            }
            6 => Code::neg(Code::paren(sub(rng))),
            7 => Code::paren(sub(rng)),
            8 => Code::method(Code::paren(sub(rng)), "powi", vec![Code::Int(2)]),
            9 => {
                let receiver = match rng.next() % 3 {
                    0 => Code::Typed(2.0),
                    1 => leaf(rng),
                    _ => Code::method(leaf(rng), "sqrt", Vec::new()),
                };
                Code::method(receiver, "atan2", vec![sub(rng)])
            }
            10 => Code::neg(leaf(rng)),
            _ => Code::method(leaf(rng), "sin", Vec::new()),
        }
    }

    /// An output value: a scalar, arrays of them, of integers, matrices, tuples of those.
    fn random_value(rng: &mut Rng) -> Code {
        let entries = |n: u32, rng: &mut Rng| -> Vec<Code> {
            (0..n)
                .map(|_| {
                    let depth = rng.next() % 3;
                    random_code(rng, depth)
                })
                .collect()
        };
        match rng.next() % 5 {
            0 => random_code(rng, 4),
            1 => {
                let n = rng.next() % 5;
                Code::Array(entries(n, rng))
            }
            2 => Code::Array((0..rng.next() % 4).map(|i| Code::Int(i as i32)).collect()),
            3 => {
                let rows = 1 + rng.next() % 3;
                Code::Array((0..rows).map(|_| Code::Array(entries(3, rng))).collect())
            }
            _ => {
                let n = rng.next() % 3;
                Code::Tuple(
                    (0..n)
                        .map(|_| {
                            let m = 1 + rng.next() % 3;
                            Code::Array(entries(m, rng))
                        })
                        .collect(),
                )
            }
        }
    }

    /// The statement as prettyplease prints it in a function's body in a module, and as the
    /// emitter does (the marker's indentation before its first line).
    fn both_ways(stmt: syn::Stmt, body: Body) -> (String, String) {
        let f = ast::function(
            Vec::new(),
            ident("f"),
            Vec::new(),
            ast::path_type(ident("f64"), Vec::new()),
            vec![stmt],
        );
        let file = syn::File {
            shebang: None,
            frontmatter: None,
            attrs: Vec::new(),
            items: vec![ast::item_mod(Vec::new(), "m", vec![syn::Item::Fn(f)])],
        };
        let text = prettyplease::unparse(&file);
        let lines: Vec<&str> = text.lines().collect();
        let formatter = lines[2..lines.len() - 2].join("\n");
        let (stmts, printed) = body.finish();
        let ours = match stmts.as_slice() {
            [syn::Stmt::Local(l)] if l.init.is_none() => format!("        {}", printed.join("")),
            _ => String::from("(left to the formatter)"),
        };
        (formatter, ours)
    }

    #[test]
    fn statements_print_as_the_formatter_prints_them() {
        let mut rng = Rng(11);
        let mut broken = 0;
        for _ in 0..3000 {
            let depth = 1 + rng.next() % 5;
            let value = random_code(&mut rng, depth);
            let name = rng.pick(&["s1", "u_x1_1_dX_dot"]);
            let mut body = Body::default();
            body.bind(name, value.clone());
            let stmt = ast::let_stmt(ident(name), value.to_syn());
            let (formatter, ours) = both_ways(stmt, body);
            assert_eq!(ours, formatter, "{value:?}");
            broken += usize::from(formatter.contains('\n'));

            let value = random_value(&mut rng);
            let mut body = Body::default();
            body.tail(value.clone());
            let tail = Code::Call("Ok", vec![value.clone()]).to_syn();
            let (formatter, ours) = both_ways(syn::Stmt::Expr(tail, None), body);
            assert_eq!(ours, formatter, "{value:?}");

            let depth = rng.next() % 4;
            let value = random_code(&mut rng, depth);
            let variant = rng.pick(&["Singular", "OutOfDomain"]);
            // Widths of the struct on both sides of the formatter's limit for it.
            let text = rng.pick(&[
                "m",
                "ab",
                "abc",
                "u_s11",
                "sqrt(L^2 - X^2 - Y^2) > 0",
                "it's",
            ]);
            let mut body = Body::default();
            body.check(value.clone(), variant, "pivot", text);
            let check = ast::check(value.to_syn(), variant, "pivot", text);
            let (formatter, ours) = both_ways(check, body);
            assert_eq!(ours, formatter, "{value:?}");
        }
        assert!(broken > 300, "{broken} statements broken");
    }

    #[test]
    fn a_string_that_needs_escapes_is_left_to_the_formatter() {
        let mut body = Body::default();
        body.check(Code::Var(Rc::from("x")), "Singular", "pivot", "a \"b\"");
        let (_, ours) = both_ways(
            ast::check(ast::var(ident("x")), "Singular", "pivot", ""),
            body,
        );
        assert_eq!(ours, "(left to the formatter)");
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
