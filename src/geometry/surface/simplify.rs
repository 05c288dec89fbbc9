//! Error-bounded simplification by half-edge collapse ordered by quadric
//! error metrics (Garland and Heckbert 1997).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::clip::compact;
use super::Surface;
use crate::mesh::triangle::closest_point_on_triangle;
use crate::mesh::vector::{cross, dot, norm, sub};

/// Collapse candidates (cost bits, u, v, version of u, version of v), cheapest first.
type Queue = BinaryHeap<Reverse<(u64, u32, u32, u32, u32)>>;

/// Symmetric 4x4 quadric, upper triangle row by row.
type Quadric = [f64; 10];

fn plane_quadric(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> Quadric {
    let n = cross(sub(b, a), sub(c, a));
    let len = norm(n);
    if len == 0.0 || !len.is_finite() {
        return [0.0; 10];
    }
    let n = [n[0] / len, n[1] / len, n[2] / len];
    let d = -dot(n, a);
    let p = [n[0], n[1], n[2], d];
    let mut q = [0.0; 10];
    let mut s = 0;
    for r in 0..4 {
        for c in r..4 {
            q[s] = p[r] * p[c];
            s += 1;
        }
    }
    q
}

fn quadric_error(q: &Quadric, x: [f64; 3]) -> f64 {
    let v = [x[0], x[1], x[2], 1.0];
    let mut e = 0.0;
    let mut s = 0;
    for r in 0..4 {
        for c in r..4 {
            let w = if r == c { 1.0 } else { 2.0 };
            e += w * q[s] * v[r] * v[c];
            s += 1;
        }
    }
    e.max(0.0)
}

fn distance(p: [f64; 3], t: &[[f64; 3]; 3]) -> f64 {
    let q = closest_point_on_triangle(p, t);
    norm(sub(p, q))
}

struct State<'a> {
    x: &'a [[f64; 3]],
    tris: Vec<[u32; 3]>,
    alive: Vec<bool>,
    /// Alive triangles around each vertex.
    around: Vec<Vec<u32>>,
    /// Removed input vertices represented by each triangle.
    attached: Vec<Vec<u32>>,
    removed: Vec<bool>,
    locked: Vec<bool>,
    quadric: Vec<Quadric>,
    version: Vec<u32>,
}

impl State<'_> {
    fn corners(&self, t: [u32; 3]) -> [[f64; 3]; 3] {
        [self.x[t[0] as usize], self.x[t[1] as usize], self.x[t[2] as usize]]
    }

    fn neighbours(&self, v: u32) -> Vec<u32> {
        let mut n: Vec<u32> =
            self.around[v as usize].iter().flat_map(|&t| self.tris[t as usize]).filter(|&w| w != v).collect();
        n.sort_unstable();
        n.dedup();
        n
    }

    fn cost(&self, u: u32, v: u32) -> f64 {
        let mut q = self.quadric[u as usize];
        for (a, b) in q.iter_mut().zip(&self.quadric[v as usize]) {
            *a += b;
        }
        quadric_error(&q, self.x[v as usize])
    }

    /// Tries to collapse `u` onto `v`; true when done.
    fn collapse(&mut self, u: u32, v: u32, max_error: f64) -> bool {
        let (ui, vi) = (u as usize, v as usize);
        if self.removed[ui] || self.removed[vi] || self.locked[ui] {
            return false;
        }
        let tri_u = self.around[ui].clone();
        let (shared, kept): (Vec<u32>, Vec<u32>) = tri_u.iter().partition(|&&t| self.tris[t as usize].contains(&v));
        if shared.is_empty() || shared.len() > 2 || kept.is_empty() {
            return false;
        }
        // Link condition: the common neighbours of u and v are exactly the
        // apexes of the triangles on edge uv.
        let mut apexes: Vec<u32> =
            shared.iter().flat_map(|&t| self.tris[t as usize]).filter(|&w| w != u && w != v).collect();
        apexes.sort_unstable();
        let nv = self.neighbours(v);
        let common: Vec<u32> = self.neighbours(u).into_iter().filter(|w| nv.binary_search(w).is_ok()).collect();
        if common != apexes {
            return false;
        }
        // New triangles: no flip, no sliver, no duplicate of a triangle at v.
        let mut new_tris = Vec::with_capacity(kept.len());
        for &t in &kept {
            let old = self.tris[t as usize];
            let new = old.map(|w| if w == u { v } else { w });
            let [a, b, c] = self.corners(old);
            let [na, nb, nc] = self.corners(new);
            let n_old = cross(sub(b, a), sub(c, a));
            let n_new = cross(sub(nb, na), sub(nc, na));
            let longest = [dot(sub(nb, na), sub(nb, na)), dot(sub(nc, nb), sub(nc, nb)), dot(sub(na, nc), sub(na, nc))]
                .into_iter()
                .fold(0.0, f64::max);
            let len_new = norm(n_new);
            if len_new <= 1e-6 * longest || dot(n_new, n_old) <= 0.2 * len_new * norm(n_old) {
                return false;
            }
            let mut key = new;
            key.sort_unstable();
            let duplicate = self.around[vi].iter().any(|&s| {
                let mut k = self.tris[s as usize];
                k.sort_unstable();
                k == key
            });
            if duplicate {
                return false;
            }
            new_tris.push(new);
        }
        // Error bound: u and every input vertex represented by the changed
        // triangles must stay within max_error of the new fan.
        let fan: Vec<[[f64; 3]; 3]> = new_tris.iter().map(|&t| self.corners(t)).collect();
        let mut points: Vec<u32> = vec![u];
        for &t in &tri_u {
            points.extend_from_slice(&self.attached[t as usize]);
        }
        let mut assignment = Vec::with_capacity(points.len());
        for &p in &points {
            let (best, d) = fan
                .iter()
                .enumerate()
                .map(|(i, t)| (i, distance(self.x[p as usize], t)))
                .fold((0, f64::INFINITY), |acc, x| if x.1 < acc.1 { x } else { acc });
            if d.is_nan() || d > max_error {
                return false;
            }
            assignment.push(best);
        }
        // Apply.
        for &t in &tri_u {
            self.attached[t as usize].clear();
        }
        for (&p, &k) in points.iter().zip(&assignment) {
            self.attached[kept[k] as usize].push(p);
        }
        for &t in &shared {
            self.alive[t as usize] = false;
            for w in self.tris[t as usize] {
                self.around[w as usize].retain(|&s| s != t);
            }
        }
        for (&t, &new) in kept.iter().zip(&new_tris) {
            self.tris[t as usize] = new;
            self.around[vi].push(t);
        }
        self.around[vi].sort_unstable();
        self.around[ui].clear();
        self.removed[ui] = true;
        let qu = self.quadric[ui];
        for (a, b) in self.quadric[vi].iter_mut().zip(&qu) {
            *a += b;
        }
        self.version[vi] += 1;
        true
    }
}

