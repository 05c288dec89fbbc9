//! Native conduction melt stage: Eq. 10 of Wang et al. (2018) without the
//! flow terms, on the uniform grid, explicit in time, conservative in
//! enthalpy (see [`crate::material::thermal`]):
//!
//! `H(T^{n+1}) = H(T^n) + dt [ div(k grad T^n) + |grad alpha| S_l
//!     - |grad alpha| (eps sigma_sb (T^4 - T_ref^4) + h_c (T - T_ref)) ]`
//!
//! Face conductivities are harmonic means of the cell values (Eq. 7 mixture
//! k per cell), so metal/gas faces conduct in series. Radiation and
//! convection are linearised about T^n and taken at T^{n+1}
//! (semi-implicit, docs/physics.md#semi-implicit-surface-losses), and so is the optional
//! evaporative loss `|grad alpha| q_e(T)` ([`crate::material::vapour`]). Every term is a face flux or a
//! cell source whose energy is booked, so the ledger closes to round-off.
//!
//! The explicit step is stable for `dt < min(H'(T) h^2 / (6 k))`; see
//! [`super::stability`]. No I/O happens here.
//!
//! [`Energy`] is the operator; it advances a [`State`] and keeps none of
//! its own. Its parts, one file each: the explicit conduction step with the
//! surface losses (here: one pass per z-plane, the losses fused into the
//! cell update they linearise), the laser source (`deposit`), the implicit
//! step (`implicit`), the enthalpy advection with the flow's fluxes
//! (`advection`) and the evaporated metal's sink (`evaporation`).

mod advection;
mod deposit;
mod evaporation;
mod implicit;

pub use advection::AdvectionFluxes;

pub use implicit::{ImplicitSettings, ImplicitStats};

use super::interface::{first_metal_from_top, surface_density, ColumnSurfaces};
use super::laser::Beam;
use super::optics::Absorption;
pub use super::state::Ledger;
use super::state::State;
use crate::material::thermal::ThermalLaw;
use crate::material::vapour::Vapour;
use crate::mesh::{BoxFace, Grid};
use crate::scene::scan::BeamState;
use rayon::prelude::*;

/// Stefan-Boltzmann constant, W/(m2 K4).
pub const STEFAN_BOLTZMANN: f64 = 5.670_374_419e-8;

/// A thermal condition on one box face.
#[derive(Debug, Clone, PartialEq)]
pub enum Boundary {
    /// Zero normal gradient.
    Adiabatic,
    /// Temperature held at the face, K.
    Fixed(f64),
    /// Temperature held per face cell, K; ordered by the two in-face
    /// indices, first fastest (x-faces: j + ny k; y-faces: i + nx k; z-faces: i + nx j).
    FixedField(Vec<f64>),
}

impl Boundary {
    #[inline]
    fn value(&self, n: usize) -> Option<f64> {
        match self {
            Boundary::Adiabatic => None,
            Boundary::Fixed(t) => Some(*t),
            Boundary::FixedField(v) => Some(v[n]),
        }
    }
}

/// Surface losses (radiation and convection) on |grad alpha|.
#[derive(Debug, Clone, Copy)]
pub struct SurfaceLosses {
    /// eps (0 switches radiation off).
    pub emissivity: f64,
    /// h_c, W/(m2 K) (0 switches convection off).
    pub convection_coefficient: f64,
    /// T_ref, K.
    pub ambient_temperature: f64,
    /// Evaporative heat loss `q_e(T)` on |grad alpha| ([`Vapour`]; None
    /// switches it off), linearised about T^n like radiation.
    pub evaporation: Option<Vapour>,
}

/// The constants of the linearised radiation and convection losses.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LossConstants {
    /// eps sigma_SB, W/(m2 K4).
    pub eps_sigma: f64,
    /// h_c, W/(m2 K).
    pub hc: f64,
    /// T_ref, K.
    pub t_ref: f64,
    /// T_ref^4, K^4.
    pub t_ref4: f64,
}

