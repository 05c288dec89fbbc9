//! Interface curvature and normals from height functions of the VOF
//! fraction, for the balanced-force CSF surface tension and the Marangoni
//! tangent projection (2-D `nz = 1` and 3-D grids).
//!
//! # Convention
//! `kappa = -div(n)` with `n = grad alpha / |grad alpha|` pointing **into**
//! the metal (alpha = 1 metal), in 1/m: a metal disc of radius R has
//! `kappa = +1/R`, a metal sphere `+2/R`; a flat interface 0. The normals
//! returned ([`HeightWork::normals`], [`interface_normal_hf`]) are unit
//! vectors pointing **out of** the metal, like
//! [`crate::native::vof::interface_normal`] and the PLIC code (the
//! Marangoni projection does not care about the sign).
//!
//! # Method, per interface cell
//! 1. Heights (Cummins, Francois & Kothe 2005, Comput. Struct. 83:425;
//!    Popinet 2009, J. Comput. Phys. 228:5838, section 3.1): in the axis of
//!    the largest component of Youngs' gradient, the fractions of the
//!    3 columns (2-D) or 3 x 3 columns (3-D) through the cell and its
//!    tangential neighbours are summed between the first full cell below and
//!    the first empty cell above (see [`column`]: 3 cells each way is the
//!    7-cell stencil of Cummins et al.; the walk extends to
//!    [`HeightSettings::reach`] = 5 cells as in Popinet 2009, the
//!    neighbours' walks starting from the row of the centre column's
//!    interface). Every column must go from full to empty in the same
//!    orientation. The curvature is
//!    `-h'' / (1 + h'^2)^(3/2)` (3-D: the mean-curvature form with the mixed
//!    derivative) by central differences; tag [`CurvatureMethod::Height`].
//! 2. The same in the other axes, by decreasing gradient component
//!    ([`CurvatureMethod::HeightOtherDirection`]).
//! 3. The mean of the curvatures of step 1-2 in the 3 x 3 (x 3) block
//!    (neighbour averaging, as Popinet's `curvature.h` in Basilisk does
//!    before fitting; [`CurvatureMethod::NeighbourAverage`]).
//! 4. A least-squares parabola (paraboloid) through the PLIC facet centroids
//!    of the block (Popinet 2009, section 3.3; [`CurvatureMethod::ParabolaFit`]).
//! 5. Otherwise 0 ([`CurvatureMethod::Failed`], finite so the force stays
//!    defined; counted in [`CurvatureStats::failed`]).
//!
//! Interface cells are those with `tol < alpha < 1 - tol`, and saturated
//! cells with a face neighbour saturated the other way (an interface lying
//! on a cell face). Other cells get `f64::NAN`: the CSF face curvature is
//! then [`face_curvature`], the mean of the defined sides.
//!
//! Boundaries: periodic boxes wrap; closed boxes mirror the cells beyond the
//! walls (symmetry: a zero-gradient copy for the first ghost layer), which
//! suits an interface meeting a wall at 90 degrees and is irrelevant when it
//! does not touch the walls (the powder bed: metal substrate on the floor).
//! Height normals of a plane are exact (central differences of linear
//! heights); curvature converges at second order for smooth interfaces
//! (Cummins et al. 2005, section 5). Measured in `tests/height_functions.rs`
//! with exact fractions: disc max |kappa R - 1| = 4.1e-2, 8.5e-3, 2.0e-3 at
//! R/h = 5, 10, 20; sphere max |kappa R / 2 - 1| = 4.9e-2, 2.1e-2, 4.1e-3
//! (at R/h = 5 and 10, 46 % and 3.6 % of the sphere's interface cells fall
//! back, nearly all to neighbour averaging: columns that graze the sphere near the
//! diagonals do not reach a full cell within 5 cells; none at R/h = 20).

mod column;
mod fit;

use super::velocity::Boundary;
use super::VofError;
use crate::mesh::vector::{norm, v3};
use crate::mesh::Grid;
use column::{height_curvature, map_index, youngs_gradient, Ghosted};
use rayon::prelude::*;

/// How a cell's curvature was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub enum CurvatureMethod {
    /// Not an interface cell: curvature NaN, normal zero.
    #[default]
    NotInterface,
    /// Heights in the axis of the largest normal component.
    Height,
    /// Heights in another axis.
    HeightOtherDirection,
    /// Mean of neighbouring height curvatures.
    NeighbourAverage,
    /// Parabola (paraboloid) fit to PLIC centroids.
    ParabolaFit,
    /// Nothing worked; curvature 0.
    Failed,
}