/// Simplifies a mesh by half-edge collapses, cheapest quadric error first
/// (Garland and Heckbert 1997), keeping the geometric error bounded.
///
/// Each collapse moves a vertex onto a neighbour, so every vertex of the
/// result is an input vertex (distance 0 to the input). A collapse is refused
/// when any removed input vertex would end up farther than `max_error` (m)
/// from the simplified surface (each removed vertex is tracked on its
/// nearest simplified triangle), when it would turn a triangle by more than
/// about 78 degrees or make a sliver, or when it would break manifoldness
/// (link condition, no duplicate triangles). Vertices on open, non-manifold
/// or inconsistently oriented edges (e.g. the box sides of a floor-mode
/// surface) are locked. A closed manifold input stays closed and manifold.
///
/// Deterministic (sequential, ties broken by vertex index). Triangle and
/// vertex order of the result follow the input's.
pub fn simplify(surface: &Surface, max_error: f64) -> Surface {
    let nv = surface.vertices.len();
    let valid = surface.triangles.iter().all(|t| t.iter().all(|&v| (v as usize) < nv));
    if !valid || max_error.is_nan() || max_error < 0.0 {
        return surface.clone();
    }
    let mut st = State {
        x: &surface.vertices,
        tris: surface.triangles.clone(),
        alive: vec![true; surface.triangles.len()],
        around: vec![Vec::new(); nv],
        attached: vec![Vec::new(); surface.triangles.len()],
        removed: vec![false; nv],
        locked: vec![false; nv],
        quadric: vec![[0.0; 10]; nv],
        version: vec![0; nv],
    };
    for (t, tri) in surface.triangles.iter().enumerate() {
        let [a, b, c] = st.corners(*tri);
        let q = plane_quadric(a, b, c);
        for &v in tri {
            st.around[v as usize].push(t as u32);
            for (x, y) in st.quadric[v as usize].iter_mut().zip(&q) {
                *x += y;
            }
        }
        if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
            tri.iter().for_each(|&v| st.locked[v as usize] = true);
        }
    }
    // Lock vertices on edges not used exactly twice in opposite directions.
    let mut edges: Vec<((u32, u32), bool)> = Vec::with_capacity(3 * surface.triangles.len());
    for tri in &surface.triangles {
        for c in 0..3 {
            let (a, b) = (tri[c], tri[(c + 1) % 3]);
            edges.push(((a.min(b), a.max(b)), a < b));
        }
    }
    edges.sort_unstable();
    for group in edges.chunk_by(|a, b| a.0 == b.0) {
        if group.len() != 2 || group[0].1 == group[1].1 {
            let (a, b) = group[0].0;
            st.locked[a as usize] = true;
            st.locked[b as usize] = true;
        }
    }
    // Heap of (cost, u, v, version of u, version of v), cheapest first.
    let mut heap = BinaryHeap::new();
    let push = |st: &State, heap: &mut Queue, u: u32, v: u32| {
        if st.locked[u as usize] {
            return;
        }
        let cost = st.cost(u, v);
        if cost.is_finite() {
            heap.push(Reverse((cost.to_bits(), u, v, st.version[u as usize], st.version[v as usize])));
        }
    };
    for (a, b) in edges.iter().map(|e| e.0).collect::<std::collections::BTreeSet<_>>() {
        push(&st, &mut heap, a, b);
        push(&st, &mut heap, b, a);
    }
    while let Some(Reverse((_, u, v, vu, vv))) = heap.pop() {
        if st.removed[u as usize]
            || st.removed[v as usize]
            || st.version[u as usize] != vu
            || st.version[v as usize] != vv
        {
            continue;
        }
        if st.collapse(u, v, max_error) {
            // v's quadric and neighbourhood changed: re-queue its edges and
            // those of its neighbours (a refused collapse may now pass).
            let ring = st.neighbours(v);
            for &w in &ring {
                st.version[w as usize] += 1;
            }
            for &w in &ring {
                for z in st.neighbours(w) {
                    push(&st, &mut heap, w, z);
                    push(&st, &mut heap, z, w);
                }
            }
        }
    }
    let tris: Vec<[u32; 3]> = st.tris.iter().zip(&st.alive).filter(|(_, &a)| a).map(|(t, _)| *t).collect();
    compact(&surface.vertices, &tris)
}
