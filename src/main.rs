//! The `detune` command line.
fn main() {}
