//! The code generator of upright: from a checked model to its equations of motion, the partial
//! feedback linearization blocks and the internal dynamics with their Jacobians, emitted as
//! formatted, deterministic Rust.
//!
//! The pipeline is [`Equations::derive`] (Euler-Lagrange, eq. (18)) then [`generate`] (one module
//! per model). [`generate_from_file`] runs the whole way from a model file.

mod derive;
mod emit;
mod generate;
mod names;
mod program;
mod sign;
mod simplify;

pub use derive::{DeriveError, Equations, HBlocks};
pub use emit::OpStats;
pub use generate::{Generated, generate};
pub use names::rust_name;
pub use program::{Program, Temp};

/// Why a model file could not be turned into code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The model file has an error (with its line and column).
    #[error("{0}")]
    Model(#[from] model_dsl::ModelError),
    /// The equations could not be derived or emitted.
    #[error(transparent)]
    Derive(#[from] DeriveError),
}

/// Parses, checks, derives and emits the model in the file at `path`; `display_path` is what the
/// generated header calls it (a path relative to the repository root, so the output does not depend
/// on where the repository is checked out).
pub fn generate_from_file(path: &std::path::Path, display_path: &str) -> Result<Generated, Error> {
    let source = std::fs::read_to_string(path).map_err(|e| {
        model_dsl::ModelError::plain(format!("cannot read {}: {e}", path.display()))
    })?;
    let model = model_dsl::parse_model(&source, display_path)?;
    let eq = Equations::derive(&model)?;
    Ok(generate(&eq, display_path)?)
}
