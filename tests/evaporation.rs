//! Evaporation and recoil (beyond the paper, added as named terms): the evaporative loss caps a spot under a strong beam
//! below the temperature at which it alone carries the absorbed flux, the
//! energy ledger closes with it booked (explicit and implicit steps), the
//! evaporated metal leaves (a flat surface recedes at m / rho), and
//! the recoil pressure adds its analytic jump to a static drop's Laplace
//! pressure with the balanced-force discretisation, and a hot spot above
//! boiling opens a depression that matches the Young-Laplace surface of
//! its recoil load and balances it at the bottom.

use slmsim::material::flow::FlowLaw;
use slmsim::material::thermal::ThermalLaw;
use slmsim::material::vapour::{Vapour, RECOIL_FRACTION};
use slmsim::material::{TI64_LITERATURE, TI64_PAPER};
use slmsim::mesh::layout::Side;
use slmsim::mesh::{BoxFace, Grid};
use slmsim::native::flow::step::FlowTerms;
use slmsim::native::flow::two_phase::TwoPhase;
use slmsim::native::laser::Beam;
use slmsim::native::stability::thermal_limit;
use slmsim::native::thermal::{Boundary, ImplicitSettings, SurfaceLosses, ThermalSetup, ThermalSolver};
use slmsim::native::vof::shapes::Shape;
use slmsim::native::vof::Scheme;
use slmsim::scene::scan::BeamState;
use slmsim::scene::schema::Deposition;

const CELL: f64 = 4e-6;
const RADIUS: f64 = 20e-6;
const ABSORPTIVITY: f64 = 0.5;
const SUBSTRATE: f64 = 23.3 * CELL;

/// A 30 x 30 x 30 bed of 4 um cells, substrate 23.3 cells thick, bottom
/// held at 393 K, radiation and convection on, evaporation as given.
fn bed(evaporation: Option<Vapour>) -> (ThermalSolver, f64) {
    let m = TI64_LITERATURE;
    let grid = Grid { nx: 30, ny: 30, nz: 30, cell_size: CELL };
    let alpha = slmsim::geometry::substrate_alpha(&grid, SUBSTRATE);
    let law = ThermalLaw::new(&m, true);
    let mut boundaries: [Boundary; 6] = std::array::from_fn(|_| Boundary::Adiabatic);
    boundaries[BoxFace::ZMin as usize] = Boundary::Fixed(393.15);
    let limit = thermal_limit(&grid, &alpha, &law, 300.0, 2.0 * m.liquidus, [false, false, false, false, true, false]);
    let setup = ThermalSetup {
        grid,
        temperature: vec![393.15; grid.cells()],
        alpha,
        law,
        beam: Beam {
            radius: RADIUS,
            absorptivity: ABSORPTIVITY,
            wavelength: 1.07e-6,
            focus_height: SUBSTRATE,
            deposition: Deposition::FirstHit,
        },
        losses: SurfaceLosses {
            emissivity: m.emissivity,
            convection_coefficient: m.convection_coefficient,
            ambient_temperature: 393.15,
            evaporation,
        },
        boundaries,
    };
    (ThermalSolver::new(setup).expect("setup"), limit)
}

/// The beam held still at the bed's centre.
fn spot(power: f64) -> BeamState {
    BeamState { position: [15.0 * CELL, 15.0 * CELL], power, direction: [1.0, 0.0], speed: 0.0 }
}

fn peak(s: &ThermalSolver) -> f64 {
    s.peak_temperature().iter().cloned().fold(0.0, f64::max)
}

/// The surface temperature of the column under the beam's centre (cell
/// 14, 14): the |grad alpha|-weighted mean of its cells, K. The interface
/// spreads over about three cells; the surface integral of `q_e` is what
/// the absorbed flux balances, and by Jensen's inequality (q_e convex) the
/// weighted mean is below T_e whenever that integral is below the flux.
fn surface_temperature(s: &ThermalSolver) -> f64 {
    let g = *s.grid();
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..g.nz {
        let c = g.index(14, 14, k);
        num += s.surface()[c] * s.temperature()[c];
        den += s.surface()[c];
    }
    num / den
}

