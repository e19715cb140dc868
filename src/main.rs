//! The `upright` command line.
fn main() {}
