//! Surface-tension verification of the native flow solver, each
//! case against its analytic value (docs/verification.md#surface-tension):
//! the Laplace jump of a static drop (2-D and 3-D), the spurious currents
//! of the balanced-force CSF falling with the grid, and Lamb's frequency of
//! an oscillating 2-D drop.

use slmsim::material::flow::FlowLaw;
use slmsim::material::TI64_PAPER;
use slmsim::mesh::layout::Side;
use slmsim::mesh::Grid;
use slmsim::native::flow::step::FlowTerms;
use slmsim::native::flow::two_phase::TwoPhase;
use slmsim::native::vof::shapes::Shape;
use slmsim::native::vof::Scheme;

/// A fluid pair with constant properties: temperatures above the liquidus
/// give sigma = `sigma` and mu_1 = `mu_drop` exactly (no slope, equal solid
/// and liquid viscosity).
fn fluids(rho_drop: f64, rho_out: f64, mu_drop: f64, mu_out: f64, sigma: f64) -> FlowLaw {
    let mut law = FlowLaw::new(&TI64_PAPER);
    law.metal_density = rho_drop;
    law.gas_density = rho_out;
    law.liquid_viscosity = mu_drop;
    law.solid_viscosity = mu_drop;
    law.gas_viscosity = mu_out;
    law.surface_tension = sigma;
    law.surface_tension_gradient = 0.0;
    law.gravity = [0.0; 3];
    law
}

fn terms() -> FlowTerms {
    FlowTerms { surface_tension: true, marangoni: false, darcy: false, buoyancy: false, recoil: false, viscosity: true }
}

/// The stable step: capillary (Brackbill et al. 1992) and explicit viscous.
fn stable_dt(law: &FlowLaw, h: f64, dims: f64) -> f64 {
    let rho_avg = 0.5 * (law.metal_density + law.gas_density);
    let cap = (rho_avg * h.powi(3) / (2.0 * std::f64::consts::PI * law.surface_tension)).sqrt();
    let nu = (law.liquid_viscosity / law.metal_density).max(law.gas_viscosity / law.gas_density);
    let visc = h * h / (2.0 * dims * nu);
    0.5 * cap.min(visc)
}

struct DropResult {
    pressure_jump: f64,
    capillary_number: f64,
    mean_iterations: f64,
}

/// A drop of radius `r` at the box centre, `steps` steps; the jump is the
/// mean pressure of cells well inside (|x - c| < r/2) minus well outside
/// (|x - c| > 1.5 r).
fn static_drop(n: usize, nz: usize, r: f64, law: FlowLaw, steps: usize) -> DropResult {
    let h = 1.0 / n as f64;
    let grid = Grid { nx: n, ny: n, nz, cell_size: h };
    let shape = if nz == 1 {
        Shape::Disc { centre: [0.5, 0.5], radius: r }
    } else {
        Shape::Sphere { centre: [0.5, 0.5, 0.5], radius: r }
    };
    let alpha = shape.fractions(&grid);
    let t = vec![2.0 * law.liquidus; grid.cells()];
    let mut sys = TwoPhase::new(&grid, law, terms(), [Side::Wall; 6], alpha, t, Scheme::IsoAdvector).expect("setup");
    let dt = stable_dt(&law, h, if nz == 1 { 2.0 } else { 3.0 });
    let mut iterations = 0;
    let mut umax = 0.0f64;
    for _ in 0..steps {
        let st = sys.step(dt).unwrap_or_else(|e| panic!("step {}: {e}", sys.steps()));
        iterations += st.flow.pressure_iterations;
        umax = umax.max(st.flow.max_speed_m_s);
    }
    let (mut pin, mut nin, mut pout, mut nout) = (0.0, 0, 0.0, 0);
    for k in 0..nz {
        for j in 0..n {
            for i in 0..n {
                let c = grid.centre(i, j, k);
                let mut d2 = (c[0] - 0.5).powi(2) + (c[1] - 0.5).powi(2);
                if nz > 1 {
                    d2 += (c[2] - 0.5).powi(2);
                }
                let p = sys.flow.pressure[grid.index(i, j, k)];
                if d2.sqrt() < 0.5 * r {
                    pin += p;
                    nin += 1;
                } else if d2.sqrt() > 1.5 * r {
                    pout += p;
                    nout += 1;
                }
            }
        }
    }
    DropResult {
        pressure_jump: pin / nin as f64 - pout / nout as f64,
        capillary_number: law.liquid_viscosity.max(law.gas_viscosity) * umax / law.surface_tension,
        mean_iterations: iterations as f64 / steps as f64,
    }
}

