//! BVH reading benchmark: a placeholder, so that `cargo bench` and clippy
//! over all targets build until the criterion benchmark is written.

fn main() {}
