//! One module per subcommand.

pub mod codegen;
pub mod equations;
pub mod eval;
pub mod models;

use std::path::PathBuf;

/// A command's failure, with a message for the user.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// A model file could not be turned into code.
    #[error("{0}")]
    Codegen(#[from] codegen::CodegenError),
    /// A model function could not be evaluated.
    #[error("{0}")]
    Eval(#[from] runtime::EvalError),
    /// Anything else the user asked for that cannot be done, said plainly.
    #[error("{0}")]
    Usage(String),
}

/// The model file for `model`: a path to a file, or the name of a model under `model-dsl/models/`.
pub fn model_path(model: &str) -> Result<PathBuf, CliError> {
    let direct = PathBuf::from(model);
    if direct.is_file() {
        return Ok(direct);
    }
    let by_name = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("model-dsl/models")
        .join(format!("{model}.model"));
    if by_name.is_file() {
        return Ok(by_name);
    }
    Err(CliError::Usage(format!(
        "no model file `{model}` and no model of that name under model-dsl/models/ (models: {})",
        generated::MODEL_NAMES.join(", ")
    )))
}
