//! The `upright` library behind the command line: scenario files, the paper's simulation study
//! (Section 5), its figures, animation and report.
//!
//! The binary (`src/main.rs`) is a thin clap front end over these modules, so that the
//! end-to-end tests and the benchmarks drive the same code the user runs.

pub mod animation;
pub mod figures;
pub mod progress;
pub mod scenario;
pub mod study;
pub mod table;
