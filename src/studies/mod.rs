//! Studies: benchmarks, convergence, comparisons.

pub mod advect;
pub mod bench;
