//! The syntax tree of a model file, parsed with syn from Rust tokens.
//!
//! Expressions get a parser of their own (precedence climbing over the token stream) rather than
//! syn's `Expr`, because in Rust `^` is XOR and binds more loosely than `+`, while in a model it is
//! the power and binds tightest.

use proc_macro2::Span;
use syn::buffer::Cursor;
use syn::parse::ParseStream;
use syn::{Attribute, Ident, Lit, LitStr, Token, braced, bracketed, parenthesized};

/// Where a piece of syntax is: 1-based line and 0-based character column of its first and one past
/// its last character.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Sp {
    pub(crate) lo: (usize, usize),
    pub(crate) hi: (usize, usize),
}

impl Sp {
    pub(crate) fn of(span: Span) -> Sp {
        let (a, b) = (span.start(), span.end());
        Sp {
            lo: (a.line, a.column),
            hi: (b.line, b.column),
        }
    }

    /// The span of a token on one line that starts at `span` and is `width` characters wide: an
    /// identifier or a number. Its end is not asked of proc-macro2, which would find the line
    /// again and count its characters up to there.
    pub(crate) fn of_token(span: Span, width: usize) -> Sp {
        let a = span.start();
        Sp {
            lo: (a.line, a.column),
            hi: (a.line, a.column + width),
        }
    }

    /// The smallest span covering both.
    pub(crate) fn to(self, other: Sp) -> Sp {
        Sp {
            lo: self.lo.min(other.lo),
            hi: self.hi.max(other.hi),
        }
    }
}

/// A name as written.
#[derive(Clone, Debug)]
pub(crate) struct Name {
    pub(crate) text: String,
    pub(crate) sp: Sp,
    span: Span,
}

impl Name {
    fn of(ident: &Ident) -> Name {
        let text = ident.to_string();
        Name {
            sp: Sp::of_token(ident.span(), text.chars().count()),
            text,
            span: ident.span(),
        }
    }
}

/// A binary operator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Op {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

/// An expression as written.
#[derive(Clone, Debug)]
pub(crate) enum Ast {
    /// A numeric literal: its digits in base 10 (no suffix), whether it was an integer literal,
    /// and its suffix.
    Num {
        digits: String,
        integer: bool,
        suffix: String,
        sp: Sp,
    },
    Name(Name),
    Call {
        func: Name,
        args: Vec<Ast>,
        sp: Sp,
    },
    Neg {
        inner: Box<Ast>,
        sp: Sp,
    },
    Bin {
        op: Op,
        lhs: Box<Ast>,
        rhs: Box<Ast>,
    },
    Paren {
        inner: Box<Ast>,
        sp: Sp,
    },
}

impl Ast {
    pub(crate) fn sp(&self) -> Sp {
        match self {
            Ast::Num { sp, .. }
            | Ast::Call { sp, .. }
            | Ast::Neg { sp, .. }
            | Ast::Paren { sp, .. } => *sp,
            Ast::Name(n) => n.sp,
            Ast::Bin { lhs, rhs, .. } => lhs.sp().to(rhs.sp()),
        }
    }
}

/// `name: default [unit] "description"`.
#[derive(Clone, Debug)]
pub(crate) struct ParamAst {
    pub(crate) name: Name,
    pub(crate) default: Ast,
    /// The span of the bracketed unit, brackets included.
    pub(crate) unit: Option<Sp>,
    pub(crate) description: Option<String>,
    /// `///` comments before the parameter: its description when there is no string.
    pub(crate) doc: String,
}

/// `lhs > rhs` or `lhs < rhs`.
#[derive(Clone, Debug)]
pub(crate) struct ConditionAst {
    pub(crate) lhs: Ast,
    pub(crate) greater: bool,
    pub(crate) rhs: Ast,
}

/// One clause of a body.
#[derive(Clone, Debug)]
pub(crate) enum Clause {
    Mass {
        kw: Name,
        value: Ast,
    },
    Line {
        kw: Name,
        var: Name,
        lower: Ast,
        upper: Ast,
    },
    Density {
        kw: Name,
        value: Ast,
    },
    At {
        kw: Name,
        components: Vec<Ast>,
        sp: Sp,
    },
}

/// `body name { ... }` or `point name { ... }`.
#[derive(Clone, Debug)]
pub(crate) struct BodyAst {
    pub(crate) kw: Name,
    pub(crate) name: Name,
    pub(crate) clauses: Vec<Clause>,
}

/// Which energy-like function a `name = expr;` item gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Function {
    Kinetic,
    Potential,
    Rayleigh,
}

/// An input: its name, its unit's span if any, and the coordinate it drives (none: it acts
/// through `forces { }`).
pub(crate) type InputAst = (Name, Option<Sp>, Option<Name>);

