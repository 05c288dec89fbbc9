//! Triangle-mesh floors: the solid below a triangulated surface as exact
//! cut-cell metal fractions, the surface height on a raster, and the
//! distance to the mesh (for "no particle below the floor" checks).

use crate::mesh::triangle::{closest_point_on_triangle, Tri};
use crate::mesh::vector::{cross, dot, norm, sub};
use crate::mesh::Grid;

/// Distance from `p` to the nearest triangle, m (infinite for no triangles).
pub fn distance_to_mesh(p: [f64; 3], mesh: &[Tri]) -> f64 {
    mesh.iter()
        .map(|t| {
            let q = closest_point_on_triangle(p, t);
            dot(sub(p, q), sub(p, q))
        })
        .fold(f64::INFINITY, f64::min)
        .sqrt()
}

/// The plane of a triangle as z = gx x + gy y + z0, or `None` when it is
/// vertical (no area seen from above). Also the sign of its normal's z
/// (counter-clockwise vertices seen from the normal side).
fn plane(t: &Tri) -> Option<(f64, f64, f64, f64)> {
    let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
    let len = norm(n);
    if len == 0.0 || n[2].abs() < 1e-12 * len {
        return None;
    }
    let (gx, gy) = (-n[0] / n[2], -n[1] / n[2]);
    let z0 = t[0][2] - gx * t[0][0] - gy * t[0][1];
    Some((gx, gy, z0, n[2].signum()))
}

/// Keep the part of a convex polygon where `g >= 0` (`g` linear).
fn clip(poly: &[[f64; 2]], g: impl Fn([f64; 2]) -> f64) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(poly.len() + 2);
    for i in 0..poly.len() {
        let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
        let (gp, gq) = (g(p), g(q));
        if gp >= 0.0 {
            out.push(p);
        }
        if (gp >= 0.0) != (gq >= 0.0) {
            let s = gp / (gp - gq);
            out.push([p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])]);
        }
    }
    out
}

/// Area and centroid of a polygon (either orientation; area >= 0).
fn area_centroid(poly: &[[f64; 2]]) -> (f64, [f64; 2]) {
    if poly.len() < 3 {
        return (0.0, [0.0, 0.0]);
    }
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..poly.len() {
        let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
        let w = p[0] * q[1] - q[0] * p[1];
        a += w;
        cx += (p[0] + q[0]) * w;
        cy += (p[1] + q[1]) * w;
    }
    if a == 0.0 {
        return (0.0, [0.0, 0.0]);
    }
    (0.5 * a.abs(), [cx / (3.0 * a), cy / (3.0 * a)])
}

