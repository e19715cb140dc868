//! The emitted code's expressions and types, small types of their own, and the functions made of
//! them (doc comment, signature, the statements of the body), printed as the formatter prints
//! them.

use std::rc::Rc;

use proc_macro2::Literal;

use crate::names::push_decimal;

use super::{ast, ident, layout};

/// An expression of the emitted code, in the few forms the emitter writes. Lighter to build than
/// `syn`'s trees (no spans, no punctuation), it is printed by the emitter as the formatter would
/// print it: on one line where its statement fits (almost all of them), else broken by
/// [`layout`], the formatter's algorithm. A `syn` tree is made of it only where a statement holds
/// something `layout` does not know.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Code {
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
pub(super) enum Binding {
    Sum,
    Product,
    Prefix,
    Unambiguous,
}

impl Code {
    pub(super) fn binary(left: Code, op: char, right: Code) -> Code {
        Code::Binary(Box::new((left, right)), op)
    }

    pub(super) fn paren(x: Code) -> Code {
        Code::Paren(Box::new(x))
    }

    pub(super) fn neg(x: Code) -> Code {
        Code::Neg(Box::new(x))
    }

    pub(super) fn method(receiver: Code, name: &'static str, args: Vec<Code>) -> Code {
        Code::Method(Box::new(receiver), name, args)
    }

    /// The variable this is, if it is one.
    pub(super) fn as_var(&self) -> Option<&Rc<str>> {
        match self {
            Code::Var(name) => Some(name),
            _ => None,
        }
    }

    fn is_literal(&self) -> bool {
        matches!(self, Code::Float(_) | Code::Typed(_) | Code::Int(_))
    }

