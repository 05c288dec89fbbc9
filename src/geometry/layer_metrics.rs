//! Per-layer metrics of the solidified surface and the melt: height map,
//! areal roughness, track width / height / melt depth, melted fraction of
//! each powder particle, relative density of the consolidated layer.
//!
//! Conventions shared by everything here: fields are one value per cell of
//! a [`Grid`] in [`Grid::index`] order; maps over the x-y plane are one value
//! per column, index `i + nx * j`, the column's centre at
//! `((i + 0.5) h, (j + 0.5) h)`; x and y are periodic, z is up. A field of
//! the wrong length is a programming error and panics (like
//! [`crate::geometry::alpha::add_spheres`]); data problems (an empty region,
//! a particle outside the box) give NaN or are counted, never a panic.
//!
//! The functions that scan the whole grid run over columns or particles
//! with rayon; each value is computed by one thread and sums are taken in a
//! fixed order, so every result is bit-identical for any thread count.

mod particles;
mod tracks;

pub use particles::{particle_melt_fractions, summarize_particles, ParticleMeltSummary};
pub use tracks::{track_metrics, Track, TrackMetrics, STATION_STEP_CELLS, TRACK_ISO, WIDTH_STEP_CELLS};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::mesh::Grid;

/// A rectangle of the x-y plane, m: a column belongs to it when its centre
/// `(x, y)` satisfies `lo[0] <= x < hi[0]` and `lo[1] <= y < hi[1]`
/// (coordinates as given, no periodic wrap).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    /// Lower corner (x, y), m.
    pub lo: [f64; 2],
    /// Upper corner (x, y), m.
    pub hi: [f64; 2],
}

impl Rect {
    /// The column mask of this rectangle on `grid` (`nx * ny` values).
    pub fn mask(&self, grid: &Grid) -> Vec<bool> {
        let h = grid.cell_size;
        let mut m = Vec::with_capacity(grid.plane());
        for j in 0..grid.ny {
            let y = (j as f64 + 0.5) * h;
            for i in 0..grid.nx {
                let x = (i as f64 + 0.5) * h;
                m.push(self.lo[0] <= x && x < self.hi[0] && self.lo[1] <= y && y < self.hi[1]);
            }
        }
        m
    }
}

/// Height of the metal surface per column.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeightMap {
    /// Columns along x.
    pub nx: usize,
    /// Columns along y.
    pub ny: usize,
    /// Column pitch (the grid's cell size), m.
    pub cell_size: f64,
    /// Surface height per column (index `i + nx * j`), m above `z = 0`.
    pub heights: Vec<f64>,
    /// The topmost metal cell of each column (its `k`): the cell at or just
    /// below the surface crossing; `None` when no cell of the column reaches
    /// the iso value.
    pub top_cell: Vec<Option<usize>>,
}

impl HeightMap {
    /// Height of column (i, j), m.
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.heights[i + self.nx * j]
    }

    /// The height at (x, y) (m), bilinear between the column centres,
    /// periodic in x and y; m.
    pub fn sample(&self, x: f64, y: f64) -> f64 {
        sample_periodic(&self.heights, self.nx, self.ny, self.cell_size, x, y)
    }
}

/// Bilinear interpolation (periodic in x and y) of a column map `values`
/// (`nx * ny`, index `i + nx * j`, pitch `h` m) at (x, y) m. NaN on an empty map.
pub(crate) fn sample_periodic(values: &[f64], nx: usize, ny: usize, h: f64, x: f64, y: f64) -> f64 {
    if nx == 0 || ny == 0 || values.len() < nx * ny {
        return f64::NAN;
    }
    let fx = x / h - 0.5;
    let fy = y / h - 0.5;
    let (i0, j0) = (fx.floor(), fy.floor());
    let (tx, ty) = (fx - i0, fy - j0);
    let wrap = |v: f64, n: usize| (v as i64).rem_euclid(n as i64) as usize;
    let (ia, ib) = (wrap(i0, nx), wrap(i0 + 1.0, nx));
    let (ja, jb) = (wrap(j0, ny), wrap(j0 + 1.0, ny));
    let v = |i: usize, j: usize| values[i + nx * j];
    (1.0 - ty) * ((1.0 - tx) * v(ia, ja) + tx * v(ib, ja)) + ty * ((1.0 - tx) * v(ia, jb) + tx * v(ib, jb))
}

/// The topmost `iso` crossing of column (i, j): (height m, topmost metal cell).
fn column_surface(grid: &Grid, alpha: &[f64], iso: f64, i: usize, j: usize) -> (f64, Option<usize>) {
    let (nz, h) = (grid.nz, grid.cell_size);
    if nz == 0 {
        return (0.0, None);
    }
    let a = |k: usize| alpha[grid.index(i, j, k)].clamp(0.0, 1.0);
    if a(nz - 1) >= iso {
        return (nz as f64 * h, Some(nz - 1));
    }
    // Every cell above k is below iso here.
    for k in (0..nz - 1).rev() {
        let (lo, up) = (a(k), a(k + 1));
        if lo >= iso {
            return ((k as f64 + 0.5) * h + h * (lo - iso) / (lo - up), Some(k));
        }
    }
    (0.0, None)
}

