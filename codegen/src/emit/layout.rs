//! Line breaking of the statements and function signatures too long for their line, exactly as
//! prettyplease breaks them, without building `syn` trees for it. The printing algorithm is ported from prettyplease 0.3's
//! `algorithm.rs` (by David Tolnay, MIT OR Apache-2.0; Oppen's algorithm, as prettyplease adapted
//! it from rustc's pretty printer), fed with the boxes and breaks prettyplease's printing of each
//! construct the emitter writes opens, in the same order. Its widths, margin and rules are the
//! formatter's; the tests compare the two on many generated statements and function shells.
//!
//! The ported part is David Tolnay's, used under the MIT license; its text, prettyplease's
//! `LICENSE-MIT`, is `LICENSE-prettyplease-MIT` beside this file.

use std::cell::Cell;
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
// most), to keep a token entry small.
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
    Begin(Begin),
    End,
}

/// The start of a box.
#[derive(Clone, Copy)]
struct Begin {
    offset: i32,
    breaks: Breaks,
    /// The index of the begin token of the box it is in, `u32::MAX` for none: the boxes still
    /// open are a stack linked through their tokens.
    parent: u32,
    flat: Flat,
}

/// A box as printed on one line, where it fits: a range of [`Printer::words`], which holds every
/// break's spaces as well as the words.
#[derive(Clone, Copy)]
struct Flat {
    start: u32,
    /// The end of its last word: the spaces of breaks after it are pending, as a fitting break's
    /// are, and dropped if the next break outside the box breaks its line.
    printed: u32,
    end: u32,
    /// The index of its end token; `u32::MAX` for a box still open, or one whose last text is a
    /// break's `no_break` (written at once, where the spaces before it are still pending), which
    /// are printed token by token.
    end_token: u32,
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

/// The printer's buffers but its output, kept for the thread between statements: a module's
/// broken statements are printed one after another, each of which would otherwise allocate and
/// grow them afresh.
#[derive(Default)]
struct Buffers {
    words: String,
    tokens: Vec<Entry>,
    scan_stack: Vec<usize>,
    print_stack: Vec<Frame>,
}

thread_local! {
    static BUFFERS: Cell<Buffers> = Cell::default();
}

/// The printer. Where prettyplease streams its tokens through a ring buffer, printing each as soon
/// as its size is known or the pending ones overflow the line, this one scans the whole statement
/// first (a statement is a few hundred tokens) and prints it in one pass afterwards: every size is
/// then the true one, which decides every box and break as the infinite size prettyplease gives
/// a token whose pending text already overflows its line (the decisions only compare a size with
/// the room left on the line, and such a token's true size is larger still), and no token is moved
/// through a queue or tested against the line while it is scanned.
struct Printer {
    out: String,
    /// The statement on one line: its words, and the spaces of its breaks between them.
    words: String,
    space: isize,
    /// The statement's tokens, with their sizes: while scanning, minus the stream's width where
    /// the token began for a token on the scan stack.
    tokens: Vec<Entry>,
    /// The index of the begin token of the innermost box not yet ended, `u32::MAX` for none.
    open: u32,
    /// The end of the last word in [`Printer::words`].
    word_end: u32,
    /// Whether a break with a `no_break` came after the last word.
    no_break_since_word: bool,
    right_total: isize,
    scan_stack: Vec<usize>,
    print_stack: Vec<Frame>,
    indent: usize,
    pending_indentation: usize,
}

/// `let {name} = {value};` as prettyplease prints it in a function's body of the module, its
/// first line without the indentation; `None` for a construct it has not been taught.
pub(super) fn let_statement(name: &str, value: &Code) -> Option<String> {
    Some(scan_let(name, value)?.finish())
}

/// The printer with the tokens of `let {name} = {value};` scanned.
fn scan_let(name: &str, value: &Code) -> Option<Printer> {
    let mut p = Printer::new();
    p.ibox(0);
    p.word("let ");
    p.word(name);
    p.word(" = ");
    p.neverbreak();
    p.expr(value)?;
    p.end();
    p.word(";");
    Some(p)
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
    // The box of the whole function stays open: prettyplease settles every break before the
    // hard break at the first statement's first word, which overflows the line, and finds those
    // not settled by a later break as wide as the stream is, as `print` takes them.
    p.hardbreak();
    p.print()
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
        let mut buffers = BUFFERS.take();
        buffers.words.clear();
        buffers.tokens.clear();
        buffers.scan_stack.clear();
        buffers.print_stack.clear();
        Printer {
            out: String::new(),
            words: buffers.words,
            space: MARGIN - indent as isize,
            tokens: buffers.tokens,
            open: u32::MAX,
            word_end: 0,
            no_break_since_word: false,
            right_total: 0,
            scan_stack: buffers.scan_stack,
            print_stack: buffers.print_stack,
            indent,
            pending_indentation: 0,
        }
    }

