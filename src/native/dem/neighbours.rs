//! Binned (linked-cell) Verlet half neighbour list with a skin, periodic in x
//! and y, and the carry-over of contact histories across rebuilds.

use super::contact::History;
use crate::mesh::vector::dot;
use rayon::prelude::*;

/// One candidate pair i < j (index order) of the half list.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct PairSlot {
    pub i: u32,
    pub j: u32,
    pub hist: History,
    pub touch: bool,
}

/// The half list in CSR form by i (rows sorted by j), with the transposed
/// index (slots by j) for the ordered per-particle reduction.
#[derive(Debug, Default)]
pub(crate) struct PairList {
    pub slots: Vec<PairSlot>,
    /// `row[i]..row[i+1]`: the slots whose first particle is i.
    pub row: Vec<u32>,
    /// `jrow[j]..jrow[j+1]` index `jslots`: the slots whose second particle is j, ascending.
    pub jrow: Vec<u32>,
    pub jslots: Vec<u32>,
}

/// Minimum-image separation a - b in a box periodic in x and y.
#[inline]
pub(crate) fn min_image(a: [f64; 3], b: [f64; 3], lx: f64, ly: f64) -> [f64; 3] {
    let mut dx = a[0] - b[0];
    let mut dy = a[1] - b[1];
    if dx > 0.5 * lx {
        dx -= lx;
    } else if dx < -0.5 * lx {
        dx += lx;
    }
    if dy > 0.5 * ly {
        dy -= ly;
    } else if dy < -0.5 * ly {
        dy += ly;
    }
    [dx, dy, a[2] - b[2]]
}

/// Rebuild the half list for positions `x` (wrapped into [0,lx)x[0,ly)),
/// radii `r`, pairs closer than `r_i + r_j + skin`; histories of pairs that
/// are in both the old and the new list are kept.
pub(crate) fn rebuild(old: &PairList, x: &[[f64; 3]], r: &[f64], lx: f64, ly: f64, skin: f64) -> PairList {
    let n = x.len();
    if n == 0 {
        return PairList { row: vec![0], jrow: vec![0], ..Default::default() };
    }
    let bins = Bins::new(x, r, lx, ly, skin);
    let rows: Vec<Vec<u32>> =
        (0..n).into_par_iter().with_min_len(64).map(|i| bins.neighbours(i, x, r, lx, ly, skin)).collect();
    let (row, slots) = merge_histories(old, &rows);
    let (jrow, jslots) = transpose(&slots, n);
    PairList { slots, row, jrow, jslots }
}

/// Particles sorted into cells of at least the cut-off width (linked
/// cells, periodic in x and y; z layers above the lowest particle).
struct Bins {
    ncx: usize,
    ncy: usize,
    ncz: usize,
    wx: f64,
    wy: f64,
    zmin: f64,
    cut: f64,
    /// `members[start[c]..start[c + 1]]` are the particles of cell `c`.
    start: Vec<u32>,
    members: Vec<u32>,
}

impl Bins {
    fn new(x: &[[f64; 3]], r: &[f64], lx: f64, ly: f64, skin: f64) -> Bins {
        let n = x.len();
        let rmax = r.iter().copied().fold(0.0, f64::max);
        let cut = 2.0 * rmax + skin;
        let ncx = ((lx / cut).floor() as usize).clamp(1, 1 << 12);
        let ncy = ((ly / cut).floor() as usize).clamp(1, 1 << 12);
        let (wx, wy) = (lx / ncx as f64, ly / ncy as f64);
        let zmin = x.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
        let zmax = x.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max);
        // Cells beyond the cap are merged into the last layer (a monotone clamp
        // keeps neighbouring cells neighbours, so this costs time, not correctness).
        let cap = (4 * n / (ncx * ncy)).max(1) + 2;
        let ncz = ((((zmax - zmin) / cut).floor() as usize) + 1).clamp(1, cap);
        let mut bins = Bins { ncx, ncy, ncz, wx, wy, zmin, cut, start: Vec::new(), members: Vec::new() };
        // counting sort of particles into cells
        let ncell = ncx * ncy * ncz;
        let cells: Vec<usize> = x
            .iter()
            .map(|&p| {
                let (a, b, c) = bins.cell_of(p);
                bins.idx(a, b, c)
            })
            .collect();
        let mut start = vec![0u32; ncell + 1];
        for &c in &cells {
            start[c + 1] += 1;
        }
        for k in 0..ncell {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut members = vec![0u32; n];
        for (p, &c) in cells.iter().enumerate() {
            members[fill[c] as usize] = p as u32;
            fill[c] += 1;
        }
        bins.start = start;
        bins.members = members;
        bins
    }

