//! The uniform Cartesian grid of cubic cells shared by every native stage
//! (and by the OpenFOAM blockMesh, cell for cell).

use serde::{Deserialize, Serialize};

/// A box of `nx * ny * nz` cubes of edge `cell_size`, lower corner at the origin.
/// Cell (i, j, k) has index `i + nx * (j + ny * k)`: x fastest, z slowest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    pub nx: usize,
    pub ny: usize,
    pub nz: usize,
    /// Cube edge, m.
    pub cell_size: f64,
}

impl Grid {
    /// The grid that covers `size` (m) with cubes of `cell_size` (m); each
    /// count is rounded to the nearest integer (at least 1).
    pub fn covering(size: [f64; 3], cell_size: f64) -> Grid {
        let n = |l: f64| ((l / cell_size).round() as usize).max(1);
        Grid { nx: n(size[0]), ny: n(size[1]), nz: n(size[2]), cell_size }
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.nx * self.ny * self.nz
    }

    /// Linear index of cell (i, j, k).
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.nx * (j + self.ny * k)
    }

    /// Centre of cell (i, j, k), m.
    #[inline]
    pub fn centre(&self, i: usize, j: usize, k: usize) -> [f64; 3] {
        let h = self.cell_size;
        [(i as f64 + 0.5) * h, (j as f64 + 0.5) * h, (k as f64 + 0.5) * h]
    }

    /// Cell volume, m3.
    pub fn cell_volume(&self) -> f64 {
        self.cell_size.powi(3)
    }

    /// Box edge lengths actually covered, m.
    pub fn extent(&self) -> [f64; 3] {
        let h = self.cell_size;
        [self.nx as f64 * h, self.ny as f64 * h, self.nz as f64 * h]
    }

    /// Cells in one z-plane.
    pub fn plane(&self) -> usize {
        self.nx * self.ny
    }
}
