//! Verification of the native conduction melt stage:
//! energy balance, Rosenthal's moving point source, Neumann's Stefan problem.
//! Sources of the formulas: docs/verification.md#conduction.

use slmsim::geometry::pool::isotherm_extents;
use slmsim::material::thermal::ThermalLaw;
use slmsim::material::Material;
use slmsim::material::{TI64_LITERATURE, TI64_PAPER};
use slmsim::mesh::{BoxFace, Grid};
use slmsim::native::laser::Beam;
use slmsim::native::stability::thermal_limit;
use slmsim::native::thermal::{Boundary, SurfaceLosses, ThermalSetup, ThermalSolver};
use slmsim::scene::scan::{BeamState, ScanPath, Tracks};
use slmsim::scene::schema::Deposition;

fn no_losses() -> SurfaceLosses {
    SurfaceLosses { emissivity: 0.0, convection_coefficient: 0.0, ambient_temperature: 300.0, evaporation: None }
}

fn adiabatic() -> [Boundary; 6] {
    std::array::from_fn(|_| Boundary::Adiabatic)
}

/// A melting test bed: a substrate 13.3 cells thick on an `nx x ny x 20`
/// grid of 4 um cells, fixed-temperature bottom, radiation and convection
/// on, one straight track of `length` m at 1 m/s along y = ny h / 2.
/// Returns the solver, the track and the explicit thermal limit, s.
fn melting_bed(
    material: &Material,
    deposition: Deposition,
    nx: usize,
    ny: usize,
    length: f64,
    power: f64,
) -> (ThermalSolver, ScanPath, f64) {
    let h = 4e-6;
    let grid = Grid { nx, ny, nz: 20, cell_size: h };
    let alpha = slmsim::geometry::substrate_alpha(&grid, 13.3 * h);
    let law = ThermalLaw::new(material, true);
    let mut boundaries = adiabatic();
    boundaries[BoxFace::ZMin as usize] = Boundary::Fixed(393.15);
    let limit =
        thermal_limit(&grid, &alpha, &law, 300.0, 2.0 * material.liquidus, [false, false, false, false, true, false]);
    let setup = ThermalSetup {
        grid,
        temperature: vec![393.15; grid.cells()],
        alpha,
        law,
        beam: Beam { radius: 20e-6, absorptivity: 0.5, wavelength: 1.07e-6, focus_height: 13.3 * h, deposition },
        losses: SurfaceLosses {
            emissivity: 0.8,
            convection_coefficient: 1.0e4,
            ambient_temperature: 300.0,
            evaporation: None,
        },
        boundaries,
    };
    let path = ScanPath::from_tracks(&Tracks {
        start: [(nx as f64 * h - length) / 2.0, ny as f64 * h / 2.0],
        direction: 0.0,
        length,
        hatch: 0.0,
        count: 1,
        serpentine: true,
        speed: 1.0,
        power,
    });
    (ThermalSolver::new(setup).expect("setup"), path, limit)
}

/// Invariant: absorbed laser energy = change of stored enthalpy (sensible +
/// latent) + radiated + convected - boundary inflow, to 1e-8 relative, with
/// every term switched on: T-dependent C and k, latent heat, semi-implicit
/// radiation, convection, a fixed-temperature bottom and a moving beam that
/// melts the substrate.
#[test]
fn energy_balance_closes_to_round_off() {
    // The paper's literal interface deposition also heats the gas cell above
    // the surface (|grad alpha| > 0 there), whose capacity is 1/1600 of the
    // metal's; it runs here at a power it survives with the thermal dt.
    for (material, deposition, power, melts) in [
        (TI64_LITERATURE, Deposition::FirstHit, 150.0, true),
        (TI64_PAPER, Deposition::FirstHit, 150.0, true),
        (TI64_PAPER, Deposition::Interface, 2.0, false),
    ] {
        let (mut s, path, limit) = melting_bed(&material, deposition, 50, 24, 120e-6, power);
        let dt = 0.9 * limit;
        let steps = (path.end_time() / dt).ceil() as usize + 100;
        for _ in 0..steps {
            let beam = path.beam_at(s.time() + 0.5 * dt);
            s.step(dt, &beam).expect("stable");
        }
        let peak = s.temperature().iter().cloned().fold(0.0, f64::max);
        let peak_ever = s.peak_temperature().iter().cloned().fold(0.0, f64::max);
        assert!(
            !melts || peak_ever > material.liquidus,
            "{}: the beam should melt the substrate (peak {peak_ever} K)",
            material.preset
        );
        assert!(s.latent_enthalpy_j() >= 0.0 && peak > 393.0);
        let err = s.balance_error();
        println!(
            "{} {:?}: {steps} steps, absorbed {:.4e} J, radiated {:.3e} J, convected {:.3e} J, boundary in {:.3e} J, relative balance error {err:.2e}",
            material.preset, deposition, s.state.ledger.absorbed_j, s.state.ledger.radiated_j, s.state.ledger.convected_j, s.state.ledger.boundary_in_j
        );
        assert!(
            s.state.ledger.radiated_j > 0.0 && s.state.ledger.convected_j > 0.0 && s.state.ledger.boundary_in_j < 0.0
        );
        assert!(err < 1e-8, "energy balance error {err:e}");
    }
}