    fn cell_of(&self, p: [f64; 3]) -> (usize, usize, usize) {
        let cx = ((p[0] / self.wx).floor().max(0.0) as usize).min(self.ncx - 1);
        let cy = ((p[1] / self.wy).floor().max(0.0) as usize).min(self.ncy - 1);
        let cz = (((p[2] - self.zmin) / self.cut).floor().max(0.0) as usize).min(self.ncz - 1);
        (cx, cy, cz)
    }

    fn idx(&self, cx: usize, cy: usize, cz: usize) -> usize {
        (cz * self.ncy + cy) * self.ncx + cx
    }

    /// The particles `j > i` within `r_i + r_j + skin` of particle `i`,
    /// ascending.
    fn neighbours(&self, i: usize, x: &[[f64; 3]], r: &[f64], lx: f64, ly: f64, skin: f64) -> Vec<u32> {
        let (ncy, ncz, ncx) = (self.ncy, self.ncz, self.ncx);
        let (cx, cy, cz) = self.cell_of(x[i]);
        let mut nb: [usize; 27] = [0; 27];
        let mut k = 0;
        for dz in -1i64..=1 {
            let z = cz as i64 + dz;
            if z < 0 || z >= ncz as i64 {
                continue;
            }
            for dy in -1i64..=1 {
                let y = (cy as i64 + dy).rem_euclid(ncy as i64) as usize;
                for dx in -1i64..=1 {
                    let xx = (cx as i64 + dx).rem_euclid(ncx as i64) as usize;
                    nb[k] = self.idx(xx, y, z as usize);
                    k += 1;
                }
            }
        }
        let nb = &mut nb[..k];
        nb.sort_unstable();
        let mut out = Vec::new();
        let mut prev = usize::MAX;
        for &c in nb.iter() {
            if c == prev {
                continue;
            }
            prev = c;
            for &j in &self.members[self.start[c] as usize..self.start[c + 1] as usize] {
                if (j as usize) <= i {
                    continue;
                }
                let d = min_image(x[i], x[j as usize], lx, ly);
                let lim = r[i] + r[j as usize] + skin;
                if dot(d, d) < lim * lim {
                    out.push(j);
                }
            }
        }
        out.sort_unstable();
        out
    }
}

/// The pair slots of the new rows (row offsets and slots), each carrying
/// the history of the same pair in `old` when it was there.
fn merge_histories(old: &PairList, rows: &[Vec<u32>]) -> (Vec<u32>, Vec<PairSlot>) {
    let n = rows.len();
    let mut row = Vec::with_capacity(n + 1);
    row.push(0u32);
    let total: usize = rows.iter().map(Vec::len).sum();
    let mut slots = Vec::with_capacity(total);
    for (i, js) in rows.iter().enumerate() {
        // merge with the old row (both sorted by j) to keep histories
        let old_row: &[PairSlot] =
            if old.row.len() == n + 1 { &old.slots[old.row[i] as usize..old.row[i + 1] as usize] } else { &[] };
        let mut o = 0;
        for &j in js {
            while o < old_row.len() && old_row[o].j < j {
                o += 1;
            }
            let mut s = PairSlot { i: i as u32, j, ..Default::default() };
            if o < old_row.len() && old_row[o].j == j {
                s.hist = old_row[o].hist;
                s.touch = old_row[o].touch;
            }
            slots.push(s);
        }
        row.push(slots.len() as u32);
    }
    (row, slots)
}

/// The transposed index of the slots (by `j`, ascending slot order within
/// each `j`): offsets and slot numbers.
fn transpose(slots: &[PairSlot], n: usize) -> (Vec<u32>, Vec<u32>) {
    let mut jrow = vec![0u32; n + 1];
    for s in slots {
        jrow[s.j as usize + 1] += 1;
    }
    for k in 0..n {
        jrow[k + 1] += jrow[k];
    }
    let mut jfill = jrow.clone();
    let mut jslots = vec![0u32; slots.len()];
    for (k, s) in slots.iter().enumerate() {
        jslots[jfill[s.j as usize] as usize] = k as u32;
        jfill[s.j as usize] += 1;
    }
    (jrow, jslots)
}
