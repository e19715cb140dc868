//! Line breaking of the statements and function signatures too long for their line, exactly as
//! prettyplease breaks them, without building `syn` trees for it. The printing algorithm is ported from prettyplease 0.3's
//! `algorithm.rs` (by David Tolnay, MIT OR Apache-2.0; Oppen's algorithm, as prettyplease adapted
//! it from rustc's pretty printer), fed with the boxes and breaks prettyplease's printing of each
//! construct the emitter writes opens, in the same order. Its widths, margin and rules are the
//! formatter's; the tests compare the two on many generated statements and function shells.
//!
//! The ported part is David Tolnay's, used under the MIT license; its text, prettyplease's
//! `LICENSE-MIT`, is `LICENSE-prettyplease-MIT` beside this file.

use std::rc::Rc;

use super::code::{Binding, Code, Type};

pub(super) const MARGIN: isize = 89;
/// The indentation of a block, or of a broken line's continuation.
pub(super) const INDENT: isize = 4;
const MIN_SPACE: isize = 60;
const SIZE_INFINITY: isize = 0xffff;

/// The widest an error's struct in a check may be printed on one line, up to its closing brace
/// (prettyplease's limit for a struct literal).
pub(super) const STRUCT_WIDTH: usize = 34;

/// An item of the module.
pub(super) const ITEM_INDENT: usize = 4;

/// A function's body in the module.
pub(super) const BODY_INDENT: usize = ITEM_INDENT + INDENT as usize;

#[derive(Clone, Copy, PartialEq)]
enum Breaks {
    Consistent,
    Inconsistent,
}

// Narrower than prettyplease's fields (a statement's offsets and spaces are a few hundred at
// most), so that a queue entry is 32 bytes rather than 48: the queue moves every token twice.
#[derive(Clone, Copy, Default)]
struct Break {
    offset: i32,
    blank_space: u32,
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

#[derive(Clone, Copy)]
struct Entry {
    token: Token,
    size: isize,
}

/// A queue as the printer uses its two, pushed and popped at the back, popped at the front: a
/// vector and the position of its front. A statement's tokens are a few thousand at most, so the
/// space before the front is not worth reclaiming but when the queue empties, and no access pays
/// for a ring buffer's wrapping, as a `VecDeque`'s does.
struct Queue<T> {
    items: Vec<T>,
    head: usize,
}

impl<T: Copy> Queue<T> {
    fn with_capacity(capacity: usize) -> Queue<T> {
        Queue {
            items: Vec::with_capacity(capacity),
            head: 0,
        }
    }

    fn live(&self) -> &[T] {
        &self.items[self.head..]
    }

    fn len(&self) -> usize {
        self.items.len() - self.head
    }

    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn clear(&mut self) {
        self.items.clear();
        self.head = 0;
    }

    fn push_back(&mut self, item: T) {
        self.items.push(item);
    }

    fn pop_back(&mut self) -> Option<T> {
        if self.is_empty() {
            None
        } else {
            self.items.pop()
        }
    }

    fn back(&self) -> Option<&T> {
        self.live().last()
    }

    fn back_mut(&mut self) -> Option<&mut T> {
        self.items[self.head..].last_mut()
    }

    fn front(&self) -> Option<&T> {
        self.items.get(self.head)
    }

    fn front_mut(&mut self) -> Option<&mut T> {
        self.items.get_mut(self.head)
    }

    fn pop_front(&mut self) -> Option<T> {
        let item = *self.items.get(self.head)?;
        self.head += 1;
        if self.head == self.items.len() {
            self.clear();
        }
        Some(item)
    }
}

impl<T> std::ops::Index<usize> for Queue<T> {
    type Output = T;

