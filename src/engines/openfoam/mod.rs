pub mod laplacian_bench;