impl CurvatureMethod {
    /// Whether the heights gave this cell's curvature (and its normal).
    pub fn from_heights(&self) -> bool {
        matches!(self, CurvatureMethod::Height | CurvatureMethod::HeightOtherDirection)
    }
}

/// Counts of [`HeightWork::curvature`] by method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CurvatureStats {
    /// Interface cells (all methods).
    pub interface_cells: usize,
    /// Heights in the main axis.
    pub height: usize,
    /// Heights in another axis.
    pub height_other: usize,
    /// Neighbour averages.
    pub neighbour_average: usize,
    /// Centroid fits.
    pub fit: usize,
    /// Cells left at curvature 0.
    pub failed: usize,
    /// Height cells whose columns reached more than 3 cells from the cell's
    /// row (beyond the 7-cell stencil of Cummins et al. 2005).
    pub extended: usize,
}

impl CurvatureStats {
    /// Cells that did not get their curvature from heights (steps 3-5).
    pub fn fallbacks(&self) -> usize {
        self.neighbour_average + self.fit + self.failed
    }
}

/// Tolerances of the height functions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightSettings {
    /// A cell is full when `alpha >= 1 - surface_tol`, empty when
    /// `alpha <= surface_tol`; default 1e-8 (as
    /// [`crate::native::vof::Settings::surface_tol`]).
    pub surface_tol: f64,
    /// Farthest walk along a column from the cell, each way; default 5
    /// (Popinet 2009, section 3.1). At least 1; values above 5 are clamped.
    pub reach: usize,
    /// Weight of the side rows in the 3-D second derivatives (see
    /// [`column`]); default 0.2 (Basilisk `curvature.h`). Ignored in 2-D.
    pub filter: f64,
}

impl Default for HeightSettings {
    fn default() -> HeightSettings {
        HeightSettings { surface_tol: 1e-8, reach: 5, filter: 0.2 }
    }
}

/// The longest walk along a column (Popinet 2009).
const MAX_REACH: usize = 5;

/// The ghost layers kept: the longest walk from a shifted row (see
/// [`column::heights`]); also covers the fit's 3 x 3 block and its Youngs
/// stencils (2 cells).
const GHOST: usize = MAX_REACH + column::MAX_SHIFT;

/// Buffers and per-cell results of the last [`HeightWork::curvature`].
#[derive(Debug, Clone, Default)]
pub struct HeightWork {
    field: Ghosted,
    method: Vec<CurvatureMethod>,
    normal: Vec<[f64; 3]>,
}

/// Whether a cell of the 3 x 3 x 3 block around `(i, j, k)` (3 x 3 in 2-D)
/// is wanted; periodic sides wrap, closed sides end (their mirrored ghosts
/// are cells of the block already).
#[inline]
fn block_wanted(grid: &Grid, boundary: Boundary, wanted: &[bool], i: usize, j: usize, k: usize) -> bool {
    let n = [grid.nx, grid.ny, grid.nz];
    let range = |c: usize, m: usize| -> [Option<usize>; 3] {
        let at = |q: isize| {
            if (0..m as isize).contains(&q) {
                Some(q as usize)
            } else if boundary == Boundary::Periodic && m > 1 {
                Some(map_index(q, m, boundary))
            } else {
                None
            }
        };
        if m == 1 {
            [Some(0), None, None]
        } else {
            [at(c as isize - 1), Some(c), at(c as isize + 1)]
        }
    };
    let (ri, rj, rk) = (range(i, n[0]), range(j, n[1]), range(k, n[2]));
    rk.iter()
        .flatten()
        .any(|&kk| rj.iter().flatten().any(|&jj| ri.iter().flatten().any(|&ii| wanted[ii + n[0] * (jj + n[1] * kk)])))
}

fn check(grid: &Grid, alpha: &[f64], out: usize) -> Result<(), VofError> {
    if grid.nx == 0 || grid.ny == 0 || grid.nz == 0 {
        return Err(VofError::NotTwoD { nx: grid.nx, ny: grid.ny, nz: grid.nz });
    }
    if alpha.len() != grid.cells() {
        return Err(VofError::SizeMismatch { what: "alpha", expected: grid.cells(), got: alpha.len() });
    }
    if out != grid.cells() {
        return Err(VofError::SizeMismatch { what: "curvature", expected: grid.cells(), got: out });
    }
    Ok(())
}

