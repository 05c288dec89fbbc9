//! Melt-pool measurements on a cell-centred temperature field.
//!
//! An isotherm's extent along an axis is found on every grid line along that
//! axis: where T crosses the level between two cell centres the crossing is
//! placed by linear interpolation; where the last cell of a line is still
//! above the level, the extent runs to the box face. Only metal cells
//! (alpha >= 1/2) count.
//!
//! [`pool_extents`] measures the pool, not everything hot: only the hot
//! metal connected (through faces, edges or corners) to a hot cell under
//! the beam (or under the scan path, for a track), so that droplets thrown
//! out of the pool by the flow and the spatter that lands far from it do
//! not widen or lengthen it.

use crate::mesh::Grid;
use serde::{Deserialize, Serialize};

/// Bounding extents of the region T >= level, m. `None` when empty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Extents {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Extents {
    /// max - min per axis, m.
    pub fn size(&self) -> [f64; 3] {
        [self.max[0] - self.min[0], self.max[1] - self.min[1], self.max[2] - self.min[2]]
    }
}

/// Extents of `{T >= level, alpha >= 1/2}`.
pub fn isotherm_extents(grid: &Grid, temperature: &[f64], alpha: &[f64], level: f64) -> Option<Extents> {
    extents_of(grid, temperature, alpha, level, |c| alpha[c] >= 0.5 && temperature[c] >= level)
}

/// Extents of the part of `{T >= level, alpha >= 1/2}` connected through
/// the 26 neighbours to a hot cell whose centre `(x, y)` `under` accepts
/// (the beam's spot, the scan path); `None` when no such cell is hot.
pub fn pool_extents<F>(grid: &Grid, temperature: &[f64], alpha: &[f64], level: f64, under: F) -> Option<Extents>
where
    F: Fn([f64; 2]) -> bool,
{
    let hot = |c: usize| alpha[c] >= 0.5 && temperature[c] >= level;
    let h = grid.cell_size;
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    let mut member = vec![false; grid.cells()];
    let mut stack: Vec<usize> = (0..grid.cells())
        .filter(|&c| hot(c) && under([((c % nx) as f64 + 0.5) * h, (((c / nx) % ny) as f64 + 0.5) * h]))
        .collect();
    for &c in &stack {
        member[c] = true;
    }
    while let Some(c) = stack.pop() {
        let (i, j, k) = (c % nx, (c / nx) % ny, c / (nx * ny));
        for k2 in k.saturating_sub(1)..(k + 2).min(nz) {
            for j2 in j.saturating_sub(1)..(j + 2).min(ny) {
                for i2 in i.saturating_sub(1)..(i + 2).min(nx) {
                    let q = grid.index(i2, j2, k2);
                    if !member[q] && hot(q) {
                        member[q] = true;
                        stack.push(q);
                    }
                }
            }
        }
    }
    // A face neighbour of a member is a member when hot, so the crossings
    // between members and the rest are those of the isotherm.
    extents_of(grid, temperature, alpha, level, |c| member[c])
}

/// Pool extents under the beam: the hot metal connected to a hot cell
/// within `radius` of `beam` (x, y).
pub fn pool_under_beam(
    grid: &Grid,
    temperature: &[f64],
    alpha: &[f64],
    level: f64,
    beam: [f64; 2],
    radius: f64,
) -> Option<Extents> {
    pool_extents(grid, temperature, alpha, level, |p| {
        (p[0] - beam[0]).powi(2) + (p[1] - beam[1]).powi(2) <= radius * radius
    })
}

/// Track extents: the hot metal connected to a hot cell within `radius`
/// of a segment `(from, to)` of the scan path where the beam was on.
pub fn track_extents(
    grid: &Grid,
    temperature: &[f64],
    alpha: &[f64],
    level: f64,
    segments: &[([f64; 2], [f64; 2])],
    radius: f64,
) -> Option<Extents> {
    pool_extents(grid, temperature, alpha, level, |p| {
        segments.iter().any(|&(a, b)| segment_distance_sq(p, a, b) <= radius * radius)
    })
}