/// Metal fraction of the solid below a triangulated surface: for each cell,
/// the exact volume between the cell's bottom and the surface, summed over
/// triangles with the sign of their normal's z (a surface with overhangs
/// counts right, as long as the solid extends down out of the box). Parts
/// of triangles outside the grid's x-y extent are ignored. Values are
/// clamped to [0, 1] only against rounding.
pub fn solid_below_mesh(grid: &Grid, mesh: &[Tri]) -> Vec<f64> {
    let h = grid.cell_size;
    let mut vol = vec![0.0; grid.cells()];
    for t in mesh {
        let Some((gx, gy, z0, sign)) = plane(t) else { continue };
        let f = |p: [f64; 2]| gx * p[0] + gy * p[1] + z0;
        let tri2 = [[t[0][0], t[0][1]], [t[1][0], t[1][1]], [t[2][0], t[2][1]]];
        let xs = tri2.iter().map(|p| p[0]);
        let ys = tri2.iter().map(|p| p[1]);
        let (x_lo, x_hi) = (xs.clone().fold(f64::INFINITY, f64::min), xs.fold(f64::NEG_INFINITY, f64::max));
        let (y_lo, y_hi) = (ys.clone().fold(f64::INFINITY, f64::min), ys.fold(f64::NEG_INFINITY, f64::max));
        let i0 = ((x_lo / h).floor().max(0.0)) as usize;
        let i1 = ((x_hi / h).ceil().min(grid.nx as f64)) as usize;
        let j0 = ((y_lo / h).floor().max(0.0)) as usize;
        let j1 = ((y_hi / h).ceil().min(grid.ny as f64)) as usize;
        for j in j0..j1 {
            for i in i0..i1 {
                let (xa, xb, ya, yb) = (i as f64 * h, (i + 1) as f64 * h, j as f64 * h, (j + 1) as f64 * h);
                let mut q = clip(&tri2, |p| p[0] - xa);
                q = clip(&q, |p| xb - p[0]);
                q = clip(&q, |p| p[1] - ya);
                q = clip(&q, |p| yb - p[1]);
                let (area, _) = area_centroid(&q);
                if area <= 0.0 {
                    continue;
                }
                let zs: Vec<f64> = q.iter().map(|&p| f(p)).collect();
                let z_min = zs.iter().cloned().fold(f64::INFINITY, f64::min);
                let z_max = zs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                let k_full = ((z_min / h).floor().clamp(0.0, grid.nz as f64)) as usize;
                for k in 0..k_full {
                    vol[grid.index(i, j, k)] += sign * area * h;
                }
                let k_top = ((z_max / h).ceil().clamp(0.0, grid.nz as f64)) as usize;
                for k in k_full..k_top {
                    let (za, zb) = (k as f64 * h, (k + 1) as f64 * h);
                    let above = clip(&q, |p| f(p) - zb);
                    let mid = clip(&clip(&q, |p| zb - f(p)), |p| f(p) - za);
                    let (a_top, _) = area_centroid(&above);
                    let (a_mid, c_mid) = area_centroid(&mid);
                    let v = a_top * h + if a_mid > 0.0 { a_mid * (f(c_mid) - za) } else { 0.0 };
                    vol[grid.index(i, j, k)] += sign * v;
                }
            }
        }
    }
    let cell = grid.cell_volume();
    vol.iter().map(|v| (v / cell).clamp(0.0, 1.0)).collect()
}

/// The surface height on an `nx` x `ny` raster of column centres over
/// [0, lx] x [0, ly] (x fastest): the highest upward-facing triangle above
/// each column centre, or `f64::NAN` where none covers it.
pub fn mesh_heights(mesh: &[Tri], lx: f64, ly: f64, nx: usize, ny: usize) -> Vec<f64> {
    let mut top = vec![f64::NAN; nx * ny];
    let (hx, hy) = (lx / nx as f64, ly / ny as f64);
    for t in mesh {
        let Some((gx, gy, z0, _)) = plane(t) else { continue };
        let xs = t.iter().map(|p| p[0]);
        let ys = t.iter().map(|p| p[1]);
        let (x_lo, x_hi) = (xs.clone().fold(f64::INFINITY, f64::min), xs.fold(f64::NEG_INFINITY, f64::max));
        let (y_lo, y_hi) = (ys.clone().fold(f64::INFINITY, f64::min), ys.fold(f64::NEG_INFINITY, f64::max));
        let i0 = ((x_lo / hx - 0.5).ceil().max(0.0)) as usize;
        let i1 = ((x_hi / hx - 0.5).floor().min(nx as f64 - 1.0)).max(-1.0) as isize;
        let j0 = ((y_lo / hy - 0.5).ceil().max(0.0)) as usize;
        let j1 = ((y_hi / hy - 0.5).floor().min(ny as f64 - 1.0)).max(-1.0) as isize;
        for j in j0 as isize..=j1 {
            for i in i0 as isize..=i1 {
                let p = [(i as f64 + 0.5) * hx, (j as f64 + 0.5) * hy];
                if inside(p, t) {
                    let z = gx * p[0] + gy * p[1] + z0;
                    let slot = &mut top[i as usize + nx * j as usize];
                    if slot.is_nan() || z > *slot {
                        *slot = z;
                    }
                }
            }
        }
    }
    top
}

