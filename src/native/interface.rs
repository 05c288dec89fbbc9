//! Interface geometry from the metal fraction: |grad alpha| and, per grid
//! column, the cells the laser can heat.

use crate::mesh::Grid;
use rayon::prelude::*;

/// |grad alpha| per cell, 1/m, by central differences (one-sided at the box
/// faces, where alpha has zero gradient). Its integral across a flat
/// interface is 1, so `|grad alpha| S` deposits S per unit interface area.
pub fn surface_density(grid: &Grid, alpha: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; grid.cells()];
    surface_density_into(grid, alpha, &mut out);
    out
}

/// [`surface_density`] into `out` (one value per cell), in parallel by
/// z-plane.
pub fn surface_density_into(grid: &Grid, alpha: &[f64], out: &mut [f64]) {
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    let h = grid.cell_size;
    let diff = |lo: f64, hi: f64, span: f64| (hi - lo) / span;
    let at = |i: usize, j: usize, k: usize| alpha[grid.index(i, j, k)];
    // One-sided at the box faces, zero across a one-cell direction.
    let g = |n: usize, idx: usize, get: &dyn Fn(usize) -> f64| {
        let lo = if idx > 0 { idx - 1 } else { idx };
        let hi = if idx + 1 < n { idx + 1 } else { idx };
        if hi == lo {
            0.0
        } else {
            diff(get(lo), get(hi), (hi - lo) as f64 * h)
        }
    };
    out.par_chunks_mut(nx * ny).enumerate().take(nz).for_each(|(k, plane)| {
        for j in 0..ny {
            for i in 0..nx {
                let gx = g(nx, i, &|ii| at(ii, j, k));
                let gy = g(ny, j, &|jj| at(i, jj, k));
                let gz = g(nz, k, &|kk| at(i, j, kk));
                plane[i + nx * j] = (gx * gx + gy * gy + gz * gz).sqrt();
            }
        }
    });
}

/// For each column (i, j), the cells with |grad alpha| > 0 as
/// (cell index, |grad alpha|), in compressed rows: column `c = i + nx j` owns
/// `entries[start[c]..start[c + 1]]`.
#[derive(Debug, Clone, Default)]
pub struct ColumnSurfaces {
    pub start: Vec<usize>,
    pub entries: Vec<(usize, f64)>,
}

impl ColumnSurfaces {
    pub fn new(grid: &Grid, surface: &[f64]) -> ColumnSurfaces {
        let mut start = Vec::with_capacity(grid.plane() + 1);
        let mut entries = Vec::new();
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                start.push(entries.len());
                for k in 0..grid.nz {
                    let c = grid.index(i, j, k);
                    if surface[c] > 0.0 {
                        entries.push((c, surface[c]));
                    }
                }
            }
        }
        start.push(entries.len());
        ColumnSurfaces { start, entries }
    }

    /// Entries of column (i, j).
    pub fn column(&self, grid: &Grid, i: usize, j: usize) -> &[(usize, f64)] {
        let c = i + grid.nx * j;
        &self.entries[self.start[c]..self.start[c + 1]]
    }
}

/// For each column, the first cell from the top with alpha >= 1/2.
pub fn first_metal_from_top(grid: &Grid, alpha: &[f64]) -> Vec<Option<usize>> {
    let mut out = Vec::with_capacity(grid.plane());
    for j in 0..grid.ny {
        for i in 0..grid.nx {
            out.push((0..grid.nz).rev().map(|k| grid.index(i, j, k)).find(|&c| alpha[c] >= 0.5));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_interface_integrates_to_one() {
        let grid = Grid { nx: 3, ny: 3, nz: 10, cell_size: 1e-6 };
        let alpha: Vec<f64> = (0..grid.cells()).map(|c| if c / grid.plane() < 4 { 1.0 } else { 0.0 }).collect();
        let s = surface_density(&grid, &alpha);
        let column: f64 = (0..grid.nz).map(|k| s[grid.index(1, 1, k)] * grid.cell_size).sum();
        assert!((column - 1.0).abs() < 1e-12);
    }
}
