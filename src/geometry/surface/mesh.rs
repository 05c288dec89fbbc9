//! The indexed triangle mesh and its checks.

use crate::formats::stl::StlMesh;
use crate::mesh::vector::{cross, dot, norm, sub};

/// An indexed triangle mesh; coordinates in m.
///
/// Triangles are counter-clockwise seen from the side their normal points to;
/// for an isosurface that is the gas side.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Surface {
    /// Vertex positions, m.
    pub vertices: Vec<[f64; 3]>,
    /// Vertex indices of each triangle.
    pub triangles: Vec<[u32; 3]>,
}

/// Edge use statistics of a [`Surface`] (see [`Surface::edge_report`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EdgeReport {
    /// Undirected edges used by exactly one triangle (not counting those in
    /// `boundary_edges_on_box_sides`).
    pub boundary_edges: usize,
    /// Edges used once that lie on one of the given periodic box sides
    /// ([`Surface::edge_report_excluding_box`]; always 0 from
    /// [`Surface::edge_report`]).
    pub boundary_edges_on_box_sides: usize,
    /// Edges used by more than two triangles.
    pub non_manifold_edges: usize,
    /// Edges used twice in the same direction (the two triangles disagree on
    /// orientation).
    pub inconsistent_orientation_edges: usize,
    /// Triangles with a repeated vertex index or (numerically) zero area:
    /// `|cross| <= 1e-12 * (longest edge)^2`.
    pub degenerate_triangles: usize,
}

impl EdgeReport {
    /// No open, non-manifold or flipped edges (degenerate triangles and
    /// open edges on box sides allowed).
    pub fn is_clean_manifold(&self) -> bool {
        self.boundary_edges == 0 && self.non_manifold_edges == 0 && self.inconsistent_orientation_edges == 0
    }
}

impl Surface {
    /// The three corner positions of triangle `t`, m.
    pub fn triangle(&self, t: usize) -> [[f64; 3]; 3] {
        let [a, b, c] = self.triangles[t];
        [self.vertices[a as usize], self.vertices[b as usize], self.vertices[c as usize]]
    }

    /// `(b - a) x (c - a)` of triangle `t`: twice its area times its unit
    /// normal, m².
    pub fn area_vector(&self, t: usize) -> [f64; 3] {
        let [a, b, c] = self.triangle(t);
        cross(sub(b, a), sub(c, a))
    }

    /// Total area, m².
    pub fn area(&self) -> f64 {
        (0..self.triangles.len()).map(|t| norm(self.area_vector(t))).sum::<f64>() * 0.5
    }

