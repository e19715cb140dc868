//! The code generator of upright: from a checked model to its equations of motion, the partial
//! feedback linearization blocks and the internal dynamics with their Jacobians, emitted as
//! formatted, deterministic Rust.
//!
//! The pipeline is [`Equations::derive`] (Euler-Lagrange, eq. (18)) then [`generate()`] (one module
//! per model). [`generate_from_file`] runs the whole way from a model file ([`generate_from_source`]
//! from its text, on as many threads as asked).

mod derive;
mod emit;
mod generate;
mod names;
mod pipeline;
mod program;
mod sign;
mod simplify;

pub use derive::{DeriveError, Equations, HBlocks};
pub use emit::OpStats;
pub use generate::{Generated, generate};
pub use names::rust_name;
pub use pipeline::{generate_from_file, generate_from_source};
pub use program::{Program, Temp};
pub use simplify::for_emission as simplified;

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
