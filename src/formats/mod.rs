//! Pure readers and writers (no processes).

pub mod csv;
pub mod scanpath;
pub mod vtk;
