pub mod env;
pub mod isosurface;
pub mod laplacian_bench;
pub mod parallel;