    /// The text up to the hard break that ends the statement.
    fn finish(mut self) -> String {
        self.hardbreak();
        self.check_stack(0);
        self.print()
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
                // The operator and the space after it, which nothing comes between.
                let op = match op {
                    '+' => "+ ",
                    '-' => "- ",
                    '*' => "* ",
                    '/' => "/ ",
                    _ => return None,
                };
                self.word(op);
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

    // Inlined (measured: 30 k instructions a run fewer): most words are literals, whose copy
    // then takes no call.
    #[inline]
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
        for entry in self.tokens.iter().rev() {
            if let Token::Word(start, end) = entry.token {
                return self.words[start as usize..end as usize].ends_with('.');
            }
        }
        false
    }

    /// Scans a token whose size is not known yet.
    fn push_open(&mut self, token: Token) {
        self.scan_stack.push(self.tokens.len());
        self.tokens.push(Entry {
            token,
            size: -self.right_total,
        });
    }

    fn scan_begin(&mut self, offset: isize, breaks: Breaks) {
        let start = self.words.len() as u32;
        let parent = self.open;
        self.open = self.tokens.len() as u32;
        self.push_open(Token::Begin(Begin {
            offset: offset as i32,
            breaks,
            parent,
            flat: Flat {
                start,
                printed: start,
                end: start,
                end_token: u32::MAX,
            },
        }));
    }

    fn scan_end(&mut self) {
        let begin = self.open as usize;
        let Token::Begin(Begin { parent, .. }) = self.tokens[begin].token else {
            unreachable!("a box ended that was not begun");
        };
        self.open = parent;
        if let Some(&Entry {
            token: Token::Break(b),
            ..
        }) = self.tokens.last()
        {
            let n = self.tokens.len();
            if n >= 2 && matches!(self.tokens[n - 2].token, Token::Begin(..)) {
                self.tokens.truncate(n - 2);
                self.scan_stack.truncate(self.scan_stack.len() - 2);
                self.right_total -= b.blank_space as isize;
                self.unwrite_break(b);
                return;
            }
            if b.if_nonempty {
                self.tokens.pop();
                self.scan_stack.pop();
                self.right_total -= b.blank_space as isize;
                self.unwrite_break(b);
            }
        }
        // A box of words alone decides nothing, its size and indentation being read only by
        // breaks in it (its own, or those of boxes inside it, which its indentation moves): it
        // is dropped, and with it two tokens to scan and to print. Its begin on top of the scan
        // stack is the cheap sign; it is not proof, as a trailing break taken back above, or a
        // resolved one before it, leaves the begin on top too, so the tokens are looked at (a
        // box of words has one or two: adjacent words share a token).
        if self.scan_stack.last() == Some(&begin)
            && self.tokens[begin + 1..]
                .iter()
                .all(|e| matches!(e.token, Token::Word(..)))
        {
            self.scan_stack.pop();
            self.tokens.remove(begin);
            return;
        }
        let (end, end_token) = (self.words.len() as u32, self.tokens.len() as u32);
        if !self.no_break_since_word
            && let Token::Begin(Begin { flat, .. }) = &mut self.tokens[begin].token
        {
            flat.printed = flat.start.max(self.word_end);
            flat.end = end;
            flat.end_token = end_token;
        }
        self.push_open(Token::End);
    }

    /// A break's text on one line: its `no_break`, and its spaces but a hard break's.
    fn break_len(b: Break) -> usize {
        let spaces = if b.blank_space as isize == SIZE_INFINITY {
            0
        } else {
            b.blank_space as usize
        };
        b.no_break.map_or(0, char::len_utf8) + spaces
    }

    /// Takes back the text of the last break scanned.
    fn unwrite_break(&mut self, b: Break) {
        self.words
            .truncate(self.words.len() - Printer::break_len(b));
        self.word_end = self.word_end.min(self.words.len() as u32);
    }

