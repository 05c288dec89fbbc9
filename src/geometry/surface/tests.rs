use std::f64::consts::PI;

use super::march::{symmetric_tets, KUHN};
use super::*;
use crate::geometry::alpha::add_spheres;
use crate::mesh::vector::{cross, dot, norm, sub};

const H: f64 = 1e-6;

fn cube_grid(n: usize) -> Grid {
    Grid { nx: n, ny: n, nz: n, cell_size: H }
}

/// A distance-like field: 0.5 at distance 0 from the interface, slope
/// 1/(4h) (so no lattice edge crossing the interface sees a clamped value),
/// metal where `signed(x) < 0`.
fn field(grid: &Grid, signed: impl Fn([f64; 3]) -> f64) -> Vec<f64> {
    let mut alpha = vec![0.0; grid.cells()];
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let d = signed(grid.centre(i, j, k));
                alpha[grid.index(i, j, k)] = (0.5 - d / (4.0 * grid.cell_size)).clamp(0.0, 1.0);
            }
        }
    }
    alpha
}

fn sphere_case(n: usize, r: f64) -> (Surface, [f64; 3]) {
    let grid = cube_grid(n);
    let l = n as f64 * H;
    let c = [0.5 * l + 0.13 * H, 0.5 * l + 0.27 * H, 0.5 * l - 0.41 * H];
    let alpha = field(&grid, |x| norm(sub(x, c)) - r);
    (isosurface(&grid, &alpha, &SurfaceOptions::closed(0.0)).expect("surface"), c)
}

#[test]
fn kuhn_tetrahedra_are_positive_and_fill_the_cube() {
    let off = |c: u8| [(c & 1) as f64, ((c >> 1) & 1) as f64, ((c >> 2) & 1) as f64];
    let mut total = 0.0;
    for t in &KUHN {
        let [a, b, c, d] = t.map(off);
        let det = dot(sub(b, a), cross(sub(c, a), sub(d, a)));
        assert!(det > 0.0, "{t:?}");
        total += det / 6.0;
    }
    assert!((total - 1.0).abs() < 1e-15);
}

#[test]
fn symmetric_tetrahedra_are_positive_and_fill_the_cube() {
    let off = |l: u8| [(l % 3) as f64 * 0.5, ((l / 3) % 3) as f64 * 0.5, (l / 9) as f64 * 0.5];
    let mut total = 0.0;
    for t in &symmetric_tets() {
        let [a, b, c, d] = t.map(off);
        let det = dot(sub(b, a), cross(sub(c, a), sub(d, a)));
        assert!(det > 0.0, "{t:?}");
        total += det / 6.0;
        // Body centre, a face centre, two corners.
        assert_eq!(t[0], 13);
        assert_eq!(t[2..].iter().filter(|&&l| [l % 3, (l / 3) % 3, l / 9].iter().all(|&o| o != 1)).count(), 2);
    }
    assert!((total - 1.0).abs() < 1e-15);
}

/// Measured volume error of the distance-field sphere: -0.50 (h/R)^2 for any
/// centre offset and either scheme (-7.8e-3 at R = 8h, -5.0e-3 at 10h,
/// -3.47e-3 at 12h, -1.25e-3 at 20h): the piecewise-linear interpolant of a
/// convex distance lies above it, so the vertices sit slightly inside the
/// sphere, and the triangles are chords. Area error, symmetric (Kuhn):
/// -4.2e-3 (-4.0e-3) at 8h, -2.7e-3 (-2.6e-3) at 10h, -1.9e-3 (-1.8e-3) at
/// 12h, -6.8e-4 (-6.4e-4) at 20h; 38784 (16232) triangles at 12h.
#[test]
fn sphere_from_distance_field() {
    let r = 12.0 * H;
    let (s, c) = sphere_case(32, r);
    let v_exact = 4.0 / 3.0 * PI * r.powi(3);
    let a_exact = 4.0 * PI * r * r;
    let ev = s.enclosed_volume() / v_exact - 1.0;
    let ea = s.area() / a_exact - 1.0;
    eprintln!("sphere R=12h: volume error {ev:.3e}, area error {ea:.3e}, {} triangles", s.triangles.len());
    assert!(ev.abs() < 5e-3, "volume error {ev}");
    assert!(ea.abs() < 1e-2, "area error {ea}");
    assert_eq!(s.edge_report(), EdgeReport::default());
    assert!(s.is_watertight());
    assert_eq!(s.euler_characteristic(), 2);
    assert_eq!(s.components().len(), 1);
    // Normals point outwards (metal inside the sphere, gas outside).
    for t in 0..s.triangles.len() {
        let [a, b, cc] = s.triangle(t);
        let centroid = [(a[0] + b[0] + cc[0]) / 3.0, (a[1] + b[1] + cc[1]) / 3.0, (a[2] + b[2] + cc[2]) / 3.0];
        let n = s.area_vector(t);
        assert!(dot(n, sub(centroid, c)) > 0.0);
    }
    let (lo, hi) = s.bounding_box().expect("vertices");
    assert!(lo.iter().zip(&hi).all(|(a, b)| b - a < 2.0 * r && b - a > 1.9 * r));
}

