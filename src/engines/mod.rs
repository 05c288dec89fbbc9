pub mod liggghts;
pub mod openfoam;
pub mod runner;