/// Physical bound: in the column under the beam the absorbed flux leaves by
/// evaporation, radiation, convection and conduction or is stored, so the
/// evaporative flux alone is below the absorbed one and the column's
/// surface temperature stays below the temperature `T_e` at which `q_e(T_e)`
/// equals the beam's peak flux `2 eta P / (pi R^2)`. Without evaporation the same spot runs thousands of
/// kelvin past it. The ledger books the evaporated energy and closes to
/// round-off, in the explicit and the implicit step. The spot drills: the
/// metal it evaporates (2 % of the bed in 40 us) leaves, and the metal left
/// plus the evaporated mass is the metal at the start.
#[test]
fn evaporation_caps_a_spot_below_the_flux_balance_temperature_and_the_ledger_closes() {
    let vapour = TI64_LITERATURE.vapour();
    let power = 150.0;
    let peak_flux = 2.0 * ABSORPTIVITY * power / (std::f64::consts::PI * RADIUS * RADIUS);
    let t_e = vapour.temperature_for_heat_flux(peak_flux);
    let duration = 40e-6;

    let (mut dry, limit) = bed(None);
    let dt = 0.9 * limit;
    let steps = (duration / dt).ceil() as usize;
    for _ in 0..steps {
        dry.step(dt, &spot(power)).expect("stable");
    }
    let (mut wet, _) = bed(Some(vapour));
    let mut surface_wet = 0.0f64;
    for _ in 0..steps {
        wet.step(dt, &spot(power)).expect("stable");
        surface_wet = surface_wet.max(surface_temperature(&wet));
    }
    let (peak_dry, peak_wet) = (peak(&dry), peak(&wet));
    let l = wet.state.ledger;
    println!(
        "stationary spot {power} W, {steps} steps of {dt:.3e} s: T_e {t_e:.0} K (q_e = {peak_flux:.3e} W/m2), peak \
         without evaporation {peak_dry:.0} K, with {peak_wet:.0} K (surface {surface_wet:.0} K); evaporated {:.4e} J of {:.4e} J absorbed, \
         balance error {:.2e}",
        l.evaporated_j,
        l.absorbed_j,
        wet.balance_error()
    );
    assert!(surface_wet < t_e, "surface {surface_wet} K at or above the flux-balance temperature {t_e} K");
    assert!(surface_wet > vapour.boiling_temperature, "the spot should pass boiling ({surface_wet} K)");
    assert!(peak_dry > t_e + 1000.0, "without evaporation the spot should run far past T_e ({peak_dry} K)");
    assert!(l.evaporated_j > 0.0 && dry.state.ledger.evaporated_j == 0.0);
    assert!(wet.balance_error() < 1e-9, "energy balance error {:e}", wet.balance_error());
    // The evaporated metal left: the metal now and the evaporated mass add
    // up to the metal at the start, and all but round-off of the mass the
    // booked heat vaporised found metal to leave from.
    let metal_kg = |s: &ThermalSolver| s.alpha().iter().sum::<f64>() * s.grid().cell_volume() * s.law().metal_density;
    let (start_kg, now_kg) = (metal_kg(&dry), metal_kg(&wet));
    let depth = (0..wet.grid().nz).filter(|&k| wet.alpha()[wet.grid().index(14, 14, k)] < 0.5).count();
    println!(
        "evaporated {:.4e} kg ({:.2e} of the metal), unremoved {:.1e} kg; the column under the beam is open {depth} cells \
         down",
        l.evaporated_kg,
        l.evaporated_kg / start_kg,
        l.evaporation_unremoved_kg
    );
    assert!(((now_kg + l.evaporated_kg) / start_kg - 1.0).abs() < 1e-12, "metal not conserved");
    assert!(l.evaporation_unremoved_kg.abs() < 1e-12 * l.evaporated_kg, "evaporated metal found no metal to leave");
    // The heat booked over L_v is the mass removed, less the negative
    // linearised loss of cells that cooled by hundreds of kelvin in a step
    // (they gain heat, and no metal condenses).
    let heat_mass = l.evaporated_j / vapour.vaporization_heat;
    println!(
        "heat of vaporisation over L_v: {heat_mass:.4e} kg ({:+.1e} of the mass removed)",
        heat_mass / l.evaporated_kg - 1.0
    );
    assert!(heat_mass <= l.evaporated_kg * (1.0 + 1e-12));

    // The implicit step, 5 times the explicit limit.
    let (mut imp, _) = bed(Some(vapour));
    let dt_imp = 5.0 * dt;
    let settings = ImplicitSettings::default();
    for _ in 0..(duration / dt_imp).ceil() as usize {
        imp.step_implicit(dt_imp, &spot(power), &settings).expect("converges");
    }
    let peak_imp = peak(&imp);
    let surface_imp = surface_temperature(&imp);
    println!(
        "implicit, dt {dt_imp:.3e} s: peak {peak_imp:.0} K, surface at the end {surface_imp:.0} K, evaporated {:.4e} J, balance error {:.2e}",
        imp.state.ledger.evaporated_j,
        imp.balance_error()
    );
    assert!(surface_imp < t_e && surface_imp > vapour.boiling_temperature);
    // At the end (near steady) the two schemes agree; the largest
    // temperature ever differs more (6047 against 5497 K): the losses are
    // linearised about T^n, and the implicit step's 5 times longer first
    // steps overshoot before the evaporation, still cold, takes hold.
    let hottest = |s: &ThermalSolver| s.temperature().iter().cloned().fold(0.0, f64::max);
    let (end_imp, end_exp) = (hottest(&imp), hottest(&wet));
    println!("hottest cell at the end: implicit {end_imp:.1} K, explicit {end_exp:.1} K");
    assert!((end_imp / end_exp - 1.0).abs() < 0.01, "implicit {end_imp} K against explicit {end_exp} K at the end");
    assert!(imp.balance_error() < 1e-8, "implicit energy balance error {:e}", imp.balance_error());
}

