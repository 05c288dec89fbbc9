//! Distances between two triangle soups: how far the vertices of one lie
//! from the surface of the other, both ways (a symmetric, vertex-sampled
//! Hausdorff distance with its mean and RMS), for comparing two
//! iso-surfaces of the same field (OpenFOAM's against slmsim's own).
//!
//! Each query is answered through a uniform bucket grid over the target
//! mesh's triangles (every triangle listed in each bucket its bounding box
//! touches) searched in growing shells of buckets around the query point,
//! so that two meshes of 10^4 triangles compare in milliseconds rather than
//! the 10^8 point-triangle tests of a brute-force
//! [`distance_to_mesh`](crate::geometry::heightfield::distance_to_mesh).

use std::collections::HashSet;

use rayon::prelude::*;

use crate::mesh::triangle::{closest_point_on_triangle, Tri};

/// Vertex-to-mesh distances between two meshes, m.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DistanceStats {
    /// Largest distance of any vertex from the other mesh, m (the
    /// vertex-sampled symmetric Hausdorff distance).
    pub max_m: f64,
    /// Root mean square of the distances, m.
    pub rms_m: f64,
    /// Mean of the distances, m.
    pub mean_m: f64,
}

/// Symmetric vertex-to-mesh distance statistics of meshes `a` and `b`
/// (vertices and triangles in m): every distinct vertex of `a` measured to
/// the surface of `b` and every distinct vertex of `b` to the surface of
/// `a`, all pooled (so the statistics weight each mesh by its vertex count).
///
/// A vertex shared by several triangles of a soup (bit-identical
/// coordinates) counts once. Triangles or vertices with a non-finite
/// coordinate are left out. When both meshes are empty the statistics are
/// all zero; when only one is, they are infinite (nothing to measure to).
pub fn mesh_distance_stats(a: &[Tri], b: &[Tri]) -> DistanceStats {
    let ab = directed_distances(a, b);
    let ba = directed_distances(b, a);
    stats(ab.iter().chain(&ba).copied(), ab.len() + ba.len())
}

/// One-sided statistics: every distinct vertex of `from` measured to the
/// surface of `to`, m (the same conventions as [`mesh_distance_stats`]).
pub fn directed_distance_stats(from: &[Tri], to: &[Tri]) -> DistanceStats {
    let d = directed_distances(from, to);
    stats(d.iter().copied(), d.len())
}

/// The distance of every distinct, finite vertex of `from` to the surface
/// of `to`, m, in first-appearance order (infinite when `to` has no finite
/// triangle).
pub fn directed_distances(from: &[Tri], to: &[Tri]) -> Vec<f64> {
    let points = distinct_vertices(from);
    let index = BucketGrid::new(to);
    points.par_iter().map(|&p| index.distance(p)).collect()
}

fn stats(d: impl Iterator<Item = f64>, n: usize) -> DistanceStats {
    if n == 0 {
        return DistanceStats { max_m: 0.0, rms_m: 0.0, mean_m: 0.0 };
    }
    let (mut max, mut sum, mut sum2) = (0.0f64, 0.0, 0.0);
    for x in d {
        max = max.max(x);
        sum += x;
        sum2 += x * x;
    }
    let n = n as f64;
    DistanceStats { max_m: max, rms_m: (sum2 / n).sqrt(), mean_m: sum / n }
}

fn finite(p: &[f64; 3]) -> bool {
    p.iter().all(|c| c.is_finite())
}

fn distinct_vertices(mesh: &[Tri]) -> Vec<[f64; 3]> {
    let mut seen = HashSet::with_capacity(mesh.len());
    let mut out = Vec::with_capacity(mesh.len() / 2 + 3);
    for p in mesh.iter().flatten().filter(|p| finite(p)) {
        // +0.0 and -0.0 are the same vertex.
        let key = p.map(|c| (c + 0.0).to_bits());
        if seen.insert(key) {
            out.push(*p);
        }
    }
    out
}

/// Most buckets per triangle on average (bounds the memory of very
/// elongated meshes and of meshes with a few huge triangles).
const MAX_BUCKETS_PER_TRIANGLE: usize = 8;

/// Triangles binned into cubic buckets of edge `size` from `lo`.
struct BucketGrid<'a> {
    tris: Vec<&'a Tri>,
    lo: [f64; 3],
    /// The far corner of the last buckets: `lo + n * size`.
    hi: [f64; 3],
    size: f64,
    n: [usize; 3],
    /// Bucket `b` holds `items[start[b]..start[b + 1]]`.
    start: Vec<usize>,
    items: Vec<u32>,
}