#[inline]
fn is_interface(f: &Ghosted, p: usize, tol: f64) -> bool {
    let a = f.a[p];
    if a > tol && a < 1.0 - tol {
        return true;
    }
    let full = a >= 1.0 - tol;
    (0..f.dim)
        .any(|d| [f.at(p, f.st[d]), f.at(p, -f.st[d])].iter().any(|&b| if full { b <= tol } else { b >= 1.0 - tol }))
}

/// Youngs' unit normal out of the metal, zero where flat.
fn youngs_unit(f: &Ghosted, p: usize) -> [f64; 3] {
    let g = youngs_gradient(f, p);
    let l = norm(g);
    if l > 0.0 {
        (-v3(g) / l).into()
    } else {
        [0.0; 3]
    }
}

/// Steps 1-2 for one cell: (kappa h, normal, method, extended).
fn first_pass(f: &Ghosted, p: usize, s: &HeightSettings, reach: usize) -> (f64, [f64; 3], CurvatureMethod, bool) {
    let tol = s.surface_tol;
    if !is_interface(f, p, tol) {
        return (f64::NAN, [0.0; 3], CurvatureMethod::NotInterface, false);
    }
    let g = youngs_gradient(f, p);
    match height_curvature(f, p, g, reach, tol, s.filter) {
        Some((k, n, main, used)) => {
            let m = if main { CurvatureMethod::Height } else { CurvatureMethod::HeightOtherDirection };
            (k, n, m, used > 3)
        }
        None => (f64::NAN, youngs_unit(f, p), CurvatureMethod::Failed, false),
    }
}

impl HeightWork {
    /// Fresh buffers.
    pub fn new() -> HeightWork {
        HeightWork::default()
    }

    /// Curvature (1/m) of every cell of `alpha` into `kappa` (NaN outside
    /// interface cells; see the module docs for the method and sign), with
    /// the per-cell method in [`HeightWork::methods`] and normals in
    /// [`HeightWork::normals`].
    pub fn curvature(
        &mut self,
        grid: &Grid,
        alpha: &[f64],
        boundary: Boundary,
        settings: &HeightSettings,
        kappa: &mut [f64],
    ) -> Result<CurvatureStats, VofError> {
        self.curvature_where(grid, alpha, boundary, settings, None, kappa)
    }