/// Recoil is a normal stress on the same faces as CSF: inside a static 2-D
/// drop held at a uniform temperature the pressure rises by `sigma / R +
/// 0.54 p_sat(T)`, and the velocities stay at the spurious-current level of
/// surface tension alone.
#[test]
fn recoil_adds_its_jump_to_a_static_drop() {
    let mut law = FlowLaw::new(&TI64_PAPER);
    law.metal_density = 1000.0;
    law.gas_density = 1.0;
    law.liquid_viscosity = 0.1;
    law.solid_viscosity = 0.1;
    law.gas_viscosity = 1e-3;
    law.surface_tension = 1.0;
    law.surface_tension_gradient = 0.0;
    law.gravity = [0.0; 3];
    let temperature = 2.0 * law.liquidus;
    // p_sat(T) = p_a at T_b: the recoil is 0.54 p_a exactly.
    law.vapour = Vapour {
        boiling_temperature: temperature,
        vaporization_heat: 9.83e6,
        molar_mass: 0.0446,
        ambient_pressure: 5.0,
    };
    let n = 64;
    let h = 1.0 / n as f64;
    let r = 0.3;
    let grid = Grid { nx: n, ny: n, nz: 1, cell_size: h };
    let alpha = Shape::Disc { centre: [0.5, 0.5], radius: r }.fractions(&grid);
    let rho_avg = 0.5 * (law.metal_density + law.gas_density);
    let cap = (rho_avg * h.powi(3) / (2.0 * std::f64::consts::PI * law.surface_tension)).sqrt();
    let visc = h * h / (4.0 * (law.gas_viscosity / law.gas_density));
    let dt = 0.5 * cap.min(visc);
    let run = |recoil: bool| {
        let terms = FlowTerms {
            surface_tension: true,
            marangoni: false,
            darcy: false,
            buoyancy: false,
            recoil,
            viscosity: true,
        };
        let t = vec![temperature; grid.cells()];
        let mut sys =
            TwoPhase::new(&grid, law, terms, [Side::Wall; 6], alpha.clone(), t, Scheme::IsoAdvector).expect("setup");
        let mut umax = 0.0f64;
        for _ in 0..50 {
            let st = sys.step(dt).unwrap_or_else(|e| panic!("step {}: {e}", sys.steps()));
            umax = umax.max(st.flow.max_speed_m_s);
        }
        let (mut pin, mut nin, mut pout, mut nout) = (0.0, 0, 0.0, 0);
        for j in 0..n {
            for i in 0..n {
                let c = grid.centre(i, j, 0);
                let d = ((c[0] - 0.5).powi(2) + (c[1] - 0.5).powi(2)).sqrt();
                let p = sys.flow.pressure[grid.index(i, j, 0)];
                if d < 0.5 * r {
                    pin += p;
                    nin += 1;
                } else if d > 1.5 * r {
                    pout += p;
                    nout += 1;
                }
            }
        }
        (pin / nin as f64 - pout / nout as f64, umax)
    };
    let (jump_st, u_st) = run(false);
    let (jump, u) = run(true);
    let recoil = RECOIL_FRACTION * law.vapour.ambient_pressure;
    let exact = law.surface_tension / r + recoil;
    let err = (jump / exact - 1.0).abs();
    println!(
        "static drop R/h {:.1} at T_b: jump {jump:.5} Pa with recoil (exact {exact:.5}, error {err:.2e}), {jump_st:.5} \
         without (exact {:.5}); largest |U| {u:.2e} m/s with recoil, {u_st:.2e} without",
        r * n as f64,
        law.surface_tension / r
    );
    // The surface-tension part alone is within 0.5 % here
    // (tests/flow_capillary.rs); the recoil part is a jump of alpha across
    // the same faces, which the discrete balance carries exactly.
    assert!(err < 0.02, "jump error {err:e}");
    assert!(((jump - jump_st) / recoil - 1.0).abs() < 0.01, "recoil part {} of {recoil}", jump - jump_st);
    assert!(u < 2.0 * u_st + 1e-9, "recoil raised the spurious currents from {u_st:e} to {u:e} m/s");
}