impl SurfaceLosses {
    /// The radiation and convection constants, once per step.
    pub(crate) fn constants(&self) -> LossConstants {
        let t_ref = self.ambient_temperature;
        LossConstants {
            eps_sigma: self.emissivity * STEFAN_BOLTZMANN,
            hc: self.convection_coefficient,
            t_ref,
            t_ref4: t_ref.powi(4),
        }
    }
}

/// Everything the thermal solver needs.
#[derive(Debug, Clone)]
pub struct ThermalSetup {
    pub grid: Grid,
    /// Metal fraction per cell (fixed: no flow in this stage).
    pub alpha: Vec<f64>,
    /// Initial temperature per cell, K.
    pub temperature: Vec<f64>,
    pub law: ThermalLaw,
    pub beam: Beam,
    pub losses: SurfaceLosses,
    /// Indexed by [`BoxFace`]: x-min, x-max, y-min, y-max, z-min, z-max.
    pub boundaries: [Boundary; 6],
}

/// Why a step failed.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum ThermalError {
    #[error(
        "thermal step {step} at t = {time_s:e} s is unstable at cell ({i}, {j}, {k}) (T was {temperature_k:.1} K): \
         the time step exceeds the stability limit; lower time.dt or use dt = \"auto\""
    )]
    Unstable { step: u64, time_s: f64, i: usize, j: usize, k: usize, temperature_k: f64 },
    #[error(
        "implicit thermal step {step} at t = {time_s:e} s did not converge in {iterations} Newton iterations; \
         lower time.dt"
    )]
    NotConverged { step: u64, time_s: f64, iterations: usize },
    #[error("setup: {0}")]
    Setup(String),
}

/// The energy equation's operator: the laser, conduction, the surface
/// losses, evaporation and the enthalpy advection, applied to a [`State`].
/// It holds the scene's settings, work buffers and what it derives from
/// the state's metal fraction (|grad alpha|, the beam's columns, the face
/// conductances), derived again whenever the state's alpha generation
/// changes ([`State::alpha_mut`]); nothing in it needs saving.
pub struct Energy {
    grid: Grid,
    law: ThermalLaw,
    beam: Beam,
    losses: SurfaceLosses,
    boundaries: [Boundary; 6],
    /// The alpha generation the interface geometry below was derived from.
    interface_of: u64,
    surface: Vec<f64>,
    columns: ColumnSurfaces,
    first_hit: Vec<Option<usize>>,
    next: Vec<f64>,
    conductivity: Vec<f64>,
    /// Harmonic-mean conductance of the +x, +y, +z face of each cell,
    /// W/(m K); 0 on the box faces.
    face_k: [Vec<f64>; 3],
    /// 1 / H' per cell when C and alpha are constant (the closed-form update).
    inverse_capacity: Option<Vec<f64>>,
    source: Vec<f64>,
    touched: Vec<usize>,
    constant_k: bool,
    advection: advection::AdvectionWork,
    /// How the laser is absorbed.
    absorption: Absorption,
    /// Power per cell of the last trace, W (Fresnel absorption only).
    traced: Vec<f64>,
}

/// The conduction solver: the energy equation alone on its own state (the
/// conduction-only melt stage, the surface stage's consolidation and the
/// verification cases).
pub struct ThermalSolver {
    /// The fields.
    pub state: State,
    /// The operator.
    pub energy: Energy,
}

#[inline]
fn harmonic(a: f64, b: f64) -> f64 {
    // Symmetric in (a, b) bit for bit, so a face flux is the exact negative
    // seen from the other side.
    let p = a * b;
    let s = a + b;
    2.0 * p / s
}