/// An item of the model's body.
#[derive(Clone, Debug)]
pub(crate) enum Item {
    Params(Vec<ParamAst>),
    /// Each coordinate with the span of its bracketed unit, if any.
    Coords(Vec<(Name, Option<Sp>)>),
    /// The inputs, in order.
    Inputs(Vec<InputAst>),
    Outputs(Vec<Name>),
    Disturbances(Vec<(Option<Name>, Name)>),
    Let {
        name: Name,
        value: Ast,
    },
    Domain(Vec<ConditionAst>),
    Body(BodyAst),
    Gravity {
        kw: Name,
        components: Vec<Ast>,
        sp: Sp,
    },
    Function {
        which: Function,
        kw: Name,
        value: Ast,
    },
    Friction(Vec<(Name, Ast)>),
    Forces(Vec<(Name, Ast)>),
}

/// A whole model file.
#[derive(Clone, Debug)]
pub(crate) struct ModelAst {
    pub(crate) doc: String,
    pub(crate) name: Name,
    pub(crate) items: Vec<Item>,
}

/// The sections a model may have, for messages and suggestions.
pub(crate) const SECTIONS: [&str; 15] = [
    "params",
    "coords",
    "inputs",
    "outputs",
    "disturbances",
    "domain",
    "body",
    "point",
    "gravity",
    "kinetic",
    "potential",
    "rayleigh",
    "friction",
    "forces",
    "let",
];

/// How deeply expressions may nest: deep enough for any model, shallow enough that the recursive
/// parser cannot overflow the stack on hostile input.
const MAX_DEPTH: usize = 500;

/// Appends to `lines` the text of doc comments that syn read as attributes, one line each.
fn doc_lines(attrs: &[Attribute], lines: &mut Vec<String>) -> syn::Result<()> {
    for a in attrs {
        if !a.path().is_ident("doc") {
            return Err(syn::Error::new_spanned(
                a,
                "only doc comments (`///`) may stand here",
            ));
        }
        match &a.meta {
            syn::Meta::NameValue(nv) => match &nv.value {
                syn::Expr::Lit(syn::ExprLit {
                    lit: syn::Lit::Str(s),
                    ..
                }) => lines.push(s.value()),
                _ => return Err(syn::Error::new_spanned(a, "a doc comment must be text")),
            },
            _ => return Err(syn::Error::new_spanned(a, "a doc comment must be text")),
        }
    }
    Ok(())
}

/// The lines of doc comments joined into one text.
fn join_doc(lines: &[String]) -> String {
    // `/// text` arrives as " text"; one leading space is the comment's, the rest the author's.
    let lines: Vec<&str> = lines
        .iter()
        .map(|l| l.strip_prefix(' ').unwrap_or(l))
        .collect();
    lines.join("\n")
}

/// The text of the doc comment `#[doc = "text"]` at the head of `cursor`, and what follows it;
/// `None` for any other shape.
fn plain_doc(cursor: Cursor) -> Option<(String, Cursor)> {
    let (hash, rest) = cursor.punct()?;
    if hash.as_char() != '#' {
        return None;
    }
    let (inner, _, rest) = rest.group(proc_macro2::Delimiter::Bracket)?;
    let (name, inner) = inner.ident()?;
    let (eq, inner) = inner.punct()?;
    let (text, inner) = inner.literal()?;
    if name != "doc" || eq.as_char() != '=' || !inner.eof() {
        return None;
    }
    Some((string_value(text)?, rest))
}

/// The value of a string literal; `None` if the literal is not a string. A string without
/// escapes or carriage returns (a doc comment, a description) is its text between the quotes;
/// any other goes through syn, which would read even a plain one twice (to check it, then for
/// its value).
fn string_value(token: proc_macro2::Literal) -> Option<String> {
    let repr = token.to_string();
    if let Some(inner) = repr.strip_prefix('"').and_then(|r| r.strip_suffix('"'))
        && !inner.contains(['\\', '\r'])
    {
        return Some(inner.to_string());
    }
    match Lit::new(token) {
        Lit::Str(s) => Some(s.value()),
        _ => None,
    }
}

/// The doc comments `inner` (already parsed) and the outer ones at the head of `input`, joined.
/// proc-macro2 turns each `/// text` into `#[doc = "text"]`; those are read straight off the
/// tokens, since syn's `Attribute` would parse each one as a meta item and read its text twice
/// more. Whatever else stands there (other attributes, a doc that is not a plain string) goes
/// through syn, for its checks and messages, which come in the order syn's alone would give.
fn docs(input: ParseStream, inner: &[Attribute]) -> syn::Result<String> {
    let mut plain = Vec::new();
    while let Some(line) = input.step(|cursor| match plain_doc(*cursor) {
        Some((line, rest)) => Ok((Some(line), rest)),
        None => Ok((None, *cursor)),
    })? {
        plain.push(line);
    }
    let others = input.call(Attribute::parse_outer)?;
    let mut lines = Vec::new();
    doc_lines(inner, &mut lines)?;
    lines.append(&mut plain);
    doc_lines(&others, &mut lines)?;
    Ok(join_doc(&lines))
}