/// The metal column's height, m: the metal fraction summed up the column.
fn column_height(s: &ThermalSolver) -> f64 {
    s.alpha().iter().sum::<f64>() * s.grid().cell_size
}

/// Evaporated metal leaves (docs/physics.md#evaporated-mass-leaves-the-metal):
/// a flat liquid surface held at 3800 K, above the 3315 K boiling point,
/// recedes at the Hertz-Knudsen-Langmuir rate `m(T) / rho`. The column is
/// one cell wide with every side held at 3800 K and a conductivity of 2000
/// W/(m K) in both phases, so evaporation cools the surface by well under
/// 1 K (0.3 % of m through its 3.7e-3 /K slope at 3800 K); the implicit step
/// keeps the highly conducting gas stable. The 2 % bound is the rate's
/// tolerance; what it checks is that the sink's metal all comes off the
/// interface (none is lost in the empty cell above it or left stranded),
/// through 2.5 cells of recession. The interface stays sharp (one partly
/// filled cell, full below and empty above), the mass booked is the heat of
/// vaporisation over L_v, and the ledger closes.
#[test]
fn a_flat_liquid_surface_held_above_boiling_recedes_at_the_hkl_rate() {
    let m = TI64_LITERATURE;
    let vapour = m.vapour();
    let h = 4e-6;
    let held = 3800.0;
    let grid = Grid { nx: 1, ny: 1, nz: 16, cell_size: h };
    let mut law = ThermalLaw::new(&m, true);
    law.conductivity = [2000.0, 0.0, 0.0];
    law.gas_conductivity = 2000.0;
    let setup = ThermalSetup {
        grid,
        temperature: vec![held; grid.cells()],
        alpha: slmsim::geometry::substrate_alpha(&grid, 10.3 * h),
        law,
        beam: Beam {
            radius: RADIUS,
            absorptivity: ABSORPTIVITY,
            wavelength: 1.07e-6,
            focus_height: 0.0,
            deposition: Deposition::FirstHit,
        },
        losses: SurfaceLosses {
            emissivity: 0.0,
            convection_coefficient: 0.0,
            ambient_temperature: held,
            evaporation: Some(vapour),
        },
        boundaries: std::array::from_fn(|_| Boundary::Fixed(held)),
    };
    let mut s = ThermalSolver::new(setup).expect("setup");
    let rate = vapour.mass_flux(held) / law.metal_density;
    let dt = 2e-8;
    let steps = (2.5 * h / rate / dt).ceil() as usize;
    let start = column_height(&s);
    let off = BeamState { position: [0.0, 0.0], power: 0.0, direction: [1.0, 0.0], speed: 0.0 };
    let settings = ImplicitSettings::default();
    let mut coolest = held;
    for _ in 0..steps {
        s.step_implicit(dt, &off, &settings).expect("converges");
        coolest = s.temperature().iter().cloned().fold(coolest, f64::min);
    }
    let time = steps as f64 * dt;
    let receded = start - column_height(&s);
    let measured = receded / time;
    let err = measured / rate - 1.0;
    let l = s.state.ledger;
    let alpha = s.alpha();
    println!(
        "flat surface at {held} K: m {:.1} kg/(m2 s), HKL rate m/rho {rate:.4e} m/s, measured {measured:.4e} m/s \
         (error {err:+.2e}) over {receded:.3e} m in {steps} steps; coolest cell {coolest:.2} K; evaporated {:.4e} kg, \
         unremoved {:.1e} kg, vapour enthalpy {:.3e} J, balance error {:.1e}; alpha {:?}",
        vapour.mass_flux(held),
        l.evaporated_kg,
        l.evaporation_unremoved_kg,
        l.vapour_enthalpy_j,
        s.balance_error(),
        &alpha[6..11]
    );
    assert!(receded > 2.0 * h, "the surface receded only {receded:e} m");
    assert!(err.abs() < 0.02, "recession rate {measured:e} m/s against m/rho = {rate:e} m/s");
    // Sharp: full below, at most one partly filled cell, empty above.
    let partial = alpha.iter().filter(|&&a| a > 1e-9 && a < 1.0 - 1e-9).count();
    let monotone = alpha.windows(2).all(|w| w[1] <= w[0]);
    assert!(partial <= 1 && monotone, "the interface smeared: {alpha:?}");
    // Mass: what left is what the booked heat vaporised, and the metal in
    // the column plus the evaporated mass is the metal at the start.
    let v = grid.cell_volume();
    let metal_kg = |h_m: f64| h_m / h * v * law.metal_density;
    assert!(((metal_kg(column_height(&s)) + l.evaporated_kg) / metal_kg(start) - 1.0).abs() < 1e-12);
    assert!((l.evaporated_kg / (l.evaporated_j / vapour.vaporization_heat) - 1.0).abs() < 1e-12);
    assert!(l.evaporation_unremoved_kg.abs() < 1e-12 * l.evaporated_kg);
    assert!(s.balance_error() < 1e-8, "energy balance error {:e}", s.balance_error());
}

