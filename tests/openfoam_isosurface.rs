//! OpenFOAM's own alpha = 0.5 iso-surface of slmsim fields, read back from
//! the STL postProcess writes: the exact volume fraction of a sphere
//! (vertices within half a cell of the sphere, enclosed volume close to
//! the sphere's), a flat substrate (reproduced exactly, out to the box
//! faces) and a field with no interface (an empty surface).
//!
//! Skipped with a message when OpenFOAM is not installed, except with
//! CI=true, where it fails.

use slmsim::engines::openfoam::env::openfoam_installed;
use slmsim::engines::openfoam::isosurface::{openfoam_isosurface, IsoSurfaceRun};
use slmsim::engines::runner::RunControl;
use slmsim::geometry::alpha::add_spheres;
use slmsim::geometry::mesh_distance::mesh_distance_stats;
use slmsim::geometry::substrate_alpha;
use slmsim::mesh::Grid;

type Tri = [[f64; 3]; 3];

fn have_openfoam(test: &str) -> bool {
    if openfoam_installed() {
        return true;
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{test}: OpenFOAM is required in CI (scripts/test.sh installs it)");
    }
    println!("skipping {test}: OpenFOAM not installed (apt-get install openfoam)");
    false
}

fn run(grid: &Grid, alpha: &[f64], dir: &std::path::Path) -> IsoSurfaceRun {
    openfoam_isosurface(grid, alpha, 0.5, dir, &RunControl::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// Signed volume enclosed by a triangle soup (sum of origin tetrahedra), m3.
fn signed_volume(tris: &[Tri], origin: [f64; 3]) -> f64 {
    let sub = |a: [f64; 3]| [a[0] - origin[0], a[1] - origin[1], a[2] - origin[2]];
    tris.iter()
        .map(|t| {
            let (a, b, c) = (sub(t[0]), sub(t[1]), sub(t[2]));
            a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) + a[2] * (b[0] * c[1] - b[1] * c[0])
        })
        .sum::<f64>()
        / 6.0
}

/// A latitude-longitude triangulation of the sphere, fine enough (sagitta
/// below 1e-3 R) to stand for the analytic surface.
fn uv_sphere(c: [f64; 3], r: f64, n_lat: usize, n_lon: usize) -> Vec<Tri> {
    use std::f64::consts::PI;
    let p = |i: usize, j: usize| {
        let (th, ph) = (PI * i as f64 / n_lat as f64, 2.0 * PI * j as f64 / n_lon as f64);
        [c[0] + r * th.sin() * ph.cos(), c[1] + r * th.sin() * ph.sin(), c[2] + r * th.cos()]
    };
    let mut out = Vec::new();
    for i in 0..n_lat {
        for j in 0..n_lon {
            let (a, b, cc, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
            if i > 0 {
                out.push([a, b, d]);
            }
            if i + 1 < n_lat {
                out.push([b, cc, d]);
            }
        }
    }
    out
}

#[test]
fn sphere_isosurface_lies_within_half_a_cell() {
    if !have_openfoam("sphere_isosurface_lies_within_half_a_cell") {
        return;
    }
    let h = 1e-6;
    let grid = Grid { nx: 32, ny: 32, nz: 32, cell_size: h };
    // Off the lattice, so that the sphere cuts cells in every way.
    let (centre, radius) = ([16.3 * h, 15.7 * h, 16.1 * h], 9.0 * h);
    let mut alpha = vec![0.0; grid.cells()];
    add_spheres(&grid, &[centre], &[radius], &mut alpha);
    let tmp = tempfile::tempdir().expect("tmp");
    let t = std::time::Instant::now();
    let run = run(&grid, &alpha, tmp.path());
    let total = t.elapsed().as_secs_f64();

    let stl = run.stl_path.as_deref().expect("an STL");
    assert!(stl.starts_with(run.case_dir.join("postProcessing")) && stl.is_file(), "{}", stl.display());
    assert!(run.triangles.len() > 1000, "{} triangles", run.triangles.len());
    let dev: Vec<f64> = run
        .triangles
        .iter()
        .flatten()
        .map(|p| ((p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2) + (p[2] - centre[2]).powi(2)).sqrt() - radius)
        .collect();
    let max = dev.iter().fold(0.0f64, |m, d| m.max(d.abs()));
    let rms = (dev.iter().map(|d| d * d).sum::<f64>() / dev.len() as f64).sqrt();
    let mean = dev.iter().sum::<f64>() / dev.len() as f64;

    let exact = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    let metal = alpha.iter().sum::<f64>() * grid.cell_volume();
    let signed = signed_volume(&run.triangles, centre);
    let vol_err = (signed.abs() - exact) / exact;

    let reference = uv_sphere(centre, radius, 96, 192);
    let sym = mesh_distance_stats(&run.triangles, &reference);
    println!(
        "OpenFOAM isoSurfaceTopo, sphere R = 9 cells on 32^3: {} triangles, {}\n  \
         vertex |r - R|: max {:.4} cells, RMS {:.4} cells, mean r - R {:+.4} cells\n  \
         enclosed volume {:.6e} m3 (signed {:+.6e}), sphere {:.6e} m3, sum alpha V {:.6e} m3: error {:+.3} %\n  \
         symmetric distance to a 96 x 192 UV sphere: max {:.4}, RMS {:.4}, mean {:.4} cells\n  \
         wall time: blockMesh + postProcess {:.3} s (postProcess {:.3} s), whole call {:.3} s",
        run.triangles.len(),
        stl.display(),
        max / h,
        rms / h,
        mean / h,
        signed.abs(),
        signed,
        exact,
        metal,
        100.0 * vol_err,
        sym.max_m / h,
        sym.rms_m / h,
        sym.mean_m / h,
        run.wall_time_s,
        run.postprocess_time_s,
        total
    );
    assert!(max < 0.5 * h, "largest deviation {} cells", max / h);
    assert!(rms < 0.15 * h, "RMS deviation {} cells", rms / h);
    // Normals point into the metal (up the alpha gradient).
    assert!(signed < 0.0, "signed volume {signed:e}: normals point out of the metal?");
    assert!(vol_err.abs() < 0.04, "enclosed volume off by {:.2} %", 100.0 * vol_err);
    assert!(sym.max_m < 0.5 * h, "{sym:?}");
}

#[test]
fn flat_substrate_is_exact_out_to_the_box_faces() {
    if !have_openfoam("flat_substrate_is_exact_out_to_the_box_faces") {
        return;
    }
    let h = 2e-6;
    let grid = Grid { nx: 8, ny: 6, nz: 10, cell_size: h };
    let top = 5.3 * h;
    let alpha = substrate_alpha(&grid, top);
    let tmp = tempfile::tempdir().expect("tmp");
    let run = run(&grid, &alpha, tmp.path());
    assert!(!run.triangles.is_empty());
    let pts: Vec<[f64; 3]> = run.triangles.iter().flatten().copied().collect();
    let zmax = pts.iter().map(|p| (p[2] - top).abs()).fold(0.0, f64::max);
    assert!(zmax < 1e-9 * h, "a vertex {} cells off the plane", zmax / h);
    let lo = |a: usize| pts.iter().map(|p| p[a]).fold(f64::INFINITY, f64::min);
    let hi = |a: usize| pts.iter().map(|p| p[a]).fold(f64::NEG_INFINITY, f64::max);
    let [lx, ly, _] = grid.extent();
    for (a, l) in [(0, lx), (1, ly)] {
        assert!(lo(a).abs() < 1e-9 * h && (hi(a) - l).abs() < 1e-9 * h, "axis {a}: [{}, {}] of [0, {l}]", lo(a), hi(a));
    }
    let area: f64 = run
        .triangles
        .iter()
        .map(|t| {
            let (u, v) = ([t[1][0] - t[0][0], t[1][1] - t[0][1]], [t[2][0] - t[0][0], t[2][1] - t[0][1]]);
            0.5 * (u[0] * v[1] - u[1] * v[0]).abs()
        })
        .sum();
    assert!((area - lx * ly).abs() < 1e-9 * lx * ly, "area {area:e} of {:e}", lx * ly);
}

#[test]
fn no_interface_gives_an_empty_surface() {
    if !have_openfoam("no_interface_gives_an_empty_surface") {
        return;
    }
    let grid = Grid { nx: 4, ny: 4, nz: 4, cell_size: 1e-6 };
    let tmp = tempfile::tempdir().expect("tmp");
    let run = run(&grid, &vec![0.0; grid.cells()], tmp.path());
    assert!(run.triangles.is_empty() && run.stl_path.is_none(), "{run:?}");
    assert!(run.case_dir.join("log.postProcess").is_file());
}

/// slmsim's own surface (`geometry::surface`, floor mode) against
/// OpenFOAM's isoSurfaceTopo of the same powder-on-substrate field, away
/// from the periodic box sides (where the two treat the boundary
/// differently: periodic wrap against zeroGradient). Each lies within half
/// a cell of the exact geometry (substrate half-space union the balls), and
/// the two agree to a fifth of a cell rms. Their largest mutual distance is
/// larger than either one's error (0.65 cells with the symmetric 24-tet
/// scheme): at the concave necks where a ball meets the substrate the cell
/// fractions do not fix the surface to better than ~0.4 cells, and the two
/// reconstructions err to opposite sides there.
#[test]
fn slmsim_and_openfoam_surfaces_are_within_half_a_cell_of_the_exact_geometry() {
    if !have_openfoam("slmsim_and_openfoam_surfaces_are_within_half_a_cell_of_the_exact_geometry") {
        return;
    }
    use slmsim::geometry::mesh_distance::directed_distances;
    use slmsim::geometry::surface::{isosurface, SurfaceOptions};
    let h = 1.0e-6;
    let grid = Grid { nx: 40, ny: 32, nz: 24, cell_size: h };
    let mut alpha = substrate_alpha(&grid, 7.3 * h);
    let centres = [
        [10.2 * h, 9.7 * h, 10.1 * h],
        [22.5 * h, 12.3 * h, 9.4 * h],
        [15.1 * h, 22.8 * h, 11.6 * h],
        [29.4 * h, 21.9 * h, 10.8 * h],
        [19.0 * h, 16.0 * h, 17.5 * h],
    ];
    let radii = [4.1 * h, 3.3 * h, 5.2 * h, 4.6 * h, 3.8 * h];
    add_spheres(&grid, &centres, &radii, &mut alpha);
    let tmp = tempfile::tempdir().expect("tmp");
    let foam = run(&grid, &alpha, tmp.path());
    let ours = isosurface(&grid, &alpha, &SurfaceOptions::floor()).expect("surface").to_triangles();
    let (lx, ly) = (grid.nx as f64 * h, grid.ny as f64 * h);
    let inner = |tris: &[Tri]| -> Vec<Tri> {
        tris.iter()
            .filter(|t| {
                t.iter().all(|p| p[0] > 2.0 * h && p[0] < lx - 2.0 * h && p[1] > 2.0 * h && p[1] < ly - 2.0 * h)
            })
            .copied()
            .collect()
    };
    let (ours_in, foam_in) = (inner(&ours), inner(&foam.triangles));
    assert!(ours_in.len() > 1000 && foam_in.len() > 500, "{} / {} triangles", ours_in.len(), foam_in.len());
    let a = directed_distances(&ours_in, &foam.triangles);
    let b = directed_distances(&foam_in, &ours);
    let stats = |d: &[f64]| {
        let max = d.iter().cloned().fold(0.0, f64::max);
        let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
        (max / h, rms / h)
    };
    let ((amax, arms), (bmax, brms)) = (stats(&a), stats(&b));
    // Distance of each reconstruction's vertices to the exact geometry (the
    // union of the substrate half-space and the balls), in cells.
    let exact = |p: &[f64; 3]| -> f64 {
        let mut d = p[2] - 7.3 * h;
        for (c, r) in centres.iter().zip(&radii) {
            let q = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt() - r;
            d = d.min(q);
        }
        d.abs() / h
    };
    let truth = |tris: &[Tri]| -> (f64, f64) {
        let d: Vec<f64> = tris.iter().flatten().map(exact).collect();
        (d.iter().cloned().fold(0.0, f64::max), (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt())
    };
    let (ot, ft) = (truth(&ours_in), truth(&foam_in));
    println!(
        "to the exact geometry: slmsim max {:.3} rms {:.3} cells; OpenFOAM max {:.3} rms {:.3} cells",
        ot.0, ot.1, ft.0, ft.1
    );
    if std::env::var("SLMSIM_DEBUG_ISO").is_ok() {
        let mut seen = std::collections::HashSet::new();
        let mut k = 0;
        for t in &ours_in {
            for p in t {
                if seen.insert(p.map(f64::to_bits)) {
                    if a[k] > 0.4 * h {
                        println!("far: {:?} cells, {:.3}", p.map(|x| x / h), a[k] / h);
                    }
                    k += 1;
                }
            }
        }
    }
    println!(
        "slmsim -> OpenFOAM: max {amax:.3} cells, rms {arms:.3}; OpenFOAM -> slmsim: max {bmax:.3} cells, rms {brms:.3}"
    );
    assert!(ot.0 < 0.5, "slmsim's surface is {:.3} cells from the exact geometry", ot.0);
    assert!(ft.0 < 0.5, "OpenFOAM's surface is {:.3} cells from the exact geometry", ft.0);
    assert!(arms < 0.2 && brms < 0.2, "surfaces differ by {arms:.3} / {brms:.3} cells rms");
    assert!(amax.is_finite() && bmax.is_finite());
}
