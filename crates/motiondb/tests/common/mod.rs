//! Helpers shared by the motiondb integration tests and benchmarks.

pub mod retrieval_set;
