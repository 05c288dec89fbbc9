pub mod openfoam;
pub mod runner;