    pub(super) fn binding(&self) -> Binding {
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
    pub(super) fn write_flat(&self, out: &mut String) {
        self.write_counted(out);
    }

    /// [`Code::write_flat`], returning the code's operations ([`Code::own_ops`] over the tree): a
    /// statement is written and counted in one walk of its tree.
    fn write_counted(&self, out: &mut String) -> u64 {
        use std::fmt::Write;
        let grouped = |x: &Code, group: bool, out: &mut String| {
            if group {
                out.push('(');
                let ops = x.write_counted(out);
                out.push(')');
                ops
            } else {
                x.write_counted(out)
            }
        };
        let list = |xs: &[Code], out: &mut String| {
            let mut ops = 0;
            write_list(xs, out, |x, out| ops += x.write_counted(out));
            ops
        };
        let own = self.own_ops();
        let below = match self {
            Code::Var(name) => {
                out.push_str(name);
                0
            }
            // Almost every number is a small integer, written without the float formatter.
            Code::Float(x) if is_small_integer(*x) => {
                if x.is_sign_negative() {
                    out.push('-');
                }
                push_decimal(out, x.abs() as u64);
                out.push_str(".0");
                0
            }
            Code::Float(x) => {
                let start = out.len();
                let _ = write!(out, "{x}");
                if !out[start..].contains('.') {
                    out.push_str(".0");
                }
                0
            }
            Code::Typed(x) => {
                let _ = write!(out, "{x}f64");
                0
            }
            Code::Int(n) => {
                if *n < 0 {
                    out.push('-');
                }
                push_decimal(out, u64::from(n.unsigned_abs()));
                0
            }
            Code::Binary(operands, op) => {
                let (left, right) = &**operands;
                let own = self.binding();
                let ops = grouped(left, left.binding() < own, out);
                out.push(' ');
                out.push(*op);
                out.push(' ');
                ops + grouped(right, right.binding() <= own, out)
            }
            Code::Neg(x) => {
                out.push('-');
                grouped(x, x.binding() < Binding::Prefix, out)
            }
            Code::Paren(x) => grouped(x, true, out),
            Code::Method(receiver, name, args) => {
                let ops = grouped(receiver, receiver.binding() < Binding::Unambiguous, out);
                out.push('.');
                out.push_str(name);
                out.push('(');
                let ops = ops + list(args, out);
                out.push(')');
                ops
            }
            Code::Array(xs) => {
                out.push('[');
                let ops = list(xs, out);
                out.push(']');
                ops
            }
            Code::Tuple(xs) => {
                out.push('(');
                let ops = list(xs, out);
                if xs.len() == 1 {
                    out.push(',');
                }
                out.push(')');
                ops
            }
            Code::Call(name, args) => {
                out.push_str(name);
                out.push('(');
                let ops = list(args, out);
                out.push(')');
                ops
            }
        };
        own + below
    }

    /// The same expression as a `syn` tree, for the formatter.
    pub(super) fn to_syn(&self) -> syn::Expr {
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

    /// [`Code::own_ops`] summed over the whole tree, walked apart from any writing: the reference
    /// the tests hold [`Code::write_counted`] to.
    #[cfg(test)]
    pub(super) fn ops(&self) -> u64 {
        let all = |xs: &[Code]| xs.iter().map(Code::ops).sum::<u64>();
        self.own_ops()
            + match self {
                Code::Var(_) | Code::Float(_) | Code::Typed(_) | Code::Int(_) => 0,
                Code::Binary(operands, _) => operands.0.ops() + operands.1.ops(),
                Code::Neg(x) | Code::Paren(x) => x.ops(),
                Code::Method(receiver, _, args) => receiver.ops() + all(args),
                Code::Array(xs) | Code::Tuple(xs) | Code::Call(_, xs) => all(xs),
            }
    }

    /// The floating-point arithmetic this node does itself, its operands not counted: a binary
    /// or unary operation or a method call (`powi(n)` as its multiplications). A division of two
    /// literals is folded by the compiler and not counted; nor are the comparisons of checks
    /// (counted in [`super::OpStats::checks`]), so that the count is that of the equations,
    /// comparable with `ops_tree` and with generators that check nothing.
    fn own_ops(&self) -> u64 {
        match self {
            Code::Binary(operands, op) => {
                let (left, right) = &**operands;
                u64::from(!(*op == '/' && left.is_literal() && right.is_literal()))
            }
            Code::Neg(_) => 1,
            Code::Method(_, name, args) => match (*name, args.first()) {
                ("powi", Some(&Code::Int(n))) => {
                    let n = u32::try_from(n).unwrap_or(2);
                    u64::from(32 - n.leading_zeros() - 1 + n.count_ones().saturating_sub(1))
                }
                _ => 1,
            },
            _ => 0,
        }
    }
}

/// Appends `xs` written by `write`, separated by `, `.
fn write_list<T>(xs: &[T], out: &mut String, mut write: impl FnMut(&T, &mut String)) {
    for (i, x) in xs.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        write(x, out);
    }
}

/// Whether `x` is an integer whose digits `Display` writes exactly, as [`push_decimal`](crate::names::push_decimal) does.
fn is_small_integer(x: f64) -> bool {
    x.fract() == 0.0 && x.abs() < 1e15
}

/// The room a statement has on its line: prettyplease's margin (89 columns) less the indentation
/// of a function's body in the module (8). The formatter breaks nothing in a statement that fits
/// (no construct the emitter writes in a `let` breaks otherwise), so that one is written as it
/// is; [`layout`] breaks a longer one.
const STATEMENT_WIDTH: usize = super::layout::MARGIN as usize - super::layout::BODY_INDENT;

/// The room a function's signature has on its line, up to the brace that opens its body: the
/// margin less the indentation of an item in the module. The formatter breaks nothing in a
/// signature that fits.
const SIGNATURE_WIDTH: usize = super::layout::MARGIN as usize - super::layout::ITEM_INDENT;

/// A type in a generated function's signature.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Type {
    /// `name` or `name<args>`.
    Named(&'static str, Vec<Type>),
    /// `[elem; n]`.
    Array(Box<Type>, usize),
    /// `(a, b, ..)`, `(a,)` for one.
    Tuple(Vec<Type>),
    /// `&elem`.
    Ref(Box<Type>),
}

impl Type {
    /// Appends the type on one line, as the formatter prints it.
    pub(super) fn write_flat(&self, out: &mut String) {
        let list = |xs: &[Type], out: &mut String| write_list(xs, out, Type::write_flat);
        match self {
            Type::Named(name, args) => {
                out.push_str(name);
                if !args.is_empty() {
                    out.push('<');
                    list(args, out);
                    out.push('>');
                }
            }
            Type::Array(elem, n) => {
                out.push('[');
                elem.write_flat(out);
                out.push_str("; ");
                push_decimal(out, *n as u64);
                out.push(']');
            }
            Type::Tuple(xs) => {
                out.push('(');
                list(xs, out);
                if xs.len() == 1 {
                    out.push(',');
                }
                out.push(')');
            }
            Type::Ref(elem) => {
                out.push('&');
                elem.write_flat(out);
            }
        }
    }
}

/// An emitted function's text in the module, as the formatter prints it: its doc comment, its
/// signature `pub fn name(inputs..) -> output`, broken as the formatter breaks a long one, and
/// its body. The statements of a body are laid out each on its own (a hard break comes before
/// and after every one), so that the function is printed without a `syn` tree of its own.
pub(super) fn function(
    doc: &str,
    name: &str,
    inputs: &[(Rc<str>, Type)],
    output: &Type,
    body: Body,
) -> String {
    let mut text = String::with_capacity(doc.len() + 128 + body.text.len());
    let item_indent = &" ".repeat(layout::ITEM_INDENT);
    ast::push_doc(&mut text, item_indent, doc);
    let mut signature = String::with_capacity(128);
    signature.push_str("pub fn ");
    signature.push_str(name);
    signature.push('(');
    write_list(inputs, &mut signature, |(name, ty), out| {
        out.push_str(name);
        out.push_str(": ");
        ty.write_flat(out);
    });
    signature.push_str(") -> ");
    output.write_flat(&mut signature);
    signature.push_str(" {");
    if signature.len() > SIGNATURE_WIDTH {
        signature = layout::signature(name, inputs, output);
    }
    text.push_str(item_indent);
    text.push_str(&signature);
    text.push('\n');
    text.push_str(&body.text);
    text.push_str(item_indent);
    text.push_str("}\n");
    text
}

/// `Ok(value)` too long for its line, as the formatter breaks it where each part of the value
/// (an array's or a tuple's element, or the value itself), with its comma, fits on a line of its
/// own: its box and the array's or tuple's are broken, the parts' are not. `None` otherwise,
/// and for the lists the formatter breaks otherwise (of integers, of one element).
fn tail_one_part_a_line(value: &Code) -> Option<String> {
    let (open, parts, close) = match value {
        Code::Array(xs) if !xs.iter().all(|x| matches!(x, Code::Int(_))) => ("Ok([", &xs[..], "])"),
        Code::Tuple(xs) if xs.len() > 1 => ("Ok((", &xs[..], "))"),
        Code::Array(_) | Code::Tuple(_) => return None,
        scalar => ("Ok(", std::slice::from_ref(scalar), ")"),
    };
    let part_indent = layout::BODY_INDENT + layout::INDENT as usize;
    let mut text = String::with_capacity(parts.len() * STATEMENT_WIDTH);
    text.push_str(open);
    for part in parts {
        text.push('\n');
        let start = text.len();
        layout::push_spaces(&mut text, part_indent);
        part.write_flat(&mut text);
        text.push(',');
        if text.len() - start > layout::MARGIN as usize {
            return None;
        }
    }
    text.push('\n');
    layout::push_spaces(&mut text, layout::BODY_INDENT);
    text.push_str(close);
    Some(text)
}

/// The statements of a function's body as they are made, with the counts `OpStats` reports.
#[derive(Default)]
pub(super) struct Body {
    /// The statements' text, each indented for the function's body in the module and ended by a
    /// newline: written in place, so that a statement costs no string of its own but where it is
    /// broken.
    pub(super) text: String,
    pub(super) ops: u64,
    pub(super) lets: usize,
    /// How many statements were left to the formatter.
    pub(super) formatted: usize,
}

impl Body {
    /// A body with room for its text.
    pub(super) fn with_capacity(bytes: usize) -> Body {
        Body {
            text: String::with_capacity(bytes),
            ..Body::default()
        }
    }