    /// [`HeightWork::curvature`] in the cells where `wanted` is true (all
    /// cells when `None`): those get the bits the whole-field call gives
    /// them, every other cell NaN and [`CurvatureMethod::NotInterface`].
    /// The heights (steps 1-2) run in the wanted cells and their 26
    /// neighbours, whose results the neighbour average (step 3) reads; the
    /// fallbacks run in the wanted cells only. The counts cover the cells
    /// evaluated.
    pub fn curvature_where(
        &mut self,
        grid: &Grid,
        alpha: &[f64],
        boundary: Boundary,
        settings: &HeightSettings,
        wanted: Option<&[bool]>,
        kappa: &mut [f64],
    ) -> Result<CurvatureStats, VofError> {
        check(grid, alpha, kappa.len())?;
        if let Some(w) = wanted {
            if w.len() != grid.cells() {
                return Err(VofError::SizeMismatch { what: "wanted cells", expected: grid.cells(), got: w.len() });
            }
        }
        let n = grid.cells();
        let inv_h = 1.0 / grid.cell_size;
        let reach = settings.reach.clamp(1, MAX_REACH);
        self.field.fill(grid, alpha, boundary, GHOST);
        self.method.clear();
        self.method.resize(n, CurvatureMethod::NotInterface);
        self.normal.clear();
        self.normal.resize(n, [0.0; 3]);
        let nx = grid.nx;
        let f = &self.field;
        // Pass 1: heights, row by row (rows of x; j, k from the row index).
        let extended: usize = kappa
            .par_chunks_mut(nx)
            .zip(self.method.par_chunks_mut(nx))
            .zip(self.normal.par_chunks_mut(nx))
            .enumerate()
            .map(|(row, ((kr, mr), nr))| {
                let (j, k) = (row % grid.ny, row / grid.ny);
                let mut ext = 0;
                for i in 0..nx {
                    let p = f.pos(i, j, k);
                    // Heights only where a wanted cell's average may read them.
                    if wanted.is_some_and(|w| {
                        is_interface(f, p, settings.surface_tol) && !block_wanted(grid, boundary, w, i, j, k)
                    }) {
                        kr[i] = f64::NAN;
                        continue;
                    }
                    let (kh, nv, m, e) = first_pass(f, p, settings, reach);
                    kr[i] = if m.from_heights() { kh * inv_h } else { f64::NAN };
                    mr[i] = m;
                    nr[i] = nv;
                    ext += e as usize;
                }
                ext
            })
            .sum();
        // Pass 2: fallbacks for the cells left (tagged Failed so far), from
        // pass-1 results only, so the order does not matter.
        let pending: Vec<usize> =
            (0..n).filter(|&c| self.method[c] == CurvatureMethod::Failed && wanted.is_none_or(|w| w[c])).collect();
        let methods = &self.method;
        let kap: &[f64] = kappa;
        let fixes: Vec<(usize, f64, CurvatureMethod)> = pending
            .par_iter()
            .map(|&c| {
                let (i, j, k) = (c % nx, (c / nx) % grid.ny, c / (nx * grid.ny));
                let (mut sum, mut cnt) = (0.0, 0usize);
                let ks: &[isize] = if grid.nz == 1 { &[0] } else { &[-1, 0, 1] };
                for &dk in ks {
                    for dj in -1isize..=1 {
                        for di in -1isize..=1 {
                            let q = map_index(i as isize + di, nx, boundary)
                                + nx * (map_index(j as isize + dj, grid.ny, boundary)
                                    + grid.ny * map_index(k as isize + dk, grid.nz, boundary));
                            if methods[q].from_heights() {
                                sum += kap[q];
                                cnt += 1;
                            }
                        }
                    }
                }
                if cnt > 0 {
                    return (c, sum / cnt as f64, CurvatureMethod::NeighbourAverage);
                }
                match fit::fit_curvature(f, f.pos(i, j, k), settings.surface_tol) {
                    Some(kh) => (c, kh * inv_h, CurvatureMethod::ParabolaFit),
                    None => (c, 0.0, CurvatureMethod::Failed),
                }
            })
            .collect();
        for (c, k, m) in fixes {
            kappa[c] = k;
            self.method[c] = m;
        }
        if let Some(w) = wanted {
            // The neighbours evaluated for the average only: not results.
            kappa.par_iter_mut().zip(self.method.par_iter_mut()).zip(w.par_iter()).for_each(|((k, m), &w)| {
                if !w {
                    *k = f64::NAN;
                    *m = CurvatureMethod::NotInterface;
                }
            });
        }
        let mut stats = CurvatureStats { extended, ..CurvatureStats::default() };
        for m in &self.method {
            match m {
                CurvatureMethod::NotInterface => continue,
                CurvatureMethod::Height => stats.height += 1,
                CurvatureMethod::HeightOtherDirection => stats.height_other += 1,
                CurvatureMethod::NeighbourAverage => stats.neighbour_average += 1,
                CurvatureMethod::ParabolaFit => stats.fit += 1,
                CurvatureMethod::Failed => stats.failed += 1,
            }
            stats.interface_cells += 1;
        }
        Ok(stats)
    }

    /// Per-cell methods of the last [`HeightWork::curvature`].
    pub fn methods(&self) -> &[CurvatureMethod] {
        &self.method
    }

    /// Per-cell unit normals (out of the metal; `[.., .., 0]` in 2-D) of the
    /// last [`HeightWork::curvature`]: from the heights where the method
    /// [`CurvatureMethod::from_heights`], else Youngs'; zero outside
    /// interface cells.
    pub fn normals(&self) -> &[[f64; 3]] {
        &self.normal
    }
}

/// Curvature (1/m) of every cell with default settings and fresh buffers;
/// see [`HeightWork::curvature`] (the one to call in a loop).
pub fn curvature(grid: &Grid, alpha: &[f64], boundary: Boundary, out: &mut [f64]) -> Result<CurvatureStats, VofError> {
    HeightWork::new().curvature(grid, alpha, boundary, &HeightSettings::default(), out)
}

/// The curvature of a cell face for the CSF force: the mean of the two
/// cells' curvatures where both are defined (finite), the defined one if
/// only one is, 0 if neither (no interface there).
#[inline]
pub fn face_curvature(a: f64, b: f64) -> f64 {
    match (a.is_finite(), b.is_finite()) {
        (true, true) => 0.5 * (a + b),
        (true, false) => a,
        (false, true) => b,
        (false, false) => 0.0,
    }
}