/// The surface height of each column: scanning down from the top, the
/// first cell `k` with `alpha[k] >= iso` whose upper neighbour has
/// `alpha[k+1] < iso`; the crossing is interpolated linearly between the
/// two cell centres, `z = z_k + h (alpha_k - iso) / (alpha_k - alpha_{k+1})`
/// (m). This is where a marching-tetrahedra iso-surface through the cell
/// centres first meets the vertical line through the column centre.
///
/// * A column whose top cell reaches `iso` gets the top of the box, `nz h`.
/// * A column with no cell reaching `iso` (no metal) gets the bottom, 0.0,
///   and `top_cell = None` (never NaN, so sums over the map stay finite).
/// * Metal fractions are clamped into `[0, 1]`; floating particles or
///   spatter above the bed count as the surface (the *topmost* crossing).
///
/// Accuracy on a flat cut-cell surface at `z = (m + f) h`: exact when the
/// plane lies on a cell face (`f = 0`) or a cell centre (`f = 1/2`), and
/// biased by up to ±0.086 h in between (linear interpolation of a step
/// profile); [`column_metal_height`] is exact there but sees no overhangs.
///
/// # Panics
///
/// When `alpha.len() != grid.cells()`.
pub fn height_map(grid: &Grid, alpha: &[f64], iso: f64) -> HeightMap {
    assert_eq!(alpha.len(), grid.cells(), "height_map: one alpha value per cell");
    let nx = grid.nx;
    let cols: Vec<(f64, Option<usize>)> =
        (0..grid.plane()).into_par_iter().map(|c| column_surface(grid, alpha, iso, c % nx, c / nx)).collect();
    HeightMap {
        nx,
        ny: grid.ny,
        cell_size: grid.cell_size,
        heights: cols.iter().map(|c| c.0).collect(),
        top_cell: cols.iter().map(|c| c.1).collect(),
    }
}

/// The metal height of each column, `h Σ_k alpha_k` (m; alpha clamped into
/// `[0, 1]`): the exact height of a flat cut-cell surface at any level, but
/// pores lower it and overhangs are folded down. `top_cell` is that of
/// [`height_map`] with `iso = 0.5`.
///
/// # Panics
///
/// When `alpha.len() != grid.cells()`.
pub fn column_metal_height(grid: &Grid, alpha: &[f64]) -> HeightMap {
    let mut map = height_map(grid, alpha, 0.5);
    let (plane, h) = (grid.plane(), grid.cell_size);
    map.heights = (0..plane)
        .into_par_iter()
        .map(|c| (0..grid.nz).map(|k| alpha[c + plane * k].clamp(0.0, 1.0)).sum::<f64>() * h)
        .collect();
    map
}

/// Areal roughness of a height map over a set of columns, with the
/// parameter names of ISO 25178-2:2012 ("Geometrical product specifications
/// (GPS) — Surface texture: Areal — Part 2: Terms, definitions and surface
/// texture parameters"), evaluated on the column samples without filtering
/// (the S-F surface is the height map itself; the reference plane is the
/// mean height, not a least-squares plane). Heights in m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Roughness {
    /// Mean height of the columns, m.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub mean_height_m: f64,
    /// Sa, arithmetical mean height: mean of `|z - mean|`, m.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub sa_m: f64,
    /// Sq, root mean square height, m.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub sq_m: f64,
    /// Sz, maximum height: `Sp + Sv` (peak to valley), m.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub sz_m: f64,
    /// Sp, maximum peak height: `max(z) - mean`, m.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub sp_m: f64,
    /// Sv, maximum pit depth: `mean - min(z)` (positive), m.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub sv_m: f64,
    /// Columns used (finite heights in the region).
    pub columns: usize,
}

/// Roughness of the finite values of `heights`; NaN everywhere (and
/// `columns = 0`) when there are none.
fn roughness_of(heights: impl Iterator<Item = f64> + Clone) -> Roughness {
    let mut n = 0usize;
    let mut sum = 0.0;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for z in heights.clone().filter(|z| z.is_finite()) {
        n += 1;
        sum += z;
        lo = lo.min(z);
        hi = hi.max(z);
    }
    if n == 0 {
        let nan = f64::NAN;
        return Roughness { mean_height_m: nan, sa_m: nan, sq_m: nan, sz_m: nan, sp_m: nan, sv_m: nan, columns: 0 };
    }
    let mean = sum / n as f64;
    let (mut abs, mut sq) = (0.0, 0.0);
    for z in heights.filter(|z| z.is_finite()) {
        abs += (z - mean).abs();
        sq += (z - mean) * (z - mean);
    }
    Roughness {
        mean_height_m: mean,
        sa_m: abs / n as f64,
        sq_m: (sq / n as f64).sqrt(),
        sz_m: hi - lo,
        sp_m: hi - mean,
        sv_m: mean - lo,
        columns: n,
    }
}

