//! 3-D isoAdvector (`slmsim::native::vof::isoadvector3d`): the cube cut and
//! its inverse, mass and bounds over LeVeque's deformation, convergence in
//! translation, and accuracy against 3-D PLIC.

use slmsim::mesh::Grid;
use slmsim::native::vof::isoadvector3d::{cell_iso_face, cube_cut, iso_face3, iso_value};
use slmsim::native::vof::plic3d::{box_volume, cut_geometry3};
use slmsim::native::vof::{advect, run_benchmark, Benchmark, Boundary, Scheme, Settings, VofError};

/// A small deterministic generator (SplitMix64), uniform in [0, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn corner(b: usize) -> [f64; 3] {
    [(b & 1) as f64, ((b >> 1) & 1) as f64, ((b >> 2) & 1) as f64]
}

#[test]
fn linear_field_cut_is_the_exact_plane_cut_and_inverts() {
    let mut rng = Rng(7);
    let mut worst_v: f64 = 0.0;
    let mut worst_f: f64 = 0.0;
    for case in 0..2000 {
        // Normals of every sign, including axis-aligned and diagonal ones.
        let n = match case {
            0 => [0.0, 0.0, 1.0],
            1 => [1.0, 1.0, 1.0],
            2 => [-0.3, 0.7, 0.0],
            _ => [rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5],
        };
        let lo = n[0].min(0.0) + n[1].min(0.0) + n[2].min(0.0);
        let hi = n[0].max(0.0) + n[1].max(0.0) + n[2].max(0.0);
        let al = lo + (0.02 + 0.96 * rng.next()) * (hi - lo);
        // v = -n . x: submerged (v >= f) is n . x <= al at f = -al.
        let mut v = [0.0; 8];
        for (b, vb) in v.iter_mut().enumerate() {
            let p = corner(b);
            *vb = -(n[0] * p[0] + n[1] * p[1] + n[2] * p[2]);
        }
        let exact = box_volume(n, al, [0.0; 3], [1.0; 3]);
        let cut = cube_cut(&v, -al);
        // Both are exact to round-off (~1e-16 per term): 1e-12 is a wide margin.
        assert!((cut.volume - exact).abs() < 1e-12, "{n:?} {al}: {} vs {exact}", cut.volume);
        worst_v = worst_v.max((cut.volume - exact).abs());
        if exact > 1e-6 && exact < 1.0 - 1e-6 {
            let (f, c, ok) = iso_value(&v, exact).unwrap();
            assert!(ok);
            // The inverse solve is polished to ~1e-15 in volume; 1e-12 margin.
            assert!((c.volume - exact).abs() < 1e-12, "{n:?} {al}: volume {} vs {exact}", c.volume);
            // The iso-value: volume error / (dV/df = isoface area / |n|), and
            // the area is >= ~1e-4 here, so 1e-9 bounds it with margin.
            assert!((f + al).abs() < 1e-9, "{n:?} {al}: f {f} vs {}", -al);
            worst_f = worst_f.max((f + al).abs());
            // A plane: the isoface is the PLIC polygon.
            let face = iso_face3(&v, exact).unwrap();
            let g = cut_geometry3(exact, n).unwrap();
            for d in 0..3 {
                assert!((face.normal[d] - g.normal[d]).abs() < 1e-9, "{n:?} {al}: {face:?} {g:?}");
            }
            // Area of a planar polygon (fan of exact triangles) vs the
            // closed-form PLIC area: round-off only, 1e-11 is a margin.
            assert!((face.area - g.interface_area).abs() < 1e-11, "{n:?} {al}: {face:?} {g:?}");
            let on = n[0] * face.centre[0] + n[1] * face.centre[1] + n[2] * face.centre[2] - al;
            assert!(on.abs() < 1e-12, "centre off the plane by {on}");
        }
    }
    println!("linear fields: worst |V - V_plane| {worst_v:.2e}, worst |f - f_plane| {worst_f:.2e}");
}