impl ThermalSolver {
    /// The state of `setup` at rest and its operator; the ledger's
    /// reference is the enthalpy stored now.
    pub fn new(setup: ThermalSetup) -> Result<ThermalSolver, ThermalError> {
        let ThermalSetup { grid, alpha, temperature, law, beam, losses, boundaries } = setup;
        let mut state = State::new(grid, alpha, temperature).map_err(|e| ThermalError::Setup(e.to_string()))?;
        let energy = Energy::new(&state, law, beam, losses, boundaries)?;
        state.initial_enthalpy_j = energy.stored_enthalpy_j(&state);
        Ok(ThermalSolver { state, energy })
    }

    /// Advance by `dt` s with the beam in state `beam` (mid-step).
    pub fn step(&mut self, dt: f64, beam: &BeamState) -> Result<Ledger, ThermalError> {
        self.energy.step(&mut self.state, dt, beam)
    }

    /// Advance by `dt` s with the backward-Euler step.
    pub fn step_implicit(
        &mut self,
        dt: f64,
        beam: &BeamState,
        settings: &ImplicitSettings,
    ) -> Result<(Ledger, ImplicitStats), ThermalError> {
        self.energy.step_implicit(&mut self.state, dt, beam, settings)
    }

    pub fn grid(&self) -> &Grid {
        self.state.grid()
    }
    pub fn temperature(&self) -> &[f64] {
        &self.state.temperature
    }
    pub fn peak_temperature(&self) -> &[f64] {
        &self.state.peak
    }
    pub fn alpha(&self) -> &[f64] {
        self.state.alpha()
    }
    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.state.time()
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.state.steps()
    }
    pub fn law(&self) -> &ThermalLaw {
        self.energy.law()
    }
    /// [`Energy::surface`].
    pub fn surface(&self) -> &[f64] {
        self.energy.surface()
    }
    /// How the laser is absorbed (constant absorptivity by default).
    pub fn set_absorption(&mut self, absorption: Absorption) {
        self.energy.set_absorption(absorption);
    }
    /// Replace a boundary condition (e.g. analytic values for a verification run).
    pub fn set_boundary(&mut self, face: BoxFace, b: Boundary) {
        self.energy.set_boundary(face, b);
    }
    /// [`Energy::latent_enthalpy_j`].
    pub fn latent_enthalpy_j(&self) -> f64 {
        self.energy.latent_enthalpy_j(&self.state)
    }
    /// [`Energy::melt_fraction`].
    pub fn melt_fraction(&self) -> Vec<f64> {
        self.energy.melt_fraction(&self.state)
    }
    /// [`Energy::balance_error`].
    pub fn balance_error(&self) -> f64 {
        self.energy.balance_error(&self.state)
    }
}

impl Energy {
    /// The operator for `state`'s grid, its interface geometry derived from
    /// the state's metal fraction.
    pub fn new(
        state: &State,
        law: ThermalLaw,
        beam: Beam,
        losses: SurfaceLosses,
        boundaries: [Boundary; 6],
    ) -> Result<Energy, ThermalError> {
        let grid = *state.grid();
        let n = grid.cells();
        let face_sizes =
            [grid.ny * grid.nz, grid.ny * grid.nz, grid.nx * grid.nz, grid.nx * grid.nz, grid.plane(), grid.plane()];
        for (f, b) in boundaries.iter().enumerate() {
            if let Boundary::FixedField(v) = b {
                if v.len() != face_sizes[f] {
                    return Err(ThermalError::Setup(format!(
                        "boundary {f} has {} values, needs {}",
                        v.len(),
                        face_sizes[f]
                    )));
                }
            }
        }
        let (alpha, temperature) = (state.alpha(), &state.temperature);
        let surface = surface_density(&grid, alpha);
        let columns = ColumnSurfaces::new(&grid, &surface);
        let first_hit = first_metal_from_top(&grid, alpha);
        let constant_k = law.constant_conductivity();
        let conductivity: Vec<f64> =
            alpha.iter().zip(temperature).map(|(&a, &t)| law.cell_conductivity(a, t)).collect();
        let mut e = Energy {
            grid,
            law,
            beam,
            losses,
            boundaries,
            interface_of: state.alpha_generation(),
            next: vec![0.0; n],
            source: vec![0.0; n],
            touched: Vec::new(),
            surface,
            columns,
            first_hit,
            conductivity,
            face_k: [vec![0.0; n], vec![0.0; n], vec![0.0; n]],
            inverse_capacity: None,
            constant_k,
            advection: advection::AdvectionWork::default(),
            absorption: Absorption::Constant,
            traced: Vec::new(),
        };
        e.update_face_conductances();
        if law.constant_capacity() {
            e.inverse_capacity = Some(
                alpha
                    .iter()
                    .map(|&a| 1.0 / (a * law.metal_density * law.specific_heat[0] + (1.0 - a) * law.gas_capacity))
                    .collect(),
            );
        }
        Ok(e)
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }
    pub fn law(&self) -> &ThermalLaw {
        &self.law
    }
    /// |grad alpha| per cell, 1/m, of the metal fraction the last step
    /// started from (evaporation changes alpha at the end of a step; the
    /// next step derives its interface anew).
    pub fn surface(&self) -> &[f64] {
        &self.surface
    }