    fn tree(&mut self, stmt: syn::Stmt) {
        self.formatted += 1;
        self.printed(&formatted(stmt));
    }

    /// Indents the next statement; where its text starts.
    fn start(&mut self) -> usize {
        layout::push_spaces(&mut self.text, layout::BODY_INDENT);
        self.text.len()
    }

    /// Ends the statement written from `start`, if it fits on its line; takes it back and says so
    /// otherwise.
    fn fits(&mut self, start: usize) -> bool {
        if self.text.len() - start <= STATEMENT_WIDTH {
            self.text.push('\n');
            true
        } else {
            self.text.truncate(start - layout::BODY_INDENT);
            false
        }
    }

    /// Appends a statement printed whole (broken on several lines).
    fn printed(&mut self, text: &str) {
        self.start();
        self.text.push_str(text);
        self.text.push('\n');
    }

    /// `let name = value;`, broken as the formatter breaks it where it does not fit on its line.
    pub(super) fn bind(&mut self, name: &str, value: Code) {
        self.lets += 1;
        let start = self.start();
        self.text.push_str("let ");
        self.text.push_str(name);
        self.text.push_str(" = ");
        self.ops += value.write_counted(&mut self.text);
        self.text.push(';');
        if self.fits(start) {
            return;
        }
        match layout::let_statement(name, &value) {
            Some(broken) => self.printed(&broken),
            None => self.tree(ast::let_stmt(ident(name), value.to_syn())),
        }
    }