#[test]
fn multi_loop_cut_is_exact() {
    // High values on the four even corners: the dry part is four corner
    // tetrahedra of leg f (faces resolved "submerged connected"), four loops.
    let mut v = [0.0; 8];
    for b in [0, 3, 5, 6] {
        v[b] = 1.0;
    }
    for f in [0.1, 0.37, 0.5, 0.81] {
        let c = cube_cut(&v, f);
        let exact = 1.0 - 4.0 * f * f * f / 6.0;
        // Closed-form polyhedron: round-off only.
        assert!((c.volume - exact).abs() < 1e-14, "{f}: {} vs {exact}", c.volume);
        // The four isofaces' area vectors cancel by symmetry.
        assert!(c.area_vector.iter().all(|s| s.abs() < 1e-14), "{c:?}");
    }
}

#[test]
fn iso_value_of_random_fields_reproduces_alpha() {
    let mut rng = Rng(11);
    let mut worst: f64 = 0.0;
    let mut gaps = 0;
    let mut worst_gap: f64 = 0.0;
    for case in 0..20000 {
        let mut v = [0.0; 8];
        for vb in v.iter_mut() {
            *vb = rng.next();
        }
        if case % 7 == 0 {
            // Ties between vertex values (flat edges, as near bulk cells).
            v[3] = v[1];
            v[5] = v[0];
        }
        let alpha = match case % 5 {
            0 => 1e-7 * (1.0 + rng.next()),
            1 => 1.0 - 1e-7 * (1.0 + rng.next()),
            _ => rng.next(),
        };
        let (f, c, ok) = iso_value(&v, alpha).unwrap();
        assert!(f.is_finite());
        let err = (c.volume - alpha).abs();
        if ok {
            // The cut volume is exactly cubic per bracket and the root is
            // polished against the true volume: round-off of ~1e-16 per
            // term; the requested 1e-10 leaves a wide margin.
            assert!(err < 1e-10, "{v:?} alpha {alpha}: got {}", c.volume);
            worst = worst.max(err);
        } else {
            // Not attainable (a saddle face appears at f*, see iso_value's
            // docs): f* is a vertex value and the cut is a one-sided limit
            // there.
            gaps += 1;
            assert!(v.contains(&f), "{v:?} alpha {alpha}: f* = {f} is no vertex value");
            worst_gap = worst_gap.max(err);
        }
    }
    println!("random vertex fields: worst |V(f*) - alpha| = {worst:.2e}; {gaps} of 20000 alpha in a saddle gap (worst miss {worst_gap:.2e})");
    // Fields monotone along every axis have no saddle face (a face's extreme
    // corners are diagonal), so only the fan-centre jump remains (see
    // iso_value's docs): count how often and by how much alpha is missed.
    let (mut gaps_m, mut worst_m, mut miss_m) = (0, 0.0f64, 0.0f64);
    for case in 0..20000 {
        let g = [0.2 + rng.next(), 0.2 + rng.next(), 0.2 + rng.next()];
        let sg = [(case & 1) as f64 * 2.0 - 1.0, (case & 2) as f64 - 1.0, ((case & 4) / 2) as f64 - 1.0];
        let mut v = [0.0; 8];
        for (b, vb) in v.iter_mut().enumerate() {
            let p = corner(b);
            // Noise below the smallest edge difference keeps monotonicity.
            *vb = sg[0] * g[0] * p[0] + sg[1] * g[1] * p[1] + sg[2] * g[2] * p[2] + 0.09 * (rng.next() - 0.5);
        }
        let alpha = match case % 5 {
            0 => 1e-7 * (1.0 + rng.next()),
            1 => 1.0 - 1e-7 * (1.0 + rng.next()),
            _ => rng.next(),
        };
        let (f, c, ok) = iso_value(&v, alpha).unwrap();
        let err = (c.volume - alpha).abs();
        if ok {
            // As above: exact cubic + polish, round-off only.
            assert!(err < 1e-10, "{v:?} alpha {alpha}: got {}", c.volume);
            worst_m = worst_m.max(err);
        } else {
            assert!(v.contains(&f), "{v:?} alpha {alpha}: f* = {f} is no vertex value");
            gaps_m += 1;
            miss_m = miss_m.max(err);
        }
    }
    println!("monotone vertex fields: worst |V(f*) - alpha| = {worst_m:.2e}; {gaps_m} of 20000 in a gap (worst miss {miss_m:.2e})");
}

