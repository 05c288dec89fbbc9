//! The ray tracer on a sphere (docs/verification.md#ray-traced-fresnel-absorption):
//! an integration test because the exact sphere fractions come from
//! `geometry`, which the native solver does not import.

use slmsim::geometry::alpha::add_spheres;
use slmsim::mesh::Grid;
use slmsim::native::optics::{fresnel_absorptance, trace, Ray, RefractiveIndex, TraceSettings, TITANIUM_1070NM};

#[path = "../src/native/optics/tests/glossy.rs"]
mod glossy;

use glossy::{plic_bound, GLOSSY};

const H: f64 = 1e-5;

/// Trace with the default settings and `max_bounces`; the ledger, after
/// checking that emitted = absorbed + escaped and the deposit sums to the
/// absorbed power, both to 1e-12.
fn run(
    gr: &Grid,
    alpha: &[f64],
    rays: &[Ray],
    index: RefractiveIndex,
    max_bounces: usize,
) -> slmsim::native::optics::TraceLedger {
    let mut dep = vec![0.0; gr.cells()];
    let s = TraceSettings { max_bounces, ..TraceSettings::default() };
    let l = trace(gr, alpha, rays, index, &s, &mut dep).expect("traced");
    let close = (l.emitted_w - l.absorbed_w - l.escaped_w).abs() / l.emitted_w;
    let sum: f64 = dep.iter().sum();
    assert!(close <= 1e-12, "emitted - absorbed - escaped = {close:e} relative");
    assert!((sum - l.absorbed_w).abs() <= 1e-12 * l.absorbed_w, "deposit {sum} W, absorbed {} W", l.absorbed_w);
    l
}

/// Vertical rays over the disk a sphere shadows, exact cell fractions
/// ([`slmsim::geometry::alpha::add_spheres`]): on a convex body each ray hits
/// once, at `cos theta = sqrt(1 - b^2 / R^2)`, so the absorbed fraction of
/// rays uniform over the disk is `int_0^1 A(mu) 2 mu d mu` (the
/// projected-area mean).
#[test]
fn sphere_absorbs_the_projected_area_mean() {
    let gr = Grid { nx: 32, ny: 32, nz: 32, cell_size: H };
    let (c, r) = ([16.0 * H, 16.0 * H, 15.0 * H], 10.0 * H);
    let mut alpha = vec![0.0; gr.cells()];
    add_spheres(&gr, &[c], &[r], &mut alpha);
    let n = 20_000;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let rays: Vec<Ray> = (0..n)
        .map(|i| {
            let b = r * ((i as f64 + 0.5) / n as f64).sqrt();
            let psi = i as f64 * golden;
            Ray {
                origin: [c[0] + b * psi.cos(), c[1] + b * psi.sin(), 34.0 * H],
                direction: [0.0, 0.0, -1.0],
                power: 1.0,
            }
        })
        .collect();
    for index in [TITANIUM_1070NM, GLOSSY] {
        // Composite Simpson on mu in [0, 1], 2000 intervals.
        let m = 2000;
        let f = |mu: f64| 2.0 * mu * fresnel_absorptance(index, mu);
        let exact: f64 = (0..=m)
            .map(|j| {
                let w = if j == 0 || j == m {
                    1.0
                } else if j % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                w * f(j as f64 / m as f64)
            })
            .sum::<f64>()
            / (3.0 * m as f64);
        let l = run(&gr, &alpha, &rays, index, 32);
        let e = l.absorbed_w / l.emitted_w / exact - 1.0;
        println!(
            "sphere R = 10 cells, n = {}: {:.6} vs projected-area mean {exact:.6}, rel {e:.2e} ({:.4} hits/ray)",
            index.n,
            l.absorbed_w / l.emitted_w,
            l.hits as f64 / l.rays as f64
        );
        assert!(e.abs() < plic_bound(index));
    }
}