/// What the next token is, for "found ..." in messages.
fn found(input: ParseStream) -> String {
    let tt: proc_macro2::TokenTree = match input.fork().parse() {
        Ok(tt) => tt,
        Err(_) => return "the end".to_string(),
    };
    let text = match &tt {
        proc_macro2::TokenTree::Group(g) => match g.delimiter() {
            proc_macro2::Delimiter::Parenthesis => "(".to_string(),
            proc_macro2::Delimiter::Brace => "{".to_string(),
            proc_macro2::Delimiter::Bracket => "[".to_string(),
            proc_macro2::Delimiter::None => g.to_string(),
        },
        other => other.to_string(),
    };
    format!("`{text}`")
}

fn error(input: ParseStream, expected: &str) -> syn::Error {
    if input.is_empty() {
        // syn says "unexpected end of input, " itself.
        return input.error(format!("expected {expected}"));
    }
    input.error(format!("expected {expected}, found {}", found(input)))
}

/// The name at the head of `input`, if one is there (not a keyword). Parsing it straight away
/// rather than peeking first: syn's `peek` and `parse` of `Ident` would each check it against the
/// keywords, writing its text out to do so.
fn name(input: ParseStream) -> Option<Name> {
    input.parse::<Ident>().ok().map(|ident| Name::of(&ident))
}

fn parse_name(input: ParseStream, what: &str) -> syn::Result<Name> {
    if let Some(name) = name(input) {
        return Ok(name);
    }
    if let Some((ident, _)) = input.cursor().ident() {
        return Err(syn::Error::new(
            ident.span(),
            format!("`{ident}` is a Rust keyword and cannot be {what}"),
        ));
    }
    Err(error(input, what))
}

/// The word at the head of `input`, keywords included (`let`, `in` are handled by callers), taken.
fn word(input: ParseStream) -> Option<Name> {
    input
        .call(<Ident as syn::ext::IdentExt>::parse_any)
        .ok()
        .map(|ident| Name::of(&ident))
}

fn expect_end(content: ParseStream, what: &str) -> syn::Result<()> {
    if content.is_empty() {
        Ok(())
    } else {
        Err(error(content, what))
    }
}

/// `after` is written out only for the message, when the `;` is missing.
fn expect_semi(input: ParseStream, after: impl std::fmt::Display) -> syn::Result<()> {
    if input.peek(Token![;]) {
        input.parse::<Token![;]>()?;
        Ok(())
    } else {
        Err(error(input, &format!("an operator or `;` after {after}")))
    }
}

/// Entries separated by commas, a trailing comma allowed, each preceded by optional doc comments
/// (handed to `entry`).
fn comma_list<T>(
    content: ParseStream,
    mut entry: impl FnMut(ParseStream, String) -> syn::Result<T>,
) -> syn::Result<Vec<T>> {
    let mut out = Vec::new();
    while !content.is_empty() {
        let doc = docs(content, &[])?;
        out.push(entry(content, doc)?);
        if content.is_empty() {
            break;
        }
        if content.peek(Token![,]) {
            content.parse::<Token![,]>()?;
        } else {
            return Err(error(content, "`,` between entries"));
        }
    }
    Ok(out)
}

// Expressions: `+ -` < `* /` < unary `-` < `^` (right associative) < atoms.

pub(crate) fn expr(input: ParseStream, depth: usize) -> syn::Result<Ast> {
    if depth > MAX_DEPTH {
        return Err(input.error("the expression is nested too deeply"));
    }
    let mut lhs = term(input, depth + 1)?;
    loop {
        let op = if input.peek(Token![+]) {
            input.parse::<Token![+]>()?;
            Op::Add
        } else if input.peek(Token![-]) && !input.peek(Token![->]) {
            input.parse::<Token![-]>()?;
            Op::Sub
        } else {
            return Ok(lhs);
        };
        let rhs = term(input, depth + 1)?;
        lhs = Ast::Bin {
            op,
            lhs: Box::new(lhs),
            rhs: Box::new(rhs),
        };
    }
}

fn term(input: ParseStream, depth: usize) -> syn::Result<Ast> {
    let mut lhs = unary(input, depth + 1)?;
    loop {
        let op = if input.peek(Token![*]) {
            input.parse::<Token![*]>()?;
            if input.peek(Token![*]) {
                return Err(input
                    .error("`**` is not an operator in a model: write powers with `^` (`x^2`)"));
            }
            Op::Mul
        } else if input.peek(Token![/]) {
            input.parse::<Token![/]>()?;
            Op::Div
        } else {
            return Ok(lhs);
        };
        let rhs = unary(input, depth + 1)?;
        lhs = Ast::Bin {
            op,
            lhs: Box::new(lhs),
            rhs: Box::new(rhs),
        };
    }
}

fn unary(input: ParseStream, depth: usize) -> syn::Result<Ast> {
    if depth > MAX_DEPTH {
        return Err(input.error("the expression is nested too deeply"));
    }
    if input.peek(Token![-]) && !input.peek(Token![->]) {
        let minus: Token![-] = input.parse()?;
        let inner = unary(input, depth + 1)?;
        let sp = Sp::of(minus.span).to(inner.sp());
        return Ok(Ast::Neg {
            inner: Box::new(inner),
            sp,
        });
    }
    power(input, depth + 1)
}

