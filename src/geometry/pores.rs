//! Pores: gas regions of the melt grid that metal encloses.
//!
//! A cell is *gas* when its metal fraction is below a threshold (default
//! [`DEFAULT_GAS_THRESHOLD`] = 0.5). Gas cells are grouped into 6-connected
//! components (cells that share a face), periodic in x and y (the side faces
//! wrap) and not periodic in z. The standard connected-component labelling
//! by flood fill is used (e.g. Rosenfeld & Pfaltz, "Sequential operations in
//! digital picture processing", J. ACM 13 (1966) 471), written iteratively
//! with an explicit stack so that grids of 10^7 cells and more cannot
//! overflow the call stack.
//!
//! * Every component with a cell in the top plane (`k = nz - 1`) is open
//!   atmosphere: gaps of the powder bed connected to the top are open
//!   porosity, not pores.
//! * Every other component is a pore, including the ones that touch the
//!   bottom plane `k = 0`: the substrate closes the box below, so gas there is
//!   still enclosed ([`Pore::touches_bottom`] flags them).
//!
//! # Gas volume of a component (the shell rule)
//!
//! The threshold splits a resolved interface: the cells just outside a pore
//! (metal fraction in `[threshold, 1)`) still hold some of its gas. A pore's
//! volume is therefore
//!
//! ```text
//! V = h³ Σ_{component cells} (1 - α)  +  h³ Σ_{shell cells} (1 - α)
//! ```
//!
//! where the *shell* holds the non-gas cells with `α < 1` that are
//! 26-adjacent (share a face, an edge or a corner, wrapping in x and y) to a
//! cell of this component and to no cell of any other gas component. A
//! non-gas cell adjacent to two or more components gives its gas to none of
//! them (`PoreReport::shared_gas_volume_m3`), one adjacent to none
//! (sub-resolution gas inside the metal) is reported as
//! `PoreReport::unassigned_gas_volume_m3`. The four parts add up to the
//! whole gas volume of the field, `h³ Σ (1 - α)`. For spherical holes of
//! radius 4, 6 and 9 cells with exact cut-cell fractions every partly metal
//! cell of the hole lies in its shell, so the rule recovers the volume to
//! rounding (1e-15); the component cells alone miss 9.1 %, 6.2 % and 4.3 %.
//! Metal fractions outside `[0, 1]` are clamped when computing gas.
//!
//! Labelling is serial (the result does not depend on the thread count at
//! all); the shell pass runs over z-planes with rayon and is summed in plane
//! order, so the report is bit-identical for any number of threads.

use rayon::prelude::*;
use serde::Serialize;

use crate::geometry::powder::periodic_delta;
use crate::mesh::Grid;

/// Default metal fraction below which a cell counts as gas.
pub const DEFAULT_GAS_THRESHOLD: f64 = 0.5;

/// Why [`find_pores`] could not label a field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoreError {
    /// `alpha` does not hold one value per grid cell.
    #[error("alpha holds {got} values but the grid has {expected} cells")]
    FieldSize {
        /// Cells of the grid.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// The gas threshold is not in `(0, 1]`.
    #[error("gas threshold {0} is not in (0, 1]")]
    Threshold(f64),
    /// The cell size is not positive and finite.
    #[error("cell size {0} m is not positive and finite")]
    CellSize(f64),
    /// A metal fraction is NaN or infinite.
    #[error("alpha[{index}] = {value} is not finite")]
    NonFinite {
        /// Cell index.
        index: usize,
        /// The value found.
        value: f64,
    },
    /// The grid has too many cells for 32-bit component labels.
    #[error("grid of {0} cells is too large for 32-bit component labels")]
    TooLarge(usize),
}