/// Metal column heights of a layer on the box floor, m, one per (i, j): the
/// metal fraction summed up each column (exact for a surface that is a
/// graph over the floor).
fn column_heights(grid: &Grid, alpha: &[f64]) -> Vec<f64> {
    let plane = grid.plane();
    (0..plane).map(|c| (0..grid.nz).map(|k| alpha[c + k * plane]).sum::<f64>() * grid.cell_size).collect()
}

/// Least-squares fit `s = a + b r^2 + c r^4` of the column heights whose
/// axis lies within `reach` of `(x0, y0)`; returns `[a, b, c]`.
fn fit_even_quartic(grid: &Grid, heights: &[f64], centre: [f64; 2], reach: f64) -> [f64; 3] {
    let (mut m, mut v) = ([[0.0f64; 3]; 3], [0.0f64; 3]);
    for j in 0..grid.ny {
        for i in 0..grid.nx {
            let c = grid.centre(i, j, 0);
            let r2 = (c[0] - centre[0]).powi(2) + (c[1] - centre[1]).powi(2);
            if r2 >= reach * reach {
                continue;
            }
            let row = [1.0, r2, r2 * r2];
            for a in 0..3 {
                for b in 0..3 {
                    m[a][b] += row[a] * row[b];
                }
                v[a] += row[a] * heights[j * grid.nx + i];
            }
        }
    }
    // Cramer's rule on the 3 x 3 normal equations.
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    std::array::from_fn(|col| {
        let mut mc = m;
        for (row, vr) in mc.iter_mut().zip(v) {
            row[col] = vr;
        }
        det(&mc) / d
    })
}

