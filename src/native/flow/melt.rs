//! The melt step with flow: Eq. 9 and Eq. 10 of Wang et al. (2018) coupled
//! through the interface. Per step, in the order the equations are written:
//!
//! 1. the interface moves with the current velocity (the scene's
//!    `vof.scheme`), giving the new metal fraction and the metal volume
//!    through every face;
//! 2. the enthalpy moves with the same fluxes
//!    ([`Energy::advect`]: sensible and latent heat travel with the
//!    metal that holds them), then conduction, the laser and the surface
//!    losses act on the new interface ([`Energy::step`]);
//! 3. the curvature of the new interface (height functions);
//! 4. the momentum step with the new temperature: surface tension sigma(T),
//!    Marangoni, Darcy, gravity ([`FlowSolver::step`]).
//!
//! Steps 1, 3 and 4 and the advection of step 2 run in the flow's region:
//! the whole domain, or with [`MeltFlow::set_active_region`] the box of
//! [`super::active`] around the molten metal (none at all while
//! nothing is molten); conduction and the laser always cover the whole
//! domain.
//!
//! The fields are the whole-domain [`State`]'s; the region holds working
//! copies of its part of them. Its velocities and p_rgh are read from the
//! state when a stage step starts ([`MeltFlow::update_region`]) and written
//! back after every step, so the state is the whole truth between steps.
//!
//! Energy is conserved to round-off (every transfer is a face flux) apart
//! from what the ledger books; metal is conserved to round-off by the
//! interface scheme (the region's inner sides are walls).

use super::active::{needed_box, next_region, ActiveRegion, Needs};
use super::debris::{stray_cells, unresolved_fragments, FRAGMENT_THRESHOLD};
use super::forces::surface_tension_cells;
use super::interface::InterfaceStep;
use super::step::{FlowInput, FlowSolver, FlowStepStats, FlowTerms};
use super::{FlowError, MeltPhases, PhaseClock};
use crate::material::flow::FlowLaw;
use crate::mesh::layout::{positions, Layout, Side};
use crate::mesh::{BoxFace, CellBox, Grid};
use crate::native::state::{FlowFields, State};
use crate::native::thermal::{AdvectionFluxes, Energy, Ledger, ThermalError};
use crate::native::vof::{Scheme, Settings};
use crate::scene::scan::BeamState;

/// Why a coupled step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeltFlowError {
    /// The momentum or interface step.
    #[error(transparent)]
    Flow(#[from] FlowError),
    /// The energy step.
    #[error(transparent)]
    Thermal(#[from] ThermalError),
}

/// What one coupled step did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeltFlowStats {
    /// The momentum step (zero while nothing flows).
    pub flow: FlowStepStats,
    /// The energy booked by the thermal step.
    pub ledger: Ledger,
    /// Largest face Courant number of the interface step.
    pub courant: f64,
    /// Wall time of the phases, s.
    pub phases: MeltPhases,
    /// Cells of the flow's region in this step (0 while nothing flows).
    pub region_cells: usize,
}

/// The flow on its region: solver, interface step and buffers.
struct Region {
    cells: CellBox,
    grid: Grid,
    flow: FlowSolver,
    interface: InterfaceStep,
    alpha: Vec<f64>,
    temperature: Vec<f64>,
    /// Cells whose curvature the surface tension reads (liquid interface).
    wanted: Vec<bool>,
    volume_flux: [Vec<f64>; 3],
}

/// The fastest face of the flow ([`MeltFlow::fastest_face`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FastestFace {
    /// Face centre, m.
    pub position_m: [f64; 3],
    /// Axis of the face normal (0 x, 1 y, 2 z).
    pub direction: usize,
    /// Normal velocity, m/s.
    pub velocity_m_s: f64,
    /// Metal fraction of the cells on its low and high side.
    pub alpha: [f64; 2],
    /// Temperature of the cells on its low and high side, K.
    pub temperature_k: [f64; 2],
}

impl std::fmt::Display for FastestFace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [x, y, z] = self.position_m;
        write!(
            f,
            "{} = {:.3e} m/s on the face at ({:.1}, {:.1}, {:.1}) um between cells of alpha {:.3e} / {:.3e} and T {:.0} / \
             {:.0} K",
            ["u", "v", "w"][self.direction],
            self.velocity_m_s,
            x * 1e6,
            y * 1e6,
            z * 1e6,
            self.alpha[0],
            self.alpha[1],
            self.temperature_k[0],
            self.temperature_k[1]
        )
    }
}