/// One pore: a gas component that does not reach the top of the box.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pore {
    /// Gas volume, m³: `(1 - α) h³` summed over the component's cells and its
    /// shell (see the module documentation).
    pub volume_m3: f64,
    /// Gas volume of the component's own cells only (no shell), m³.
    pub core_volume_m3: f64,
    /// Diameter of the sphere of the same volume, `(6 V / π)^(1/3)`, m.
    pub equivalent_diameter_m: f64,
    /// Gas-volume-weighted centroid, m: coordinates unwrapped along the flood
    /// fill (shell cells: the periodic image nearest the cells' centroid),
    /// averaged, and x, y wrapped back into `[0, L)`.
    pub centroid_m: [f64; 3],
    /// Lower corner of the bounding box of the component's cells, m; x and y
    /// wrapped into `[0, L)`.
    pub bbox_lo_m: [f64; 3],
    /// Upper corner, m: `bbox_lo_m` plus the unwrapped extent, so it exceeds
    /// the box length for a pore that straddles a periodic side.
    pub bbox_hi_m: [f64; 3],
    /// Gas cells in the component.
    pub cells: usize,
    /// Partly metal cells whose gas was added (the shell).
    pub shell_cells: usize,
    /// Smallest cell index of the component ([`Grid::index`] order).
    pub first_cell: usize,
    /// The component reaches the bottom plane `k = 0` (closed by the box floor).
    pub touches_bottom: bool,
    /// The unwrapped extent covers a whole period in x or y: the component
    /// wraps around the box and its centroid and bounding box are only
    /// nominal.
    pub spans_period: bool,
}

/// Everything [`find_pores`] measured. Volumes in m³.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoreReport {
    /// The pores, largest volume first (ties: smaller `first_cell` first).
    pub pores: Vec<Pore>,
    /// Sum of the pore volumes, m³.
    pub total_volume_m3: f64,
    /// Gas volume (cells and shells) of the components open to the top, m³.
    pub open_gas_volume_m3: f64,
    /// Number of components open to the top.
    pub open_components: usize,
    /// Gas in partly metal cells adjacent to two or more components, m³.
    pub shared_gas_volume_m3: f64,
    /// Gas in partly metal cells adjacent to no gas cell, m³.
    pub unassigned_gas_volume_m3: f64,
    /// Whole gas volume of the field, `h³ Σ (1 - α)`, m³.
    pub total_gas_volume_m3: f64,
    /// Cells with `α < threshold`.
    pub gas_cells: usize,
    /// The threshold used.
    pub threshold: f64,
}

const NONE: u32 = u32::MAX;

/// Running sums of one component; positions in cell units, unwrapped.
struct Component {
    first: usize,
    cells: usize,
    shell_cells: usize,
    gas: f64,
    shell_gas: f64,
    moment: [f64; 3],
    lo: [i64; 3],
    hi: [i64; 3],
    bottom: bool,
    top: bool,
}

impl Component {
    fn new(first: usize) -> Component {
        Component {
            first,
            cells: 0,
            shell_cells: 0,
            gas: 0.0,
            shell_gas: 0.0,
            moment: [0.0; 3],
            lo: [i64::MAX; 3],
            hi: [i64::MIN; 3],
            bottom: false,
            top: false,
        }
    }
}

#[inline]
fn gas_of(a: f64) -> f64 {
    1.0 - a.clamp(0.0, 1.0)
}