/// Recoil opens a depression whose bottom holds the normal-stress balance
/// (docs/verification.md#evaporation-and-recoil). A liquid layer on the
/// floor of a closed box is held at a Gaussian temperature spot, above
/// boiling at its centre and well below it at the walls; recoil pushes the
/// surface down until the flow comes to rest. At rest the bottom of the
/// depression balances recoil against surface tension and hydrostatics:
///
/// `p_r(T_0) - p_r(T_far) = sigma lap(s)_bottom + (rho_l - rho_g) g (s_far - s_bottom)`
///
/// (the far surface is flat: it lies four capillary lengths from the
/// spot). The case is scaled to a 1 m box so that the Bond number of the
/// spot is about one and hydrostatics carries a fifth of the recoil (at
/// melt-pool size it carries 1e-4 of it); the balance depends on the
/// dimensionless groups only. The curvature and the depth come from the
/// metal fraction alone (column heights, a fitted even quartic), not from
/// the solver's curvature or pressure.
///
/// Bounds: the balance within 10 %; the fit alone is 3 % off on the
/// reference surface (printed). The depth within 3 % of the axisymmetric
/// Young-Laplace surface of the same load, read at the same radii: the
/// load is sampled at cell faces, and at the axis a cell mean of
/// `p_r(T(r))` (an effective Gaussian width of 0.54 w for this spot) is
/// `h^2 / (6 w_eff^2)` = 2.5 % below the point value.
#[test]
fn recoil_opens_a_depression_whose_bottom_balances_surface_tension_and_hydrostatics() {
    let (n, nz) = (32, 16);
    let h = 1.0 / n as f64;
    let grid = Grid { nx: n, ny: n, nz, cell_size: h };
    let (spot_width, t_centre, t_far, gravity) = (0.15, 4100.0, 3000.0, 0.044);
    let mut law = FlowLaw::new(&TI64_PAPER);
    law.metal_density = 1000.0;
    law.gas_density = 1.0;
    // Ohnesorge number of the spot about 0.25: the depression settles in a
    // few capillary times without ringing.
    law.liquid_viscosity = 3.0;
    law.solid_viscosity = 3.0;
    law.gas_viscosity = 3e-3;
    law.surface_tension = 1.0;
    law.surface_tension_gradient = 0.0;
    law.gravity = [0.0, 0.0, -gravity];
    law.vapour =
        Vapour { boiling_temperature: 4000.0, vaporization_heat: 9.83e6, molar_mass: 0.0446, ambient_pressure: 40.0 };
    let capillary_length = (law.surface_tension / (law.metal_density * gravity)).sqrt();
    let spot = |c: [f64; 3]| {
        let r2 = (c[0] - 0.5).powi(2) + (c[1] - 0.5).powi(2);
        t_far + (t_centre - t_far) * (-r2 / (spot_width * spot_width)).exp()
    };
    let mut temperature = vec![0.0; grid.cells()];
    for k in 0..nz {
        for j in 0..n {
            for i in 0..n {
                temperature[grid.index(i, j, k)] = spot(grid.centre(i, j, k));
            }
        }
    }
    let alpha = slmsim::geometry::substrate_alpha(&grid, 0.3);
    let metal_start: f64 = alpha.iter().sum();
    let terms = FlowTerms {
        surface_tension: true,
        marangoni: false,
        darcy: false,
        buoyancy: true,
        recoil: true,
        viscosity: true,
    };
    let mut sys =
        TwoPhase::new(&grid, law, terms, [Side::Wall; 6], alpha, temperature, Scheme::IsoAdvector).expect("setup");
    // Brackbill's capillary limit and the explicit viscous limit, halved.
    let rho_avg = 0.5 * (law.metal_density + law.gas_density);
    let cap = (rho_avg * h.powi(3) / (2.0 * std::f64::consts::PI * law.surface_tension)).sqrt();
    let nu = (law.liquid_viscosity / law.metal_density).max(law.gas_viscosity / law.gas_density);
    let dt = 0.5 * cap.min(h * h / (6.0 * nu));
    let centre_column = |sys: &TwoPhase| {
        let c = (n / 2) * n + n / 2;
        (0..nz).map(|k| sys.alpha[c + k * n * n]).sum::<f64>() * h
    };
    // About six relaxation times of the spot's capillary-gravity mode; the
    // bottom's motion over the last 30 % shows it has settled.
    let steps = (24.0 / dt).ceil() as usize;
    let mut settling = 0.0;
    let mut umax = 0.0;
    for s in 0..steps {
        if s == steps * 7 / 10 {
            settling = centre_column(&sys);
        }
        let st = sys.step(dt).unwrap_or_else(|e| panic!("step {}: {e}", sys.steps()));
        umax = st.flow.max_speed_m_s;
    }
    settling = (centre_column(&sys) - settling).abs();

    let heights = column_heights(&grid, &sys.alpha);
    let [bottom, b, _] = fit_even_quartic(&grid, &heights, [0.5, 0.5], 0.6 * spot_width);
    // The far surface: the columns beyond 4 capillary lengths of the spot.
    let radius = |c: usize| {
        let x = grid.centre(c % n, c / n, 0);
        ((x[0] - 0.5).powi(2) + (x[1] - 0.5).powi(2)).sqrt()
    };
    let far_columns: Vec<usize> = (0..n * n).filter(|&c| radius(c) > 4.0 * capillary_length).collect();
    let far: Vec<f64> = far_columns.iter().map(|&c| heights[c]).collect();
    let far_radii: Vec<f64> = far_columns.iter().map(|&c| radius(c)).collect();
    let s_far = far.iter().sum::<f64>() / far.len() as f64;
    let depth = s_far - bottom;
    let recoil = law.vapour.recoil_pressure(t_centre) - law.vapour.recoil_pressure(t_far);
    // The reference surface of the same load in an unbounded layer, read at
    // the same radii: the axis and the far columns.
    let drho_g = (law.metal_density - law.gas_density) * gravity;
    let load = |r: f64| law.vapour.recoil_pressure(spot([0.5 + r, 0.5, 0.0])) - law.vapour.recoil_pressure(t_far);
    let (reach, samples) = (0.75, 6000);
    let reference = young_laplace(&load, law.surface_tension, drho_g, reach, samples);
    let reference_at = |r: f64| {
        let x = r / reach * samples as f64;
        let i = (x.floor() as usize).min(samples - 1);
        reference[i] + (x - i as f64) * (reference[i + 1] - reference[i])
    };
    let reference_far = far_radii.iter().map(|&r| reference_at(r)).sum::<f64>() / far_radii.len() as f64;
    let reference_depth = reference_far - reference[0];
    let depth_err = depth / reference_depth - 1.0;
    // The fit's own error: the same fit on the reference surface sampled at
    // the same columns, against its exact bottom curvature.
    let reference_heights: Vec<f64> = (0..n * n).map(|c| reference_at(radius(c))).collect();
    let reference_fit = 4.0 * fit_even_quartic(&grid, &reference_heights, [0.5, 0.5], 0.6 * spot_width)[1];
    let reference_curvature = (load(0.0) + drho_g * reference[0]) / law.surface_tension;
    let fit_err = reference_fit / reference_curvature - 1.0;
    let capillary = law.surface_tension * 4.0 * b;
    let hydrostatic = (law.metal_density - law.gas_density) * gravity * depth;
    let err = (capillary + hydrostatic) / recoil - 1.0;
    let metal = sys.alpha.iter().sum::<f64>() / metal_start - 1.0;
    println!(
        "recoil depression, spot width {:.1} cells, {} far columns: depth {depth:.5} m ({:.2} cells), bottom moved \
         {settling:.2e} m over the last 30 % of {steps} steps; recoil {recoil:.4} Pa against surface tension {capillary:.4} + \
         hydrostatics {hydrostatic:.4} = {:.4} Pa (error {err:.2e}); Young-Laplace depth {reference_depth:.5} m \
         (error {depth_err:.2e}); \
         the fit's error on the Young-Laplace surface {fit_err:.2e}; |U| {umax:.2e} m/s (Ca {:.2e}); metal {metal:.1e}",
        spot_width / h,
        far.len(),
        depth / h,
        capillary + hydrostatic,
        law.liquid_viscosity * umax / law.surface_tension
    );
    assert!(depth > 2.0 * h, "no depression: depth {depth:e} m");
    // At rest: the bottom moved by less than 1 % of the depth.
    assert!(settling < 0.01 * depth, "still settling: the bottom moved {settling:e} m");
    assert!(hydrostatic > 0.1 * recoil, "hydrostatics is not tested: {hydrostatic} of {recoil} Pa");
    assert!(err.abs() < 0.10, "bottom balance error {err:.3e}");
    assert!(depth_err.abs() < 0.03, "depth {depth:e} m against Young-Laplace {reference_depth:e} m");
    assert!(metal.abs() < 1e-10, "metal changed by {metal:e}");
}

