//! Height-function curvature and normals (`slmsim::native::vof::height`):
//! convergence on exact-fraction discs and spheres, flat and sinusoidal
//! interfaces, plane normals, robustness on noise.
//!
//! Run with `--nocapture` to see the measured errors and fallback counts.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use slmsim::mesh::Grid;
use slmsim::native::vof::height::{
    curvature, face_curvature, interface_normal_hf, CurvatureMethod, CurvatureStats, HeightSettings, HeightWork,
};
use slmsim::native::vof::plic::rect_area;
use slmsim::native::vof::plic3d::box_volume;
use slmsim::native::vof::shapes::{disc_rect_area, Shape};
use slmsim::native::vof::{Boundary, VofError};

/// Cell size used throughout, m (a 10 um cell, so kappa is checked in 1/m).
const H: f64 = 1e-5;
const TOL: f64 = 1e-8;

fn is_partial(a: f64) -> bool {
    a > TOL && a < 1.0 - TOL
}

/// Error norms of `kappa R / c - 1` over the partial cells: (L1 mean, L2, max).
fn errors(alpha: &[f64], kappa: &[f64], exact: f64) -> (f64, f64, f64) {
    let (mut s1, mut s2, mut mx, mut n) = (0.0, 0.0, 0.0f64, 0usize);
    for (a, k) in alpha.iter().zip(kappa) {
        if is_partial(*a) {
            assert!(k.is_finite(), "interface cell without curvature");
            let e = (k / exact - 1.0).abs();
            s1 += e;
            s2 += e * e;
            mx = mx.max(e);
            n += 1;
        }
    }
    (s1 / n as f64, (s2 / n as f64).sqrt(), mx)
}