/// Thermal two-phase flow with melting.
pub struct MeltFlow {
    /// The whole domain.
    grid: Grid,
    /// Interface scheme tolerances (`max_courant` bounds the sub-steps).
    pub vof: Settings,
    law: FlowLaw,
    terms: FlowTerms,
    sides: [Side; 6],
    scheme: Scheme,
    active: Option<ActiveRegion>,
    region: Option<Region>,
    alpha_full: Vec<f64>,
    /// Times the region was rebuilt (moved, grown, shrunk or dropped).
    pub rebuilds: u64,
    /// Fragments holding less than this many cell volumes of metal are
    /// removed as debris ([`super::debris`]); 0 keeps them.
    pub debris_cells: f64,
    /// Face speed above which a stage step is called blown up, m/s.
    pub speed_ceiling: f64,
    /// Longest coupled sub-step, s: the explicit limits a stage step that
    /// spans several of them must still respect in every sub-step
    /// (conduction through the powder, capillarity, viscosity); unbounded
    /// by default (the stage step is the only bound).
    pub max_substep_s: f64,
    /// Relative residual of every pressure solve
    /// ([`super::step::FlowSolver::tolerance`]); set with
    /// [`MeltFlow::set_pressure_tolerance`] so the current region takes it.
    pressure_tolerance: f64,
}

/// The flow's fields of `state`, which a flow run always has.
fn fields(state: &mut State) -> Result<&mut FlowFields, FlowError> {
    state.flow.as_mut().ok_or_else(|| FlowError::InvalidSetup("the melt state has no flow fields".into()))
}

impl MeltFlow {
    /// The flow operators for `state` (its alpha and T are the start), a
    /// fluid at rest solved on the whole domain; gives `state` its flow
    /// fields.
    pub fn new(
        state: &mut State,
        law: FlowLaw,
        terms: FlowTerms,
        sides: [Side; 6],
        scheme: Scheme,
        vof: Settings,
    ) -> Result<MeltFlow, FlowError> {
        let grid = *state.grid();
        let mut m = MeltFlow {
            grid,
            alpha_full: state.alpha().to_vec(),
            vof,
            law,
            terms,
            sides,
            scheme,
            active: None,
            region: None,
            rebuilds: 0,
            debris_cells: 0.0,
            speed_ceiling: crate::native::melt::SPEED_CEILING_M_S,
            max_substep_s: f64::INFINITY,
            pressure_tolerance: super::step::PRESSURE_TOLERANCE,
        };
        let whole = CellBox::whole(&grid);
        state.flow = Some(FlowFields::at_rest(&grid, Some(whole)));
        m.region = Some(m.build(whole)?);
        Ok(m)
    }

    /// Solve the flow only in the active region (3-D grids; a 2-D grid
    /// keeps the whole domain), chosen now from `state`.
    pub fn set_active_region(
        &mut self,
        active: ActiveRegion,
        energy: &mut Energy,
        state: &mut State,
    ) -> Result<(), FlowError> {
        if self.grid.nz > 1 {
            self.active = Some(active);
            self.update_region(energy, state)?;
        }
        Ok(())
    }

    /// The active-region settings (`None`: the whole domain).
    pub fn active_region(&self) -> Option<ActiveRegion> {
        self.active
    }

    /// The cells the flow is solved in (`None`: nothing flows now).
    pub fn region(&self) -> Option<CellBox> {
        self.region.as_ref().map(|r| r.cells)
    }

    /// The momentum solver of the region.
    pub fn flow(&self) -> Option<&FlowSolver> {
        self.region.as_ref().map(|r| &r.flow)
    }

    /// The relative residual every pressure solve stops at, now and in any
    /// region built later.
    pub fn set_pressure_tolerance(&mut self, tolerance: f64) {
        self.pressure_tolerance = tolerance;
        if let Some(r) = self.region.as_mut() {
            r.flow.tolerance = tolerance;
        }
    }

    /// The material law.
    pub fn law(&self) -> &FlowLaw {
        &self.law
    }

    /// Mutable material law (e.g. the viscosity cap for a dt); the region's
    /// solver takes it at its next step.
    pub fn law_mut(&mut self) -> &mut FlowLaw {
        &mut self.law
    }