/// Rosenthal (1946): T - T0 = P / (2 pi k R) exp(-v (xi + R) / (2 a)).
struct Rosenthal {
    power: f64,
    conductivity: f64,
    diffusivity: f64,
    speed: f64,
    t0: f64,
}

impl Rosenthal {
    fn temperature(&self, xi: f64, y: f64, z: f64) -> f64 {
        let r = (xi * xi + y * y + z * z).sqrt().max(1e-9);
        self.t0
            + self.power / (2.0 * std::f64::consts::PI * self.conductivity * r)
                * (-self.speed * (xi + r) / (2.0 * self.diffusivity)).exp()
    }

    /// For a given xi, the R at which T = level (largest root, R >= |xi|), if any.
    fn radius_at(&self, xi: f64, level: f64) -> Option<f64> {
        let c = (self.power / (2.0 * std::f64::consts::PI * self.conductivity * (level - self.t0))).ln();
        let f = |r: f64| c - r.ln() - self.speed * (xi + r) / (2.0 * self.diffusivity);
        let (mut lo, mut hi) = (xi.abs().max(1e-12), 1.0);
        if f(lo) < 0.0 {
            return None;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(lo)
    }

    /// (length, width, depth) of the level isotherm.
    fn pool(&self, level: f64) -> (f64, f64, f64) {
        let rear = -self.power / (2.0 * std::f64::consts::PI * self.conductivity * (level - self.t0));
        // Front: R = xi.
        let c = (self.power / (2.0 * std::f64::consts::PI * self.conductivity * (level - self.t0))).ln();
        let g = |x: f64| c - x.ln() - self.speed * x / self.diffusivity;
        let (mut lo, mut hi) = (1e-12, -rear);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if g(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let front = lo;
        let mut half_width: f64 = 0.0;
        let n = 20000;
        for i in 0..=n {
            let xi = rear + (front - rear) * i as f64 / n as f64;
            if let Some(r) = self.radius_at(xi, level) {
                half_width = half_width.max((r * r - xi * xi).max(0.0).sqrt());
            }
        }
        (front - rear, 2.0 * half_width, half_width)
    }
}

/// Errors (length, width, depth) of the numerical melt isotherm against
/// Rosenthal for `cells_per_radius` cells across the pool's rear radius.
fn rosenthal_errors(cells_per_radius: f64) -> [f64; 3] {
    // Constant properties, no latent heat, no losses: the Rosenthal assumptions.
    let mut m: Material = TI64_PAPER;
    m.conductivity = [20.0, 0.0, 0.0];
    m.specific_heat = [500.0, 0.0, 0.0];
    m.density = 8000.0;
    let law = ThermalLaw::new(&m, false);
    let a = 20.0 / (8000.0 * 500.0);
    let (t0, level) = (300.0, 1800.0);
    let r_m = 100e-6;
    let power_abs = 2.0 * std::f64::consts::PI * 20.0 * (level - t0) * r_m;
    let speed = 2.0 * a / r_m; // Peclet v R_m / (2 a) = 1
    let exact = Rosenthal { power: power_abs, conductivity: 20.0, diffusivity: a, speed, t0 };
    let h = r_m / cells_per_radius;
    // Half domain y >= 0 (symmetry plane y = 0 is adiabatic), top z = lz adiabatic
    // (the half space's surface); the other faces carry the exact solution.
    let (ahead, behind, side, deep, travel) = (2.0 * r_m, 4.0 * r_m, 2.0 * r_m, 2.0 * r_m, 3.0 * r_m);
    let lx = ahead + behind + travel;
    let grid = Grid::covering([lx, side, deep], h);
    let lz = grid.extent()[2];
    let x_start = behind;
    // A Gaussian of radius 1.5 h: it shrinks to a point with the grid.
    let beam = Beam {
        radius: 1.5 * h,
        absorptivity: 1.0,
        wavelength: 1.07e-6,
        focus_height: lz,
        deposition: Deposition::FirstHit,
    };
    let at = |x_laser: f64, x: f64, y: f64, z: f64| exact.temperature(x - x_laser, y, lz - z).min(3.0 * level);
    let mut temperature = vec![0.0; grid.cells()];
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let [x, y, z] = grid.centre(i, j, k);
                temperature[grid.index(i, j, k)] = at(x_start, x, y, z);
            }
        }
    }
    let alpha = vec![1.0; grid.cells()];
    let dt = 0.9 * thermal_limit(&grid, &alpha, &law, t0, 3.0 * level, [true, true, false, true, true, false]);
    let setup = ThermalSetup { grid, temperature, alpha, law, beam, losses: no_losses(), boundaries: adiabatic() };
    let mut s = ThermalSolver::new(setup).expect("setup");
    let duration = travel / speed;
    let steps = (duration / dt).ceil() as usize;
    let dt = duration / steps as f64;
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    let (ex, ey, ez) = grid.extent().into();
    for n in 0..steps {
        // Exact values on the open faces at the end of this step.
        let xl = x_start + speed * (n + 1) as f64 * dt;
        let xmin: Vec<f64> = (0..ny * nz)
            .map(|c| at(xl, 0.0, grid.centre(0, c % ny, c / ny)[1], grid.centre(0, 0, c / ny)[2]))
            .collect();
        let xmax: Vec<f64> =
            (0..ny * nz).map(|c| at(xl, ex, grid.centre(0, c % ny, 0)[1], grid.centre(0, 0, c / ny)[2])).collect();
        let ymax: Vec<f64> =
            (0..nx * nz).map(|c| at(xl, grid.centre(c % nx, 0, 0)[0], ey, grid.centre(0, 0, c / nx)[2])).collect();
        let zmin: Vec<f64> =
            (0..nx * ny).map(|c| at(xl, grid.centre(c % nx, 0, 0)[0], grid.centre(0, c / nx, 0)[1], 0.0)).collect();
        let _ = ez;
        s.set_boundary(BoxFace::XMin, Boundary::FixedField(xmin));
        s.set_boundary(BoxFace::XMax, Boundary::FixedField(xmax));
        s.set_boundary(BoxFace::YMax, Boundary::FixedField(ymax));
        s.set_boundary(BoxFace::ZMin, Boundary::FixedField(zmin));
        let xm = x_start + speed * (n as f64 + 0.5) * dt;
        let b = BeamState { position: [xm, 0.0], power: power_abs / 1.0, direction: [1.0, 0.0], speed };
        s.step(dt, &b).expect("stable");
    }
    let ext = isotherm_extents(&grid, s.temperature(), s.alpha(), level).expect("a melt pool");
    let length = ext.size()[0];
    let width = 2.0 * ext.max[1];
    let depth = lz - ext.min[2];
    let (l0, w0, d0) = exact.pool(level);
    let errs = [(length - l0) / l0, (width - w0) / w0, (depth - d0) / d0];
    println!(
        "Rosenthal {cells_per_radius} cells/R_m (h = {h:.3e} m, {} cells, {steps} steps): length {length:.4e} (exact {l0:.4e}), width {width:.4e} ({w0:.4e}), depth {depth:.4e} ({d0:.4e}); relative errors {errs:.4?}",
        grid.cells()
    );
    errs
}

