//! Verification of the MGPCG pressure solver. Each tolerance says why it is
//! what it is.

use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::time::Instant;

/// Density of the metal and of the gas in the two-fluid cases, kg/m3 (the
/// ratio 4500 of the brief).
const RHO_METAL: f64 = 4500.0;
const RHO_GAS: f64 = 1.0;

type Faces = (Vec<f64>, Vec<f64>, Vec<f64>);

fn idx(n: [usize; 3], i: usize, j: usize, k: usize) -> usize {
    i + n[0] * (j + n[1] * k)
}

/// Face coefficients `beta_f = 1 / rho_f` with `rho_f` the arithmetic mean of
/// the two cell densities (the boundary face takes its cell's density; a
/// periodic face its two wrapped cells'). In 2-D the z array is empty.
fn faces_from_density(n: [usize; 3], periodic: [bool; 3], rho: &dyn Fn(usize, usize, usize) -> f64) -> Faces {
    let [nx, ny, nz] = n;
    let wrap = |a: isize, m: usize, per: bool| -> usize {
        if a < 0 {
            if per {
                m - 1
            } else {
                0
            }
        } else if a as usize >= m {
            if per {
                0
            } else {
                m - 1
            }
        } else {
            a as usize
        }
    };
    let mut bx = vec![0.0; (nx + 1) * ny * nz];
    let mut by = vec![0.0; nx * (ny + 1) * nz];
    let mut bz = if nz == 1 { Vec::new() } else { vec![0.0; nx * ny * (nz + 1)] };
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..=nx {
                let a = rho(wrap(i as isize - 1, nx, periodic[0]), j, k);
                let b = rho(wrap(i as isize, nx, periodic[0]), j, k);
                bx[i + (nx + 1) * (j + ny * k)] = 2.0 / (a + b);
            }
        }
        for j in 0..=ny {
            for i in 0..nx {
                let a = rho(i, wrap(j as isize - 1, ny, periodic[1]), k);
                let b = rho(i, wrap(j as isize, ny, periodic[1]), k);
                by[i + nx * (j + (ny + 1) * k)] = 2.0 / (a + b);
            }
        }
    }
    if nz > 1 {
        for k in 0..=nz {
            for j in 0..ny {
                for i in 0..nx {
                    let a = rho(i, j, wrap(k as isize - 1, nz, periodic[2]));
                    let b = rho(i, j, wrap(k as isize, nz, periodic[2]));
                    bz[i + nx * (j + ny * k)] = 2.0 / (a + b);
                }
            }
        }
    }
    (bx, by, bz)
}

fn uniform(n: [usize; 3], beta: f64) -> Faces {
    faces_from_density(n, [false; 3], &|_, _, _| 1.0 / beta)
}

/// Metal below the plane `k < k0` (a face of the grid), gas above.
fn plane_density(k0: usize, ratio: f64) -> impl Fn(usize, usize, usize) -> f64 {
    move |_, _, k| if k < k0 { RHO_GAS * ratio } else { RHO_GAS }
}

/// Metal inside the sphere of radius `0.3 L` (L = smallest box edge) at the box
/// centre, gas outside.
fn sphere_density(n: [usize; 3], ratio: f64) -> impl Fn(usize, usize, usize) -> f64 {
    let c = [n[0] as f64 / 2.0, n[1] as f64 / 2.0, n[2] as f64 / 2.0];
    let r = 0.3 * n.iter().filter(|&&m| m > 1).min().copied().unwrap_or(1) as f64;
    move |i, j, k| {
        let d = [i as f64 + 0.5 - c[0], j as f64 + 0.5 - c[1], if n[2] == 1 { 0.0 } else { k as f64 + 0.5 - c[2] }];
        if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r * r {
            RHO_GAS * ratio
        } else {
            RHO_GAS
        }
    }
}

fn solver(n: [usize; 3], h: f64, sides: [Side; 6], f: &Faces) -> PoissonSolver {
    let mut s = PoissonSolver::new(n, h, sides).expect("valid set-up");
    s.set_coefficients(&f.0, &f.1, &f.2).expect("valid coefficients");
    s
}