    /// The terms switched on.
    pub fn terms(&self) -> FlowTerms {
        self.terms
    }

    /// Largest |face velocity|, m/s (0 while nothing flows).
    pub fn max_speed(&self) -> f64 {
        self.region.as_ref().map_or(0.0, |r| r.flow.max_speed())
    }

    /// Where the flow of `state` is fastest: the face with the largest
    /// |velocity| among those with a cell of metal fraction `min_alpha` or
    /// more on a side (0: every face), and the metal fraction and
    /// temperature of the two cells it joins (for a blow-up's message);
    /// `None` while nothing flows.
    pub fn fastest_face(state: &State, min_alpha: f64) -> Option<FastestFace> {
        let g = *state.grid();
        let l = Layout::new(&g);
        let v = &state.flow.as_ref()?.velocity;
        let (alpha, t) = (state.alpha(), &state.temperature);
        let sides = |d: usize, q: [usize; 3]| {
            let mut below = q;
            below[d] = below[d].saturating_sub(1);
            let mut above = q;
            above[d] = above[d].min(l.n[d] - 1);
            (l.cell(below), l.cell(above))
        };
        let mut best: Option<(usize, [usize; 3], f64)> = None;
        for (d, v_d) in v.iter().enumerate().take(l.dims) {
            let f = l.face_dims(d);
            for (idx, u) in v_d.iter().enumerate() {
                if best.is_none_or(|b| u.abs() > b.2.abs()) {
                    let q = [idx % f[0], (idx / f[0]) % f[1], idx / (f[0] * f[1])];
                    let (a, b) = sides(d, q);
                    if alpha[a].max(alpha[b]) >= min_alpha {
                        best = Some((d, q, *u));
                    }
                }
            }
        }
        let (d, q, u) = best?;
        let (a, b) = sides(d, q);
        Some(FastestFace {
            position_m: l.face_centre(d, q),
            direction: d,
            velocity_m_s: u,
            alpha: [alpha[a], alpha[b]],
            temperature_k: [t[a], t[b]],
        })
    }

    /// Kinetic energy of the flow, J (summed over the region's cells).
    pub fn kinetic_energy(&self, state: &State) -> f64 {
        self.region.as_ref().map_or(0.0, |r| {
            let mut a = vec![0.0; r.cells.cells()];
            r.cells.gather(&self.grid, state.alpha(), &mut a);
            r.flow.kinetic_energy(&a)
        })
    }

    /// Take up the flow of a restored `state` (a resume): its region, with
    /// the state's face velocities and p_rgh.
    pub fn resume(&mut self, state: &State) -> Result<(), FlowError> {
        let g = self.grid;
        let l = Layout::new(&g);
        let f = state.flow.as_ref().ok_or_else(|| FlowError::InvalidSetup("the resumed state has no flow".into()))?;
        if f.pressure.len() != g.cells() {
            return Err(FlowError::SizeMismatch { what: "pressure_rgh", expected: g.cells(), got: f.pressure.len() });
        }
        for (d, v) in f.velocity.iter().enumerate().take(l.dims) {
            if v.len() != l.faces(d) {
                return Err(FlowError::SizeMismatch { what: "velocity", expected: l.faces(d), got: v.len() });
            }
        }
        self.region = match f.region {
            Some(b) => {
                if !b.fits(&g) {
                    return Err(FlowError::InvalidSetup(format!("the saved flow region {b:?} is not inside the grid")));
                }
                let mut r = self.build(b)?;
                load(&mut r, &g, f);
                Some(r)
            }
            None => None,
        };
        Ok(())
    }

    fn build(&self, cells: CellBox) -> Result<Region, FlowError> {
        let whole = self.grid;
        let grid = cells.grid(whole.cell_size);
        let hi = cells.hi();
        let lim = [whole.nx, whole.ny, whole.nz];
        // A side of the region on the domain's side is that side; inside, a wall.
        let sides: [Side; 6] = std::array::from_fn(|s| {
            let d = s / 2;
            let on_domain = if s % 2 == 0 { cells.lo[d] == 0 } else { hi[d] == lim[d] };
            if on_domain {
                self.sides[s]
            } else {
                Side::Wall
            }
        });
        let mut flow = FlowSolver::new(&grid, self.law, self.terms, sides)?;
        flow.set_origin(cells.lo);
        flow.tolerance = self.pressure_tolerance;
        let l = *flow.layout();
        Ok(Region {
            cells,
            grid,
            flow,
            interface: InterfaceStep::new(&grid, self.scheme, self.vof),
            alpha: vec![0.0; cells.cells()],
            temperature: vec![0.0; cells.cells()],
            wanted: vec![false; cells.cells()],
            volume_flux: [vec![0.0; l.faces(0)], vec![0.0; l.faces(1)], vec![0.0; l.faces(2)]],
        })
    }