/// Rosenthal's moving point source: melt-isotherm length, width and depth
/// within 5 % on the finest grid, the error falling with h at a fitted order.
/// The beam is a Gaussian of radius R_m / 6 deposited on the surface cells
/// (first hit); the run starts from the exact field and the open box faces
/// hold the exact solution, so what is measured is the discretisation error.
#[test]
fn rosenthal_melt_isotherm_converges() {
    let resolutions = [6.0, 9.0, 13.5];
    let errors: Vec<[f64; 3]> = resolutions.iter().map(|&n| rosenthal_errors(n)).collect();
    let names = ["length", "width", "depth"];
    for m in 0..3 {
        let e: Vec<f64> = errors.iter().map(|e| e[m].abs()).collect();
        // Least-squares slope of ln|e| against ln h.
        let xs: Vec<f64> = resolutions.iter().map(|n| (1.0 / n).ln()).collect();
        let ys: Vec<f64> = e.iter().map(|v| v.max(1e-12).ln()).collect();
        let (mx, my) = (xs.iter().sum::<f64>() / 3.0, ys.iter().sum::<f64>() / 3.0);
        let order = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum::<f64>()
            / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
        println!("Rosenthal {}: |errors| {:?}, fitted order {order:.2}", names[m], e);
        assert!(e[2] < 0.05, "{} error on the finest grid {:.3} >= 5 %", names[m], e[2]);
        assert!(e[2] < e[0], "{} error does not fall with the grid: {e:?}", names[m]);
        assert!(order > 0.5, "{} fitted order {order:.2} too low", names[m]);
    }
}

