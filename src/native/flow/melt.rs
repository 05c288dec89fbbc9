//! The melt step with flow: Eq. 9 and Eq. 10 of Wang et al. (2018) coupled
//! through the interface. Per step, in the order the equations are written:
//!
//! 1. the interface moves with the current velocity (the scene's
//!    `vof.scheme`), giving the new metal fraction and the metal volume
//!    through every face;
//! 2. the enthalpy moves with the same fluxes
//!    ([`ThermalSolver::advect`]: sensible and latent heat travel with the
//!    metal that holds them), then conduction, the laser and the surface
//!    losses act on the new interface ([`ThermalSolver::step`]);
//! 3. the curvature of the new interface (height functions);
//! 4. the momentum step with the new temperature: surface tension sigma(T),
//!    Marangoni, Darcy, gravity ([`FlowSolver::step`]).
//!
//! Energy is conserved to round-off (every transfer is a face flux) apart
//! from what the ledger books; metal is conserved to round-off by the
//! interface scheme.

use super::interface::InterfaceStep;
use super::law::FlowLaw;
use super::layout::Side;
use super::step::{FlowInput, FlowSolver, FlowStepStats, FlowTerms};
use super::{FlowError, PhaseClock};
use crate::native::thermal::{AdvectionFluxes, Ledger, ThermalError, ThermalSolver};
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
    /// The momentum step.
    pub flow: FlowStepStats,
    /// The energy booked by the thermal step.
    pub ledger: Ledger,
    /// Largest face Courant number of the interface step.
    pub courant: f64,
    /// Wall time of the phases, s: interface, energy (advection and
    /// step), curvature, momentum ([`FlowStepStats::phase_s`] splits it).
    pub phase_s: [f64; 4],
}

/// Thermal two-phase flow with melting.
pub struct MeltFlow {
    /// The energy equation (owns alpha and T).
    pub thermal: ThermalSolver,
    /// Velocity and pressure.
    pub flow: FlowSolver,
    /// The interface step (scheme, tolerances, buffers).
    pub interface: InterfaceStep,
    alpha_new: Vec<f64>,
    volume_flux: [Vec<f64>; 3],
}

impl MeltFlow {
    /// Couple a thermal solver (its alpha and T are the start) with a fluid
    /// at rest.
    pub fn new(
        thermal: ThermalSolver,
        law: FlowLaw,
        terms: FlowTerms,
        sides: [Side; 6],
        scheme: Scheme,
        vof: Settings,
    ) -> Result<MeltFlow, FlowError> {
        let grid = *thermal.grid();
        let flow = FlowSolver::new(&grid, law, terms, sides)?;
        let l = *flow.layout();
        Ok(MeltFlow {
            alpha_new: thermal.alpha().to_vec(),
            thermal,
            flow,
            interface: InterfaceStep::new(&grid, scheme, vof),
            volume_flux: [vec![0.0; l.faces(0)], vec![0.0; l.faces(1)], vec![0.0; l.faces(2)]],
        })
    }

    /// Advance by `dt` with the beam in state `beam` (mid-step).
    pub fn step(&mut self, dt: f64, beam: &BeamState) -> Result<MeltFlowStats, MeltFlowError> {
        let grid = *self.thermal.grid();
        let h = grid.cell_size;
        let mut clock = PhaseClock::start();
        self.alpha_new.copy_from_slice(self.thermal.alpha());
        // 1. Interface.
        let vof = self.interface.advance(&grid, &mut self.alpha_new, &self.flow.velocity, dt, self.thermal.steps)?;
        clock.lap(0);
        // 2. Energy: advection with the same fluxes, then conduction and sources.
        for (d, phi) in self.volume_flux.iter_mut().enumerate() {
            for (p, &u) in phi.iter_mut().zip(&self.flow.velocity[d]) {
                *p = u * dt / h;
            }
        }
        self.thermal.advect(
            &self.alpha_new,
            &AdvectionFluxes {
                volume: [&self.volume_flux[0], &self.volume_flux[1], &self.volume_flux[2]],
                metal: self.interface.fluxes(),
            },
        )?;
        let ledger = self.thermal.step(dt, beam)?;
        clock.lap(1);
        // 3. Curvature of the new interface.
        if self.flow.terms().surface_tension {
            self.interface.update_curvature(&grid, &self.alpha_new)?;
        }
        clock.lap(2);
        // 4. Momentum.
        let i = &self.interface;
        let flow = self.flow.step(&FlowInput {
            alpha_old: &i.alpha_old,
            alpha_new: &self.alpha_new,
            metal_flux: i.fluxes(),
            temperature: self.thermal.temperature(),
            curvature: &i.curvature,
            dt,
        })?;
        clock.lap(3);
        Ok(MeltFlowStats { flow, ledger, courant: vof.courant, phase_s: clock.phase_s })
    }
}
