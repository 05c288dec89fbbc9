//! The melt step with flow on: a powder particle on a substrate
//! melted by a stationary beam, then left to freeze, with every momentum
//! term (surface tension, Marangoni, Darcy, buoyancy) and every thermal term
//! on. The energy ledger must close (1e-6) and the metal
//! volume must be conserved to 1e-10 over the melt/solidify cycle.

use slmsim::material::flow::FlowLaw;
use slmsim::material::thermal::ThermalLaw;
use slmsim::material::TI64_LITERATURE;
use slmsim::mesh::Grid;
use slmsim::native::flow::step::FlowTerms;
use slmsim::native::flow::Side;
use slmsim::native::laser::Beam;
use slmsim::native::melt::Stepper;
use slmsim::native::thermal::{Boundary, SurfaceLosses, ThermalSetup, ThermalSolver};
use slmsim::native::vof::shapes::Shape;
use slmsim::native::vof::{Scheme, Settings};
use slmsim::scene::scan::BeamState;
use slmsim::scene::schema::Deposition;

/// The thermal side of both tests: literature Ti-6Al-4V with latent heat,
/// first-hit beam of radius 20 um focused at `focus` m, radiation and
/// convection on, adiabatic box.
fn thermal(grid: Grid, alpha: Vec<f64>, temperature: Vec<f64>, focus: f64) -> ThermalSolver {
    let m = TI64_LITERATURE;
    ThermalSolver::new(ThermalSetup {
        grid,
        alpha,
        temperature,
        law: ThermalLaw::new(&m, true),
        beam: Beam {
            radius: 20e-6,
            absorptivity: 0.5,
            wavelength: 1.07e-6,
            focus_height: focus,
            deposition: Deposition::FirstHit,
        },
        losses: SurfaceLosses {
            emissivity: m.emissivity,
            convection_coefficient: m.convection_coefficient,
            ambient_temperature: m.ambient_temperature,
            evaporation: None,
        },
        boundaries: std::array::from_fn(|_| Boundary::Adiabatic),
    })
    .expect("thermal")
}

#[test]
fn particle_melts_flows_and_freezes_with_energy_and_metal_conserved() {
    let m = TI64_LITERATURE;
    let h = 5e-6;
    let grid = Grid { nx: 20, ny: 16, nz: 16, cell_size: h };
    // Substrate up to z = 30 um, a 24 um particle resting on it.
    let substrate = 30e-6;
    let sphere = Shape::Sphere { centre: [50e-6, 40e-6, substrate + 12e-6], radius: 12e-6 };
    let particle = sphere.fractions(&grid);
    let mut alpha = vec![0.0; grid.cells()];
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let c = grid.index(i, j, k);
                let below = ((substrate / h - k as f64).clamp(0.0, 1.0)).max(0.0);
                alpha[c] = (below + particle[c]).min(1.0);
            }
        }
    }
    let metal_0: f64 = alpha.iter().sum();
    let thermal = thermal(grid, alpha.clone(), vec![393.15; grid.cells()], substrate);
    let law = FlowLaw::new(&m);
    let mut sides = [Side::Wall; 6];
    sides[5] = Side::Open;
    let mut sim = Stepper::with_flow(thermal, law, FlowTerms::all(), sides, Scheme::IsoAdvector, Settings::default())
        .expect("flow");
    // 20 W absorbed at 50 % for 15 us melts the particle and the substrate
    // under it (about 58 cells) without boiling it (peak ~4000 K).
    let power = 20.0;
    // dt: the capillary limit sqrt(rho_avg h^3 / (2 pi sigma)) = 5.5e-8 s
    // sets it, halved; the viscosity cap keeps the explicit viscous step
    // stable at that dt, the Darcy term holds what it caps.
    let dt = 2.5e-8;
    sim.flow_mut().expect("flow").law_mut().viscosity_cap = 0.5 * m.density * h * h / (6.0 * dt);
    let beam_on = BeamState { position: [50e-6, 40e-6], power, direction: [1.0, 0.0], speed: 0.0 };
    let beam_off = BeamState { power: 0.0, ..beam_on };
    let (mut peak_melt, mut max_speed, mut max_t) = (0.0f64, 0.0f64, 0.0f64);
    let mut iterations = 0usize;
    let (heat, cool) = (600, 600);
    for s in 0..heat + cool {
        let beam = if s < heat { beam_on } else { beam_off };
        let st = sim.coupled_step(dt, &beam).unwrap_or_else(|e| panic!("step {s}: {e}"));
        iterations += st.flow.pressure_iterations;
        max_speed = max_speed.max(st.flow.max_speed_m_s);
        if s % 50 == 0 || s == heat - 1 {
            let melt: f64 = sim.melt_fraction().iter().sum();
            peak_melt = peak_melt.max(melt);
            max_t = max_t.max(sim.state.temperature.iter().cloned().fold(0.0, f64::max));
        }
    }
    let metal_1: f64 = sim.state.alpha().iter().sum();
    let final_melt: f64 = sim.melt_fraction().iter().sum();
    let balance = sim.balance_error();
    let l = sim.state.ledger;
    println!(
        "melt cycle: {} steps, peak molten {:.1} cells, final molten {:.2} cells, peak T {:.0} K, max |U| {:.3} m/s, \
         {:.1} pressure iterations/step; absorbed {:.3e} J, advected in {:.2e} J, balance error {:.2e}, metal volume \
         change {:.2e} relative",
        heat + cool,
        peak_melt,
        final_melt,
        max_t,
        max_speed,
        iterations as f64 / (heat + cool) as f64,
        l.absorbed_j,
        l.advected_in_j,
        balance,
        (metal_1 - metal_0) / metal_0
    );
    assert!(peak_melt > 20.0, "the particle did not melt ({peak_melt} cells)");
    assert!(max_speed > 1e-3, "no flow ({max_speed} m/s)");
    // Molten metal moves at capillary speeds, sqrt(sigma / (rho R)) ~ 5 m/s
    // for this particle; tens of m/s would be a numerical artefact.
    assert!(max_speed < 30.0, "flow at {max_speed} m/s");
    assert!(final_melt < 1.0, "the metal did not freeze ({final_melt} cells molten)");
    // The foundation's bound: every transfer is a face flux or a booked
    // source, so the ledger closes to round-off.
    assert!(balance < 1e-6, "energy balance error {balance:e}");
    // Flux-form interface advection: metal is conserved to round-off.
    assert!(((metal_1 - metal_0) / metal_0).abs() < 1e-10, "metal volume changed by {:e}", metal_1 - metal_0);
}

