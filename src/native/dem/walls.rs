//! Walls (`fix wall/gran`): the plane z = z0 and triangle meshes, with a
//! uniform 3-D binning of the triangles, per-particle candidate lists built
//! with the neighbour list, and the merging of the contacts a sphere makes
//! with several triangles of one mesh at a shared edge, vertex or seam.

use super::contact::History;
use crate::mesh::triangle::closest_point_on_triangle;
use crate::mesh::vector::{add, cross, dot, norm, scale, sub};
use rayon::prelude::*;

/// Most contacts one particle keeps with one mesh after merging (a sphere in
/// a concave corner of three faces needs three); further ones, the farthest,
/// are dropped.
pub(crate) const MAX_WALL_CONTACTS: usize = 4;

/// What a cheap lower bound of a point's distance to a triangle needs: the
/// centroid `c`, the unit normal `n` (zero for a degenerate triangle) and
/// the radius `rho` of the disc about `c`, in the triangle's plane, that
/// holds the triangle.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TriBound {
    c: [f64; 3],
    n: [f64; 3],
    rho: f64,
}

impl TriBound {
    pub(crate) fn new(t: &[[f64; 3]; 3]) -> Self {
        let c = scale(add(add(t[0], t[1]), t[2]), 1.0 / 3.0);
        let rho = t.iter().map(|&v| norm(sub(v, c))).fold(0.0, f64::max);
        let nn = cross(sub(t[1], t[0]), sub(t[2], t[0]));
        let len = norm(nn);
        // A sliver whose normal rounding could tilt is bounded by its
        // enclosing sphere alone (n = 0).
        let n = if len > 1e-12 * rho * rho { scale(nn, 1.0 / len) } else { [0.0; 3] };
        TriBound { c, n, rho }
    }

    /// Whether the triangle is surely at least `reach` from `p`: the
    /// distance is at least sqrt(d_n^2 + max(0, d_t - rho)^2), with d_n the
    /// distance from the triangle's plane and d_t the in-plane distance of
    /// p's projection from the centroid. The margin (1e-9 relative) keeps
    /// the answer "far" only where the exact distance computed by
    /// [`closest_point_on_triangle`] would also be at least `reach`, so the
    /// contacts found are the same with or without the test.
    #[inline]
    pub(crate) fn surely_beyond(&self, p: [f64; 3], reach: f64) -> bool {
        let d = sub(p, self.c);
        let dn = dot(d, self.n);
        let dt2 = (dot(d, d) - dn * dn).max(0.0);
        let lim = reach * (1.0 + 1e-9);
        if dn.abs() > lim {
            return true;
        }
        let gap = dt2.sqrt() - self.rho;
        gap > 0.0 && dn * dn + gap * gap > lim * lim
    }
}

/// A mesh with its triangles binned on a uniform grid.
#[derive(Debug)]
pub(crate) struct BinnedMesh {
    pub tris: Vec<[[f64; 3]; 3]>,
    bounds: Vec<TriBound>,
    lo: [f64; 3],
    h: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
}