impl<'a> BucketGrid<'a> {
    fn new(mesh: &'a [Tri]) -> Self {
        let tris: Vec<&Tri> = mesh.iter().filter(|t| t.iter().all(finite)).collect();
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        let mut edge_sum = 0.0;
        for t in &tris {
            let (tlo, thi) = tri_box(t);
            for a in 0..3 {
                lo[a] = lo[a].min(tlo[a]);
                hi[a] = hi[a].max(thi[a]);
            }
            edge_sum += (0..3).map(|a| thi[a] - tlo[a]).fold(0.0, f64::max);
        }
        if tris.is_empty() {
            return Self { tris, lo: [0.0; 3], hi: [0.0; 3], size: 1.0, n: [0; 3], start: vec![0], items: Vec::new() };
        }
        let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max);
        // Buckets about twice the typical triangle: a handful of triangles each.
        let mut size = 2.0 * edge_sum / tris.len() as f64;
        if !(size > 0.0 && size.is_finite()) {
            size = if extent > 0.0 { extent } else { 1.0 };
        }
        let cap = MAX_BUCKETS_PER_TRIANGLE * tris.len() + 64;
        let count = |size: f64| -> [usize; 3] {
            [0, 1, 2].map(|a| (((hi[a] - lo[a]) / size).floor() as usize).saturating_add(1).min(1 << 20))
        };
        let mut n = count(size);
        while n.iter().try_fold(1usize, |acc, &k| acc.checked_mul(k)).is_none_or(|total| total > cap) {
            size *= 2.0;
            n = count(size);
        }
        let far = [0, 1, 2].map(|a| lo[a] + n[a] as f64 * size);
        let mut grid = Self { tris, lo, hi: far, size, n, start: Vec::new(), items: Vec::new() };
        let buckets = n[0] * n[1] * n[2];
        // Two passes (count, fill): one flat array instead of a Vec per bucket.
        let mut counts = vec![0usize; buckets + 1];
        for t in &grid.tris {
            grid.for_each_bucket(t, |b| counts[b + 1] += 1);
        }
        for b in 0..buckets {
            counts[b + 1] += counts[b];
        }
        let mut fill = counts.clone();
        let mut items = vec![0u32; counts[buckets]];
        for (i, t) in grid.tris.iter().enumerate() {
            grid.for_each_bucket(t, |b| {
                items[fill[b]] = i as u32;
                fill[b] += 1;
            });
        }
        grid.start = counts;
        grid.items = items;
        grid
    }

    /// The bucket index along axis `a` of coordinate `x`, clamped to the grid.
    fn cell(&self, a: usize, x: f64) -> usize {
        let f = ((x - self.lo[a]) / self.size).floor();
        if f <= 0.0 {
            0
        } else {
            (f as usize).min(self.n[a] - 1)
        }
    }

    fn for_each_bucket(&self, t: &Tri, mut visit: impl FnMut(usize)) {
        let (tlo, thi) = tri_box(t);
        let (i0, j0, k0) = (self.cell(0, tlo[0]), self.cell(1, tlo[1]), self.cell(2, tlo[2]));
        let (i1, j1, k1) = (self.cell(0, thi[0]), self.cell(1, thi[1]), self.cell(2, thi[2]));
        for k in k0..=k1 {
            for j in j0..=j1 {
                for i in i0..=i1 {
                    visit(i + self.n[0] * (j + self.n[1] * k));
                }
            }
        }
    }

    fn scan_bucket(&self, i: isize, j: isize, k: isize, p: [f64; 3], best: &mut f64) {
        let [nx, ny, nz] = self.n.map(|v| v as isize);
        if i < 0 || j < 0 || k < 0 || i >= nx || j >= ny || k >= nz {
            return;
        }
        let b = (i + nx * (j + ny * k)) as usize;
        for &t in &self.items[self.start[b]..self.start[b + 1]] {
            let q = closest_point_on_triangle(p, self.tris[t as usize]);
            let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
            if d2 < *best {
                *best = d2;
            }
        }
    }

    /// Distance from `p` to the nearest triangle, m.
    fn distance(&self, p: [f64; 3]) -> f64 {
        if self.tris.is_empty() {
            return f64::INFINITY;
        }
        let c = [0, 1, 2].map(|a| self.cell(a, p[a]) as isize);
        let rings = self.n.iter().max().copied().unwrap_or(1) as isize;
        let mut best = f64::INFINITY;
        for r in 0..=rings {
            // The shell of buckets at Chebyshev distance r from c, within the grid.
            let span = |a: usize| (c[a] - r).max(0)..=(c[a] + r).min(self.n[a] as isize - 1);
            for k in span(2) {
                for j in span(1) {
                    if (k - c[2]).abs() == r || (j - c[1]).abs() == r {
                        for i in span(0) {
                            self.scan_bucket(i, j, k, p, &mut best);
                        }
                    } else {
                        self.scan_bucket(c[0] - r, j, k, p, &mut best);
                        if r > 0 {
                            self.scan_bucket(c[0] + r, j, k, p, &mut best);
                        }
                    }
                }
            }
            // Every bucket not yet scanned lies in one of the (up to six)
            // slabs of the grid's box beyond a face of the scanned block;
            // stop once the best beats the distance to each of them.
            let mut bound2 = f64::INFINITY;
            for a in 0..3 {
                if c[a] - r > 0 {
                    let mut hi = self.hi;
                    hi[a] = self.lo[a] + (c[a] - r) as f64 * self.size;
                    bound2 = bound2.min(box_distance2(p, self.lo, hi));
                }
                if c[a] + r + 1 < self.n[a] as isize {
                    let mut lo = self.lo;
                    lo[a] = self.lo[a] + (c[a] + r + 1) as f64 * self.size;
                    bound2 = bound2.min(box_distance2(p, lo, self.hi));
                }
            }
            if best <= bound2 {
                break;
            }
        }
        best.sqrt()
    }
}