#[test]
fn static_disc_holds_the_laplace_jump_and_its_spurious_currents_fall_with_the_grid() {
    // Density ratio 1000 (the metal/gas problem is 4500; the balance of
    // CSF and pressure does not depend on it), La = sigma rho D / mu^2 = 1.2e4.
    let law = fluids(1000.0, 1.0, 0.1, 1e-3, 1.0);
    let r = 0.3;
    let mut previous = f64::INFINITY;
    for n in [32, 64] {
        let res = static_drop(n, 1, r, law, 50);
        let exact = law.surface_tension / r;
        let err = (res.pressure_jump / exact - 1.0).abs();
        println!(
            "2-D static drop R/h = {:.1}: jump {:.5} (exact {exact:.5}, error {:.2e}), Ca {:.2e}, {:.1} pressure iterations/step",
            r * n as f64,
            res.pressure_jump,
            err,
            res.capillary_number,
            res.mean_iterations
        );
        // 2 %: the bound; height-function curvature of an exact disc
        // is within ~0.5 % at R/h = 10 (tests/height_functions.rs).
        assert!(err < 0.02, "Laplace jump error {err:.3e} at n = {n}");
        // Balanced force: spurious currents at least halve when the grid
        // is halved, and stay below Ca = 1e-3 even on the coarse grid.
        assert!(res.capillary_number < 1e-3, "Ca {:.3e} at n = {n}", res.capillary_number);
        assert!(
            res.capillary_number < 0.5 * previous,
            "Ca {:.3e} did not fall from {previous:.3e}",
            res.capillary_number
        );
        previous = res.capillary_number;
    }
}

#[test]
fn static_sphere_holds_the_laplace_jump() {
    let law = fluids(1000.0, 1.0, 0.1, 1e-3, 1.0);
    let r = 0.3;
    let res = static_drop(32, 32, r, law, 10);
    let exact = 2.0 * law.surface_tension / r;
    let err = (res.pressure_jump / exact - 1.0).abs();
    println!(
        "3-D static drop R/h = {:.1}: jump {:.5} (exact {exact:.5}, error {err:.2e}), Ca {:.2e}, {:.1} iterations/step",
        r * 32.0,
        res.pressure_jump,
        res.capillary_number,
        res.mean_iterations
    );
    assert!(err < 0.02, "Laplace jump error {err:.3e}");
    assert!(res.capillary_number < 1e-3, "Ca {:.3e}", res.capillary_number);
}

/// Fractions of the 2-D shape `r(theta) = r0 (1 + eps cos(2 theta))` by
/// 32 x 32 sub-samples per cell straddling the interface (exact elsewhere).
fn mode2_fractions(grid: &Grid, c: [f64; 2], r0: f64, eps: f64) -> Vec<f64> {
    let h = grid.cell_size;
    let inside = |x: f64, y: f64| {
        let (dx, dy) = (x - c[0], y - c[1]);
        let th = dy.atan2(dx);
        (dx * dx + dy * dy).sqrt() < r0 * (1.0 + eps * (2.0 * th).cos())
    };
    let m = 32;
    let mut a = vec![0.0; grid.cells()];
    for j in 0..grid.ny {
        for i in 0..grid.nx {
            let (x0, y0) = (i as f64 * h, j as f64 * h);
            let mut count = 0;
            for b in 0..m {
                for q in 0..m {
                    if inside(x0 + (q as f64 + 0.5) * h / m as f64, y0 + (b as f64 + 0.5) * h / m as f64) {
                        count += 1;
                    }
                }
            }
            a[grid.index(i, j, 0)] = count as f64 / (m * m) as f64;
        }
    }
    a
}

