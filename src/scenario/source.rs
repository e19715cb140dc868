//! Where each key of a scenario file is: the span index behind every `file:line:column` message.
//!
//! The typed structs of [`schema`](super::schema) keep no positions (wrapping every field in
//! `toml::Spanned` would leak into the public [`Scenario`](super::Scenario)), so the text is
//! parsed a second time into toml's spanned document tree, and the dotted path of every key is
//! recorded with the byte ranges of its key and its value. Errors from the deserializer are
//! mapped back to a key through their span; checks after deserialization look their key up.

use std::fmt;
use std::ops::Range;

use toml::de::{DeTable, DeValue};

/// A position in a scenario file: what an error message points at.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    /// The file (as given to [`Scenario::from_toml`](super::Scenario::from_toml)).
    pub origin: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
    /// The line of the file with a caret under the offending text, ready to print (`None` when
    /// the position is not in the file, e.g. for a value that was defaulted).
    pub snippet: Option<String>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.origin, self.line, self.column)
    }
}

impl Location {
    /// The snippet on its own lines after a message, or nothing.
    pub(crate) fn snippet_block(&self) -> String {
        self.snippet
            .as_ref()
            .map_or_else(String::new, |s| format!("\n{s}"))
    }
}

/// One key of the file: its dotted path (`controller.q`, `controller.q[2]` for an array element)
/// and the byte ranges of the key and of the value.
#[derive(Clone, Debug)]
struct Entry {
    path: String,
    key: Range<usize>,
    value: Range<usize>,
}

/// A scenario file's text and the positions of its keys.
#[derive(Clone, Debug)]
pub(crate) struct Source {
    origin: String,
    text: String,
    entries: Vec<Entry>,
}

impl Source {
    /// Indexes `text`. A file that is not valid TOML gets an empty index: its syntax error
    /// carries its own span and needs no key.
    pub(crate) fn new(origin: &str, text: &str) -> Source {
        let mut entries = Vec::new();
        if let Ok(doc) = DeTable::parse(text) {
            walk_table(doc.get_ref(), "", &mut entries);
        }
        Source {
            origin: origin.to_string(),
            text: text.to_string(),
            entries,
        }
    }

    /// The file name used in messages.
    pub(crate) fn origin(&self) -> &str {
        &self.origin
    }

    /// The dotted path of the innermost key whose key or value covers the start of `span`
    /// (`""` for the top level).
    pub(crate) fn path_at(&self, span: &Range<usize>) -> String {
        let at = span.start;
        let covers = |r: &Range<usize>| r.start <= at && at < r.end.max(r.start + 1);
        self.entries
            .iter()
            .flat_map(|e| {
                [&e.key, &e.value]
                    .into_iter()
                    .filter(|r| covers(r))
                    .map(move |r| (r.len(), e))
            })
            .min_by_key(|(len, _)| *len)
            .map(|(_, e)| e.path.clone())
            .unwrap_or_default()
    }

    fn entry(&self, path: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.path == path)
    }

    /// Whether the file writes `path` (a key or an array element).
    pub(crate) fn has(&self, path: &str) -> bool {
        self.entry(path).is_some()
    }

    /// The location of the value of the first of `paths` the file writes; failing that, of the
    /// nearest enclosing key or table the file writes; failing that, the top of the file.
    pub(crate) fn value_of(&self, paths: &[&str]) -> Location {
        self.locate(paths, |e| e.value.clone())
    }

    /// Like [`value_of`](Self::value_of) but points at the key itself (for a wrong name rather
    /// than a wrong value).
    pub(crate) fn key_of(&self, paths: &[&str]) -> Location {
        self.locate(paths, |e| e.key.clone())
    }

    fn locate(&self, paths: &[&str], pick: impl Fn(&Entry) -> Range<usize>) -> Location {
        if let Some(e) = paths.iter().find_map(|p| self.entry(p)) {
            return self.location(pick(e));
        }
        for path in paths {
            let mut prefix = *path;
            while let Some(cut) = prefix.rfind(['.', '[']) {
                prefix = &prefix[..cut];
                if let Some(e) = self.entry(prefix) {
                    return self.location(e.value.clone());
                }
            }
        }
        Location {
            origin: self.origin.clone(),
            line: 1,
            column: 1,
            snippet: None,
        }
    }

    /// The line, column and caret snippet of a byte range.
    pub(crate) fn location(&self, span: Range<usize>) -> Location {
        let text = self.text.as_str();
        let start = floor_boundary(text, span.start.min(text.len()));
        let end = floor_boundary(text, span.end.clamp(start, text.len()));
        let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
        let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
        let line = text[..start].matches('\n').count() + 1;
        let column = text[line_start..start].chars().count() + 1;
        let shown = text[line_start..line_end].trim_end_matches('\r');
        // Tabs are kept in the padding so that the caret lines up under a tab-indented key.
        let pad: String = text[line_start..start]
            .chars()
            .map(|c| if c == '\t' { '\t' } else { ' ' })
            .collect();
        let width = text[start..end.min(line_end)].chars().count().max(1);
        let gutter = " ".repeat(line.to_string().len());
        let snippet = format!(
            "{gutter} |\n{line} | {shown}\n{gutter} | {pad}{}",
            "^".repeat(width)
        );
        Location {
            origin: self.origin.clone(),
            line,
            column,
            snippet: Some(snippet),
        }
    }
}

fn floor_boundary(text: &str, mut i: usize) -> usize {
    while i > 0 && !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn walk_table(table: &DeTable<'_>, prefix: &str, out: &mut Vec<Entry>) {
    for (key, value) in table.iter() {
        let path = if prefix.is_empty() {
            key.get_ref().to_string()
        } else {
            format!("{prefix}.{}", key.get_ref())
        };
        out.push(Entry {
            path: path.clone(),
            key: key.span(),
            value: value.span(),
        });
        walk_value(value.get_ref(), &path, out);
    }
}

fn walk_value(value: &DeValue<'_>, path: &str, out: &mut Vec<Entry>) {
    match value {
        DeValue::Table(t) => walk_table(t, path, out),
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                let path = format!("{path}[{i}]");
                out.push(Entry {
                    path: path.clone(),
                    key: item.span(),
                    value: item.span(),
                });
                walk_value(item.get_ref(), &path, out);
            }
        }
        _ => {}
    }
}