/// Area error at R = 8h, 16h, 32h (same R, h halving). Measured (symmetric):
/// 4.25e-3, 1.06e-3, 2.65e-4, order 2.00 (Kuhn: also about 4x per halving).
#[test]
fn sphere_area_converges() {
    let r = 8.0 * H;
    let a_exact = 4.0 * PI * r * r;
    let mut errors = Vec::new();
    for refine in [1usize, 2, 4] {
        let h = H / refine as f64;
        let n = (2.0 * r / h).ceil() as usize + 6;
        let grid = Grid { nx: n, ny: n, nz: n, cell_size: h };
        let l = n as f64 * h;
        let c = [0.5 * l + 0.13 * h, 0.5 * l + 0.27 * h, 0.5 * l - 0.41 * h];
        let alpha = field(&grid, |x| norm(sub(x, c)) - r);
        let s = isosurface(&grid, &alpha, &SurfaceOptions::closed(0.0)).expect("surface");
        assert!(s.is_watertight());
        errors.push((s.area() / a_exact - 1.0).abs());
    }
    let orders: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("sphere area errors {errors:?}, orders {orders:?}");
    assert!(orders.iter().all(|&o| o > 1.0), "orders {orders:?}");
}

/// Exact cut-cell volume fractions of a sphere. The 0.5 contour of cell
/// fractions is biased inwards more than that of a distance field: a cube
/// centred on a convex surface holds less than half metal, and the fraction
/// profile across the interface saturates within about one cell, so linear
/// interpolation between cell values is not exact even for a plane.
/// Measured volume errors (Kuhn) over four centre offsets: -0.67 % to
/// -0.92 % at R = 10h (-0.73 % for the offset here), -0.47 % to -0.64 % at
/// 12h, -0.15 % to -0.21 % at 20h: second order, about -0.75 (h/R)^2, against
/// -0.50 (h/R)^2 for a distance field; the symmetric scheme gives -0.77 % at
/// 10h and -0.19 % at 20h for the offset here. Area errors: +1.5 % at 10h and
/// +1.8 % at 20h symmetric (Kuhn: +5.4 % and +5.7 %): the contour of a VOF
/// field is terraced at the cell scale, so the area does not converge (use a
/// smoothed field when area matters).
#[test]
fn sphere_from_exact_vof() {
    let mut errors = Vec::new();
    for (n, r_cells) in [(28usize, 10.0), (48, 20.0)] {
        let grid = cube_grid(n);
        let l = n as f64 * H;
        let r = r_cells * H;
        let c = [0.5 * l + 0.13 * H, 0.5 * l + 0.27 * H, 0.5 * l - 0.41 * H];
        let mut alpha = vec![0.0; grid.cells()];
        add_spheres(&grid, &[c], &[r], &mut alpha);
        let s = isosurface(&grid, &alpha, &SurfaceOptions::closed(0.0)).expect("surface");
        let ev = s.enclosed_volume() / (4.0 / 3.0 * PI * r.powi(3)) - 1.0;
        let ea = s.area() / (4.0 * PI * r * r) - 1.0;
        eprintln!("VOF sphere R={r_cells}h: volume error {ev:.3e}, area error {ea:.3e}");
        assert!(s.is_watertight());
        errors.push(ev);
    }
    assert!(errors[0] < 0.0 && errors[0] > -1e-2, "R = 10h volume error {}", errors[0]);
    assert!(errors[1] < 0.0 && errors[1] > -2.5e-3, "R = 20h volume error {}", errors[1]);
    let order = (errors[0] / errors[1]).log2();
    assert!(order > 1.5, "order {order}");
}