    /// Whether evaporation is on, so the metal fraction changes
    /// ([`evaporation`]).
    pub fn evaporates(&self) -> bool {
        self.losses.evaporation.is_some()
    }

    /// How the laser is absorbed (constant absorptivity by default).
    pub fn set_absorption(&mut self, absorption: Absorption) {
        self.traced = match absorption {
            Absorption::Constant => Vec::new(),
            Absorption::Fresnel { .. } => vec![0.0; self.grid.cells()],
        };
        self.absorption = absorption;
    }

    /// Replace a boundary condition (e.g. analytic values for a verification run).
    pub fn set_boundary(&mut self, face: BoxFace, b: Boundary) {
        self.boundaries[face.index()] = b;
    }

    /// Take the metal out of `cells` (whole-grid indices) of `s`, leaving
    /// gas at the same temperature, and book the enthalpy it held as
    /// [`Ledger::debris_j`]. Returns the metal volume removed, cell volumes.
    pub fn remove_metal(&mut self, s: &mut State, cells: &[usize]) -> f64 {
        let v = self.grid.cell_volume();
        let law = self.law;
        let mut volume = 0.0;
        let mut enthalpy = 0.0;
        let temperature: Vec<f64> = cells.iter().map(|&c| s.temperature[c]).collect();
        let alpha = s.alpha_mut();
        for (&c, &t) in cells.iter().zip(&temperature) {
            let a = alpha[c];
            volume += a;
            enthalpy += (law.enthalpy(a, t) - law.enthalpy(0.0, t)) * v;
            alpha[c] = 0.0;
        }
        s.ledger.debris_j += enthalpy;
        self.refresh_interface(s);
        volume
    }

    /// Total stored enthalpy (sensible + latent) of `s`, J.
    pub fn stored_enthalpy_j(&self, s: &State) -> f64 {
        let v = self.grid.cell_volume();
        let law = self.law;
        crate::native::reduce::sum_zip(s.alpha(), &s.temperature, |a, t| law.enthalpy(a, t)) * v
    }

    /// Latent part of the stored enthalpy, J.
    pub fn latent_enthalpy_j(&self, s: &State) -> f64 {
        let v = self.grid.cell_volume();
        let law = self.law;
        crate::native::reduce::sum_zip(s.alpha(), &s.temperature, |a, t| law.latent_enthalpy(a, t)) * v
    }

    /// Melt fraction alpha_m = alpha f_l(T) per cell (Eq. 18).
    pub fn melt_fraction(&self, s: &State) -> Vec<f64> {
        s.alpha().iter().zip(&s.temperature).map(|(&a, &t)| a * self.law.liquid_fraction(t)).collect()
    }

    /// Relative energy-balance error |E - E0 - net_in| / max(absorbed, |net_in|, tiny).
    pub fn balance_error(&self, s: &State) -> f64 {
        self.balance_error_at(s, self.stored_enthalpy_j(s))
    }