fn power(input: ParseStream, depth: usize) -> syn::Result<Ast> {
    let base = atom(input, depth + 1)?;
    if !input.peek(Token![^]) {
        return Ok(base);
    }
    input.parse::<Token![^]>()?;
    let exponent = exponent(input, depth + 1)?;
    Ok(Ast::Bin {
        op: Op::Pow,
        lhs: Box::new(base),
        rhs: Box::new(exponent),
    })
}

/// The exponent of `^`: a power again (so `a^b^c` is `a^(b^c)`), possibly negated (`x^-1`).
fn exponent(input: ParseStream, depth: usize) -> syn::Result<Ast> {
    if depth > MAX_DEPTH {
        return Err(input.error("the expression is nested too deeply"));
    }
    if input.peek(Token![-]) && !input.peek(Token![->]) {
        let minus: Token![-] = input.parse()?;
        let inner = exponent(input, depth + 1)?;
        let sp = Sp::of(minus.span).to(inner.sp());
        return Ok(Ast::Neg {
            inner: Box::new(inner),
            sp,
        });
    }
    power(input, depth + 1)
}

/// Whether a literal's text is a plain decimal number, digits that syn gives back unchanged, and
/// if so whether it is an integer: `7`, `0.35`, `1e-3`, `2.5e7`. `None` for anything else (a
/// suffix, `_`, a base prefix, an integer's leading zero, `E` or `+` in the exponent, `3.`), which
/// syn reads.
fn plain_number(text: &str) -> Option<bool> {
    let bytes = text.as_bytes();
    let digits_from = |i: usize| bytes[i..].iter().take_while(|b| b.is_ascii_digit()).count();
    let mut end = digits_from(0);
    if end == 0 {
        return None;
    }
    let mut integer = true;
    if bytes.get(end) == Some(&b'.') {
        let fraction = digits_from(end + 1);
        if fraction == 0 {
            return None;
        }
        end += 1 + fraction;
        integer = false;
    }
    if bytes.get(end) == Some(&b'e') {
        let sign = usize::from(bytes.get(end + 1) == Some(&b'-'));
        let exponent = digits_from(end + 1 + sign);
        if exponent == 0 {
            return None;
        }
        end += 1 + sign + exponent;
        integer = false;
    }
    let leading_zero = integer && bytes.len() > 1 && bytes[0] == b'0';
    (end == bytes.len() && !leading_zero).then_some(integer)
}

/// The number at the head of `input`, if one is there; a minus sign is not part of it (`unary`
/// and `exponent` take it as an operator). The literal is read once: syn's `peek` and `parse` of
/// `LitInt` and `LitFloat` would each read its text again, and a plain decimal is taken as it is
/// written (syn would work out an integer's digits through a big integer).
fn number(input: ParseStream) -> syn::Result<Option<Ast>> {
    let Some((token, _)) = input.cursor().literal() else {
        return Ok(None);
    };
    let text = token.to_string();
    // A string may run over lines, but a number, the only literal this keeps, does not.
    let sp = Sp::of_token(token.span(), text.chars().count());
    let (digits, integer, suffix) = match plain_number(&text) {
        Some(integer) => (text, integer, String::new()),
        None => match Lit::new(token) {
            Lit::Int(lit) => (
                lit.base10_digits().to_string(),
                true,
                lit.suffix().to_string(),
            ),
            Lit::Float(lit) => (
                lit.base10_digits().to_string(),
                false,
                lit.suffix().to_string(),
            ),
            _ => return Ok(None),
        },
    };
    input.parse::<proc_macro2::Literal>()?;
    Ok(Some(Ast::Num {
        digits,
        integer,
        suffix,
        sp,
    }))
}

fn atom(input: ParseStream, depth: usize) -> syn::Result<Ast> {
    if depth > MAX_DEPTH {
        return Err(input.error("the expression is nested too deeply"));
    }
    if let Some(number) = number(input)? {
        return Ok(number);
    }
    if let Some(name) = name(input) {
        if !input.peek(syn::token::Paren) {
            return Ok(Ast::Name(name));
        }
        let content;
        let parens = parenthesized!(content in input);
        let mut args = Vec::new();
        while !content.is_empty() {
            args.push(expr(&content, depth + 1)?);
            if content.is_empty() {
                break;
            }
            if content.peek(Token![,]) {
                content.parse::<Token![,]>()?;
            } else {
                return Err(error(&content, "an operator, `,` or `)`"));
            }
        }
        let sp = name.sp.to(Sp::of(parens.span.close()));
        return Ok(Ast::Call {
            func: name,
            args,
            sp,
        });
    }
    if input.peek(syn::token::Paren) {
        let content;
        let parens = parenthesized!(content in input);
        if content.is_empty() {
            return Err(syn::Error::new(
                parens.span.join(),
                "expected an expression inside `( )`",
            ));
        }
        let inner = expr(&content, depth + 1)?;
        expect_end(&content, "an operator or `)`")?;
        let sp = Sp::of(parens.span.join());
        return Ok(Ast::Paren {
            inner: Box::new(inner),
            sp,
        });
    }
    if input.peek(LitStr) {
        return Err(input.error("expected an expression, found a string"));
    }
    if let Some((keyword, _)) = input.cursor().ident() {
        return Err(input.error(format!(
            "expected an expression, found the keyword `{keyword}`"
        )));
    }
    Err(error(
        input,
        "an expression (a number, a name, a function call or `(`)",
    ))
}