/// Measured volume errors (either scheme): -0.667 % at R = 12h, r = 5h and
/// -0.167 % at R = 24h, r = 10h (second order; the bias is set by the small radius,
/// see the sphere). 0.5 % at r = 5h is out of reach of linear interpolation
/// on this field, so the coarse case is checked at 0.8 % and the fine one at
/// 0.25 %.
#[test]
fn torus_volume_and_genus() {
    for (scale, tol) in [(1usize, 8e-3), (2, 2.5e-3)] {
        let (rr, r) = (12.0 * H * scale as f64, 5.0 * H * scale as f64);
        let (nxy, nz) = (36 * scale, 14 * scale);
        let grid = Grid { nx: nxy, ny: nxy, nz, cell_size: H };
        let c = [nxy as f64 * 0.5 * H + 0.11 * H, nxy as f64 * 0.5 * H - 0.23 * H, nz as f64 * 0.5 * H + 0.07 * H];
        let alpha = field(&grid, |x| {
            let p = sub(x, c);
            let q = (p[0] * p[0] + p[1] * p[1]).sqrt() - rr;
            (q * q + p[2] * p[2]).sqrt() - r
        });
        let s = isosurface(&grid, &alpha, &SurfaceOptions::closed(0.0)).expect("surface");
        let ev = s.enclosed_volume() / (2.0 * PI * PI * rr * r * r) - 1.0;
        eprintln!("torus R={}h r={}h: volume error {ev:.3e}", 12 * scale, 5 * scale);
        assert!(ev.abs() < tol, "volume error {ev}");
        assert_eq!(s.edge_report(), EdgeReport::default());
        assert_eq!(s.euler_characteristic(), 0);
        assert_eq!(s.components().len(), 1);
    }
}

/// Volume of the closed-mode surface of a box full of metal: the faces lie
/// exactly on the box faces, but box edges are cut. Kuhn: the six box edges
/// whose direction is not matched by the Kuhn diagonal are cut by a
/// 45-degree chamfer of legs h/2 (cross-section h^2/8), which removes
/// `h^3 ((nx + ny + nz) - 1) / 4`. Symmetric: all twelve edges lose a
/// cross-section h^2/12 (the contour runs from the two box faces through the
/// point h/6, h/6 from the edge on the body-centre diagonal), and the
/// corners give back `8 h^3 / 21` (measured), which removes
/// `h^3 ((nx + ny + nz) / 3 - 8 / 21)`.
fn full_box_volume(grid: &Grid, tetrahedra: Tetrahedra) -> f64 {
    let [lx, ly, lz] = grid.extent();
    let n = (grid.nx + grid.ny + grid.nz) as f64;
    let removed = match tetrahedra {
        Tetrahedra::Kuhn6 => (n - 1.0) / 4.0,
        Tetrahedra::Symmetric24 => n / 3.0 - 8.0 / 21.0,
    };
    lx * ly * lz - grid.cell_size.powi(3) * removed
}

/// Both schemes. The symmetric scheme puts face and body centres exactly at
/// 0.5 between a metal cell and the pad (mean of 1, 1, 0, 0), so the box
/// faces carry zero-area triangles (counted, harmless).
#[test]
fn full_box_faces_lie_on_the_box() {
    for ((nx, ny, nz), tetrahedra) in
        [(5, 4, 3), (10, 8, 6)].into_iter().flat_map(|d| [(d, Tetrahedra::Kuhn6), (d, Tetrahedra::Symmetric24)])
    {
        let grid = Grid { nx, ny, nz, cell_size: H };
        let opts = SurfaceOptions { tetrahedra, ..SurfaceOptions::closed(0.0) };
        let s = isosurface(&grid, &vec![1.0; grid.cells()], &opts).expect("surface");
        let [lx, ly, lz] = grid.extent();
        assert!((s.enclosed_volume() / full_box_volume(&grid, tetrahedra) - 1.0).abs() < 1e-12, "{tetrahedra:?}");
        assert!(s.is_watertight());
        assert_eq!(s.euler_characteristic(), 2);
        let (lo, hi) = s.bounding_box().expect("vertices");
        assert_eq!(lo, [0.0; 3]);
        assert!((hi[0] - lx).abs() < 1e-18 && (hi[1] - ly).abs() < 1e-18 && (hi[2] - lz).abs() < 1e-18);
        // Every vertex is on the box surface, except (symmetric scheme) on
        // the chamfers of the box edges, within h/2 of two faces.
        for v in &s.vertices {
            let on = (0..3).any(|a| v[a] == lo[a] || (v[a] - [lx, ly, lz][a]).abs() < 1e-18);
            let near = (0..3).filter(|&a| v[a] <= 0.5 * H || v[a] >= [lx, ly, lz][a] - 0.5 * H).count() >= 2;
            assert!(on || (tetrahedra == Tetrahedra::Symmetric24 && near), "{v:?}");
        }
    }
}