    fn index(&self, i: usize) -> &T {
        &self.items[self.head + i]
    }
}

impl<T> std::ops::IndexMut<usize> for Queue<T> {
    fn index_mut(&mut self, i: usize) -> &mut T {
        &mut self.items[self.head + i]
    }
}

/// The printer: a queue of tokens whose sizes are not yet known (`offset` is the
/// position of its first in the stream), as prettyplease's.
struct Printer {
    out: String,
    words: String,
    space: isize,
    buf: Queue<Entry>,
    offset: usize,
    left_total: isize,
    right_total: isize,
    scan_stack: Queue<usize>,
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
    p.neverbreak();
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
    if !is_plain_literal(text) {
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
    p.end_with_max_width(STRUCT_WIDTH as isize);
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

/// Whether `text` is its own string literal: printable ASCII but quotes and backslashes.
pub(super) fn is_plain_literal(text: &str) -> bool {
    text.bytes()
        .all(|b| (b' '..=b'~').contains(&b) && b != b'"' && b != b'\\')
}

/// A generated function's signature and the brace that opens its body, `pub fn {name}({inputs..})
/// -> {output} {`, as prettyplease prints it in the module (`item_fn`, `signature`), its first
/// line without the indentation.
pub(super) fn signature(name: &str, inputs: &[(Rc<str>, Type)], output: &Type) -> String {
    let mut p = Printer::at(ITEM_INDENT);
    p.cbox(INDENT);
    p.word("pub ");
    p.word("fn ");
    p.word(name);
    p.word("(");
    p.neverbreak();
    p.cbox(0);
    p.zerobreak();
    for (i, (name, ty)) in inputs.iter().enumerate() {
        p.word(name);
        p.word(": ");
        p.ty(ty);
        p.trailing_comma(i + 1 == inputs.len());
    }
    p.offset(-INDENT);
    p.end();
    p.word(")");
    p.cbox(-INDENT);
    p.word(" -> ");
    p.ty(output);
    p.end();
    p.word(" ");
    p.word("{");
    // The box of the whole function stays open: the hard break before the first statement, and
    // the flush of the stream that statement's first word causes, settle every break before it.
    p.hardbreak();
    p.check_stream();
    p.out.truncate(p.out.trim_end_matches('\n').len());
    p.out
}

/// `let {ty} { fields.., .. } = *{from};` (`stmt.rs`, `pat_struct`).
pub(super) fn unpack_struct(ty: &str, fields: &[String], from: &str) -> String {
    let mut p = Printer::new();
    p.ibox(0);
    p.word("let ");
    p.cbox(INDENT);
    p.word(ty);
    p.word(" {");
    p.scan_break(Break {
        blank_space: 1,
        if_nonempty: true,
        ..Break::default()
    });
    for field in fields {
        p.word(field);
        p.word(",");
        p.space();
    }
    p.word("..");
    p.space();
    p.offset(-INDENT);
    p.end();
    p.word("}");
    p.deref(from);
    p.end();
    p.word(";");
    p.finish()
}

/// `let [a, _, b] = *{from};` (`None` for an element not used; `pat_slice`, whose breaks are
/// the statement's).
pub(super) fn unpack_array(names: &[Option<Rc<str>>], from: &str) -> String {
    let mut p = Printer::new();
    p.ibox(0);
    p.word("let ");
    p.word("[");
    for (i, name) in names.iter().enumerate() {
        p.word(name.as_deref().unwrap_or("_"));
        p.trailing_comma(i + 1 == names.len());
    }
    p.word("]");
    p.deref(from);
    p.end();
    p.word(";");
    p.finish()
}

impl Printer {
    fn new() -> Printer {
        Printer::at(BODY_INDENT)
    }

    /// A printer at the start of a line indented by `indent`, after a hard break.
    fn at(indent: usize) -> Printer {
        Printer {
            out: String::with_capacity(128),
            words: String::with_capacity(128),
            space: MARGIN - indent as isize,
            buf: Queue::with_capacity(64),
            offset: 0,
            left_total: 0,
            right_total: 0,
            scan_stack: Queue::with_capacity(32),
            print_stack: Vec::with_capacity(16),
            indent,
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

    /// The initializer ` = *{from}` of an unpacking `let`.
    fn deref(&mut self, from: &str) {
        self.word(" = ");
        self.neverbreak();
        self.word("*");
        self.word(from);
    }

    // The types of a signature, as prettyplease prints them (`ty.rs`, `path.rs`).

    fn ty(&mut self, ty: &Type) {
        match ty {
            Type::Named(name, args) => {
                self.word(name);
                if !args.is_empty() {
                    self.word("<");
                    self.cbox(INDENT);
                    self.zerobreak();
                    for (i, arg) in args.iter().enumerate() {
                        self.ty(arg);
                        self.trailing_comma(i + 1 == args.len());
                    }
                    self.offset(-INDENT);
                    self.end();
                    self.word(">");
                }
            }
            Type::Array(elem, n) => {
                self.word("[");
                self.ty(elem);
                self.word("; ");
                self.word(&n.to_string());
                self.word("]");
            }
            Type::Tuple(elems) => {
                self.word("(");
                self.cbox(INDENT);
                self.zerobreak();
                for (i, elem) in elems.iter().enumerate() {
                    self.ty(elem);
                    if elems.len() == 1 {
                        self.word(",");
                        self.zerobreak();
                    } else {
                        self.trailing_comma(i + 1 == elems.len());
                    }
                }
                self.offset(-INDENT);
                self.end();
                self.word(")");
            }
            Type::Ref(elem) => {
                self.word("&");
                self.ty(elem);
            }
        }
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

    fn neverbreak(&mut self) {
        self.scan_break(Break {
            never_break: true,
            ..Break::default()
        });
    }

    fn hardbreak(&mut self) {
        self.scan_break(Break {
            blank_space: SIZE_INFINITY as u32,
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
        for entry in self.buf.live().iter().rev() {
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
            if self.buf.len() >= 2 && matches!(self.buf[self.buf.len() - 2].token, Token::Begin(..))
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
        for &index in self.scan_stack.live().iter().rev() {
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
            // A word that follows a waiting word with nothing between them is printed with it
            // whatever the breaks decide (a word's size is known the moment it is queued, so
            // `advance_left` never stops between the two): it joins it, and the queue moves a
            // token less for each. The contiguous range tells a scanned word from the
            // infinite filler of `end_with_max_width`, whose size is not its length.
            match self.buf.back_mut() {
                Some(Entry {
                    token: Token::Word(first, last),
                    size,
                }) if *last == start && *size == (*last - *first) as isize => {
                    *last = end;
                    *size += len;
                }
                _ => {
                    self.push(Entry {
                        token: Token::Word(start, end),
                        size: len,
                    });
                }
            }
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
            b.offset += offset as i32;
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
            self.pending_indentation += token.blank_space as usize;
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
            let indent = self.indent as isize + token.offset as isize;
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
        push_spaces(&mut self.out, self.pending_indentation);
        self.pending_indentation = 0;
    }
}

const SPACES: &str = "                                                                ";

/// `n` spaces, at most 64.
pub(super) fn spaces(n: usize) -> &'static str {
    &SPACES[..n]
}

/// Appends `n` spaces, a slice at a time rather than a space at a time: indentation is written
/// before every statement, and after every break, often tens of spaces.
pub(super) fn push_spaces(out: &mut String, mut n: usize) {
    while n > 0 {
        let k = n.min(SPACES.len());
        out.push_str(spaces(k));
        n -= k;
    }
}

#[cfg(test)]
mod tests {
    use std::rc::Rc;

    use super::super::code::{Body, Code, Type, formatted, function};
    use super::super::{ast, ident};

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
    /// emitter does (the indentation before its first line).
    fn both_ways(stmt: syn::Stmt, body: Body) -> (String, String) {
        let formatter = format!("        {}", formatted(stmt));
        let ours = match body.formatted {
            0 => body.text.trim_end_matches('\n').to_string(),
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
        assert_eq!(body.formatted, 1);
        // Its text is the formatter's, where it stands in the function.
        body.tail(Code::Var(Rc::from("x")));
        let f64_ty = Type::Named("f64", Vec::new());
        let ours = function(
            " A check.",
            "f",
            &[(Rc::from("x"), f64_ty.clone())],
            &f64_ty,
            body,
        );
        let file = syn::parse_file(
            r#"mod m {
                /// A check.
                pub fn f(x: f64) -> f64 {
                    if !(x > 0.0) { return Err(EvalError::Singular { pivot: "a \"b\"" }); }
                    Ok(x)
                }
            }"#,
        )
        .expect("a function");
        let text = prettyplease::unparse(&file);
        let formatter = text
            .strip_prefix("mod m {\n")
            .and_then(|t| t.strip_suffix("}\n"));
        assert_eq!(Some(ours.as_str()), formatter);
    }

    /// A pseudo-random type of a function's output: numbers, arrays, matrices, tuples of them.
    fn random_type(rng: &mut Rng, depth: u32) -> Type {
        let f64_ty = || Type::Named("f64", Vec::new());
        let array = |elem, n| Type::Array(Box::new(elem), n);
        match rng.next() % if depth == 0 { 3 } else { 4 } {
            0 => f64_ty(),
            1 => array(f64_ty(), rng.next() as usize % 12),
            2 => array(
                array(f64_ty(), 1 + rng.next() as usize % 4),
                1 + rng.next() as usize % 4,
            ),
            _ => Type::Tuple(
                (0..rng.next() % 5)
                    .map(|_| random_type(rng, depth - 1))
                    .collect(),
            ),
        }
    }

    /// A doc comment of a few lines: short and long, empty, with spaces before and after, and
    /// lines that the doc attribute gives a space of their own (`/x`, `word`).
    fn random_doc(rng: &mut Rng) -> String {
        let words = [
            "The",
            "Jacobians",
            "`(ds/dzeta, ds/dxi)`",
            "(eq. 19)",
            "/slash",
            "é",
            "",
            "  ",
        ];
        (0..rng.next() % 4)
            .map(|_| {
                let n = rng.next() % 16;
                let line: Vec<&str> = (0..n).map(|_| rng.pick(&words)).collect();
                let line = line.join(" ");
                if rng.next().is_multiple_of(2) {
                    format!(" {line}")
                } else {
                    line
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// Functions with pseudo-random shells (doc comment, name, arguments, output type, unpacking
    /// of the parameters and the arguments), printed by the emitter and, parsed from their text on
    /// one line, by prettyplease.
    #[test]
    fn function_shells_print_as_the_formatter_prints_them() {
        // Names of every length up to 28, so that lines of every width are met.
        let name = |rng: &mut Rng| -> Rc<str> {
            Rc::from(&"u_y1_1_dX_a_rather_long_name"[..1 + rng.next() as usize % 28])
        };
        let mut rng = Rng(5);
        let (mut broken_signatures, mut broken_unpackings) = (0, 0);
        for _ in 0..2000 {
            let doc = random_doc(&mut rng);
            let function_name = name(&mut rng);
            let mut body = Body::default();
            let mut source = String::new();
            let fields: Vec<String> = (0..rng.next() % 16)
                .map(|_| name(&mut rng).to_string())
                .collect();
            if !fields.is_empty() {
                body.unpack_struct("Params", &fields, "p");
                source = format!("let Params {{ {}, .. }} = *p;", fields.join(", "));
            }
            let mut inputs = vec![(
                Rc::from("p"),
                Type::Ref(Box::new(Type::Named("Params", Vec::new()))),
            )];
            for _ in 0..rng.next() % 6 {
                let arg = name(&mut rng);
                let elems: Vec<Option<Rc<str>>> = (0..1 + rng.next() % 14)
                    .map(|_| (!rng.next().is_multiple_of(3)).then(|| name(&mut rng)))
                    .collect();
                let ty = Type::Array(Box::new(Type::Named("f64", Vec::new())), elems.len());
                inputs.push((arg.clone(), Type::Ref(Box::new(ty))));
                if !rng.next().is_multiple_of(4) {
                    body.unpack_array(&elems, &arg);
                    let elems: Vec<&str> =
                        elems.iter().map(|e| e.as_deref().unwrap_or("_")).collect();
                    source.push_str(&format!(" let [{}] = *{arg};", elems.join(", ")));
                }
            }
            body.tail(Code::Var(Rc::from("x")));
            let output = Type::Named(
                "Result",
                vec![
                    random_type(&mut rng, 2),
                    Type::Named("EvalError", Vec::new()),
                ],
            );
            let ours = function(&doc, &function_name, &inputs, &output, body);

            let flat = |ty: &Type| {
                let mut text = String::new();
                ty.write_flat(&mut text);
                text
            };
            let args: Vec<String> = inputs
                .iter()
                .map(|(name, ty)| format!("{name}: {}", flat(ty)))
                .collect();
            let docs: String = ast::doc_lines(&doc).map(|l| format!("///{l}\n")).collect();
            let item = format!(
                "mod m {{ {docs}pub fn {function_name}({}) -> {} {{ {source} Ok(x) }} }}",
                args.join(", "),
                flat(&output),
            );
            let file = syn::parse_file(&item).expect("a function");
            let text = prettyplease::unparse(&file);
            let formatter = text
                .strip_prefix("mod m {\n")
                .and_then(|t| t.strip_suffix("}\n"))
                .expect("a module");
            assert_eq!(ours, formatter, "{item}");
            let signature = ours
                .lines()
                .find(|l| l.contains("pub fn"))
                .unwrap_or_default();
            broken_signatures += usize::from(!signature.ends_with('{'));
            broken_unpackings += usize::from(
                ours.lines()
                    .any(|l| l.starts_with("        let ") && !l.ends_with(';')),
            );
        }
        assert!(
            broken_signatures > 300,
            "{broken_signatures} signatures broken"
        );
        assert!(
            broken_unpackings > 300,
            "{broken_unpackings} unpackings broken"
        );
    }
}