// Items.

fn params(content: ParseStream) -> syn::Result<Vec<ParamAst>> {
    comma_list(content, |c, doc| {
        let name = parse_name(c, "a parameter name")?;
        if !c.peek(Token![:]) {
            return Err(error(
                c,
                &format!("`:` and the default value of `{}`", name.text),
            ));
        }
        c.parse::<Token![:]>()?;
        let default = expr(c, 0)?;
        let unit = bracketed_unit(c)?;
        let description = c.step(|cursor| {
            match cursor
                .literal()
                .and_then(|(token, rest)| Some((string_value(token)?, rest)))
            {
                Some((text, rest)) => Ok((Some(text), rest)),
                None => Ok((None, *cursor)),
            }
        })?;
        if !c.is_empty() && !c.peek(Token![,]) {
            return Err(error(
                c,
                "an operator, a unit `[...]`, a description `\"...\"` or `,`",
            ));
        }
        Ok(ParamAst {
            name,
            default,
            unit,
            description,
            doc,
        })
    })
}

/// `name [unit]?` for every coordinate.
fn coords(content: ParseStream) -> syn::Result<Vec<(Name, Option<Sp>)>> {
    comma_list(content, |c, _| {
        let name = parse_name(c, "a coordinate name")?;
        let unit = bracketed_unit(c)?;
        if !c.is_empty() && !c.peek(Token![,]) {
            return Err(error(c, "a unit `[...]` or `,`"));
        }
        Ok((name, unit))
    })
}

/// An optional `[unit]`, as the span of its brackets. Its tokens are stepped over, not parsed:
/// the unit is read from the text.
fn bracketed_unit(c: ParseStream) -> syn::Result<Option<Sp>> {
    c.step(
        |cursor| match cursor.group(proc_macro2::Delimiter::Bracket) {
            Some((_, brackets, rest)) => Ok((Some(Sp::of(brackets.join())), rest)),
            None => Ok((None, *cursor)),
        },
    )
}

fn names(content: ParseStream, what: &str) -> syn::Result<Vec<Name>> {
    comma_list(content, |c, _| parse_name(c, what))
}

fn inputs(content: ParseStream) -> syn::Result<Vec<InputAst>> {
    comma_list(content, |c, _| {
        let name = parse_name(c, "an input name")?;
        let unit = bracketed_unit(c)?;
        // Without `->` the input acts only through the `forces { }` that use it.
        if c.is_empty() || c.peek(Token![,]) {
            return Ok((name, unit, None));
        }
        if !c.peek(Token![->]) {
            return Err(error(
                c,
                &format!("`->` and the coordinate `{}` drives, or `,`", name.text),
            ));
        }
        c.parse::<Token![->]>()?;
        let target = parse_name(c, "a coordinate")?;
        Ok((name, unit, Some(target)))
    })
}

fn disturbances(content: ParseStream) -> syn::Result<Vec<(Option<Name>, Name)>> {
    comma_list(content, |c, _| {
        let first = parse_name(c, "a coordinate or a channel name")?;
        if c.peek(Token![->]) {
            c.parse::<Token![->]>()?;
            let target = parse_name(c, "a coordinate")?;
            Ok((Some(first), target))
        } else {
            Ok((None, first))
        }
    })
}

fn conditions(content: ParseStream) -> syn::Result<Vec<ConditionAst>> {
    comma_list(content, |c, _| {
        let lhs = expr(c, 0)?;
        let greater = if c.peek(Token![>=]) || c.peek(Token![<=]) {
            return Err(c.error("domain conditions are strict: use `>` or `<`"));
        } else if c.peek(Token![>]) {
            c.parse::<Token![>]>()?;
            true
        } else if c.peek(Token![<]) {
            c.parse::<Token![<]>()?;
            false
        } else {
            return Err(error(c, "an operator, `>` or `<`"));
        };
        let rhs = expr(c, 0)?;
        Ok(ConditionAst { lhs, greater, rhs })
    })
}

fn named_exprs(content: ParseStream, what: &str) -> syn::Result<Vec<(Name, Ast)>> {
    comma_list(content, |c, _| {
        let name = parse_name(c, "a coordinate")?;
        if !c.peek(Token![:]) {
            return Err(error(c, &format!("`:` and {what}")));
        }
        c.parse::<Token![:]>()?;
        Ok((name, expr(c, 0)?))
    })
}

