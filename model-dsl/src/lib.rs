//! The model language of upright.
#![allow(missing_docs)]

mod builder;
mod error;
mod lex;
mod model;
mod parse;
mod scope;
mod suggest;
mod syntax;

pub use builder::ModelBuilder;
pub use error::{Location, ModelError};
pub use model::{Body, Coordinate, Disturbance, Energy, Input, Model, Parameter};
pub use parse::{load_model, parse_expr, parse_model};
pub use scope::{Binding, Scope, TIME};
