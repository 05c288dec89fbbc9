//! Studies: benchmarks, convergence, comparisons.

pub mod advect;
pub mod alpha_bench;
pub mod bench;
pub mod compare_deposit;
pub mod compare_melt;
pub mod melt_bench;