fn floor_plane(n_hat: [f64; 3], c0: f64, grid: &Grid) -> Surface {
    let h = grid.cell_size;
    // Linear in space (unclamped), metal below the plane; extends analytically
    // into the periodic ghost layers.
    let sample = |i: isize, j: isize, k: isize| {
        let x = [(i as f64 + 0.5) * h, (j as f64 + 0.5) * h, (k as f64 + 0.5) * h];
        0.5 - (dot(n_hat, x) - c0) / (20.0 * h)
    };
    let opts = SurfaceOptions { z: Side::Pad { low: 5.0, high: -5.0 }, ..SurfaceOptions::floor() };
    isosurface_with(grid, &sample, &opts).expect("surface")
}

#[test]
fn tilted_plane_floor_mode_is_exact() {
    let raw = [0.3, 0.2, 0.93];
    let n_hat = raw.map(|v| v / norm(raw));
    let grid = Grid { nx: 17, ny: 13, nz: 20, cell_size: H };
    let [lx, ly, _] = grid.extent();
    let c0 = dot(n_hat, [0.5 * lx, 0.5 * ly, 10.3 * H]);
    let s = floor_plane(n_hat, c0, &grid);
    let area = s.area();
    let exact = lx * ly / n_hat[2];
    assert!((area / exact - 1.0).abs() < 1e-9, "area {area} vs {exact}");
    for v in &s.vertices {
        assert!((dot(n_hat, *v) - c0).abs() < 1e-12 * H, "{v:?}");
        assert!(v[0] >= 0.0 && v[0] <= lx && v[1] >= 0.0 && v[1] <= ly);
    }
    let rep = s.edge_report_excluding_box(lx, ly);
    assert_eq!(rep.boundary_edges, 0);
    assert_eq!(rep.non_manifold_edges, 0);
    assert_eq!(rep.inconsistent_orientation_edges, 0);
    assert_eq!(rep.degenerate_triangles, 0);
    assert!(rep.boundary_edges_on_box_sides > 0);
    for t in 0..s.triangles.len() {
        let n = s.area_vector(t);
        assert!(dot(n, n_hat) > 0.99 * norm(n), "normal {n:?}");
    }
    // Projected area tiles the box exactly once.
    let projected: f64 = (0..s.triangles.len()).map(|t| 0.5 * s.area_vector(t)[2]).sum();
    assert!((projected / (lx * ly) - 1.0).abs() < 1e-9);
}

fn sines(grid: &Grid, shift: (usize, usize)) -> Vec<f64> {
    let [lx, ly, lz] = grid.extent();
    let mut alpha = vec![0.0; grid.cells()];
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let x = grid.centre((i + grid.nx - shift.0) % grid.nx, (j + grid.ny - shift.1) % grid.ny, k);
                let (u, v) = (2.0 * PI * x[0] / lx, 2.0 * PI * x[1] / ly);
                let height =
                    0.45 * lz + 3.0 * H * u.sin() + 2.0 * H * (2.0 * v + 0.3).cos() + 1.5 * H * (u + 3.0 * v).sin();
                // Strictly decreasing in z, inside (0, 1).
                alpha[grid.index(i, j, k)] = 1.0 / (1.0 + ((x[2] - height) / (1.7 * H)).exp());
            }
        }
    }
    alpha
}