#[test]
fn cell_iso_face_of_a_sphere_points_outward() {
    let n = 16;
    let g = Grid { nx: n, ny: n, nz: n, cell_size: 1.0 / n as f64 };
    let s = slmsim::native::vof::shapes::LEVEQUE_SPHERE;
    let a = s.fractions(&g);
    let mut count = 0;
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                if let Some(face) = cell_iso_face(&g, &a, Boundary::Closed, [i, j, k], 1e-8).unwrap() {
                    let x = [
                        (i as f64 + face.centre[0]) * g.cell_size - 0.35,
                        (j as f64 + face.centre[1]) * g.cell_size - 0.35,
                        (k as f64 + face.centre[2]) * g.cell_size - 0.35,
                    ];
                    let r = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
                    let cosang = (x[0] * face.normal[0] + x[1] * face.normal[1] + x[2] * face.normal[2]) / r;
                    // Radius 2.4 cells: the vertex-averaged field is smooth
                    // but coarse; the isoface lies within a cell of the
                    // sphere and its normal within ~30 degrees of radial.
                    assert!((r - 0.15).abs() < g.cell_size, "cell {i} {j} {k}: r {r}");
                    assert!(cosang > 0.85, "cell {i} {j} {k}: cos {cosang}");
                    count += 1;
                }
            }
        }
    }
    assert!(count > 50);
    assert!(cell_iso_face(&g, &a, Boundary::Closed, [n, 0, 0], 1e-8).is_err());
    assert!(cell_iso_face(&g, &a[1..], Boundary::Closed, [0, 0, 0], 1e-8).is_err());
}

#[test]
fn three_d_grids_are_accepted_and_nz_2_refused() {
    let g = Grid { nx: 8, ny: 8, nz: 2, cell_size: 0.125 };
    let vel = slmsim::native::vof::FaceVelocity::zeros(&g, Boundary::Periodic);
    let mut a = vec![0.0; g.cells()];
    let st = Settings::default();
    assert!(matches!(
        advect(Scheme::IsoAdvector, &g, &mut a, &vel.view(), 1e-3, &st, 0),
        Err(VofError::NotTwoD { .. })
    ));
    let g = Grid { nx: 8, ny: 8, nz: 3, cell_size: 0.125 };
    let vel = slmsim::native::vof::FaceVelocity::zeros(&g, Boundary::Periodic);
    let mut a = vec![0.5; g.cells()];
    assert!(advect(Scheme::IsoAdvector, &g, &mut a, &vel.view(), 1e-3, &st, 0).is_ok());
}

#[test]
fn deformation3d_conserves_mass_and_stays_bounded() {
    let st = Settings::default();
    let r = run_benchmark(Scheme::IsoAdvector, Benchmark::Deformation3d { period: 3.0 }, 32, 0.5, &st).unwrap();
    println!(
        "isoadvector deformation3d 32: E {:.4e} dm {:+.2e} [{:+.1e}, 1{:+.1e}] limited {} moved {:.2e} {:.2e} cell-steps/s",
        r.shape_error,
        r.mass_change_rel,
        r.alpha_min,
        r.alpha_max - 1.0,
        r.limited_cells,
        r.redistributed,
        r.cell_steps_per_s
    );
    // Every flux is shared by its two cells: only summation round-off
    // (~1e-16 per step over 384 steps).
    assert!(r.mass_change_rel.abs() < 1e-12, "{}", r.mass_change_rel);
    // Bounding is flux-form plus conservative clean-up to bound_tol = 1e-14.
    assert!(r.alpha_min >= -1e-12 && r.alpha_max <= 1.0 + 1e-12, "[{}, {}]", r.alpha_min, r.alpha_max);
}

