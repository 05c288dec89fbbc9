//! Verification of the native VOF advection: exact initial
//! fractions, divergence-free face fields, mass to round-off, bounds, the
//! translated disc and the reversed vortex's convergence order.
//! Formulas: docs/verification.md#interface-advection.

use slmsim::mesh::Grid;
use slmsim::native::vof::isoadvector::{iso_face, submerged_area};
use slmsim::native::vof::plic::{cell_alpha, line_alpha, line_fraction, rect_area};
use slmsim::native::vof::shapes::{Shape, VORTEX_DISC, ZALESAK_DISC};
use slmsim::native::vof::{
    advect, cut_geometry, interface_normal, run_benchmark, Advector, Benchmark, Boundary, Flow, Scheme, Settings,
    VofError,
};

fn unit(n: usize) -> Grid {
    Grid { nx: n, ny: n, nz: 1, cell_size: 1.0 / n as f64 }
}

#[test]
fn exact_fractions_sum_to_the_shape_area() {
    for (shape, exact) in [
        (VORTEX_DISC, std::f64::consts::PI * 0.15 * 0.15),
        (Shape::Disc { centre: [0.31, 0.47], radius: 0.2 }, std::f64::consts::PI * 0.04),
    ] {
        for n in [7, 32, 101] {
            let g = unit(n);
            let a = shape.fractions(&g);
            let sum: f64 = a.iter().sum::<f64>() * g.cell_size * g.cell_size;
            assert!((sum - exact).abs() < 1e-13, "{n}: {sum} vs {exact}");
            assert!(a.iter().all(|&x| (0.0..=1.0).contains(&x)));
        }
    }
    // Slotted disc: the disc minus the slot's part of it; the slot (width w,
    // from the disc's bottom to y = 0.85) removes w * (0.85 - y_bottom) minus
    // the two thin circular segments below, computed here by a fine sum.
    let g = unit(64);
    let a = ZALESAK_DISC.fractions(&g);
    let sum: f64 = a.iter().sum::<f64>() * g.cell_size * g.cell_size;
    assert!((sum - ZALESAK_DISC.area()).abs() < 1e-13);
    let (r, w, c): (f64, f64, f64) = (0.15, 0.06, 0.75);
    let y_b = c - (r * r - (w / 2.0).powi(2)).sqrt();
    let m = 200_000;
    let seg: f64 = (0..m)
        .map(|k| {
            let x = -w / 2.0 + (k as f64 + 0.5) * w / m as f64;
            (c - (r * r - x * x).sqrt()).max(0.0) - (c - r)
        })
        .sum::<f64>()
        * w
        / m as f64;
    let seg_exact_ish = w * (y_b - (c - r)) - seg;
    let expect = std::f64::consts::PI * r * r - w * (0.85 - y_b) - seg_exact_ish;
    assert!((sum - expect).abs() < 1e-9, "{sum} vs {expect}");
}

#[test]
fn face_fields_are_discretely_divergence_free() {
    let g = unit(40);
    for (flow, b) in [
        (Flow::SolidRotation { centre: [0.5, 0.5], period: 1.0, cap_radius: 0.5 }, Boundary::Closed),
        (Flow::ReversedVortex { period: 8.0 }, Boundary::Closed),
        (Flow::Translation { velocity: [1.0, 0.7] }, Boundary::Periodic),
    ] {
        let v = flow.face_velocity(&g, b);
        assert!(v.max_divergence(&g) < 1e-11, "{flow:?}: {}", v.max_divergence(&g));
    }
    let g3 = Grid { nx: 10, ny: 10, nz: 10, cell_size: 0.1 };
    let v = Flow::Deformation3d { period: 3.0 }.face_velocity(&g3, Boundary::Closed);
    assert!(v.max_divergence(&g3) < 1e-11, "{}", v.max_divergence(&g3));
}

#[test]
fn scheme_names_round_trip() {
    for s in Scheme::ALL {
        assert_eq!(s.name().parse::<Scheme>().unwrap(), s);
    }
    assert!("mules".parse::<Scheme>().is_err());
}