/// A normal of one cell from [`interface_normal_hf`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HfNormal {
    /// Unit normal out of the metal (`[.., .., 0]` in 2-D); zero where
    /// alpha is locally flat.
    pub normal: [f64; 3],
    /// Whether it came from consistent heights (else Youngs').
    pub from_heights: bool,
}

/// The height-function normal of cell (i, j, k) (`k = 0` in 2-D), out of
/// the metal, falling back to Youngs' where no axis has consistent heights
/// (default [`HeightSettings`]). Builds a 15-cell-wide patch per call: for
/// whole fields use [`HeightWork::curvature`] and [`HeightWork::normals`].
pub fn interface_normal_hf(
    grid: &Grid,
    alpha: &[f64],
    boundary: Boundary,
    i: usize,
    j: usize,
    k: usize,
) -> Result<HfNormal, VofError> {
    check(grid, alpha, grid.cells())?;
    if i >= grid.nx || j >= grid.ny || k >= grid.nz {
        return Err(VofError::BadSetup(format!(
            "cell ({i}, {j}, {k}) outside the {} x {} x {} grid",
            grid.nx, grid.ny, grid.nz
        )));
    }
    let s = HeightSettings::default();
    let f = Ghosted::patch(grid, alpha, boundary, [i, j, k], GHOST);
    let p = f.pos(0, 0, 0);
    let g = youngs_gradient(&f, p);
    if let Some((_, n, _, _)) = height_curvature(&f, p, g, s.reach, s.surface_tol, s.filter) {
        return Ok(HfNormal { normal: n, from_heights: true });
    }
    Ok(HfNormal { normal: youngs_unit(&f, p), from_heights: false })
}

#[cfg(test)]
mod tests {
    use super::column::{column_height, kappa_from_heights, Ghosted};
    use super::fit::{facet_centroid3, fit_curvature};
    use super::*;

    /// A 1 x n x 1 column (2-D grid) holding `vals` bottom to top.
    fn column_field(vals: &[f64]) -> (Ghosted, Grid) {
        let grid = Grid { nx: 1, ny: vals.len(), nz: 1, cell_size: 1.0 };
        let mut f = Ghosted::default();
        f.fill(&grid, vals, Boundary::Closed, GHOST);
        (f, grid)
    }

    #[test]
    fn column_heights_sum_between_full_and_empty() {
        let (f, _) = column_field(&[1.0, 1.0, 1.0, 0.75, 0.25, 0.0, 0.0, 0.0]);
        let st = f.st[1];
        // From cell 3 (0.75): full at -1, empty at +2: -1.5 + 1 + 0.75 + 0.25 + 0 = 0.5.
        let (h, used) = column_height(&f, f.pos(0, 3, 0), st, 5, 1e-8).unwrap();
        assert!((h - 0.5).abs() < 1e-15 && used == 2, "{h} {used}");
        // The same interface from cell 5 (empty) and cell 1 (full).
        let (h5, _) = column_height(&f, f.pos(0, 5, 0), st, 5, 1e-8).unwrap();
        assert!((h5 + 1.5).abs() < 1e-15, "{h5}");
        let (h1, _) = column_height(&f, f.pos(0, 1, 0), st, 5, 1e-8).unwrap();
        assert!((h1 - 2.5).abs() < 1e-15, "{h1}");
        // The wrong orientation (empty side towards -y): no empty cell there.
        assert!(column_height(&f, f.pos(0, 3, 0), -st, 5, 1e-8).is_none());
        // Not contained within the reach.
        assert!(column_height(&f, f.pos(0, 3, 0), st, 1, 1e-8).is_none());
        // An empty cell between partial ones: inconsistent.
        let (g, _) = column_field(&[1.0, 0.5, 0.0, 0.5, 0.0, 0.0]);
        assert!(column_height(&g, g.pos(0, 3, 0), g.st[1], 5, 1e-8).is_none());
        // Nearly saturated ends count with their values: 2.5 of metal, so the
        // interface is at the centre of cell 2.
        let (e, _) = column_field(&[1.0, 1.0 - 1e-9, 0.5, 1e-9, 0.0, 0.0]);
        let (he, _) = column_height(&e, e.pos(0, 2, 0), e.st[1], 5, 1e-8).unwrap();
        assert!(he.abs() < 1e-15, "{he}");
    }

