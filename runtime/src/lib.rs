//! Everything numeric on top of the generated equations: the model interface, and (to come) stable
//! inversion, LQR, tracking controllers and plant simulation.

pub mod model;

pub use model::{EvalError, MechanicalModel, ModelInfo, ParameterInfo, UnknownParameter};
