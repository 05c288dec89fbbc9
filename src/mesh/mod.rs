//! The computational mesh: the uniform Cartesian grid and its sub-boxes,
//! the index arithmetic of the staggered (MAC) faces, and the small vector
//! and triangle helpers the stages share. Pure data and index arithmetic:
//! this module imports nothing from the rest of the crate (docs/design.md).

pub mod grid;
pub mod layout;
pub mod triangle;
pub mod vector;

pub use grid::{CellBox, Grid};
pub use layout::{BoxFace, Layout, Side};