    /// The function's value, `Ok(value)`, broken as the formatter breaks it where it does not fit
    /// on its line.
    pub(super) fn tail(&mut self, value: Code) {
        let start = self.start();
        self.text.push_str("Ok(");
        self.ops += value.write_counted(&mut self.text);
        self.text.push(')');
        if self.fits(start) {
            return;
        }
        if let Some(text) = tail_one_part_a_line(&value) {
            return self.printed(&text);
        }
        let value = Code::Call("Ok", vec![value]);
        match layout::tail(&value) {
            Some(text) => self.printed(&text),
            None => self.tree(syn::Stmt::Expr(value.to_syn(), None)),
        }
    }

    /// `if !(value > 0.0) { return Err(..) }`; the comparison is not counted. Where the condition
    /// fits on its line (almost always), the formatter breaks nothing in it, and the error's
    /// struct only if it is wider than its limit, whatever the room.
    pub(super) fn check(&mut self, value: Code, variant: &str, field: &str, text: &str) {
        let start = self.start();
        let line = &mut self.text;
        line.push_str("if !(");
        self.ops += value.write_counted(line);
        line.push_str(" > 0.0) {");
        if line.len() - start <= STATEMENT_WIDTH && layout::is_plain_literal(text) {
            let step = layout::INDENT as usize;
            line.push('\n');
            layout::push_spaces(line, layout::BODY_INDENT + step);
            line.push_str("return Err(EvalError::");
            line.push_str(variant);
            // The struct's width as the formatter measures it, up to its closing brace.
            let width = "EvalError:: { : \"\" ".len() + variant.len() + field.len() + text.len();
            if width <= layout::STRUCT_WIDTH {
                line.push_str(" { ");
                line.push_str(field);
                line.push_str(": \"");
                line.push_str(text);
                line.push_str("\" }");
            } else {
                line.push_str(" {\n");
                layout::push_spaces(line, layout::BODY_INDENT + 2 * step);
                line.push_str(field);
                line.push_str(": \"");
                line.push_str(text);
                line.push_str("\",\n");
                layout::push_spaces(line, layout::BODY_INDENT + step);
                line.push('}');
            }
            line.push_str(");\n");
            layout::push_spaces(line, layout::BODY_INDENT);
            line.push_str("}\n");
            return;
        }
        line.truncate(start - layout::BODY_INDENT);
        match layout::check(&value, variant, field, text) {
            Some(text) => self.printed(&text),
            None => self.tree(ast::check(value.to_syn(), variant, field, text)),
        }
    }

