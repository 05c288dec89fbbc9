//! Melt-pool measurements on a cell-centred temperature field.
//!
//! An isotherm's extent along an axis is found on every grid line along that
//! axis: where T crosses the level between two cell centres the crossing is
//! placed by linear interpolation; where the last cell of a line is still
//! above the level, the extent runs to the box face. Only metal cells
//! (alpha >= 1/2) count.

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
    let h = grid.cell_size;
    let n = [grid.nx, grid.ny, grid.nz];
    let mut min = [f64::INFINITY; 3];
    let mut max = [f64::NEG_INFINITY; 3];
    let hot = |c: usize| alpha[c] >= 0.5 && temperature[c] >= level;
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
