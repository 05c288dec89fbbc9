//! Marching tetrahedra on the (extended) cell-centre lattice.

use std::collections::HashMap;

use rayon::prelude::*;

use super::{Side, Surface, SurfaceError, SurfaceOptions, Tetrahedra};
use crate::mesh::Grid;

/// The six Kuhn tetrahedra of a unit cube, as cube-corner bit masks
/// (bit 0 = +x, bit 1 = +y, bit 2 = +z). Each is a monotone path from corner 0
/// to corner 7; the odd paths have their middle vertices swapped so that all
/// six are positively oriented (`det(v1 - v0, v2 - v0, v3 - v0) > 0`).
pub(super) const KUHN: [[u8; 4]; 6] =
    [[0, 1, 3, 7], [0, 5, 1, 7], [0, 3, 2, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 6, 4, 7]];

/// For each tetrahedron vertex position `a`, an even permutation of
/// (0, 1, 2, 3) that starts with `a`: `(a, b, c, d)` keeps the orientation,
/// and the face `(b, c, d)` then has its normal pointing away from `a`.
const EVEN_START: [[usize; 4]; 4] = [[0, 1, 2, 3], [1, 0, 3, 2], [2, 0, 1, 3], [3, 0, 2, 1]];

#[inline]
fn corner_offset(c: u8) -> [usize; 3] {
    [(c & 1) as usize, ((c >> 1) & 1) as usize, ((c >> 2) & 1) as usize]
}

/// One axis of the lattice: `points` samples, the first at cell index
/// `-offset`.
#[derive(Debug, Clone, Copy)]
struct Axis {
    cells: usize,
    offset: usize,
    points: usize,
    side: Side,
}

impl Axis {
    fn new(cells: usize, side: Side) -> Axis {
        match side {
            Side::Open => Axis { cells, offset: 0, points: cells, side },
            Side::Pad { .. } | Side::Periodic => Axis { cells, offset: 1, points: cells + 2, side },
        }
    }

    /// Cell index of lattice point `p` (may be -1 or `cells`).
    #[inline]
    fn cell(&self, p: usize) -> isize {
        p as isize - self.offset as isize
    }

    /// Pad value at lattice point `p`, if it is a pad point.
    #[inline]
    fn pad(&self, p: usize) -> Option<f64> {
        match self.side {
            Side::Pad { low, high } => {
                let c = self.cell(p);
                if c < 0 {
                    Some(low)
                } else if c >= self.cells as isize {
                    Some(high)
                } else {
                    None
                }
            }
            _ => None,
        }
    }
}

/// The sampled lattice and the iso value.
pub(super) struct Lattice {
    axes: [Axis; 3],
    h: f64,
    iso: f64,
    values: Vec<f64>,
    tetrahedra: Tetrahedra,
}

impl Lattice {
    /// Samples the field (and pads) on every lattice point.
    pub(super) fn new<F>(grid: &Grid, sample: &F, opts: &SurfaceOptions) -> Result<Lattice, SurfaceError>
    where
        F: Fn(isize, isize, isize) -> f64 + Sync,
    {
        let axes = [Axis::new(grid.nx, opts.x), Axis::new(grid.ny, opts.y), Axis::new(grid.nz, opts.z)];
        let [ax, ay, az] = axes;
        let total = (ax.points as u64) * (ay.points as u64) * (az.points as u64);
        // Keys are point * 7 + direction; keep them well inside u64 and the
        // vertex ids inside u32 (checked again when merging).
        // Symmetric keys are doubled_point * 125 + offset code, with about 8x
        // as many doubled points.
        if total > (u64::MAX / 2048) || total > usize::MAX as u64 / 8 {
            return Err(SurfaceError::TooLarge);
        }
        let plane = ax.points * ay.points;
        let mut values = vec![0.0; total as usize];
        values.par_chunks_mut(plane.max(1)).enumerate().for_each(|(pk, chunk)| {
            for pj in 0..ay.points {
                for pi in 0..ax.points {
                    let v = if let Some(v) = az.pad(pk) {
                        v
                    } else if let Some(v) = ay.pad(pj) {
                        v
                    } else if let Some(v) = ax.pad(pi) {
                        v
                    } else {
                        sample(ax.cell(pi), ay.cell(pj), az.cell(pk))
                    };
                    chunk[pi + ax.points * pj] = v;
                }
            }
        });
        if let Some(p) = values.iter().position(|v| !v.is_finite()) {
            let (pi, pj, pk) = (p % ax.points, (p / ax.points) % ay.points, p / plane);
            let (i, j, k) = (ax.cell(pi), ay.cell(pj), az.cell(pk));
            let index = (i.rem_euclid(grid.nx as isize) as usize)
                + grid.nx
                    * ((j.rem_euclid(grid.ny as isize) as usize) + grid.ny * (k.rem_euclid(grid.nz as isize) as usize));
            return Err(SurfaceError::NotFinite { value: values[p], index, i, j, k });
        }
        Ok(Lattice { axes, h: grid.cell_size, iso: opts.iso, values, tetrahedra: opts.tetrahedra })
    }