    /// [`Self::balance_error`] for an already computed [`Self::stored_enthalpy_j`].
    pub fn balance_error_at(&self, s: &State, stored_enthalpy_j: f64) -> f64 {
        let stored = stored_enthalpy_j - s.initial_enthalpy_j;
        let net = s.ledger.net_in_j();
        let scale = s.ledger.absorbed_j.abs().max(net.abs()).max(s.ledger.boundary_in_j.abs()).max(1e-300);
        (stored - net).abs() / scale
    }

    /// Derive the interface geometry again when the state's metal fraction
    /// is not the one it was derived from (evaporation, a resume).
    pub fn refresh_if_stale(&mut self, s: &State) {
        if self.interface_of != s.alpha_generation() {
            self.refresh_interface(s);
        }
    }

    fn update_conductivity(&mut self, s: &State) {
        let law = self.law;
        self.conductivity
            .par_iter_mut()
            .zip(s.alpha().par_iter().zip(s.temperature.par_iter()))
            .for_each(|(k, (&a, &t))| *k = law.cell_conductivity(a, t));
        self.update_face_conductances();
    }

    /// Face conductances from the cell conductivities, one z-plane per task.
    fn update_face_conductances(&mut self) {
        let g = self.grid;
        let (nx, ny, nz, plane) = (g.nx, g.ny, g.nz, g.plane());
        let k = &self.conductivity;
        let [fx, fy, fz] = &mut self.face_k;
        fx.par_chunks_mut(plane).zip(fy.par_chunks_mut(plane)).zip(fz.par_chunks_mut(plane)).enumerate().for_each(
            |(kz, ((px, py), pz))| {
                let base = kz * plane;
                for j in 0..ny {
                    let r = j * nx;
                    let kc = &k[base + r..base + r + nx];
                    for i in 0..nx - 1 {
                        px[r + i] = harmonic(kc[i], kc[i + 1]);
                    }
                    px[r + nx - 1] = 0.0;
                    if j + 1 < ny {
                        let kn = &k[base + r + nx..base + r + 2 * nx];
                        for i in 0..nx {
                            py[r + i] = harmonic(kc[i], kn[i]);
                        }
                    } else {
                        py[r..r + nx].iter_mut().for_each(|v| *v = 0.0);
                    }
                    if kz + 1 < nz {
                        let kn = &k[base + plane + r..base + plane + r + nx];
                        for i in 0..nx {
                            pz[r + i] = harmonic(kc[i], kn[i]);
                        }
                    } else {
                        pz[r..r + nx].iter_mut().for_each(|v| *v = 0.0);
                    }
                }
            },
        );
    }

    /// Advance `s` by `dt` s with the beam in state `beam` (taken at
    /// mid-step by the caller).
    pub fn step(&mut self, s: &mut State, dt: f64, beam: &BeamState) -> Result<Ledger, ThermalError> {
        self.refresh_if_stale(s);
        let (absorbed_w, escaped_w) = self.deposit(s, beam)?;
        if !self.constant_k {
            self.update_conductivity(s);
        }
        let g = self.grid;
        let plane = g.plane();
        let mut next = std::mem::take(&mut self.next);
        let mut peak = std::mem::take(&mut s.peak);
        let planes: Vec<Result<Ledger, (usize, usize, usize, f64)>> = next
            .par_chunks_mut(plane)
            .zip(peak.par_chunks_mut(plane))
            .enumerate()
            .map(|(k, (out, pk))| self.plane_update_dispatch(s, k, dt, out, pk))
            .collect();
        // The planes' ledgers added in plane order: the same sum for any
        // thread count (the first unstable plane is the one reported).
        let outcome = planes.into_iter().try_fold(Ledger::default(), |a, b| b.map(|b| a.add(b)));
        self.next = next;
        s.peak = peak;
        match outcome {
            Ok(mut l) => {
                std::mem::swap(&mut s.temperature, &mut self.next);
                l.absorbed_j = absorbed_w * dt;
                l.escaped_j = escaped_w * dt;
                // `next` holds the temperatures the step started from.
                let t_old = std::mem::take(&mut self.next);
                l = l.add(self.remove_evaporated(s, dt, &t_old));
                self.next = t_old;
                s.ledger = s.ledger.add(l);
                s.clock = s.clock.after(dt);
                Ok(l)
            }
            Err((i, j, k, t)) => Err(ThermalError::Unstable {
                step: s.clock.steps() + 1,
                time_s: s.clock.time() + dt,
                i,
                j,
                k,
                temperature_k: t,
            }),
        }
    }