#[test]
fn plic_cut_area_and_its_inverse_round_trip() {
    for k in 0..64 {
        let th = 0.1 + k as f64 * std::f64::consts::TAU / 64.0;
        let (c, s) = (th.cos(), th.sin());
        let norm = c.abs() + s.abs();
        let n = [c / norm, s / norm];
        for f in [1e-9, 0.01, 0.2, 0.5, 0.73, 0.999, 1.0 - 1e-9] {
            let al = line_alpha(n[0].abs(), n[1].abs(), f);
            assert!((line_fraction(n[0].abs(), n[1].abs(), al) - f).abs() < 1e-12);
            let al = cell_alpha(n, f);
            assert!((rect_area(n, al, 0.0, 1.0, 0.0, 1.0) - f).abs() < 1e-12, "{n:?} {f}");
        }
    }
    // Cut geometry of a half cell: y <= 0.5.
    let g = cut_geometry(0.5, [0.0, 1.0]).unwrap();
    assert!((g.interface_length - 1.0).abs() < 1e-12);
    assert!((g.metal_centroid[0] - 0.5).abs() < 1e-12 && (g.metal_centroid[1] - 0.25).abs() < 1e-12);
    // A corner triangle x + y <= 0.5 (fraction 1/8): centroid (1/6, 1/6).
    let g = cut_geometry(0.125, [1.0, 1.0]).unwrap();
    assert!((g.interface_length - 0.5f64.sqrt()).abs() < 1e-12);
    assert!((g.metal_centroid[0] - 1.0 / 6.0).abs() < 1e-12);
    assert!(cut_geometry(1.0, [1.0, 0.0]).is_none());
}

#[test]
fn interface_normal_points_out_of_the_metal() {
    let g = unit(32);
    let a = VORTEX_DISC.fractions(&g);
    // Top of the disc (0.5, 0.9): the normal points up.
    let n = interface_normal(&g, &a, Boundary::Closed, 16, 28);
    assert!(n[1] > 0.9, "{n:?}");
}

#[test]
fn isoface_of_a_linear_field_is_exact() {
    // Corner values of f = 0.3 + 0.4 x - 0.2 y: isolines are straight lines.
    let v = [0.3, 0.7, 0.5, 0.1];
    for alpha in [0.05, 0.3, 0.5, 0.8, 0.97] {
        let face = iso_face(&v, alpha).unwrap();
        assert!((submerged_area(&v, face.value) - alpha).abs() < 1e-12, "{alpha}");
        // Normal out of the metal: along -grad f.
        let gn = (0.4f64).hypot(0.2);
        assert!((face.normal[0] + 0.4 / gn).abs() < 1e-12 && (face.normal[1] - 0.2 / gn).abs() < 1e-12);
    }
    assert!(iso_face(&[0.5; 4], 0.5).is_none());
}

/// A stress field: random fractions everywhere, so many cells would leave
/// [0, 1]; the bounding must keep them in and keep mass to round-off.
#[test]
fn isoadvector_bounding_is_conservative_on_a_random_field() {
    let g = unit(48);
    let mut seed: u64 = 0x9e3779b97f4a7c15;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut a: Vec<f64> =
        (0..g.cells()).map(|_| if rnd() < 0.3 { rnd() } else { (rnd() < 0.5) as u8 as f64 }).collect();
    let vel = Flow::ReversedVortex { period: 8.0 }.face_velocity(&g, Boundary::Closed);
    let dt = 0.5 * g.cell_size;
    let st = Settings::default();
    let m0: f64 = a.iter().sum();
    let mut adv = Advector::new();
    let mut moved = 0.0;
    let mut limited = 0;
    for s in 0..40 {
        let r = adv.advect(Scheme::IsoAdvector, &g, &mut a, &vel.view(), dt, &st, s).unwrap();
        assert!(r.alpha_min >= -1e-12 && r.alpha_max <= 1.0 + 1e-12, "step {s}: {r:?}");
        moved += r.redistributed;
        limited += r.limited_cells;
    }
    assert!(limited > 0, "the stress field must exercise the bounding");
    let m1: f64 = a.iter().sum();
    assert!(((m1 - m0) / m0).abs() < 1e-13, "{m0} -> {m1} (clean-up moved {moved})");
}

