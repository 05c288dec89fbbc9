//! The isothermal two-phase step: the interface moved by the VOF scheme
//! ([`crate::native::vof`]), its curvature from height functions
//! ([`crate::native::vof::height`]), then the momentum step
//! ([`super::step::FlowSolver`]) with the mass fluxes of that same VOF step.
//! The thermal coupling drives the same three calls with the temperature
//! field of the energy equation.

use super::interface::InterfaceStep;
use super::step::{FlowInput, FlowSolver, FlowStepStats, FlowTerms};
use super::FlowError;
use crate::material::flow::FlowLaw;
use crate::mesh::layout::Side;
use crate::mesh::Grid;
use crate::native::clock::Clock;
use crate::native::vof::{Scheme, Settings};

/// A metal/gas system at a given temperature field.
pub struct TwoPhase {
    grid: Grid,
    /// Metal fraction per cell.
    pub alpha: Vec<f64>,
    /// Temperature per cell, K (held: isothermal or prescribed).
    pub temperature: Vec<f64>,
    /// Velocity, pressure and their solver.
    pub flow: FlowSolver,
    /// The interface step (scheme, tolerances, buffers).
    pub interface: InterfaceStep,
    /// Simulated time and steps (advanced by the step only).
    clock: Clock,
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TwoPhaseStats {
    /// The momentum step.
    pub flow: FlowStepStats,
    /// Largest face Courant number of the interface step.
    pub courant: f64,
    /// Interface cells whose curvature did not come from heights.
    pub curvature_fallbacks: usize,
}

impl TwoPhase {
    /// At rest, with the given fraction and temperature fields.
    pub fn new(
        grid: &Grid,
        law: FlowLaw,
        terms: FlowTerms,
        sides: [Side; 6],
        alpha: Vec<f64>,
        temperature: Vec<f64>,
        scheme: Scheme,
    ) -> Result<TwoPhase, FlowError> {
        let n = grid.cells();
        if alpha.len() != n || temperature.len() != n {
            return Err(FlowError::SizeMismatch {
                what: "alpha or temperature",
                expected: n,
                got: alpha.len().min(temperature.len()),
            });
        }
        let flow = FlowSolver::new(grid, law, terms, sides)?;
        Ok(TwoPhase {
            grid: *grid,
            alpha,
            temperature,
            flow,
            interface: InterfaceStep::new(grid, scheme, Settings::default()),
            clock: Clock::default(),
        })
    }

    /// Simulated time and steps.
    pub fn clock(&self) -> Clock {
        self.clock
    }
    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.clock.time()
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.clock.steps()
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The curvature of the last step, 1/m (NaN off the interface).
    pub fn curvature(&self) -> &[f64] {
        &self.interface.curvature
    }

    /// Advance by `dt`: interface, curvature, momentum.
    pub fn step(&mut self, dt: f64) -> Result<TwoPhaseStats, FlowError> {
        let vof = self.interface.advance(&self.grid, &mut self.alpha, &self.flow.velocity, dt, self.clock.steps())?;
        let mut fallbacks = 0;
        if self.flow.terms().surface_tension {
            fallbacks = self.interface.update_curvature(&self.grid, &self.alpha, None)?;
        }
        let i = &self.interface;
        let stats = self.flow.step(&FlowInput {
            alpha_old: &i.alpha_old,
            alpha_new: &self.alpha,
            metal_flux: i.fluxes(),
            temperature: &self.temperature,
            curvature: &i.curvature,
            dt,
        })?;
        self.clock = self.clock.after(dt);
        Ok(TwoPhaseStats { flow: stats, courant: vof.courant, curvature_fallbacks: fallbacks })
    }
}