#[test]
fn translated_sphere_returns_with_error_falling_with_the_grid() {
    let st = Settings::default();
    let mut es = Vec::new();
    for n in [16, 32, 48] {
        let r = run_benchmark(Scheme::IsoAdvector, Benchmark::Translation3d, n, 0.5, &st).unwrap();
        println!(
            "isoadvector translation3d {n}: E {:.4e} dm {:+.2e} [{:+.1e}, 1{:+.1e}] {:.2e} cell-steps/s",
            r.shape_error,
            r.mass_change_rel,
            r.alpha_min,
            r.alpha_max - 1.0,
            r.cell_steps_per_s
        );
        // Round-off only, as above.
        assert!(r.mass_change_rel.abs() < 1e-12);
        assert!(r.alpha_min >= -1e-12 && r.alpha_max <= 1.0 + 1e-12);
        es.push(r.shape_error);
    }
    assert!(es[1] < es[0] && es[2] < es[1], "{es:?}");
}

#[test]
fn deformation3d_error_is_close_to_plic() {
    let st = Settings::default();
    for n in [32, 64] {
        // The two runs are independent: run them side by side.
        let (iso, plic) = std::thread::scope(|sc| {
            let h = sc.spawn(|| run_benchmark(Scheme::Plic, Benchmark::Deformation3d { period: 3.0 }, n, 0.5, &st));
            let iso = run_benchmark(Scheme::IsoAdvector, Benchmark::Deformation3d { period: 3.0 }, n, 0.5, &st);
            (iso.unwrap(), h.join().unwrap().unwrap())
        });
        println!(
            "deformation3d {n}: E isoadvector {:.4e} ({:.2e} cell-steps/s), plic {:.4e} ({:.2e} cell-steps/s)",
            iso.shape_error, iso.cell_steps_per_s, plic.shape_error, plic.cell_steps_per_s
        );
        // The brief's acceptance ratio: isoAdvector within 1.5x of PLIC.
        assert!(iso.shape_error < 1.5 * plic.shape_error, "{n}: {} vs {}", iso.shape_error, plic.shape_error);
        // Round-off only (shared face fluxes), as in the mass test.
        assert!(iso.mass_change_rel.abs() < 1e-12 && iso.alpha_min >= -1e-12 && iso.alpha_max <= 1.0 + 1e-12);
    }
}

/// The 3-D report table (slow:
/// `cargo test --release --test vof_iso3d report -- --ignored --nocapture`;
/// n = 128 too with `SLMSIM_ISO3D_128=1`, about ten minutes per scheme).
#[test]
#[ignore]
fn report_table_3d() {
    let st = Settings::default();
    println!("case          scheme        n      E           L1          mass change  alpha_min   alpha_max-1  steps  wall s   cell-steps/s");
    for bench in [Benchmark::Deformation3d { period: 3.0 }, Benchmark::Translation3d] {
        let big = std::env::var_os("SLMSIM_ISO3D_128").is_some();
        for n in [32, 64, 128] {
            if n == 128 && !big {
                continue;
            }
            for scheme in Scheme::ALL {
                let r = run_benchmark(scheme, bench, n, 0.5, &st).unwrap();
                println!(
                    "{:13} {:12} {n:4}  {:.4e}  {:.3e}  {:+.2e}    {:+.1e}   {:+.1e}     {:5}  {:7.2}  {:.3e}",
                    r.case,
                    r.scheme,
                    r.shape_error,
                    r.l1,
                    r.mass_change_rel,
                    r.alpha_min,
                    r.alpha_max - 1.0,
                    r.steps,
                    r.wall_time_s,
                    r.cell_steps_per_s
                );
            }
        }
    }
}