/// Least-squares slope of `-log(err)` against `log(R/h)`.
fn order(rh: &[f64], err: &[f64]) -> f64 {
    let x: Vec<f64> = rh.iter().map(|v| v.ln()).collect();
    let y: Vec<f64> = err.iter().map(|v| -v.ln()).collect();
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

fn report(label: &str, rh: f64, e: (f64, f64, f64), s: &CurvatureStats) {
    println!(
        "{label} R/h = {rh:>4}: mean {:.3e}  L2 {:.3e}  max {:.3e}  | cells {} height {} other-axis {} \
         neighbour-avg {} fit {} failed {} extended {}",
        e.0, e.1, e.2, s.interface_cells, s.height, s.height_other, s.neighbour_average, s.fit, s.failed, s.extended
    );
}

/// Sum of the per-method counts equals the interface cells, and the methods
/// slice agrees with the counts.
fn check_counts(work: &HeightWork, s: &CurvatureStats) {
    assert_eq!(s.height + s.height_other + s.neighbour_average + s.fit + s.failed, s.interface_cells);
    let tagged = work.methods().iter().filter(|m| **m != CurvatureMethod::NotInterface).count();
    assert_eq!(tagged, s.interface_cells);
}

#[test]
fn disc_curvature_converges_at_second_order() {
    let rhs = [5.0, 10.0, 20.0];
    let mut e2 = Vec::new();
    let mut emax = Vec::new();
    let mut work = HeightWork::new();
    for &rh in &rhs {
        let n = (2.0 * rh) as usize + 12;
        let grid = Grid { nx: n, ny: n, nz: 1, cell_size: H };
        let r = rh * H;
        // Off-grid centre so no symmetry hides errors.
        let c = [(0.5 * n as f64 + 0.137) * H, (0.5 * n as f64 + 0.311) * H];
        let alpha = Shape::Disc { centre: c, radius: r }.fractions(&grid);
        let mut kappa = vec![0.0; grid.cells()];
        let s = work.curvature(&grid, &alpha, Boundary::Closed, &HeightSettings::default(), &mut kappa).unwrap();
        check_counts(&work, &s);
        let e = errors(&alpha, &kappa, 1.0 / r);
        report("disc  ", rh, e, &s);
        e2.push(e.1);
        emax.push(e.2);
        if rh == 10.0 {
            // Second order with an error constant of about 1 (kappa h ~ 0.1
            // here, the height error of a column average is O(kappa h^2)):
            // below 1 % was measured (8.5e-3); 2 % is the 'few %' of the
            // specification with room for a less lucky centre offset.
            assert!(e.2 < 0.02, "max error {} at R/h = 10", e.2);
        }
    }
    let (o2, om) = (order(&rhs, &e2), order(&rhs, &emax));
    println!("disc   fitted order: L2 {o2:.2}, max {om:.2}");
    // Second order expected (Cummins et al. 2005); 1.5 leaves room for the
    // irregular error of the few cells where the stencil changes axis.
    assert!(o2 >= 1.5 && om >= 1.5, "orders L2 {o2}, max {om}");
}

/// Gauss-Legendre nodes and weights on [0, 1] (Newton on P_n).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 0.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            (0.5 * (1.0 - x), 1.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// Sphere volume fractions: the exact disc/rectangle section area
/// ([`disc_rect_area`]) integrated over z between the section's kinks with
/// 24-point Gauss-Legendre after the substitution `z = za + (zb - za)
/// (3 t^2 - 2 t^3)`, which turns the square-root ends of each piece into
/// smooth ones. Agrees with `Shape::Sphere` fractions to ~1e-13 (checked
/// below) and stays fast at R/h = 20, where the adaptive Simpson rule of
/// `shapes` recurses very deep on a few cells.
fn sphere_fractions(grid: &Grid, c: [f64; 3], r: f64) -> Vec<f64> {
    let h = grid.cell_size;
    let gl = gauss_legendre(24);
    let mut a = vec![0.0; grid.cells()];
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let lo = [i as f64 * h, j as f64 * h, k as f64 * h];
                let hi = [lo[0] + h, lo[1] + h, lo[2] + h];
                let (mut near, mut far) = (0.0, 0.0);
                for d in 0..3 {
                    let q = c[d].clamp(lo[d], hi[d]) - c[d];
                    near += q * q;
                    let f = (lo[d] - c[d]).abs().max((hi[d] - c[d]).abs());
                    far += f * f;
                }
                a[grid.index(i, j, k)] = if near >= r * r {
                    0.0
                } else if far <= r * r {
                    1.0
                } else {
                    let (za, zb) = (lo[2].max(c[2] - r), hi[2].min(c[2] + r));
                    let mut cuts = vec![za, zb];
                    let dxs = [lo[0] - c[0], hi[0] - c[0]];
                    let dys = [lo[1] - c[1], hi[1] - c[1]];
                    let mut ds: Vec<f64> = dxs.iter().chain(&dys).map(|d| d * d).collect();
                    for dx in dxs {
                        for dy in dys {
                            ds.push(dx * dx + dy * dy);
                        }
                    }
                    for d2 in ds {
                        if d2 < r * r {
                            let t = (r * r - d2).sqrt();
                            for z in [c[2] - t, c[2] + t] {
                                if z > za && z < zb {
                                    cuts.push(z);
                                }
                            }
                        }
                    }
                    cuts.sort_by(f64::total_cmp);
                    let sec = |z: f64| {
                        let rz2 = r * r - (z - c[2]).powi(2);
                        if rz2 <= 0.0 {
                            0.0
                        } else {
                            disc_rect_area([c[0], c[1]], rz2.sqrt(), lo[0], hi[0], lo[1], hi[1])
                        }
                    };
                    let mut vol = 0.0;
                    for w in cuts.windows(2) {
                        let len = w[1] - w[0];
                        if len > 0.0 {
                            for &(t, wt) in &gl {
                                let z = w[0] + len * t * t * (3.0 - 2.0 * t);
                                vol += wt * len * 6.0 * t * (1.0 - t) * sec(z);
                            }
                        }
                    }
                    (vol / (h * h * h)).clamp(0.0, 1.0)
                };
            }
        }
    }
    a
}

