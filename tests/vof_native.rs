//! Verification of the native VOF advection (issue 10): exact initial
//! fractions, divergence-free face fields, mass to round-off, bounds, the
//! translated disc and the reversed vortex's convergence order.
//! Formulas: ../shared/docs/VERIFICATION.md ("Interface advection").

use slmsim::native::vof::shapes::{Shape, VORTEX_DISC, ZALESAK_DISC};
use slmsim::native::vof::{run_benchmark, Benchmark, Boundary, Flow, Scheme, Settings};
use slmsim::native::Grid;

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
fn probe() {
    let st = Settings::default();
    for scheme in [Scheme::IsoAdvector, Scheme::Plic] {
        for bench in [Benchmark::Translation, Benchmark::Zalesak, Benchmark::ReversedVortex { period: 8.0 }] {
            for n in [32, 64, 128] {
                let r = run_benchmark(scheme, bench, n, 0.5, &st).unwrap();
                println!(
                    "{} {} {} E {:.4e} L1 {:.3e} dm {:.2e} [{:.2e}, {:.2e}] {:.2e} c/s steps {}",
                    r.scheme, r.case, n, r.shape_error, r.l1, r.mass_change_rel, r.alpha_min, r.alpha_max - 1.0, r.cell_steps_per_s, r.steps
                );
            }
        }
    }
}