#[test]
fn floor_mode_on_a_periodic_height_field() {
    let grid = Grid { nx: 24, ny: 20, nz: 16, cell_size: H };
    let [lx, ly, _] = grid.extent();
    let s = isosurface(&grid, &sines(&grid, (0, 0)), &SurfaceOptions::floor()).expect("surface");
    let rep = s.edge_report_excluding_box(lx, ly);
    assert_eq!(rep.boundary_edges, 0, "{rep:?}");
    assert_eq!(rep.non_manifold_edges, 0);
    assert_eq!(rep.inconsistent_orientation_edges, 0);
    assert_eq!(rep.degenerate_triangles, 0);
    assert_eq!(s.components().len(), 1);
    // Single-valued height: every triangle faces up (gas above), and the
    // projections cover the box exactly once.
    let mut projected = 0.0;
    for t in 0..s.triangles.len() {
        let n = s.area_vector(t);
        assert!(n[2] > 0.0, "triangle {t} faces down: {n:?}");
        projected += 0.5 * n[2];
    }
    assert!((projected / (lx * ly) - 1.0).abs() < 1e-9, "projected {projected}");
    let (lo, hi) = s.bounding_box().expect("vertices");
    assert!(lo[0] == 0.0 && lo[1] == 0.0 && hi[0] == lx && hi[1] == ly);
    // The cut loops on opposite box sides match, so the sheet tiles.
    for (axis, l) in [(0usize, lx), (1, ly)] {
        let side = |value: f64| {
            let mut pts: Vec<[f64; 2]> =
                s.vertices.iter().filter(|v| v[axis] == value).map(|v| [v[1 - axis], v[2]]).collect();
            pts.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
            pts
        };
        let (low, high) = (side(0.0), side(l));
        assert!(!low.is_empty());
        assert_eq!(low.len(), high.len());
        for (a, b) in low.iter().zip(&high) {
            assert!((a[0] - b[0]).abs() < 1e-12 * H && (a[1] - b[1]).abs() < 1e-12 * H, "{a:?} vs {b:?}");
        }
    }
    // Shifting the field by whole cells shifts the periodic surface: same area.
    let shifted = isosurface(&grid, &sines(&grid, (5, 3)), &SurfaceOptions::floor()).expect("surface");
    assert!((shifted.area() / s.area() - 1.0).abs() < 1e-9, "{} vs {}", shifted.area(), s.area());
    // And the STL carries the same triangles.
    assert_eq!(s.to_stl("floor").triangles.len(), s.triangles.len());
}

#[test]
fn closed_pore_has_two_components() {
    let n = 32;
    let grid = cube_grid(n);
    let l = n as f64 * H;
    let r = 12.0 * H;
    let c = [0.5 * l + 0.21 * H, 0.5 * l - 0.17 * H, 0.5 * l + 0.09 * H];
    // Metal everywhere except a spherical hole.
    let alpha = field(&grid, |x| r - norm(sub(x, c)));
    let s = isosurface(&grid, &alpha, &SurfaceOptions::closed(0.0)).expect("surface");
    assert!(s.is_watertight());
    let comps = s.components();
    assert_eq!(comps.len(), 2);
    let parts: Vec<Surface> = comps.iter().map(|c| s.extract(c)).collect();
    let vols: Vec<f64> = parts.iter().map(Surface::enclosed_volume).collect();
    let (outer, inner) = if vols[0] > vols[1] { (vols[0], vols[1]) } else { (vols[1], vols[0]) };
    let box_v = full_box_volume(&grid, Tetrahedra::default());
    let hole = 4.0 / 3.0 * PI * r.powi(3);
    assert!((outer / box_v - 1.0).abs() < 1e-12);
    assert!(inner < 0.0);
    assert!((-inner / hole - 1.0).abs() < 5e-3, "hole volume error {}", -inner / hole - 1.0);
    assert!(((s.enclosed_volume() - (box_v - hole)) / hole).abs() < 5e-3);
    for p in &parts {
        assert!(p.is_watertight());
        assert_eq!(p.euler_characteristic(), 2);
    }
}

#[test]
fn identical_for_any_thread_count() {
    let grid = Grid { nx: 30, ny: 26, nz: 20, cell_size: H };
    let alpha = sines(&grid, (0, 0));
    let run = |threads: usize, opts: SurfaceOptions| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        pool.install(|| isosurface(&grid, &alpha, &opts).expect("surface"))
    };
    let schemes = [Tetrahedra::Kuhn6, Tetrahedra::Symmetric24];
    for opts in schemes.into_iter().flat_map(|tetrahedra| {
        [
            SurfaceOptions { tetrahedra, ..SurfaceOptions::floor() },
            SurfaceOptions { tetrahedra, ..SurfaceOptions::closed(0.0) },
        ]
    }) {
        let (a, b, c) = (run(1, opts), run(2, opts), run(5, opts));
        assert!(!a.triangles.is_empty());
        assert_eq!(a.triangles, b.triangles);
        assert_eq!(a.triangles, c.triangles);
        let bits = |s: &Surface| s.vertices.iter().flat_map(|v| v.map(f64::to_bits)).collect::<Vec<u64>>();
        assert_eq!(bits(&a), bits(&b));
        assert_eq!(bits(&a), bits(&c));
    }
}