/// Neumann's two-phase Stefan problem (Carslaw and Jaeger, section 11.2),
/// equal solid and liquid properties: front s = 2 lambda sqrt(a t).
fn neumann_lambda(stefan_l: f64, ratio_subcool: f64) -> f64 {
    // exp(-l^2)/erf(l) - r exp(-l^2)/erfc(l) = l sqrt(pi) / St
    let f = |l: f64| {
        (-l * l).exp() / libm::erf(l)
            - ratio_subcool * (-l * l).exp() / libm::erfc(l)
            - l * std::f64::consts::PI.sqrt() / stefan_l
    };
    let (mut lo, mut hi) = (1e-6, 3.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// 1-D melting from a wall held above the melting point: the melted
/// thickness (integral of the liquid fraction) within 2 % of Neumann's
/// front. The erf mushy range is T_l - T_s = 10 K around T_m = 1900 K (1 %
/// of the 1000 K superheat); the sharp solution is the limit as it shrinks.
/// Neumann's set-up: a 400 um column of 1 um cells of Ti-6Al-4V (paper
/// values, freezing range narrowed to 1895-1905 K) at 1000 K, its bottom
/// held at 2900 K. Returns the solver, the law, lambda, the diffusivity and
/// the explicit thermal limit.
struct Stefan {
    solver: ThermalSolver,
    law: ThermalLaw,
    lambda: f64,
    diffusivity: f64,
    limit: f64,
    h: f64,
    t_i: f64,
}

fn stefan_column() -> Stefan {
    let mut m: Material = TI64_PAPER;
    m.solidus = 1895.0;
    m.liquidus = 1905.0;
    let law = ThermalLaw::new(&m, true);
    let (t_i, t_m, t_w) = (1000.0, 1900.0, 2900.0);
    let c = m.specific_heat[0];
    let diffusivity = m.conductivity[0] / (m.density * c);
    let lambda = neumann_lambda(c * (t_w - t_m) / m.latent_heat, (t_m - t_i) / (t_w - t_m));
    let h = 1.0e-6;
    let grid = Grid { nx: 1, ny: 1, nz: 400, cell_size: h };
    let alpha = vec![1.0; grid.cells()];
    let mut boundaries = adiabatic();
    boundaries[BoxFace::ZMin as usize] = Boundary::Fixed(t_w);
    let limit = thermal_limit(&grid, &alpha, &law, t_i, t_w, [false, false, false, false, true, false]);
    let setup = ThermalSetup {
        grid,
        temperature: vec![t_i; grid.cells()],
        alpha,
        law,
        beam: Beam {
            radius: 1e-5,
            absorptivity: 0.0,
            wavelength: 1.07e-6,
            focus_height: 0.0,
            deposition: Deposition::FirstHit,
        },
        losses: no_losses(),
        boundaries,
    };
    Stefan { solver: ThermalSolver::new(setup).expect("setup"), law, lambda, diffusivity, limit, h, t_i }
}

#[test]
fn stefan_front_matches_neumann() {
    let Stefan { solver: mut s, law, lambda, diffusivity: a, limit, h, t_i } = stefan_column();
    let grid = *s.grid();
    let dt = 0.5 * limit;
    let off = BeamState { position: [0.0, 0.0], power: 0.0, direction: [1.0, 0.0], speed: 0.0 };
    let t_end = 6.0e-4;
    let checks = [t_end / 4.0, t_end / 2.0, t_end];
    let mut worst: f64 = 0.0;
    for &t_check in &checks {
        while s.time() + 0.5 * dt < t_check {
            s.step(dt, &off).expect("stable");
        }
        let melted: f64 = s.temperature().iter().map(|&t| law.liquid_fraction(t)).sum::<f64>() * h;
        let exact = 2.0 * lambda * (a * s.time()).sqrt();
        let err = (melted - exact) / exact;
        worst = worst.max(err.abs());
        println!(
            "Stefan t = {:.3e} s: melted {melted:.4e} m, Neumann {exact:.4e} m (lambda {lambda:.5}), error {:.3} %",
            s.time(),
            err * 100.0
        );
        assert!(err.abs() < 0.02, "front error {:.2} % at t = {:e}", err * 100.0, s.time());
    }
    // The far end stays near the initial temperature: the domain is effectively semi-infinite.
    assert!(s.temperature()[grid.nz - 1] - t_i < 1.0);
    println!("Stefan worst error {:.3} %", worst * 100.0);
}

/// The backward-Euler option: the same energy invariant at 20 times the
/// explicit limit, and Neumann's front within 2 % at 10 times it.
#[test]
fn implicit_step_conserves_energy_and_matches_neumann() {
    use slmsim::native::thermal::ImplicitSettings;
    let settings = ImplicitSettings::default();
    // Energy balance, every term on.
    let material = TI64_LITERATURE;
    let (mut s, path, limit) = melting_bed(&material, Deposition::FirstHit, 30, 16, 60e-6, 150.0);
    let dt = 20.0 * limit;
    let steps = (path.end_time() / dt).ceil() as usize + 5;
    let (mut newton, mut cg) = (0, 0);
    for _ in 0..steps {
        let beam = path.beam_at(s.time() + 0.5 * dt);
        let (_, st) = s.step_implicit(dt, &beam, &settings).expect("converges");
        newton += st.newton_iterations;
        cg += st.cg_iterations;
    }
    let err = s.balance_error();
    println!("implicit energy: {steps} steps at dt {dt:.3e} s, {newton} Newton / {cg} CG iterations, relative balance error {err:.2e}");
    assert!(s.peak_temperature().iter().cloned().fold(0.0, f64::max) > material.liquidus);
    assert!(err < 1e-8, "implicit energy balance error {err:e}");

    // Stefan problem at 10 x the explicit limit.
    let Stefan { solver: mut s, law, lambda, diffusivity: a, limit, h, .. } = stefan_column();
    let dt = 10.0 * limit;
    let off = BeamState { position: [0.0, 0.0], power: 0.0, direction: [1.0, 0.0], speed: 0.0 };
    while s.time() + 0.5 * dt < 6.0e-4 {
        s.step_implicit(dt, &off, &settings).expect("converges");
    }
    let melted: f64 = s.temperature().iter().map(|&t| law.liquid_fraction(t)).sum::<f64>() * h;
    let exact = 2.0 * lambda * (a * s.time()).sqrt();
    let err = (melted - exact) / exact;
    println!(
        "implicit Stefan at dt {dt:.3e} s: melted {melted:.4e} m, Neumann {exact:.4e} m, error {:.3} %",
        err * 100.0
    );
    assert!(err.abs() < 0.02);
    assert!(s.balance_error() < 1e-8, "Stefan energy error {:e}", s.balance_error());
}