fn vector(input: ParseStream) -> syn::Result<(Vec<Ast>, Sp)> {
    if !input.peek(syn::token::Bracket) {
        return Err(error(input, "a vector `[...]`"));
    }
    let content;
    let brackets = bracketed!(content in input);
    let components = comma_list(&content, |c, _| expr(c, 0))?;
    Ok((components, Sp::of(brackets.span.join())))
}

fn body(input: ParseStream, kw: Name) -> syn::Result<BodyAst> {
    let name = parse_name(input, "the body's name")?;
    if !input.peek(syn::token::Brace) {
        return Err(error(
            input,
            &format!("`{{` after `{} {}`", kw.text, name.text),
        ));
    }
    let content;
    braced!(content in input);
    let mut clauses = Vec::new();
    while !content.is_empty() {
        let Some(kw) = word(&content) else {
            return Err(error(
                &content,
                "a clause (`mass`, `line`, `density` or `at`)",
            ));
        };
        let clause = match kw.text.as_str() {
            "mass" => Clause::Mass {
                kw,
                value: expr(&content, 0)?,
            },
            "density" => Clause::Density {
                kw,
                value: expr(&content, 0)?,
            },
            "line" => {
                let var = parse_name(&content, "the line's variable")?;
                if !content.peek(Token![in]) {
                    return Err(error(
                        &content,
                        &format!("`in` and the range of `{}`", var.text),
                    ));
                }
                content.parse::<Token![in]>()?;
                let lower = expr(&content, 0)?;
                if content.peek(Token![..=]) {
                    return Err(content.error("write the range as `a .. b`"));
                }
                if !content.peek(Token![..]) {
                    return Err(error(&content, "an operator or `..`"));
                }
                content.parse::<Token![..]>()?;
                let upper = expr(&content, 0)?;
                Clause::Line {
                    kw,
                    var,
                    lower,
                    upper,
                }
            }
            "at" => {
                let (components, sp) = vector(&content)?;
                Clause::At { kw, components, sp }
            }
            other => {
                let hint = crate::suggest::did_you_mean(other, ["mass", "line", "density", "at"]);
                return Err(syn::Error::new(
                    kw.span,
                    format!(
                        "unknown clause `{other}` in a body: expected `mass`, `line`, `density` or `at`{hint}"
                    ),
                ));
            }
        };
        clauses.push(clause);
        if content.is_empty() {
            break;
        }
        if content.peek(Token![;]) {
            content.parse::<Token![;]>()?;
        } else if content.peek(Token![,]) {
            content.parse::<Token![,]>()?;
        } else {
            return Err(error(&content, "an operator, `;` or `,`"));
        }
    }
    Ok(BodyAst { kw, name, clauses })
}

fn item(input: ParseStream) -> syn::Result<Item> {
    if input.peek(Token![let]) {
        input.parse::<Token![let]>()?;
        let name = parse_name(input, "the name of the definition")?;
        if !input.peek(Token![=]) {
            return Err(error(input, &format!("`=` after `let {}`", name.text)));
        }
        input.parse::<Token![=]>()?;
        let value = expr(input, 0)?;
        expect_semi(input, format_args!("the definition of `{}`", name.text))?;
        return Ok(Item::Let { name, value });
    }
    let Some(kw) = word(input) else {
        return Err(error(
            input,
            "a section (`params`, `coords`, `inputs`, ...) or `let`",
        ));
    };
    let braced_section = |input: ParseStream, kw: &Name| -> syn::Result<()> {
        if input.peek(syn::token::Brace) {
            Ok(())
        } else {
            Err(error(input, &format!("`{{` after `{}`", kw.text)))
        }
    };
    let item = match kw.text.as_str() {
        "params" | "coords" | "inputs" | "outputs" | "disturbances" | "domain" | "friction"
        | "forces" => {
            braced_section(input, &kw)?;
            let content;
            braced!(content in input);
            let c = &content;
            match kw.text.as_str() {
                "params" => Item::Params(params(c)?),
                "coords" => Item::Coords(coords(c)?),
                "inputs" => Item::Inputs(inputs(c)?),
                "outputs" => Item::Outputs(names(c, "a coordinate")?),
                "disturbances" => Item::Disturbances(disturbances(c)?),
                "domain" => Item::Domain(conditions(c)?),
                "friction" => Item::Friction(named_exprs(c, "its friction coefficient")?),
                _ => Item::Forces(named_exprs(c, "the force on it")?),
            }
        }
        "body" | "point" => Item::Body(body(input, kw)?),
        "gravity" => {
            if input.peek(Token![=]) {
                input.parse::<Token![=]>()?;
            }
            let (components, vsp) = vector(input)?;
            expect_semi(input, "the gravity vector")?;
            Item::Gravity {
                kw,
                components,
                sp: vsp,
            }
        }
        "kinetic" | "potential" | "rayleigh" => {
            let which = match kw.text.as_str() {
                "kinetic" => Function::Kinetic,
                "potential" => Function::Potential,
                _ => Function::Rayleigh,
            };
            if !input.peek(Token![=]) {
                return Err(error(input, &format!("`=` after `{}`", kw.text)));
            }
            input.parse::<Token![=]>()?;
            let value = expr(input, 0)?;
            expect_semi(input, format_args!("the {} expression", kw.text))?;
            Item::Function { which, kw, value }
        }
        other => {
            let hint = crate::suggest::did_you_mean(other, SECTIONS);
            return Err(syn::Error::new(
                kw.span,
                format!(
                    "unknown section `{other}`: expected `params`, `coords`, `inputs`, `outputs`, `let`, `domain`, \
                     `body`, `point`, `gravity`, `kinetic`, `potential`, `rayleigh`, `friction`, `forces` or \
                     `disturbances`{hint}"
                ),
            ));
        }
    };
    Ok(item)
}