    #[inline]
    fn point_index(&self, p: [usize; 3]) -> usize {
        p[0] + self.axes[0].points * (p[1] + self.axes[1].points * p[2])
    }

    #[inline]
    fn point_of(&self, index: usize) -> [usize; 3] {
        let (nxp, nyp) = (self.axes[0].points, self.axes[1].points);
        [index % nxp, (index / nxp) % nyp, index / (nxp * nyp)]
    }

    /// Position of lattice point `p`, m.
    #[inline]
    fn position(&self, p: [usize; 3]) -> [f64; 3] {
        let c = |a: usize| (self.axes[a].cell(p[a]) as f64 + 0.5) * self.h;
        [c(0), c(1), c(2)]
    }

    /// The vertex on the lattice edge `key = lower_point * 7 + (direction - 1)`,
    /// placed by linear interpolation (always from the lower end, so every
    /// use of the edge gets the same bits).
    fn edge_vertex(&self, key: u64) -> [f64; 3] {
        let lower = (key / 7) as usize;
        let dir = (key % 7) as u8 + 1;
        let p = self.point_of(lower);
        let o = corner_offset(dir);
        let q = [p[0] + o[0], p[1] + o[1], p[2] + o[2]];
        let (va, vb) = (self.values[lower], self.values[self.point_index(q)]);
        let t = if vb != va { ((self.iso - va) / (vb - va)).clamp(0.0, 1.0) } else { 0.5 };
        let a = self.position(p);
        let mut x = a;
        for (axis, xa) in x.iter_mut().enumerate() {
            if o[axis] == 1 {
                *xa = a[axis] + t * self.h;
            }
        }
        x
    }

    /// Triangles of the cubes in slab `kc` (between lattice planes kc and
    /// kc + 1), as triples of edge keys, in cube order.
    fn slab(&self, kc: usize) -> Vec<[u64; 3]> {
        let [ax, ay, _] = self.axes;
        let mut out = Vec::new();
        if ax.points < 2 || ay.points < 2 {
            return out;
        }
        let mut v = [0.0; 8];
        let mut base = [0usize; 8];
        for jc in 0..ay.points - 1 {
            for ic in 0..ax.points - 1 {
                let mut inside = 0u8;
                for c in 0..8u8 {
                    let o = corner_offset(c);
                    let idx = self.point_index([ic + o[0], jc + o[1], kc + o[2]]);
                    base[c as usize] = idx;
                    v[c as usize] = self.values[idx];
                    if v[c as usize] >= self.iso {
                        inside |= 1 << c;
                    }
                }
                if inside == 0 || inside == 0xff {
                    continue;
                }
                for tet in &KUHN {
                    self.tet(tet, &base, inside, &mut out);
                }
            }
        }
        out
    }

    /// Contours one tetrahedron (corner masks `tet`, positively oriented).
    fn tet(&self, tet: &[u8; 4], base: &[usize; 8], inside: u8, out: &mut Vec<[u64; 3]>) {
        let ins = |p: usize| inside & (1 << tet[p]) != 0;
        let mask = (0..4).filter(|&p| ins(p)).fold(0u8, |m, p| m | (1 << p));
        let key = |a: usize, b: usize| {
            let (ca, cb) = (tet[a], tet[b]);
            let lower = ca & cb;
            let dir = ca ^ cb;
            base[lower as usize] as u64 * 7 + (dir - 1) as u64
        };
        // Split a quad (ac, ad, bd, bc) along its shorter diagonal.
        let d2 = |k1: u64, k2: u64| {
            let (p, q) = (self.edge_vertex(k1), self.edge_vertex(k2));
            (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)
        };
        let ac_bd = |[a, b, c, d]: [usize; 4]| d2(key(a, c), key(b, d)) <= d2(key(a, d), key(b, c));
        contour_tet(mask, &key, ac_bd, out);
    }

