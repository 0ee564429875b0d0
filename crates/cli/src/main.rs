//! The `vbhas` binary.
fn main() {}
