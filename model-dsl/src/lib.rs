//! The model language of upright: a Lagrangian model written in Rust token syntax, parsed with
//! syn, checked, and turned into a typed [`Model`] whose expressions live in the symbolic engine.
//!
//! A model file holds one model (see `models/` for the spherical pendulum of the paper, in both
//! forms, a cart-pole, a rotary (Furuta) pendulum and a planar VTOL aircraft):
//!
//! ```text
//! /// Documentation of the model (kept in `Model::doc`).
//! model name {
//!     params { m: 0.35 [kg] "mass of the beam", L: 0.3 [m], g: 9.8 [m / s^2] "gravity" }
//!     coords { x [m], y [m], X, Y }     // q, in this order; units optional (labels)
//!     inputs { Fx [N] -> x, Fy -> y }   // each input is a generalized force on one coordinate,
//!                                       // or, without `->`, enters only `forces { }` (a thrust)
//!     outputs { x, y }                  // tracked outputs: coordinates, as many as inputs
//!     let h = sqrt(L^2 - X^2 - Y^2);    // a definition; may use only what comes before it
//!     domain { h > 0 }                  // where the model is valid (`a > b`, `a < b`)
//!
//!     // Form (b): bodies by where their points are, and gravity; T and V are derived.
//!     body beam {
//!         line s in 0 .. 2 * L, density m / (2 * L);   // polynomial in s
//!         at [x + s * X / L, y + s * Y / L, s * h / L];
//!     }
//!     point cart { mass M; at [x, 0, 0]; }
//!     gravity [0, 0, -g];
//!     potential = ...;                  // with bodies: an extra potential (springs)
//!
//!     // Form (a), instead of bodies and gravity:
//!     kinetic = m / 2 * der(x)^2 + ...;
//!     potential = m * g * (h - L);
//!
//!     rayleigh = ...;                   // a dissipation function R(q, q')
//!     friction { x: Cx, y: Cy }         // adds C q'^2 / 2 to R: the force -C q'
//!     forces { X: -k * X }              // further generalized forces (q, q', t, inputs)
//!     disturbances { x, y, v3 -> X }    // channels `v_x`, `v_y`, and one named `v3`
//! }
//! ```
//!
//! Declarations (`params`, `coords`, `inputs`, `disturbances`) may stand anywhere; everything
//! else is read in order. Expressions have `+ -` below `* /` below unary `-` below `^` (right
//! associative, `x^-1` allowed), numbers are exact (`0.35` is 7/20), the functions are `sin`,
//! `cos`, `tan`, `exp`, `ln`, `sqrt`, `atan2(y, x)` and `der(e)`, the time derivative (`der(x)`
//! is the velocity of x, `der(der(x))` its acceleration), and `t` is time. Names cannot be Rust
//! keywords or function names, since they become identifiers in generated code.
//!
//! [`parse_model`] and [`load_model`] read a model; [`ModelBuilder`] puts one together from code,
//! with the same checks; [`parse_expr`] reads a single expression (the inverse of printing one).
//! Every error says what is wrong and, for model text, where: its `Display` is
//! `file:line:col: message` followed by the line and a caret under the offending text.
//!
//! Parsing goes through proc-macro2, which keeps the text of everything it has tokenized in a
//! per-thread table for its spans; a program that parses very many models in one thread can
//! release it with `proc_macro2::extra::invalidate_current_thread_spans()` when it holds no spans.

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
