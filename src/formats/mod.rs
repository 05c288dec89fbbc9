//! Pure readers and writers (no processes).

pub mod csv;
pub mod foam;
pub mod liggghts;
pub mod scanpath;
pub mod stl;
pub mod vti;
pub mod vtk;
pub mod vtk_particles;
