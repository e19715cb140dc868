//! Everything that can go wrong between a scenario file and a finished run. Errors about the file
//! name the key (a dotted path such as `controller.q`) and its `file:line:column`, with the line
//! and a caret; errors of the numerics wrap the runtime's typed error with what was being done.

use std::path::PathBuf;

use runtime::EvalError;
use runtime::disturbance::DisturbanceError;
use runtime::inversion::InversionError;
use runtime::lqr::LqrError;
use runtime::simulate::SimError;
use runtime::trajectory::TrajectoryError;

pub use super::source::Location;

/// Why a scenario could not be loaded, built or run.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file `{}`: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// What the TOML deserializer rejects: a syntax error, an unknown key, a value of the wrong
    /// type, a missing required key.
    #[error("{at}: {}{message}{}", key_prefix(key), at.snippet_block())]
    Parse {
        /// Where.
        at: Box<Location>,
        /// The dotted key concerned (empty for a syntax error outside any key).
        key: String,
        /// The deserializer's message.
        message: String,
    },
    /// A well-typed value that cannot be used: out of its range, of the wrong length for the
    /// model, inconsistent with another value.
    #[error("{at}: `{key}`: {message}{}", at.snippet_block())]
    Invalid {
        /// Where.
        at: Box<Location>,
        /// The dotted key concerned.
        key: String,
        /// What is wrong and what would be right.
        message: String,
    },
    /// `model` is not one of the generated models.
    #[error(
        "{at}: `model`: unknown model `{name}` (the generated models are: {}){}",
        known.join(", "),
        at.snippet_block()
    )]
    UnknownModel {
        /// Where.
        at: Box<Location>,
        /// The name given.
        name: String,
        /// `generated::MODEL_NAMES`.
        known: Vec<String>,
    },
    /// A parameter override names no parameter of the model.
    #[error(
        "{at}: `{key}`: model `{model}` has no parameter `{name}` (its parameters: {}){}",
        known.join(", "),
        at.snippet_block()
    )]
    UnknownParameter {
        /// Where.
        at: Box<Location>,
        /// The dotted key (`parameters.<name>` or `design.parameters.<name>`).
        key: String,
        /// The model.
        model: String,
        /// The name given.
        name: String,
        /// The model's parameter names.
        known: Vec<String>,
    },
    /// The runtime rejected the trajectory's values.
    #[error("{at}: `{key}`: invalid trajectory: {source}{}", at.snippet_block())]
    Trajectory {
        /// Where.
        at: Box<Location>,
        /// The dotted key concerned (`trajectory.<field>`, or `trajectory`).
        key: String,
        /// The runtime's error.
        source: TrajectoryError,
    },
    /// A model function failed while setting up or running (the linearization (40), the
    /// controller's construction).
    #[error("{origin}: {context}: {source}")]
    Model {
        /// The scenario file.
        origin: String,
        /// What was being done.
        context: String,
        /// The model's error.
        source: EvalError,
    },
    /// The LQR design (41) failed.
    #[error("{origin}: LQR design (41) on the design model's linearization (40) failed: {source}")]
    Lqr {
        /// The scenario file.
        origin: String,
        /// The runtime's error.
        source: LqrError,
    },
    /// Stable inversion (Sections 2.3-2.5, 4.3) failed.
    #[error("{origin}: stable inversion of the trajectory failed: {source}")]
    Inversion {
        /// The scenario file.
        origin: String,
        /// The runtime's error.
        source: InversionError,
    },
    /// The disturbances (44)-(45) could not be set up.
    #[error("{origin}: disturbances (44)-(45): {source}")]
    Disturbances {
        /// The scenario file.
        origin: String,
        /// The runtime's error.
        source: DisturbanceError,
    },
    /// The closed-loop simulation could not be carried out (a fall is not an error: it is
    /// [`runtime::simulate::Termination::Fell`]).
    #[error("{origin}: closed-loop simulation failed: {source}")]
    Simulation {
        /// The scenario file.
        origin: String,
        /// The runtime's error.
        source: SimError,
    },
}

fn key_prefix(key: &str) -> String {
    if key.is_empty() {
        String::new()
    } else {
        format!("`{key}`: ")
    }
}

impl ScenarioError {
    /// The dotted key the error is about, for errors about the file's contents.
    pub fn key(&self) -> Option<&str> {
        match self {
            ScenarioError::Parse { key, .. }
            | ScenarioError::Invalid { key, .. }
            | ScenarioError::UnknownParameter { key, .. }
            | ScenarioError::Trajectory { key, .. } => Some(key),
            ScenarioError::UnknownModel { .. } => Some("model"),
            _ => None,
        }
    }

    /// Where in the file the error is, for errors about the file's contents.
    pub fn location(&self) -> Option<&Location> {
        match self {
            ScenarioError::Parse { at, .. }
            | ScenarioError::Invalid { at, .. }
            | ScenarioError::UnknownModel { at, .. }
            | ScenarioError::UnknownParameter { at, .. }
            | ScenarioError::Trajectory { at, .. } => Some(at.as_ref()),
            _ => None,
        }
    }
}