    #[test]
    fn height_curvature_of_a_parabola() {
        // h = c t^2 at t = -1, 0, 1: kappa h = -2c; the 3-D bowl h = c (x^2 + y^2): -4c.
        let c = 0.05;
        let mut h = [0.0; 9];
        h[3] = c;
        h[5] = c;
        assert!((kappa_from_heights(2, &h, 0.2) + 2.0 * c).abs() < 1e-15);
        for b in 0..3 {
            for a in 0..3 {
                let (x, y) = (a as f64 - 1.0, b as f64 - 1.0);
                h[a + 3 * b] = c * (x * x + y * y);
            }
        }
        let k = kappa_from_heights(3, &h, 0.2);
        assert!((k + 4.0 * c).abs() < 1e-15, "{k}");
    }

    #[test]
    fn facet_centroid_of_axis_planes() {
        let (c, a) = facet_centroid3([0.0, 0.0, 1.0], 0.3).unwrap();
        assert!((c[0] - 0.5).abs() < 1e-12 && (c[1] - 0.5).abs() < 1e-12 && (c[2] - 0.3).abs() < 1e-12, "{c:?}");
        assert!((a - 1.0).abs() < 1e-12);
        // The diagonal plane x + y = 1 (half cell): centroid at the middle.
        let (c, a) = facet_centroid3([0.5, 0.5, 0.0], 0.5).unwrap();
        assert!(c.iter().all(|v| (v - 0.5).abs() < 1e-12), "{c:?}");
        assert!((a - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn centroid_fit_on_a_disc() {
        // The fit alone on a disc of 8 cells (exact fractions): within 10 %
        // (the PLIC centroids carry O(h) error; Popinet 2009, fig. 4).
        let grid = Grid { nx: 24, ny: 24, nz: 1, cell_size: 1.0 };
        let r = 8.0;
        let alpha = crate::native::vof::shapes::Shape::Disc { centre: [12.1, 12.3], radius: r }.fractions(&grid);
        let mut f = Ghosted::default();
        f.fill(&grid, &alpha, Boundary::Closed, GHOST);
        let mut worst = 0.0f64;
        for j in 0..24 {
            for i in 0..24 {
                let a = alpha[i + 24 * j];
                if a > 0.05 && a < 0.95 {
                    let k = fit_curvature(&f, f.pos(i, j, 0), 1e-8).unwrap();
                    worst = worst.max((k * r - 1.0).abs());
                }
            }
        }
        assert!(worst < 0.1, "worst {worst}");
    }

    #[test]
    fn curvature_in_the_wanted_cells_has_the_bits_of_the_whole_field() {
        // A sphere of 5 cells, where nearly half the interface cells fall
        // back to the neighbour average, cut by a mask through its middle:
        // the cells at the mask's edge average neighbours outside it.
        for boundary in [Boundary::Closed, Boundary::Periodic] {
            let grid = Grid { nx: 16, ny: 16, nz: 16, cell_size: 1.0 };
            let alpha =
                crate::native::vof::shapes::Shape::Sphere { centre: [8.1, 7.9, 8.2], radius: 5.0 }.fractions(&grid);
            let settings = HeightSettings::default();
            let mut whole = vec![0.0; grid.cells()];
            let mut all = HeightWork::new();
            all.curvature(&grid, &alpha, boundary, &settings, &mut whole).unwrap();
            let wanted: Vec<bool> = (0..grid.cells()).map(|c| c % 16 < 8 && (c / 16) % 16 != 3).collect();
            let mut part = vec![0.0; grid.cells()];
            let mut work = HeightWork::new();
            work.curvature_where(&grid, &alpha, boundary, &settings, Some(&wanted), &mut part).unwrap();
            let mut edge_averages = 0;
            for c in 0..grid.cells() {
                if wanted[c] {
                    assert_eq!(part[c].to_bits(), whole[c].to_bits(), "cell {c}");
                    assert_eq!(work.methods()[c], all.methods()[c], "cell {c}");
                    let near_edge = c % 16 == 7 || (c / 16) % 16 == 2 || (c / 16) % 16 == 4;
                    edge_averages += (near_edge && work.methods()[c] == CurvatureMethod::NeighbourAverage) as usize;
                } else {
                    assert!(part[c].is_nan() && work.methods()[c] == CurvatureMethod::NotInterface, "cell {c}");
                }
            }
            assert!(edge_averages > 0, "the mask's edge holds no neighbour average ({boundary:?})");
        }
    }
}