/// The height of the highest triangle whose x-y projection contains
/// (x, y), m, or `None` where no (non-vertical) triangle covers it.
pub fn mesh_height_at(mesh: &[Tri], x: f64, y: f64) -> Option<f64> {
    mesh.iter()
        .filter(|t| inside([x, y], t))
        .filter_map(|t| plane(t).map(|(gx, gy, z0, _)| gx * x + gy * y + z0))
        .fold(None, |m: Option<f64>, z| Some(m.map_or(z, |m| m.max(z))))
}

/// Whether the x-y projection of `t` contains `p` (edges included).
fn inside(p: [f64; 2], t: &Tri) -> bool {
    let s = |a: [f64; 3], b: [f64; 3]| (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
    let (d1, d2, d3) = (s(t[0], t[1]), s(t[1], t[2]), s(t[2], t[0]));
    let neg = d1 < 0.0 || d2 < 0.0 || d3 < 0.0;
    let pos = d1 > 0.0 || d2 > 0.0 || d3 > 0.0;
    !(neg && pos)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::triangle::triangulate_height_field;

    #[test]
    fn a_flat_mesh_gives_the_substrate_alpha() {
        let grid = Grid { nx: 6, ny: 5, nz: 8, cell_size: 1e-6 };
        let mesh = triangulate_height_field(6e-6, 5e-6, 3, 2, |_, _| 3.25e-6);
        let a = solid_below_mesh(&grid, &mesh);
        let b = super::super::substrate_alpha(&grid, 3.25e-6);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-12, "{x} {y}");
        }
    }

    #[test]
    fn a_bumpy_mesh_holds_the_volume_under_its_triangles() {
        let (lx, ly) = (20e-6, 14e-6);
        let grid = Grid { nx: 20, ny: 14, nz: 12, cell_size: 1e-6 };
        let hf = |x: f64, y: f64| {
            5e-6 + 2e-6 * (x / lx * std::f64::consts::TAU).sin() * (y / ly * std::f64::consts::TAU).cos()
        };
        let mesh = triangulate_height_field(lx, ly, 13, 9, hf);
        let a = solid_below_mesh(&grid, &mesh);
        let metal: f64 = a.iter().sum::<f64>() * grid.cell_volume();
        // Exact volume under a planar triangle: projected area times mean vertex height.
        let exact: f64 = mesh
            .iter()
            .map(|t| {
                let ar = 0.5 * ((t[1][0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[2][0] - t[0][0]) * (t[1][1] - t[0][1]));
                ar * (t[0][2] + t[1][2] + t[2][2]) / 3.0
            })
            .sum();
        assert!((metal / exact - 1.0).abs() < 1e-12, "{metal} vs {exact}");
        assert!(a.iter().all(|&x| (0.0..=1.0).contains(&x)));
        let h = mesh_heights(&mesh, lx, ly, 40, 28);
        assert!(h.iter().all(|z| z.is_finite() && (2.9e-6..7.1e-6).contains(z)));
    }

    #[test]
    fn closest_points_on_face_edge_and_vertex() {
        let t: Tri = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let near = |a: [f64; 3], b: [f64; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-15);
        assert!(near(closest_point_on_triangle([0.2, 0.2, 1.0], &t), [0.2, 0.2, 0.0]));
        assert!(near(closest_point_on_triangle([0.5, -1.0, 0.0], &t), [0.5, 0.0, 0.0]));
        assert_eq!(closest_point_on_triangle([-1.0, -1.0, 2.0], &t), [0.0, 0.0, 0.0]);
        let q = closest_point_on_triangle([1.0, 1.0, 0.0], &t);
        assert!((q[0] - 0.5).abs() < 1e-15 && (q[1] - 0.5).abs() < 1e-15);
        assert!((distance_to_mesh([0.2, 0.2, 3.0], &[t]) - 3.0).abs() < 1e-15);
    }
}