    /// The welded, oriented surface. Vertex ids are given in order of first
    /// use, cubes taken in lattice order, so the result does not depend on
    /// the rayon thread count.
    pub(super) fn contour(&self) -> Result<Surface, SurfaceError> {
        let slabs = self.axes[2].points.saturating_sub(1);
        let symmetric = self.tetrahedra == Tetrahedra::Symmetric24;
        let parts: Vec<Vec<[u64; 3]>> =
            (0..slabs).into_par_iter().map(|kc| if symmetric { self.slab24(kc) } else { self.slab(kc) }).collect();
        let n_tris: usize = parts.iter().map(Vec::len).sum();
        if n_tris > u32::MAX as usize {
            return Err(SurfaceError::TooLarge);
        }
        let mut ids: HashMap<u64, u32> = HashMap::with_capacity(n_tris / 2 + 16);
        let mut keys: Vec<u64> = Vec::with_capacity(n_tris / 2 + 16);
        let mut triangles = Vec::with_capacity(n_tris);
        for part in &parts {
            for tri in part {
                let mut t = [0u32; 3];
                for (slot, &k) in t.iter_mut().zip(tri) {
                    *slot = match ids.get(&k) {
                        Some(&id) => id,
                        None => {
                            let id = u32::try_from(keys.len()).map_err(|_| SurfaceError::TooLarge)?;
                            ids.insert(k, id);
                            keys.push(k);
                            id
                        }
                    };
                }
                triangles.push(t);
            }
        }
        let vertices = if symmetric {
            keys.par_iter().map(|&k| self.edge_vertex24(k)).collect()
        } else {
            keys.par_iter().map(|&k| self.edge_vertex(k)).collect()
        };
        Ok(Surface { vertices, triangles })
    }
}

/// Whether `p` is an even permutation of (0, 1, 2, 3).
fn even(p: [usize; 4]) -> bool {
    let mut inversions = 0;
    for a in 0..4 {
        for b in a + 1..4 {
            if p[a] > p[b] {
                inversions += 1;
            }
        }
    }
    inversions % 2 == 0
}

/// The triangles of one positively oriented tetrahedron whose metal corners
/// are the bits of `mask` (bit p: corner p at or above the iso value), with
/// vertex ids `key(p, q)` for the crossing on edge (p, q). A quad (two metal,
/// two gas corners a, b | c, d) is split along (ac, bd) when `ac_bd` says
/// so, else along (ad, bc). Normals point from metal to gas.
fn contour_tet(
    mask: u8,
    key: &impl Fn(usize, usize) -> u64,
    ac_bd: impl Fn([usize; 4]) -> bool,
    out: &mut Vec<[u64; 3]>,
) {
    match mask.count_ones() {
        1 => {
            let a = mask.trailing_zeros() as usize;
            let [a, b, c, d] = EVEN_START[a];
            out.push([key(a, b), key(a, c), key(a, d)]);
        }
        3 => {
            let o = (!mask & 0xf).trailing_zeros() as usize;
            let [o, p, q, r] = EVEN_START[o];
            out.push([key(o, p), key(o, r), key(o, q)]);
        }
        2 => {
            let mut ids = [0usize; 4];
            let mut n_in = 0;
            let mut n_out = 2;
            for p in 0..4 {
                if mask & (1 << p) != 0 {
                    ids[n_in] = p;
                    n_in += 1;
                } else {
                    ids[n_out] = p;
                    n_out += 1;
                }
            }
            if !even(ids) {
                ids.swap(2, 3);
            }
            let [a, b, c, d] = ids;
            let (ac, ad, bd, bc) = (key(a, c), key(a, d), key(b, d), key(b, c));
            if ac_bd(ids) {
                out.push([ac, ad, bd]);
                out.push([ac, bd, bc]);
            } else {
                out.push([ad, bd, bc]);
                out.push([ad, bc, ac]);
            }
        }
        _ => {}
    }
}

