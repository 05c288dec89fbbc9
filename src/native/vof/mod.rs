//! Sharp, bounded, mass-conserving VOF advection on uniform Cartesian grids:
//! isoAdvector (Roenby, Bredmose & Jasak 2016, R. Soc. Open Sci.
//! 3:160405) and split geometric PLIC (Weymouth & Yue 2010, J. Comput. Phys.
//! 229:2853), behind one interface, with the prescribed benchmark flows, exact
//! initial fractions and the error metrics of docs/verification.md#interface-advection.
//!
//! Both schemes run in 2-D (`nz = 1`) and in 3-D (`nz >= 3`): isoAdvector
//! as [`isoadvector`] (2-D) and [`isoadvector3d`] (3-D, per-cell isoface
//! geometry from [`isoadvector3d::cell_iso_face`]); PLIC as [`plic`] (2-D,
//! ELVIRA or Youngs normals) and [`plic3d`] (3-D, Youngs normals, split).

pub mod bench;
pub mod height;
pub mod isoadvector;
pub mod isoadvector3d;
pub mod metrics;
pub mod normals;
pub mod plic;
pub mod plic3d;
pub mod shapes;
pub mod velocity;

pub use bench::{run_benchmark, BenchResult, Benchmark};
pub use height::{
    curvature, face_curvature, interface_normal_hf, CurvatureMethod, CurvatureStats, HeightSettings, HeightWork,
    HfNormal,
};
pub use normals::{interface_normal, NormalMethod};
pub use plic::{cut_geometry, CutGeometry};
pub use plic3d::{cut_geometry3, CutGeometry3};
pub use velocity::{Boundary, FaceVelocity, FaceView, Flow};

use crate::mesh::Grid;
use std::fmt;
use std::str::FromStr;

/// Errors of the VOF advection.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VofError {
    /// The scheme name is not one of `"isoadvector"`, `"plic"`.
    #[error("unknown VOF scheme `{0}` (expected \"isoadvector\" or \"plic\")")]
    UnknownScheme(String),
    /// The grid does not suit the schemes (both need `nz = 1` or `nz >= 3`,
    /// and `nx, ny >= 3`). The name is historical (isoAdvector was 2-D only).
    #[error("grid {nx} x {ny} x {nz} does not suit the scheme (need nz = 1 or nz >= 3, and nx, ny >= 3)")]
    NotTwoD {
        /// Cells in x.
        nx: usize,
        /// Cells in y.
        ny: usize,
        /// Cells in z.
        nz: usize,
    },
    /// An array does not match the grid.
    #[error("{what}: expected length {expected}, got {got}")]
    SizeMismatch {
        /// Which array.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// The step is too long for the scheme's bounds guarantee.
    #[error("face Courant number {courant} exceeds the limit {limit}")]
    Courant {
        /// Largest face Courant number of the step.
        courant: f64,
        /// The allowed maximum ([`Settings::max_courant`]).
        limit: f64,
    },
    /// Invalid benchmark parameters.
    #[error("invalid benchmark set-up: {0}")]
    BadSetup(String),
}

/// The advection scheme, selected by name from a scene
/// (`vof.scheme = "isoadvector" | "plic"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Scheme {
    /// Roenby, Bredmose & Jasak (2016): isosurface reconstruction from
    /// vertex-interpolated alpha, time-integrated face fluxes, unsplit.
    IsoAdvector,
    /// Split geometric PLIC with Youngs normals in the conservative form of
    /// Weymouth & Yue (2010).
    Plic,
}

impl Scheme {
    /// The scene name of the scheme.
    pub fn name(&self) -> &'static str {
        match self {
            Scheme::IsoAdvector => "isoadvector",
            Scheme::Plic => "plic",
        }
    }

    /// Both schemes.
    pub const ALL: [Scheme; 2] = [Scheme::IsoAdvector, Scheme::Plic];
}

impl fmt::Display for Scheme {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Scheme {
    type Err = VofError;
    fn from_str(s: &str) -> Result<Scheme, VofError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "isoadvector" | "native-isoadvector" => Ok(Scheme::IsoAdvector),
            "plic" | "native-plic" => Ok(Scheme::Plic),
            _ => Err(VofError::UnknownScheme(s.to_string())),
        }
    }
}

/// Named tolerances of the schemes, with documented defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// A cell is an interface ("surface") cell when
    /// `surface_tol < alpha < 1 - surface_tol`; others are fluxed as uniform.
    /// Default 1e-8 (isoAdvector's `surfCellTol` in Roenby et al. 2016).
    pub surface_tol: f64,
    /// Largest face Courant number accepted; default 0.5 (+1e-9 for
    /// round-off in dt): the bound of Weymouth & Yue (2010) for the split
    /// scheme, and the value at which isoAdvector's flux-form bounding is
    /// guaranteed feasible in 2-D (total outflow Courant <= 1 per cell; see
    /// [`isoadvector`]). In 3-D the total outflow may reach `3 x` the face
    /// Courant number, so isoAdvector's guarantee needs 1/3 there (see
    /// [`isoadvector3d`]); larger values void the [0, 1] guarantee.
    pub max_courant: f64,
    /// Passes of isoAdvector's flux-form bounding (the first half count the
    /// inflow, the rest use the strict form) and of its round-off clean-up
    /// (see [`isoadvector`], steps 6-7); default 20 (at least 2 are used).
    pub bound_sweeps: usize,
    /// Values within `bound_tol` outside [0, 1] are left to round-off and not
    /// limited or redistributed; default 1e-14.
    pub bound_tol: f64,
    /// PLIC normals; default ELVIRA (Pilliod & Puckett 2004).
    pub normals: normals::NormalMethod,
}