/// [`Roughness`] of the whole map.
pub fn roughness(map: &HeightMap) -> Roughness {
    roughness_of(map.heights.iter().copied())
}

/// [`Roughness`] of the columns where `mask` is true (`nx * ny` values,
/// index `i + nx * j`). Non-finite heights are left out; no column gives NaN
/// parameters and `columns = 0`.
///
/// # Panics
///
/// When `mask.len() != map.heights.len()`.
pub fn roughness_masked(map: &HeightMap, mask: &[bool]) -> Roughness {
    assert_eq!(mask.len(), map.heights.len(), "roughness_masked: one mask value per column");
    roughness_of(map.heights.iter().zip(mask).filter(|(_, &m)| m).map(|(z, _)| *z))
}

/// [`Roughness`] of the columns inside `rect` (see [`Rect`]).
pub fn roughness_in(map: &HeightMap, rect: &Rect) -> Roughness {
    let grid = Grid { nx: map.nx, ny: map.ny, nz: 1, cell_size: map.cell_size };
    roughness_masked(map, &rect.mask(&grid))
}

/// Metal volume / total volume of the columns in `mask` between the
/// heights `z0` and `z1(column)` (m), exact in z for the cells the two
/// planes cut, which count with the fraction of their height inside the
/// slab (alpha assumed uniform within a cell, clamped into [0, 1]).
fn density_between(grid: &Grid, alpha: &[f64], mask: &[bool], z0: f64, z1: impl Fn(usize) -> f64) -> f64 {
    assert_eq!(alpha.len(), grid.cells(), "relative_density: one alpha value per cell");
    assert_eq!(mask.len(), grid.plane(), "relative_density: one mask value per column");
    let (h, plane, nz) = (grid.cell_size, grid.plane(), grid.nz);
    let (mut metal, mut total) = (0.0, 0.0);
    for (c, _) in mask.iter().enumerate().filter(|(_, &m)| m) {
        let top = z1(c);
        let usable = top > z0 && h > 0.0;
        if !usable {
            continue;
        }
        let k0 = ((z0 / h).floor().max(0.0) as usize).min(nz);
        let k1 = ((top / h).ceil().max(0.0) as usize).min(nz);
        for k in k0..k1 {
            let w = (((k + 1) as f64 * h).min(top) - (k as f64 * h).max(z0)).max(0.0);
            metal += w * alpha[c + plane * k].clamp(0.0, 1.0);
            total += w;
        }
    }
    if total > 0.0 {
        metal / total
    } else {
        f64::NAN
    }
}

/// Relative density of a consolidated layer: the metal volume divided by
/// the total volume of the box `region × [z0, z1]` (m), counting the cells
/// cut by the planes `z0`, `z1` with the fraction of their height inside
/// (alpha taken as uniform within a cell) and the columns by their centres
/// (see [`Rect`]). Typically `z0` is the previous layer's mean surface
/// height and `z1` the new one. The parts of the slab outside `[0, nz h]`
/// count nowhere. NaN when the slab holds no volume (`z1 <= z0`, empty region).
///
/// # Panics
///
/// When `alpha.len() != grid.cells()`.
pub fn relative_density(grid: &Grid, alpha: &[f64], region: &Rect, z0: f64, z1: f64) -> f64 {
    density_between(grid, alpha, &region.mask(grid), z0, |_| z1)
}

/// [`relative_density`] over the columns where `mask` is true (`nx * ny`
/// values, index `i + nx * j`).
///
/// # Panics
///
/// When `alpha.len() != grid.cells()` or `mask.len() != nx * ny`.
pub fn relative_density_masked(grid: &Grid, alpha: &[f64], mask: &[bool], z0: f64, z1: f64) -> f64 {
    density_between(grid, alpha, mask, z0, |_| z1)
}

/// [`relative_density_masked`] with the upper bound of each column at its
/// local surface height, `surface.heights[column]` (m), instead of one plane;
/// columns whose surface lies at or below `z0` count nowhere.
///
/// # Panics
///
/// As [`relative_density_masked`], and when `surface` is not a map of this grid's columns.
pub fn relative_density_to_surface(grid: &Grid, alpha: &[f64], mask: &[bool], z0: f64, surface: &HeightMap) -> f64 {
    assert_eq!(surface.heights.len(), grid.plane(), "relative_density_to_surface: one height per column");
    density_between(grid, alpha, mask, z0, |c| surface.heights[c])
}

#[cfg(test)]
mod tests;
