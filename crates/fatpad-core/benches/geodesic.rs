//! Benchmark harness (in progress).
fn main() {}