impl Default for Settings {
    fn default() -> Settings {
        Settings {
            surface_tol: 1e-8,
            max_courant: 0.5 + 1e-9,
            bound_sweeps: 20,
            bound_tol: 1e-14,
            normals: normals::NormalMethod::Elvira,
        }
    }
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepStats {
    /// Largest face Courant number.
    pub courant: f64,
    /// Interface cells at the start of the step.
    pub surface_cells: usize,
    /// Cell limitings done by isoAdvector's flux-form bounding (0 for PLIC).
    pub limited_cells: usize,
    /// Volume moved by isoAdvector's round-off clean-up (sum of |transfer|,
    /// cell volumes; 0 for PLIC).
    pub redistributed: f64,
    /// Smallest alpha after the step.
    pub alpha_min: f64,
    /// Largest alpha after the step.
    pub alpha_max: f64,
}

/// Reusable state of the schemes (buffers); one per field.
#[derive(Debug, Clone, Default)]
pub struct Advector {
    plic: plic::PlicWork,
    plic3: plic3d::Plic3Work,
    iso: isoadvector::IsoWork,
    iso3: isoadvector3d::IsoWork3,
    /// The scheme and whether it ran in 3-D, of the last step.
    last: Option<(Scheme, bool)>,
}

impl Advector {
    /// A fresh advector.
    pub fn new() -> Advector {
        Advector::default()
    }

    /// The metal volume the last [`Advector::advect`] moved through every
    /// face, in cell volumes, in the FaceVelocity layout (x, y, z; z empty
    /// in 2-D), positive along the axes: the mass fluxes the momentum
    /// equation transports with and the enthalpy the energy equation
    /// carries. Empty before the first step.
    pub fn fluxes(&self) -> [&[f64]; 3] {
        match self.last {
            Some((Scheme::Plic, true)) => self.plic3.fluxes(),
            Some((Scheme::Plic, false)) => {
                let [x, y] = self.plic.fluxes();
                [x, y, &[]]
            }
            Some((Scheme::IsoAdvector, false)) => {
                let [x, y] = self.iso.fluxes();
                [x, y, &[]]
            }
            Some((Scheme::IsoAdvector, true)) => self.iso3.fluxes(),
            None => [&[], &[], &[]],
        }
    }

    /// Advance `alpha` (2-D, `nz = 1`, or 3-D, `nz >= 3`) by `dt` in the face velocity `vel`
    /// (held constant over the step; pass the mid-step field for unsteady
    /// flows). `step` is the step index: the split scheme alternates its
    /// sweep order with its parity.
    #[allow(clippy::too_many_arguments)]
    pub fn advect(
        &mut self,
        scheme: Scheme,
        grid: &Grid,
        alpha: &mut [f64],
        vel: &FaceView,
        dt: f64,
        settings: &Settings,
        step: u64,
    ) -> Result<StepStats, VofError> {
        check(grid, alpha, vel)?;
        let courant = vel.max_courant(grid, dt);
        if courant.is_nan() || courant > settings.max_courant {
            return Err(VofError::Courant { courant, limit: settings.max_courant });
        }
        let tol = settings.surface_tol;
        let surface_cells = alpha.iter().filter(|&&a| a > tol && a < 1.0 - tol).count();
        let (mut limited_cells, mut redistributed) = (0, 0.0);
        match scheme {
            Scheme::Plic if grid.nz > 1 => plic3d::plic3_step(grid, alpha, vel, dt, step, tol, &mut self.plic3),
            Scheme::Plic => plic::plic_step(grid, alpha, vel, dt, step, tol, settings.normals, &mut self.plic),
            Scheme::IsoAdvector if grid.nz > 1 => {
                (limited_cells, redistributed) =
                    isoadvector3d::iso_step3(grid, alpha, vel, dt, settings, &mut self.iso3);
            }
            Scheme::IsoAdvector => {
                (limited_cells, redistributed) = isoadvector::iso_step(grid, alpha, vel, dt, settings, &mut self.iso);
            }
        }
        self.last = Some((scheme, grid.nz > 1));
        let (alpha_min, alpha_max) = metrics::bounds(alpha);
        Ok(StepStats { courant, surface_cells, limited_cells, redistributed, alpha_min, alpha_max })
    }
}

fn check(grid: &Grid, alpha: &[f64], vel: &FaceView) -> Result<(), VofError> {
    if (grid.nz != 1 && grid.nz < 3) || grid.nx < 3 || grid.ny < 3 {
        return Err(VofError::NotTwoD { nx: grid.nx, ny: grid.ny, nz: grid.nz });
    }
    if alpha.len() != grid.cells() {
        return Err(VofError::SizeMismatch { what: "alpha", expected: grid.cells(), got: alpha.len() });
    }
    vel.check(grid)
}

/// One step of `scheme` with fresh buffers (see [`Advector::advect`], which
/// reuses them and is the one to call in a loop).
pub fn advect(
    scheme: Scheme,
    grid: &Grid,
    alpha: &mut [f64],
    vel: &FaceView,
    dt: f64,
    settings: &Settings,
    step: u64,
) -> Result<StepStats, VofError> {
    Advector::new().advect(scheme, grid, alpha, vel, dt, settings, step)
}
