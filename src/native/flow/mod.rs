//! The native flow solver: incompressible two-fluid (metal / gas)
//! flow on the staggered MAC grid (Harlow & Welch 1965), projected with a
//! variable-density pressure Poisson equation.
//!
//! Why staggered: the interface scheme moves metal through cell faces with
//! face velocities, the balanced-force surface tension and the pressure
//! gradient meet on the same faces, and the projection gives a discretely
//! divergence-free face field without the checkerboard filters a
//! collocated grid needs.
//!
//! - [`law`]: the material laws (Eq. 7, 15, 17, 18, Darcy);
//! - [`layout`]: cell and face indexing, box sides;
//! - [`momentum`]: advection consistent with the VOF mass fluxes, viscosity;
//! - [`forces`]: surface tension, Marangoni, gravity, Darcy, one function each;
//! - [`poisson`]: the multigrid-preconditioned CG pressure solver;
//! - [`step`]: one projection step;
//! - [`interface`]: the interface half of a step (VOF, fluxes, curvature);
//! - [`two_phase`]: the isothermal interface + momentum step;
//! - [`melt`]: the step coupled with the energy equation;
//! - [`active`]: the box of cells the coupled flow is solved in.

pub mod active;
pub mod debris;
pub mod forces;
pub mod interface;
pub mod melt;
pub mod momentum;
pub mod poisson;
pub mod step;
pub mod two_phase;

pub use crate::mesh::Side;

/// Wall-clock timer of consecutive phases: each [`PhaseClock::lap`] returns
/// the seconds since the previous one.
pub(crate) struct PhaseClock {
    last: std::time::Instant,
}

impl PhaseClock {
    /// Start timing.
    pub fn start() -> PhaseClock {
        PhaseClock { last: std::time::Instant::now() }
    }

    /// Seconds since the last lap (or the start).
    pub fn lap(&mut self) -> f64 {
        let now = std::time::Instant::now();
        let s = (now - self.last).as_secs_f64();
        self.last = now;
        s
    }
}

/// Wall time of the phases of one coupled melt step, s
/// ([`melt::MeltFlow::step`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeltPhases {
    /// The interface advance.
    pub interface_s: f64,
    /// Enthalpy advection, conduction, the laser and the losses.
    pub energy_s: f64,
    /// Curvature of the new interface.
    pub curvature_s: f64,
    /// The momentum step ([`MomentumPhases`] splits it).
    pub momentum_s: f64,
}

impl std::ops::AddAssign for MeltPhases {
    fn add_assign(&mut self, o: MeltPhases) {
        self.interface_s += o.interface_s;
        self.energy_s += o.energy_s;
        self.curvature_s += o.curvature_s;
        self.momentum_s += o.momentum_s;
    }
}

/// Wall time of the phases of one momentum step, s ([`step::FlowSolver::step`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MomentumPhases {
    /// Properties, mass fluxes and the predictor.
    pub predictor_s: f64,
    /// Forces and the projection's assembly.
    pub forces_s: f64,
    /// The pressure solve.
    pub pressure_s: f64,
    /// Correction and checks.
    pub correction_s: f64,
}

impl std::ops::AddAssign for MomentumPhases {
    fn add_assign(&mut self, o: MomentumPhases) {
        self.predictor_s += o.predictor_s;
        self.forces_s += o.forces_s;
        self.pressure_s += o.pressure_s;
        self.correction_s += o.correction_s;
    }
}

pub use poisson::{apply_operator, CoarseAveraging, PoissonSolver, SolveStats};

/// Errors of the native flow solver.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FlowError {
    /// An array does not match the dimensions it is used with.
    #[error("{what}: expected length {expected}, got {got}")]
    SizeMismatch {
        /// Which array.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// An input holds a NaN or an infinity (or a negative face coefficient).
    #[error("{what}: invalid value {value} at index {index}")]
    InvalidValue {
        /// Which array.
        what: &'static str,
        /// Index of the first offending entry.
        index: usize,
        /// The entry.
        value: f64,
    },
    /// The solver set-up is inconsistent (zero dimension, unpaired periodic
    /// side, non-positive cell size).
    #[error("invalid solver set-up: {0}")]
    InvalidSetup(String),
    /// A field went NaN or infinite in a step.
    #[error("{what} is not finite after the step")]
    NonFinite {
        /// Which field.
        what: &'static str,
    },
    /// The interface step or its geometry failed.
    #[error("interface: {0}")]
    Vof(#[from] crate::native::vof::VofError),
    /// The iteration limit was reached before the relative residual fell to
    /// the requested tolerance; the pressure holds the last iterate.
    #[error("pressure solve not converged: relative residual {residual_rel:e} after {iterations} iterations (tolerance {tol_rel:e})")]
    NotConverged {
        /// Iterations done.
        iterations: usize,
        /// Relative residual reached, `|b - A p|_2 / |b|_2`.
        residual_rel: f64,
        /// Requested relative tolerance.
        tol_rel: f64,
    },
}