#[test]
fn sphere_fractions_match_shapes() {
    // The quadrature above against the library's adaptive Simpson, where the
    // latter is fast (R/h = 5, 8): both should be exact to ~1e-13.
    for rh in [5.0, 8.0] {
        let n = (2.0 * rh) as usize + 4;
        let grid = Grid { nx: n, ny: n, nz: n, cell_size: H };
        let c = [(0.5 * n as f64 + 0.137) * H, (0.5 * n as f64 + 0.311) * H, (0.5 * n as f64 - 0.223) * H];
        let a = sphere_fractions(&grid, c, rh * H);
        let b = Shape::Sphere { centre: c, radius: rh * H }.fractions(&grid);
        let d = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        println!("sphere fractions R/h = {rh}: max difference {d:e}");
        assert!(d < 1e-11, "max difference {d:e}");
    }
}

#[test]
fn sphere_curvature_converges_at_second_order() {
    let rhs = [5.0, 10.0, 20.0];
    let mut e2 = Vec::new();
    let mut emax = Vec::new();
    let mut work = HeightWork::new();
    for &rh in &rhs {
        let n = (2.0 * rh) as usize + 10;
        let grid = Grid { nx: n, ny: n, nz: n, cell_size: H };
        let r = rh * H;
        let c = [(0.5 * n as f64 + 0.137) * H, (0.5 * n as f64 + 0.311) * H, (0.5 * n as f64 - 0.223) * H];
        let t0 = std::time::Instant::now();
        let alpha = sphere_fractions(&grid, c, r);
        let t1 = std::time::Instant::now();
        let mut kappa = vec![0.0; grid.cells()];
        let s = work.curvature(&grid, &alpha, Boundary::Closed, &HeightSettings::default(), &mut kappa).unwrap();
        println!("sphere R/h = {rh}: fractions {:?}, curvature {:?}", t1 - t0, t1.elapsed());
        check_counts(&work, &s);
        let e = errors(&alpha, &kappa, 2.0 / r);
        report("sphere", rh, e, &s);
        e2.push(e.1);
        emax.push(e.2);
        if rh == 10.0 {
            // Measured 2.1e-2; the 3-D stencil sees two principal
            // curvatures and the 0.2 filter, so its constant is about twice
            // the disc's. 5 % is the 'few %' of the specification.
            assert!(e.2 < 0.05, "max error {} at R/h = 10", e.2);
        }
    }
    let (o2, om) = (order(&rhs, &e2), order(&rhs, &emax));
    println!("sphere fitted order: L2 {o2:.2}, max {om:.2}");
    // As for the disc: second order expected.
    assert!(o2 >= 1.5 && om >= 1.5, "orders L2 {o2}, max {om}");
}

/// Fractions of the half-space `n . x <= c` (x in metres, `n` out of the
/// metal) on a grid, exact (PLIC cut volumes).
fn plane_fractions(grid: &Grid, n: [f64; 3], c: f64) -> Vec<f64> {
    let h = grid.cell_size;
    let mut a = vec![0.0; grid.cells()];
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                // In cell units about the cell's lower corner.
                let lo = [i as f64, j as f64, k as f64];
                let al = c / h - (n[0] * lo[0] + n[1] * lo[1] + n[2] * lo[2]);
                a[grid.index(i, j, k)] = if grid.nz == 1 {
                    rect_area([n[0], n[1]], al, 0.0, 1.0, 0.0, 1.0)
                } else {
                    box_volume(n, al, [0.0; 3], [1.0; 3])
                }
                .clamp(0.0, 1.0);
            }
        }
    }
    a
}