impl BinnedMesh {
    /// Bin `tris` on cells of about `h` (m), at most 128 per axis.
    pub(crate) fn new(tris: Vec<[[f64; 3]; 3]>, h: f64) -> Self {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for t in &tris {
            for v in t {
                for a in 0..3 {
                    lo[a] = lo[a].min(v[a]);
                    hi[a] = hi[a].max(v[a]);
                }
            }
        }
        if tris.is_empty() {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        let mut h = h;
        for a in 0..3 {
            h = h.max((hi[a] - lo[a]) / 128.0);
        }
        let dims = [0, 1, 2].map(|a| (((hi[a] - lo[a]) / h).floor() as usize + 1).max(1));
        let ncell = dims[0] * dims[1] * dims[2];
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); ncell];
        for (k, t) in tris.iter().enumerate() {
            let mut a0 = [usize::MAX; 3];
            let mut a1 = [0usize; 3];
            for a in 0..3 {
                let (mn, mx) =
                    t.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(p, q), v| (p.min(v[a]), q.max(v[a])));
                a0[a] = (((mn - lo[a]) / h).floor().max(0.0) as usize).min(dims[a] - 1);
                a1[a] = (((mx - lo[a]) / h).floor().max(0.0) as usize).min(dims[a] - 1);
            }
            for cz in a0[2]..=a1[2] {
                for cy in a0[1]..=a1[1] {
                    for cx in a0[0]..=a1[0] {
                        lists[(cz * dims[1] + cy) * dims[0] + cx].push(k as u32);
                    }
                }
            }
        }
        let mut start = Vec::with_capacity(ncell + 1);
        start.push(0u32);
        let mut items = Vec::new();
        for l in &lists {
            items.extend_from_slice(l);
            start.push(items.len() as u32);
        }
        let bounds = tris.iter().map(TriBound::new).collect();
        BinnedMesh { tris, bounds, lo, h, dims, start, items }
    }

    /// Triangles within `reach` (m) of point `p`, ascending, into `out`.
    pub(crate) fn near(&self, p: [f64; 3], reach: f64, out: &mut Vec<u32>) {
        let mut a0 = [0usize; 3];
        let mut a1 = [0usize; 3];
        for a in 0..3 {
            let lo = (p[a] - reach - self.lo[a]) / self.h;
            let hi = (p[a] + reach - self.lo[a]) / self.h;
            if hi < 0.0 || lo >= self.dims[a] as f64 {
                return;
            }
            a0[a] = (lo.floor().max(0.0) as usize).min(self.dims[a] - 1);
            a1[a] = (hi.floor().max(0.0) as usize).min(self.dims[a] - 1);
        }
        let first = out.len();
        for cz in a0[2]..=a1[2] {
            for cy in a0[1]..=a1[1] {
                for cx in a0[0]..=a1[0] {
                    let c = (cz * self.dims[1] + cy) * self.dims[0] + cx;
                    out.extend_from_slice(&self.items[self.start[c] as usize..self.start[c + 1] as usize]);
                }
            }
        }
        out[first..].sort_unstable();
        let mut w = first;
        for k in first..out.len() {
            let t = out[k];
            if w > first && out[w - 1] == t || k > first && out[k - 1] == t {
                continue;
            }
            if self.bounds[t as usize].surely_beyond(p, reach) {
                continue;
            }
            let q = closest_point_on_triangle(p, &self.tris[t as usize]);
            let d = sub(p, q);
            if dot(d, d) < reach * reach {
                out[w] = t;
                w += 1;
            }
        }
        out.truncate(w);
    }
}

/// A wall contact carried from step to step.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct WallContact {
    /// Wall index.
    pub wall: u32,
    /// Triangle index (0 for a plane).
    pub tri: u32,
    /// Closest wall point, m.
    pub point: [f64; 3],
    /// Wall surface velocity there, m/s (zero but for a recoater).
    pub vel: [f64; 3],
    pub hist: History,
}

/// The wall contacts of one particle (at most [`MAX_WALL_CONTACTS`] over all
/// walls; further ones, the farthest, are dropped).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct WallState {
    pub n: u8,
    pub c: [WallContact; MAX_WALL_CONTACTS],
}

/// A wall contact found this step, before history matching.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Found {
    pub wall: u32,
    pub tri: u32,
    pub point: [f64; 3],
    pub dist: f64,
    /// Wall surface velocity at `point`, m/s.
    pub vel: [f64; 3],
}