fn max_abs(a: &[f64]) -> f64 {
    a.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

fn norm2(a: &[f64]) -> f64 {
    a.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Least-squares slope of ln(err) against ln(h).
fn fitted_order(h: &[f64], e: &[f64]) -> f64 {
    let x: Vec<f64> = h.iter().map(|v| v.ln()).collect();
    let y: Vec<f64> = e.iter().map(|v| v.ln()).collect();
    let (mx, my) = (x.iter().sum::<f64>() / x.len() as f64, y.iter().sum::<f64>() / y.len() as f64);
    let sxy: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

const OPEN_TOP: [Side; 6] = [Side::Wall, Side::Wall, Side::Wall, Side::Wall, Side::Wall, Side::FixedPressure(0.0)];
const WALLS: [Side; 6] = [Side::Wall; 6];

/// Discrete manufactured solution: `rhs = A p_ex` from [`apply_operator`],
/// solve from zero, return (stats, max |p - p_ex| / max |p_ex|) with the
/// mean removed from both when the problem is singular.
fn discrete_mms(n: [usize; 3], sides: [Side; 6], f: &Faces, tol: f64, max_iter: usize) -> (SolveStats, f64) {
    let h = 1e-5;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let cells = n[0] * n[1] * n[2];
    // Smooth part plus noise: every mode of the error is exercised.
    let mut p_ex: Vec<f64> = (0..cells)
        .map(|c| {
            let (i, j, k) = (c % n[0], (c / n[0]) % n[1], c / (n[0] * n[1]));
            let (x, y, z) = (i as f64 / n[0] as f64, j as f64 / n[1] as f64, k as f64 / n[2] as f64);
            1e3 * ((3.0 * x).sin() * (2.0 * y).cos() + z * z) + 10.0 * rng.random::<f64>()
        })
        .collect();
    let mut rhs = vec![0.0; cells];
    apply_operator(n, h, sides, [&f.0, &f.1, &f.2], &p_ex, &mut rhs).expect("apply");
    let mut s = solver(n, h, sides, f);
    let mut p = vec![0.0; cells];
    let stats = s.solve(&rhs, &mut p, tol, max_iter).expect("converges");
    if s.is_singular() {
        let m = p_ex.iter().sum::<f64>() / cells as f64;
        p_ex.iter_mut().for_each(|v| *v -= m);
    }
    let err: Vec<f64> = p.iter().zip(&p_ex).map(|(a, b)| a - b).collect();
    (stats, max_abs(&err) / max_abs(&p_ex))
}

#[test]
fn manufactured_solution_second_order_3d() {
    // p = 1 + cos(pi x) cos(2 pi y) cos(pi z / 2) on the unit cube: x walls,
    // y periodic, z- wall, z+ fixed pressure 1 (all satisfied exactly).
    let beta = 1e-3;
    let sides = [Side::Wall, Side::Wall, Side::Periodic, Side::Periodic, Side::Wall, Side::FixedPressure(1.0)];
    let exact = |x: f64, y: f64, z: f64| 1.0 + (PI * x).cos() * (2.0 * PI * y).cos() * (0.5 * PI * z).cos();
    let k2 = PI * PI * (1.0 + 4.0 + 0.25);
    let (mut hs, mut es) = (Vec::new(), Vec::new());
    for m in [16usize, 32, 64] {
        let n = [m, m, m];
        let h = 1.0 / m as f64;
        let f = faces_from_density(n, [false, true, false], &|_, _, _| 1.0 / beta);
        let mut s = solver(n, h, sides, &f);
        let cells = m * m * m;
        let mut rhs = vec![0.0; cells];
        let mut pe = vec![0.0; cells];
        for k in 0..m {
            for j in 0..m {
                for i in 0..m {
                    let c = idx(n, i, j, k);
                    let (x, y, z) = ((i as f64 + 0.5) * h, (j as f64 + 0.5) * h, (k as f64 + 0.5) * h);
                    pe[c] = exact(x, y, z);
                    rhs[c] = -beta * k2 * (pe[c] - 1.0);
                }
            }
        }
        let mut p = vec![0.0; cells];
        let st = s.solve(&rhs, &mut p, 1e-12, 100).expect("converges");
        let err = p.iter().zip(&pe).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        println!("3-D MMS {m}^3: max error {err:.3e}, {} iterations", st.iterations);
        hs.push(h);
        es.push(err);
    }
    let order = fitted_order(&hs, &es);
    println!("3-D fitted order {order:.3}");
    // The scheme is second order (cell-centred flux form, mirrored ghosts);
    // 0.2 is the brief's band for a fit over three grids.
    assert!((order - 2.0).abs() < 0.2, "order {order}");
}

#[test]
fn manufactured_solution_second_order_2d() {
    // p = 1 + cos(pi x) cos(pi y / 2) on the unit square: x walls, y- wall,
    // y+ fixed pressure 1.
    let beta = 2.0;
    let sides = [Side::Wall, Side::Wall, Side::Wall, Side::FixedPressure(1.0), Side::Wall, Side::Wall];
    let k2 = PI * PI * 1.25;
    let (mut hs, mut es) = (Vec::new(), Vec::new());
    for m in [32usize, 64, 128] {
        let n = [m, m, 1];
        let h = 1.0 / m as f64;
        let f = uniform(n, beta);
        let mut s = solver(n, h, sides, &f);
        let mut rhs = vec![0.0; m * m];
        let mut pe = vec![0.0; m * m];
        for j in 0..m {
            for i in 0..m {
                let (x, y) = ((i as f64 + 0.5) * h, (j as f64 + 0.5) * h);
                pe[i + m * j] = 1.0 + (PI * x).cos() * (0.5 * PI * y).cos();
                rhs[i + m * j] = -beta * k2 * (pe[i + m * j] - 1.0);
            }
        }
        let mut p = vec![0.0; m * m];
        let st = s.solve(&rhs, &mut p, 1e-12, 100).expect("converges");
        let err = p.iter().zip(&pe).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        println!("2-D MMS {m}^2: max error {err:.3e}, {} iterations", st.iterations);
        hs.push(h);
        es.push(err);
    }
    let order = fitted_order(&hs, &es);
    println!("2-D fitted order {order:.3}");
    // Second-order scheme; the brief's band of 0.2 over three grids.
    assert!((order - 2.0).abs() < 0.2, "order {order}");
}

#[test]
fn planar_two_fluid_exact() {
    // Metal (beta = 1/4500) below z0 = nz/2 h, gas above, fixed pressures
    // P0 at the bottom and P1 at the top, walls around: the exact solution is
    // piecewise linear in z with continuous flux q = beta dp/dz, and the
    // discrete one equals it at the cell centres because the interface face
    // carries beta = 1 / mean(rho) (the series conductance of two half cells).
    let (p0, p1) = (100.0, 1100.0);
    for ratio in [RHO_METAL, 1e4] {
        let n = [8, 8, 32];
        let h = 1e-5;
        let k0 = 16;
        let sides = [Side::Wall, Side::Wall, Side::Wall, Side::Wall, Side::FixedPressure(p0), Side::FixedPressure(p1)];
        let f = faces_from_density(n, [false; 3], &plane_density(k0, ratio));
        let mut s = solver(n, h, sides, &f);
        let (bm, bg) = (1.0 / (RHO_GAS * ratio), 1.0 / RHO_GAS);
        let (z0, lz) = (k0 as f64 * h, n[2] as f64 * h);
        let q = (p1 - p0) / (z0 / bm + (lz - z0) / bg);
        let exact = |z: f64| if z < z0 { p0 + q * z / bm } else { p0 + q * z0 / bm + q * (z - z0) / bg };
        let cells = n[0] * n[1] * n[2];
        let rhs = vec![0.0; cells];
        let mut p = vec![0.0; cells];
        let st = s.solve(&rhs, &mut p, 1e-12, 200).expect("converges");
        let err = (0..cells).map(|c| (p[c] - exact((c / 64) as f64 * h + 0.5 * h)).abs()).fold(0.0, f64::max);
        println!("planar ratio {ratio}: {} iterations, max error / (P1 - P0) = {:.3e}", st.iterations, err / (p1 - p0));
        // Solver tolerance 1e-12 on the residual; the error bound is the
        // residual times the condition number (~ratio * nz^2 ~ 1e7 here), so
        // 1e-9 of the pressure drop is "near solver tolerance".
        assert!(err / (p1 - p0) < 1e-9, "error {err}");
    }
}

#[test]
fn sphere_two_fluid_discrete_exact() {
    // A metal sphere (ratio 4500 and 1e4) in gas, walls and an open top: the
    // discrete solution of rhs = A p_ex is p_ex; reproduced to the solver
    // tolerance times the conditioning.
    for ratio in [RHO_METAL, 1e4] {
        let n = [32, 32, 32];
        let f = faces_from_density(n, [false; 3], &sphere_density(n, ratio));
        let (st, err) = discrete_mms(n, OPEN_TOP, &f, 1e-12, 300);
        println!("sphere ratio {ratio}: {} iterations, relative max error {err:.3e}", st.iterations);
        // Residual 1e-12 relative; condition number ~1e7 (ratio * n^2 / 4):
        // 1e-6 relative error is the bound, what is reached is printed.
        assert!(err < 1e-6, "error {err}");
    }
}

#[test]
fn iterations_flat_with_grid() {
    let mut counts = Vec::new();
    for m in [16usize, 32, 64] {
        let n = [m, m, m];
        let cells = m * m * m;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let rhs: Vec<f64> = (0..cells).map(|_| rng.random::<f64>() - 0.5).collect();
        let mut row = Vec::new();
        for (name, ratio, plane) in
            [("constant", 1.0, true), ("plane 4500", RHO_METAL, true), ("sphere 4500", RHO_METAL, false)]
        {
            let f = if plane {
                faces_from_density(n, [false; 3], &plane_density(m / 2, ratio))
            } else {
                faces_from_density(n, [false; 3], &sphere_density(n, ratio))
            };
            let mut s = solver(n, 1.0 / m as f64, OPEN_TOP, &f);
            let mut p = vec![0.0; cells];
            let st = s.solve(&rhs, &mut p, 1e-10, 500).expect("converges");
            println!("{m}^3 {name}: {} iterations, residual {:.2e}", st.iterations, st.residual_rel);
            row.push(st.iterations);
        }
        counts.push(row);
    }
    // Constant beta: the brief's bound of 30 MGPCG iterations at 1e-10.
    for row in &counts {
        assert!(row[0] <= 30, "constant-beta iterations {row:?}");
    }
}

#[test]
fn neumann_only_singular_converges() {
    // Walls everywhere with a density jump: the rhs mean is removed, the
    // solution has zero mean and satisfies the mean-free equation.
    let n = [24, 20, 16];
    let cells = n.iter().product::<usize>();
    let h = 1e-5;
    let f = faces_from_density(n, [false; 3], &sphere_density(n, RHO_METAL));
    let mut s = solver(n, h, WALLS, &f);
    assert!(s.is_singular());
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let rhs: Vec<f64> = (0..cells).map(|_| rng.random::<f64>()).collect();
    let mut p = vec![0.0; cells];
    let st = s.solve(&rhs, &mut p, 1e-10, 300).expect("converges");
    let mean_rhs = rhs.iter().sum::<f64>() / cells as f64;
    let mut ap = vec![0.0; cells];
    s.apply(&p, &mut ap).expect("apply");
    let res: Vec<f64> = rhs.iter().zip(&ap).map(|(r, a)| r - mean_rhs - a).collect();
    let b: Vec<f64> = rhs.iter().map(|r| r - mean_rhs).collect();
    let rel = norm2(&res) / norm2(&b);
    let mean_p = p.iter().sum::<f64>() / cells as f64;
    println!("singular: {} iterations, residual {rel:.2e}, mean p {mean_p:.2e}", st.iterations);
    // The solver's own tolerance (1e-10) recomputed independently, with 10 %
    // room for the different summation order.
    assert!(rel < 1.1e-10, "residual {rel}");
    // Mean removed to round-off of the pressure scale.
    assert!(mean_p.abs() < 1e-12 * max_abs(&p), "mean {mean_p}");
}

#[test]
fn periodic_sides() {
    // Fully periodic (singular), with a jump, even counts (red-black).
    let per = [Side::Periodic; 6];
    let n = [32, 16, 8];
    let f = faces_from_density(n, [true; 3], &sphere_density(n, RHO_METAL));
    let (st, err) = discrete_mms(n, per, &f, 1e-12, 300);
    println!("fully periodic 32x16x8: {} iterations, error {err:.2e}", st.iterations);
    // Tolerance 1e-12 times a condition number ~1e7.
    assert!(err < 1e-6, "error {err}");
    // Odd periodic count (x: 15 cells, lexicographic Gauss-Seidel) with an
    // open top.
    let sides = [Side::Periodic, Side::Periodic, Side::Wall, Side::Wall, Side::Wall, Side::FixedPressure(3.0)];
    let n = [15, 12, 10];
    let f = faces_from_density(n, [true, false, false], &sphere_density(n, RHO_METAL));
    let (st, err) = discrete_mms(n, sides, &f, 1e-12, 300);
    println!("periodic x (odd 15) 15x12x10: {} iterations, error {err:.2e}", st.iterations);
    assert!(err < 1e-6, "error {err}");
    // 2-D periodic in x, walls in y (singular).
    let sides = [Side::Periodic, Side::Periodic, Side::Wall, Side::Wall, Side::Wall, Side::Wall];
    let n = [64, 32, 1];
    let f = faces_from_density(n, [true, false, false], &sphere_density(n, RHO_METAL));
    let (st, err) = discrete_mms(n, sides, &f, 1e-12, 300);
    println!("2-D periodic x 64x32: {} iterations, error {err:.2e}", st.iterations);
    assert!(err < 1e-6, "error {err}");
}

#[test]
fn odd_dimensions() {
    for (n, sides) in [([30, 10, 33], OPEN_TOP), ([33, 17, 1], OPEN_TOP), ([21, 7, 33], WALLS)] {
        let f = faces_from_density(n, [false; 3], &plane_density(n[2] / 2 + 1, RHO_METAL));
        let s = solver(n, 1e-5, sides, &f);
        println!("levels {:?}", s.level_dims());
        let (st, err) = discrete_mms(n, sides, &f, 1e-12, 300);
        println!("odd {n:?}: {} iterations, error {err:.2e}", st.iterations);
        // Tolerance 1e-12 times a condition number ~1e7.
        assert!(err < 1e-6, "error {err}");
    }
}

#[test]
fn projection_is_divergence_free() {
    // Random face velocity with zero normal velocity on the walls; project
    // with a metal sphere in gas; the corrected field's divergence falls to
    // the solver tolerance relative to the initial one.
    for sides in [WALLS, OPEN_TOP] {
        let n = [24, 16, 20];
        let [nx, ny, nz] = n;
        let h = 5e-6;
        let dt = 1e-7;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut u: Vec<f64> = (0..(nx + 1) * ny * nz).map(|_| rng.random::<f64>() - 0.5).collect();
        let mut v: Vec<f64> = (0..nx * (ny + 1) * nz).map(|_| rng.random::<f64>() - 0.5).collect();
        let mut w: Vec<f64> = (0..nx * ny * (nz + 1)).map(|_| rng.random::<f64>() - 0.5).collect();
        for k in 0..nz {
            for j in 0..ny {
                u[(nx + 1) * (j + ny * k)] = 0.0;
                u[nx + (nx + 1) * (j + ny * k)] = 0.0;
            }
            for i in 0..nx {
                v[i + nx * (ny + 1) * k] = 0.0;
            }
        }
        for k in 0..nz {
            for i in 0..nx {
                v[i + nx * (ny + (ny + 1) * k)] = 0.0;
            }
        }
        for q in 0..nx * ny {
            w[q] = 0.0;
            if sides[5] == Side::Wall {
                w[q + nx * ny * nz] = 0.0;
            }
        }
        let div = |u: &[f64], v: &[f64], w: &[f64]| -> Vec<f64> {
            (0..nx * ny * nz)
                .map(|c| {
                    let (i, j, k) = (c % nx, (c / nx) % ny, c / (nx * ny));
                    (u[i + 1 + (nx + 1) * (j + ny * k)] - u[i + (nx + 1) * (j + ny * k)]
                        + v[i + nx * (j + 1 + (ny + 1) * k)]
                        - v[i + nx * (j + (ny + 1) * k)]
                        + w[c + nx * ny]
                        - w[c])
                        / h
                })
                .collect()
        };
        let d0 = div(&u, &v, &w);
        let rhs: Vec<f64> = d0.iter().map(|d| d / dt).collect();
        let f = faces_from_density(n, [false; 3], &sphere_density(n, RHO_METAL));
        let mut s = solver(n, h, sides, &f);
        let mut p = vec![0.0; nx * ny * nz];
        let st = s.solve(&rhs, &mut p, 1e-12, 300).expect("converges");
        let (mut gx, mut gy, mut gz) = (vec![0.0; u.len()], vec![0.0; v.len()], vec![0.0; w.len()]);
        s.grad_face(&p, &mut gx, &mut gy, &mut gz).expect("gradient");
        for (a, (g, b)) in u.iter_mut().zip(gx.iter().zip(&f.0)) {
            *a -= dt * b * g;
        }
        for (a, (g, b)) in v.iter_mut().zip(gy.iter().zip(&f.1)) {
            *a -= dt * b * g;
        }
        for (a, (g, b)) in w.iter_mut().zip(gz.iter().zip(&f.2)) {
            *a -= dt * b * g;
        }
        let d1 = div(&u, &v, &w);
        let rel = max_abs(&d1) / max_abs(&d0);
        println!("projection {:?}: {} iterations, max |div| relative {rel:.2e}", sides[5], st.iterations);
        // The brief's bound: 1e-9 relative, with the solve at 1e-12 (the max
        // norm of the residual is at most its 2-norm).
        assert!(rel < 1e-9, "relative divergence {rel}");
        // Walls stay impermeable.
        assert!(gx[0] == 0.0 && gy[0] == 0.0 && gz[0] == 0.0);
    }
}

#[test]
fn errors_are_reported() {
    let n = [8, 8, 8];
    let f = uniform(n, 1.0);
    let mut s = PoissonSolver::new(n, 1e-5, OPEN_TOP).expect("valid");
    let mut p = vec![0.0; 512];
    assert!(matches!(s.solve(&[0.0; 512], &mut p, 1e-8, 10), Err(FlowError::InvalidSetup(_))));
    assert!(matches!(s.set_coefficients(&f.0[1..], &f.1, &f.2), Err(FlowError::SizeMismatch { .. })));
    let mut bad = f.0.clone();
    bad[3] = -1.0;
    assert!(matches!(s.set_coefficients(&bad, &f.1, &f.2), Err(FlowError::InvalidValue { index: 3, .. })));
    s.set_coefficients(&f.0, &f.1, &f.2).expect("valid");
    let mut rhs = vec![1.0; 512];
    rhs[5] = f64::NAN;
    assert!(matches!(s.solve(&rhs, &mut p, 1e-8, 10), Err(FlowError::InvalidValue { index: 5, .. })));
    assert!(matches!(s.solve(&rhs[1..], &mut p, 1e-8, 10), Err(FlowError::SizeMismatch { .. })));
    let unpaired = [Side::Periodic, Side::Wall, Side::Wall, Side::Wall, Side::Wall, Side::Wall];
    assert!(matches!(PoissonSolver::new(n, 1e-5, unpaired), Err(FlowError::InvalidSetup(_))));
    assert!(matches!(PoissonSolver::new([0, 4, 4], 1e-5, OPEN_TOP), Err(FlowError::InvalidSetup(_))));
    // Not converged: one iteration on a jump problem; the residual is reported.
    let n = [32, 32, 32];
    let f = faces_from_density(n, [false; 3], &sphere_density(n, RHO_METAL));
    let mut s = solver(n, 1e-5, OPEN_TOP, &f);
    let mut p = vec![0.0; 32768];
    match s.solve(&vec![1.0; 32768], &mut p, 1e-12, 1) {
        Err(FlowError::NotConverged { iterations: 1, residual_rel, .. }) => assert!(residual_rel > 1e-12),
        other => panic!("expected NotConverged, got {other:?}"),
    }
}

#[test]
fn warm_start_and_determinism() {
    // A converged warm start returns at once; two solves give identical bits.
    let n = [40, 24, 33];
    let cells = n.iter().product::<usize>();
    let f = faces_from_density(n, [false; 3], &sphere_density(n, RHO_METAL));
    let mut s = solver(n, 1e-5, OPEN_TOP, &f);
    let rhs: Vec<f64> = (0..cells).map(|c| ((c * 7919) % 101) as f64 - 50.0).collect();
    let mut p = vec![0.0; cells];
    s.solve(&rhs, &mut p, 1e-10, 300).expect("converges");
    let mut q = vec![0.0; cells];
    s.solve(&rhs, &mut q, 1e-10, 300).expect("converges");
    assert_eq!(p, q);
    let st = s.solve(&rhs, &mut p, 1e-10, 300).expect("converges");
    assert_eq!(st.iterations, 0);
}

#[test]
fn the_solution_does_not_depend_on_the_thread_count() {
    // The red-black sweep cuts the planes into one slab per thread; every cell
    // must still read the values a serial sweep gives it, so a solve on 1, 2,
    // 3 and 5 threads returns the same bits (33 planes: slabs of 33, 16-17,
    // 11 and 6-7 planes, and coarse levels above and below the parallel
    // threshold).
    let n = [48, 40, 33];
    let cells = n.iter().product::<usize>();
    let f = faces_from_density(n, [false; 3], &sphere_density(n, RHO_METAL));
    let rhs: Vec<f64> = (0..cells).map(|c| ((c * 7919) % 101) as f64 - 50.0).collect();
    let solve = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a pool");
        pool.install(|| {
            let mut s = solver(n, 1e-5, OPEN_TOP, &f);
            let mut p = vec![0.0; cells];
            let st = s.solve(&rhs, &mut p, 1e-10, 300).expect("converges");
            (p, st.iterations)
        })
    };
    let serial = solve(1);
    for threads in [2, 3, 5] {
        let (p, iterations) = solve(threads);
        assert_eq!(iterations, serial.1, "{threads} threads");
        assert!(p == serial.0, "{threads} threads give other bits");
    }
}

#[test]
fn sub_box_with_boundary_pressure_matches_full_solve() {
    // Active-region use: solve a sub-box with Dirichlet sides whose per-face
    // pressures are the face averages of the full solution; the sub-box
    // equations are then the full system's rows (flux beta (p_b - p_c)/(h/2)
    // with p_b = (p_c + p_out)/2 equals beta (p_out - p_c)/h), so the sub-box
    // solution is the full one.
    let n = [32, 24, 20];
    let cells = n.iter().product::<usize>();
    let h = 1e-5;
    let f = faces_from_density(n, [false; 3], &sphere_density(n, RHO_METAL));
    let mut full = solver(n, h, OPEN_TOP, &f);
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let rhs: Vec<f64> = (0..cells).map(|_| rng.random::<f64>() - 0.5).collect();
    let mut p = vec![0.0; cells];
    full.solve(&rhs, &mut p, 1e-13, 300).expect("converges");
    let (o, m) = ([4usize, 3, 2], [24usize, 18, 16]);
    let g = |i: usize, j: usize, k: usize| p[idx(n, o[0] + i, o[1] + j, o[2] + k)];
    let bx: Vec<f64> = (0..(m[0] + 1) * m[1] * m[2])
        .map(|q| {
            let (i, j, k) = (q % (m[0] + 1), (q / (m[0] + 1)) % m[1], q / ((m[0] + 1) * m[1]));
            f.0[o[0] + i + (n[0] + 1) * (o[1] + j + n[1] * (o[2] + k))]
        })
        .collect();
    let by: Vec<f64> = (0..m[0] * (m[1] + 1) * m[2])
        .map(|q| {
            let (i, j, k) = (q % m[0], (q / m[0]) % (m[1] + 1), q / (m[0] * (m[1] + 1)));
            f.1[o[0] + i + n[0] * (o[1] + j + (n[1] + 1) * (o[2] + k))]
        })
        .collect();
    let bz: Vec<f64> = (0..m[0] * m[1] * (m[2] + 1))
        .map(|q| {
            let (i, j, k) = (q % m[0], (q / m[0]) % m[1], q / (m[0] * m[1]));
            f.2[o[0] + i + n[0] * (o[1] + j + n[1] * (o[2] + k))]
        })
        .collect();
    let outside = |i: isize, j: isize, k: isize| {
        p[idx(n, (o[0] as isize + i) as usize, (o[1] as isize + j) as usize, (o[2] as isize + k) as usize)]
    };
    let mut faces: [Vec<f64>; 6] = Default::default();
    let (mx, my, mz) = (m[0] as isize, m[1] as isize, m[2] as isize);
    for k in 0..mz {
        for j in 0..my {
            faces[0].push(0.5 * (outside(0, j, k) + outside(-1, j, k)));
            faces[1].push(0.5 * (outside(mx - 1, j, k) + outside(mx, j, k)));
        }
    }
    for k in 0..mz {
        for i in 0..mx {
            faces[2].push(0.5 * (outside(i, 0, k) + outside(i, -1, k)));
            faces[3].push(0.5 * (outside(i, my - 1, k) + outside(i, my, k)));
        }
    }
    for j in 0..my {
        for i in 0..mx {
            faces[4].push(0.5 * (outside(i, j, 0) + outside(i, j, -1)));
            faces[5].push(0.5 * (outside(i, j, mz - 1) + outside(i, j, mz)));
        }
    }
    let mut sub = solver(m, h, [Side::FixedPressure(0.0); 6], &(bx, by, bz));
    for (side, v) in faces.iter().enumerate() {
        sub.set_boundary_pressure(side, Some(v)).expect("fixed side");
    }
    let sub_rhs: Vec<f64> = (0..m.iter().product::<usize>())
        .map(|q| rhs[idx(n, o[0] + q % m[0], o[1] + (q / m[0]) % m[1], o[2] + q / (m[0] * m[1]))])
        .collect();
    let mut ps = vec![0.0; sub_rhs.len()];
    let st = sub.solve(&sub_rhs, &mut ps, 1e-13, 300).expect("converges");
    let scale = max_abs(&p);
    let err =
        (0..ps.len()).map(|q| (ps[q] - g(q % m[0], (q / m[0]) % m[1], q / (m[0] * m[1]))).abs()).fold(0.0, f64::max);
    println!("sub-box {m:?}: {} iterations, max error / max p = {:.2e}", st.iterations, err / scale);
    // Both solves at 1e-13 relative residual, condition ~1e7: 1e-8.
    assert!(err / scale < 1e-8, "error {}", err / scale);
    // The per-face values reach the face gradients too: the gradient on the
    // x- face of the sub-box equals the full one on that interior face.
    let (mut gx, mut gy, mut gz) =
        (vec![0.0; (m[0] + 1) * m[1] * m[2]], vec![0.0; m[0] * (m[1] + 1) * m[2]], vec![0.0; m[0] * m[1] * (m[2] + 1)]);
    sub.grad_face(&ps, &mut gx, &mut gy, &mut gz).expect("gradient");
    let full_g = (outside(0, 0, 0) - outside(-1, 0, 0)) / h;
    assert!((gx[0] - full_g).abs() <= 1e-8 * full_g.abs().max(scale / h), "{} vs {full_g}", gx[0]);
}

/// Iterations with each coarse-coefficient averaging for the ratio-1e4 sphere
/// and plane (printed; the choice of the default rests on it).
#[test]
#[ignore]
fn report_averaging() {
    for m in [32usize, 64] {
        let n = [m, m, m];
        let cells = m * m * m;
        let rhs: Vec<f64> = (0..cells).map(|c| ((c * 7919) % 101) as f64 - 50.0).collect();
        for (name, plane) in [("plane", true), ("sphere", false)] {
            for ratio in [RHO_METAL, 1e4] {
                let f = if plane {
                    faces_from_density(n, [false; 3], &plane_density(m / 2 + 1, ratio))
                } else {
                    faces_from_density(n, [false; 3], &sphere_density(n, ratio))
                };
                for avg in [CoarseAveraging::Arithmetic, CoarseAveraging::Harmonic, CoarseAveraging::SeriesNormal] {
                    let mut s = PoissonSolver::new(n, 1e-5, OPEN_TOP).expect("valid").with_averaging(avg);
                    s.set_coefficients(&f.0, &f.1, &f.2).expect("valid");
                    let mut p = vec![0.0; cells];
                    let it = match s.solve(&rhs, &mut p, 1e-10, 1000) {
                        Ok(st) => format!("{}", st.iterations),
                        Err(e) => format!("{e}"),
                    };
                    println!("{m}^3 {name} ratio {ratio}: {avg:?} {it}");
                }
            }
        }
    }
}

/// Process CPU time (all threads), s, from /proc/self/stat (utime + stime in
/// clock ticks, taken as the Linux default of 100 per second); `NAN` where
/// unavailable. With `RAYON_NUM_THREADS=1` it is the compute time of the
/// solve, much less sensitive to other load on the machine than wall time.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    let Some(tail) = stat.rsplit(") ").next() else {
        return f64::NAN;
    };
    let fields: Vec<&str> = tail.split_whitespace().collect();
    let tick = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
    (tick(11) + tick(12)) / 100.0
}