    /// Remove the unresolved metal fragments of the flow's region
    /// ([`super::debris`]) when [`MeltFlow::debris_cells`] is positive,
    /// booking their volume as spatter ([`FlowFields::metal_left`],
    /// [`FlowFields::debris_removed`]) and their enthalpy in the
    /// ledger. Returns the metal volume removed, cell volumes.
    pub fn remove_debris(&mut self, energy: &mut Energy, state: &mut State) -> Result<f64, FlowError> {
        let Some(region) = self.region() else { return Ok(0.0) };
        let g = self.grid;
        let tolerance = self.vof.surface_tol.max(FRAGMENT_THRESHOLD);
        let mut cells = unresolved_fragments(&g, state.alpha(), region, tolerance, self.debris_cells);
        if self.debris_cells > 0.0 {
            let (alpha, t) = (state.alpha(), &state.temperature);
            let strays = stray_cells(&g, alpha, t, region, tolerance, self.law.solidus);
            cells.extend(strays);
            cells.sort_unstable();
            cells.dedup();
        }
        if cells.is_empty() {
            return Ok(0.0);
        }
        let volume = energy.remove_metal(state, &cells);
        let f = fields(state)?;
        f.metal_left += volume;
        f.debris_removed += volume;
        Ok(volume)
    }

    /// Once per stage step: remove the unresolved debris
    /// ([`MeltFlow::remove_debris`]), then re-choose the active region from
    /// `state` ([`super::active`]) and rebuild it when it must change,
    /// carrying the velocity and p_rgh over where the old and new regions
    /// overlap (zero elsewhere and on the new region's inner walls); the
    /// region's working copies are then the state's. Returns whether the
    /// region changed (never without an active region).
    pub fn update_region(&mut self, energy: &mut Energy, state: &mut State) -> Result<bool, FlowError> {
        self.remove_debris(energy, state)?;
        let g = self.grid;
        let next = match self.active {
            None => None,
            Some(active) => {
                let needs = Needs {
                    grid: &g,
                    alpha: state.alpha(),
                    temperature: &state.temperature,
                    solidus: self.law.solidus,
                    metal_tolerance: self.vof.surface_tol,
                };
                next_region(self.region(), needed_box(&needs), &active, &g)
            }
        };
        let Some(next) = next else {
            // The same region: its working copies start from the state.
            if let (Some(r), Some(f)) = (self.region.as_mut(), state.flow.as_ref()) {
                load(r, &g, f);
            }
            return Ok(false);
        };
        fields(state)?.region = next;
        self.resume(state)?;
        if let Some(r) = self.region.as_mut() {
            // The region's inner sides are walls: nothing crosses them.
            let l = *r.flow.layout();
            for d in 0..l.dims {
                for q in positions(l.face_dims(d)) {
                    let on_side = q[d] == 0 || q[d] == l.n[d];
                    let s = 2 * d + usize::from(q[d] != 0);
                    if on_side && r.flow.sides()[s] == Side::Wall {
                        r.flow.velocity[d][l.face(d, q)] = 0.0;
                    }
                }
            }
        }
        // Outside the new region nothing flows.
        let f = fields(state)?;
        f.velocity.iter_mut().for_each(|v| v.fill(0.0));
        f.pressure.fill(0.0);
        if let Some(r) = &self.region {
            store(r, &g, f);
        }
        self.rebuilds += 1;
        Ok(true)
    }