/// The axisymmetric Young-Laplace surface under a radial normal load:
/// `sigma kappa(r) = load(r) + drho_g s(r)`, with `s` the height above the
/// far level, `kappa = (r phi)' / r` and `phi = s' / sqrt(1 + s'^2)`, flat
/// at the axis and at `reach`. Shooting on `s(0)` (bisection between the
/// depth hydrostatics alone would give and none) with RK4 in `r`; returns
/// the heights at `steps + 1` equally spaced radii from 0 to `reach`.
fn young_laplace(load: &dyn Fn(f64) -> f64, sigma: f64, drho_g: f64, reach: f64, steps: usize) -> Vec<f64> {
    let dr = reach / steps as f64;
    let rhs = |r: f64, [s, phi]: [f64; 2]| {
        let kappa = (load(r) + drho_g * s) / sigma;
        [phi / (1.0 - phi * phi).max(1e-12).sqrt(), kappa - if r > 0.0 { phi / r } else { 0.5 * kappa }]
    };
    // The profile from s(0) = s0, and the sign it runs off to at `reach`.
    let shoot = |s0: f64| {
        let mut y = [s0, 0.0];
        let mut heights = vec![s0];
        for i in 0..steps {
            let r = i as f64 * dr;
            let k1 = rhs(r, y);
            let k2 = rhs(r + 0.5 * dr, [y[0] + 0.5 * dr * k1[0], y[1] + 0.5 * dr * k1[1]]);
            let k3 = rhs(r + 0.5 * dr, [y[0] + 0.5 * dr * k2[0], y[1] + 0.5 * dr * k2[1]]);
            let k4 = rhs(r + dr, [y[0] + dr * k3[0], y[1] + dr * k3[1]]);
            for (v, d) in y.iter_mut().zip(0..2) {
                *v += dr / 6.0 * (k1[d] + 2.0 * k2[d] + 2.0 * k3[d] + k4[d]);
            }
            if y[1].abs() >= 1.0 {
                return (heights, y[1]);
            }
            heights.push(y[0]);
        }
        (heights, y[0])
    };
    let (mut deep, mut shallow) = (-load(0.0) / drho_g, 0.0);
    for _ in 0..80 {
        let mid = 0.5 * (deep + shallow);
        if shoot(mid).1 > 0.0 {
            shallow = mid;
        } else {
            deep = mid;
        }
    }
    let (heights, _) = shoot(0.5 * (deep + shallow));
    assert_eq!(heights.len(), steps + 1, "the Young-Laplace profile broke off");
    heights
}