/// Parses a model file: `/// docs`, then `model name { items }`, and nothing after.
pub(crate) fn model(input: ParseStream) -> syn::Result<ModelAst> {
    let inner = input.call(Attribute::parse_inner)?;
    let doc = docs(input, &inner)?;
    if input.cursor().ident().is_none_or(|(w, _)| w != "model") {
        return Err(error(input, "`model name { ... }`"));
    }
    input.call(<Ident as syn::ext::IdentExt>::parse_any)?;
    let name = parse_name(input, "the model's name")?;
    if !input.peek(syn::token::Brace) {
        return Err(error(input, &format!("`{{` after `model {}`", name.text)));
    }
    let content;
    braced!(content in input);
    let mut items = Vec::new();
    while !content.is_empty() {
        // Doc comments on items are documentation for the reader of the file, not for the model.
        docs(&content, &[])?;
        if content.is_empty() {
            break;
        }
        items.push(item(&content)?);
    }
    if !input.is_empty() {
        return Err(error(input, "the end of the file after the model"));
    }
    Ok(ModelAst { doc, name, items })
}

/// Parses one expression that must fill the whole input.
pub(crate) fn whole_expr(input: ParseStream) -> syn::Result<Ast> {
    let e = expr(input, 0)?;
    if !input.is_empty() {
        return Err(error(input, "an operator or the end of the expression"));
    }
    Ok(e)
}

#[cfg(test)]
mod tests {
    use std::str::FromStr;

    use proc_macro2::TokenStream;
    use syn::parse::Parser;
    use syn::{LitFloat, LitInt};

    use super::*;

    /// `number` as syn's literal types would read it: peeked and parsed as an integer, then as a
    /// float.
    fn by_syn_types(input: ParseStream) -> syn::Result<Option<Ast>> {
        if input.peek(LitInt) {
            let lit: LitInt = input.parse()?;
            return Ok(Some(Ast::Num {
                digits: lit.base10_digits().to_string(),
                integer: true,
                suffix: lit.suffix().to_string(),
                sp: Sp::of(lit.span()),
            }));
        }
        if input.peek(LitFloat) {
            let lit: LitFloat = input.parse()?;
            return Ok(Some(Ast::Num {
                digits: lit.base10_digits().to_string(),
                integer: false,
                suffix: lit.suffix().to_string(),
                sp: Sp::of(lit.span()),
            }));
        }
        Ok(None)
    }

    /// What `read` makes of the head of `text`, and the tokens it leaves.
    fn head(
        text: &str,
        read: fn(ParseStream) -> syn::Result<Option<Ast>>,
    ) -> Option<(String, String)> {
        let tokens = TokenStream::from_str(text).ok()?;
        let parsed = (|input: ParseStream| {
            let number = read(input)?;
            Ok((number, input.parse::<TokenStream>()?))
        })
        .parse2(tokens);
        Some(match parsed {
            Ok((number, rest)) => (format!("{number:?}"), rest.to_string()),
            Err(e) => (format!("error: {e}"), String::new()),
        })
    }

    #[test]
    fn a_name_spans_what_proc_macro2_says_it_does() {
        fn idents(tokens: TokenStream, out: &mut Vec<Ident>) {
            for tt in tokens {
                match tt {
                    proc_macro2::TokenTree::Ident(i) => out.push(i),
                    proc_macro2::TokenTree::Group(g) => idents(g.stream(), out),
                    _ => {}
                }
            }
        }
        // No doc comment: proc-macro2 gives the `doc` of its attribute the comment's span, but
        // names are never read there (`plain_doc` and syn's attributes read doc comments).
        let text = "model m {\n  θ_1 [rad], r#type, x2 }\n\t// é\n  ab_c·d\r\n  Δx = sin(φ)^2; z";
        let mut found = Vec::new();
        idents(TokenStream::from_str(text).unwrap(), &mut found);
        assert!(found.len() > 10, "{}", found.len());
        for ident in &found {
            assert_eq!(Name::of(ident).sp, Sp::of(ident.span()), "{ident}");
        }
    }

