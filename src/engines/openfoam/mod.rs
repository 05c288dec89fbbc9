pub mod env;
pub mod laplacian_bench;
pub mod parallel;