/// Unresolved debris (`flow.debris_cells`): a two-cell fragment of 0.3 cell
/// volumes of hot metal in the gas is removed, the substrate and a resolved
/// droplet of 1.5 cell volumes are kept, the removed volume is booked as
/// spatter (metal + booked = start, to round-off) and its enthalpy in the
/// ledger (the energy balance still closes).
#[test]
fn unresolved_debris_is_removed_and_booked() {
    let m = TI64_LITERATURE;
    let h = 5e-6;
    let grid = Grid { nx: 16, ny: 12, nz: 12, cell_size: h };
    let mut alpha = vec![0.0; grid.cells()];
    let mut temperature = vec![393.15; grid.cells()];
    for k in 0..4 {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                alpha[grid.index(i, j, k)] = 1.0;
            }
        }
    }
    let fragment = [(grid.index(5, 6, 8), 0.2), (grid.index(5, 6, 9), 0.1)];
    let droplet = [(grid.index(11, 6, 8), 0.9), (grid.index(12, 6, 8), 0.6)];
    for &(c, a) in fragment.iter().chain(&droplet) {
        alpha[c] = a;
        temperature[c] = 2500.0;
    }
    let metal_0: f64 = alpha.iter().sum();
    let thermal = thermal(grid, alpha, temperature, 4.0 * h);
    let mut sides = [Side::Wall; 6];
    sides[5] = Side::Open;
    let mut sim = Stepper::with_flow(
        thermal,
        FlowLaw::new(&m),
        FlowTerms::all(),
        sides,
        Scheme::IsoAdvector,
        Settings::default(),
    )
    .expect("flow");
    sim.flow_mut().expect("flow").debris_cells = 1.0;
    let removed =
        sim.flow.as_deref_mut().expect("flow").remove_debris(&mut sim.energy, &mut sim.state).expect("debris");
    assert!((removed - 0.3).abs() < 1e-15, "removed {removed} cell volumes");
    for &(c, _) in &fragment {
        assert_eq!(sim.state.alpha()[c], 0.0);
    }
    for &(c, a) in &droplet {
        assert_eq!(sim.state.alpha()[c], a);
    }
    assert!(sim.state.ledger.debris_j > 0.0);
    let dt = 2.5e-8;
    sim.flow_mut().expect("flow").law_mut().viscosity_cap = 0.5 * m.density * h * h / (6.0 * dt);
    let off = BeamState { position: [40e-6, 30e-6], power: 0.0, direction: [1.0, 0.0], speed: 0.0 };
    for s in 0..20 {
        sim.update_region().expect("region");
        sim.coupled_step(dt, &off).unwrap_or_else(|e| panic!("step {s}: {e}"));
    }
    let metal_1: f64 = sim.state.alpha().iter().sum();
    let booked = metal_1 + sim.metal_left();
    println!(
        "debris: removed {removed} cell volumes ({:.3e} J), metal + booked {booked:.15} of {metal_0:.15}, balance \
         error {:.2e}",
        sim.state.ledger.debris_j,
        sim.balance_error()
    );
    assert!(((booked - metal_0) / metal_0).abs() < 1e-12);
    assert_eq!(sim.state.flow.as_ref().expect("flow").debris_removed, removed);
    assert!(sim.balance_error() < 1e-9, "balance error {:e}", sim.balance_error());
}