#[test]
fn bad_input_is_an_error() {
    let g = unit(16);
    let vel = Flow::Translation { velocity: [1.0, 0.0] }.face_velocity(&g, Boundary::Periodic);
    let mut a = vec![0.0; g.cells()];
    let st = Settings::default();
    let too_long = 0.9 * g.cell_size;
    assert!(matches!(advect(Scheme::Plic, &g, &mut a, &vel.view(), too_long, &st, 0), Err(VofError::Courant { .. })));
    let mut short = vec![0.0; 3];
    assert!(advect(Scheme::IsoAdvector, &g, &mut short, &vel.view(), 1e-3, &st, 0).is_err());
    // nz = 2 suits neither scheme (isoAdvector now also runs 3-D, nz >= 3).
    let g3 = Grid { nx: 16, ny: 16, nz: 2, cell_size: 1.0 / 16.0 };
    let mut a3 = vec![0.0; g3.cells()];
    assert!(matches!(
        advect(Scheme::IsoAdvector, &g3, &mut a3, &vel.view(), 1e-3, &st, 0),
        Err(VofError::NotTwoD { .. })
    ));
}

#[test]
fn mass_and_bounds_over_full_benchmarks() {
    let st = Settings::default();
    for scheme in Scheme::ALL {
        for bench in [Benchmark::Zalesak, Benchmark::ReversedVortex { period: 8.0 }, Benchmark::Translation] {
            let r = run_benchmark(scheme, bench, 64, 0.5, &st).unwrap();
            println!(
                "{:12} {:12} E {:.4e} dm {:+.2e} alpha in [{:+.1e}, 1{:+.1e}] {:.2e} cell-steps/s",
                r.scheme,
                r.case,
                r.shape_error,
                r.mass_change_rel,
                r.alpha_min,
                r.alpha_max - 1.0,
                r.cell_steps_per_s
            );
            assert!(r.mass_change_rel.abs() < 1e-12, "{scheme} {}: {}", r.case, r.mass_change_rel);
            assert!(r.alpha_min >= -1e-12 && r.alpha_max <= 1.0 + 1e-12, "{scheme} {}", r.case);
        }
    }
}

#[test]
fn translated_disc_returns_with_error_falling_with_the_grid() {
    let st = Settings::default();
    for scheme in Scheme::ALL {
        let mut last = f64::INFINITY;
        for n in [32, 64, 128] {
            let r = run_benchmark(scheme, Benchmark::Translation, n, 0.5, &st).unwrap();
            println!("{:12} translation {n:4} E {:.4e} steps {}", r.scheme, r.shape_error, r.steps);
            assert!(r.shape_error < last, "{scheme} at {n}: {} after {last}", r.shape_error);
            assert!(r.shape_error < 0.05);
            last = r.shape_error;
        }
    }
}

/// Least-squares slope of ln E against ln n (minus: the order).
fn fitted_order(ns: &[usize], es: &[f64]) -> f64 {
    let xs: Vec<f64> = ns.iter().map(|&n| (n as f64).ln()).collect();
    let ys: Vec<f64> = es.iter().map(|e| e.ln()).collect();
    let m = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / m, ys.iter().sum::<f64>() / m);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    -sxy / sxx
}

#[test]
fn reversed_vortex_converges_at_order_above_one_and_a_half() {
    let st = Settings::default();
    let ns = [32, 64, 128];
    println!("scheme        n      E           L1          mass change  cell-steps/s");
    for scheme in Scheme::ALL {
        let mut es = Vec::new();
        for &n in &ns {
            let r = run_benchmark(scheme, Benchmark::ReversedVortex { period: 8.0 }, n, 0.5, &st).unwrap();
            println!(
                "{:12} {n:4}  {:.4e}  {:.4e}  {:+.2e}    {:.2e}",
                r.scheme, r.shape_error, r.l1, r.mass_change_rel, r.cell_steps_per_s
            );
            es.push(r.shape_error);
        }
        let p = fitted_order(&ns, &es);
        println!("{scheme}: fitted order {p:.2}");
        assert!(p >= 1.5, "{scheme}: order {p}");
        // The published anchor at 128 (OpenFOAM plicRDF, L1 = 2.3e-3).
        assert!(es[2] * VORTEX_DISC.area() < 2.3e-3, "{scheme}: L1 at 128 above plicRDF's");
    }
}

