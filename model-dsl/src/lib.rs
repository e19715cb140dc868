//! The model language of upright.
#![allow(missing_docs)]

mod error;
mod model;

pub use error::{Location, ModelError};
pub use model::{Body, Coordinate, Disturbance, Energy, Input, Model, Parameter};