    /// `row_i = sum_f k_f (x_nb - x_c)` over the interior faces of row `j` of
    /// plane `k`, W/m: the conduction stencil both time schemes use. A face's
    /// flux is the exact negative seen from the other side.
    #[inline(always)]
    fn face_sum_row(&self, x: &[f64], j: usize, k: usize, row: &mut [f64]) {
        let g = &self.grid;
        let (nx, ny, nz, plane) = (g.nx, g.ny, g.nz, g.plane());
        let base = g.index(0, j, k);
        let xc = &x[base..base + nx];
        let [fx, fy, fz] = &self.face_k;
        let fxr = &fx[base..base + nx];
        row[0] = 0.0;
        for i in 0..nx - 1 {
            row[i + 1] = fxr[i] * (xc[i] - xc[i + 1]);
        }
        for i in 0..nx - 1 {
            row[i] += fxr[i] * (xc[i + 1] - xc[i]);
        }
        let mut add = |faces: &[f64], nb: usize| {
            let xn = &x[nb..nb + nx];
            for i in 0..nx {
                row[i] += faces[i] * (xn[i] - xc[i]);
            }
        };
        if j > 0 {
            add(&fy[base - nx..base], base - nx);
        }
        if j + 1 < ny {
            add(&fy[base..base + nx], base + nx);
        }
        if k > 0 {
            add(&fz[base - plane..base - plane + nx], base - plane);
        }
        if k + 1 < nz {
            add(&fz[base..base + nx], base + plane);
        }
    }