#[test]
fn values_at_the_iso_value_keep_the_mesh_manifold() {
    // A field quantised to {0, 0.5, 1}: many samples exactly at iso.
    let grid = cube_grid(12);
    let alpha = field(&grid, |x| norm(sub(x, [6.0 * H; 3])) - 4.0 * H)
        .into_iter()
        .map(|a| (a * 2.0).round() / 2.0)
        .collect::<Vec<_>>();
    let s = isosurface(&grid, &alpha, &SurfaceOptions::closed(0.0)).expect("surface");
    let rep = s.edge_report();
    assert!(rep.is_clean_manifold(), "{rep:?}");
    for c in s.components() {
        assert_eq!(s.extract(&c).euler_characteristic() % 2, 0);
    }
}

#[test]
fn open_sides_leave_the_surface_open() {
    let grid = cube_grid(10);
    let alpha = field(&grid, |x| x[2] - 5.2 * H);
    let opts = SurfaceOptions { x: Side::Open, y: Side::Open, z: Side::Open, ..SurfaceOptions::closed(0.0) };
    let s = isosurface(&grid, &alpha, &opts).expect("surface");
    let rep = s.edge_report();
    assert!(rep.boundary_edges > 0 && rep.non_manifold_edges == 0 && rep.inconsistent_orientation_edges == 0);
    // Plane between the outermost centres: 9h x 9h.
    assert!((s.area() / (81.0 * H * H) - 1.0).abs() < 1e-12);
}

#[test]
fn bad_input_is_reported() {
    let grid = cube_grid(4);
    let opts = SurfaceOptions::closed(0.0);
    assert_eq!(isosurface(&grid, &[0.0; 5], &opts), Err(SurfaceError::LengthMismatch { expected: 64, got: 5 }));
    let mut alpha = vec![0.0; 64];
    assert_eq!(isosurface(&grid, &alpha, &SurfaceOptions { iso: 1.0, ..opts }), Err(SurfaceError::BadIso(1.0)));
    alpha[grid.index(1, 2, 3)] = f64::NAN;
    match isosurface(&grid, &alpha, &opts) {
        Err(SurfaceError::NotFinite { index, i: 1, j: 2, k: 3, value }) => {
            assert_eq!(index, grid.index(1, 2, 3));
            assert!(value.is_nan());
        }
        other => panic!("{other:?}"),
    }
    alpha[grid.index(1, 2, 3)] = 0.0;
    let bad_pad = SurfaceOptions { x: Side::pad(f64::NAN), ..opts };
    assert!(matches!(isosurface(&grid, &alpha, &bad_pad), Err(SurfaceError::BadPad { axis: "x", .. })));
    let empty = Grid { nx: 0, ny: 4, nz: 4, cell_size: H };
    assert!(matches!(isosurface(&empty, &[], &opts), Err(SurfaceError::BadGrid { .. })));
    assert_eq!(isosurface(&grid, &alpha, &opts).expect("empty surface"), Surface::default());
}

/// Timing of a 100 x 100 x 50 field, both schemes (printed; run with
/// `--nocapture`).
#[test]
fn timing_100x100x50() {
    let grid = Grid { nx: 100, ny: 100, nz: 50, cell_size: H };
    let alpha = sines(&grid, (0, 0));
    for tetrahedra in [Tetrahedra::Kuhn6, Tetrahedra::Symmetric24] {
        for (name, opts) in [("floor", SurfaceOptions::floor()), ("closed", SurfaceOptions::closed(0.0))] {
            let opts = SurfaceOptions { tetrahedra, ..opts };
            let t0 = std::time::Instant::now();
            let s = isosurface(&grid, &alpha, &opts).expect("surface");
            let dt = t0.elapsed();
            eprintln!(
                "100x100x50 {name} {tetrahedra:?}: {} triangles, {} vertices in {:.1} ms",
                s.triangles.len(),
                s.vertices.len(),
                dt.as_secs_f64() * 1e3
            );
            let rep = s.edge_report_excluding_box(grid.extent()[0], grid.extent()[1]);
            assert_eq!(rep.boundary_edges, 0);
            assert_eq!(rep.non_manifold_edges + rep.inconsistent_orientation_edges, 0);
        }
    }
}