/// The report tables (slow: `cargo test --release --test vof_native report -- --ignored --nocapture`).
#[test]
#[ignore]
fn report_tables() {
    let st = Settings::default();
    println!("reversed vortex T = 8, Courant 0.5 at max speed 1");
    println!("scheme        n      L1          E           mass change  alpha_min   alpha_max-1  cell-steps/s  wall s");
    for scheme in Scheme::ALL {
        for n in [32, 64, 128, 256] {
            let r = run_benchmark(scheme, Benchmark::ReversedVortex { period: 8.0 }, n, 0.5, &st).unwrap();
            println!(
                "{:12} {n:4}  {:.3e}  {:.4e}  {:+.2e}    {:+.1e}   {:+.1e}     {:.3e}     {:.2}",
                r.scheme,
                r.l1,
                r.shape_error,
                r.mass_change_rel,
                r.alpha_min,
                r.alpha_max - 1.0,
                r.cell_steps_per_s,
                r.wall_time_s
            );
        }
    }
    for n in [32, 64] {
        let r = run_benchmark(Scheme::Plic, Benchmark::Deformation3d { period: 3.0 }, n, 0.5, &st).unwrap();
        println!(
            "plic         deformation3d {n:3}  L1 {:.3e}  E {:.4e}  dm {:+.2e}  [{:+.1e}, 1{:+.1e}]  {:.3e} cell-steps/s  {} steps",
            r.l1,
            r.shape_error,
            r.mass_change_rel,
            r.alpha_min,
            r.alpha_max - 1.0,
            r.cell_steps_per_s,
            r.steps
        );
    }
    for (bench, n) in [
        (Benchmark::Zalesak, 64),
        (Benchmark::Zalesak, 200),
        (Benchmark::ReversedVortex { period: 8.0 }, 64),
        (Benchmark::Translation, 64),
        (Benchmark::Translation, 128),
    ] {
        for scheme in Scheme::ALL {
            let r = run_benchmark(scheme, bench, n, 0.5, &st).unwrap();
            println!(
                "{:12} {:8} {n:4}  E {:.4e}  dm {:+.2e}  [{:+.1e}, 1{:+.1e}]  {:.3e} cell-steps/s  {} steps",
                r.scheme,
                r.case,
                r.shape_error,
                r.mass_change_rel,
                r.alpha_min,
                r.alpha_max - 1.0,
                r.cell_steps_per_s,
                r.steps
            );
        }
    }
}

#[test]
fn cube_cut_volume_matches_quadrature_and_inverts() {
    use slmsim::native::vof::plic3d::{box_volume, cube_alpha, cube_fraction};
    // Midpoint quadrature of the indicator on a fine grid of columns: the
    // column height is exact, so only the x-y quadrature errs (~1e-5).
    let brute = |m: [f64; 3], al: f64| {
        let k = 400;
        let mut v = 0.0;
        for i in 0..k {
            for j in 0..k {
                let (x, y) = ((i as f64 + 0.5) / k as f64, (j as f64 + 0.5) / k as f64);
                v += ((al - m[0] * x - m[1] * y) / m[2]).clamp(0.0, 1.0);
            }
        }
        v / (k * k) as f64
    };
    for m in [[0.2, 0.3, 0.5], [0.0, 0.4, 0.6], [1e-7, 0.5, 0.5 - 1e-7], [1.0 / 3.0; 3], [0.1, 0.1, 0.8]] {
        for al in [0.05, 0.15, 0.3, 0.5, 0.77, 0.95] {
            let v = cube_fraction(m, al);
            assert!((v - brute(m, al)).abs() < 2e-5, "{m:?} {al}: {v} vs {}", brute(m, al));
            let back = cube_alpha(m, v);
            assert!((cube_fraction(m, back) - v).abs() < 1e-13, "{m:?} {al}");
        }
        // Symmetry about the half volume.
        assert!((cube_fraction(m, 0.3) + cube_fraction(m, 1.0 - 0.3) - 1.0).abs() < 1e-14);
    }
    let n = [-0.2, 0.5, -0.3];
    assert!((box_volume(n, 10.0, [0.0; 3], [1.0, 0.5, 2.0]) - 1.0).abs() < 1e-14);
}