#[test]
fn oscillating_disc_follows_lamb() {
    // Lamb (1932), 2-D mode n = 2 (docs/verification.md#surface-tension):
    // w^2 = n (n^2 - 1) sigma / (R^3 (rho_d + rho_a)); density ratio 100,
    // low viscosity (the viscous damping rate ~ 8 nu / R^2 = 0.02 / s,
    // negligible over the 1.5 periods measured).
    let (rho_d, rho_a, sigma, r0) = (1.0, 0.01, 1.0, 0.2);
    let law = fluids(rho_d, rho_a, 1e-4, 1e-6, sigma);
    let n = 64;
    let h = 1.0 / n as f64;
    let grid = Grid { nx: n, ny: n, nz: 1, cell_size: h };
    let alpha = mode2_fractions(&grid, [0.5, 0.5], r0, 0.05);
    let t = vec![2.0 * law.liquidus; grid.cells()];
    let mut sys = TwoPhase::new(&grid, law, terms(), [Side::Wall; 6], alpha, t, Scheme::IsoAdvector).expect("setup");
    let omega = (6.0 * sigma / (r0.powi(3) * (rho_d + rho_a))).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega;
    let dt = stable_dt(&law, h, 2.0).min(period / 400.0);
    // The quadrupole moment sum alpha ((x - c)^2 - (y - c)^2) starts at its
    // maximum and changes sign twice per period.
    let moment = |a: &[f64]| {
        let mut m = 0.0;
        for j in 0..n {
            for i in 0..n {
                let c = grid.centre(i, j, 0);
                m += a[grid.index(i, j, 0)] * ((c[0] - 0.5).powi(2) - (c[1] - 0.5).powi(2));
            }
        }
        m
    };
    let mut crossings = Vec::new();
    let mut last = moment(&sys.alpha);
    while sys.time() < 1.6 * period && crossings.len() < 3 {
        sys.step(dt).unwrap_or_else(|e| panic!("step {}: {e}", sys.steps()));
        let m = moment(&sys.alpha);
        if m.signum() != last.signum() {
            // Linear interpolation of the crossing time.
            crossings.push(sys.time() - dt * m / (m - last));
        }
        last = m;
    }
    assert!(crossings.len() >= 3, "only {} sign changes in {:.3} s", crossings.len(), sys.time());
    let measured = crossings[2] - crossings[0];
    let err = measured / period - 1.0;
    println!(
        "2-D oscillating drop (n = 2, R/h = {:.1}, rho ratio 100): period {measured:.5} s vs Lamb {period:.5} s ({:+.2} %)",
        r0 / h,
        100.0 * err
    );
    // 5 %: the bound; finite amplitude (eps = 0.05) shifts Lamb's
    // linear frequency by O(eps^2), far less.
    assert!(err.abs() < 0.05, "period error {err:.3}");
}

#[test]
fn cold_metal_block_stays_still() {
    // Ti-6Al-4V as in the paper, a 60 um cube of cold metal (393 K) resting on
    // the floor wall in gas, gravity, sigma(T), Darcy, 5 um cells: Eq. 15's
    // sigma is ~0 below the solidus and the Darcy term holds the solid, so the
    // metal must not move (below 1e-6 m/s).
    let law = FlowLaw::new(&TI64_PAPER);
    let h = 5e-6;
    let grid = Grid { nx: 20, ny: 20, nz: 20, cell_size: h };
    let mut alpha = vec![0.0; grid.cells()];
    for k in 0..12 {
        for j in 4..16 {
            for i in 4..16 {
                alpha[grid.index(i, j, k)] = 1.0;
            }
        }
    }
    let t = vec![393.15; grid.cells()];
    let mut sides = [Side::Wall; 6];
    sides[5] = Side::Open;
    let mut sys =
        TwoPhase::new(&grid, law, FlowTerms::all(), sides, alpha.clone(), t, Scheme::IsoAdvector).expect("setup");
    let dt = 1e-8;
    sys.flow.law_mut().viscosity_cap = 0.5 * law.metal_density * h * h / (6.0 * dt);
    for _ in 0..50 {
        sys.step(dt).unwrap_or_else(|e| panic!("step {}: {e}", sys.steps()));
    }
    let l = *sys.flow.layout();
    let mut metal_speed = 0.0f64;
    for d in 0..3 {
        for k in 0..grid.nz {
            for j in 0..grid.ny {
                for i in 0..grid.nx {
                    if alpha[grid.index(i, j, k)] < 0.5 {
                        continue;
                    }
                    let mut q = [i, j, k];
                    for s in 0..2 {
                        q[d] = [i, j, k][d] + s;
                        metal_speed = metal_speed.max(sys.flow.velocity[d][l.face(d, q)].abs());
                    }
                }
            }
        }
    }
    let mass: f64 = sys.alpha.iter().sum::<f64>() - alpha.iter().sum::<f64>();
    println!("cold block: max metal face speed {metal_speed:.3e} m/s, metal volume change {mass:.2e} cells");
    assert!(metal_speed < 1e-6, "metal moved at {metal_speed:e} m/s");
    assert!(mass.abs() < 1e-10 * alpha.iter().sum::<f64>());
}