/// Squared distance from `p` to the box `[lo, hi]` (zero inside).
fn box_distance2(p: [f64; 3], lo: [f64; 3], hi: [f64; 3]) -> f64 {
    (0..3).map(|a| (lo[a] - p[a]).max(p[a] - hi[a]).max(0.0).powi(2)).sum()
}

fn tri_box(t: &Tri) -> ([f64; 3], [f64; 3]) {
    let lo = [0, 1, 2].map(|a| t[0][a].min(t[1][a]).min(t[2][a]));
    let hi = [0, 1, 2].map(|a| t[0][a].max(t[1][a]).max(t[2][a]));
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::heightfield::distance_to_mesh;
    use crate::mesh::triangle::triangulate_height_field;

    fn plane(z: f64, n: usize) -> Vec<Tri> {
        triangulate_height_field(1.0, 1.0, n, n, |_, _| z)
    }

    #[test]
    fn parallel_planes_are_their_gap_apart() {
        let d = 0.125;
        let (a, b) = (plane(0.0, 20), plane(d, 13));
        let s = mesh_distance_stats(&a, &b);
        for v in [s.max_m, s.mean_m, s.rms_m] {
            assert!((v - d).abs() < 1e-12, "{s:?}");
        }
    }

    #[test]
    fn a_mesh_is_zero_from_itself() {
        let a = triangulate_height_field(1.0, 2.0, 17, 23, |x, y| 0.1 * (6.0 * x).sin() * (4.0 * y).cos());
        let s = mesh_distance_stats(&a, &a);
        assert_eq!(s.max_m, 0.0, "{s:?}");
        assert_eq!(s.mean_m, 0.0);
    }

    #[test]
    fn buckets_agree_with_brute_force() {
        let a = triangulate_height_field(1.0, 1.0, 15, 11, |x, y| 0.2 * (5.0 * x + 3.0 * y).sin());
        let b = triangulate_height_field(1.0, 1.0, 9, 14, |x, y| 0.1 + 0.3 * x * y);
        let mut probes = distinct_vertices(&a);
        // Points far outside the target's box as well.
        probes.extend([[5.0, -3.0, 2.0], [-1.0, 0.5, -4.0], [0.5, 0.5, 10.0]]);
        let index = BucketGrid::new(&b);
        for p in probes {
            let (fast, slow) = (index.distance(p), distance_to_mesh(p, &b));
            assert!((fast - slow).abs() <= 1e-14 * slow.max(1.0), "{p:?}: {fast} vs {slow}");
        }
    }

    #[test]
    fn empty_and_non_finite_inputs() {
        let a = plane(0.0, 4);
        assert_eq!(mesh_distance_stats(&[], &[]), DistanceStats { max_m: 0.0, rms_m: 0.0, mean_m: 0.0 });
        assert!(mesh_distance_stats(&a, &[]).max_m.is_infinite());
        let mut b = plane(0.5, 4);
        b.push([[f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        let s = mesh_distance_stats(&a, &b);
        assert!((s.max_m - 0.5).abs() < 1e-12, "{s:?}");
    }

    #[test]
    fn ten_thousand_triangles_each_way_is_fast() {
        let a = triangulate_height_field(1.0, 1.0, 71, 71, |x, y| 0.05 * (9.0 * x).sin() * (7.0 * y).sin());
        let b = triangulate_height_field(1.0, 1.0, 70, 72, |x, y| 0.01 + 0.05 * (9.0 * x).sin() * (7.0 * y).sin());
        assert!(a.len() > 10_000 && b.len() > 10_000);
        let t = std::time::Instant::now();
        let s = mesh_distance_stats(&a, &b);
        let dt = t.elapsed().as_secs_f64();
        assert!(s.max_m < 0.02 && s.mean_m > 0.0, "{s:?}");
        // Generous for debug builds and loaded machines; release takes milliseconds.
        assert!(dt < 5.0, "{dt} s");
    }
}