#[test]
fn sphere_fractions_hold_its_volume() {
    let g = Grid { nx: 20, ny: 20, nz: 20, cell_size: 0.05 };
    let s = slmsim::native::vof::shapes::LEVEQUE_SPHERE;
    let v: f64 = s.fractions(&g).iter().sum::<f64>() * g.cell_volume();
    assert!((v - s.area()).abs() < 1e-12 * s.area().max(1.0) * 10.0, "{v} vs {}", s.area());
}

#[test]
fn plic_3d_deformation_conserves_mass_and_stays_bounded() {
    let st = Settings::default();
    let mut last = f64::INFINITY;
    for n in [16, 32] {
        let r = run_benchmark(Scheme::Plic, Benchmark::Deformation3d { period: 3.0 }, n, 0.5, &st).unwrap();
        println!(
            "plic deformation3d {n:3}: E {:.4e} dm {:+.2e} [{:+.1e}, 1{:+.1e}] {:.2e} cell-steps/s {} steps",
            r.shape_error,
            r.mass_change_rel,
            r.alpha_min,
            r.alpha_max - 1.0,
            r.cell_steps_per_s,
            r.steps
        );
        assert!(r.mass_change_rel.abs() < 1e-12);
        assert!(r.alpha_min >= -1e-12 && r.alpha_max <= 1.0 + 1e-12);
        assert!(r.shape_error < last);
        last = r.shape_error;
    }
}

#[test]
fn cut_geometry_3d_matches_simple_shapes() {
    use slmsim::native::vof::plic3d::cut_geometry3;
    // A slab z <= 0.3: area 1, centroid (0.5, 0.5, 0.15).
    let g = cut_geometry3(0.3, [0.0, 0.0, 1.0]).unwrap();
    assert!((g.interface_area - 1.0).abs() < 1e-12 && (g.metal_centroid[2] - 0.15).abs() < 1e-12, "{g:?}");
    // A corner tetrahedron x + y + z <= 0.3 (f = 0.3^3 / 6): centroid 0.3 / 4,
    // interface an equilateral triangle of side 0.3 sqrt 2.
    let f = 0.3f64.powi(3) / 6.0;
    let g = cut_geometry3(f, [1.0, 1.0, 1.0]).unwrap();
    let side = 0.3 * 2f64.sqrt();
    assert!((g.interface_area - 3f64.sqrt() / 4.0 * side * side).abs() < 1e-12, "{g:?}");
    for d in 0..3 {
        assert!((g.metal_centroid[d] - 0.075).abs() < 1e-12, "{g:?}");
    }
    // Reflected: the same tetrahedron at the (1, 1, 1) corner.
    let g = cut_geometry3(f, [-1.0, -1.0, -1.0]).unwrap();
    assert!((g.metal_centroid[0] - 0.925).abs() < 1e-12);
    // A 2-D line through the cube agrees with the 2-D geometry.
    let g2 = cut_geometry(0.4, [0.3, 0.7]).unwrap();
    let g3 = cut_geometry3(0.4, [0.3, 0.7, 0.0]).unwrap();
    assert!((g2.interface_length - g3.interface_area).abs() < 1e-12);
    assert!((g2.metal_centroid[0] - g3.metal_centroid[0]).abs() < 1e-12);
    assert!((g2.metal_centroid[1] - g3.metal_centroid[1]).abs() < 1e-12);
}
