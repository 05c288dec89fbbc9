//! The momentum step of the native flow solver on cases whose
//! answer is known exactly: hydrostatic rest of a metal layer under gas
//! (the p_rgh form must balance gravity on the grid at a density ratio of
//! 4500) and the thermocapillary flat layer (docs/verification.md#momentum).

use slmsim::material::flow::FlowLaw;
use slmsim::material::TI64_PAPER;
use slmsim::mesh::Grid;
use slmsim::native::flow::step::{FlowInput, FlowSolver, FlowTerms};
use slmsim::native::flow::two_phase::TwoPhase;
use slmsim::native::flow::Side;
use slmsim::native::vof::Scheme;

#[test]
fn metal_layer_under_gas_stays_at_rest_under_gravity() {
    let law = FlowLaw::new(&TI64_PAPER);
    let h = 5e-6;
    let grid = Grid { nx: 12, ny: 10, nz: 16, cell_size: h };
    let mut alpha = vec![0.0; grid.cells()];
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                // A flat surface at 6.4 cells: the partly filled row tests
                // the face densities of the interface cells.
                alpha[grid.index(i, j, k)] = (6.4 - k as f64).clamp(0.0, 1.0);
            }
        }
    }
    let t = vec![2500.0; grid.cells()];
    let terms = FlowTerms {
        surface_tension: false,
        marangoni: false,
        darcy: true,
        buoyancy: true,
        recoil: false,
        viscosity: true,
    };
    let mut sides = [Side::Wall; 6];
    sides[5] = Side::Open;
    let mut flow = FlowSolver::new(&grid, law, terms, sides).expect("setup");
    let l = *flow.layout();
    let zero: Vec<Vec<f64>> = (0..3).map(|d| vec![0.0; l.faces(d)]).collect();
    let dt = 1e-8;
    let mut worst = 0.0f64;
    for _ in 0..20 {
        let st = flow
            .step(&FlowInput {
                alpha_old: &alpha,
                alpha_new: &alpha,
                metal_flux: [&zero[0], &zero[1], &zero[2]],
                temperature: &t,
                curvature: &[],
                dt,
            })
            .expect("step");
        worst = worst.max(st.max_speed_m_s);
    }
    // The discrete hydrostatic state is exact: p_rgh jumps by -(g . x_f)
    // (rho_R - rho_L) across each face, which the pressure solve reproduces
    // to its tolerance (1e-10 relative). g dt = 1e-7 m/s is the speed one
    // unbalanced step would give, so 1e-12 m/s means balance to 1e-5 of it.
    println!("hydrostatic metal layer: max |U| {worst:.3e} m/s after 20 steps");
    assert!(worst < 1e-12, "spurious speed {worst:e} m/s");
}

#[test]
fn thermocapillary_flat_layer_matches_the_return_flow_profile() {
    // A metal layer of depth d on a no-slip floor, gas above, T = T0 + G x,
    // closed ends. The interface is material (the VOF step moves it) and
    // held flat by surface tension, so each layer carries no net flux and,
    // far from the ends, the metal follows the return-flow profile
    // u(z) = (tau / mu) (3 z^2 / (4 d) - z / 2), tau = dsigma/dT G, surface
    // speed tau d / (4 mu) (docs/verification.md#momentum). 2-D, liquid Ti-6Al-4V, no
    // gravity. G = 5000 K/m keeps the capillary number at 5e-6 and the
    // surface deflection, ~ (3 tau L / (2 d)) L^2 / sigma, below 1 % of d.
    let mut law = FlowLaw::new(&TI64_PAPER);
    law.gravity = [0.0; 3];
    // A gas of low momentum diffusivity (1e-6 m2/s, like the metal's
    // 1.2e-6) so the explicit viscous step is not set by the gas; its drag
    // on the surface is ~ mu_2 / mu_1 = 2e-4 of the metal's stress.
    law.gas_viscosity = 1e-6 * law.gas_density;
    let h = 2e-6;
    let (nx, nz) = (40, 16);
    let depth_cells = 12.0;
    let depth = depth_cells * h;
    let grid = Grid { nx, ny: nz, nz: 1, cell_size: h };
    let idx = |i: usize, k: usize| i + nx * k;
    let mut alpha = vec![0.0; grid.cells()];
    let mut t = vec![0.0; grid.cells()];
    let gradient = 5.0e3; // K/m
    for k in 0..nz {
        for i in 0..nx {
            alpha[idx(i, k)] = (depth_cells - k as f64).clamp(0.0, 1.0);
            t[idx(i, k)] = 2200.0 + gradient * (i as f64 + 0.5) * h;
        }
    }
    let terms = FlowTerms {
        surface_tension: true,
        marangoni: true,
        darcy: false,
        buoyancy: false,
        recoil: false,
        viscosity: true,
    };
    let mut sys =
        TwoPhase::new(&grid, law, terms, [Side::Wall; 6], alpha.clone(), t, Scheme::IsoAdvector).expect("setup");
    let mu = law.liquid_viscosity;
    let rho = law.metal_density;
    // Explicit viscous limit h^2 / (4 nu) (2-D) and the capillary limit;
    // the slowest mode of the layer decays in 4 d^2 / (pi^2 nu) = 2e-4 s,
    // run 4 of those (e^-4).
    let nu = (mu / rho).max(law.gas_viscosity / law.gas_density);
    let capillary =
        (0.5 * (rho + law.gas_density) * h.powi(3) / (2.0 * std::f64::consts::PI * law.surface_tension)).sqrt();
    let dt = (0.4 * h * h / (4.0 * nu)).min(0.5 * capillary);
    let decay = 4.0 * depth * depth / (std::f64::consts::PI.powi(2) * mu / rho);
    let steps = (4.0 * decay / dt).ceil() as usize;
    for _ in 0..steps {
        sys.step(dt).unwrap_or_else(|e| panic!("step {}: {e}", sys.steps()));
    }
    let tau = law.surface_tension_gradient * gradient;
    let exact_surface = tau * depth / (4.0 * mu);
    let i = nx / 2;
    let mut err: f64 = 0.0;
    for k in 0..(depth_cells as usize) {
        let z = (k as f64 + 0.5) * h;
        let exact = tau / mu * (3.0 * z * z / (4.0 * depth) - z / 2.0);
        let u = sys.flow.velocity[0][i + (nx + 1) * k];
        err = err.max((u - exact).abs());
    }
    let moved: f64 = sys.alpha.iter().zip(&alpha).map(|(a, b)| (a - b).abs()).sum();
    println!(
        "thermocapillary layer: {steps} steps of {dt:.2e} s, surface speed exact {exact_surface:.4e} m/s, max profile \
         error {:.2} % of it; interface moved {moved:.2e} cells",
        100.0 * err / exact_surface.abs()
    );
    // 10 %: the bound. The Marangoni stress is spread over the
    // interface cell by the CSF form, which shifts the top of the profile
    // by O(h / d).
    assert!(err < 0.1 * exact_surface.abs(), "profile error {err:e} vs surface speed {exact_surface:e}");
}

