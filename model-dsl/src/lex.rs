//! Why a text is not a token stream. proc-macro2 only says that it is not, at the place where it
//! gave up (often the end of the file); this scan finds the delimiter, string or character that
//! is actually at fault.

use crate::syntax::Sp;

fn point(line: usize, col: usize) -> Sp {
    Sp {
        lo: (line, col),
        hi: (line, col + 1),
    }
}

/// The first lexical problem in `text`, with its place, if the scan can name one.
pub(crate) fn diagnose(text: &str) -> Option<(Sp, String)> {
    let chars: Vec<char> = text.chars().collect();
    let (mut line, mut col) = (1usize, 0usize);
    let mut open: Vec<(char, usize, usize)> = Vec::new();
    let mut i = 0;
    // Advances over one character, keeping the line and column.
    let step = |i: &mut usize, line: &mut usize, col: &mut usize| {
        if chars[*i] == '\n' {
            *line += 1;
            *col = 0;
        } else {
            *col += 1;
        }
        *i += 1;
    };
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        match c {
            '/' if next == Some('/') => {
                while i < chars.len() && chars[i] != '\n' {
                    step(&mut i, &mut line, &mut col);
                }
                continue;
            }
            '/' if next == Some('*') => {
                let (l0, c0) = (line, col);
                let mut depth = 0usize;
                loop {
                    if i >= chars.len() {
                        return Some((
                            point(l0, c0),
                            "this block comment `/*` is never closed with `*/`".into(),
                        ));
                    }
                    if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                        depth += 1;
                        step(&mut i, &mut line, &mut col);
                    } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                        depth -= 1;
                        step(&mut i, &mut line, &mut col);
                        if depth == 0 {
                            step(&mut i, &mut line, &mut col);
                            break;
                        }
                    }
                    step(&mut i, &mut line, &mut col);
                }
                continue;
            }
            '"' => {
                let (l0, c0) = (line, col);
                step(&mut i, &mut line, &mut col);
                loop {
                    match chars.get(i) {
                        None => {
                            return Some((
                                point(l0, c0),
                                "this string is never closed with `\"`".into(),
                            ));
                        }
                        Some('\\') => {
                            step(&mut i, &mut line, &mut col);
                            if i < chars.len() {
                                step(&mut i, &mut line, &mut col);
                            }
                        }
                        Some('"') => {
                            step(&mut i, &mut line, &mut col);
                            break;
                        }
                        Some(_) => step(&mut i, &mut line, &mut col),
                    }
                }
                continue;
            }
            '(' | '[' | '{' => open.push((c, line, col)),
            ')' | ']' | '}' => {
                let expected = match c {
                    ')' => '(',
                    ']' => '[',
                    _ => '{',
                };
                match open.pop() {
                    None => return Some((point(line, col), format!("this `{c}` closes nothing"))),
                    Some((o, l, k)) if o != expected => {
                        return Some((
                            point(l, k),
                            format!(
                                "this `{o}` is not closed: the `{c}` on line {line}, column {} comes first",
                                col + 1
                            ),
                        ));
                    }
                    Some(_) => {}
                }
            }
            c if c.is_whitespace() || c.is_alphanumeric() || c == '_' => {}
            c if c.is_ascii_punctuation() && c != '`' && c != '\\' => {}
            other => {
                let hint = match other {
                    '\u{2212}' | '\u{2013}' | '\u{2014}' => " (write the minus sign as `-`)",
                    '\u{00d7}' | '\u{22c5}' | '\u{00b7}' => " (write the product as `*`)",
                    _ => "",
                };
                return Some((
                    point(line, col),
                    format!("the character `{other}` is not allowed here{hint}"),
                ));
            }
        }
        step(&mut i, &mut line, &mut col);
    }
    open.pop()
        .map(|(o, l, k)| (point(l, k), format!("this `{o}` is never closed")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_culprit() {
        assert_eq!(diagnose("a { b ( c }").map(|d| d.0.lo), Some((1, 6)));
        assert_eq!(diagnose("a {\n b ]").map(|d| d.0.lo), Some((1, 2)));
        assert_eq!(diagnose("a ) b").map(|d| d.0.lo), Some((1, 2)));
        assert_eq!(diagnose("x \"abc").map(|d| d.0.lo), Some((1, 2)));
        assert_eq!(diagnose("x // ( \n y").map(|d| d.0.lo), None);
        assert_eq!(diagnose("x /* ( */ y").map(|d| d.0.lo), None);
        assert_eq!(diagnose("x \u{2212} y").map(|d| d.0.lo), Some((1, 2)));
        assert_eq!(diagnose("{ ( [ ] ) }"), None);
    }
}
