//! The standard advection benchmarks on the unit box (2-D) and unit cube
//! (3-D), run end to end.
//!
//! - Zalesak (1979, J. Comput. Phys. 31:335): slotted disc r 0.15 at
//!   (0.5, 0.75), slot 0.06 wide up to y = 0.85, one solid rotation about
//!   (0.5, 0.5) with period 1, closed box.
//! - Reversed (single) vortex (Rider & Kothe 1998, J. Comput. Phys. 141:112):
//!   disc r 0.15 at (0.5, 0.75), `psi = sin^2(pi x) sin^2(pi y) cos(pi t/T)/pi`,
//!   run to t = T, closed box.
//! - Translation: disc r 0.15 at (0.5, 0.5) moved by u = (1, 1) through the
//!   periodic box for one period (OpenFOAM's `discInConstantFlow` idea).
//! - 3-D: LeVeque's (1996, SIAM J. Numer. Anal. 33:627) deformation of a
//!   sphere, and a sphere r 0.15 at (0.5, 0.5, 0.5) translated by
//!   u = (1, 1, 1) through the periodic unit cube for one period.
//!
//! The time step is fixed: Courant `courant` (0.5) at the flow's maximum
//! speed ([`Flow::max_speed`]), shortened so a whole number of steps ends at
//! the final time. Unsteady fields are evaluated at mid-step.

use super::metrics::{bounds, l1_error, mass_change_rel, shape_error};
use super::shapes::{Shape, LEVEQUE_SPHERE, TRANSLATION_DISC, TRANSLATION_SPHERE, VORTEX_DISC, ZALESAK_DISC};
use super::velocity::{Boundary, Flow};
use super::{Advector, Scheme, Settings, VofError};
use crate::mesh::Grid;
use std::time::Instant;

/// A benchmark case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Benchmark {
    /// Zalesak's slotted disc, one revolution.
    Zalesak,
    /// The reversed single vortex with reversal period `period` (8 standard).
    ReversedVortex {
        /// T, s.
        period: f64,
    },
    /// A disc in constant diagonal translation through a periodic box.
    Translation,
    /// LeVeque's (1996) 3-D deformation of a sphere (r 0.15 at
    /// (0.35, 0.35, 0.35)) on the unit cube, reversed at `period / 2` (3
    /// standard), run to t = period; both schemes.
    Deformation3d {
        /// T, s.
        period: f64,
    },
    /// A sphere (r 0.15 at the cube centre) in constant diagonal translation
    /// (1, 1, 1) m/s through the periodic unit cube, one period (t = 1).
    Translation3d,
}

impl Benchmark {
    /// Short name (`zalesak`, `shear`, `translation`, `deformation3d`,
    /// `translation3d`).
    pub fn name(&self) -> &'static str {
        match self {
            Benchmark::Zalesak => "zalesak",
            Benchmark::ReversedVortex { .. } => "shear",
            Benchmark::Translation => "translation",
            Benchmark::Deformation3d { .. } => "deformation3d",
            Benchmark::Translation3d => "translation3d",
        }
    }

    /// (flow, boundary, shape, final time).
    pub fn setup(&self) -> (Flow, Boundary, Shape, f64) {
        match *self {
            Benchmark::Zalesak => (
                Flow::SolidRotation { centre: [0.5, 0.5], period: 1.0, cap_radius: 0.5 },
                Boundary::Closed,
                ZALESAK_DISC,
                1.0,
            ),
            Benchmark::ReversedVortex { period } => {
                (Flow::ReversedVortex { period }, Boundary::Closed, VORTEX_DISC, period)
            }
            Benchmark::Translation => {
                (Flow::Translation { velocity: [1.0, 1.0] }, Boundary::Periodic, TRANSLATION_DISC, 1.0)
            }
            Benchmark::Deformation3d { period } => {
                (Flow::Deformation3d { period }, Boundary::Closed, LEVEQUE_SPHERE, period)
            }
            Benchmark::Translation3d => {
                (Flow::Translation3d { velocity: [1.0, 1.0, 1.0] }, Boundary::Periodic, TRANSLATION_SPHERE, 1.0)
            }
        }
    }

    /// Whether the case runs on an `n^3` grid.
    pub fn is_3d(&self) -> bool {
        matches!(self, Benchmark::Deformation3d { .. } | Benchmark::Translation3d)
    }
}

