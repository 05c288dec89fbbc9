//! The isothermal two-phase step: the interface moved by the VOF scheme
//! ([`crate::native::vof`]), its curvature from height functions
//! ([`crate::native::vof::height`]), then the momentum step
//! ([`super::step::FlowSolver`]) with the mass fluxes of that same VOF step.
//! The thermal coupling drives the same three calls with the temperature
//! field of the energy equation.

use super::law::FlowLaw;
use super::layout::Side;
use super::step::{FlowInput, FlowSolver, FlowStepStats, FlowTerms};
use super::FlowError;
use crate::native::vof::height::{HeightSettings, HeightWork};
use crate::native::vof::{Advector, Boundary, FaceVelocity, Scheme, Settings};
use crate::native::Grid;

/// A metal/gas system at a given temperature field.
pub struct TwoPhase {
    grid: Grid,
    /// Metal fraction per cell.
    pub alpha: Vec<f64>,
    /// Temperature per cell, K (held: isothermal or prescribed).
    pub temperature: Vec<f64>,
    /// Velocity, pressure and their solver.
    pub flow: FlowSolver,
    /// Interface scheme.
    pub scheme: Scheme,
    /// Interface scheme tolerances.
    pub vof: Settings,
    /// Height-function tolerances.
    pub heights: HeightSettings,
    advector: Advector,
    height_work: HeightWork,
    face_velocity: FaceVelocity,
    alpha_old: Vec<f64>,
    curvature: Vec<f64>,
    /// Simulated time, s.
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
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
            alpha_old: alpha.clone(),
            alpha,
            temperature,
            flow,
            scheme,
            vof: Settings::default(),
            heights: HeightSettings::default(),
            advector: Advector::new(),
            height_work: HeightWork::new(),
            face_velocity: FaceVelocity::zeros(grid, Boundary::Closed),
            curvature: vec![f64::NAN; n],
            time: 0.0,
            steps: 0,
        })
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The curvature of the last step, 1/m (NaN off the interface).
    pub fn curvature(&self) -> &[f64] {
        &self.curvature
    }

    /// Advance by `dt`: interface, curvature, momentum.
    pub fn step(&mut self, dt: f64) -> Result<TwoPhaseStats, FlowError> {
        self.alpha_old.copy_from_slice(&self.alpha);
        self.face_velocity.u.copy_from_slice(&self.flow.velocity[0]);
        self.face_velocity.v.copy_from_slice(&self.flow.velocity[1]);
        if self.grid.nz > 1 {
            self.face_velocity.w.copy_from_slice(&self.flow.velocity[2]);
        }
        let vof = self
            .advector
            .advect(self.scheme, &self.grid, &mut self.alpha, &self.face_velocity, dt, &self.vof, self.steps)
            .map_err(FlowError::Vof)?;
        let mut fallbacks = 0;
        if self.flow.terms().surface_tension {
            let st = self
                .height_work
                .curvature(&self.grid, &self.alpha, Boundary::Closed, &self.heights, &mut self.curvature)
                .map_err(FlowError::Vof)?;
            fallbacks = st.fallbacks();
        }
        let [fx, fy, fz] = self.advector.fluxes();
        let stats = self.flow.step(&FlowInput {
            alpha_old: &self.alpha_old,
            alpha_new: &self.alpha,
            metal_flux: [fx, fy, fz],
            temperature: &self.temperature,
            curvature: &self.curvature,
            dt,
        })?;
        self.time += dt;
        self.steps += 1;
        Ok(TwoPhaseStats { flow: stats, courant: vof.courant, curvature_fallbacks: fallbacks })
    }
}