#[test]
fn simplify_keeps_a_plane_and_its_box_sides() {
    let raw = [0.3, 0.2, 0.93];
    let n_hat = raw.map(|v| v / norm(raw));
    let grid = Grid { nx: 17, ny: 13, nz: 20, cell_size: H };
    let [lx, ly, _] = grid.extent();
    let c0 = dot(n_hat, [0.5 * lx, 0.5 * ly, 10.3 * H]);
    let s = floor_plane(n_hat, c0, &grid);
    let simple = simplify(&s, 1e-3 * H);
    eprintln!("plane: {} -> {} triangles", s.triangles.len(), simple.triangles.len());
    assert!(simple.triangles.len() * 3 < s.triangles.len());
    assert!((simple.area() / s.area() - 1.0).abs() < 1e-9);
    let rep = simple.edge_report_excluding_box(lx, ly);
    assert_eq!(rep.boundary_edges + rep.non_manifold_edges + rep.inconsistent_orientation_edges, 0, "{rep:?}");
    assert_eq!(rep.degenerate_triangles, 0);
    assert_eq!(rep.boundary_edges_on_box_sides, s.edge_report_excluding_box(lx, ly).boundary_edges_on_box_sides);
    for t in 0..simple.triangles.len() {
        let n = simple.area_vector(t);
        assert!(dot(n, n_hat) > 0.999 * norm(n));
    }
    for v in &simple.vertices {
        assert!((dot(n_hat, *v) - c0).abs() < 1e-12 * H);
    }
}

#[test]
fn simplify_respects_the_error_bound_on_a_closed_surface() {
    use crate::geometry::heightfield::distance_to_mesh;
    let (s, _) = sphere_case(24, 8.0 * H);
    let max_error = 0.1 * H;
    let simple = simplify(&s, max_error);
    eprintln!("sphere: {} -> {} triangles", s.triangles.len(), simple.triangles.len());
    assert!(simple.triangles.len() * 2 < s.triangles.len());
    assert_eq!(simple.edge_report(), EdgeReport::default());
    assert_eq!(simple.euler_characteristic(), 2);
    let (orig, simp) = (s.to_triangles(), simple.to_triangles());
    let eps = 1e-9 * H;
    let forward = simple.vertices.iter().map(|&p| distance_to_mesh(p, &orig)).fold(0.0, f64::max);
    let backward = s.vertices.iter().map(|&p| distance_to_mesh(p, &simp)).fold(0.0, f64::max);
    eprintln!("sphere simplify: max distances {:.3e} h / {:.3e} h", forward / H, backward / H);
    assert!(forward <= max_error + eps && backward <= max_error + eps);
    // The volume can move by at most about max_error times the area.
    let dv = simple.enclosed_volume() - s.enclosed_volume();
    eprintln!("sphere simplify: volume change {:.3e} relative", dv / s.enclosed_volume());
    assert!(dv.abs() <= max_error * s.area());
    assert_eq!(simplify(&s, max_error), simple);
}

