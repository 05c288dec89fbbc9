//! Geometry: exact metal fractions of simple shapes on the melt grid.

pub mod alpha;
pub mod bed;
pub mod heightfield;
pub mod layer_metrics;
pub mod mesh_distance;
pub mod pool;
pub mod pores;
pub mod powder;
pub mod serde_nan;
pub mod surface;

use crate::mesh::Grid;

/// Metal fraction of a flat substrate filling `0 <= z < thickness` (m): exact
/// cut-cell volumes (the cell that the top plane cuts gets its covered fraction).
pub fn substrate_alpha(grid: &Grid, thickness: f64) -> Vec<f64> {
    let h = grid.cell_size;
    let plane = grid.plane();
    let mut alpha = vec![0.0; grid.cells()];
    for (k, chunk) in alpha.chunks_mut(plane).enumerate() {
        let z_lo = k as f64 * h;
        let f = ((thickness - z_lo) / h).clamp(0.0, 1.0);
        chunk.iter_mut().for_each(|a| *a = f);
    }
    alpha
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substrate_volume_is_exact() {
        let grid = Grid { nx: 4, ny: 3, nz: 10, cell_size: 1e-6 };
        let alpha = substrate_alpha(&grid, 3.25e-6);
        let metal: f64 = alpha.iter().sum::<f64>() * grid.cell_volume();
        let exact = 4e-6 * 3e-6 * 3.25e-6;
        assert!((metal - exact).abs() < 1e-12 * exact);
    }
}
