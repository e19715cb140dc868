//! Builders of Rust syntax trees: the module's scaffolding, and the statements the emitter's
//! printer has not been taught, are `syn` nodes made directly, so that the formatter gets its tree
//! without a round trip through tokens and a parse (most of emission's time otherwise).

use std::borrow::Cow;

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

/// The lines of a doc comment as its attributes hold them: a leading space added where there is
/// none, so that the comment reads `/// line`.
pub fn doc_lines(text: &str) -> impl Iterator<Item = Cow<'_, str>> {
    text.lines().map(|l| {
        if !needs_space(l) {
            Cow::Borrowed(l)
        } else {
            Cow::Owned(format!(" {l}"))
        }
    })
}

/// Whether a line of a doc comment gets a leading space (see [`doc_lines`]).
fn needs_space(line: &str) -> bool {
    !(line.starts_with(' ') || line.is_empty())
}

/// Appends the doc comment `text` at `indent` as the formatter writes its attributes (see
/// [`doc`]): `///` and each line, trailing spaces trimmed.
pub fn push_doc(out: &mut String, indent: &str, text: &str) {
    // The lines of `doc_lines`, written in place rather than made each a string of its own.
    for line in text.lines() {
        out.push_str(indent);
        out.push_str("///");
        if needs_space(line) {
            out.push(' ');
        }
        out.push_str(line.trim_end_matches(' '));
        out.push('\n');
    }
}

/// `#[doc = " line"]` for each line of `text` (see [`doc_lines`]).
pub fn doc(text: &str) -> Vec<syn::Attribute> {
    doc_lines(text)
        .map(|line| syn::Attribute {
            pound_token: Default::default(),
            style: syn::AttrStyle::Outer,
            bracket_token: brackets(),
            meta: syn::Meta::NameValue(syn::MetaNameValue {
                path: Ident::new("doc", proc_macro2::Span::call_site()).into(),
                eq_token: Default::default(),
                value: string(&line),
            }),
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
#[cfg(test)]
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
#[cfg(test)]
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
#[cfg(test)]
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