/// The 24 tetrahedra of [`Tetrahedra::Symmetric24`] as indices `o0 + 3 o1 +
/// 9 o2` of points with doubled cube coordinates `o` in {0, 1, 2}^3: body
/// centre (1, 1, 1), a face centre, and the two corners of one edge of that
/// face, ordered so that every tetrahedron is positively oriented.
pub(super) fn symmetric_tets() -> [[u8; 4]; 24] {
    let mut out = [[0u8; 4]; 24];
    let mut n = 0;
    let local = |o: [u8; 3]| o[0] + 3 * o[1] + 9 * o[2];
    let cyc = [(0u8, 0u8), (2, 0), (2, 2), (0, 2)];
    for axis in 0..3 {
        for side in [0u8, 2] {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let mut f = [1u8; 3];
            f[axis] = side;
            for e in 0..4 {
                let corner = |(a, b): (u8, u8)| {
                    let mut c = [0u8; 3];
                    c[axis] = side;
                    c[u] = a;
                    c[v] = b;
                    c
                };
                let mut t = [[1u8; 3], f, corner(cyc[e]), corner(cyc[(e + 1) % 4])];
                let d = |p: [u8; 3], q: [u8; 3]| {
                    [p[0] as f64 - q[0] as f64, p[1] as f64 - q[1] as f64, p[2] as f64 - q[2] as f64]
                };
                let (a, b, c) = (d(t[1], t[0]), d(t[2], t[0]), d(t[3], t[0]));
                let det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]);
                if det < 0.0 {
                    t.swap(2, 3);
                }
                out[n] = t.map(local);
                n += 1;
            }
        }
    }
    out
}

/// Mean of 1, 2, 4 or 8 values, as a function of the multiset only (sorted,
/// then summed pairwise), so every cube sharing a face centre gets the same
/// bits, and a mirrored or shifted field the same values. Lies between the
/// smallest and the largest value (rounding is monotone).
#[inline]
fn mean(v: &mut [f64]) -> f64 {
    for i in 1..v.len() {
        let mut j = i;
        while j > 0 && v[j - 1] > v[j] {
            v.swap(j - 1, j);
            j -= 1;
        }
    }
    match v.len() {
        1 => v[0],
        2 => (v[0] + v[1]) * 0.5,
        4 => ((v[0] + v[1]) + (v[2] + v[3])) * 0.25,
        _ => (((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7]))) * 0.125,
    }
}

/// Offset code of a doubled-coordinate step `d` (components in -2..=2).
#[inline]
fn step_code(d: [i64; 3]) -> u64 {
    ((d[0] + 2) + 5 * (d[1] + 2) + 25 * (d[2] + 2)) as u64
}

impl Lattice {
    /// Points along each axis of the doubled lattice (lattice points at even
    /// doubled coordinates, face and body centres at odd ones).
    #[inline]
    fn doubled_dims(&self) -> [usize; 3] {
        self.axes.map(|a| (2 * a.points).saturating_sub(1))
    }

    /// The value at doubled point `d`: a lattice value, or the mean of the
    /// 2, 4 or 8 lattice points around it.
    fn doubled_value(&self, d: [usize; 3]) -> f64 {
        let lo = d.map(|c| c / 2);
        let odd = d.map(|c| c % 2 == 1);
        let mut buf = [0.0; 8];
        let mut n = 1;
        buf[0] = self.values[self.point_index(lo)];
        if odd.iter().any(|&o| o) {
            n = 0;
            for c in 0..8u8 {
                let o = corner_offset(c);
                if (0..3).any(|a| o[a] == 1 && !odd[a]) {
                    continue;
                }
                buf[n] = self.values[self.point_index([lo[0] + o[0], lo[1] + o[1], lo[2] + o[2]])];
                n += 1;
            }
        }
        mean(&mut buf[..n])
    }

    /// Position of doubled point `d`, m.
    #[inline]
    fn doubled_position(&self, d: [usize; 3]) -> [f64; 3] {
        let c = |a: usize| (d[a] as f64 * 0.5 - self.axes[a].offset as f64 + 0.5) * self.h;
        [c(0), c(1), c(2)]
    }

    /// The vertex on the edge `key = lower_doubled_point * 125 + step code`
    /// of the symmetric tetrahedra, by linear interpolation from the lower
    /// end.
    fn edge_vertex24(&self, key: u64) -> [f64; 3] {
        let [dx, dy, _] = self.doubled_dims();
        let lower = (key / 125) as usize;
        let code = (key % 125) as i64;
        let step = [code % 5 - 2, (code / 5) % 5 - 2, code / 25 - 2];
        let p = [lower % dx, (lower / dx) % dy, lower / (dx * dy)];
        let q = [0, 1, 2].map(|a| (p[a] as i64 + step[a]) as usize);
        let (va, vb) = (self.doubled_value(p), self.doubled_value(q));
        let t = if vb != va { ((self.iso - va) / (vb - va)).clamp(0.0, 1.0) } else { 0.5 };
        let a = self.doubled_position(p);
        let mut x = a;
        for (axis, xa) in x.iter_mut().enumerate() {
            if step[axis] != 0 {
                *xa = a[axis] + t * (step[axis] as f64 * 0.5 * self.h);
            }
        }
        x
    }

