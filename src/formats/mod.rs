//! Pure readers and writers (no processes).

pub mod csv;
pub mod foam;
pub mod scanpath;
pub mod vtk;