#[test]
fn z_invariant_field_matches_the_2d_scheme() {
    use slmsim::native::vof::shapes::TRANSLATION_DISC;
    use slmsim::native::vof::{Advector, Flow};
    // A disc extruded in z, periodic, w = 0: the 3-D vertex values, cuts,
    // isofaces (planar quads over the 2-D segments) and fluxes reduce to the
    // 2-D ones, so both schemes must agree to round-off.
    let n = 32;
    let g2 = Grid { nx: n, ny: n, nz: 1, cell_size: 1.0 / n as f64 };
    let g3 = Grid { nx: n, ny: n, nz: 3, cell_size: 1.0 / n as f64 };
    let flow = Flow::Translation { velocity: [1.0, 0.7] };
    let v2 = flow.face_velocity(&g2, Boundary::Periodic);
    let mut v3 = flow.face_velocity(&g3, Boundary::Periodic);
    v3.w = vec![0.0; n * n * 4];
    let mut a2 = TRANSLATION_DISC.fractions(&g2);
    let mut a3 = TRANSLATION_DISC.fractions(&g3);
    let st = Settings::default();
    let dt = 0.4 * g2.cell_size;
    let (mut ad2, mut ad3) = (Advector::new(), Advector::new());
    for s in 0..40 {
        ad2.advect(Scheme::IsoAdvector, &g2, &mut a2, &v2.view(), dt, &st, s).unwrap();
        ad3.advect(Scheme::IsoAdvector, &g3, &mut a3, &v3.view(), dt, &st, s).unwrap();
    }
    let mut worst: f64 = 0.0;
    for k in 0..3 {
        for c in 0..n * n {
            worst = worst.max((a3[c + n * n * k] - a2[c]).abs());
        }
    }
    println!("z-invariant disc, 40 steps: max |alpha_3d - alpha_2d| = {worst:.2e}");
    // Different but exact algebra on both sides (cubic vs quadratic solve,
    // fan vs segment centroids): round-off growing over 40 steps.
    assert!(worst < 1e-10, "{worst}");
}

#[test]
fn gap_cells_are_counted_at_the_deformation_peak() {
    use slmsim::native::vof::{Advector, Flow};
    // Half the LeVeque run (maximum stretching, thinnest sheets) at n = 32:
    // how many surface cells hold an alpha that no iso-value reproduces
    // exactly (saddle faces / fan-centre jumps, see iso_value's docs).
    let n = 32;
    let g = Grid { nx: n, ny: n, nz: n, cell_size: 1.0 / n as f64 };
    let flow = Flow::Deformation3d { period: 3.0 };
    let base = flow.face_velocity(&g, Boundary::Closed);
    let mut vel = base.clone();
    let mut a = slmsim::native::vof::shapes::LEVEQUE_SPHERE.fractions(&g);
    let st = Settings::default();
    let mut adv = Advector::new();
    let steps = 384;
    let dt = 3.0 / steps as f64;
    let count = |a: &[f64]| {
        let (mut surf, mut gaps) = (0, 0);
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    if let Some(face) = cell_iso_face(&g, a, Boundary::Closed, [i, j, k], st.surface_tol).unwrap() {
                        surf += 1;
                        gaps += usize::from(!face.exact);
                    }
                }
            }
        }
        (surf, gaps)
    };
    let (s0, g0) = count(&a);
    for s in 0..steps / 2 {
        base.scaled_into(flow.time_factor((s as f64 + 0.5) * dt), &mut vel);
        adv.advect(Scheme::IsoAdvector, &g, &mut a, &vel.view(), dt, &st, s as u64).unwrap();
    }
    let (s1, g1) = count(&a);
    println!("gap cells: t = 0 {g0} of {s0} surface cells; t = T/2 {g1} of {s1}");
    // The smooth initial sphere has no saddle faces worth a gap.
    assert_eq!(g0, 0);
}