/// Label the gas of `alpha` (metal fraction per cell of `grid`, [`Grid::index`]
/// order) and measure its pores; a cell is gas when `alpha < threshold`.
/// See the module documentation for the connectivity, the open/closed rule
/// and the volume rule.
///
/// # Errors
///
/// [`PoreError`] when `alpha` has the wrong length or a non-finite value,
/// the threshold is not in `(0, 1]`, the cell size is not positive and
/// finite, or the grid has `u32::MAX` cells or more.
pub fn find_pores(grid: &Grid, alpha: &[f64], threshold: f64) -> Result<PoreReport, PoreError> {
    let n = grid.cells();
    if alpha.len() != n {
        return Err(PoreError::FieldSize { expected: n, got: alpha.len() });
    }
    if !(threshold > 0.0 && threshold <= 1.0) {
        return Err(PoreError::Threshold(threshold));
    }
    let h = grid.cell_size;
    if !(h > 0.0 && h.is_finite()) {
        return Err(PoreError::CellSize(h));
    }
    if n >= NONE as usize {
        return Err(PoreError::TooLarge(n));
    }
    if let Some((index, &value)) = alpha.iter().enumerate().find(|(_, a)| !a.is_finite()) {
        return Err(PoreError::NonFinite { index, value });
    }
    let (labels, mut comps) = label_gas(grid, alpha, threshold);
    let (shared, unassigned) = add_shells(grid, alpha, threshold, &labels, &mut comps);

    let cell_volume = grid.cell_volume();
    let mut pores = Vec::new();
    let mut open = 0.0;
    let mut open_components = 0;
    let mut gas_cells = 0;
    for c in &comps {
        gas_cells += c.cells;
        let volume = (c.gas + c.shell_gas) * cell_volume;
        if c.top {
            open += volume;
            open_components += 1;
        } else {
            pores.push(pore_of(grid, c, volume));
        }
    }
    pores.sort_by(|a, b| b.volume_m3.total_cmp(&a.volume_m3).then(a.first_cell.cmp(&b.first_cell)));
    let total_gas: f64 = alpha.iter().map(|&a| gas_of(a)).sum::<f64>() * cell_volume;
    Ok(PoreReport {
        total_volume_m3: pores.iter().map(|p| p.volume_m3).sum(),
        pores,
        open_gas_volume_m3: open,
        open_components,
        shared_gas_volume_m3: shared * cell_volume,
        unassigned_gas_volume_m3: unassigned * cell_volume,
        total_gas_volume_m3: total_gas,
        gas_cells,
        threshold,
    })
}

/// Iterative flood fill: component label per cell (`NONE` for non-gas) and
/// the components in order of their first cell.
fn label_gas(grid: &Grid, alpha: &[f64], threshold: f64) -> (Vec<u32>, Vec<Component>) {
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    let plane = grid.plane();
    let mut labels = vec![NONE; alpha.len()];
    let mut comps: Vec<Component> = Vec::new();
    // (cell index, unwrapped i, unwrapped j)
    let mut stack: Vec<(u32, i64, i64)> = Vec::new();
    for start in 0..alpha.len() {
        if labels[start] != NONE || alpha[start] >= threshold {
            continue;
        }
        let id = comps.len() as u32;
        let mut c = Component::new(start);
        labels[start] = id;
        stack.push((start as u32, (start % nx) as i64, ((start % plane) / nx) as i64));
        while let Some((idx, ui, uj)) = stack.pop() {
            let idx = idx as usize;
            let k = idx / plane;
            let (i, j) = (idx % nx, (idx % plane) / nx);
            let w = gas_of(alpha[idx]);
            c.cells += 1;
            c.gas += w;
            let u = [ui, uj, k as i64];
            for (d, &ud) in u.iter().enumerate() {
                c.moment[d] += w * (ud as f64 + 0.5);
                c.lo[d] = c.lo[d].min(ud);
                c.hi[d] = c.hi[d].max(ud);
            }
            c.bottom |= k == 0;
            c.top |= k + 1 == nz;
            let base = idx - i;
            let row = idx - i - nx * j;
            let mut visit = |nidx: usize, nui: i64, nuj: i64| {
                if labels[nidx] == NONE && alpha[nidx] < threshold {
                    labels[nidx] = id;
                    stack.push((nidx as u32, nui, nuj));
                }
            };
            visit(base + (i + 1) % nx, ui + 1, uj);
            visit(base + (i + nx - 1) % nx, ui - 1, uj);
            visit(row + nx * ((j + 1) % ny) + i, ui, uj + 1);
            visit(row + nx * ((j + ny - 1) % ny) + i, ui, uj - 1);
            if k + 1 < nz {
                visit(idx + plane, ui, uj);
            }
            if k > 0 {
                visit(idx - plane, ui, uj);
            }
        }
        comps.push(c);
    }
    (labels, comps)
}

/// One z-plane's shell findings.
#[derive(Default)]
struct PlaneShell {
    /// (component, cell index, gas fraction)
    owned: Vec<(u32, usize, f64)>,
    shared: f64,
    unassigned: f64,
}

