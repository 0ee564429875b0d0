//! BVH reading benchmark (placeholder until the criterion benches land).

fn main() {}