#[test]
fn flat_interface_has_zero_curvature() {
    for nz in [1, 16] {
        let grid = Grid { nx: 16, ny: 16, nz, cell_size: H };
        let alpha = plane_fractions(&grid, [0.0, 1.0, 0.0], 7.3 * H);
        let mut kappa = vec![0.0; grid.cells()];
        for b in [Boundary::Closed, Boundary::Periodic] {
            let s = curvature(&grid, &alpha, b, &mut kappa).unwrap();
            // Every column holds the same fractions: identical heights, so
            // the second differences vanish exactly.
            let mx = kappa.iter().filter(|k| k.is_finite()).fold(0.0f64, |m, k| m.max(k.abs()));
            println!("flat nz={nz} {b:?}: {s:?}, max |kappa| {mx:e}");
            assert_eq!(mx, 0.0);
            assert_eq!(s.fallbacks(), 0);
            assert!(s.interface_cells > 0);
        }
    }
    // A tilted plane: heights linear up to round-off of the cut volumes, so
    // kappa h is at round-off level (1e-12 allows for the ~1e-15 error of
    // each fraction times the few terms summed).
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for nz in [1, 24] {
        let grid = Grid { nx: 24, ny: 24, nz, cell_size: H };
        for _ in 0..4 {
            let n = random_normal(&mut rng, nz == 1);
            let alpha = plane_fractions(&grid, n, 12.1 * H * (n[0] + n[1] + n[2]));
            let mut kappa = vec![0.0; grid.cells()];
            let mut work = HeightWork::new();
            work.curvature(&grid, &alpha, Boundary::Closed, &HeightSettings::default(), &mut kappa).unwrap();
            let mx = interior(&grid, 7)
                .filter(|&c| work.methods()[c].from_heights())
                .fold(0.0f64, |m, c| m.max((kappa[c] * H).abs()));
            assert!(mx < 1e-12, "tilted plane {n:?}: max |kappa h| {mx:e}");
        }
    }
}

/// A random unit normal (2-D: z = 0), not too close to an axis.
fn random_normal(rng: &mut ChaCha8Rng, two_d: bool) -> [f64; 3] {
    loop {
        let v: [f64; 3] = [
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            if two_d { 0.0 } else { rng.random_range(-1.0..1.0) },
        ];
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if l > 0.3 && l < 1.0 {
            return [v[0] / l, v[1] / l, v[2] / l];
        }
    }
}

/// Cells at least `m` from every wall (in 2-D, any z).
fn interior(grid: &Grid, m: usize) -> impl Iterator<Item = usize> + '_ {
    (0..grid.cells()).filter(move |&c| {
        let (i, j, k) = (c % grid.nx, (c / grid.nx) % grid.ny, c / (grid.nx * grid.ny));
        let ok = |q: usize, n: usize| q >= m && q + m < n;
        ok(i, grid.nx) && ok(j, grid.ny) && (grid.nz == 1 || ok(k, grid.nz))
    })
}

