//! Model errors: what is wrong, and where in the model file.

use std::fmt;

/// A position in a model file, 1-based line and column (in characters).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    /// The model file's path as given to the parser.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// The offending text.
    pub text: String,
    /// The whole source line `line`, so that the error can be shown in context.
    pub source_line: String,
}

/// A problem with a model, with the place in the model file where one is known.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelError {
    /// What is wrong, in one sentence.
    pub message: String,
    /// Where, when the model came from a file.
    pub location: Option<Location>,
}

impl ModelError {
    /// An error with no location (a model built from code).
    pub fn plain(message: impl Into<String>) -> ModelError {
        ModelError {
            message: message.into(),
            location: None,
        }
    }

    /// An error at a place in a model file.
    pub fn at(message: impl Into<String>, location: Location) -> ModelError {
        ModelError {
            message: message.into(),
            location: Some(location),
        }
    }

    /// The 1-based (line, column), when the error has a location.
    pub fn line_column(&self) -> Option<(usize, usize)> {
        self.location.as_ref().map(|l| (l.line, l.column))
    }
}

impl fmt::Display for ModelError {
    /// `file:line:col: message`, then the source line with a caret under the offending text, in
    /// the layout rustc uses, because that is what the people writing models read every day.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Some(l) = &self.location else {
            return write!(f, "{}", self.message);
        };
        write!(f, "{}:{}:{}: {}", l.file, l.line, l.column, self.message)?;
        if l.source_line.is_empty() && l.text.is_empty() {
            return Ok(());
        }
        let number = l.line.to_string();
        let gutter = " ".repeat(number.len());
        let line = l.source_line.trim_end();
        // Tabs in the prefix are kept as tabs so that the caret lines up whatever the tab width.
        let prefix: String = line
            .chars()
            .take(l.column.saturating_sub(1))
            .map(|c| if c == '\t' { '\t' } else { ' ' })
            .collect();
        let available = line
            .chars()
            .count()
            .saturating_sub(l.column.saturating_sub(1));
        let first_line_of_text = l.text.lines().next().unwrap_or("");
        let width = first_line_of_text.chars().count().min(available).max(1);
        write!(
            f,
            "\n{gutter} |\n{number} | {line}\n{gutter} | {prefix}{}",
            "^".repeat(width)
        )
    }
}

impl std::error::Error for ModelError {}