/// An open side is the same on the low and the high end of an axis: the
/// thermocapillary layer with the x-min side open and the temperature
/// rising in x is the mirror image of the layer with the x-max side open
/// and the temperature falling in x. Marangoni drives the surface towards
/// the cold end and out through the open side there, so the forces act on
/// the faces next to the open side, which the open side's zero-gradient
/// velocity copies. Mirrored face for face, the two velocity fields agree to
/// the pressure solver's tolerance (the red-black sweeps and isoAdvector are
/// not exactly mirror-symmetric); the bound, 1e-6 of the largest speed, is
/// far below the dt F / rho a face without the forces would miss.
#[test]
fn an_open_low_side_is_the_mirror_image_of_an_open_high_side() {
    let mut law = FlowLaw::new(&TI64_PAPER);
    law.gravity = [0.0; 3];
    law.gas_viscosity = 1e-6 * law.gas_density;
    let h = 2e-6;
    let (nx, ny) = (24, 12);
    let grid = Grid { nx, ny, nz: 1, cell_size: h };
    let gradient = 5.0e5; // K/m
    let run = |low_open: bool| {
        let mut alpha = vec![0.0; grid.cells()];
        let mut t = vec![0.0; grid.cells()];
        for k in 0..ny {
            for i in 0..nx {
                alpha[i + nx * k] = (6.0 - k as f64).clamp(0.0, 1.0);
                let x = if low_open { i as f64 + 0.5 } else { nx as f64 - i as f64 - 0.5 };
                t[i + nx * k] = 2200.0 + gradient * x * h;
            }
        }
        let mut sides = [Side::Wall; 6];
        sides[if low_open { 0 } else { 1 }] = Side::Open;
        let terms = FlowTerms {
            surface_tension: true,
            marangoni: true,
            darcy: true,
            buoyancy: false,
            recoil: false,
            viscosity: true,
        };
        let mut sys = TwoPhase::new(&grid, law, terms, sides, alpha, t, Scheme::IsoAdvector).expect("setup");
        for _ in 0..40 {
            sys.step(2e-9).unwrap_or_else(|e| panic!("step {}: {e}", sys.steps()));
        }
        sys.flow.velocity.clone()
    };
    let (low, high) = (run(true), run(false));
    let (mut worst, mut fastest) = (0.0f64, 0.0f64);
    for k in 0..ny {
        for i in 0..=nx {
            // x-faces: u at face i is -u at face nx - i of the mirror.
            let (a, b) = (low[0][i + (nx + 1) * k], high[0][(nx - i) + (nx + 1) * k]);
            worst = worst.max((a + b).abs());
            fastest = fastest.max(a.abs());
        }
    }
    for k in 0..=ny {
        for i in 0..nx {
            let (a, b) = (low[1][i + nx * k], high[1][(nx - 1 - i) + nx * k]);
            worst = worst.max((a - b).abs());
            fastest = fastest.max(a.abs());
        }
    }
    let outflow = low[0][(nx + 1) * 5];
    println!("open side mirror: largest speed {fastest:.4e} m/s, outflow at the open side {outflow:.3e} m/s, largest mirror difference {worst:.2e} m/s");
    assert!(fastest > 0.0 && outflow < 0.0, "the surface should flow out through the open side");
    assert!(worst < 1e-6 * fastest, "mirror difference {worst:e} m/s of {fastest:e} m/s");
}