    /// Enclosed volume by the divergence theorem, m³: the sum of the signed
    /// volumes of the tetrahedra (origin, a, b, c). Positive for a closed
    /// surface with outward normals, negative for a pore (inward normals);
    /// only meaningful for closed meshes.
    pub fn enclosed_volume(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.triangle(t);
                dot(a, cross(b, c))
            })
            .sum::<f64>()
            / 6.0
    }

    /// Edge-use statistics; every open edge counts in `boundary_edges`.
    pub fn edge_report(&self) -> EdgeReport {
        self.report(None)
    }

    /// As [`Surface::edge_report`], but open edges lying on the planes
    /// x = 0, x = `lx`, y = 0 or y = `ly` (m; within `1e-9 max(lx, ly)`) are
    /// counted in `boundary_edges_on_box_sides` instead: the expected open
    /// edges of a floor-mode (periodic in x and y) surface.
    pub fn edge_report_excluding_box(&self, lx: f64, ly: f64) -> EdgeReport {
        self.report(Some((lx, ly)))
    }

    fn report(&self, box_sides: Option<(f64, f64)>) -> EdgeReport {
        let mut report = EdgeReport::default();
        let mut edges = self.directed_edges();
        edges.sort_unstable();
        let mut s = 0;
        while s < edges.len() {
            let mut e = s;
            while e < edges.len() && edges[e].0 == edges[s].0 {
                e += 1;
            }
            let uses = e - s;
            let forward = edges[s..e].iter().filter(|x| x.1).count();
            match uses {
                1 => {
                    let (a, b) = edges[s].0;
                    if box_sides.is_some_and(|(lx, ly)| self.on_box_side(a, b, lx, ly)) {
                        report.boundary_edges_on_box_sides += 1;
                    } else {
                        report.boundary_edges += 1;
                    }
                }
                2 => {
                    if forward != 1 {
                        report.inconsistent_orientation_edges += 1;
                    }
                }
                _ => report.non_manifold_edges += 1,
            }
            s = e;
        }
        for (t, tri) in self.triangles.iter().enumerate() {
            let [a, b, c] = self.triangle(t);
            let longest = [dot(sub(b, a), sub(b, a)), dot(sub(c, b), sub(c, b)), dot(sub(a, c), sub(a, c))]
                .into_iter()
                .fold(0.0, f64::max);
            let n = self.area_vector(t);
            let repeated = tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2];
            if repeated || norm(n) <= 1e-12 * longest {
                report.degenerate_triangles += 1;
            }
        }
        report
    }

    fn on_box_side(&self, a: u32, b: u32, lx: f64, ly: f64) -> bool {
        let (pa, pb) = (self.vertices[a as usize], self.vertices[b as usize]);
        let tol = 1e-9 * lx.abs().max(ly.abs());
        let on = |axis: usize, value: f64| (pa[axis] - value).abs() <= tol && (pb[axis] - value).abs() <= tol;
        on(0, 0.0) || on(0, lx) || on(1, 0.0) || on(1, ly)
    }

    /// Each triangle edge as ((min, max), min-to-max direction?).
    fn directed_edges(&self) -> Vec<((u32, u32), bool)> {
        let mut edges = Vec::with_capacity(self.triangles.len() * 3);
        for tri in &self.triangles {
            for c in 0..3 {
                let (a, b) = (tri[c], tri[(c + 1) % 3]);
                edges.push(((a.min(b), a.max(b)), a < b));
            }
        }
        edges
    }

    /// Number of distinct undirected edges.
    pub fn edge_count(&self) -> usize {
        let mut edges: Vec<(u32, u32)> = self.directed_edges().into_iter().map(|e| e.0).collect();
        edges.sort_unstable();
        edges.dedup();
        edges.len()
    }

    /// Euler characteristic V - E + F (V counts the vertices used by
    /// triangles): 2 - 2g per closed orientable component of genus g.
    pub fn euler_characteristic(&self) -> i64 {
        let mut used = vec![false; self.vertices.len()];
        for tri in &self.triangles {
            for &v in tri {
                used[v as usize] = true;
            }
        }
        let v = used.iter().filter(|&&u| u).count() as i64;
        v - self.edge_count() as i64 + self.triangles.len() as i64
    }

    /// Closed (no open edges), manifold and consistently oriented.
    pub fn is_watertight(&self) -> bool {
        self.edge_report().is_clean_manifold()
    }

    /// Connected components (triangles connected through shared vertices):
    /// the triangle indices of each, ascending, components ordered by their
    /// first triangle.
    pub fn components(&self) -> Vec<Vec<u32>> {
        let mut parent: Vec<u32> = (0..self.vertices.len() as u32).collect();
        fn find(parent: &mut [u32], mut v: u32) -> u32 {
            while parent[v as usize] != v {
                let up = parent[parent[v as usize] as usize];
                parent[v as usize] = up;
                v = up;
            }
            v
        }
        for tri in &self.triangles {
            let mut r0 = find(&mut parent, tri[0]);
            for &v in &tri[1..] {
                let r = find(&mut parent, v);
                if r != r0 {
                    let (lo, hi) = (r.min(r0), r.max(r0));
                    parent[hi as usize] = lo;
                    r0 = lo;
                }
            }
        }
        let mut slot: Vec<u32> = vec![u32::MAX; self.vertices.len()];
        let mut out: Vec<Vec<u32>> = Vec::new();
        for (t, tri) in self.triangles.iter().enumerate() {
            let r = find(&mut parent, tri[0]) as usize;
            if slot[r] == u32::MAX {
                slot[r] = out.len() as u32;
                out.push(Vec::new());
            }
            out[slot[r] as usize].push(t as u32);
        }
        out
    }

    /// The sub-mesh of the given triangles (vertices renumbered by first use).
    pub fn extract(&self, triangles: &[u32]) -> Surface {
        let tris: Vec<[u32; 3]> = triangles.iter().map(|&t| self.triangles[t as usize]).collect();
        super::clip::compact(&self.vertices, &tris)
    }

    /// The triangles as a soup of corner positions (m), for STL writing and
    /// distance queries.
    pub fn to_triangles(&self) -> Vec<[[f64; 3]; 3]> {
        (0..self.triangles.len()).map(|t| self.triangle(t)).collect()
    }

    /// Axis-aligned bounding box `(min, max)` of the vertices (m); `None`
    /// without vertices.
    pub fn bounding_box(&self) -> Option<([f64; 3], [f64; 3])> {
        let first = *self.vertices.first()?;
        let mut lo = first;
        let mut hi = first;
        for v in &self.vertices {
            for a in 0..3 {
                lo[a] = lo[a].min(v[a]);
                hi[a] = hi[a].max(v[a]);
            }
        }
        Some((lo, hi))
    }

    /// The triangles as an STL mesh named `name` (coordinates in m; write
    /// with `scale = 1` for metres).
    pub fn to_stl(&self, name: &str) -> StlMesh {
        StlMesh { name: name.to_string(), triangles: self.to_triangles() }
    }
}
