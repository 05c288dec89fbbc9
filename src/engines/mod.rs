pub mod openfoam;