/// Merge the contacts of one particle with one mesh, in place; returns how
/// many are kept at the front of `found`. Closest first; a contact whose
/// closest point lies on (within `tol` of) a triangle already kept is the
/// same contact seen from a neighbouring triangle (shared edge or vertex, or
/// the edge of a coplanar neighbour across a seam) and is dropped. Contacts
/// with distinct faces (a concave valley) are all kept.
pub(crate) fn merge_mesh_contacts(mesh: &BinnedMesh, found: &mut [Found], tol: f64) -> usize {
    found.sort_unstable_by(|a, b| a.dist.total_cmp(&b.dist).then(a.tri.cmp(&b.tri)));
    let mut kept = 0;
    for k in 0..found.len() {
        if kept == MAX_WALL_CONTACTS {
            break;
        }
        let f = found[k];
        let dup = found[..kept].iter().any(|g| {
            let q = closest_point_on_triangle(f.point, &mesh.tris[g.tri as usize]);
            norm(sub(q, f.point)) <= tol
        });
        if !dup {
            found[kept] = f;
            kept += 1;
        }
    }
    kept
}

/// Give each contact found this step the history of the same (wall,
/// triangle) contact of the last step, or else of the nearest unclaimed last
/// contact of the same wall within `reach` (m) (a contact moving across a
/// seam or onto an edge keeps its spring); otherwise a fresh history.
pub(crate) fn match_histories(old: &WallState, found: &[Found], reach: f64) -> WallState {
    let mut st = WallState::default();
    let found = &found[..found.len().min(MAX_WALL_CONTACTS)];
    let mut claimed = [false; MAX_WALL_CONTACTS];
    let olds = &old.c[..old.n as usize];
    let mut pick = [usize::MAX; MAX_WALL_CONTACTS];
    for (k, f) in found.iter().enumerate() {
        if let Some(o) = olds.iter().position(|o| o.wall == f.wall && o.tri == f.tri) {
            if !claimed[o] {
                claimed[o] = true;
                pick[k] = o;
            }
        }
    }
    for (k, f) in found.iter().enumerate() {
        if pick[k] != usize::MAX {
            continue;
        }
        let mut best = (usize::MAX, reach);
        for (o, c) in olds.iter().enumerate() {
            if !claimed[o] && c.wall == f.wall {
                let d = norm(sub(c.point, f.point));
                if d < best.1 {
                    best = (o, d);
                }
            }
        }
        if best.0 != usize::MAX {
            claimed[best.0] = true;
            pick[k] = best.0;
        }
    }
    for (k, f) in found.iter().enumerate() {
        let hist = if pick[k] != usize::MAX { olds[pick[k]].hist } else { History::default() };
        st.c[k] = WallContact { wall: f.wall, tri: f.tri, point: f.point, vel: f.vel, hist };
        st.n += 1;
    }
    st
}

/// Per-particle candidate (wall, triangle) lists in CSR form: the
/// triangles within `r + extra` (m) of each particle.
pub(crate) fn candidates(
    meshes: &[(u32, &BinnedMesh)],
    x: &[[f64; 3]],
    r: &[f64],
    extra: f64,
) -> (Vec<u32>, Vec<[u32; 2]>) {
    let rows: Vec<Vec<[u32; 2]>> = x
        .par_iter()
        .zip(r.par_iter())
        .with_min_len(64)
        .map(|(&p, &ri)| {
            let mut out = Vec::new();
            let mut buf = Vec::new();
            for &(w, m) in meshes {
                buf.clear();
                m.near(p, ri + extra, &mut buf);
                out.extend(buf.iter().map(|&t| [w, t]));
            }
            out
        })
        .collect();
    let mut start = Vec::with_capacity(x.len() + 1);
    start.push(0u32);
    let mut items = Vec::new();
    for rw in rows {
        items.extend_from_slice(&rw);
        start.push(items.len() as u32);
    }
    (start, items)
}

/// Closest point of triangle `tri` of `mesh` and its distance from `p`,
/// or None where the triangle is surely at least `r` away (then it is no
/// contact: a contact needs a distance below `r`).
#[inline]
pub(crate) fn tri_contact(mesh: &BinnedMesh, tri: u32, p: [f64; 3], r: f64) -> Option<([f64; 3], f64)> {
    if mesh.bounds[tri as usize].surely_beyond(p, r) {
        return None;
    }
    let q = closest_point_on_triangle(p, &mesh.tris[tri as usize]);
    Some((q, norm(sub(p, q))))
}
