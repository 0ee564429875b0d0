//! BVH reading benchmark (not written yet: an empty harness so `cargo bench` builds).

fn main() {}