/// The result of one benchmark run (keys as on the OpenFOAM side).
#[derive(Debug, Clone, PartialEq)]
pub struct BenchResult {
    /// Scheme name.
    pub scheme: &'static str,
    /// Case name.
    pub case: &'static str,
    /// Cells per side.
    pub n: usize,
    /// `E = sum |a_end - a_0| / sum a_0`.
    pub shape_error: f64,
    /// Unnormalised `L1 = sum |a_end - a_0| dx dy` (3-D: `dx dy dz`).
    pub l1: f64,
    /// `(sum a_end - sum a_0) / sum a_0`.
    pub mass_change_rel: f64,
    /// Smallest alpha seen over the run.
    pub alpha_min: f64,
    /// Largest alpha seen over the run.
    pub alpha_max: f64,
    /// Wall time of the stepping loop, s.
    pub wall_time_s: f64,
    /// `cells * steps / wall_time_s`.
    pub cell_steps_per_s: f64,
    /// Number of steps.
    pub steps: u64,
    /// Total bounding redistribution over the run (cell volumes).
    pub redistributed: f64,
    /// Total cell limitings of isoAdvector's flux-form bounding.
    pub limited_cells: usize,
    /// The final field.
    pub alpha_end: Vec<f64>,
    /// The exact initial field.
    pub alpha_0: Vec<f64>,
}

/// Run `bench` with `scheme` on an `n x n` (3-D: `n^3`) grid of the unit box at Courant
/// number `courant` at the maximum speed (0.5 in the standard set-up).
pub fn run_benchmark(
    scheme: Scheme,
    bench: Benchmark,
    n: usize,
    courant: f64,
    settings: &Settings,
) -> Result<BenchResult, VofError> {
    if n < 3 || !(courant > 0.0 && courant <= settings.max_courant) {
        return Err(VofError::BadSetup(format!("n = {n}, courant = {courant}")));
    }
    let nz = if bench.is_3d() { n } else { 1 };
    let grid = Grid { nx: n, ny: n, nz, cell_size: 1.0 / n as f64 };
    let (flow, boundary, shape, t_end) = bench.setup();
    let base = flow.face_velocity(&grid, boundary);
    let mut vel = base.clone();
    let umax = flow.max_speed(grid.extent());
    let steps = (t_end * umax / (courant * grid.cell_size) - 1e-9).ceil().max(1.0) as u64;
    let dt = t_end / steps as f64;
    let alpha_0 = shape.fractions(&grid);
    let mut alpha = alpha_0.clone();
    let mut adv = Advector::new();
    let (mut lo, mut hi) = bounds(&alpha);
    let mut redistributed = 0.0;
    let mut limited_cells = 0;
    let start = Instant::now();
    for s in 0..steps {
        if flow.is_unsteady() {
            base.scaled_into(flow.time_factor((s as f64 + 0.5) * dt), &mut vel);
        }
        let st = adv.advect(scheme, &grid, &mut alpha, &vel.view(), dt, settings, s)?;
        lo = lo.min(st.alpha_min);
        hi = hi.max(st.alpha_max);
        redistributed += st.redistributed;
        limited_cells += st.limited_cells;
    }
    let wall = start.elapsed().as_secs_f64();
    Ok(BenchResult {
        scheme: scheme.name(),
        case: bench.name(),
        n,
        shape_error: shape_error(&alpha, &alpha_0),
        l1: l1_error(&alpha, &alpha_0, if nz > 1 { grid.cell_volume() } else { grid.cell_size * grid.cell_size }),
        mass_change_rel: mass_change_rel(&alpha, &alpha_0),
        alpha_min: lo,
        alpha_max: hi,
        wall_time_s: wall,
        cell_steps_per_s: (grid.cells() as f64 * steps as f64) / wall.max(1e-12),
        steps,
        redistributed,
        limited_cells,
        alpha_end: alpha,
        alpha_0,
    })
}