/// A sphere sunk into a substrate slab (exact VOF fractions, concave neck),
/// closed mode, and its images under an axis reflection and an axis swap.
/// The symmetric scheme commutes with both; Kuhn commutes with the swap
/// (which maps its diagonal onto itself) but not with the reflection.
#[test]
fn symmetric_scheme_commutes_with_mirror_symmetries() {
    let grid = Grid { nx: 20, ny: 20, nz: 16, cell_size: H };
    let mut alpha = vec![0.0; grid.cells()];
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                // Substrate top at z = 5.3 h.
                alpha[grid.index(i, j, k)] = (5.3 - k as f64).clamp(0.0, 1.0);
            }
        }
    }
    add_spheres(&grid, &[[9.7 * H, 10.4 * H, 9.1 * H]], &[4.6 * H], &mut alpha);
    let n = grid.nx;
    let flip = |i: usize, j: usize, k: usize| alpha[grid.index(n - 1 - i, j, k)];
    let swap = |i: usize, j: usize, k: usize| alpha[grid.index(j, i, k)];
    let image = |f: &dyn Fn(usize, usize, usize) -> f64| {
        let mut out = vec![0.0; grid.cells()];
        for k in 0..grid.nz {
            for j in 0..grid.ny {
                for i in 0..grid.nx {
                    out[grid.index(i, j, k)] = f(i, j, k);
                }
            }
        }
        out
    };
    let (flipped, swapped) = (image(&flip), image(&swap));
    let l = grid.extent()[0];
    let moments = |s: &Surface, map: &dyn Fn([f64; 3]) -> [f64; 3]| {
        let mut m = [0.0; 3];
        for v in &s.vertices {
            let v = map(*v);
            for a in 0..3 {
                m[a] += v[a] / H;
            }
        }
        m
    };
    let differs = |a: &Surface, b: &Surface, map: &dyn Fn([f64; 3]) -> [f64; 3]| -> f64 {
        let (ma, mb) = (moments(a, map), moments(b, &|v| v));
        let dm = (0..3).map(|i| (ma[i] - mb[i]).abs()).fold(0.0, f64::max) / a.vertices.len() as f64;
        let da = (a.area() / b.area() - 1.0).abs();
        let dv = (a.enclosed_volume() / b.enclosed_volume() - 1.0).abs();
        let dn = if a.triangles.len() == b.triangles.len() && a.vertices.len() == b.vertices.len() { 0.0 } else { 1.0 };
        dm.max(da).max(dv).max(dn)
    };
    let mirror_x = |v: [f64; 3]| [l - v[0], v[1], v[2]];
    let swap_xy = |v: [f64; 3]| [v[1], v[0], v[2]];
    for tetrahedra in [Tetrahedra::Kuhn6, Tetrahedra::Symmetric24] {
        let opts = SurfaceOptions { tetrahedra, ..SurfaceOptions::closed(0.0) };
        let s = isosurface(&grid, &alpha, &opts).expect("surface");
        let sf = isosurface(&grid, &flipped, &opts).expect("surface");
        let ss = isosurface(&grid, &swapped, &opts).expect("surface");
        assert!(s.is_watertight() && sf.is_watertight() && ss.is_watertight());
        let (ef, es) = (differs(&s, &sf, &mirror_x), differs(&s, &ss, &swap_xy));
        eprintln!("{tetrahedra:?}: reflection mismatch {ef:.3e}, swap mismatch {es:.3e}");
        assert!(es < 1e-12, "{tetrahedra:?} swap {es}");
        match tetrahedra {
            Tetrahedra::Symmetric24 => assert!(ef < 1e-12, "reflection {ef}"),
            Tetrahedra::Kuhn6 => assert!(ef > 1e-6, "reflection {ef}"),
        }
    }
}

/// Spheres sunk into a substrate (exact VOF fractions, concave necks) in
/// floor mode: both schemes give a manifold sheet that is open only on the
/// box sides, with the same enclosed metal to within the interpolation error.
#[test]
fn floor_mode_on_spheres_on_a_substrate() {
    let grid = Grid { nx: 40, ny: 32, nz: 24, cell_size: H };
    let mut alpha = vec![0.0; grid.cells()];
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                alpha[grid.index(i, j, k)] = (7.3 - k as f64).clamp(0.0, 1.0);
            }
        }
    }
    let centres = [[10.2 * H, 9.7 * H, 10.1 * H], [22.5 * H, 12.3 * H, 9.4 * H], [15.1 * H, 22.8 * H, 11.6 * H]];
    add_spheres(&grid, &centres, &[4.1 * H, 3.3 * H, 5.2 * H], &mut alpha);
    let [lx, ly, _] = grid.extent();
    let mut projected_volume = Vec::new();
    for tetrahedra in [Tetrahedra::Kuhn6, Tetrahedra::Symmetric24] {
        let s = isosurface(&grid, &alpha, &SurfaceOptions { tetrahedra, ..SurfaceOptions::floor() }).expect("surface");
        let rep = s.edge_report_excluding_box(lx, ly);
        eprintln!("spheres on substrate {tetrahedra:?}: {} triangles, {rep:?}", s.triangles.len());
        assert_eq!(rep.boundary_edges + rep.non_manifold_edges + rep.inconsistent_orientation_edges, 0, "{rep:?}");
        assert_eq!(s.components().len(), 1);
        // Metal volume under the sheet: sum over triangles of the prism
        // volume z * projected area.
        let v: f64 = (0..s.triangles.len())
            .map(|t| {
                let [a, b, c] = s.triangle(t);
                (a[2] + b[2] + c[2]) / 3.0 * 0.5 * s.area_vector(t)[2]
            })
            .sum();
        projected_volume.push(v);
    }
    let rel = projected_volume[1] / projected_volume[0] - 1.0;
    eprintln!("metal volume under the sheet: symmetric / Kuhn - 1 = {rel:.3e}");
    assert!(rel.abs() < 2e-3, "{rel}");
}