fn segment_distance_sq(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 { (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let q = [a[0] + t * d[0] - p[0], a[1] + t * d[1] - p[1]];
    q[0] * q[0] + q[1] * q[1]
}

/// Extents of the cells `hot` accepts (each a metal cell at or above
/// `level`), crossings placed as the module docs say.
fn extents_of<H>(grid: &Grid, temperature: &[f64], alpha: &[f64], level: f64, hot: H) -> Option<Extents>
where
    H: Fn(usize) -> bool,
{
    let h = grid.cell_size;
    let n = [grid.nx, grid.ny, grid.nz];
    let mut min = [f64::INFINITY; 3];
    let mut max = [f64::NEG_INFINITY; 3];
    let mut any = false;
    for axis in 0..3 {
        let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
        for p in 0..n[a1] {
            for q in 0..n[a2] {
                let cell = |s: usize| {
                    let mut ijk = [0; 3];
                    ijk[axis] = s;
                    ijk[a1] = p;
                    ijk[a2] = q;
                    grid.index(ijk[0], ijk[1], ijk[2])
                };
                for s in 0..n[axis] {
                    let c = cell(s);
                    if !hot(c) {
                        continue;
                    }
                    any = true;
                    let centre = (s as f64 + 0.5) * h;
                    // Lower end of a hot run.
                    let lo = if s == 0 {
                        0.0
                    } else {
                        let b = cell(s - 1);
                        if hot(b) {
                            centre
                        } else if alpha[b] >= 0.5 {
                            let (tb, tc) = (temperature[b], temperature[c]);
                            centre - h * (tc - level) / (tc - tb)
                        } else {
                            centre - 0.5 * h
                        }
                    };
                    let hi = if s + 1 == n[axis] {
                        n[axis] as f64 * h
                    } else {
                        let b = cell(s + 1);
                        if hot(b) {
                            centre
                        } else if alpha[b] >= 0.5 {
                            let (tb, tc) = (temperature[b], temperature[c]);
                            centre + h * (tc - level) / (tc - tb)
                        } else {
                            centre + 0.5 * h
                        }
                    };
                    min[axis] = min[axis].min(lo);
                    max[axis] = max[axis].max(hi);
                }
            }
        }
    }
    any.then_some(Extents { min, max })
}

/// Melt-pool size in the frame of the beam: length along the travel
/// direction, width across it, depth below `surface_z`, m.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PoolSize {
    pub length_m: f64,
    pub width_m: f64,
    pub depth_m: f64,
}

/// Pool size from axis extents; the travel direction picks which horizontal
/// axis is the length (the nearer one; diagonal scans report axis extents).
pub fn pool_size(ext: Option<Extents>, direction: [f64; 2], surface_z: f64) -> PoolSize {
    match ext {
        None => PoolSize::default(),
        Some(e) => {
            let s = e.size();
            let (length, width) = if direction[0].abs() >= direction[1].abs() { (s[0], s[1]) } else { (s[1], s[0]) };
            PoolSize { length_m: length, width_m: width, depth_m: (surface_z - e.min[2]).max(0.0) }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hot box of metal cells `lo..hi` (cell indices) at 2000 K in cold
    /// metal at 300 K.
    fn field(grid: &Grid, boxes: &[([usize; 3], [usize; 3])]) -> Vec<f64> {
        let mut t = vec![300.0; grid.cells()];
        for &(lo, hi) in boxes {
            for k in lo[2]..hi[2] {
                for j in lo[1]..hi[1] {
                    for i in lo[0]..hi[0] {
                        t[grid.index(i, j, k)] = 2000.0;
                    }
                }
            }
        }
        t
    }

    #[test]
    fn a_droplet_away_from_the_pool_does_not_widen_it() {
        let grid = Grid { nx: 30, ny: 20, nz: 10, cell_size: 1e-6 };
        let alpha = vec![1.0; grid.cells()];
        let pool = ([10, 8, 6], [16, 12, 10]);
        let alone = field(&grid, &[pool]);
        // A droplet two cells beside the pool, and one touching its corner.
        let beside = field(&grid, &[pool, ([10, 14, 8], [11, 15, 9])]);
        let corner = field(&grid, &[pool, ([16, 12, 9], [17, 13, 10])]);
        let level = 1600.0;
        let beam = [13e-6, 10e-6];
        let reference = pool_under_beam(&grid, &alone, &alpha, level, beam, 2e-6).expect("pool");
        assert_eq!(Some(reference), isotherm_extents(&grid, &alone, &alpha, level));
        let apart = pool_under_beam(&grid, &beside, &alpha, level, beam, 2e-6).expect("pool");
        assert_eq!(apart, reference, "a detached droplet counted");
        assert!(isotherm_extents(&grid, &beside, &alpha, level).expect("hot").size()[1] > reference.size()[1]);
        let touching = pool_under_beam(&grid, &corner, &alpha, level, beam, 2e-6).expect("pool");
        assert_eq!(
            touching,
            isotherm_extents(&grid, &corner, &alpha, level).expect("hot"),
            "a touching droplet is pool"
        );
        // Nothing hot under the beam: no pool; the track's path finds it.
        assert_eq!(pool_under_beam(&grid, &alone, &alpha, level, [2e-6, 2e-6], 2e-6), None);
        let track = track_extents(&grid, &beside, &alpha, level, &[([2e-6, 10e-6], [12e-6, 10e-6])], 1e-6);
        assert_eq!(track, Some(reference));
    }
}