    /// As [`Lattice::slab`] for [`Tetrahedra::Symmetric24`].
    fn slab24(&self, kc: usize) -> Vec<[u64; 3]> {
        let [ax, ay, _] = self.axes;
        let mut out = Vec::new();
        if ax.points < 2 || ay.points < 2 {
            return out;
        }
        let tets = symmetric_tets();
        let [dx, dy, _] = self.doubled_dims();
        let mut vals = [0.0f64; 27];
        let mut index = [0u64; 27];
        let mut local = [[0i64; 3]; 27];
        for (l, o) in local.iter_mut().enumerate() {
            *o = [(l % 3) as i64, ((l / 3) % 3) as i64, (l / 9) as i64];
        }
        // Local points used (corners, face and body centres; edge midpoints,
        // with one odd coordinate, are not) and their doubled-index offsets.
        let used: Vec<usize> = (0..27).filter(|&l| local[l].iter().filter(|&&c| c == 1).count() != 1).collect();
        let mut step = [0u64; 27];
        for &l in &used {
            let o = local[l];
            step[l] = (o[0] as usize + dx * (o[1] as usize + dy * o[2] as usize)) as u64;
        }
        let mut cv = [0.0f64; 8];
        for jc in 0..ay.points - 1 {
            for ic in 0..ax.points - 1 {
                let mut n_in = 0;
                for c in 0..8u8 {
                    let o = corner_offset(c);
                    cv[c as usize] = self.values[self.point_index([ic + o[0], jc + o[1], kc + o[2]])];
                    if cv[c as usize] >= self.iso {
                        n_in += 1;
                    }
                }
                if n_in == 0 || n_in == 8 {
                    continue;
                }
                // Same multisets and the same `mean` as `doubled_value`, so the
                // same bits as in the neighbouring cubes and in `edge_vertex24`.
                for (c, &v) in cv.iter().enumerate() {
                    let o = corner_offset(c as u8);
                    vals[2 * o[0] + 6 * o[1] + 18 * o[2]] = v;
                }
                for axis in 0..3 {
                    for side in 0..2 {
                        let mut f = [0.0; 4];
                        let mut n = 0;
                        for (c, &v) in cv.iter().enumerate() {
                            if (c >> axis) & 1 == side {
                                f[n] = v;
                                n += 1;
                            }
                        }
                        let mut o = [1usize; 3];
                        o[axis] = 2 * side;
                        vals[o[0] + 3 * o[1] + 9 * o[2]] = mean(&mut f);
                    }
                }
                let mut all = cv;
                vals[13] = mean(&mut all);
                let base = (2 * ic + dx * (2 * jc + dy * 2 * kc)) as u64;
                for &l in &used {
                    index[l] = base + step[l];
                }
                for tet in &tets {
                    self.tet24(tet, &vals, &index, &local, &mut out);
                }
            }
        }
        out
    }

    /// Contours one symmetric tetrahedron (local point indices `tet`,
    /// positively oriented).
    fn tet24(
        &self,
        tet: &[u8; 4],
        vals: &[f64; 27],
        index: &[u64; 27],
        local: &[[i64; 3]; 27],
        out: &mut Vec<[u64; 3]>,
    ) {
        let ins = |p: usize| vals[tet[p] as usize] >= self.iso;
        let mask = (0..4).filter(|&p| ins(p)).fold(0u8, |m, p| m | (1 << p));
        // Local indices order like global ones, so the lower end is the
        // smaller local index.
        let key = |a: usize, b: usize| {
            let (la, lb) = (tet[a].min(tet[b]) as usize, tet[a].max(tet[b]) as usize);
            let step = [0, 1, 2].map(|c| local[lb][c] - local[la][c]);
            index[la] * 125 + step_code(step)
        };
        // Crossing points in local (half-cell) units, for the choice of the
        // quad diagonal only (internal to the tetrahedron).
        let cross_at = |p: usize, q: usize| {
            let (lp, lq) = (tet[p] as usize, tet[q] as usize);
            let (vp, vq) = (vals[lp], vals[lq]);
            let t = if vq != vp { ((self.iso - vp) / (vq - vp)).clamp(0.0, 1.0) } else { 0.5 };
            [0, 1, 2].map(|c| local[lp][c] as f64 + t * (local[lq][c] - local[lp][c]) as f64)
        };
        let d2 = |p: [f64; 3], q: [f64; 3]| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
        let ac_bd = |[a, b, c, d]: [usize; 4]| d2(cross_at(a, c), cross_at(b, d)) <= d2(cross_at(a, d), cross_at(b, c));
        contour_tet(mask, &key, ac_bd, out);
    }
}
