//! Studies: benchmarks, convergence, comparisons.

pub mod bench;