/// Give the gas of partly metal cells to the one component they touch
/// (26-neighbourhood); returns the shared and unassigned gas (cell units).
fn add_shells(grid: &Grid, alpha: &[f64], threshold: f64, labels: &[u32], comps: &mut [Component]) -> (f64, f64) {
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    let plane = grid.plane();
    if plane == 0 {
        return (0.0, 0.0);
    }
    let per_plane: Vec<PlaneShell> = (0..nz)
        .into_par_iter()
        .map(|k| {
            let mut s = PlaneShell::default();
            for j in 0..ny {
                for i in 0..nx {
                    let idx = grid.index(i, j, k);
                    let a = alpha[idx];
                    if a < threshold || a >= 1.0 {
                        continue;
                    }
                    let mut found = [NONE; 26];
                    let mut count = 0;
                    for dk in -1i64..=1 {
                        let kk = k as i64 + dk;
                        if kk < 0 || kk >= nz as i64 {
                            continue;
                        }
                        for dj in -1i64..=1 {
                            let jj = (j as i64 + dj).rem_euclid(ny as i64) as usize;
                            for di in -1i64..=1 {
                                let ii = (i as i64 + di).rem_euclid(nx as i64) as usize;
                                let l = labels[grid.index(ii, jj, kk as usize)];
                                if l != NONE && !found[..count].contains(&l) {
                                    found[count] = l;
                                    count += 1;
                                }
                            }
                        }
                    }
                    let g = gas_of(a);
                    match count {
                        0 => s.unassigned += g,
                        1 => s.owned.push((found[0], idx, g)),
                        _ => s.shared += g,
                    }
                }
            }
            s
        })
        .collect();

    // The component cells' own centroids pick the periodic image of each shell cell.
    let provisional: Vec<[f64; 3]> = comps.iter().map(|c| c.moment.map(|m| m / c.gas)).collect();
    let period = [nx as f64, ny as f64];
    let (mut shared, mut unassigned) = (0.0, 0.0);
    for s in &per_plane {
        shared += s.shared;
        unassigned += s.unassigned;
        for &(l, idx, g) in &s.owned {
            let c0 = provisional[l as usize];
            let p = [(idx % nx) as f64 + 0.5, ((idx % plane) / nx) as f64 + 0.5, (idx / plane) as f64 + 0.5];
            let c = &mut comps[l as usize];
            c.shell_cells += 1;
            c.shell_gas += g;
            for d in 0..2 {
                c.moment[d] += g * (c0[d] + periodic_delta(p[d] - c0[d], period[d]));
            }
            c.moment[2] += g * p[2];
        }
    }
    (shared, unassigned)
}

fn pore_of(grid: &Grid, c: &Component, volume: f64) -> Pore {
    let h = grid.cell_size;
    let n = [grid.nx as i64, grid.ny as i64, grid.nz as i64];
    let weight = c.gas + c.shell_gas;
    let mut centroid = c.moment.map(|m| m / weight * h);
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for d in 0..3 {
        let base = if d < 2 { c.lo[d].rem_euclid(n[d]) } else { c.lo[d] };
        lo[d] = base as f64 * h;
        hi[d] = (base + c.hi[d] - c.lo[d] + 1) as f64 * h;
        if d < 2 {
            centroid[d] = centroid[d].rem_euclid(n[d] as f64 * h);
        }
    }
    Pore {
        volume_m3: volume,
        core_volume_m3: c.gas * grid.cell_volume(),
        equivalent_diameter_m: (6.0 * volume / std::f64::consts::PI).cbrt(),
        centroid_m: centroid,
        bbox_lo_m: lo,
        bbox_hi_m: hi,
        cells: c.cells,
        shell_cells: c.shell_cells,
        first_cell: c.first,
        touches_bottom: c.bottom,
        spans_period: c.hi[0] - c.lo[0] + 1 >= n[0] || c.hi[1] - c.lo[1] + 1 >= n[1],
    }
}

#[cfg(test)]
mod tests;