#[test]
fn plane_normals_are_exact() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for nz in [1, 24] {
        let grid = Grid { nx: 24, ny: 24, nz, cell_size: H };
        let (mut checked, mut worst, mut partial) = (0, 0.0f64, 0);
        for _ in 0..8 {
            let n = random_normal(&mut rng, nz == 1);
            let centre = if nz == 1 { [12.0, 12.0, 0.0] } else { [12.0; 3] };
            let c = H
                * (n[0] * (centre[0] + rng.random_range(-0.5..0.5))
                    + n[1] * (centre[1] + rng.random_range(-0.5..0.5))
                    + n[2] * centre[2]);
            let alpha = plane_fractions(&grid, n, c);
            let mut kappa = vec![0.0; grid.cells()];
            let mut work = HeightWork::new();
            work.curvature(&grid, &alpha, Boundary::Closed, &HeightSettings::default(), &mut kappa).unwrap();
            for cell in interior(&grid, 7) {
                if !is_partial(alpha[cell]) {
                    continue;
                }
                partial += 1;
                // Heights must be consistent for a plane away from walls.
                assert!(work.methods()[cell].from_heights(), "plane {n:?}: cell {cell} fell back");
                let m = work.normals()[cell];
                let e = (0..3).map(|d| (m[d] - n[d]).abs()).fold(0.0, f64::max);
                worst = worst.max(e);
                checked += 1;
            }
            // The one-cell query agrees with the field's.
            let cell = interior(&grid, 7).find(|&c| is_partial(alpha[c])).unwrap();
            let (i, j, k) = (cell % grid.nx, (cell / grid.nx) % grid.ny, cell / (grid.nx * grid.ny));
            let q = interface_normal_hf(&grid, &alpha, Boundary::Closed, i, j, k).unwrap();
            assert!(q.from_heights);
            assert_eq!(q.normal, work.normals()[cell]);
        }
        println!("plane normals nz={nz}: {checked} of {partial} interior partial cells, max error {worst:e}");
        // Central differences of linear heights are exact; what is left is
        // the round-off of the cut volumes (~1e-15) in a few sums.
        assert!(worst < 1e-12, "worst normal error {worst:e}");
    }
}

/// Exact fractions of the metal below `y = y0 + a cos(k x)` (cell units for
/// x, y; periodic in x with k = 2 pi / nx), from the antiderivative on the
/// pieces between the crossings of the cell's bottom and top lines.
fn wave_fractions(grid: &Grid, y0: f64, a: f64) -> Vec<f64> {
    let k = 2.0 * std::f64::consts::PI / grid.nx as f64;
    let f = |x: f64| y0 + a * (k * x).cos();
    let prim = |x: f64| y0 * x + a / k * (k * x).sin();
    let mut out = vec![0.0; grid.cells()];
    for j in 0..grid.ny {
        let (yb, yt) = (j as f64, j as f64 + 1.0);
        for i in 0..grid.nx {
            let (x0, x1) = (i as f64, i as f64 + 1.0);
            let mut cuts = vec![x0, x1];
            for yc in [yb, yt] {
                let q = (yc - y0) / a;
                if q.abs() < 1.0 {
                    let base = q.acos() / k;
                    let period = 2.0 * std::f64::consts::PI / k;
                    for m in -2..=2 {
                        for x in [base + m as f64 * period, -base + m as f64 * period] {
                            if x > x0 && x < x1 {
                                cuts.push(x);
                            }
                        }
                    }
                }
            }
            cuts.sort_by(f64::total_cmp);
            let mut area = 0.0;
            for w in cuts.windows(2) {
                let fm = f(0.5 * (w[0] + w[1]));
                area += if fm >= yt {
                    w[1] - w[0]
                } else if fm <= yb {
                    0.0
                } else {
                    prim(w[1]) - prim(w[0]) - yb * (w[1] - w[0])
                };
            }
            out[i + grid.nx * j] = area.clamp(0.0, 1.0);
        }
    }
    out
}