    /// Runs [`Self::plane_update`] compiled for AVX2 + FMA where the CPU has
    /// them (detected at run time; the arithmetic is the same, Rust does not
    /// contract into FMA, so results are bit-identical either way).
    fn plane_update_dispatch(
        &self,
        s: &State,
        k: usize,
        dt: f64,
        out: &mut [f64],
        peak: &mut [f64],
    ) -> Result<Ledger, (usize, usize, usize, f64)> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                // SAFETY: the features the function is compiled for were just detected.
                return unsafe { self.plane_update_avx2(s, k, dt, out, peak) };
            }
        }
        self.plane_update(s, k, dt, out, peak)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn plane_update_avx2(
        &self,
        s: &State,
        k: usize,
        dt: f64,
        out: &mut [f64],
        peak: &mut [f64],
    ) -> Result<Ledger, (usize, usize, usize, f64)> {
        self.plane_update(s, k, dt, out, peak)
    }

    /// New temperatures of plane `k` into `out`; returns the energy booked.
    #[inline(always)]
    fn plane_update(
        &self,
        s: &State,
        k: usize,
        dt: f64,
        out: &mut [f64],
        peak: &mut [f64],
    ) -> Result<Ledger, (usize, usize, usize, f64)> {
        let g = &self.grid;
        let (nx, ny, nz) = (g.nx, g.ny, g.nz);
        let h = g.cell_size;
        let inv_h2 = 1.0 / (h * h);
        let v = g.cell_volume();
        let t = &s.temperature;
        let kk = &self.conductivity;
        let law = &self.law;
        let LossConstants { eps_sigma, hc, t_ref, t_ref4 } = self.losses.constants();
        let mut div = vec![0.0; nx];
        let mut deltas = vec![0.0; nx];
        let mut betas = vec![0.0; nx];
        let mut slow = vec![false; nx];
        // Evaporation q_e(T^n) and dq_e/dT per cell of the row (zero where
        // off or off the surface).
        let mut evap_q = vec![0.0; nx];
        let mut evap_slope = vec![0.0; nx];
        let evaporation = self.losses.evaporation;
        let lossy = eps_sigma > 0.0 || hc > 0.0 || evaporation.is_some();
        let mut ledger = Ledger::default();
        for j in 0..ny {
            let base = g.index(0, j, k);
            let tc = &t[base..base + nx];
            let kc = &kk[base..base + nx];
            self.face_sum_row(t, j, k, &mut div);
            // Fixed-temperature box faces: flux k_c (T_b - T_c) / (h / 2).
            let mut boundary_in = 0.0;
            let mut face = |d: &mut f64, f: BoxFace, n: usize, kcell: f64, tcell: f64| {
                if let Some(tb) = self.boundaries[f as usize].value(n) {
                    let q = 2.0 * kcell * (tb - tcell);
                    *d += q;
                    boundary_in += q;
                }
            };
            face(&mut div[0], BoxFace::XMin, j + ny * k, kc[0], tc[0]);
            face(&mut div[nx - 1], BoxFace::XMax, j + ny * k, kc[nx - 1], tc[nx - 1]);
            for i in 0..nx {
                if j == 0 {
                    face(&mut div[i], BoxFace::YMin, i + nx * k, kc[i], tc[i]);
                }
                if j + 1 == ny {
                    face(&mut div[i], BoxFace::YMax, i + nx * k, kc[i], tc[i]);
                }
                if k == 0 {
                    face(&mut div[i], BoxFace::ZMin, i + nx * j, kc[i], tc[i]);
                }
                if k + 1 == nz {
                    face(&mut div[i], BoxFace::ZMax, i + nx * j, kc[i], tc[i]);
                }
            }
            ledger.boundary_in_j += boundary_in * inv_h2 * v * dt;
            // Cell updates: a branch-free pass that vectorises, then the
            // general solver for the cells it could not take.
            let row = &mut out[j * nx..(j + 1) * nx];
            let prow = &mut peak[j * nx..(j + 1) * nx];
            let arow = &s.alpha()[base..base + nx];
            let srow = &self.surface[base..base + nx];
            let qrow = &self.source[base..base + nx];
            let icap = self.inverse_capacity.as_ref().map(|v| &v[base..base + nx]);
            if let Some(vap) = &evaporation {
                for i in 0..nx {
                    (evap_q[i], evap_slope[i]) =
                        if srow[i] > 0.0 { vap.heat_flux_and_slope(tc[i]) } else { (0.0, 0.0) };
                }
            }
            for i in 0..nx {
                let to = tc[i];
                let a_surf = srow[i];
                let to3 = to * to * to;
                let loss = a_surf * (eps_sigma * (to3 * to - t_ref4) + hc * (to - t_ref) + evap_q[i]);
                let delta = dt * (div[i] * inv_h2 + qrow[i] - loss);
                let beta = dt * a_surf * (4.0 * eps_sigma * to3 + hc + evap_slope[i]);
                let (tn, ok) = match icap {
                    Some(ic) => {
                        let tn = to + delta * ic[i];
                        (tn, (beta == 0.0) & law.same_phase_side(to, tn) & (tn > 0.0))
                    }
                    None => law.fast_update(arow[i], to, delta, beta),
                };
                row[i] = tn;
                slow[i] = !ok;
                deltas[i] = delta;
                betas[i] = beta;
            }
            for i in 0..nx {
                if slow[i] {
                    row[i] = match law.solve(arow[i], tc[i], deltas[i], betas[i]) {
                        Some(tn) => tn,
                        None => return Err((i, j, k, tc[i])),
                    };
                }
            }
            if lossy {
                for i in 0..nx {
                    let a_surf = srow[i];
                    if a_surf > 0.0 {
                        let (to, tn) = (tc[i], row[i]);
                        let to3 = to * to * to;
                        ledger.radiated_j += dt * v * a_surf * eps_sigma * (4.0 * to3 * tn - 3.0 * to3 * to - t_ref4);
                        ledger.convected_j += dt * v * a_surf * hc * (tn - t_ref);
                        ledger.evaporated_j += dt * v * a_surf * (evap_q[i] + evap_slope[i] * (tn - to));
                    }
                }
            }
            for i in 0..nx {
                prow[i] = prow[i].max(row[i]);
            }
        }
        Ok(ledger)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::TI64_LITERATURE;
    use crate::scene::schema::Deposition;

    fn setup(grid: Grid, alpha: Vec<f64>) -> ThermalSetup {
        let m = TI64_LITERATURE;
        ThermalSetup {
            grid,
            temperature: vec![400.0; grid.cells()],
            alpha,
            law: ThermalLaw::new(&m, true),
            beam: Beam {
                radius: 8e-6,
                absorptivity: 0.5,
                wavelength: 1.07e-6,
                focus_height: 18e-6,
                deposition: Deposition::FirstHit,
            },
            losses: SurfaceLosses {
                emissivity: m.emissivity,
                convection_coefficient: m.convection_coefficient,
                ambient_temperature: m.ambient_temperature,
                evaporation: None,
            },
            boundaries: std::array::from_fn(|_| Boundary::Adiabatic),
        }
    }

    /// The operator derives its interface geometry (the beam's first metal
    /// cells, |grad alpha|, the face conductances) from the state's metal
    /// fraction. After the state's alpha is changed from outside, the next
    /// step must give the bits an operator built fresh on the changed state
    /// gives, and not those of the old geometry.
    #[test]
    fn a_changed_metal_fraction_is_stepped_as_a_fresh_operator_steps_it() {
        let grid = Grid { nx: 8, ny: 6, nz: 8, cell_size: 4e-6 };
        let mut alpha = vec![0.0; grid.cells()];
        for (c, a) in alpha.iter_mut().enumerate() {
            let k = c / grid.plane();
            *a = if k < 4 {
                1.0
            } else if k == 4 {
                0.5
            } else {
                0.0
            };
        }
        let beam = BeamState { position: [16e-6, 12e-6], power: 40.0, direction: [1.0, 0.0], speed: 0.0 };
        let dt = 2e-8;
        let mut run = ThermalSolver::new(setup(grid, alpha.clone())).expect("setup");
        for _ in 0..5 {
            run.step(dt, &beam).expect("stable");
        }
        let unchanged = {
            let mut s = run.state.clone();
            let mut e =
                Energy::new(&s, run.energy.law, run.energy.beam, run.energy.losses, run.energy.boundaries.clone())
                    .expect("operator");
            e.step(&mut s, dt, &beam).expect("stable");
            s.temperature
        };
        // The metal under the beam loses its top: the column's first metal
        // cell moves down a cell.
        for k in 3..5 {
            for (i, j) in [(3, 2), (3, 3), (4, 2), (4, 3)] {
                run.state.alpha_mut()[grid.index(i, j, k)] = 0.0;
            }
        }
        let mut fresh = ThermalSolver {
            state: run.state.clone(),
            energy: Energy::new(
                &run.state,
                run.energy.law,
                run.energy.beam,
                run.energy.losses,
                run.energy.boundaries.clone(),
            )
            .expect("operator"),
        };
        run.step(dt, &beam).expect("stable");
        fresh.step(dt, &beam).expect("stable");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&run.state.temperature), bits(&fresh.state.temperature));
        assert_eq!(bits(run.energy.surface()), bits(fresh.energy.surface()));
        assert_ne!(bits(&run.state.temperature), bits(&unchanged), "the change of alpha changed nothing");
    }
}