    #[test]
    fn a_number_is_read_as_syn_reads_it() {
        let mantissas = [
            "0",
            "7",
            "12",
            "1_000",
            "0.5",
            "9.81",
            "3.",
            "1e3",
            "1E-3",
            "2.5e+7",
            "0x1F",
            "0b101",
            "0o17",
            "1__0",
            "007",
            "1e",
            "340282366920938463463374607431768211456",
            "10",
            "00",
            "00.5",
            "0.0",
            "0e1",
            "1.5e-3",
            "1.5e-",
            "1.e3",
            "1e+3",
            "1e--3",
            "1e-3.5",
            "2.5.1",
            ".5",
        ];
        let suffixes = ["", "f64", "f32", "u8", "i32", "kg", "e", "_"];
        let mut compared = 0;
        for m in mantissas {
            for s in suffixes {
                for after in ["", " * x", " ^ 2", ", y"] {
                    let text = format!("{m}{s}{after}");
                    let ours = head(&text, number);
                    if ours.is_some() {
                        compared += 1;
                    }
                    assert_eq!(ours, head(&text, by_syn_types), "{text}");
                }
            }
        }
        // No minus sign: `unary` and `exponent` take it before `atom` looks (syn's literal types
        // would read `-1` as one literal).
        for other in [
            "x", "'a'", "\"s\"", "b'x'", "b\"x\"", "(1)", "->", "true", "[2]",
        ] {
            assert_eq!(head(other, number), head(other, by_syn_types), "{other}");
        }
        assert!(compared > 300, "only {compared} texts lexed");
    }

    #[test]
    fn a_string_is_read_as_syn_reads_it() {
        let bodies = [
            "",
            "a",
            "mass of the beam",
            "é ∂ 😀",
            "tab\there",
            "quote \\\" in",
            "back\\\\slash",
            "\\n",
            "\\u{2212}",
            "line\\\ncontinued",
            "crlf\r\nend",
            "lf\nend",
            "  spaces  ",
        ];
        let mut compared = 0;
        for body in bodies {
            for (open, close) in [("\"", "\""), ("r\"", "\""), ("r#\"", "\"#"), ("b\"", "\"")] {
                for suffix in ["", "kg", "_x"] {
                    let text = format!("{open}{body}{close}{suffix}");
                    let Ok(tokens) = TokenStream::from_str(&text) else {
                        continue;
                    };
                    let Some(proc_macro2::TokenTree::Literal(token)) = tokens.into_iter().next()
                    else {
                        continue;
                    };
                    let by_syn = match Lit::new(token.clone()) {
                        Lit::Str(s) => Some(s.value()),
                        _ => None,
                    };
                    assert_eq!(string_value(token), by_syn, "{text}");
                    compared += 1;
                }
            }
        }
        // Doc comments arrive as string literals made by proc-macro2, escapes and all.
        for text in bodies {
            let token = proc_macro2::Literal::string(text);
            assert_eq!(string_value(token), Some(text.to_string()), "{text:?}");
        }
        for other in ["1", "1.5", "'a'", "b'x'"] {
            let token = proc_macro2::Literal::from_str(other).unwrap();
            assert_eq!(string_value(token), None, "{other}");
        }
        assert!(compared > 100, "only {compared} strings lexed");
    }

    #[test]
    fn doc_comments_are_read_as_syn_reads_them() {
        // What `docs` gives, error or text, and the tokens it leaves.
        fn read(text: &str, by_syn: bool) -> String {
            let tokens = TokenStream::from_str(text).unwrap();
            let parsed = (|input: ParseStream| {
                let inner = input.call(Attribute::parse_inner)?;
                let doc = if by_syn {
                    let mut lines = Vec::new();
                    doc_lines(&inner, &mut lines)?;
                    doc_lines(&input.call(Attribute::parse_outer)?, &mut lines)?;
                    join_doc(&lines)
                } else {
                    docs(input, &inner)?
                };
                Ok((doc, input.parse::<TokenStream>()?))
            })
            .parse2(tokens);
            match parsed {
                Ok((doc, rest)) => format!("{doc:?} then {rest}"),
                Err(e) => format!("error at {:?}: {e}", Sp::of(e.span())),
            }
        }
        let texts = [
            "/// one\n/// two\nx",
            "///\n///  indented\n/** block\n */ x",
            "/// \"quoted\" \\ and \t tab\nx",
            "//! inner\n/// outer\nx",
            "#![doc = \"inner\"] #![allow(x)] /// outer\nx",
            "#[doc = \"written\"] #[doc = r\"raw\"] #[doc = \"suffixed\"s] x",
            "/// doc\n#[allow(x)] x",
            "/// doc\n#[doc = 5] x",
            "/// doc\n#[doc(hidden)] x",
            "/// doc\n#[doc = \"a\" \"b\"] x",
            "/// doc\n# x",
            "/// doc\n#! [x] y",
            "#[r#doc = \"raw name\"] x",
            "x",
            "",
        ];
        for text in texts {
            assert_eq!(read(text, false), read(text, true), "{text}");
        }
    }
}