    /// Ends a box that breaks if it is wider than `max`, whatever the room on its line.
    fn end_with_max_width(&mut self, max: isize) {
        let mut depth = 1;
        for &index in self.scan_stack.iter().rev() {
            let entry = &self.tokens[index];
            match entry.token {
                Token::Begin(..) => {
                    depth -= 1;
                    if depth == 0 {
                        if entry.size < 0 && entry.size + self.right_total > max {
                            self.tokens.push(Entry {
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
        self.check_stack(0);
        self.push_open(Token::Break(token));
        self.right_total += token.blank_space as isize;
        if let Some(c) = token.no_break {
            self.words.push(c);
            self.no_break_since_word = true;
        }
        match Printer::break_len(token) - token.no_break.map_or(0, char::len_utf8) {
            // Most breaks are a space, which is cheaper pushed than copied.
            1 => self.words.push(' '),
            n => push_spaces(&mut self.words, n),
        }
    }

    fn scan_string(&mut self, (start, end): (u32, u32)) {
        let len = (end - start) as isize;
        // A word that follows a word with nothing between them is printed with it whatever the
        // breaks decide: it joins it, and the printing handles a token less for each. The
        // contiguous range tells a scanned word from the infinite filler of
        // `end_with_max_width`, whose size is not its length.
        match self.tokens.last_mut() {
            Some(Entry {
                token: Token::Word(first, last),
                size,
            }) if *last == start && *size == (*last - *first) as isize => {
                *last = end;
                *size += len;
            }
            _ => self.tokens.push(Entry {
                token: Token::Word(start, end),
                size: len,
            }),
        }
        self.right_total += len;
        self.word_end = end;
        self.no_break_since_word = false;
    }

    fn offset(&mut self, offset: isize) {
        if let Some(Entry {
            token: Token::Break(b),
            ..
        }) = self.tokens.last_mut()
        {
            b.offset += offset as i32;
        }
    }

    /// Prints the scanned tokens, up to the newlines of the last hard break; a token whose size is
    /// still unknown (a box left open, and the breaks in it that no later break settled) is as
    /// wide as the rest of the stream can be.
    fn print(&mut self) -> String {
        for &index in &self.scan_stack {
            self.tokens[index].size = SIZE_INFINITY;
        }
        // The statement on one line, and the indentation of its broken lines.
        self.out.reserve(2 * self.words.len() + 64);
        let tokens = std::mem::take(&mut self.tokens);
        let mut i = 0;
        while let Some(entry) = tokens.get(i) {
            i += 1;
            match entry.token {
                Token::Word(start, end) => self.print_string(start, end),
                Token::Break(token) => self.print_break(token, entry.size),
                Token::Begin(Begin {
                    offset,
                    breaks,
                    flat,
                    ..
                }) => {
                    if entry.size <= self.space && flat.end_token != u32::MAX {
                        // A box that fits prints every break in it as its spaces, and so is its
                        // text on one line, printed at once.
                        self.print_string(flat.start, flat.printed);
                        self.pending_indentation += (flat.end - flat.printed) as usize;
                        self.space -= (flat.end - flat.printed) as isize;
                        i = flat.end_token as usize + 1;
                    } else {
                        self.print_begin(offset as isize, breaks, entry.size);
                    }
                }
                Token::End => self.print_end(),
            }
        }
        self.tokens = tokens;
        let mut out = std::mem::take(&mut self.out);
        out.truncate(out.trim_end_matches('\n').len());
        out
    }

    fn check_stack(&mut self, mut depth: usize) {
        while let Some(&index) = self.scan_stack.last() {
            let right_total = self.right_total;
            let entry = &mut self.tokens[index];
            match entry.token {
                Token::Begin(..) => {
                    if depth == 0 {
                        break;
                    }
                    entry.size += right_total;
                    self.scan_stack.pop();
                    depth -= 1;
                }
                Token::End => {
                    entry.size = 1;
                    self.scan_stack.pop();
                    depth += 1;
                }
                Token::Break(_) => {
                    entry.size += right_total;
                    self.scan_stack.pop();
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

impl Drop for Printer {
    fn drop(&mut self) {
        BUFFERS.set(Buffers {
            words: std::mem::take(&mut self.words),
            tokens: std::mem::take(&mut self.tokens),
            scan_stack: std::mem::take(&mut self.scan_stack),
            print_stack: std::mem::take(&mut self.print_stack),
        });
    }
}

const SPACES: &str = "                                                                ";

/// Appends `n` spaces, a slice at a time rather than a space at a time: indentation is written
/// before every statement, and after every break, often tens of spaces.
pub(super) fn push_spaces(out: &mut String, mut n: usize) {
    while n > 0 {
        let k = n.min(SPACES.len());
        out.push_str(&SPACES[..k]);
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

    /// The boxes that fit, printed whole from the statement's text on one line, print as their
    /// tokens do one by one.
    #[test]
    fn boxes_that_fit_print_as_their_tokens() {
        let mut rng = Rng(3);
        let mut whole = 0;
        for _ in 0..2000 {
            let depth = 1 + rng.next() % 5;
            let value = random_code(&mut rng, depth);
            let fast = super::scan_let("u_x1_1_dX_dot", &value).expect("a statement");
            let mut slow = super::scan_let("u_x1_1_dX_dot", &value).expect("a statement");
            for entry in &mut slow.tokens {
                if let super::Token::Begin(begin) = &mut entry.token {
                    whole += usize::from(begin.flat.end_token != u32::MAX);
                    begin.flat.end_token = u32::MAX;
                }
            }
            assert_eq!(fast.finish(), slow.finish(), "{value:?}");
        }
        assert!(whole > 5000, "{whole} boxes to print whole");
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