    /// `let {ty} { fields.., .. } = *{from};`, broken as the formatter breaks it where it does not
    /// fit on its line.
    pub(super) fn unpack_struct(&mut self, ty: &str, fields: &[String], from: &str) {
        let start = self.start();
        let line = &mut self.text;
        line.push_str("let ");
        line.push_str(ty);
        line.push_str(" { ");
        for field in fields {
            line.push_str(field);
            line.push_str(", ");
        }
        line.push_str(".. } = *");
        line.push_str(from);
        line.push(';');
        if !self.fits(start) {
            self.printed(&layout::unpack_struct(ty, fields, from));
        }
    }

    /// `let [a, _, b] = *{from};` (`None` for an element not used), broken as the formatter breaks
    /// it where it does not fit on its line.
    pub(super) fn unpack_array(&mut self, names: &[Option<Rc<str>>], from: &str) {
        let start = self.start();
        let line = &mut self.text;
        line.push_str("let [");
        for (i, name) in names.iter().enumerate() {
            if i > 0 {
                line.push_str(", ");
            }
            line.push_str(name.as_deref().unwrap_or("_"));
        }
        line.push_str("] = *");
        line.push_str(from);
        line.push(';');
        if !self.fits(start) {
            self.printed(&layout::unpack_array(names, from));
        }
    }
}

/// A statement as the formatter prints it in a function's body of the module, its first line
/// without the indentation: where it stands in the body changes nothing, since a hard break comes
/// before and after it, so it is formatted as the only statement of a function.
pub(super) fn formatted(stmt: syn::Stmt) -> String {
    let f = ast::function(
        Vec::new(),
        ident("f"),
        Vec::new(),
        ast::path_type(ident("f64"), Vec::new()),
        vec![stmt],
    );
    let text = prettyplease::unparse(&syn::File {
        shebang: None,
        frontmatter: None,
        attrs: Vec::new(),
        items: vec![ast::item_mod(Vec::new(), "m", vec![syn::Item::Fn(f)])],
    });
    // The module's and the function's first and last lines around the statement.
    let lines: Vec<&str> = text.lines().collect();
    let stmt = lines[2..lines.len() - 2].join("\n");
    stmt[layout::BODY_INDENT..].to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writing_counts_the_operations_ops_counts() {
        let x = || Code::Var(Rc::from("x"));
        let literal_ratio = || Code::paren(Code::binary(Code::Float(4.0), '/', Code::Float(3.0)));
        let codes = [
            Code::binary(literal_ratio(), '*', Code::neg(x())),
            Code::method(
                Code::paren(Code::binary(x(), '+', Code::Float(0.5))),
                "powi",
                vec![Code::Int(7)],
            ),
            Code::Tuple(vec![
                Code::Array(vec![
                    Code::method(Code::Typed(2.0), "sqrt", Vec::new()),
                    Code::binary(x(), '/', Code::binary(x(), '-', Code::Int(-3))),
                ]),
                Code::Call("f", vec![Code::method(x(), "atan2", vec![literal_ratio()])]),
            ]),
        ];
        for code in codes {
            let mut counted = String::new();
            let ops = code.write_counted(&mut counted);
            assert_eq!(ops, code.ops(), "{counted}");
            assert!(ops >= 2, "{counted}");
        }
    }
}