    /// Advance `state` by `dt` with the beam in state `beam` (mid-step).
    pub fn step(
        &mut self,
        energy: &mut Energy,
        state: &mut State,
        dt: f64,
        beam: &BeamState,
    ) -> Result<MeltFlowStats, MeltFlowError> {
        let whole = self.grid;
        let h = whole.cell_size;
        let mut clock = PhaseClock::start();
        let mut phases = MeltPhases::default();
        let Some(r) = self.region.as_mut() else {
            // Nothing molten: conduction only.
            let ledger = energy.step(state, dt, beam)?;
            phases.energy_s = clock.lap();
            return Ok(MeltFlowStats { ledger, phases, ..MeltFlowStats::default() });
        };
        *r.flow.law_mut() = self.law;
        let grid = r.grid;
        r.cells.gather(&whole, state.alpha(), &mut r.alpha);
        // 1. Interface.
        let vof = r.interface.advance(&grid, &mut r.alpha, &r.flow.velocity, dt, state.steps())?;
        fields(state)?.metal_left += open_side_outflow(r);
        phases.interface_s = clock.lap();
        // 2. Energy: advection with the same fluxes, then conduction and sources.
        for (phi, v) in r.volume_flux.iter_mut().zip(&r.flow.velocity) {
            for (p, &u) in phi.iter_mut().zip(v) {
                *p = u * dt / h;
            }
        }
        self.alpha_full.copy_from_slice(state.alpha());
        r.cells.scatter(&whole, &r.alpha, &mut self.alpha_full);
        energy.advect(
            state,
            &self.alpha_full,
            &AdvectionFluxes {
                region: r.cells,
                volume: [&r.volume_flux[0], &r.volume_flux[1], &r.volume_flux[2]],
                metal: r.interface.fluxes(),
            },
        )?;
        let ledger = energy.step(state, dt, beam)?;
        phases.energy_s = clock.lap();
        // 3. Curvature of the new interface, where the surface tension is
        // not zero (the solid powder and track carry none).
        r.cells.gather(&whole, &state.temperature, &mut r.temperature);
        if self.terms.surface_tension {
            let tol = r.interface.heights.surface_tol;
            surface_tension_cells(r.flow.layout(), &self.law, &r.alpha, &r.temperature, tol, &mut r.wanted);
            r.interface.update_curvature(&grid, &r.alpha, Some(&r.wanted))?;
        }
        phases.curvature_s = clock.lap();
        // 4. Momentum.
        let i = &r.interface;
        let flow = r.flow.step(&FlowInput {
            alpha_old: &i.alpha_old,
            alpha_new: &r.alpha,
            metal_flux: i.fluxes(),
            temperature: &r.temperature,
            curvature: &i.curvature,
            dt,
        })?;
        store(r, &whole, fields(state)?);
        phases.momentum_s = clock.lap();
        Ok(MeltFlowStats { flow, ledger, courant: vof.courant, phases, region_cells: r.cells.cells() })
    }
}

/// Read the region's face velocities and p_rgh from the whole-grid fields.
fn load(r: &mut Region, g: &Grid, f: &FlowFields) {
    let dims = r.flow.layout().dims;
    for (d, (v, full)) in r.flow.velocity.iter_mut().zip(&f.velocity).enumerate().take(dims) {
        r.cells.gather_faces(g, d, full, v);
    }
    r.cells.gather(g, &f.pressure, &mut r.flow.pressure);
}

/// Write the region's face velocities and p_rgh into the whole-grid fields.
fn store(r: &Region, g: &Grid, f: &mut FlowFields) {
    let dims = r.flow.layout().dims;
    for (d, (v, full)) in r.flow.velocity.iter().zip(f.velocity.iter_mut()).enumerate().take(dims) {
        r.cells.scatter_faces(g, d, v, full);
    }
    r.cells.scatter(g, &r.flow.pressure, &mut f.pressure);
}

/// Metal volume the last interface step moved out through the region's
/// open sides (positive out), cell volumes.
fn open_side_outflow(r: &Region) -> f64 {
    let l = *r.flow.layout();
    let fluxes = r.interface.fluxes();
    let sides = r.flow.sides();
    let mut out = 0.0;
    for d in 0..l.dims {
        let fdim = l.face_dims(d);
        let (a, b) = ((d + 1) % 3, (d + 2) % 3);
        for hi in [false, true] {
            if sides[BoxFace::of(d, hi).index()] != Side::Open {
                continue;
            }
            let sign = if hi { 1.0 } else { -1.0 };
            for ib in 0..fdim[b] {
                for ia in 0..fdim[a] {
                    let mut q = [0; 3];
                    q[a] = ia;
                    q[b] = ib;
                    q[d] = if hi { l.n[d] } else { 0 };
                    out += sign * fluxes[d][l.face(d, q)];
                }
            }
        }
    }
    out
}
