//! The active region of the melt flow ("model only what a scene
//! requires"): the momentum, interface and enthalpy-advection equations are
//! solved only in a box of whole cells around the metal that is molten,
//! grown by a margin and reaching up to the open top; the rest of the
//! domain is solid or still gas and only conducts heat. Metal that was
//! molten recently stays in the box behind the pool for one to two margins
//! of travel (the box is rebuilt only when the pool leaves it), which is
//! where the Darcy term stops what still moves within a few steps (its
//! decay time is rho / D).
//!
//! Moving metal is not a criterion of its own: partly filled cells on the
//! cold powder surface carry the gas's velocity, so "metal that moves"
//! would grow the box with the gas the pool drags along, step after step,
//! up to the whole domain.
//!
//! The box's inner sides are no-slip walls. That is exact where the metal
//! there is solid (the Darcy term holds it still anyway) and an
//! approximation for the gas the melt pool drags along, which the margin
//! keeps small; `slmsim bench melt --active-region` and the tests measure
//! the difference against the whole-domain solve.
//!
//! The box is re-chosen at every stage step and rebuilt only when the
//! needed cells leave it or it is more than 1.5 times the size it needs
//! (the pool shrank or moved to the next track), with slack
//! of one more margin so that a moving pool rebuilds it once per `margin`
//! cells of travel.

use crate::mesh::{CellBox, Grid};
use rayon::prelude::*;

/// How the active region is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveRegion {
    /// Cells between the molten metal and the region's walls.
    pub margin_cells: usize,
}

impl Default for ActiveRegion {
    fn default() -> Self {
        ActiveRegion { margin_cells: 6 }
    }
}

/// What the flow needs now.
pub struct Needs<'a> {
    /// The whole domain.
    pub grid: &'a Grid,
    /// Metal fraction per cell (whole domain).
    pub alpha: &'a [f64],
    /// Temperature per cell (whole domain), K.
    pub temperature: &'a [f64],
    /// Temperature at which metal starts to melt, K.
    pub solidus: f64,
    /// Metal fraction below which a cell holds no metal.
    pub metal_tolerance: f64,
}

/// The smallest box holding every metal cell that is molten (T at or
/// above the solidus); `None` when there is none.
pub fn needed_box(n: &Needs<'_>) -> Option<CellBox> {
    let g = n.grid;
    let plane = g.plane();
    let tol = n.metal_tolerance;
    // Bounds per z-plane, in parallel: [lo x, lo y, hi x, hi y] (hi exclusive).
    (0..g.nz)
        .into_par_iter()
        .filter_map(|k| {
            let mut b: Option<[usize; 4]> = None;
            for j in 0..g.ny {
                let row = k * plane + j * g.nx;
                for i in 0..g.nx {
                    let c = row + i;
                    if n.alpha[c] > tol && n.temperature[c] >= n.solidus {
                        let e = b.get_or_insert([i, j, i + 1, j + 1]);
                        e[0] = e[0].min(i);
                        e[1] = e[1].min(j);
                        e[2] = e[2].max(i + 1);
                        e[3] = e[3].max(j + 1);
                    }
                }
            }
            b.map(|b| CellBox { lo: [b[0], b[1], k], n: [b[2] - b[0], b[3] - b[1], 1] })
        })
        .reduce_with(union)
}

/// The smallest box holding both.
pub fn union(a: CellBox, b: CellBox) -> CellBox {
    let (ah, bh) = (a.hi(), b.hi());
    let lo: [usize; 3] = std::array::from_fn(|d| a.lo[d].min(b.lo[d]));
    CellBox { lo, n: std::array::from_fn(|d| ah[d].max(bh[d]) - lo[d]) }
}

/// `b` grown by `margin` cells (x, y and down; 2-D grids by x and y) and
/// stretched up to the top of `grid`, where the domain is open.
pub fn padded(b: CellBox, margin: usize, grid: &Grid) -> CellBox {
    let three_d = grid.nz > 1;
    let mut p = b.grown([margin, margin, if three_d { margin } else { 0 }], grid);
    if three_d {
        p.n[2] = grid.nz - p.lo[2];
    }
    p
}

/// The region to use next, given the current one; `None` keeps the
/// current region, `Some(None)` drops the flow (nothing molten),
/// `Some(Some(b))` rebuilds on `b`.
pub fn next_region(
    current: Option<CellBox>,
    needed: Option<CellBox>,
    a: &ActiveRegion,
    grid: &Grid,
) -> Option<Option<CellBox>> {
    let Some(needed) = needed else {
        return current.is_some().then_some(None);
    };
    let required = padded(needed, a.margin_cells, grid);
    let target = padded(needed, 2 * a.margin_cells, grid);
    match current {
        Some(c) if c.contains(&required) && 2 * c.cells() <= 3 * target.cells() => None,
        _ => Some(Some(target)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_region_is_rebuilt_when_the_pool_leaves_it_and_dropped_when_all_is_still() {
        let g = Grid { nx: 100, ny: 40, nz: 30, cell_size: 1e-6 };
        let a = ActiveRegion { margin_cells: 4 };
        let pool = CellBox { lo: [20, 15, 18], n: [10, 10, 6] };
        let first = next_region(None, Some(pool), &a, &g).expect("built").expect("a box");
        assert_eq!(first, CellBox { lo: [12, 7, 10], n: [26, 26, 20] });
        // Two cells of travel: still inside the padding.
        let moved = CellBox { lo: [22, 15, 18], ..pool };
        assert_eq!(next_region(Some(first), Some(moved), &a, &g), None);
        // Five cells: the front leaves the required padding.
        let far = CellBox { lo: [25, 15, 18], ..pool };
        assert_eq!(next_region(Some(first), Some(far), &a, &g), Some(Some(padded(far, 8, &g))));
        assert_eq!(next_region(Some(first), None, &a, &g), Some(None));
        assert_eq!(next_region(None, None, &a, &g), None);
    }

    #[test]
    fn the_needed_box_holds_the_molten_metal_only() {
        let g = Grid { nx: 8, ny: 6, nz: 5, cell_size: 1e-6 };
        let mut alpha = vec![0.0; g.cells()];
        let mut t = vec![300.0; g.cells()];
        for k in 0..3 {
            for j in 0..g.ny {
                for i in 0..g.nx {
                    alpha[g.index(i, j, k)] = 1.0;
                }
            }
        }
        let needs = |t: &[f64]| {
            needed_box(&Needs { grid: &g, alpha: &alpha, temperature: t, solidus: 1600.0, metal_tolerance: 1e-8 })
        };
        assert_eq!(needs(&t), None);
        t[g.index(2, 3, 2)] = 2000.0;
        t[g.index(5, 1, 0)] = 1600.0;
        // A hot gas cell does not count.
        t[g.index(6, 1, 4)] = 3000.0;
        assert_eq!(needs(&t), Some(CellBox { lo: [2, 1, 0], n: [4, 3, 3] }));
    }
}
