//! The interface half of a flow step, shared by the isothermal
//! ([`super::two_phase`]) and the thermal ([`super::melt`]) drivers: move
//! alpha with the current face velocity by the scene's scheme, keep the
//! start field and the face fluxes for the momentum and energy equations,
//! and take the height-function curvature of the result.

use super::FlowError;
use crate::mesh::Grid;
use crate::native::vof::height::{HeightSettings, HeightWork};
use crate::native::vof::{Advector, Boundary, FaceView, Scheme, Settings, StepStats};

/// Buffers and settings of the interface step.
pub struct InterfaceStep {
    /// Interface scheme.
    pub scheme: Scheme,
    /// Interface scheme tolerances.
    pub vof: Settings,
    /// Height-function tolerances.
    pub heights: HeightSettings,
    advector: Advector,
    height_work: HeightWork,
    /// Alpha at the start of the last step.
    pub alpha_old: Vec<f64>,
    /// Curvature of the last [`InterfaceStep::update_curvature`], 1/m (NaN
    /// off the interface).
    pub curvature: Vec<f64>,
}

impl InterfaceStep {
    /// Fresh buffers for `grid`.
    pub fn new(grid: &Grid, scheme: Scheme, vof: Settings) -> InterfaceStep {
        InterfaceStep {
            scheme,
            vof,
            heights: HeightSettings { surface_tol: vof.surface_tol, ..HeightSettings::default() },
            advector: Advector::new(),
            height_work: HeightWork::new(),
            alpha_old: vec![0.0; grid.cells()],
            curvature: vec![f64::NAN; grid.cells()],
        }
    }

    /// Move `alpha` by `dt` in the face velocities `velocity` (u, v, w);
    /// the start field stays in [`InterfaceStep::alpha_old`], the fluxes in
    /// [`InterfaceStep::fluxes`]. `step` alternates the split scheme's sweeps.
    pub fn advance(
        &mut self,
        grid: &Grid,
        alpha: &mut [f64],
        velocity: &[Vec<f64>; 3],
        dt: f64,
        step: u64,
    ) -> Result<StepStats, FlowError> {
        self.alpha_old.copy_from_slice(alpha);
        // The flow's face velocities read in place; a 2-D grid has no z-faces.
        let w: &[f64] = if grid.nz > 1 { &velocity[2] } else { &[] };
        let view = FaceView { u: &velocity[0], v: &velocity[1], w, boundary: Boundary::Closed };
        Ok(self.advector.advect(self.scheme, grid, alpha, &view, dt, &self.vof, step)?)
    }

    /// Height-function curvature of `alpha` into [`InterfaceStep::curvature`],
    /// in the cells `wanted` (all when `None`; NaN elsewhere); returns the
    /// interface cells whose curvature did not come from heights.
    pub fn update_curvature(
        &mut self,
        grid: &Grid,
        alpha: &[f64],
        wanted: Option<&[bool]>,
    ) -> Result<usize, FlowError> {
        let st = self.height_work.curvature_where(
            grid,
            alpha,
            Boundary::Closed,
            &self.heights,
            wanted,
            &mut self.curvature,
        )?;
        Ok(st.fallbacks())
    }

    /// The metal volume moved through every face by the last step, cell
    /// volumes ([`Advector::fluxes`]).
    pub fn fluxes(&self) -> [&[f64]; 3] {
        self.advector.fluxes()
    }
}
