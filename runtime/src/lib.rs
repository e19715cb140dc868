//! Everything numeric on top of the generated equations, generic over [`MechanicalModel`]: the
//! desired-output trajectories, stable inversion (Sections 2.3-2.5 and 4.3 of the paper), LQR
//! (Section 4.4), integration, disturbances and metrics (Section 5).

// Checks are written `!(x > 0.0)` on purpose throughout: unlike `x <= 0.0`, they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod control;
pub mod disturbance;
pub mod integrate;
pub mod inversion;
pub mod lqr;
pub mod metrics;
pub mod model;
pub mod simulate;
pub mod trajectory;

pub use model::{EvalError, MechanicalModel, ModelInfo, ParameterInfo, UnknownParameter};
