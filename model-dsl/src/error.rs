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
        ModelError { message: message.into(), location: None }
    }
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.location {
            Some(l) => write!(f, "{}:{}:{}: {} (at `{}`)", l.file, l.line, l.column, self.message, l.text),
            None => write!(f, "{}", self.message),
        }
    }
}

impl std::error::Error for ModelError {}