/// The benchmark figure: ~1 M cells (128 x 128 x 64) and the real grids
/// 120 x 40 x 60 and 210 x 70 x 33, walls and an open top, constant beta, a
/// 4500 jump across the mid-height plane and across a sphere, and a 1e4
/// sphere; iterations, set-up and solve time (wall and CPU), cell-updates
/// per second; then the smoothing-sweep count on the 1 M sphere.
#[test]
#[ignore]
fn report_benchmark() {
    println!("rayon threads {}", rayon::current_num_threads());
    for n in [[128usize, 128, 64], [120, 40, 60], [210, 70, 33]] {
        let cells = n.iter().product::<usize>();
        let rhs: Vec<f64> = (0..cells).map(|c| ((c * 7919) % 101) as f64 - 50.0).collect();
        for (name, f) in [
            ("constant", uniform(n, 1.0)),
            ("plane 4500", faces_from_density(n, [false; 3], &plane_density(n[2] / 2, RHO_METAL))),
            ("sphere 4500", faces_from_density(n, [false; 3], &sphere_density(n, RHO_METAL))),
            ("sphere 1e4", faces_from_density(n, [false; 3], &sphere_density(n, 1e4))),
        ] {
            let mut s = PoissonSolver::new(n, 2e-6, OPEN_TOP).expect("valid");
            let (t, c) = (Instant::now(), cpu_seconds());
            s.set_coefficients(&f.0, &f.1, &f.2).expect("valid");
            let (setup, setup_cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - c);
            for tol in [1e-8, 1e-10] {
                let mut p = vec![0.0; cells];
                let (t, c) = (Instant::now(), cpu_seconds());
                let st = s.solve(&rhs, &mut p, tol, 1000).expect("converges");
                let (dt, cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - c);
                println!(
                    "{n:?} {name} tol {tol:e}: levels {}, {} iterations, set-up {setup:.3} s (cpu {setup_cpu:.2}), solve {dt:.3} s (cpu {cpu:.2}), {:.3e} cells/s per solve, {:.3e} cell-iterations/s (wall)",
                    st.levels,
                    st.iterations,
                    cells as f64 / dt,
                    (cells * st.iterations) as f64 / dt
                );
            }
        }
    }
    let n = [128, 128, 64];
    let cells = n.iter().product::<usize>();
    let rhs: Vec<f64> = (0..cells).map(|c| ((c * 7919) % 101) as f64 - 50.0).collect();
    let f = faces_from_density(n, [false; 3], &sphere_density(n, RHO_METAL));
    for nu in [1, 2, 3] {
        let mut s = PoissonSolver::new(n, 2e-6, OPEN_TOP).expect("valid").with_smoothing(nu);
        s.set_coefficients(&f.0, &f.1, &f.2).expect("valid");
        let mut p = vec![0.0; cells];
        let (t, c) = (Instant::now(), cpu_seconds());
        let st = s.solve(&rhs, &mut p, 1e-10, 1000).expect("converges");
        let (dt, cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - c);
        println!(
            "{n:?} sphere 4500 sweeps {nu} tol 1e-10: {} iterations, solve {dt:.3} s (cpu {cpu:.2})",
            st.iterations
        );
    }
}
