//! Reports: plots and summaries of simulation results.

pub mod plots;
