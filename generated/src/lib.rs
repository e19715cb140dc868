//! The generated equations of motion, one module per model file under `model-dsl/models/`.
//!
//! The build script regenerates every module from its model file on each build in which a model
//! file (or the code generator) changed. A readable copy of each module is kept, byte for byte, in
//! `generated/equations/<model>.rs`; the test `committed_copies_are_fresh` refreshes a stale copy
//! and fails, so a change to a model shows up as a diff of its equations.

include!(concat!(env!("OUT_DIR"), "/models.rs"));