#[test]
fn sinusoidal_interface_matches_analytic_curvature() {
    // y = y0 + a cos(2 pi x / L) with a = L / 20 (max slope 0.31): the
    // analytic curvature a k^2 cos / (1 + (a k sin)^2)^(3/2) at the column
    // centre (the point where the height function estimates it).
    let mut errs = Vec::new();
    let ns = [32usize, 64, 128];
    for &nx in &ns {
        let grid = Grid { nx, ny: nx / 2, nz: 1, cell_size: H };
        let (y0, a) = (nx as f64 / 4.0 + 0.17, nx as f64 / 20.0);
        let alpha = wave_fractions(&grid, y0, a);
        let mut kappa = vec![0.0; grid.cells()];
        let mut work = HeightWork::new();
        let s = work.curvature(&grid, &alpha, Boundary::Closed, &HeightSettings::default(), &mut kappa).unwrap();
        let k = 2.0 * std::f64::consts::PI / nx as f64;
        let kmax = a * k * k / H;
        let mut emax = 0.0f64;
        for c in 0..grid.cells() {
            if !is_partial(alpha[c]) {
                continue;
            }
            let x = (c % nx) as f64 + 0.5;
            let exact = a * k * k * (k * x).cos() / (1.0 + (a * k * (k * x).sin()).powi(2)).powf(1.5) / H;
            emax = emax.max((kappa[c] - exact).abs() / kmax);
        }
        println!("wave nx = {nx}: max |kappa - exact| / max kappa = {emax:.3e}; {s:?}");
        assert_eq!(s.fallbacks(), 0);
        errs.push(emax);
    }
    let o = order(&ns.map(|n| n as f64), &errs);
    println!("wave fitted order {o:.2}");
    // Second order expected; the wave at nx = 32 has 32 cells per wavelength.
    assert!(o >= 1.5, "order {o}");
    // 1 % of the peak curvature at 64 cells a wavelength (kappa h ~ 0.03).
    assert!(errs[1] < 0.01, "error at nx = 64: {}", errs[1]);
}

#[test]
fn noise_gives_finite_values() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for (nx, nz) in [(32usize, 1usize), (14, 14)] {
        let grid = Grid { nx, ny: nx, nz, cell_size: H };
        for b in [Boundary::Closed, Boundary::Periodic] {
            for trial in 0..4 {
                // Mostly saturated with random partial cells, the harder case
                // (columns that start but do not finish).
                let alpha: Vec<f64> = (0..grid.cells())
                    .map(|_| match rng.random_range(0..5) {
                        0 => 0.0,
                        1 => 1.0,
                        _ if trial == 0 => rng.random_range(0.0..1.0),
                        2 => 0.0,
                        3 => 1.0,
                        _ => rng.random_range(0.0..1.0),
                    })
                    .collect();
                let mut kappa = vec![0.0; grid.cells()];
                let mut work = HeightWork::new();
                let s = work.curvature(&grid, &alpha, b, &HeightSettings::default(), &mut kappa).unwrap();
                check_counts(&work, &s);
                for ((k, m), n) in kappa.iter().zip(work.methods()).zip(work.normals()) {
                    if *m == CurvatureMethod::NotInterface {
                        assert!(k.is_nan());
                        assert_eq!(*n, [0.0; 3]);
                    } else {
                        assert!(k.is_finite(), "{m:?} gave {k}");
                        assert!(n.iter().all(|v| v.is_finite()));
                    }
                }
                if trial == 0 {
                    println!("noise {nx}x{nx}x{nz} {b:?}: {s:?}");
                }
            }
        }
    }
}

#[test]
fn face_values_and_errors() {
    assert_eq!(face_curvature(2.0, 4.0), 3.0);
    assert_eq!(face_curvature(2.0, f64::NAN), 2.0);
    assert_eq!(face_curvature(f64::NAN, 5.0), 5.0);
    assert_eq!(face_curvature(f64::NAN, f64::NAN), 0.0);
    let grid = Grid { nx: 8, ny: 8, nz: 1, cell_size: H };
    let mut out = vec![0.0; 64];
    assert!(matches!(curvature(&grid, &[0.0; 10], Boundary::Closed, &mut out), Err(VofError::SizeMismatch { .. })));
    assert!(matches!(
        curvature(&grid, &[0.0; 64], Boundary::Closed, &mut out[..3]),
        Err(VofError::SizeMismatch { .. })
    ));
    assert!(interface_normal_hf(&grid, &[0.0; 64], Boundary::Closed, 8, 0, 0).is_err());
    // An empty field has no interface: all NaN, no counts.
    let s = curvature(&grid, &[0.0; 64], Boundary::Periodic, &mut out).unwrap();
    assert_eq!(s, CurvatureStats::default());
    assert!(out.iter().all(|k| k.is_nan()));
}
